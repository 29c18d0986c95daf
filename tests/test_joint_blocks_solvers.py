"""The solvers on models with multi-coordinate joints (ConstantCurvatureJoint, EllipsoidJoint,
ScapulothoracicJoint: the JA1 spine model has three ConstantCurvatureJoints and two
ScapulothoracicJoints). References: identities and finite differences (IK: marker Jacobians,
the Newton Hessian, markers from known poses; forward: the free passive skeleton conserves its
energy), and the equations of static optimization on the JA1 sprint."""
from __future__ import annotations

import dataclasses
import functools
import re

import numpy as np
import pinocchio as pin
import pytest

from biomech.forward.controls import Controls
from biomech.forward.dynamics import ForwardModel
from biomech.forward.integrate import integrate
from biomech.inverse import kinematics as ik
from biomech.inverse.dynamics import generalized_forces
from biomech.inverse.kinematics import marker_jacobians
from biomech.io.ik_setup import CoordinateTask, IKTaskSet, MarkerTask
from biomech.io.trc import read_trc
from biomech.model.actuators import reserve_actuators
from biomech.model.kinematics import marker_positions
from biomech.muscle.geometry import minimum_fiber_length
from biomech.tools.inverse_dynamics import inverse_dynamics
from biomech.tools.static_optimization import static_optimization
from biomech.tools.inverse_kinematics import inverse_kinematics
from biomech.tools.load import load_model
from conftest import DATA, REF, reference
from test_inverse_kinematics import smooth_poses, table_from_poses

SPRINT = DATA / "c3d-sprinter"


@functools.lru_cache(maxsize=None)
def spine(muscles: bool = False):
    return load_model(SPRINT / "JA1_withspine_optimized.osim", muscles=muscles)


def _block_coords(model):
    return [int(c) for b in model.cmap.blocks for c in b.coords]


# ----------------------------------------------------------------------------- IK


def test_spine_marker_jacobians_match_finite_differences():
    model = spine()
    assert len(model.cmap.blocks) == 5
    q = smooth_poses(model, 1, seed=3)[0]
    J = marker_jacobians(model, q)
    h = 1e-6
    fd = np.empty_like(J)
    for c in range(model.nq):
        e = np.zeros(model.nq)
        e[c] = h
        fd[:, :, c] = (marker_positions(model, q + e) - marker_positions(model, q - e)) / (2 * h)
    assert np.abs(J[..., _block_coords(model)]).max() > 0.1  # the spine and scapulae move markers
    assert np.abs(J - fd).max() < 1e-8


def test_spine_newton_hessian_matches_finite_differences():
    """The exact Hessian with the blocks' curvature (sum_k g_k d2 phi_k / dq dq) against central
    differences of the gradient J'r, with the walker knees' couplers active."""
    model = spine()
    rng = np.random.default_rng(7)
    nmk = len(model.marker_names)
    prob = ik._Problem(model, list(range(nmk)), [0, 1], [10.0, 5.0], "none")
    x = model.default_q()[prob.free] + rng.normal(0.0, 0.2, prob.nf)
    obs = prob.pose(x)[1] + rng.normal(0.0, 0.05, (nmk, 3))
    sw = np.sqrt(rng.uniform(0.1, 1.0, nmk))
    target = np.array([0.1, -0.2])
    fw = prob.frame_weights(sw)

    def grad(x):
        ev = prob.evaluate(x, obs, sw, fw, target)
        return ev["J"].T @ ev["r"]

    ev = prob.evaluate(x, obs, sw, fw, target)
    H = ev["J"].T @ ev["J"] + prob.second_order(ev)
    h = 1e-6
    fd = np.column_stack([(grad(x + e) - grad(x - e)) / (2 * h) for e in np.eye(prob.nf) * h])
    assert np.abs(H - fd).max() < 1e-7 * max(1.0, np.abs(H).max())


