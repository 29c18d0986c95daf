"""The compiled kernels of the Millard and DeGroote families against their reference curves
and the muscle layer (identities): Millard's curve tables against the Bezier curves, the fused
tendon-force derivative against ``compliant_tendon`` (with and without fiber damping), the
fused activation a(F) against ``activation_for_tendon_force``; the fully activated state of
damped muscles is the compliant one at a = 1; a failed tendon integration is a flagged frame."""
import numpy as np
import pytest

import biomech as bm
from biomech.inverse import so_activation, so_fully_activated, so_tendon_dynamics
from biomech.muscle import curves_millard2012 as mc
from biomech.muscle.fast_activation import FiberActivation
from biomech.muscle.fast_compliant import CompliantDerivative
from biomech.muscle.tendon import compliant_tendon, fully_activated_tendon
from conftest import DATA, load

DEGROOTE = DATA / "gait2392" / "subject01_degroote2016.osim"


@pytest.fixture(scope="module")
def laiarnold():
    return load("laiarnold")


def _states(model, n, seed):
    rng = np.random.default_rng(seed)
    q = model.apply_couplers(0.4 * rng.uniform(*model.coord_range.T, size=(n, model.nq)))
    g = bm.muscle_geometry(model, q, rng.normal(size=q.shape))
    return rng, g


def _variants(p):
    return {"damped": p, "undamped": p.replace(use_fiber_damping=False, fiber_damping=0.0)}


def test_millard_tables_equal_the_bezier_curves(laiarnold):
    p = laiarnold.muscles.params
    k = mc.kernels(p)
    rng = np.random.default_rng(0)
    nm = p.n_muscles
    cases = [(k.fl, mc.active_force_length, rng.uniform(0.2, 2.0, (400, nm)), 2e-8),
             (k.fpe, mc.passive_force_length, rng.uniform(0.8, 1.9, (400, nm)), 1e-9),
             (k.fv, mc.force_velocity, rng.uniform(-1.2, 1.2, (400, nm)), 2e-7),
             (k.fv_inverse, mc.force_velocity_inverse, rng.uniform(-0.1, 1.6, (400, nm)), 2e-7)]
    for table, curve, x, tol in cases:
        y, dy = table(x)
        yr, dyr = curve(x, p)
        assert np.abs(y - yr).max() < tol
        assert np.abs(dy - dyr).max() < 1e-3 * np.abs(dyr).max()
    F = np.concatenate([rng.uniform(0.0, 2.0, (400, nm)), rng.uniform(0.0, 1e-3, (100, nm)), -np.ones((1, nm))])
    l, dl = k.tendon_length(F)
    lr, dlr = mc.tendon_force_length_inverse(F, p)
    assert np.abs(l - lr).max() < 1e-8
    firm = F > 1e-3
    assert np.abs(dl[firm] - dlr[firm]).max() < 1e-5 * np.abs(dlr[firm]).max()
    # a repeated muscle set reuses its muscles' tables
    tiled = mc.kernels(p.select(np.tile(np.arange(nm), 2)))
    np.testing.assert_array_equal(tiled.fl(np.tile(F[0], 2))[0], np.tile(k.fl(F[0])[0], 2))


def test_stacked_tables_equal_the_tables(laiarnold):
    """StackedTables (one pass over several tables, shared between muscle sets) give the
    tables' values and slopes bit for bit, inside, outside and at the ends of their domains."""
    p = laiarnold.muscles.params
    k = mc.kernels(p)
    rng = np.random.default_rng(3)
    nm = p.n_muscles
    for names, lo, hi in ((("fl", "fpe"), 0.0, 2.2), (("tendon",), 0.0, 2.0), (("fv",), -1.5, 1.5),
                          (("fl", "fpe", "fv"), -0.5, 2.0)):
        x = rng.uniform(lo, hi, (5, nm))
        x[0] = np.where(np.arange(nm) % 2, k.fl.a0[:nm], k.fl.a1[:nm]) if "fl" in names else 0.0
        for name, (y, dy) in zip(names, mc.stacked_tables(p, *names)(x)):
            y0, dy0 = getattr(k, name)(x)
            np.testing.assert_array_equal(y, y0)
            np.testing.assert_array_equal(dy, dy0)
    sub = np.array([3, 0, 7, 7])
    y, _ = mc.stacked_tables(p.select(sub), "fpe")(x[1, sub])[0]
    np.testing.assert_array_equal(y, mc.kernels(p.select(sub)).fpe(x[1, sub])[0])


def test_fused_activation_static_equilibrium_equals_the_muscle_layer(laiarnold):
    """The first tendon state of the compliant formulation (bisection on the compiled curves)
    against static_equilibrium_tendon_force on the Bezier curves."""
    from biomech.muscle.tendon import static_equilibrium_tendon_force
    p = laiarnold.muscles.params
    rng, g = _states(laiarnold, 2, 4)
    a = rng.uniform(0.0, 1.0, laiarnold.nm)
    ref = static_equilibrium_tendon_force(p, g.lengths, a, formulation="compliant")
    got = np.stack([FiberActivation(p).static_equilibrium(g.lengths[k], a) for k in range(2)])
    assert np.abs(got - ref).max() < 1e-6


