"""Static optimization with tendon dynamics: dynamic consistency of the compliant solution
(the MTU layer's own integrator, driven by the solved excitations, reproduces the solved tendon
forces, and those forces the inverse-dynamics moments) on the walking and the running trial,
the fused per-frame pieces against the muscle layer, and the fully-activated formulation."""
import numpy as np
import pytest
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

import biomech as bm
from biomech.inverse.so_activation import ThelenActivation, activation_reach, held_excitation
from biomech.inverse.so_tendon_dynamics import compliant_rate, discretization, fully_activated_rate
from biomech.model.actuators import reserve_actuators
from biomech.tools.static_optimization import static_optimization
from biomech.muscle.activation import activation_derivative
from biomech.muscle.simulate import simulate_mtu
from biomech.muscle.tendon import compliant_tendon, fully_activated_tendon
from conftest import DATA, load

WALK = (DATA / "gait2392/subject01_walk1_ik.mot", DATA / "gait2392/subject01_walk1_grf.xml")
SETTINGS = dict(actuators=DATA / "gait2392/gait2392_SO_Residual_Actuators.xml", t0=0.5, t1=2.0, lowpass=6.0,
                reserves=10.0)
RUN = (DATA / "hamner/subject02_running_ik.mot", DATA / "hamner/External_Loads.xml")
#: one running stride around the right stance (contact 1.10-1.33 s, left 1.43 s on)
RUN_WINDOW = dict(t0=0.9, t1=1.6, lowpass=6.0)
JOINTS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r", "hip_flexion_l", "knee_angle_l", "ankle_angle_l")


def _pelvis_residuals(model, bound=np.inf):
    return reserve_actuators(model, 1000.0, [c for c in model.coord_names if c.startswith("pelvis")], bound=bound)


@pytest.fixture(scope="module")
def compliant():
    return static_optimization(load("gait2392"), *WALK, tendon="compliant", **SETTINGS)


@pytest.fixture(scope="module")
def running():
    """The running stride; fast movements need the dynamics discretized twice per frame."""
    model = load("hamner")
    return static_optimization(model, *RUN, tendon="compliant", actuators=_pelvis_residuals(model),
                                         reserves=10.0, substeps=2, **RUN_WINDOW)


def _replay(model, r):
    """Integrate the MTUs forward with the solved excitations (held over each sub-interval) from
    the first frame's activation and tendon force, by the MTU layer's integrator (simulate_mtu,
    BDF, rtol 1e-6; it switches modes where a fiber reaches or leaves its minimum-length clamp)."""
    p = model.muscles.params
    t = r.time
    path = CubicHermiteSpline(t, r.details.mtu_length, r.details.mtu_speed, axis=0)
    f0 = np.asarray(p.max_isometric_force)
    return simulate_mtu(p, path, r.details.held_excitation, t, v_mt=path.derivative(),
                        initial_activation=r.activation[0], initial_state=r.muscle_force[0] / f0,
                        rtol=1e-6, atol=1e-8)


def _check_consistency(model, r, label):
    p = model.muscles.params
    f0 = np.asarray(p.max_isometric_force)
    sim = _replay(model, r)
    # the activations follow from the held excitations (up to the integrator), except for the
    # few muscles whose excitation left [0, 1] somewhere (flagged; on the run: a hamstring whose
    # fiber sits at its minimum-length clamp, where the activation does not set the force)
    out = r.details.excitation_out_of_range
    assert out.sum() <= 3
    ok = ~out.any(axis=0)
    assert np.abs(sim.activation - r.activation)[:, ok].max() < 1e-3
    rms = np.sqrt(np.mean((sim.tendon_force - r.muscle_force) ** 2, axis=0)) / f0
    worst = int(rms.argmax())
    print(f"{label}: tendon force RMS difference, forward vs solved: worst {100 * rms[worst]:.2f}% F0 "
          f"({r.muscle_names[worst]}), median {100 * np.median(rms):.3f}% F0")
    assert rms.max() < 0.02
    R = r.details.moment_arms
    tau_fwd = np.einsum("nmc,nm->nc", R, sim.tendon_force) + np.einsum("nca,na->nc", r.details.actuator_columns,
                                                                       r.controls)
    tau_id = r.details.tau_id
    for c in JOINTS:
        i = model.coord_index(c)
        err = np.sqrt(np.mean((tau_fwd[:, i] - tau_id[:, i]) ** 2)) / np.abs(tau_id[:, i]).max()
        print(f"{label} {c}: moment RMS difference {100 * err:.2f}% of peak")
        assert err < 0.02


