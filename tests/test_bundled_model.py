"""The bundled models lowerlimb43 and lowerlimb43-2d (biomech/models/): loadable by name, exactly
what the converter makes from gait2392 (data/gait2392/), and equal to the .osim they come from
(3D) or to the 3D model with the locked coordinates at their defaults (2D), on random states
and on the sample walk."""
from __future__ import annotations

import importlib.util
import json
import warnings
from functools import lru_cache

import numpy as np
import pytest

import biomech as bm
from biomech.errors import ModelError
from biomech.inverse.static_optimization import free_coordinates
from biomech.tools.static_optimization import static_optimization
from biomech.io.storage import Table, read_storage
from biomech.model.named_models import bundled_model_dir
from conftest import DATA, ROOT

OSIM = {None: DATA / "gait2392" / "gait2392_thelen2003muscle.osim",
        "subject01": DATA / "gait2392" / "subject01_simbody.osim"}
SAGITTAL = ("pelvis_tilt", "pelvis_tx", "pelvis_ty", "hip_flexion_r", "knee_angle_r", "ankle_angle_r",
            "hip_flexion_l", "knee_angle_l", "ankle_angle_l", "lumbar_extension")
WALK = (DATA / "gait2392/subject01_walk1_ik.mot", DATA / "gait2392/subject01_walk1_grf.xml")
POSE_TOL = MTU_TOL = 1e-10
ID_TOL = 1e-8


@lru_cache(maxsize=None)
def bundled(name, subject=None):
    return bm.load_model(name, variant=subject)


@lru_cache(maxsize=None)
def osim(subject=None):
    return bm.load_model(OSIM[subject])


def random_states(model, n=25, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = model.coord_range.T
    q = rng.uniform(lo, hi, (n, model.nq))
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)


def test_committed_models_are_what_the_converter_makes(capsys):
    spec = importlib.util.spec_from_file_location("make_bundled_models", ROOT / "scripts" / "make_bundled_models.py")
    script = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(script)
    assert script.main(["--check"]) == 0, capsys.readouterr().out


@pytest.mark.parametrize("subject", [None, "subject01"])
def test_loads_by_name_with_43_muscles_per_leg(subject):
    model = bundled("lowerlimb43", subject)
    names = list(model.muscles.names)
    trunk = {"ercspn_r", "ercspn_l", "intobl_r", "intobl_l", "extobl_r", "extobl_l"}
    legs = [n for n in names if n not in trunk]
    assert model.nq == 23 and model.nm == 92 and trunk <= set(names)
    assert sum(n.endswith("_r") for n in legs) == 43 and sum(n.endswith("_l") for n in legs) == 43
    assert set(model.muscles.params.osim_class) == {"Thelen2003Muscle"}
    assert model.total_mass == pytest.approx(osim(subject).total_mass, abs=1e-12)
    assert len(model.marker_names) == (39 if subject else 0)
    assert model.source.startswith(str(bundled_model_dir("lowerlimb43", subject)))
    two_d = bundled("lowerlimb43-2d", subject)
    assert two_d.coord_names == SAGITTAL and two_d.muscles.names == model.muscles.names
    side = json.loads(next(bundled_model_dir("lowerlimb43-2d", subject).glob("*.sidecar.json")).read_text())
    assert set(side["locked_coordinates"]) == set(model.coord_names) - set(SAGITTAL)


def test_unknown_names_and_variants_are_model_errors():
    with pytest.raises(ModelError, match="has no variant 'subject99'"):
        bm.load_model("lowerlimb43", variant="subject99")
    with pytest.raises(ModelError, match="neither a bundled model"):
        bm.load_model("lowerlimb44")
    with pytest.raises(ModelError, match="only selects a variant"):
        bm.load_model(OSIM[None], subject="subject01")


@pytest.mark.parametrize("subject", [None, "subject01"])
def test_equal_to_the_osim_on_random_states(subject):
    a, b = osim(subject), bundled("lowerlimb43", subject)
    q, v, acc = random_states(a)
    (pa, ra), (pb, rb) = bm.body_poses(a, q), bm.body_poses(b, q)
    ga, gb = bm.muscle_geometry(a, q, v), bm.muscle_geometry(b, q, v)
    ida, idb = bm.generalized_forces(a, q, v, acc), bm.generalized_forces(b, q, v, acc)
    errs = (np.abs(pa - pb).max(), np.abs(ra - rb).max(), np.abs(ga.lengths - gb.lengths).max(),
            np.abs(ga.moment_arms - gb.moment_arms).max(), np.abs(ida - idb).max())
    print(f"lowerlimb43 {subject or 'generic'} vs .osim: pose {errs[0]:.1e} {errs[1]:.1e}, lengths {errs[2]:.1e}, "
          f"moment arms {errs[3]:.1e}, ID {errs[4]:.1e}")
    assert max(errs[:2]) < POSE_TOL and max(errs[2:4]) < MTU_TOL and errs[4] < ID_TOL


