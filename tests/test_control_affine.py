"""Control-oriented MTU forms against the MTU layer: the closed-form MTU's control-affine form is
exact (identity with damped_tendon), the compliant linearization and the activation stage's
linearization match central finite differences, the compiled paths equal the generic ones."""
from __future__ import annotations

import numpy as np
import pytest

from biomech.control import (ActivationDynamics, ClosedFormMTU, activation_linearization,
                             closed_form_affine, compliant_linearization, linearize_mtu)
from biomech.muscle.activation import activation_derivative, excitation_from_activation
from biomech.io.osim_muscle_properties import with_curve_family
from biomech.muscle.tendon import compliant_tendon, damped_tendon

from conftest import load

SOLEUS = "soleus_r"


@pytest.fixture(scope="module")
def gait():
    model = load("gait2392")
    q = np.array(model.default_q(), float)
    import biomech as bm
    return model, bm.muscle_geometry(model, q).lengths


def _states(rng, lengths, n, a_lo=0.0, a_hi=1.0, f_lo=-0.05, f_hi=1.2):
    nm = lengths.size
    l = lengths * (1 + 0.05 * rng.standard_normal((n, nm)))
    v = 0.3 * rng.standard_normal((n, nm))
    a = rng.uniform(a_lo, a_hi, (n, nm))
    F = rng.uniform(f_lo, f_hi, (n, nm))
    return l, v, a, F


def _with_minimum_length_states(p, l, v, a, F):
    """Replace the first rows by MTUs so short that the fiber is at its minimum length."""
    l = l.copy()
    l[:3] = np.asarray(p.tendon_slack_length) * 1.001
    return l, v, a, F


def _term_scale(form, vn):
    """|k v_MT/l_s| + |k v_max v~/(l_s cos)|: the two terms damped_tendon's dF/dt sums."""
    return np.abs(form.hold_derivative) + np.abs(form.gain * form.beta * vn)


@pytest.mark.parametrize("family", ["native", "degroote2016", "millard2012", "zajac1989"])
def test_closed_form_affine_is_exact(gait, family):
    model, lengths = gait
    p = model.muscles.params if family == "native" else with_curve_family(model.muscles.params, family)
    rng = np.random.default_rng(3)
    l, v, a, F = _with_minimum_length_states(p, *_states(rng, lengths, 40))
    ref, res = damped_tendon(p, l, v, a, F)
    assert res.fiber_clamped.any()  # the held-fiber branch is exercised
    form = closed_form_affine(p, l, v, F)
    got = form.derivative_at_activation(a)
    scale = _term_scale(form, res.normalized_fiber_velocity)
    assert np.max(np.abs(got - ref) / np.maximum(scale, 1e-300)) < 1e-12
    # f and g do not depend on the activation; g > 0
    assert np.all(form.gain > 0)
    # the input maps are inverse to each other
    u = form.input_from_activation(a)
    back = form.activation_from_input(u)
    a_c = np.clip(a, np.nan_to_num(p.minimum_activation), 1.0)
    ok = np.isfinite(back)
    assert ok.mean() > 0.99
    assert np.max(np.abs(back[ok] - a_c[ok])) < 1e-10


def test_closed_form_affine_soleus_to_1e12(gait):
    """The issue's number: soleus, |f + g u(a) - damped_tendon| <= 1e-12 max(1, |dF/dt|)."""
    model, lengths = gait
    i = model.muscles.index(SOLEUS)
    p = model.muscles.params.select([i])
    rng = np.random.default_rng(4)
    n = 3000
    l = rng.uniform(0.27, 0.32, (n, 1))
    v = rng.uniform(-0.3, 0.3, (n, 1))
    a = rng.uniform(0, 1, (n, 1))
    F = rng.uniform(-0.05, 1.2, (n, 1))
    ref, _ = damped_tendon(p, l, v, a, F)
    got = closed_form_affine(p, l, v, F).derivative_at_activation(a)
    assert np.max(np.abs(got - ref) / np.maximum(1.0, np.abs(ref))) <= 1e-12


