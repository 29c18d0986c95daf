"""Forward dynamics against identities: energy conservation, ID(FD(tau)) = tau, passive
dynamics, and the fast evaluators against the reference implementations they replace."""
import numpy as np
import pinocchio as pin
import pytest

import biomech as bm
from biomech.forward.coordinates import FreeCoordinates
from biomech.forward.dynamics import ForwardModel
from biomech.io.external_loads import read_external_loads
from biomech.path.function_bank import FunctionBank
from biomech.forward.integrate import integrate
from biomech.forward.linear_solve import BlockLU
from biomech.forward.muscle_paths import PathEvaluator
from biomech.forward.muscles import MuscleDynamics
from biomech.model.actuators import reserve_actuators
from biomech.inverse.dynamics import generalized_forces
from biomech.muscle import tendon as mtu
from biomech.muscle.curves_thelen2003 import passive_force_length
from biomech.muscle.geometry import fiber_length_from_along_tendon, pennation_angle
from conftest import MODELS, load

JUMPER = MODELS["gait2392"].parents[1] / "jumper" / "DynamicJumperModel.osim"


def _jumper(muscles=False):
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.load_model(JUMPER, muscles=muscles)


PENDULUM = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
<Model name="pendulum3">
  <gravity>0 -9.80665 0</gravity>
  <Ground name="ground" />
  <BodySet name="bodyset"><objects>{bodies}</objects></BodySet>
  <JointSet name="jointset"><objects>{joints}</objects></JointSet>
</Model>
</OpenSimDocument>
"""
BODY = """<Body name="link{k}"><mass>{m}</mass><mass_center>0 -0.2 0.01</mass_center>
  <inertia>0.02 0.004 0.018 0.001 0 0</inertia></Body>"""
JOINT = """<PinJoint name="j{k}">
  <socket_parent_frame>parent{k}</socket_parent_frame><socket_child_frame>child{k}</socket_child_frame>
  <coordinates><Coordinate name="q{k}"><default_value>{q0}</default_value><range>-10 10</range></Coordinate></coordinates>
  <frames>
    <PhysicalOffsetFrame name="parent{k}"><socket_parent>{parent}</socket_parent>
      <translation>{offset}</translation><orientation>{orient}</orientation></PhysicalOffsetFrame>
    <PhysicalOffsetFrame name="child{k}"><socket_parent>/bodyset/link{k}</socket_parent>
      <translation>0 0 0</translation><orientation>0 0 0</orientation></PhysicalOffsetFrame>
  </frames>
