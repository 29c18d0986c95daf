"""The fast Millard kernels of forward dynamics against the reference implementations:

- :class:`~biomech.muscle.bezier_polynomial.BezierPolynomials` (power basis, tabulated start, one
  Newton step) against :class:`~biomech.muscle.quintic_bezier.SegmentedQuinticBezier` (OpenSim's
  SmoothSegmentedFunction port) for every Millard curve, inside and outside the domains;
- :func:`~biomech.muscle.millard_damped.damped_fiber_velocity` (one quintic in the Bezier
  parameter) against the balance with the reference curve;
- the forward group of damped Millard muscles (tendon-length state) against
  :func:`biomech.muscle.tendon.compliant_tendon` at the same tendon length.

On gait10dof18musc (beta 0.1, the model the kernels were developed on), gait2392's Millard
version (92 muscles) and the LaiArnold drop-jump model (80 muscles, beta 0.01).
"""
import warnings

import numpy as np
import pytest

import biomech as bm
from biomech.errors import SolverError
from biomech.forward.muscles import MAX_FIBER_LENGTH, MuscleDynamics
from biomech.muscle import curves_millard2012 as cm
from biomech.muscle import tendon as mtu
from biomech.muscle.bezier_polynomial import BezierPolynomials
from biomech.muscle.curves import get_curves
from biomech.muscle.geometry import fiber_length_from_along_tendon
from biomech.muscle.millard_damped import damped_fiber_velocity
from conftest import DATA, MODELS

FILES = {"gait10dof": DATA / "gait10dof18musc" / "gait10dof18musc.osim",
         "gait2392_millard": DATA / "gait2392" / "gait2392_millard2012muscle.osim",
         "laiarnold": MODELS["laiarnold"]}
_CACHE = {}


def _params(name):
    if name not in _CACHE:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _CACHE[name] = bm.load_model(FILES[name])
    return _CACHE[name]


CURVES = {"tendon": (cm.tendon_force_length_curve, 0.97, 1.12), "fl": (cm.active_force_length_curve, 0.2, 2.0),
          "fpe": (cm.fiber_force_length_curve, 0.7, 2.2), "fv": (cm.force_velocity_curve, -1.4, 1.4)}


@pytest.mark.parametrize("name", list(FILES))
def test_power_basis_curves_equal_the_bezier_curves(name):
    p = _params(name).muscles.params
    rng = np.random.default_rng(3)
    built = {k: b(p) for k, (b, _, _) in CURVES.items()}
    stacked = BezierPolynomials([built["fl"], built["fpe"]])  # two curves in one evaluation
    for key, (_, lo, hi) in CURVES.items():
        x = rng.uniform(lo, hi, (400, p.n_muscles))
        x[0] = built[key].A[:, 0, 0]       # the domain's ends and a segment joint exactly
        x[1] = built[key].A[:, -1, 5]
        x[2] = built[key].A[:, 1, 0]
        y_ref, d_ref = built[key](x)
        y, d = BezierPolynomials([built[key]])(x)
        np.testing.assert_allclose(y, y_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(y_ref).max()), err_msg=key)
        np.testing.assert_allclose(d, d_ref, rtol=1e-9, atol=1e-9, err_msg=key)
        if key in ("fl", "fpe"):
            both, _ = stacked(np.concatenate([x, x], axis=-1), derivative=False)
            part = both[:, :p.n_muscles] if key == "fl" else both[:, p.n_muscles:]
            np.testing.assert_allclose(part, y_ref, rtol=0, atol=1e-12 * max(1.0, np.abs(y_ref).max()))


@pytest.mark.parametrize("name", list(FILES))
def test_damped_fiber_velocity_solves_the_balance_with_the_reference_curve(name):
    p = _params(name).muscles.params
    nm = p.n_muscles
    rng = np.random.default_rng(5)
    n = 300
    a, fl = rng.uniform(0, 1, (n, nm)), rng.uniform(0, 1, (n, nm))
    fl[:5] = 0.0                                       # a f_L = 0: the damper alone
    fpe = rng.uniform(0, 0.5, (n, nm))
    target = rng.uniform(-1.0, 2.5, (n, nm))           # beyond +-v_max too
    beta = np.asarray(p.fiber_damping, float)
    fv = BezierPolynomials([cm.force_velocity_curve(p)])
    v, f, ok, start = damped_fiber_velocity(fv, a * fl, fpe, beta, target)
    assert ok.all()
    # the balance with OpenSim's curve (the reference port) holds to 1e-12 of the force; it rises
    # at least beta per unit velocity, so the velocity is within 1e-12 / beta of the exact root
    f_ref, _ = get_curves("millard2012").force_velocity(v, p, a)
    resid = a * fl * f_ref + fpe + beta * v - target
    assert np.abs(resid / np.maximum(1.0, np.abs(target))).max() < 1e-12
    np.testing.assert_allclose(f, f_ref, atol=1e-12)
    assert (np.abs(v) > 1).mean() > 0.05                  # the linear extensions were exercised
    # started from the solution of a nearby balance, the same answer
    v2, _, ok2, _ = damped_fiber_velocity(fv, a * fl, fpe, beta, target + 1e-3, start=start)
    v3, _, _, _ = damped_fiber_velocity(fv, a * fl, fpe, beta, target + 1e-3)
    assert ok2.all()
    np.testing.assert_allclose(v2, v3, rtol=0, atol=1e-10)