def test_spine_markers_from_known_poses_are_recovered():
    """Markers from known poses (forward kinematics) give the poses back to 1e-8 rad / m,
    spine and scapula coordinates included. The torso markers leave one combination of the
    lumbar and thoracic rotations unseen (the marker Jacobian has rank nq - 1 there), so one
    coordinate task holds thorax_twist at its true value, as a lab's setup would."""
    model = spine()
    q_true = smooth_poses(model, 6, seed=11)
    c = model.coord_index("thorax_twist")
    q_true[:, c] = 0.1
    tasks = IKTaskSet(coordinate_tasks=(CoordinateTask("thorax_twist", 1.0, "manual_value", 0.1),))
    res = inverse_kinematics(model, table_from_poses(model, q_true), tasks)
    assert res.converged.all()
    assert np.abs(res.q - q_true).max() < 1e-8
    assert np.abs(res.q - q_true)[:, _block_coords(model)].max() < 1e-8
    assert res.marker_error_max.max() < 1e-8
    moved = [k for k in _block_coords(model) if k != c]
    assert np.ptp(q_true[:, moved], axis=0).min() > 0.005  # the blocks did move


# ----------------------------------------------------------------------------- muscles over the blocks


TEST_MUSCLES = {  # the JA1 muscles are leg muscles: these three cross the spine, scapula and neck blocks
    "erector_test": [("pelvis", -0.12, 0.05, 0.03), ("lumbar_body", -0.08, 0.05, 0.03), ("thorax", -0.09, 0.12, 0.03)],
    "trap_test": [("thorax", -0.06, 0.3, 0.0), ("scapula_r", -0.05, 0.0, -0.05), ("humerus_r", 0.01, -0.05, 0.0)],
    "neck_test": [("thorax", -0.05, 0.35, 0.02), ("head", -0.03, 0.05, 0.02)],
}


@pytest.fixture(scope="module")
def spine_muscles(tmp_path_factory):
    """The JA1 spine model with three more Millard muscles (copies of addbrev_r with new
    straight paths) that cross the lumbar, thoracic, neck and scapulothoracic joints."""
    src = (SPRINT / "JA1_withspine_optimized.osim").read_text()
    start = src.index('<Millard2012EquilibriumMuscle name="addbrev_r">')
    end = src.index("</Millard2012EquilibriumMuscle>", start) + len("</Millard2012EquilibriumMuscle>")
    extra = []
    for name, points in TEST_MUSCLES.items():
        pts = "".join(f'<PathPoint name="{name}-P{i}"><socket_parent_frame>/bodyset/{b}</socket_parent_frame>'
                      f"<location>{x} {y} {z}</location></PathPoint>" for i, (b, x, y, z) in enumerate(points))
        path = f'<GeometryPath name="geometrypath"><PathPointSet><objects>{pts}</objects></PathPointSet></GeometryPath>'
        m = re.sub(r"<GeometryPath.*</GeometryPath>", path, src[start:end], flags=re.S)
        extra.append(m.replace('name="addbrev_r"', f'name="{name}"', 1))
    out = tmp_path_factory.mktemp("spine") / "JA1_withspine_test_muscles.osim"
    out.write_text(src[:end] + "".join(extra) + src[end:])
    return load_model(out)


def test_moment_arms_about_block_coordinates_are_minus_dl_dq(spine_muscles):
    """Batched moment arms about the spine and scapula coordinates (``r_pin G_b``) against central
    differences of the MTU lengths."""
    model = spine_muscles
    q = smooth_poses(model, 5, seed=2)
    geo = model.muscles.paths.evaluate(model, q)
    h = 1e-6
    fd = np.empty_like(geo.moment_arms)
    for c in range(model.nq):
        e = np.zeros(model.nq)
        e[c] = h
        fd[:, :, c] = -(model.muscles.paths.evaluate(model, q + e).lengths
                        - model.muscles.paths.evaluate(model, q - e).lengths) / (2 * h)
    idx = [model.muscles.names.index(n) for n in TEST_MUSCLES]
    blocks = _block_coords(model)
    assert (np.abs(geo.moment_arms[:, idx][:, :, blocks]).max(axis=(0, 1)) > 0.003).sum() >= 12
    assert np.abs(geo.moment_arms - fd).max() < 1e-9


