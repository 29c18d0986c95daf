"""Isolated MTU simulation (biomech.muscle.simulate), its fused derivative
(biomech.muscle.fast_compliant) and the ``mtu-simulate`` command, against analytic cases,
identities and the generic formulations. The OpenSim comparisons are in test_mtu_opensim.py."""
from __future__ import annotations

import math

import numpy as np
import pytest

from biomech.cli import main
from biomech.errors import DataError, ModelError, SolverError
from biomech.io.storage import read_storage, write_storage
from biomech.muscle import (compliant_tendon, damped_tendon, default_parameters, get_curves,
                            rigid_tendon, static_equilibrium_tendon_force)
from biomech.muscle.fast_compliant import CompliantDerivative
from biomech.muscle.simulate import MTU_OUTPUTS, PiecewiseLinear, simulate_mtu
from conftest import DATA, load

MODEL = DATA / "gait2392" / "subject01_simbody.osim"
RNG_SEED = 20240720


@pytest.fixture(scope="module")
def gait2392():
    return load("gait2392").muscles.params


@pytest.fixture(scope="module")
def two(gait2392):
    return gait2392.select(["soleus_r", "vas_int_r"])


def _rest_length(p, strain=0.0):
    return (np.asarray(p.tendon_slack_length) * (1 + strain)
            + np.asarray(p.optimal_fiber_length) * np.cos(p.pennation_at_optimal))


# ------------------------------------------------------------------------------------------
# the fused derivative equals the generic one
# ------------------------------------------------------------------------------------------
def _thelen_states(p, n, rng):
    """Random states, with slack tendons (F < 0) and fibers pushed to their minimum length."""
    nm = p.n_muscles
    lts, lopt = np.asarray(p.tendon_slack_length), np.asarray(p.optimal_fiber_length)
    a = rng.uniform(0.0, 1.0, (n, nm))
    F = rng.uniform(-0.05, 1.6, (n, nm))
    l_mt = lts * (1 + rng.uniform(-0.02, 0.06, (n, nm))) + lopt * rng.uniform(0.3, 1.7, (n, nm)) * np.cos(
        p.pennation_at_optimal)
    short = rng.random((n, nm)) < 0.05          # fiber below the pennation model's minimum
    l_mt = np.where(short, lts * (1 + 0.02 * np.clip(F, 0, None)) + 1e-4 * lopt, l_mt)
    v = rng.uniform(-1, 1, (n, nm)) * lopt * 10
    return l_mt, v, a, F


def _term_scale(ref, res, v_mt):
    """Size of the terms dF/dt is made of: |k_T / l_s| (|v_MT| + |v_M / cos|)."""
    with np.errstate(divide="ignore", invalid="ignore"):
        k = np.where(np.abs(res.tendon_velocity) > 1e-12, np.abs(ref / res.tendon_velocity), 0.0)
    return np.abs(ref) + k * (np.abs(v_mt) + np.abs(res.fiber_velocity / res.cos_pennation))


@pytest.mark.parametrize("tendon", ["compliant", "damped"])
def test_fused_thelen_equals_generic(gait2392, tendon):
    p = gait2392
    rng = np.random.default_rng(RNG_SEED)
    l_mt, v, a, F = _thelen_states(p, 300, rng)
    generic = compliant_tendon if tendon == "compliant" else damped_tendon
    ref, res = generic(p, l_mt, v, a, F)
    fast = CompliantDerivative(p, tendon=tendon)
    mine = np.stack([fast(l_mt[i], v[i], a[i], F[i]) for i in range(len(l_mt))])
    err = np.abs(mine - ref) / _term_scale(ref, res, v)
    assert err.max() <= 1e-12, f"largest error {err.max():.2e} of the terms' size"
    # the special branches were exercised: slack tendons, held fibers, straight muscles,
    # Thelen's linear extrapolation beyond 0.95 Flen
    assert np.any(F < 0) and np.any(res.fiber_clamped)
    assert np.any(np.asarray(p.pennation_at_optimal) == 0)
    if tendon == "compliant":
        assert np.any(res.force_velocity_multiplier > 1.33) and np.any(res.force_velocity_multiplier < 0.5)