</PinJoint>"""


@pytest.fixture(scope="module")
def pendulum(tmp_path_factory):
    """A spatial three-link pendulum (pin joints about differently oriented axes)."""
    bodies = "".join(BODY.format(k=k, m=m) for k, m in zip((1, 2, 3), (1.0, 0.8, 0.5)))
    joints = "".join(JOINT.format(k=k, q0=q0, parent=parent, offset=offset, orient=orient) for k, q0, parent, offset, orient in (
        (1, 0.6, "/ground", "0 0 0", "0 0 0"), (2, -0.4, "/bodyset/link1", "0 -0.4 0", "0.7 0 0"),
        (3, 1.1, "/bodyset/link2", "0 -0.4 0", "0 0.5 0.3")))
    path = tmp_path_factory.mktemp("pendulum") / "pendulum3.osim"
    path.write_text(PENDULUM.format(bodies=bodies, joints=joints))
    return bm.load_model(path)


def _energy(fm, x):
    cs = fm.coords.state(x[fm.layout.z], x[fm.layout.w])
    d = fm.pm.createData()
    return pin.computeKineticEnergy(fm.pm, d, cs.q_pin, cs.v_pin) + pin.computePotentialEnergy(fm.pm, d, cs.q_pin)


def test_passive_pendulum_conserves_energy_over_10_s(pendulum):
    fm = ForwardModel(pendulum)
    x0 = fm.initial_state(v=np.array([1.0, -2.0, 3.0]))
    res = integrate(fm, x0, 0.0, 10.0, method="DOP853", rtol=1e-11, atol=1e-13, t_eval=np.linspace(0, 10, 51))
    E = np.array([_energy(fm, x) for x in res.x])
    kinetic = []
    for x in res.x:
        cs = fm.coords.state(x[fm.layout.z], x[fm.layout.w])
        kinetic.append(pin.computeKineticEnergy(fm.pm, fm.pm.createData(), cs.q_pin, cs.v_pin))
    swing = np.ptp(kinetic)
    drift = np.abs(E - E[0]).max()
    print(f"pendulum: energy {E[0]:.4f} J, kinetic energy range {swing:.3f} J, drift {drift:.2e} J "
          f"({drift / abs(E[0]):.2e} relative)")
    assert swing > 1.0  # it really swings
    assert drift < 1e-6 * abs(E[0])


@pytest.mark.parametrize("name", ["gait2392", "jumper"])
def test_coupled_skeletons_conserve_energy(name):
    """Free-floating skeletons through the coordinate map (gait2392's spline knee translations;
    the jumper's eight coupler constraints, eliminated)."""
    model = load("gait2392", muscles=False) if name == "gait2392" else _jumper()
    rng = np.random.default_rng(3)
    q = model.apply_couplers(model.default_q() + 0.3 * rng.normal(size=model.nq))
    fm = ForwardModel(model, q_fixed=q, locked=[], model_forces=False)
    x0 = fm.initial_state(q, rng.normal(size=model.nq))
    res = integrate(fm, x0, 0.0, 1.0, method="DOP853", rtol=1e-10, atol=1e-12, t_eval=np.linspace(0, 1, 11))
    E = np.array([_energy(fm, x) for x in res.x])
    assert np.abs(E - E[0]).max() < 1e-6 * abs(E[0])


@pytest.mark.parametrize("case", ["gait2392", "gait2392-pelvis-locked", "jumper"])
def test_inverse_of_forward_is_the_applied_force(case):
    """ID(FD(tau)) = tau: coordinate actuators apply tau on the free coordinates; the accelerations
    of forward dynamics, mapped to every user coordinate, give back tau through inverse dynamics
    (G^T tau_ID on the free coordinates: dependents' forces fold onto their independents)."""
    if case == "jumper":
        model = _jumper()
        locked = [n for n in model.coord_names if n.startswith(("subtalar", "mtp"))]
    else:
        model = load("gait2392", muscles=False)
        locked = [n for n in model.coord_names if n.startswith("pelvis")] if "locked" in case else []
    rng = np.random.default_rng(5)
    q = model.apply_couplers(model.default_q() + 0.2 * rng.normal(size=model.nq))
    acts = reserve_actuators(model, optimal_force=1.0, coordinates=[n for n in model.coord_names if n not in locked])
    from biomech.forward.controls import Controls
    tau = rng.normal(scale=20.0, size=acts.n)
    fm = ForwardModel(model, Controls.constant(acts.names, tau), q_fixed=q, locked=locked, actuators=acts,
                      model_forces=False)
    x = fm.initial_state(q, rng.normal(size=model.nq))
    ev = fm.evaluate(0.0, x)
    a = fm.coords.accelerations(ev.cs, ev.xdot[fm.layout.w])
    tau_id = generalized_forces(model, ev.cs.q, ev.cs.v, a)
    applied = np.zeros(model.nq)
    applied[[a_.coordinate for a_ in acts.actuators]] = tau
    G = fm.coords.G(ev.cs)
    np.testing.assert_allclose(G.T @ tau_id, G.T @ applied, atol=1e-8 * (1 + np.abs(tau).max()))


def test_zero_activation_rigid_tendons_give_gravity_and_passive_forces():
    """With rigid tendons and zero activation (minimum activation set to 0), the accelerations are
    those of gravity plus the muscles' passive fiber forces alone: ID(q, v, a) = R^T F_passive,
    with F_passive from Thelen's passive curve at the fiber length the MTU geometry gives."""
    import dataclasses
    model = load("gait2392")
    p = model.muscles.params.replace(minimum_activation=0.0)
    model0 = dataclasses.replace(model, muscles=dataclasses.replace(model.muscles, params=p))
    rng = np.random.default_rng(11)
    lo, hi = model.coord_range.T
    q = rng.uniform(lo + 0.2 * (hi - lo), hi - 0.2 * (hi - lo))
    v = rng.normal(scale=0.5, size=model.nq)
    fm = ForwardModel(model0, tendon="rigid", q_fixed=q, locked=[])
    x = fm.initial_state(q, v, activation=np.zeros(model.nm))
    ev = fm.evaluate(0.0, x)
    a = fm.coords.accelerations(ev.cs, ev.xdot[fm.layout.w])
    geo = bm.muscle_geometry(model, q, v)
    l_m, _ = fiber_length_from_along_tendon(p, geo.lengths - p.tendon_slack_length)
    fpe, _ = passive_force_length(l_m / p.optimal_fiber_length, p)
    F_passive = p.max_isometric_force * fpe * np.cos(pennation_angle(p, l_m))
    assert F_passive.max() > 10.0  # some muscles are stretched
    np.testing.assert_allclose(generalized_forces(model, q, v, a), geo.moment_arms.T @ F_passive, atol=1e-7)


# ---------------------------------------------------------------------------------------------
# the fast evaluators against what they replace
# ---------------------------------------------------------------------------------------------
def test_function_bank_equals_the_functions():
    fns = []
    for m in (load("gait2392"), load("laiarnold"), _jumper(muscles=True)):
        fns += list(m.cmap.functions) + [c.function for c in m.couplers]
        fns += [f for s in m.muscles.specs for pt in s.points if pt.kind == "moving" for f in pt.functions if f is not None]
    bank = FunctionBank(fns)
    rng = np.random.default_rng(0)
    for _ in range(20):
        x = rng.uniform(-3, 3, len(fns))
        v, d1, d2 = bank(x)
        ref = np.array([[f.value(x[i:i + 1])[0], f.d1(x[i:i + 1])[0], f.d2(x[i:i + 1])[0]] for i, f in enumerate(fns)])
        np.testing.assert_allclose(np.column_stack([v, d1, d2]), ref, atol=1e-12)


@pytest.mark.parametrize("name", ["gait2392", "gait10dof", "jumper"])
def test_single_state_paths_equal_muscle_geometry(name):
    model = _jumper(muscles=True) if name == "jumper" else load(name)
    pe = PathEvaluator(model)
    data = model.data()
    frames = [0] + [int(f) for f in model.body_frame_ids]
    rng = np.random.default_rng(1)
    for _ in range(10):
        q = model.apply_couplers(rng.uniform(*model.coord_range.T))
        pin.computeJointJacobians(model.pin, data, model.cmap.q_pin(q))
        pin.updateFramePlacements(model.pin, data)
        X = np.array([data.oMf[f].homogeneous for f in frames])
        lengths, r = pe.evaluate(q, X, data.J, model.cmap.jacobian(q))
        geo = bm.muscle_geometry(model, q)
        np.testing.assert_allclose(lengths, geo.lengths, atol=1e-13)
        np.testing.assert_allclose(r, geo.moment_arms, atol=1e-13)


def test_free_coordinate_moment_arms_are_minus_dl_dz():
    """With couplers eliminated the moment arms on the free coordinates are -dl/dz."""
    model = _jumper(muscles=True)
    fm = ForwardModel(model, locked=[])
    rng = np.random.default_rng(2)
    z = fm.coords.free_of(model.apply_couplers(model.default_q() + 0.1 * rng.normal(size=model.nq)))
    ev = fm.evaluate(0.0, fm.layout.pack(z, np.zeros(fm.nz), np.full(fm.layout.ns, 0.1), np.full(model.nm, 0.1)))
    h = 1e-6
    for i in range(fm.nz):
        dz = np.zeros(fm.nz)
        dz[i] = h
        lp = bm.muscle_geometry(model, fm.coords.full_q(z + dz)).lengths
        lm = bm.muscle_geometry(model, fm.coords.full_q(z - dz)).lengths
        np.testing.assert_allclose(ev.R[:, i], -(lp - lm) / (2 * h), atol=1e-7)


@pytest.mark.parametrize("tendon", ["compliant", "rigid", "fully-activated"])
def test_muscle_kernel_equals_the_muscle_layer(tendon):
    model = load("gait2392")
    p = model.muscles.params
    md = MuscleDynamics(p, tendon, min_length_transition=0.0)
    rng = np.random.default_rng(4)
    q = rng.uniform(*model.coord_range.T, size=(40, model.nq))
    geo = bm.muscle_geometry(model, q, rng.normal(size=q.shape))
    a = rng.uniform(0.0, 1.0, geo.lengths.shape)
    s = md.equilibrium_states(geo.lengths[0], a[0]) * rng.uniform(0.5, 1.5, (40, md.ns))
    F, ds = md.evaluate(geo.lengths, geo.speeds, a, s)
    if tendon == "compliant":
        d_ref, res = mtu.compliant_tendon(p, geo.lengths, geo.speeds, a, s)
        F_ref = res.tendon_force
    elif tendon == "rigid":
        F_ref, d_ref = mtu.rigid_tendon(p, geo.lengths, geo.speeds, a).tendon_force, ds
    else:
        d_ref, res = mtu.fully_activated_tendon(p, geo.lengths, geo.speeds, a, s)
        F_ref = res.tendon_force
    np.testing.assert_allclose(F, F_ref, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose(ds, d_ref, rtol=1e-12, atol=1e-9)


def test_slack_tendon_state_keeps_the_fiber_length():
    """Below zero the compliant state is the slack of the tendon: fiber length -> state ->
    fiber length is the identity on both sides of slack, and a slack tendon carries no force."""
    model = load("gait2392")
    md = MuscleDynamics(model.muscles.params, "compliant")
    geo = bm.muscle_geometry(model, model.default_q())
    p = model.muscles.params
    for stretch in (-0.01, 0.002):  # slack by 1 cm, then taut by 2 mm of tendon
        l_t = p.tendon_slack_length + stretch
        l_m, _ = fiber_length_from_along_tendon(p, geo.lengths - l_t)
        s = md.states_from_fiber_length(geo.lengths, l_m)
        assert np.all(s < 0) if stretch < 0 else np.all(s > 0)
        d = md.details(geo.lengths[None], np.zeros((1, model.nm)), np.full((1, model.nm), 0.2), s[None])
        np.testing.assert_allclose(d["fiber_length"][0], l_m, rtol=1e-10)
        if stretch < 0:
            assert np.all(d["tendon_force"] == 0)


# ---------------------------------------------------------------------------------------------
# Jacobian and linear algebra
# ---------------------------------------------------------------------------------------------
def test_jacobian_blocks_against_finite_differences():
    """The muscle blocks (diagonal by structure), d wdot/d(s, a) and d(ds/dt)/dw are exact up to
    differencing; the z columns leave out the change of the moment arms (a few percent)."""
    model = load("gait2392")
    fm = ForwardModel(model, tendon="compliant",
                      external_loads=read_external_loads(MODELS["gait2392"].parent / "subject01_walk1_grf.xml"))
    L = fm.layout
    rng = np.random.default_rng(6)
    q = model.default_q() + 0.1 * rng.normal(size=model.nq)
    x = fm.initial_state(q, rng.normal(scale=0.3, size=model.nq), activation=np.full(model.nm, 0.3))
    t = 0.8
    Jx = fm.jacobian(t, x)
    fd = np.empty_like(Jx)
    for i in range(L.n):
        h = 1e-6 * max(1.0, abs(x[i]))
        e = np.zeros(L.n)
        e[i] = h
        fd[:, i] = (fm(t, x + e) - fm(t, x - e)) / (2 * h)

    def rel(rows, cols):
        return np.abs(Jx[rows, cols] - fd[rows, cols]).max() / max(np.abs(fd[rows, cols]).max(), 1e-12)

    for rows, cols in ((L.s, L.s), (L.s, L.a), (L.a, L.a), (L.w, L.s), (L.s, L.w)):
        assert rel(rows, cols) < 1e-4, (rows, cols, rel(rows, cols))
    assert rel(L.w, L.w) < 0.02  # the coordinate map's curvature in the velocity terms is left out
    assert rel(L.w, L.z) < 0.15 and rel(L.s, L.z) < 0.15  # without dR/dz
    off = np.ones((L.ns, L.ns), dtype=bool) & ~np.eye(L.ns, dtype=bool)
    assert np.abs(fd[L.s, L.s][off]).max() < 1e-6 * np.abs(fd[L.s, L.s]).max()  # diagonal, as used


def test_fixed_wrench_stiffness_equals_finite_differences():
    """d(J^T W)/dq for a wrench fixed in ground, analytic (spatial cross products) vs differences."""
    model = load("gait2392", muscles=False)
    fm = ForwardModel(model, locked=[])
    rng = np.random.default_rng(8)
    qp = model.cmap.q_pin(model.default_q() + 0.2 * rng.normal(size=model.nq))
    d = model.data()
    slot = 1 + model.body_index("calcn_r")
    W = rng.normal(size=(1, 6)) * 100

    def tau(qq):
        pin.computeJointJacobians(model.pin, d, qq)
        return fm.frames.generalized(np.array([slot]), W, d.J.copy())

    pin.computeJointJacobians(model.pin, d, qp)
    K = fm._fixed_wrench_stiffness(d.J.copy(), np.array([slot]), W)
    fd = np.empty_like(K)
    for i in range(qp.size):
        e = np.zeros(qp.size)
        e[i] = 1e-6
        fd[:, i] = (tau(qp + e) - tau(qp - e)) / 2e-6
    np.testing.assert_allclose(K, fd, atol=1e-6 * np.abs(fd).max())


def test_block_lu_solves_the_newton_system():
    model = load("gait2392")
    fm = ForwardModel(model, tendon="compliant")
    x = fm.initial_state(activation=np.full(model.nm, 0.2))
    A = np.eye(fm.layout.n) - 1e-3 * fm.jacobian(0.0, x)
    b = np.random.default_rng(9).normal(size=fm.layout.n)
    np.testing.assert_allclose(A @ BlockLU(A, fm.layout).solve(b), b, atol=1e-9)


def test_free_coordinates_map():
    """Locked and dependent coordinates follow the free ones; velocities through H and G."""
    model = _jumper()
    fc = FreeCoordinates(model, model.default_q(), locked=["mtp_angle_r", "pelvis_tz"])
    assert "mtp_angle_r" not in fc.names and "tib_tx_r" not in fc.names and fc.nz == model.nq - 2 - 8
    rng = np.random.default_rng(10)
    z, w = rng.normal(scale=0.2, size=(2, fc.nz))
    cs = fc.state(z, w)
    np.testing.assert_allclose(cs.q, model.apply_couplers(cs.q), atol=1e-15)
    h = 1e-7
    np.testing.assert_allclose(cs.v, (fc.full_q(z + h * w) - fc.full_q(z - h * w)) / (2 * h), atol=1e-7)
    np.testing.assert_allclose(cs.v_pin, fc.H(cs) @ w, atol=1e-14)
    np.testing.assert_allclose(cs.v, fc.G(cs) @ w, atol=1e-14)


def test_actuator_forces_equal_the_inverse_layer():
    """Point, torque and coordinate actuators (the SO residuals and reserves) give the generalized
    forces of :func:`biomech.model.actuators.actuator_generalized_forces`."""
    from biomech.model.actuators import actuator_generalized_forces
    from biomech.tools.load import read_actuators
    model = load("gait2392", muscles=False)
    acts = read_actuators(MODELS["gait2392"].parent / "gait2392_SO_Residual_Actuators.xml", model)
    acts = acts + reserve_actuators(model, optimal_force=7.0, coordinates=["knee_angle_r", "lumbar_bending"])
    fm = ForwardModel(model, actuators=acts, locked=[])
    rng = np.random.default_rng(12)
    for _ in range(3):
        q = model.default_q() + 0.3 * rng.normal(size=model.nq)
        c = rng.normal(size=acts.n)
        cs = fm.coords.state(fm.coords.free_of(q), np.zeros(fm.nz))
        pin.computeJointJacobians(fm.pm, fm.data, cs.q_pin)
        pin.updateFramePlacements(fm.pm, fm.data)
        tau_user, (slots, W) = fm.actuators.evaluate(c, fm.frames.placements(fm.data))
        tau = model.cmap.tau_user(q, fm.frames.generalized(slots, W, fm.data.J)) + tau_user
        np.testing.assert_allclose(tau, actuator_generalized_forces(model, acts, q)[0] @ c, atol=1e-10)