def test_forward_moment_arms_at_a_state_are_the_batched_ones(spine_muscles):
    """The forward model's moment arms in the free coordinates (one state, the caller's
    kinematics, the blocks' rows of H) equal the batched moment arms times dq/dz."""
    model = spine_muscles
    rng = np.random.default_rng(4)
    q = model.apply_couplers(model.default_q() + 0.1 * rng.normal(size=model.nq))
    fm = ForwardModel(model, q_fixed=q, locked=[])
    ev = fm.evaluate(0.0, fm.initial_state(q, rng.normal(size=model.nq)))
    geo = model.muscles.paths.evaluate(model, ev.cs.q)
    idx = [model.muscles.names.index(n) for n in TEST_MUSCLES]
    assert np.abs(ev.R[idx]).max() > 0.05
    assert np.abs(ev.R - geo.moment_arms @ fm.coords.G(ev.cs)).max() < 1e-12
    assert np.abs(ev.lengths - geo.lengths).max() < 1e-12


# ----------------------------------------------------------------------------- forward


def test_spine_skeleton_conserves_energy():
    """The free passive JA1 spine skeleton (gravity, no forces) over 0.3 s: total energy
    constant to 1e-8 relative while the kinetic energy changes by hundreds of J and every
    spine and scapula coordinate moves."""
    model = spine()
    rng = np.random.default_rng(3)
    q = model.apply_couplers(model.default_q() + 0.1 * rng.normal(size=model.nq))
    fm = ForwardModel(model, q_fixed=q, locked=[], model_forces=False)
    res = integrate(fm, fm.initial_state(q, rng.normal(size=model.nq)), 0.0, 0.3, method="DOP853",
                    rtol=1e-12, atol=1e-13, t_eval=np.linspace(0, 0.3, 7))
    d = fm.pm.createData()
    energy, kinetic = [], []
    for x in res.x:
        cs = fm.coords.state(x[fm.layout.z], x[fm.layout.w])
        kinetic.append(pin.computeKineticEnergy(fm.pm, d, cs.q_pin, cs.v_pin))
        energy.append(kinetic[-1] + pin.computePotentialEnergy(fm.pm, d, cs.q_pin))
    energy = np.array(energy)
    print(f"JA1 spine: energy drift {np.abs(energy - energy[0]).max() / abs(energy[0]):.1e} relative, "
          f"kinetic energy range {np.ptp(kinetic):.0f} J")
    assert np.ptp(kinetic) > 100.0
    free = list(fm.coords.index)
    assert np.ptp(res.x[:, fm.layout.z][:, [free.index(c) for c in _block_coords(model)]], axis=0).min() > 0.02
    assert np.abs(energy - energy[0]).max() < 1e-8 * abs(energy[0])


def test_spine_inverse_of_forward_is_the_applied_force():
    """ID(FD(tau)) = tau through the blocks' rows of the coordinate map (exact speeds)."""
    model = spine()
    rng = np.random.default_rng(5)
    q = model.apply_couplers(model.default_q() + 0.1 * rng.normal(size=model.nq))
    fm0 = ForwardModel(model, q_fixed=q, locked=[], model_forces=False)
    acts = reserve_actuators(model, optimal_force=1.0, coordinates=list(fm0.coords.names))
    tau = rng.normal(scale=20.0, size=acts.n)
    fm = ForwardModel(model, Controls.constant(acts.names, tau), q_fixed=q, locked=[], actuators=acts,
                      model_forces=False)
    ev = fm.evaluate(0.0, fm.initial_state(q, rng.normal(size=model.nq)))
    a = fm.coords.accelerations(ev.cs, ev.xdot[fm.layout.w])
    tau_id = generalized_forces(model, ev.cs.q, ev.cs.v, a)
    applied = np.zeros(model.nq)
    applied[[a_.coordinate for a_ in acts.actuators]] = tau
    G = fm.coords.G(ev.cs)
    np.testing.assert_allclose(G.T @ tau_id, G.T @ applied, atol=1e-9 * (1 + np.abs(tau).max()))


# ----------------------------------------------------------------------------- static optimization

