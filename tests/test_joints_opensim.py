"""OpenSim 4.6 parity of the multi-coordinate joints (ConstantCurvatureJoint, EllipsoidJoint,
ScapulothoracicJoint): body poses, velocities, accelerations and inverse dynamics at random
states, on the JA1 spine model and on a test chain built with the OpenSim API
(tests/reference/make_joints.py); and the exact mode against finite differences of poses."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

from biomech.inverse.dynamics import generalized_forces
from biomech.model.kinematics import body_poses
from biomech.tools.load import load_model
from biomech.model.simbody_compat import simbody_acceleration_correction

REPO = Path(__file__).resolve().parents[1]
REF = REPO / "tests" / "reference" / "data"
CASES = {"ja1spine": REPO / "data" / "c3d-sprinter" / "JA1_withspine_optimized.osim",
         "testmodel": REF / "joints_test_model.osim",
         "othermodel": REF / "joints_other_model.osim"}


def _load(case):
    ref = dict(np.load(REF / f"joints_{case}.npz"))
    model = load_model(CASES[case], muscles=False)
    order = [list(ref["coord_names"]).index(n) for n in model.coord_names]
    for k in ("q", "u", "udot", "tau"):
        ref[k] = ref[k][:, order]
    bodies = [model.body_index(n) for n in ref["body_names"]]
    return model, ref, bodies


def _body_motion(model, q, v, a, compat):
    """Body origin velocities and classical accelerations in ground, (n_bodies, 3) each x4."""
    qp, vp, ap = model.cmap.states(q, v, a, compat=compat)
    if compat:  # the walker knees of the JA1 model: Simbody's FunctionBased velocity terms
        ap = ap + simbody_acceleration_correction(model, q[None], v[None])[0]
    d = model.data()
    pin.forwardKinematics(model.pin, d, qp, vp, ap)
    pin.updateFramePlacements(model.pin, d)
    out = np.zeros((4, len(model.body_names), 3))
    world = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED
    for b, f in enumerate(model.body_frame_ids.tolist()):
        V = pin.getFrameVelocity(model.pin, d, f, world)
        A = pin.getFrameClassicalAcceleration(model.pin, d, f, world)
        out[:, b] = V.angular, V.linear, A.angular, A.linear
    return out


@pytest.mark.parametrize("case", list(CASES))
def test_poses_match_opensim(case):
    model, ref, bodies = _load(case)
    p, R = body_poses(model, ref["q"])
    assert np.abs(p[:, bodies] - ref["p"]).max() < 1e-12
    assert np.abs(R[:, bodies] - ref["R"]).max() < 1e-12


@pytest.mark.parametrize("case", list(CASES))
def test_velocities_accelerations_and_id_match_opensim(case):
    """compat=True: the speeds are OpenSim's u and the joint moves with Simbody's mobilizer."""
    model, ref, bodies = _load(case)
    worst = np.zeros(5)
    for k in range(ref["q"].shape[0]):
        q, u, ud = ref["q"][k], ref["u"][k], ref["udot"][k]
        m = _body_motion(model, q, u, ud, compat=True)[:, bodies]
        worst[:4] = np.maximum(worst[:4], [np.abs(m[0] - ref["w"][k]).max(), np.abs(m[1] - ref["v"][k]).max(),
                                           np.abs(m[2] - ref["alpha"][k]).max(), np.abs(m[3] - ref["acc"][k]).max()])
        tau = generalized_forces(model, q, u, ud, simbody_compat=True)
        worst[4] = max(worst[4], np.abs(tau - ref["tau"][k]).max())
    print(case, "max |dw| |dv| |dalpha| |dacc| |dtau|:", worst)
    assert worst[:4].max() < 1e-10
    assert worst[4] < 1e-8


@pytest.mark.parametrize("case", list(CASES))
def test_exact_mode_is_the_derivative_of_the_pose(case):
    """compat=False: body velocities and accelerations are the time derivatives of the poses
    along q(t) = q + t u + t^2/2 udot (central differences)."""
    model, ref, _ = _load(case)
    h = 1e-4
    for k in range(5):
        q, u, ud = ref["q"][k], ref["u"][k] * 0.5, ref["udot"][k] * 0.5
        m = _body_motion(model, q, u, ud, compat=False)
        path = [q + t * u + 0.5 * t * t * ud for t in (-h, 0.0, h)]
        p, R = body_poses(model, np.array(path))
        v_fd = (p[2] - p[0]) / (2 * h)
        a_fd = (p[2] - 2 * p[1] + p[0]) / (h * h)
        W = np.einsum("bij,bkj->bik", (R[2] - R[0]) / (2 * h), R[1])
        w_fd = np.stack([W[:, 2, 1], W[:, 0, 2], W[:, 1, 0]], axis=1)
        assert np.abs(m[1] - v_fd).max() < 1e-6
        assert np.abs(m[0] - w_fd).max() < 1e-6
        assert np.abs(m[3] - a_fd).max() < 1e-4


def test_ja1_spine_inverse_dynamics_matches_opensim_tool():
    """InverseDynamicsTool on the JA1 spine model (three ConstantCurvatureJoints, two
    EllipsoidJoints, walker knees) with its IK and the sprint's GRF, 6 Hz low-pass."""
    import dataclasses

    from biomech.inverse.dynamics import inverse_dynamics
    from biomech.io.storage import read_storage

    sprint = REPO / "data" / "c3d-sprinter"
    model = load_model(CASES["ja1spine"], muscles=False)
    table = read_storage(sprint / "JA1Gait35_ik_withspine.mot")
    # The IK file lacks the walker knees' knee_angle_*_beta (coupler-dependent): OpenSim's tool
    # holds a missing coordinate at its default value (InverseDynamicsTool.cpp: Constant(default)),
    # biomech follows the coupler; give both the same motion.
    beta = [c for c in model.coord_names if c.endswith("_beta")]
    assert beta and not set(beta) & set(table.labels)
    table = dataclasses.replace(table, labels=table.labels + beta, data=np.column_stack(
        [table.data] + [np.full(table.time.size, model.coord_default[model.coord_index(c)]) for c in beta]))
    from biomech.io.external_loads import read_external_loads

    args = (model, table, read_external_loads(sprint / "JA1Gait35_external_forces.xml"))
    res = inverse_dynamics(*args, lowpass=6.0, simbody_compat=True)
    ref = read_storage(REF / "id_ja1spine.sto")
    assert res.time.size == ref.time.size
    assert np.abs(res.time - ref.time).max() < 1e-7
    diff = {lab: float(np.abs(ref.column(lab) - res.tau[:, i]).max()) for i, lab in enumerate(res.labels)}
    worst = max(diff, key=diff.get)
    exact = inverse_dynamics(*args, lowpass=6.0)
    spine = [model.coord_index(c) for c in model.coord_names if c.startswith(("lumbar", "thorax", "head", "scapula"))]
    gap = np.sqrt(np.mean((exact.tau - res.tau)[:, spine] ** 2, axis=0))
    print(f"JA1 spine ID: worst max difference {diff[worst]:.2e} ({worst}); exact vs OpenSim terms on the "
          f"spine/scapula coordinates, RMS up to {gap.max():.3g} N m")
    assert diff[worst] < 1e-6


def test_ja1_spine_mtu_lengths():
    """MTU lengths of the spine model at random states match OpenSim."""
    ref = dict(np.load(REF / "joints_ja1spine.npz"))
    model = load_model(CASES["ja1spine"])
    order = [list(ref["coord_names"]).index(n) for n in model.coord_names]
    q = ref["q"][:, order]
    geo = model.muscles.paths.evaluate(model, q)
    idx = [model.muscles.names.index(n) for n in ref["muscle_names"]]
    multi = np.array([len(model.muscles.specs[i].wraps) >= 2 for i in idx])
    d = np.abs(geo.lengths[:, idx] - ref["mtu_length"]).max(axis=0)
    print(f"JA1 spine MTU lengths: {d[~multi].max():.1e} m ({(~multi).sum()} muscles), multi-wrap {d[multi].max(initial=0):.1e}")
    assert d[~multi].max() < 1e-4
    # (the JA1 muscles are leg muscles: none crosses a spine or scapula joint, so the block
    # moment arms, -dL/dq by central differences in CompiledPaths, are zero here)
    assert np.abs(geo.moment_arms[..., [model.coord_index("lumbar_extension")]]).max() < 1e-9