@pytest.mark.parametrize("tendon", ["compliant", "damped"])
def test_fused_degroote_equals_generic(tendon):
    nm = 12
    p = default_parameters(
        "DeGrooteFregly2016Muscle", nm, pennation_angle_at_optimal=np.r_[0.0, np.linspace(0.05, 0.5, nm - 1)],
        optimal_fiber_length=np.linspace(0.03, 0.2, nm), tendon_slack_length=np.linspace(0.02, 0.4, nm),
        active_force_width_scale=np.linspace(1.0, 1.5, nm), fiber_damping=np.linspace(0.0, 0.1, nm),
        ignore_passive_fiber_force=np.arange(nm) % 5 == 0,
        tendon_strain_at_one_norm_force=np.linspace(0.03, 0.1, nm))
    c = get_curves("degroote2016")
    rng = np.random.default_rng(RNG_SEED + 1)
    n = 300
    # states that a force-velocity multiplier in [0.05, 1.75] balances (f_V^-1 is finite there)
    a = rng.uniform(0.02, 1.0, (n, nm))
    lopt = np.asarray(p.optimal_fiber_length)
    lm = rng.uniform(0.5, 1.5, (n, nm)) * lopt
    cos = np.sqrt(lm ** 2 - p.fiber_width ** 2) / lm
    fv = rng.uniform(0.05, 1.75, (n, nm))
    F = (a * c.active_force_length(lm / lopt, p)[0] * fv + c.passive_force_length(lm / lopt, p)[0]) * cos
    l_mt = np.asarray(p.tendon_slack_length) * c.tendon_force_length_inverse(F, p)[0] + lm * cos
    v = rng.uniform(-1, 1, (n, nm)) * lopt * 10
    generic = compliant_tendon if tendon == "compliant" else damped_tendon
    ref, res = generic(p, l_mt, v, a, F)
    fast = CompliantDerivative(p, tendon=tendon)
    mine = np.stack([fast(l_mt[i], v[i], a[i], F[i]) for i in range(n)])
    err = np.abs(mine - ref) / _term_scale(ref, res, v)
    assert err.max() <= 1e-12, f"largest error {err.max():.2e} of the terms' size"


def test_fused_path_refuses_what_it_does_not_cover(gait2392):
    assert CompliantDerivative.supports(gait2392)              # all Thelen2003Muscle
    mi = default_parameters("Millard2012EquilibriumMuscle", 2)
    assert not CompliantDerivative.supports(mi)
    with pytest.raises(ModelError, match="thelen2003"):
        CompliantDerivative(mi)
    from biomech.muscle import MuscleParameters
    mixed = MuscleParameters.concatenate([gait2392.select([0]), default_parameters("DeGrooteFregly2016Muscle", 1)])
    assert not CompliantDerivative.supports(mixed)
    assert not CompliantDerivative.supports(gait2392, curves="degroote2016")
    assert not CompliantDerivative.supports(gait2392, tendon="rigid")


def test_fused_derivative_raises_where_it_is_singular():
    p = default_parameters("DeGrooteFregly2016Muscle", ["m0", "m1"])
    fast = CompliantDerivative(p)
    l_mt = _rest_length(p, 0.01)
    ok = fast(l_mt, np.zeros(2), np.array([0.5, 0.5]), np.array([0.3, 0.3]))
    assert np.all(np.isfinite(ok))
    with pytest.raises(SolverError, match="m1"), np.errstate(divide="ignore", invalid="ignore"):
        fast(l_mt, np.zeros(2), np.array([0.5, 0.0]), np.array([0.3, 0.3]))  # a f_L = 0 to balance F