def test_not_converged_raises_instead_of_returning_nan():
    p = _params("gait10dof").muscles.params
    curve = BezierPolynomials([cm.active_force_length_curve(p)])
    x = np.full(p.n_muscles, 1.1)
    x[3] = np.nan
    with pytest.raises(SolverError, match="did not converge"):
        curve(x, "fl")
    fv = BezierPolynomials([cm.force_velocity_curve(p)])
    t = np.full(p.n_muscles, 0.5)
    t[2] = np.nan
    v, _, ok, _ = damped_fiber_velocity(fv, np.full(p.n_muscles, 0.5), 0.0 * t, np.asarray(p.fiber_damping), t)
    assert not ok[2] and ok[np.arange(p.n_muscles) != 2].all()


@pytest.mark.parametrize("name", ["gait10dof", "laiarnold"])
def test_forward_group_equals_compliant_tendon_at_the_same_tendon_length(name):
    """Tendon force, fiber velocity and length equal the muscle layer's compliant tendon with
    F~ = f_T(l_T) as state; ds/dt = dF~/dt k_iso / k_T(F~); a slack tendon carries no force
    and the state round-trips the fiber length."""
    model = _params(name)
    p = model.muscles.params
    md = MuscleDynamics(p, "compliant")
    assert md.ns == p.n_muscles and len(md.groups) == 1
    rng = np.random.default_rng(7)
    q = rng.uniform(*model.coord_range.T, size=(30, model.nq))
    geo = bm.muscle_geometry(model, q, rng.normal(size=q.shape))
    a = rng.uniform(0.0, 1.0, geo.lengths.shape)
    k_iso = np.asarray(p.fse_stiffness_at_one_norm_force, float)
    strain = rng.uniform(0.002, 0.05, geo.lengths.shape)  # taut tendons
    s = k_iso * strain
    F, ds = md.evaluate(geo.lengths, geo.speeds, a, s)
    ft, k_t = cm.tendon_force_length(1.0 + strain, p)
    d_ref, res = mtu.compliant_tendon(p, geo.lengths, geo.speeds, a, ft, floor=1e-12)
    np.testing.assert_allclose(F, res.tendon_force, rtol=1e-11, atol=1e-9)
    # where the fiber is shorter than forward's guard MAX_FIBER_LENGTH (random poses and strains
    # put some at 10 optimal lengths and more)
    real = res.normalized_fiber_length < MAX_FIBER_LENGTH
    assert real.mean() > 0.5
    np.testing.assert_allclose(ds[real], (d_ref * k_iso / k_t)[real], rtol=1e-8, atol=1e-8)
    det = md.details(geo.lengths, geo.speeds, a, s)
    np.testing.assert_allclose(det["fiber_velocity"][real], res.fiber_velocity[real], rtol=1e-9, atol=1e-10)
    np.testing.assert_allclose(det["fiber_length"][real], res.fiber_length[real], rtol=1e-12)
    # slack: no force, and fiber length -> state -> fiber length is the identity
    l_mt = bm.muscle_geometry(model, model.default_q()).lengths
    l_t = np.asarray(p.tendon_slack_length) * (1.0 - 0.01)
    l_m, _ = fiber_length_from_along_tendon(p, l_mt - l_t)
    s0 = md.states_from_fiber_length(l_mt, l_m)
    assert np.all(s0 < 0)
    d0 = md.details(l_mt[None], geo.speeds[:1], a[:1], s0[None])
    np.testing.assert_allclose(d0["fiber_length"][0], l_m, rtol=1e-12)
    assert np.all(d0["tendon_force"] == 0)
    # static equilibrium in the state's terms: zero fiber velocity at zero MTU speed
    eq = md.equilibrium_states(l_mt, a[0])
    d1 = md.details(l_mt[None], 0 * geo.speeds[:1], a[:1], eq[None])
    taut = d1["tendon_force"][0] > 0
    assert taut.any()
    np.testing.assert_allclose(d1["fiber_velocity"][0][taut], 0.0, atol=1e-9)