def test_compliant_solution_satisfies_the_moments(compliant):
    assert np.all(compliant.status == "optimal")
    tau = np.abs(compliant.details.tau_id).max()
    assert compliant.violation.max() < 1e-6 * (1 + tau)
    lo = np.asarray(load("gait2392").muscles.params.min_control)
    assert compliant.activation.min() >= lo.min() - 1e-6 and compliant.activation.max() <= 1 + 1e-6
    # with the activation dynamics in the bounds, the held excitations stay in [0, 1]
    assert not compliant.details.excitation_out_of_range.any()


def test_compliant_walk_is_dynamically_consistent(compliant):
    _check_consistency(load("gait2392"), compliant, "walk")


def test_compliant_running_is_dynamically_consistent(running):
    assert np.all(running.status == "optimal")
    assert running.details.substeps == 2 and running.time.size == 43
    _check_consistency(load("hamner"), running, "run")


def test_fused_activation_inverts_the_muscle_layer():
    """a(F) of the fused evaluator makes compliant_tendon's dF/dt equal the discretized rate."""
    model = load("gait2392")
    p = model.muscles.params
    rng = np.random.default_rng(1)
    q = 0.4 * rng.uniform(*model.coord_range.T, size=(10, model.nq))
    g = bm.muscle_geometry(model, q, 3 * rng.normal(size=q.shape))
    ev = ThelenActivation(p)
    checked = 0
    for k in range(10):
        prev = rng.uniform(0.02, 1.0, model.nm)
        c0, c1 = discretization([prev], 1 / 60)
        F = np.clip(prev + rng.normal(0, 0.1, model.nm), 0.01, 1.5)
        a, (_, cos, fl, fpe, vn) = ev.frame(g.lengths[k], g.speeds[k], c0, c1).activation(F)
        inside = (a > 0.0101) & (a < 0.999)
        dfdt, _ = compliant_tendon(p, g.lengths[k], g.speeds[k], np.clip(a, 0.01, 1.0), F)
        np.testing.assert_allclose(dfdt[inside], (c0 * F + c1)[inside], rtol=1e-9, atol=1e-9)
        checked += inside.sum()
    assert checked > 300


def test_activation_dynamics_reach_and_held_excitation():
    """Against an independent integration of the first-order activation dynamics."""
    p = load("gait2392").muscles.params
    rng = np.random.default_rng(0)
    a0 = rng.uniform(0.01, 1.0, p.n_muscles)
    dt = 1 / 60

    def integrate(u):
        sol = solve_ivp(lambda t, a: activation_derivative(p, a, u), (0, dt), a0, method="LSODA", rtol=1e-11,
                        atol=1e-13)
        return sol.y[:, -1]

    lo, hi = activation_reach(p, a0, dt)
    np.testing.assert_allclose(lo, integrate(np.zeros(p.n_muscles)), atol=1e-9)
    np.testing.assert_allclose(hi, integrate(np.ones(p.n_muscles)), atol=1e-9)
    a1 = np.clip(a0 + rng.normal(0, 0.2, p.n_muscles), lo, hi)
    u = held_excitation(p, a0, a1, dt)
    assert u.min() >= -1e-9 and u.max() <= 1 + 1e-9
    np.testing.assert_allclose(integrate(u), a1, atol=1e-9)


