"""Activation dynamics against OpenSim 4.6 (tests/reference/make_muscle_curves.py) and the
inversion identity."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from biomech.muscle import activation_derivative, default_parameters, excitation_from_activation

REF = Path(__file__).parent / "reference" / "data"


@pytest.fixture(scope="module")
def ref():
    return np.load(REF / "muscle_activation.npz")


def test_first_order_matches_opensim(ref):
    a, u = ref["a"], ref["u"]
    for (ta, td, amin), rate in zip(ref["first_order_params"], ref["first_order_rate"]):
        p = default_parameters("Thelen2003Muscle", 1, activation_time_constant=ta,
                               deactivation_time_constant=td, minimum_activation=amin,
                               min_control=max(amin, 0.01))
        mine = activation_derivative(p, a[:, None, None], u[None, :, None], model="first_order")[..., 0]
        np.testing.assert_allclose(mine, rate, rtol=1e-12, atol=1e-12)
    # the grid covers activation below the minimum and excitation outside [0, 1]
    assert a.min() < 0 and u.min() < 0 and u.max() > 1


def test_degroote_matches_opensim(ref):
    a, u = ref["degroote_a"], ref["degroote_u"]
    for (ta, td, b), rate in zip(ref["degroote_params"], ref["degroote_rate"]):
        p = default_parameters("DeGrooteFregly2016Muscle", 1, activation_time_constant=ta,
                               deactivation_time_constant=td, activation_dynamics_smoothing=b)
        mine = activation_derivative(p, a[:, None, None], u[None, :, None])[..., 0]  # native
        np.testing.assert_allclose(mine, rate, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("cls,model", [("Thelen2003Muscle", "first_order"),
                                       ("Millard2012EquilibriumMuscle", "native"),
                                       ("DeGrooteFregly2016Muscle", "degroote2016"),
                                       ("Thelen2003Muscle_Deprecated", "native")])
def test_excitation_inverts_activation_dynamics(cls, model):
    p = default_parameters(cls, 3, activation_time_constant=[0.01, 0.015, 0.02],
                           deactivation_time_constant=[0.04, 0.05, 0.08])
    rng = np.random.default_rng(4)
    a = rng.uniform(0.02, 1.0, (200, 3))
    u = rng.uniform(0.0, 1.0, (200, 3))
    rate = activation_derivative(p, a, u, model=model)
    u2 = excitation_from_activation(p, a, rate, model=model)
    np.testing.assert_allclose(u2, u, atol=1e-10)
    np.testing.assert_allclose(activation_derivative(p, a, u2, model=model), rate,
                               rtol=1e-9, atol=1e-8)


def test_time_constants_at_the_extremes():
    p = default_parameters("Thelen2003Muscle", 1, minimum_activation=0.01)
    # activating from a = 0.01: tau = tau_a (0.5 + 1.5 a)
    r = activation_derivative(p, 0.01, 1.0)
    assert r[0] == pytest.approx(0.99 / (0.015 * (0.5 + 1.5 * 0.01)), rel=1e-14)
    # deactivating from a = 1: tau = tau_d / 2
    r = activation_derivative(p, 1.0, 0.0)
    assert r[0] == pytest.approx(-1.0 / (0.05 / 2.0), rel=1e-14)


@pytest.mark.parametrize("cls", ["Thelen2003Muscle", "DeGrooteFregly2016Muscle", "Thelen2003Muscle_Deprecated"])
def test_tracking_excitations_reproduce_the_activations_when_replayed(cls):
    """Excitations linear between samples, integrated forward by an independent tight
    integrator, reach the target activations at every sample; where a target is out of
    reach the excitation sits at its bound."""
    from scipy.integrate import solve_ivp
    from biomech.muscle.activation import excitations_tracking_activations

    p = default_parameters(cls, 3, activation_time_constant=[0.01, 0.015, 0.02],
                           deactivation_time_constant=[0.04, 0.05, 0.06])
    t = np.linspace(0.0, 0.5, 31)
    target = 0.35 + 0.25 * np.sin(2 * np.pi * np.outer(t, [2.0, 3.0, 1.5]) + [0.0, 1.0, 2.0])
    target[20:, 2] = 1.0  # a jump no excitation in [0, 1] can follow
    u, reached = excitations_tracking_activations(p, t, target)
    lo, hi = np.asarray(p.min_control), np.asarray(p.max_control)
    assert np.all(u >= lo) and np.all(u <= hi)

    def rhs(tt, a):
        k = min(int(np.searchsorted(t, tt, side="right")) - 1, t.size - 2)
        f = (tt - t[k]) / (t[k + 1] - t[k])
        return activation_derivative(p, a, u[k] + f * (u[k + 1] - u[k]))

    sol = solve_ivp(rhs, (t[0], t[-1]), target[0], t_eval=t, rtol=1e-10, atol=1e-12, max_step=1e-3)
    a_fwd = sol.y.T
    # the first-order models' rate has a kink at u = a, where the Runge-Kutta substeps lose
    # their order: 1e-4 of activation is the accuracy of the replay, not of the method
    np.testing.assert_allclose(a_fwd, reached, atol=1e-4)  # the returned activations are the replayed ones
    met = np.abs(a_fwd - target) < 1e-4
    at_bound = (u == lo) | (u == hi)
    assert np.all(met | at_bound)  # a target is met, or the excitation is at a bound trying to
    assert met[:, 0].all() and met.mean() > 0.8
    assert np.all(u[21:24, 2] == hi[2]) and a_fwd[20, 2] < 0.99  # the jump: full excitation, lagging activation