def test_equal_to_the_osim_on_the_walk():
    a, b = osim("subject01"), bundled("lowerlimb43", "subject01")
    ra = bm.inverse_dynamics(a, *WALK, t0=0.5, t1=2.0, lowpass=6.0)
    rb = bm.inverse_dynamics(b, *WALK, t0=0.5, t1=2.0, lowpass=6.0)
    q = rb.kinematics.q
    (pa, _), (pb, _) = bm.body_poses(a, q), bm.body_poses(b, q)
    ga, gb = bm.muscle_geometry(a, q), bm.muscle_geometry(b, q)
    errs = (np.abs(pa - pb).max(), np.abs(ga.lengths - gb.lengths).max(), np.abs(ga.moment_arms - gb.moment_arms).max(),
            np.abs(ra.tau - rb.tau).max(), np.abs(bm.marker_positions(a, q) - bm.marker_positions(b, q)).max())
    print(f"walk, {q.shape[0]} frames: pose {errs[0]:.1e}, lengths {errs[1]:.1e}, moment arms {errs[2]:.1e}, "
          f"ID {errs[3]:.1e}, markers {errs[4]:.1e}")
    assert errs[0] < POSE_TOL and errs[4] < POSE_TOL and max(errs[1:3]) < MTU_TOL and errs[3] < ID_TOL
    # and OpenSim's InverseDynamicsTool on the same trial (tests/reference/make_inverse_dynamics.py)
    ref = read_storage(ROOT / "tests/reference/data/id_gait2392_walk.sto")
    worst = max(np.sqrt(np.mean((ref.column(lab) - rb.tau[:, i]) ** 2)) for i, lab in enumerate(rb.labels))
    assert worst < 1e-6


def _embed(two_d, three_d, q, v, a):
    """3D states with the 2D coordinates from q, v, a and the others at their defaults, at rest."""
    idx = [three_d.coord_index(c) for c in two_d.coord_names]
    n = q.shape[0]
    Q = np.tile(three_d.coord_default, (n, 1))
    V, A = np.zeros((n, three_d.nq)), np.zeros((n, three_d.nq))
    Q[:, idx], V[:, idx], A[:, idx] = q, v, a
    return Q, V, A, idx


@pytest.mark.parametrize("subject", [None, "subject01"])
def test_2d_equals_3d_with_locked_coordinates_at_defaults(subject):
    m2, m3 = bundled("lowerlimb43-2d", subject), osim(subject)
    q, v, acc = random_states(m2, seed=2)
    Q, V, A, idx = _embed(m2, m3, q, v, acc)
    (p3, r3), (p2, r2) = bm.body_poses(m3, Q), bm.body_poses(m2, q)
    g3, g2 = bm.muscle_geometry(m3, Q, V), bm.muscle_geometry(m2, q, v)
    t3, t2 = bm.generalized_forces(m3, Q, V, A), bm.generalized_forces(m2, q, v, acc)
    errs = (np.abs(p3 - p2).max(), np.abs(r3 - r2).max(), np.abs(g3.lengths - g2.lengths).max(),
            np.abs(g3.moment_arms[:, :, idx] - g2.moment_arms).max(), np.abs(t3[:, idx] - t2).max())
    print(f"2D vs 3D ({subject or 'generic'}): pose {errs[0]:.1e} {errs[1]:.1e}, lengths {errs[2]:.1e}, "
          f"moment arms {errs[3]:.1e}, ID {errs[4]:.1e}")
    assert max(errs[:2]) < POSE_TOL and max(errs[2:4]) < MTU_TOL and errs[4] < ID_TOL


def _walk_with_locked_at_defaults(m2, m3):
    t = read_storage(WALK[0])
    data = t.data.copy()
    for c, name in enumerate(m3.coord_names):
        if name not in m2.coord_names:
            value = m3.coord_default[c]
            data[:, t.index(name)] = np.rad2deg(value) if t.in_degrees and m3.coord_motion[c] == "rotational" else value
    return Table(None, "walk, 2D", t.time, t.labels, data, t.in_degrees)


def test_2d_equals_3d_on_the_walk():
    m2, m3 = bundled("lowerlimb43-2d", "subject01"), osim("subject01")
    r2 = bm.inverse_dynamics(m2, WALK[0], WALK[1], t0=0.5, t1=2.0, lowpass=6.0)  # the 3D IK file, extra columns ignored
    r3 = bm.inverse_dynamics(m3, _walk_with_locked_at_defaults(m2, m3), WALK[1], t0=0.5, t1=2.0, lowpass=6.0)
    idx = [m3.coord_index(c) for c in m2.coord_names]
    assert r2.labels == tuple(r3.labels[i] for i in idx) and r2.tau.shape == (91, 10)
    Q, V, _, _ = _embed(m2, m3, r2.kinematics.q, r2.kinematics.v, r2.kinematics.a)
    np.testing.assert_allclose(r3.kinematics.q, Q, atol=1e-12)
    g3, g2 = bm.muscle_geometry(m3, Q, V), bm.muscle_geometry(m2, r2.kinematics.q, r2.kinematics.v)
    errs = (np.abs(bm.body_poses(m3, Q)[0] - bm.body_poses(m2, r2.kinematics.q)[0]).max(),
            np.abs(g3.lengths - g2.lengths).max(), np.abs(g3.moment_arms[:, :, idx] - g2.moment_arms).max(),
            np.abs(r3.tau[:, idx] - r2.tau).max())
    print(f"2D vs 3D on the walk: pose {errs[0]:.1e}, lengths {errs[1]:.1e}, moment arms {errs[2]:.1e}, ID {errs[3]:.1e}")
    assert errs[0] < POSE_TOL and max(errs[1:3]) < MTU_TOL and errs[3] < ID_TOL