STANCE = (0.348, 0.468)  # the first right stance of the sprint (plate 2 above 20 N)


def _sprint_so(tendon, t1=STANCE[1]):
    model = spine(muscles=True)
    return model, static_optimization(model, SPRINT / "JA1Gait35_ik_withspine.mot",
                                      SPRINT / "JA1Gait35_external_forces.xml", reserves=10.0, tendon=tendon,
                                      t0=STANCE[0], t1=t1, lowpass=6.0)


def _equation_residual(res):
    """max |tau_ID - R^T F - T u| (n,) N m on the coordinates with an equation, from the reported
    forces and controls and the frames' moment arms and actuator columns."""
    d = res.details
    r = (d.tau_id - np.einsum("nmq,nm->nq", d.moment_arms, res.muscle_force)
         - np.einsum("nqa,na->nq", d.actuator_columns, res.controls))
    return np.abs(r[:, d.free]).max(axis=1)


@pytest.mark.parametrize("tendon", ["rigid", "fully-activated"])
def test_sprint_stance_on_the_spine_model(tendon):
    """JA1_withspine over the first stance (31 frames): every frame optimal, the equations
    satisfied to 1e-6 N m (the fully activated one recomputed from its forces and controls)."""
    model, res = _sprint_so(tendon)
    assert res.time.size == 31
    assert (res.status == "optimal").all()
    assert res.violation.max() < 1e-6
    if tendon == "fully-activated":
        assert _equation_residual(res).max() < 1e-6
        # the frames' MTU lengths are the geometry's at the coordinates of a separate inverse
        # dynamics run (the tendon formulations do not clamp coordinates to their ranges)
        id_ = inverse_dynamics(model, SPRINT / "JA1Gait35_ik_withspine.mot",
                               SPRINT / "JA1Gait35_external_forces.xml", lowpass=6.0)
        q = id_.kinematics.q[np.searchsorted(id_.time, res.time - 1e-9)]
        assert np.abs(res.details.mtu_length - model.muscles.paths.evaluate(model, q).lengths).max() < 1e-12
    assert np.all((res.activation >= 0) & (res.activation <= 1 + 1e-9))


def test_sprint_compliant_on_the_spine_model():
    """The compliant formulation runs on the spine model (13 frames of the stance): its optimal
    frames satisfy the equations to 1e-6 N m, and every frame it flags has a Millard muscle
    whose fiber is at its minimum length with a slack tendon (a(F) of a clamped fiber, the
    muscle model's limitation, not the joints': the same happens on JA1_optimized)."""
    model, res = _sprint_so("compliant", t1=0.396)
    assert res.time.size == 13
    ok = res.status == "optimal"
    assert ok.any()
    assert _equation_residual(res)[ok].max() < 1e-6
    d = res.details
    p = model.muscles.params
    clamped = ((d.fiber_length <= 1.02 * minimum_fiber_length(p))
               & (d.tendon_force < 0.01 * np.asarray(p.max_isometric_force))).any(axis=1)
    print(f"JA1 spine compliant: {(~ok).sum()} of {ok.size} frames flagged, "
          f"{(clamped & ~ok).sum()} with a clamped fiber on a slack tendon")
    assert np.all(clamped[~ok])


def test_passive_motion_through_scapulothoracic_and_ellipsoid_joints_matches_opensim():
    """OpenSim 4.6's Manager (tests/reference/make_forward_blocks.py) on the joint test chain,
    ConstantCurvatureJoint locked, the ScapulothoracicJoint's and EllipsoidJoint's seven
    coordinates free, 0.4 s: the same coordinates and their time derivatives. (OpenSim's
    speeds of these joints are angular velocities; its qdot, their time derivatives, start ours.)"""
    ref = reference("forward_blocks.npz")
    model = load_model(REF / "joints_test_model.osim")
    order = [list(ref["coord_names"]).index(n) for n in model.coord_names]
    q, qdot = ref["q"][:, order], ref["qdot"][:, order]
    fm = ForwardModel(model, q_fixed=q[0], locked=ref["locked"].tolist())
    res = integrate(fm, fm.initial_state(q[0], qdot[0]), 0.0, float(ref["time"][-1]), method="DOP853",
                    rtol=1e-12, atol=1e-13, t_eval=ref["time"])
    free = fm.coords.index
    assert free.size == 7 and np.ptp(q[:, free], axis=0).min() > 0.4
    dq = np.abs(res.x[:, fm.layout.z] - q[:, free]).max()
    dv = np.abs(res.x[:, fm.layout.w] - qdot[:, free]).max()
    print(f"forward vs OpenSim Manager: |dq| {dq:.1e} rad, |dqdot| {dv:.1e} rad/s over 0.4 s")
    assert dq < 1e-9
    assert dv < 1e-8