def test_fast_rates_equal_the_muscle_layer():
    model = load("gait2392")
    p = model.muscles.params
    rng = np.random.default_rng(0)
    q = 0.4 * rng.uniform(*model.coord_range.T, size=(4, model.nq))
    g = bm.muscle_geometry(model, q, rng.normal(size=q.shape))
    F = rng.uniform(0.02, 1.0, size=(4, model.nm))
    a = rng.uniform(0.05, 1.0, size=(4, model.nm))
    np.testing.assert_allclose(compliant_rate(p, g.lengths, g.speeds, a, F),
                               compliant_tendon(p, g.lengths, g.speeds, a, F)[0], rtol=1e-10, atol=1e-10)
    np.testing.assert_allclose(fully_activated_rate(p, g.lengths, g.speeds, F),
                               fully_activated_tendon(p, g.lengths, g.speeds, None, F)[0], rtol=1e-10, atol=1e-10)


def test_fully_activated_and_the_thesis_comparison(compliant):
    model = load("gait2392")
    fa = static_optimization(model, *WALK, tendon="fully-activated", **SETTINGS)
    rig = static_optimization(model, *WALK, passive="include", **SETTINGS)
    assert np.all(fa.status == "optimal") and fa.violation.max() < 1e-6
    # tendon force is linear in activation: a A + P
    np.testing.assert_allclose(fa.muscle_force, fa.details.active_fiber_force + fa.details.passive_fiber_force)
    for name in ("soleus_r", "med_gas_r", "vas_int_r", "rect_fem_r"):
        i = model.muscles.index(name)
        print(f"{name}: mean activation rigid {rig.activation[:, i].mean():.3f}, fully-activated "
              f"{fa.activation[:, i].mean():.3f}, compliant {compliant.activation[:, i].mean():.3f}; "
              f"fiber length fully-activated {1e3 * fa.details.fiber_length[:, i].mean():.1f} mm, "
              f"compliant {1e3 * compliant.details.fiber_length[:, i].mean():.1f} mm")
    assert np.all(np.isfinite(fa.details.fiber_velocity))


@pytest.mark.parametrize("tendon", ["fully-activated", "compliant"])
def test_running_with_weak_reserves_flags_frames(tendon):
    """Leg reserves bounded to 1 N m on the running stride (arms, trunk and pelvis as before):
    frames the muscles cannot meet are solved in the least-squares sense and flagged with their
    violation; the others stay exact, and the output is complete."""
    model = load("hamner")
    legs = [c for c in model.coord_names
            if c.endswith(("_r", "_l")) and not c.startswith(("arm", "elbow", "pro_sup", "wrist"))]
    others = [c for c in model.coord_names if c not in legs and not c.startswith("pelvis")]
    acts = _pelvis_residuals(model) + reserve_actuators(model, 10.0, others) + reserve_actuators(model, 1.0, legs,
                                                                                                 bound=1.0)
    r = static_optimization(model, *RUN, tendon=tendon, actuators=acts, **RUN_WINDOW)
    assert r.time.size == 43 and set(r.status) <= {"optimal", "least-squares"}
    assert np.all(np.isfinite(r.activation)) and np.all(np.isfinite(r.muscle_force))
    tau = np.abs(r.details.tau_id).max()
    flagged = r.status == "least-squares"
    print(f"{tendon}: {flagged.sum()} of {r.time.size} frames flagged, violation up to {r.violation.max():.1f} N m")
    assert 0 < flagged.sum() < r.time.size
    assert np.all(r.violation[flagged] > 1e-6 * (1 + tau))
    assert np.all(r.violation[~flagged] < 1e-6 * (1 + tau))
    leg = [r.actuator_names.index(f"reserve_{c}") for c in legs if f"reserve_{c}" in r.actuator_names]
    assert np.abs(r.controls[:, leg]).max() <= 1.0 + 1e-6  # the bounded reserves hold their bounds