# ------------------------------------------------------------------------------------------
# simulate_mtu: analytic cases and identities
# ------------------------------------------------------------------------------------------
def test_isometric_contraction_stays_at_static_equilibrium(two):
    t = np.linspace(0.0, 0.5, 51)
    l_mt = _rest_length(two, 0.02)
    u = np.array([0.5, 0.8])
    r = simulate_mtu(two, np.tile(l_mt, (t.size, 1)), np.tile(u, (t.size, 1)), t)
    eq = static_equilibrium_tendon_force(two, l_mt, u)
    assert np.abs(r.normalized_tendon_force - eq).max() < 1e-8
    assert np.abs(r.fiber_velocity).max() < 1e-8
    np.testing.assert_allclose(r.activation, np.tile(u, (t.size, 1)), atol=1e-12)
    assert np.all(r.tendon_force > 0.3 * two.max_isometric_force)


def test_activation_follows_the_first_order_closed_form(two):
    """Thelen2003Muscle_Deprecated's activation (constant time constants) is linear:
    a(t) = u + (a0 - u) exp(-t/tau_a) while u > a."""
    t = np.linspace(0.0, 0.1, 101)
    a0, u = 0.05, 0.8
    r = simulate_mtu(two, np.tile(_rest_length(two), (t.size, 1)), np.full(t.size, u), t, tendon="rigid",
                     initial_activation=a0, activation_model="thelen2003_deprecated", rtol=1e-10, atol=1e-12)
    tau = np.asarray(two.activation_time_constant)
    exact = u + (a0 - u) * np.exp(-t[:, None] / tau)
    assert np.abs(r.activation - exact).max() < 1e-7
    # the rigid tendon's force is the rigid formulation at those activations
    ref = rigid_tendon(two, r.mtu_length, r.mtu_velocity, exact)
    assert np.abs(r.tendon_force - ref.tendon_force).max() < 1e-6 * two.max_isometric_force.max()


def _sine_length(p, amp=0.3, freq=1.5):
    l0, lopt = _rest_length(p, 0.01), np.asarray(p.optimal_fiber_length)
    w = 2 * math.pi * freq

    def length(t):
        return l0 + amp * lopt * math.sin(w * t)

    def speed(t):
        return amp * lopt * w * math.cos(w * t)
    return length, speed


def test_fully_activated_equals_compliant_at_full_activation(two):
    """With a = 1 throughout the two formulations integrate the same state equation."""
    t = np.linspace(0.0, 1.0, 201)
    length, speed = _sine_length(two)
    one = lambda t: np.ones(2)  # noqa: E731
    kw = dict(v_mt=speed, activation_dynamics=False, rtol=1e-8, atol=1e-10)
    fa = simulate_mtu(two, length, one, t, tendon="fully-activated", **kw)
    co = simulate_mtu(two, length, one, t, tendon="compliant", **kw)
    assert np.abs(fa.tendon_force - co.tendon_force).max() < 1e-5 * two.max_isometric_force.max()
    np.testing.assert_allclose(fa.tendon_state, co.tendon_state, atol=1e-6)
    np.testing.assert_allclose(fa.fiber_length, co.fiber_length, atol=1e-7)


def test_fully_activated_tendon_force_is_linear_in_activation(two):
    """F_T = a A + P at the integrated F~max state (the thesis seed's decomposition)."""
    t = np.linspace(0.0, 1.0, 101)
    length, speed = _sine_length(two)
    u = lambda t: np.array([0.3, 0.6]) + 0.2 * math.sin(4 * t)  # noqa: E731
    r = simulate_mtu(two, length, u, t, v_mt=speed, tendon="fully-activated")
    d = r.details
    np.testing.assert_allclose(r.tendon_force, r.activation * d.active_force_at_full_activation + d.passive_force,
                               rtol=1e-12)
    assert np.all(d.active_force_at_full_activation >= 0)


