"""Resource guards of forward simulation: a step budget, a wall-clock budget and a divergence
bound end the simulation with a flagged result (status 2, the guard named), never a hang."""
import numpy as np
import pytest
from conftest import load

from biomech.forward.dynamics import ForwardModel
from biomech.forward.integrate import integrate


@pytest.fixture(scope="module")
def arm():
    model = load("arm26", muscles=False)
    q = model.default_q()
    q[model.coord_index("r_shoulder_elev")] = 1.2  # raised: it falls
    fm = ForwardModel(model, q_fixed=q)
    return fm, fm.initial_state(q)


@pytest.mark.parametrize("method", ["BDF", "semi-implicit"])
def test_step_guard(arm, method):
    fm, x0 = arm
    res = integrate(fm, x0, 0.0, 1.0, method=method, max_steps=20, step=1e-3)
    assert res.status == 2 and "step guard" in res.message
    assert res.time[-1] < 1.0 and np.all(np.isfinite(res.q))
    full = integrate(fm, x0, 0.0, res.time[-1], method=method, step=1e-3, t_eval=res.time)
    np.testing.assert_allclose(res.q, full.q, atol=1e-6)  # what it returns is the simulation so far


@pytest.mark.parametrize("method", ["BDF", "semi-implicit"])
def test_wall_time_guard(arm, method):
    fm, x0 = arm
    res = integrate(fm, x0, 0.0, 5.0, method=method, max_wall_time=0.0, step=1e-3)
    assert res.status == 2 and "wall-time guard" in res.message and res.time[-1] < 5.0


@pytest.mark.parametrize("method", ["BDF", "semi-implicit"])
def test_divergence_guard(arm, method):
    """The raised arm falls from rest: its shoulder speed passes 1 rad/s, taken here as the bound."""
    fm, x0 = arm
    res = integrate(fm, x0, 0.0, 2.0, method=method, max_abs_state=1.0 + np.abs(x0).max(), step=1e-3)
    assert res.status == 2 and "divergence guard" in res.message
    assert np.abs(res.x).max() <= 1.0 + np.abs(x0).max()