SPRINT = DATA / "c3d-sprinter"
SPRINT_TRIAL = (SPRINT / "JA1Gait35_ik.mot", SPRINT / "JA1Gait35_external_forces.xml")
#: the stance phases of the JA1 sprint (vertical GRF above 20 N)
SPRINT_STANCES = {"right 1": (0.348, 0.468), "left 1": (0.576, 0.692), "right 2": (0.808, 0.928),
                  "left 2": (1.032, 1.152)}
#: short windows of Millard (damped, wrapping, couplers; the generic gait2392 with slack tendons
#: at the fiber clamp in swing; the JA1 sprint) and DeGroote models. Millard's stiffer tendons
#: need the dynamics discretized twice per frame at 60 Hz (at once the walk's tendon forces
#: replay within 0.75% F0, the hip moments within 2.4% of peak), and so does the sprint at
#: 250 Hz, whose vasti cross a kink of their path (the patella wrap: v_MT jumps by 0.6 m/s
#: between two frames; 3.1% F0 at once)
OTHER_FAMILIES = {
    "millard (LaiArnold DJ1)": ("laiarnold", DATA / "opencap-dropjump/DJ1_ik.mot",
                                DATA / "opencap-dropjump/DJ1_external_loads.xml", dict(t0=1.45, t1=1.75, substeps=2)),
    "millard (gait2392 walk)": (DATA / "gait2392/gait2392_millard2012muscle.osim", *WALK,
                                dict(t0=0.6, t1=1.1, substeps=2)),
    "millard (JA1 sprint, right stance)": (SPRINT / "JA1_optimized.osim", *SPRINT_TRIAL,
                                           dict(t0=0.808, t1=0.928, substeps=2)),
    "degroote (gait2392)": (DATA / "gait2392/subject01_degroote2016.osim", *WALK, dict(t0=0.6, t1=1.1)),
}


@pytest.mark.parametrize("case", list(OTHER_FAMILIES))
def test_compliant_solution_of_millard_and_degroote_replays(case):
    """The replay test on the other curve families: the solved excitations, held over each
    frame and integrated forward by simulate_mtu (the fused derivative of the family), give the
    solved tendon forces back within 2% F0 RMS and the moments within 2% of peak."""
    key, ik, grf, window = OTHER_FAMILIES[case]
    model = load(key) if isinstance(key, str) else bm.load_model(key)
    r = static_optimization(model, ik, grf, tendon="compliant", lowpass=6.0, reserves=10.0, **window)
    assert np.all(r.status == "optimal")
    _check_consistency(model, r, case)


def _slack_at_minimum(model, r):
    """(n, nm) bool: the MTU is not longer than the slack tendon plus the minimum fiber length
    along the tendon (computed here from the parameters, not by the solver's evaluator)."""
    from biomech.muscle.geometry import minimum_fiber_length
    p = model.muscles.params
    lmin, w = minimum_fiber_length(p), np.asarray(p.fiber_width, float)
    along = np.where(np.asarray(p.pennation_at_optimal, float) > 0, np.sqrt(np.maximum(lmin ** 2 - w ** 2, 0.0)), lmin)
    return r.details.mtu_length <= np.asarray(p.tendon_slack_length, float) + along