def test_a_stiff_tendon_approaches_the_rigid_tendon(two):
    stiff = two.replace(FmaxTendonStrain=0.001)
    t = np.linspace(0.0, 1.0, 201)
    length, speed = _sine_length(two, amp=0.2, freq=1.0)
    u = lambda t: np.full(2, 0.6)  # noqa: E731
    co = simulate_mtu(stiff, length, u, t, v_mt=speed, tendon="compliant", activation_dynamics=False)
    ri = simulate_mtu(stiff, length, u, t, v_mt=speed, tendon="rigid", activation_dynamics=False)
    err = np.abs(co.tendon_force - ri.tendon_force) / two.max_isometric_force
    assert err[t > 0.05].max() < 0.01  # the tendon stretches 0.1% of l_s at F0


def test_sampled_and_functional_inputs_agree(two):
    t = np.linspace(0.0, 1.0, 1001)
    length, speed = _sine_length(two)
    exc = np.where((t > 0.2) & (t < 0.6), 0.7, 0.05)
    L = np.stack([length(x) for x in t])
    by_samples = simulate_mtu(two, L, exc, t)
    pl = PiecewiseLinear(t, exc)
    by_functions = simulate_mtu(two, length, lambda x: np.full(2, pl(x)), t, v_mt=speed)
    np.testing.assert_allclose(by_samples.mtu_velocity, np.stack([speed(x) for x in t]), atol=1e-6)
    err = np.abs(by_samples.tendon_force - by_functions.tendon_force) / two.max_isometric_force
    assert err.max() < 2e-4


def test_muscles_together_equal_muscles_alone(two):
    t = np.linspace(0.0, 1.0, 101)
    length, speed = _sine_length(two)
    u = lambda t: np.array([0.4, 0.7])  # noqa: E731
    kw = dict(rtol=1e-7, atol=1e-9)
    both = simulate_mtu(two, length, u, t, v_mt=speed, **kw)
    for k in range(2):
        alone = simulate_mtu(two.select([k]), lambda x: length(x)[k], lambda x: u(x)[k], t,
                             v_mt=lambda x: speed(x)[k], **kw)
        err = np.abs(alone.tendon_force[:, 0] - both.tendon_force[:, k]) / two.max_isometric_force[k]
        assert err.max() < 1e-5


def test_inputs_are_checked(two):
    t = np.linspace(0.0, 1.0, 11)
    L = np.tile(_rest_length(two), (11, 1))
    u = np.full(11, 0.5)
    with pytest.raises(DataError, match="tendon"):
        simulate_mtu(two, L, u, t, tendon="elastic")
    with pytest.raises(DataError, match="strictly increasing"):
        simulate_mtu(two, L, u, t[::-1])
    with pytest.raises(DataError, match=r"l_mt samples must have shape \(11,\) or \(11, 2\)"):
        simulate_mtu(two, L[:5], u, t)
    with pytest.raises(DataError, match="NaN"):
        simulate_mtu(two, L, np.where(t > 0.5, np.nan, u), t)
    with pytest.raises(DataError, match="v_mt"):
        simulate_mtu(two, lambda x: L[0], u, t)


def test_a_singular_initial_state_is_reported():
    p = default_parameters("DeGrooteFregly2016Muscle", ["m0"])
    t = np.linspace(0.0, 0.1, 11)
    with pytest.raises(SolverError, match="initial state"):
        simulate_mtu(p, np.full(11, _rest_length(p, 0.02)[0]), np.zeros(11), t, initial_activation=0.0,
                     initial_state=0.5)


# ------------------------------------------------------------------------------------------
# the damped closed-form MTU
# ------------------------------------------------------------------------------------------
def _ten_seconds(p):
    """10 s of stretch-shorten cycles, 0.4 l_opt, frequency 0.25 -> 2 Hz (fiber speed up to
    ~0.5 v_max with a passive muscle)."""
    l0, lopt = _rest_length(p), np.asarray(p.optimal_fiber_length)

    def length(t):
        return l0 + 0.4 * lopt * math.sin(2 * math.pi * (0.25 * t + 0.0875 * t * t))

    def speed(t):
        return 0.4 * lopt * 2 * math.pi * (0.25 + 0.175 * t) * math.cos(2 * math.pi * (0.25 * t + 0.0875 * t * t))
    return length, speed