@pytest.mark.parametrize("variant", ["damped", "undamped"])
def test_millard_fused_derivative_equals_the_muscle_layer(laiarnold, variant):
    p = _variants(laiarnold.muscles.params)[variant]
    rng, g = _states(laiarnold, 4, 1)
    fast = CompliantDerivative(p)
    for k in range(4):
        F = rng.uniform(-0.05, 1.2, laiarnold.nm)
        a = rng.uniform(0.0, 1.0, laiarnold.nm)
        ref = compliant_tendon(p, g.lengths[k], g.speeds[k], a, F)[0]
        got = fast(g.lengths[k], g.speeds[k], a, F)
        assert np.abs(got - ref).max() < 1e-6 * np.abs(ref).max()


@pytest.mark.parametrize("variant", ["millard damped", "millard undamped", "degroote"])
def test_fused_activation_equals_the_reference_inversion(laiarnold, variant):
    if variant == "degroote":
        model = bm.load_model(DEGROOTE)
        p = model.muscles.params
    else:
        model = laiarnold
        p = _variants(model.muscles.params)[variant.split()[1]]
    rng, g = _states(model, 3, 2)
    ev = FiberActivation(p)
    for k in range(3):
        F = rng.uniform(0.0, 1.2, (3, model.nm))
        c0, c1 = 300.0, -rng.uniform(0.0, 300.0, model.nm)
        ref = so_tendon_dynamics.activation_for_tendon_force(p, g.lengths[k], g.speeds[k], F, c0, c1)[0]
        got = ev.frame(g.lengths[k], g.speeds[k], c0, c1)(F)
        assert np.abs(got - ref).max() < 1e-6 * (1.0 + np.abs(ref).max())


def test_fully_activated_state_of_damped_muscles_is_the_compliant_one(laiarnold):
    """The cause of the singular Newton matrix: undamped at a = 1, an AddBiomechanics Millard
    muscle (damped, f_L = 0 below its active range) at its minimum-length clamp has an infinite
    f_V^-1. With its damper the derivative is finite and is the compliant one at a = 1."""
    p = load_ja1().muscles.params
    i = list(p.names).index("gasmed_l")
    q = p.select([i])
    l_mt, v_mt, F = np.array([0.4509148921536264]), np.array([-0.16191548657073568]), np.array([1.35e-9])
    d, fa = fully_activated_tendon(q, l_mt, v_mt, None, F)
    assert np.isfinite(d).all() and fa.at_full_activation.active_force_length_multiplier[0] == 0.0
    np.testing.assert_allclose(d, compliant_tendon(q, l_mt, v_mt, 1.0, F)[0], rtol=1e-12)
    np.testing.assert_allclose(so_tendon_dynamics.fully_activated_rate(q, l_mt, v_mt, F), d, rtol=1e-12)


def load_ja1():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return _ja1()


_JA1 = []


def _ja1():
    if not _JA1:
        _JA1.append(bm.load_model(DATA / "c3d-sprinter" / "JA1_optimized.osim"))
    return _JA1[0]


def test_failed_tendon_integration_flags_frames_not_the_formulation(monkeypatch):
    """A right-hand side that fails over part of the trial (here: a raised RuntimeError, as
    scipy's 'Factor is exactly singular') loses those frames, flagged, not the formulation."""
    model = load("gait2392")
    p = model.muscles.params
    t = np.linspace(0.0, 0.2, 21)
    L = (np.asarray(p.tendon_slack_length) + np.asarray(p.optimal_fiber_length))[None, :] * (
        1.0 + 0.01 * np.sin(20 * t)[:, None])
    V = np.gradient(L, t, axis=0)
    cls = type(CompliantDerivative(p))  # the Thelen kernel
    real = cls.__call__
    calls = {"n": 0}

    def failing(self, l_mt, v_mt, a, f):
        calls["n"] += 1
        if 40 < calls["n"] <= 43:  # a burst of failures
            raise RuntimeError("Factor is exactly singular")
        return real(self, l_mt, v_mt, a, f)

    monkeypatch.setattr(cls, "__call__", failing)
    with pytest.warns(UserWarning, match="restarted"):
        out = so_fully_activated.integrate_fully_activated(p, t, L, V)
    lost = ~np.isfinite(out).all(axis=1)
    assert 1 <= lost.sum() <= 3 and np.isfinite(out[-1]).all()
    # a lost frame is 'failed' in the static optimization, the others are solved


def test_degroote_activation_reach_and_held_excitation():
    """DeGroote's activation dynamics (no closed form): Runge-Kutta over a frame against a tight
    adaptive solution, and the held excitation that reaches an activation is its inverse."""
    from scipy.integrate import solve_ivp

    from biomech.muscle.activation import activation_derivative, held_activation, held_excitation_numeric

    p = bm.load_model(DEGROOTE).muscles.params
    rng = np.random.default_rng(4)
    a0 = rng.uniform(0.02, 0.9, p.n_muscles)
    u = rng.uniform(0.0, 1.0, p.n_muscles)
    a1 = held_activation(p, a0, u, 0.01)
    ref = solve_ivp(lambda t, y: activation_derivative(p, y, u), (0.0, 0.01), a0, rtol=1e-12, atol=1e-14).y[:, -1]
    assert np.abs(a1 - ref).max() < 1e-6
    np.testing.assert_allclose(held_excitation_numeric(p, a0, a1, 0.01), u, atol=1e-9)
    lo, hi = so_activation.activation_reach(p, a0, 0.01)
    assert np.all(lo < a0) and np.all(hi > a0) and np.all((lo <= a1) & (a1 <= hi))