def test_sprint_trunk_ik_against_opensim():
    """OpenSim 4.6's InverseKinematicsSolver on the sprint's trunk (tests/reference/make_ik_spine.py:
    pelvis and the three ConstantCurvatureJoints free, the setup's trunk markers, thorax_twist
    held by a task; the trial has 6 of those markers). At OpenSim's solution the model's markers
    are OpenSim's (our marker RMS equals its own to 1e-9 m); biomech's IK reaches a lower cost in
    every frame, and started from OpenSim's first-frame solution it reaches the same minimum as
    from the default pose: OpenSim's assembler stops short of it (its cost is about 1.5x)."""
    ref = reference("ik_ja1spine.npz")
    model = spine()
    trunk = np.array([n.startswith(("pelvis_", "lumbar_", "thorax_", "head_")) for n in model.coord_names])
    model = dataclasses.replace(model, coord_locked=np.asarray(model.coord_locked) | ~trunk)
    trc = read_trc(SPRINT / "JA1Gait35.trc")
    tasks = IKTaskSet(marker_tasks=tuple(MarkerTask(n, float(w)) for n, w in zip(ref["markers"], ref["weights"])),
                      coordinate_tasks=(CoordinateTask("thorax_twist", 1.0, "default_value"),))
    with pytest.warns(UserWarning, match="CHIN"):  # 15 of the 21 trunk markers are not in the trial
        res = inverse_kinematics(model, trc, tasks, t0=0.348, t1=0.372, tol=1e-10)
    assert res.converged.all() and np.abs(res.time - ref["time"]).max() < 1e-12
    q_ref = ref["q"][:, [list(ref["coord_names"]).index(n) for n in model.coord_names]]
    names = [n for n in ref["markers"] if n in trc.marker_names]
    w = np.array([ref["weights"][list(ref["markers"]).index(n)] for n in names])
    rows = [int(np.argmin(np.abs(trc.time - t))) for t in res.time]
    obs = trc.xyz[rows][:, [trc.marker_names.index(n) for n in names]]
    twist = model.coord_index("thorax_twist")

    def cost_and_rms(q):
        e = np.sum((marker_positions(model, q)[:, [model.marker_names.index(n) for n in names]] - obs) ** 2, axis=2)
        return 0.5 * (e @ w) / w.sum() + 0.5 * q[:, twist] ** 2, np.sqrt(e.mean(axis=1))

    c_ours, rms_ours = cost_and_rms(res.q)
    c_osim, rms_osim = cost_and_rms(q_ref)
    print(f"JA1 trunk IK: marker RMS ours {rms_ours.min() * 1e3:.1f}-{rms_ours.max() * 1e3:.1f} mm, OpenSim "
          f"{rms_osim.min() * 1e3:.1f}-{rms_osim.max() * 1e3:.1f} mm; cost ratio {np.min(c_osim / c_ours):.2f}-"
          f"{np.max(c_osim / c_ours):.2f}")
    assert len(names) == 6
    assert np.abs(rms_osim - ref["marker_error_rms"]).max() < 1e-9
    assert np.all(c_ours <= c_osim)
    with pytest.warns(UserWarning, match="CHIN"):
        again = inverse_kinematics(model, trc, tasks, t0=0.348, t1=0.348, q0=q_ref[0], tol=1e-10)
    assert abs(cost_and_rms(again.q)[0][0] - c_ours[0]) < 1e-9 * c_ours[0]