@pytest.mark.parametrize("family", ["thelen2003", "degroote2016"])
def test_damped_mtu_runs_ten_seconds_at_zero_activation(two, family):
    p = two.replace(minimum_activation=0.0)
    if family == "degroote2016":
        p = default_parameters("DeGrooteFregly2016Muscle", list(two.names), **{
            k: np.asarray(getattr(two, k)) for k in ("max_isometric_force", "optimal_fiber_length",
                                                     "tendon_slack_length", "pennation_at_optimal")},
            tendon_strain_at_one_norm_force=two.FmaxTendonStrain)
    t = np.linspace(0.0, 10.0, 1001)
    length, speed = _ten_seconds(p)
    r = simulate_mtu(p, length, lambda x: np.zeros(2), t, v_mt=speed, tendon="damped",
                     activation_dynamics=False, rtol=1e-5, atol=1e-7)
    assert np.all(r.activation == 0.0)
    for name in MTU_OUTPUTS:
        assert np.all(np.isfinite(getattr(r, name)))
    # a passive muscle: the tendon carries the passive fiber force plus the damper's share
    # (DeGroote's tendon curve goes down to -0.2 F0 below the slack length; Thelen's to 0)
    floor = 0.0 if family == "thelen2003" else -0.2
    assert floor <= r.normalized_tendon_force.min() and r.normalized_tendon_force.max() < 0.5
    vmax = p.max_contraction_velocity * p.optimal_fiber_length
    assert 0.3 < (np.abs(r.fiber_velocity) / vmax).max() <= 0.5


def test_damped_mtu_stays_within_3_percent_of_the_compliant_model(two):
    """The same 10 s trial at u = 0 (Thelen clamps the activation to 0.01 in both models),
    where |v| <= 0.5 v_max. The damper adds beta v~ F0 to the fiber force, so the agreement
    needs beta <= ~0.05, the default (with Millard's 0.1 the difference reaches 4-5% F0 here)."""
    t = np.linspace(0.0, 10.0, 1001)
    length, speed = _ten_seconds(two)
    zero = lambda x: np.zeros(2)  # noqa: E731
    kw = dict(v_mt=speed, activation_dynamics=False, rtol=1e-4, atol=1e-6)
    co = simulate_mtu(two, length, zero, t, tendon="compliant", **kw)
    da = simulate_mtu(two, length, zero, t, tendon="damped", **kw)  # default damping
    vmax = two.max_contraction_velocity * two.optimal_fiber_length
    slow = np.abs(co.fiber_velocity) <= 0.5 * vmax
    assert slow.mean() > 0.99
    err = np.abs(da.tendon_force - co.tendon_force) / two.max_isometric_force
    assert err[slow].max() < 0.03


# ------------------------------------------------------------------------------------------
# the command line
# ------------------------------------------------------------------------------------------
def test_mtu_simulate_command(tmp_path, two):
    t = np.linspace(0.0, 1.0, 201)
    length, _ = _sine_length(two.select([0]))
    write_storage(tmp_path / "L.sto", t, ["soleus_r"], np.array([length(x)[0] for x in t])[:, None])
    tu = np.linspace(0.0, 1.0, 101)
    u = np.where((tu > 0.2) & (tu < 0.6), 0.7, 0.01)
    write_storage(tmp_path / "U.sto", tu, ["/forceset/tib_ant_r", "/forceset/soleus_r"], np.c_[0 * u, u])
    assert main(["mtu-simulate", "--model", str(MODEL), "--muscle", "soleus_r", "--length", str(tmp_path / "L.sto"),
                 "--excitation", str(tmp_path / "U.sto"), "--out", str(tmp_path / "out")]) == 0
    out = read_storage(tmp_path / "out" / "soleus_r_mtu.sto")
    assert out.labels == list(MTU_OUTPUTS)
    np.testing.assert_allclose(out.time, t)
    # the same simulation through the Python API
    from scipy.interpolate import CubicSpline
    spline = CubicSpline(t, [length(x)[0] for x in t])
    pl = PiecewiseLinear(tu, u)
    r = simulate_mtu(two.select([0]), spline, pl, t, v_mt=spline.derivative(),
                     max_step=float(np.min(np.diff(tu))))   # the command's default step bound
    np.testing.assert_allclose(out.column("tendon_force"), r.tendon_force[:, 0], rtol=1e-12)
    np.testing.assert_allclose(out.column("excitation"), [pl(x) for x in t], rtol=1e-15)
    assert out.column("activation").max() > 0.6