def test_2d_static_optimization_runs_on_the_walk():
    m2 = bundled("lowerlimb43-2d", "subject01")
    assert list(free_coordinates(m2)) == list(range(10))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        so = static_optimization(m2, WALK[0], WALK[1], t0=0.6, t1=0.9, lowpass=6.0, reserves=100.0)
    assert so.activation.shape == (so.time.size, 92)
    assert np.all(so.status == "optimal")
    assert so.violation.max() < 1e-6
    assert np.all((so.activation >= 0.01 - 1e-9) & (so.activation <= 1 + 1e-9))


def test_2d_forward_dynamics_equals_3d_with_locked_coordinates_at_rest():
    """What a forward simulation needs: the mass matrix M = J^T M_pin J of the 2D model is the 3D
    one restricted to the sagittal coordinates (locked ones at their defaults), so with the
    bias forces (inverse dynamics at zero acceleration, tested above) the accelerations agree."""
    import pinocchio as pin

    m2, m3 = bundled("lowerlimb43-2d", "subject01"), osim("subject01")
    q, v, acc = random_states(m2, n=5, seed=4)
    Q, V, _, idx = _embed(m2, m3, q, v, acc)
    worst_m, worst_a = 0.0, 0.0
    for k in range(q.shape[0]):
        mats = []
        for model, x in ((m2, q[k]), (m3, Q[k])):
            J = model.cmap.jacobian(x)
            M = pin.crba(model.pin, model.data(), model.cmap.q_pin(x))
            M = np.triu(M) + np.triu(M, 1).T  # older Pinocchio fills the upper triangle only
            mats.append(J.T @ M @ J)
        M2, M3 = mats
        worst_m = max(worst_m, np.abs(M2 - M3[np.ix_(idx, idx)]).max())
        tau = np.random.default_rng(k).normal(size=m2.nq) * 10
        b2 = bm.generalized_forces(m2, q[k], v[k], np.zeros(m2.nq))
        a2 = np.linalg.solve(M2, tau - b2)
        b3 = bm.generalized_forces(m3, Q[k], V[k], np.zeros(m3.nq))[idx]
        a3 = np.linalg.solve(M3[np.ix_(idx, idx)], tau - b3)
        worst_a = max(worst_a, np.abs(a2 - a3).max())
    print(f"2D vs 3D: mass matrix {worst_m:.1e}, accelerations {worst_a:.1e}")
    assert worst_m < 1e-10 and worst_a < 1e-8


@pytest.mark.parametrize("name", ["lowerlimb43", "lowerlimb43-2d"])
@pytest.mark.parametrize("subject", [None, "subject01"])
def test_bundled_urdf_is_valid_for_yourdfpy_and_pinocchio(name, subject):
    import logging

    import pinocchio as pin
    import yourdfpy

    urdf = next(bundled_model_dir(name, subject).glob("*.urdf"))
    records = []
    handler = logging.Handler(level=logging.WARNING)
    handler.emit = records.append
    logging.getLogger("yourdfpy").addHandler(handler)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            robot = yourdfpy.URDF.load(str(urdf), load_meshes=False, build_collision_scene_graph=False)
            assert robot.validate(), robot._errors
    finally:
        logging.getLogger("yourdfpy").removeHandler(handler)
    assert not records, [r.getMessage() for r in records]
    pu = pin.buildModelFromUrdf(str(urdf))
    model = bundled(name, subject)
    assert sorted(pu.names[1:]) == sorted(model.pin.names[1:])
    assert abs(sum(I.mass for I in pu.inertias) - osim(subject).total_mass) < 1e-12
    d = pu.createData()
    P, _ = bm.body_poses(model, np.zeros(model.nq))
    qp = model.cmap.q_pin(np.zeros(model.nq))
    qu = np.zeros(pu.nq)
    for n in model.pin.names[1:]:
        qu[pu.joints[pu.getJointId(n)].idx_q] = qp[model.pin.joints[model.pin.getJointId(n)].idx_q]
    pin.framesForwardKinematics(pu, d, qu)
    for b, body in enumerate(model.body_names):
        np.testing.assert_allclose(d.oMf[pu.getFrameId(body)].translation, P[b], atol=1e-12)