def test_opensim_speeds_of_ellipsoid_joints_and_states_files(tmp_path):
    """OpenSim's speeds of the ScapulothoracicJoint's and EllipsoidJoint's rotations are angular
    velocities (Simbody: qdot = E(q)^-1 u), the ConstantCurvatureJoint's and the winging's are
    rates: our map turns OpenSim's u into its getQDot along the Manager's trajectory; the states
    file a simulation writes holds OpenSim's u, and reading it back starts from the same rates."""
    ref = reference("forward_blocks.npz")
    model = load_model(REF / "joints_test_model.osim")
    order = [list(ref["coord_names"]).index(n) for n in model.coord_names]
    q, qdot, u = ref["q"][:, order], ref["qdot"][:, order], ref["u"][:, order]
    assert np.abs(u - qdot).max() > 0.5  # the two differ
    np.testing.assert_allclose(model.cmap.rates_from_opensim_speeds(q, u), qdot, rtol=0, atol=1e-12)
    np.testing.assert_allclose(model.cmap.opensim_speeds(q, qdot), u, rtol=0, atol=1e-12)
    from biomech.forward.simulation import simulate
    from biomech.forward.state import initial_values_from_table
    from biomech.io.storage import read_storage

    res = simulate(model, initial_state={"q": q[0], "v": qdot[0]}, t1=0.02, locked=ref["locked"].tolist(),
                   method="DOP853", rtol=1e-10, atol=1e-12)
    states = read_storage(res.write_files(tmp_path)["states"])
    k = states.time.size - 1
    speeds = [states.labels.index(f"/jointset/{j}/{c}/speed") for c, j in zip(model.coord_names, model.coord_joint)]
    np.testing.assert_allclose(states.data[k, speeds], model.cmap.opensim_speeds(res.q[k], res.u[k]), atol=1e-12)
    q_back, v_back = initial_values_from_table(model, states, float(states.time[k]))[:2]
    np.testing.assert_allclose(v_back, res.u[k], atol=1e-9)


def test_removing_a_block_coordinate_is_refused_clearly():
    """``lock_coordinates`` (the convert tool's reduced variants) folds a locked coordinate
    into constant transform axes; a multi-coordinate joint's pose needs all of its coordinates,
    so removing one is a ModelError naming the joint (OpenSim's <locked> flag keeps working:
    see the forward test above, with the ConstantCurvatureJoint locked)."""
    from biomech.errors import ModelError
    from biomech.io.osim import read_osim
    from biomech.model.lock import lock_coordinates

    spec = read_osim(SPRINT / "JA1_withspine_optimized.osim")
    with pytest.raises(ModelError, match="'lumbar'.*ConstantCurvatureJoint"):
        lock_coordinates(spec, {"lumbar_twist": 0.0})
    assert lock_coordinates(spec, {"mtp_angle_r": 0.0})[2] == {"mtp_angle_r": 0.0}


def test_fully_activated_with_muscles_over_the_spine(spine_muscles):
    """The fully-activated formulation with muscles that cross the spine and scapula blocks
    (their moment arms r_pin G_b in the equations): 9 frames optimal, the equations kept to
    1e-6 N m on every coordinate, the block coordinates' included."""
    model = spine_muscles
    res = static_optimization(model, SPRINT / "JA1Gait35_ik_withspine.mot", SPRINT / "JA1Gait35_external_forces.xml",
                              reserves=10.0, tendon="fully-activated", t0=STANCE[0], t1=0.38, lowpass=6.0)
    assert res.time.size == 9 and (res.status == "optimal").all()
    assert _equation_residual(res).max() < 1e-6
    idx = [model.muscles.names.index(n) for n in TEST_MUSCLES]
    R = res.details.moment_arms[:, idx][:, :, _block_coords(model)]
    assert (np.abs(R).max(axis=(0, 1)) > 0.002).sum() == 12  # lumbar, thoracic, neck, right scapula
    assert res.muscle_force[:, idx].max() > 1.0  # they pull