def test_compiled_closed_form_equals_generic(gait):
    model, lengths = gait
    p = model.muscles.params
    m = ClosedFormMTU(p)
    assert m.fused and not m.scalar
    rng = np.random.default_rng(5)
    l, v, a, F = _with_minimum_length_states(p, *_states(rng, lengths, 30))
    for k in range(l.shape[0]):
        ref, res = damped_tendon(p, l[k], v[k], a[k], F[k])
        form = closed_form_affine(p, l[k], v[k], F[k])
        scale = np.maximum(_term_scale(form, res.normalized_fiber_velocity), 1.0)
        assert np.max(np.abs(m.derivative(l[k], v[k], a[k], F[k]) - ref) / scale) < 1e-12
        t = m.terms(l[k], v[k], F[k])
        np.testing.assert_allclose(t.gain, form.gain, rtol=1e-12)
        np.testing.assert_allclose(t.net, form.net, rtol=1e-12, atol=1e-14)
        np.testing.assert_allclose(t.fl, form.fl, rtol=1e-12, atol=1e-300)
        assert np.array_equal(t.at_min, form.at_minimum_length)
        # scalar path, one muscle at a time (a few)
        for j in (k % p.n_muscles, model.muscles.index(SOLEUS)):
            ms = ClosedFormMTU(p.select([j]))
            assert ms.scalar
            d = ms.derivative(float(l[k, j]), float(v[k, j]), float(a[k, j]), float(F[k, j]))
            assert isinstance(d, float)
            assert abs(d - ref[j]) <= 1e-12 * max(scale[j], 1.0)


def test_activation_from_input_saturates_and_agrees(gait):
    model, lengths = gait
    i = model.muscles.index(SOLEUS)
    p = model.muscles.params.select([i])
    vec, sca = ClosedFormMTU(p, scalar=False), ClosedFormMTU(p)
    rng = np.random.default_rng(6)
    sides = set()
    n_nonpositive = 0
    for _ in range(300):
        l, v, F = rng.uniform(0.27, 0.32), rng.uniform(-0.3, 0.3), rng.uniform(-0.05, 1.0)
        u = rng.uniform(-1.0, 2.0)
        tv, ts = vec.terms(np.array([l]), np.array([v]), np.array([F])), sca.terms(l, v, F)
        av, sv = vec.activation_from_input(tv, np.array([u]))
        as_, ss = sca.activation_from_input(ts, u)
        assert abs(av[0] - as_) < 1e-12 and sv[0] == ss
        assert 0.01 <= as_ <= 1.0
        sides.add(ss)
        n_nonpositive += bool(K_nonpositive(sca, ts))
        if ss == 0.0:  # inside the reachable range: exact inverse
            assert abs(sca.input_from_activation(ts, as_) - u) < 1e-10
        else:          # saturated at the reachable end nearer to u
            K = sca.c1 * ts.net + sca.beta * sca.c0
            ends = [sca.input_from_activation(ts, 0.01), sca.input_from_activation(ts, 1.0)]
            end = (ends[1] if ss > 0 else ends[0]) if K > 0 else ends[0]
            assert (u > end) if ss > 0 else (u < end)
            assert abs(sca.input_from_activation(ts, as_) - end) < 1e-10
        if K_nonpositive(sca, ts):  # the line's negative f_V is not used: lowest activation
            assert as_ == 0.01
    assert sides == {-1.0, 0.0, 1.0}
    assert n_nonpositive > 0


def K_nonpositive(m, t):
    return m.c1 * t.net + m.beta * m.c0 <= 0


def _fd_check(f0, fp, fm, analytic, h):
    """Relative difference to the central difference at smooth points (forward and backward
    differences agree), and the fraction of smooth points."""
    fwd, bwd, cen = (fp - f0) / h, (f0 - fm) / h, (fp - fm) / (2 * h)
    smooth = np.abs(fwd - bwd) <= 1e-4 * np.maximum(1.0, np.abs(cen))
    rel = np.abs(analytic - cen) / np.maximum(1.0, np.abs(cen))
    return rel[smooth], smooth.mean()