def test_mtu_simulate_command_names_a_missing_column(tmp_path, capsys):
    t = np.linspace(0.0, 1.0, 11)
    write_storage(tmp_path / "L.sto", t, ["a", "b"], np.full((11, 2), 0.3))
    write_storage(tmp_path / "U.sto", t, ["soleus_r"], np.full((11, 1), 0.1))
    rc = main(["mtu-simulate", "--model", str(MODEL), "--muscle", "soleus_r", "--length", str(tmp_path / "L.sto"),
               "--excitation", str(tmp_path / "U.sto"), "--out", str(tmp_path)])
    assert rc == 2
    assert "no length column for muscle 'soleus_r'" in capsys.readouterr().err


# ------------------------------------------------------------------------------------------
# robustness: rigid-tendon muscles in the fully-activated state, fibers on their clamp
# ------------------------------------------------------------------------------------------
def test_fully_activated_with_a_rigid_muscle_over_many_jacobians(gait2392):
    """glut_med2_r (l_s/l_opt = 0.63) is rigid in the fully-activated formulation: its state is
    unused. Kept in the ODE with a zero rate, scipy's finite-difference Jacobian grew its step
    tenfold per evaluation until the perturbed state overflowed ("Factor is exactly singular"
    on this trial, some 320 Jacobians in). The elastic muscle's state must equal the independent
    integrator of the compliant static optimization (biomech.inverse)."""
    from scipy.interpolate import CubicHermiteSpline

    from biomech.inverse.so_fully_activated import integrate_fully_activated
    q = gait2392.select(["vas_int_r", "glut_med2_r"])
    assert (q.tendon_slack_length / q.optimal_fiber_length)[1] <= 1.0
    t = np.linspace(0.0, 3.5, 351)
    w = 2 * math.pi * 4.0
    L = _rest_length(q) + 0.4 * q.optimal_fiber_length * np.sin(w * t)[:, None]
    V = 0.4 * q.optimal_fiber_length * w * np.cos(w * t)[:, None]
    path = CubicHermiteSpline(t, L, V, axis=0)
    u = lambda x: np.full(2, 0.5 + 0.4 * math.sin(2 * math.pi * 3.1 * x))  # noqa: E731
    r = simulate_mtu(q, path, u, t, v_mt=path.derivative(), tendon="fully-activated")
    assert r.njev > 330                      # enough Jacobians for the old failure
    ref = integrate_fully_activated(q.select([0]), t, L[:, :1], V[:, :1])
    assert np.abs(r.tendon_state[:, 0] - ref[:, 0]).max() < 1e-4
    assert np.all(r.tendon_state[:, 1] == r.tendon_state[0, 1])  # the rigid muscle's is unused
    np.testing.assert_allclose(r.tendon_force, r.activation * r.details.active_force_at_full_activation
                               + r.details.passive_force, rtol=1e-12)