@pytest.mark.parametrize("stance", list(SPRINT_STANCES))
def test_sprint_stances_compliant_are_solved(stance):
    """JA1 sprint (80 damped Millard muscles, f_L = 0 at the fiber clamp), every stance phase at
    the user's settings: every frame optimal, activations within their bounds, the held
    excitations in [0, 1]. Muscles whose MTU is shorter than slack tendon plus minimum fiber
    carry no force, their fiber at the clamp and still (OpenSim's clamped state), and take the
    lowest activation the activation dynamics allow (before: 65 of 123 frames flagged, a(F) up
    to 1.7e4 through the f_L floor, and DAQP at its iteration limit on the steep a(F) of nearly
    slack tendons)."""
    model = bm.load_model(SPRINT / "JA1_optimized.osim")
    t0, t1 = SPRINT_STANCES[stance]
    r = static_optimization(model, *SPRINT_TRIAL, tendon="compliant", lowpass=6.0, reserves=10.0, t0=t0, t1=t1)
    assert np.all(r.status == "optimal"), f"{np.sum(r.status != 'optimal')} of {r.time.size} frames flagged"
    p = model.muscles.params
    assert r.activation.min() >= np.nanmin(np.asarray(p.minimum_activation, float)) - 1e-6
    assert r.activation.max() <= 1 + 1e-6
    assert not r.details.excitation_out_of_range.any()
    slack = _slack_at_minimum(model, r)
    if slack.any():
        from biomech.muscle.geometry import minimum_fiber_length
        lmin = np.broadcast_to(minimum_fiber_length(p), slack.shape)
        assert np.all(r.muscle_force[slack] == 0.0)
        np.testing.assert_allclose(r.details.fiber_length[slack], lmin[slack], rtol=1e-12)
        assert np.all(r.details.fiber_velocity[slack] == 0.0)
        # the lowest activation reachable from the previous frame's (at excitation 0)
        lowest = np.maximum(np.asarray(p.min_control, float)[None, :],
                            activation_reach(p, r.activation[:-1], np.diff(r.time)[:, None])[0])
        np.testing.assert_allclose(r.activation[1:][slack[1:]], lowest[slack[1:]], rtol=1e-12)
    print(f"{stance}: {r.time.size} frames optimal, {slack.sum()} (muscle, frame) pairs slack at the fiber clamp")


def test_degroote_walk_compliant_every_frame_optimal():
    """DeGroote gait2392 walk, 0.5-2.0 s, compliant: every frame optimal, the joint equations
    (recomputed here from the moment arms, tendon forces and reserves) to 1e-6 N m, activations
    in their bounds. In 1.23-1.35 s the tfl's MTU (0.615 m) is 2.0 optimal fiber lengths longer
    than its slack tendon: its stretched fiber's passive force alone holds its tendon above
    3 F0 (3.14 F0 at a = 0.01), where the tendon-force bracket used to end (8 frames flagged,
    a(3 F0) = -0.9 .. -5.7). The window over those frames replays (:func:`_check_consistency`)."""
    path = DATA / "gait2392/subject01_degroote2016.osim"
    model = bm.load_model(path)
    r = static_optimization(model, *WALK, tendon="compliant", lowpass=6.0, reserves=10.0, t0=0.5, t1=2.0)
    assert np.all(r.status == "optimal"), f"{np.sum(r.status != 'optimal')} of {r.time.size} frames flagged"
    d = r.details
    tau = np.einsum("nmc,nm->nc", d.moment_arms, r.muscle_force) + np.einsum("nca,na->nc", d.actuator_columns,
                                                                           r.controls)
    assert np.abs(tau - d.tau_id)[:, d.free].max() < 1e-6
    p = model.muscles.params
    assert r.activation.min() >= np.asarray(p.min_control, float).min() - 1e-6 and r.activation.max() <= 1 + 1e-6
    tfl = list(r.muscle_names).index("tfl_r")
    f0 = np.asarray(p.max_isometric_force, float)[tfl]
    high = r.muscle_force[:, tfl] > 3.0 * f0
    assert high.sum() >= 8
    np.testing.assert_allclose(r.muscle_force[high, tfl], d.passive_fiber_force[high, tfl], rtol=1e-3)
    window = static_optimization(model, *WALK, tendon="compliant", lowpass=6.0, reserves=10.0, t0=1.15, t1=1.45)
    assert np.all(window.status == "optimal")
    _check_consistency(model, window, "degroote walk, tfl above 3 F0")