@pytest.mark.parametrize("family", ["native", "degroote2016", "millard2012"])
def test_compliant_linearization_matches_finite_differences(gait, family):
    model, lengths = gait
    p = model.muscles.params if family == "native" else with_curve_family(model.muscles.params, family)
    rng = np.random.default_rng(7)
    l, v, a, F = _states(rng, lengths, 30, a_lo=0.02, a_hi=0.98, f_lo=-0.05)
    lin = compliant_linearization(p, l, v, a, F)
    h = 1e-6
    f = lambda aa, ff: compliant_tendon(p, l, v, aa, ff)[0]  # noqa: E731
    d0 = f(a, F)
    np.testing.assert_array_equal(lin.derivative, d0)
    for analytic, fp, fm in ((lin.d_activation, f(a + h, F), f(a - h, F)),
                             (lin.d_force, f(a, F + h), f(a, F - h))):
        rel, frac = _fd_check(d0, fp, fm, analytic, h)
        assert frac > 0.95
        assert np.max(rel) < 2e-6
        assert np.median(rel) < 1e-8
    # the local affine form predicts small activation changes to second order
    da = 1e-3
    pred = lin.predict(a + da)
    err = np.abs(pred - f(a + da, F)) / np.maximum(1.0, np.abs(d0))
    assert np.median(err) < 1e-5


@pytest.mark.parametrize("model_name", ["first_order", "degroote2016", "thelen2003_deprecated"])
def test_activation_linearization_matches_finite_differences(gait, model_name):
    model, _ = gait
    p = model.muscles.params
    rng = np.random.default_rng(8)
    a = rng.uniform(0.02, 0.98, (20, p.n_muscles))
    e = np.clip(a + rng.uniform(-0.5, 0.5, a.shape), 0, 1)
    e = np.where(np.abs(e - a) < 1e-3, a + 0.01, e)   # away from the switch at e = a
    da, de = activation_linearization(p, a, e, model_name)
    h = 1e-7
    r = lambda aa, ee: activation_derivative(p, aa, ee, model_name)  # noqa: E731
    np.testing.assert_allclose(da, (r(a + h, e) - r(a - h, e)) / (2 * h), rtol=1e-6, atol=1e-6)
    np.testing.assert_allclose(de, (r(a, e + h) - r(a, e - h)) / (2 * h), rtol=1e-6, atol=1e-6)


def test_activation_dynamics_compiled_equals_generic(gait):
    model, _ = gait
    p = model.muscles.params
    dyn = ActivationDynamics(p)
    assert dyn.fused
    rng = np.random.default_rng(9)
    a = rng.uniform(-0.1, 1.1, (50, p.n_muscles))
    e = rng.uniform(-0.2, 1.2, a.shape)
    np.testing.assert_array_equal(dyn.rate(a, e), activation_derivative(p, a, e))
    rate = rng.uniform(-30, 30, a.shape)
    np.testing.assert_allclose(dyn.excitation(a, rate), excitation_from_activation(p, a, rate), rtol=0, atol=1e-15)


def test_linearize_mtu_cascade(gait):
    model, lengths = gait
    p = model.muscles.params
    rng = np.random.default_rng(10)
    l, v, a, F = _states(rng, lengths, 5, a_lo=0.05, a_hi=0.9, f_lo=0.05)
    e = np.clip(a + 0.2, 0, 1)
    lin = linearize_mtu(p, l, v, a, F, e)
    A, B = lin.state_matrix(), lin.input_matrix()
    assert A.shape == (5, p.n_muscles, 2, 2) and B.shape == (5, p.n_muscles, 2, 1)
    assert np.all(A[..., 0, 1] == 0) and np.all(B[..., 1, 0] == 0)
    np.testing.assert_array_equal(A[..., 1, 0], compliant_linearization(p, l, v, a, F).d_activation)
    np.testing.assert_array_equal(lin.activation_rate, activation_derivative(p, a, e))