@pytest.fixture(scope="module")
def semimembranosus_running():
    """semimem_r on the Hamner running trial, 0.6-0.9 s: its fiber shortens onto its minimum
    length (Thelen's clamp) with a slack tendon, is held there, and is released."""
    import biomech as bm
    from biomech.numerics.coordinates import prepare_coordinates
    from scipy.interpolate import CubicHermiteSpline
    model = load("hamner")
    kin = prepare_coordinates(model, read_storage(DATA / "hamner/subject02_running_ik.mot"), 0.6, 0.9, 6.0)
    k = [model.muscles.index("semimem_r")]
    geo = bm.muscle_geometry(model, kin.q, kin.v)
    path = CubicHermiteSpline(kin.time, geo.lengths[:, k], geo.speeds[:, k], axis=0)
    return model.muscles.params.select(k), path, np.linspace(kin.time[0], kin.time[-1], 301)


@pytest.mark.parametrize("tendon", ["compliant", "fully-activated"])
def test_a_fiber_held_on_its_minimum_length_clamp(semimembranosus_running, tendon):
    """BDF at rtol 1e-6 stalled here ("Required step size is less than spacing between
    numbers") where the fiber reaches the clamp: OpenSim's rule (a clamped fiber does not
    shorten) makes dF/dt jump there. The clamp is now a mode switch; the physics is OpenSim's:
    held, the fiber sits at its minimum length with zero velocity and the tendon takes the MTU
    velocity; free, it never goes below its minimum length. Against an independent explicit
    integration (fixed-step RK4 of the plain OpenSim-rule derivative, which steps through the
    jump at first order)."""
    from biomech.muscle.geometry import minimum_fiber_length
    q, path, t = semimembranosus_running
    a = 0.3
    kw = dict(v_mt=path.derivative(), tendon=tendon, activation_dynamics=False)
    r = simulate_mtu(q, path, np.full(t.size, a), t, **kw)
    assert r.segments >= 3                                # held, and released
    held = r.details.fiber_clamped if tendon == "compliant" else r.details.at_full_activation.fiber_clamped
    held = held[:, 0]
    assert 10 < held.sum() < t.size - 10
    lmin = minimum_fiber_length(q)[0]
    fiber = r.fiber_length[:, 0]
    assert np.all(fiber >= lmin * (1 - 1e-9))
    # (a held state moves off the clamp by ~1e-5 l_s where 0 < F < STIFFNESS_FLOOR_FORCE: the
    # rate takes the floor stiffness there, not the curve's)
    np.testing.assert_allclose(fiber[held], lmin, rtol=1e-4)
    assert np.all(r.fiber_velocity[held, 0] == 0.0)
    res = r.details if tendon == "compliant" else r.details.at_full_activation
    along = r.mtu_length[:, 0] - res.tendon_length[:, 0]
    assert np.ptp(along[held]) < 2e-5 * q.tendon_slack_length[0]   # the tendon takes the MTU velocity
    # tighter tolerance: the same solution
    fine = simulate_mtu(q, path, np.full(t.size, a), t, rtol=1e-9, atol=1e-11, **kw)
    assert np.abs(fine.tendon_state - r.tendon_state).max() < 1e-5
    # an explicit fixed-step integration of OpenSim's rule
    fast = CompliantDerivative(q)
    act = np.array([a if tendon == "compliant" else 1.0])
    dpath = path.derivative()
    f = lambda s, F: fast(path(s), dpath(s), act, F)  # noqa: E731
    h = 1e-4
    n = int(round((t[-1] - t[0]) / h))
    F = fine.tendon_state[0].copy()
    ts, Fs = [t[0]], [F[0]]
    for i in range(n):
        s = t[0] + i * (t[-1] - t[0]) / n
        hh = (t[-1] - t[0]) / n
        k1 = f(s, F)
        k2 = f(s + hh / 2, F + hh / 2 * k1)
        k3 = f(s + hh / 2, F + hh / 2 * k2)
        k4 = f(s + hh, F + hh * k3)
        F = F + hh / 6 * (k1 + 2 * k2 + 2 * k3 + k4)
        ts.append(s + hh)
        Fs.append(F[0])
    rk4 = np.interp(t, ts, Fs)
    assert np.ptp(rk4) > 0.1
    assert np.abs(rk4 - fine.tendon_state[:, 0]).max() < 2e-3
