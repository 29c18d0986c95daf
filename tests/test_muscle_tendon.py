"""Tendon formulations and OpenSim's rigid-tendon static-optimization force, against OpenSim 4.6
one-muscle models (tests/reference/make_muscle_dynamics.py) and physical identities."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest
from scipy.integrate import solve_ivp

import biomech.muscle as bm
from biomech.errors import SolverError
from biomech.muscle import MuscleParameters, default_parameters
from biomech.muscle.tendon import DEFAULT_DAMPING

REF = Path(__file__).parent / "reference" / "data"
CLASS = {"thelen2003": "Thelen2003Muscle", "millard2012": "Millard2012EquilibriumMuscle",
         "degroote2016": "DeGrooteFregly2016Muscle"}
# acceptance tolerances (relative to max(|reference|, scale))
RTOL = {"thelen2003": 1e-9, "degroote2016": 1e-9, "millard2012": 1e-6}


def close(mine, ref, rtol, scale):
    mine, ref = np.asarray(mine, float), np.asarray(ref, float)
    assert np.all(np.isfinite(mine))
    err = np.abs(mine - ref) / np.maximum(np.abs(ref), scale)
    assert err.max() <= rtol, f"max error {err.max():.3g} (rtol {rtol:g}) at {err.argmax()}"
    return err.max()


def load(family):
    d = np.load(REF / f"muscle_dynamics_{family}.npz")
    n = int(d["n_sets"])
    sets = []
    for k in range(n):
        over = {key[len("param_"):]: d[key][k] for key in d.files if key.startswith("param_")}
        over = {key: v for key, v in over.items() if np.isfinite(v)}
        sets.append(default_parameters(CLASS[family], [f"{family}_{k}"], **over))
    return d, sets


@pytest.fixture(scope="module", params=["thelen2003", "millard2012", "degroote2016"])
def reference(request):
    d, sets = load(request.param)
    return request.param, d, sets


# ------------------------------------------------------------------------------------------
# OpenSim references
# ------------------------------------------------------------------------------------------
def test_rigid_tendon_force_at_full_activation_matches_opensim(reference):
    family, d, sets = reference
    for k, p in enumerate(sets):
        lmt = d[f"rigid_path_length_{k}"][:, None, None]
        vmt = d[f"rigid_path_speed_{k}"][None, :, None]
        ref = d[f"rigid_force_{k}"]
        mine = bm.rigid_tendon_active_force_at_full_activation(p, lmt, vmt)[..., 0]
        ok = np.isfinite(ref)
        # OpenSim gives NaN (0/0) only for a straight DeGroote fiber of zero length
        assert np.all(ok) or (family == "degroote2016" and p.pennation_at_optimal[0] == 0)
        assert np.all(mine[~ok] == 0)
        if family != "degroote2016":
            assert np.any(ref == 0)  # clamped (too short) fibers give 0: the branch is tested
        close(mine[ok], ref[ok], RTOL[family], scale=1e-3 * p.max_isometric_force[0])


def test_millard_rigid_force_keeps_opensims_pennation_quirk():
    _, sets = load("millard2012")
    p = sets[1]  # pennated, l_opt = 0.06 m
    lmt = p.tendon_slack_length + p.optimal_fiber_length
    quirk = bm.rigid_tendon_active_force_at_full_activation(p, lmt, 0.0)
    true = bm.rigid_tendon_active_force_at_full_activation(p, lmt, 0.0, millard_pennation_as_opensim=False)
    r = bm.rigid_tendon(p, lmt, 0.0, 1.0)
    np.testing.assert_allclose(true, r.active_fiber_force * r.cos_pennation, rtol=1e-12)
    assert abs(quirk[0] - true[0]) > 1.0  # N: the difference is real at l_opt != 1 m


def test_compliant_tendon_matches_opensim(reference):
    family, d, sets = reference
    for k, p in enumerate(sets):
        g = lambda key: d[f"state_{key}_{k}"][:, None]  # noqa: E731
        lopt, vmax = p.optimal_fiber_length[0], p.max_contraction_velocity[0] * p.optimal_fiber_length[0]
        dft, res = bm.compliant_tendon(p, g("path_length"), g("path_speed"), g("activation"),
                                       g("norm_tendon_force"))
        tol = RTOL[family]
        close(res.fiber_length, g("fiber_length"), tol, scale=lopt)
        close(res.fiber_velocity, g("fiber_velocity"), tol, scale=vmax)
        close(res.tendon_velocity, g("tendon_velocity"), tol, scale=vmax)
        close(res.force_velocity_multiplier, g("fv"), tol, scale=1.0)
        f0 = p.max_isometric_force[0]
        close(res.active_fiber_force, g("active_fiber_force"), tol, scale=f0)
        close(res.passive_fiber_force, g("passive_fiber_force"), tol, scale=f0)
        if family == "degroote2016":
            close(dft, g("norm_tendon_force_derivative"), tol, scale=1.0)
        else:
            # dF~/dt = k~T v_T / l_s with OpenSim's tendon velocity
            _, dl = bm.get_curves(family).tendon_force_length_inverse(g("norm_tendon_force"), p)
            close(dft, g("tendon_velocity") / dl / p.tendon_slack_length, tol, scale=1.0)


def test_static_equilibrium_matches_opensim(reference):
    family, d, sets = reference
    for k, p in enumerate(sets):
        g = lambda key: d[f"equil_{key}_{k}"][:, None]  # noqa: E731
        ft = bm.static_equilibrium_tendon_force(p, g("path_length"), g("activation"))
        # OpenSim's own tolerances: Newton to 1e-8 F0 (Thelen, Millard), bisection 1e-10 (DeGroote)
        close(ft, g("norm_tendon_force"), 1e-7, scale=1.0)


# ------------------------------------------------------------------------------------------
# identities
# ------------------------------------------------------------------------------------------
def mixed():
    th = default_parameters("Thelen2003Muscle", ["t0", "t1"], pennation_at_optimal=[0.0, 0.3])
    mi = default_parameters("Millard2012EquilibriumMuscle", ["m0", "m1"],
                            pennation_at_optimal=[0.1, 0.2], fiber_damping=[0.1, 0.0])
    dg = default_parameters("DeGrooteFregly2016Muscle", ["d0", "d1"],
                            pennation_at_optimal=[0.0, 0.25], fiber_damping=[0.0, 0.05])
    return MuscleParameters.concatenate([th, mi, dg])


@pytest.mark.parametrize("curves", ["native", "degroote2016", "zajac1989", "thelen2003"])
def test_compliant_derivative_zero_at_static_equilibrium(curves):
    p = mixed()
    p = bm.with_curve_family(p, curves)
    rng = np.random.default_rng(1)
    shape = (20, p.n_muscles)
    lmt = p.tendon_slack_length * (1 + rng.uniform(0.0, 0.04, shape)) + \
        p.optimal_fiber_length * rng.uniform(0.7, 1.4, shape)
    a = rng.uniform(0.05, 1.0, shape)
    ft = bm.static_equilibrium_tendon_force(p, lmt, a, curves=curves)
    assert np.all((ft > 0) & (ft < 5))
    dft, res = bm.compliant_tendon(p, lmt, 0.0, a, ft, curves=curves)
    np.testing.assert_allclose(res.fiber_velocity, 0.0, atol=1e-9)
    np.testing.assert_allclose(dft, 0.0, atol=1e-6)
    np.testing.assert_allclose(res.fiber_force_along_tendon, res.tendon_force, rtol=1e-9)


def test_damped_and_fully_activated_derivatives_zero_at_their_equilibria():
    p = mixed()
    lmt = p.tendon_slack_length * 1.02 + p.optimal_fiber_length
    for formulation in ("damped", "fully-activated"):
        ft = bm.static_equilibrium_tendon_force(p, lmt, 0.4, formulation=formulation)
        if formulation == "damped":
            dft, res = bm.damped_tendon(p, lmt, 0.0, 0.4, ft)
        else:
            dft, fa = bm.fully_activated_tendon(p, lmt, 0.0, None, ft)
            res = fa.at_full_activation
        np.testing.assert_allclose(res.fiber_velocity, 0.0, atol=1e-9)
        np.testing.assert_allclose(dft, 0.0, atol=1e-6)


def test_fully_activated_force_is_linear_in_activation():
    p = mixed()
    rng = np.random.default_rng(2)
    lmt = p.tendon_slack_length * 1.03 + p.optimal_fiber_length * rng.uniform(0.8, 1.3, (5, 6))
    vmt = rng.uniform(-0.3, 0.3, (5, 6))
    fmax = rng.uniform(0.3, 1.2, (5, 6))
    forces = []
    for a in (0.2, 0.6, 1.0):
        dft, fa = bm.fully_activated_tendon(p, lmt, vmt, a, fmax)
        forces.append(fa.tendon_force)
        np.testing.assert_allclose(fa.tendon_force, a * fa.active_force_at_full_activation + fa.passive_force)
    np.testing.assert_allclose(forces[1] - forces[0], forces[2] - forces[1], rtol=1e-12)
    # at a = 1 the tendon carries the state's force, and the derivative is the compliant one
    np.testing.assert_allclose(forces[2], fmax * p.max_isometric_force, rtol=1e-10)
    undamped = p.replace(use_fiber_damping=False)
    dcomp, _ = bm.compliant_tendon(undamped, lmt, vmt, 1.0, fmax)
    np.testing.assert_allclose(dft, dcomp, rtol=1e-12)


def test_fully_activated_stiff_tendon_is_rigid():
    p = default_parameters("DeGrooteFregly2016Muscle", 2, tendon_slack_length=[0.05, 0.3],
                           optimal_fiber_length=[0.1, 0.1])
    lmt = p.tendon_slack_length + 0.09
    dft, fa = bm.fully_activated_tendon(p, lmt, 0.1, 1.0, 0.5)
    assert fa.rigid.tolist() == [True, False] and dft[0] == 0
    r = bm.rigid_tendon(p.replace(fiber_damping=0.0), lmt, 0.1, 1.0)
    assert fa.tendon_force[0] == pytest.approx(r.tendon_force[0], rel=1e-14)


def test_rigid_tendon_kinematics_and_forces():
    p = mixed()
    lmt = p.tendon_slack_length + 1.1 * p.optimal_fiber_length
    r = bm.rigid_tendon(p, lmt, 0.05, 0.7)
    np.testing.assert_allclose(r.fiber_length * r.cos_pennation + p.tendon_slack_length, lmt, rtol=1e-14)
    np.testing.assert_allclose(r.fiber_velocity, 0.05 * r.cos_pennation, rtol=1e-14)
    np.testing.assert_allclose(r.tendon_force, r.fiber_force_along_tendon, rtol=1e-14)
    passive = bm.rigid_tendon_passive_force(p, lmt, 0.05)
    np.testing.assert_allclose(passive, p.max_isometric_force * r.passive_force_length_multiplier
                               * r.cos_pennation, rtol=1e-14)
    short = bm.rigid_tendon_passive_force(p, p.tendon_slack_length + 0.8 * p.optimal_fiber_length)
    assert np.all(short[:2] == 0)  # Thelen: no passive force below optimal length


def test_damped_velocity_solves_its_linear_balance_and_is_finite_at_zero_activation():
    p = mixed()
    c1, c0 = bm.linear_force_velocity_fit(p)
    assert np.all(c1 > 0) and np.all((c0 > 0.8) & (c0 < 1.2))
    lmt = p.tendon_slack_length * 1.01 + p.optimal_fiber_length * 1.2
    for a in (0.0, 0.5):
        dft, r = bm.damped_tendon(p, lmt, 0.1, a, 0.3, fit=(c1, c0))
        beta = np.where(np.nan_to_num(p.fiber_damping) > 0, p.fiber_damping, DEFAULT_DAMPING)
        v = r.normalized_fiber_velocity
        a_used = r.activation  # clamped to minimum_activation (0.01 Thelen/Millard, 0 DeGroote)
        np.testing.assert_array_equal(a_used, np.maximum(a, np.nan_to_num(p.minimum_activation)))
        resid = (a_used * r.active_force_length_multiplier * (c1 * v + c0)
                 + r.passive_force_length_multiplier + beta * v - 0.3 / r.cos_pennation)
        np.testing.assert_allclose(resid, 0.0, atol=1e-12)
        assert np.all(np.isfinite(dft))


def test_damped_mtu_at_zero_activation_integrates_ten_seconds_without_nan():
    p = mixed().select([0, 3, 5])  # one muscle of each family (Millard undamped)
    l0 = p.tendon_slack_length + 1.15 * p.optimal_fiber_length
    amp = 0.15 * p.optimal_fiber_length  # +-15% of l_opt at 0.2 Hz
    w = 2 * np.pi * 0.2

    def lmt(t):
        return l0 + amp * np.sin(w * t), amp * w * np.cos(w * t)

    fit = bm.linear_force_velocity_fit(p)
    calls = []

    def rhs(t, y):
        l, v = lmt(t)
        dft, _ = bm.damped_tendon(p, l, v, 0.0, y, fit=fit)
        calls.append(t)
        return dft

    y0 = bm.static_equilibrium_tendon_force(p, lmt(0.0)[0], 0.0, formulation="damped")
    sol = solve_ivp(rhs, (0.0, 10.0), y0, method="BDF", rtol=1e-3, atol=1e-6,
                    jac_sparsity=np.eye(p.n_muscles))
    assert sol.success, sol.message
    assert np.all(np.isfinite(sol.y))
    assert np.all(sol.y > -0.05) and np.all(sol.y < 2.0)
    # passive only: the tendon force follows the passive fiber force closely (damped lag)
    l_end, _ = lmt(sol.t[-1])
    eq = bm.static_equilibrium_tendon_force(p, l_end, 0.0, formulation="damped")
    assert np.all(np.abs(sol.y[:, -1] - eq) < 0.05)


@pytest.mark.filterwarnings("ignore:invalid value:RuntimeWarning")
def test_nonfinite_results_raise():
    p = default_parameters("DeGrooteFregly2016Muscle", 1)
    lmt = p.tendon_slack_length + p.optimal_fiber_length
    with pytest.raises(SolverError, match="muscle0"):
        bm.compliant_tendon(p, lmt, 0.0, 0.0, 0.5)  # a f_L = 0: OpenSim's singularity
    dft, _ = bm.damped_tendon(p, lmt, 0.0, 0.0, 0.5)  # the damped MTU is fine there
    assert np.isfinite(dft).all()


def test_broadcasting_over_frames_equals_frame_by_frame():
    p = mixed()
    rng = np.random.default_rng(3)
    lmt = p.tendon_slack_length * 1.02 + p.optimal_fiber_length * rng.uniform(0.8, 1.2, (4, 6))
    vmt = rng.uniform(-0.2, 0.2, (4, 6))
    a = rng.uniform(0.1, 1.0, (4, 6))
    ft = rng.uniform(0.2, 0.8, (4, 6))
    d_all, r_all = bm.compliant_tendon(p, lmt, vmt, a, ft)
    for i in range(4):
        d_i, r_i = bm.compliant_tendon(p, lmt[i], vmt[i], a[i], ft[i])
        np.testing.assert_allclose(d_all[i], d_i, rtol=1e-13)
        np.testing.assert_allclose(r_all.fiber_velocity[i], r_i.fiber_velocity, rtol=1e-13, atol=1e-15)
