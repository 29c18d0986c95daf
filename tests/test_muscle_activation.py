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
