"""The shared hybrid integrator (biomech.numerics.hybrid) on systems with analytic solutions:
a bouncing ball (a switch that changes the state), a mass that sticks to a floor while pressed
(a held mode and its release event), and the resource guards."""
import numpy as np
import pytest

from biomech.errors import SolverError
from biomech.numerics.hybrid import Guards, Modes, integrate_hybrid

G = 9.81


class Bounce(Modes):
    """Ball falling on the floor y = 0; at impact v -> -e v."""

    def __init__(self, e):
        self.e = e

    def events(self, mode):
        def floor(t, y):
            return y[0]
        floor.direction = -1.0
        return [floor]

    def switch(self, t, y, fired, mode):
        return t, np.array([0.0, -self.e * y[1]]), mode + 1

    def initial(self, t, y):
        return 0


def test_bouncing_ball_impact_times_are_analytic():
    h, e = 1.0, 0.8
    t_eval = np.linspace(0.0, 3.0, 301)
    res = integrate_hybrid(lambda t, y: np.array([y[1], -G]), (0.0, 3.0), np.array([h, 0.0]), t_eval,
                           method="RK45", modes=Bounce(e), rtol=1e-10, atol=1e-12)
    assert res.status == 0
    # impacts at t1 = sqrt(2h/g), then every 2 e^k v1 / g
    v1 = np.sqrt(2 * G * h)
    impacts = np.sqrt(2 * h / G) + np.concatenate([[0.0], np.cumsum(2 * v1 * e ** np.arange(1, 10) / G)])
    n = int((impacts <= 3.0).sum())
    assert res.segments == n + 1
    # the mode counts the bounces at every output
    expected = np.searchsorted(impacts, t_eval, side="left")
    assert np.array_equal(np.array(res.modes), expected)
    # height between the 2nd and 3rd impacts: ballistic from the floor at speed e^2 v1
    k = (t_eval > impacts[1]) & (t_eval < impacts[2])
    tt = t_eval[k] - impacts[1]
    np.testing.assert_allclose(res.y[k, 0], e * e * v1 * tt - 0.5 * G * tt ** 2, atol=1e-7)


class Stick(Modes):
    """A mass pushed down onto a floor by a force that changes sign at t = 1: held on the floor
    (mode True) while the net force pushes it down, free otherwise."""

    def initial(self, t, y):
        return True

    def events(self, held):
        if held:
            def lift(t, y):  # the net upward force turns positive
                return t - 1.0
            lift.direction = 1.0
            return [lift]
        return []

    def switch(self, t, y, fired, held):
        return t, y, False


def test_held_mode_releases_at_the_analytic_time():
    held = {"on": True}
    modes = Stick()

    def rhs(t, y):  # force per mass: (t - 1) g upward beyond the floor's hold
        return np.zeros(2) if held["on"] else np.array([y[1], (t - 1.0) * G])

    modes.activate = lambda mode: held.__setitem__("on", mode)
    t_eval = np.linspace(0.0, 2.0, 21)
    res = integrate_hybrid(rhs, (0.0, 2.0), np.zeros(2), t_eval, method="RK45", modes=modes, rtol=1e-10,
                           atol=1e-12)
    on = np.array(res.modes)
    assert on[t_eval <= 1.0].all() and not on[t_eval > 1.0].any()
    tt = t_eval[t_eval > 1.0] - 1.0
    np.testing.assert_allclose(res.y[t_eval > 1.0, 0], G * tt ** 3 / 6.0, rtol=1e-8)


def test_guards_end_with_a_flagged_result():
    t_eval = np.linspace(0.0, 10.0, 11)
    grow = integrate_hybrid(lambda t, y: y, (0.0, 10.0), np.ones(1), t_eval, method="RK45",
                            guards=Guards(max_abs_state=1e3))
    assert grow.status == 2 and "divergence" in grow.message
    assert grow.t[-1] < np.log(1e3) + 0.5 and np.all(np.abs(grow.y) <= 1e3)
    steps = integrate_hybrid(lambda t, y: -y, (0.0, 10.0), np.ones(1), t_eval, method="RK45",
                             guards=Guards(max_steps=5), rtol=1e-10, atol=1e-12)
    assert steps.status == 2 and "step guard" in steps.message and steps.steps == 6
    slow = integrate_hybrid(lambda t, y: -y, (0.0, 10.0), np.ones(1), t_eval, method="RK45",
                            guards=Guards(max_wall_time=0.0), rtol=1e-10, atol=1e-12)
    assert slow.status == 2 and "wall-time" in slow.message


def test_chattering_switches_raise_a_clear_error():
    class Chatter(Modes):
        def events(self, mode):
            def at_zero(t, y):
                return y[0]
            return [at_zero]

        def switch(self, t, y, fired, mode):
            return t, y, mode

    with pytest.raises(SolverError, match="chattering"):
        integrate_hybrid(lambda t, y: np.array([-1.0]), (0.0, 2.0), np.array([0.5]), np.linspace(0, 2, 5),
                         method="RK45", modes=Chatter())


def test_a_first_step_longer_than_a_segment_after_a_switch_is_dropped_there():
    """The first impact at sqrt(2/g) = 0.4515 s; the span ends 1e-5 s later: the last segment is
    shorter than the requested first step, which applies to the first segment only where it fits
    (solve_ivp refuses a first step beyond its span)."""
    t_hit = np.sqrt(2.0 / G)
    t1 = t_hit + 1e-5
    res = integrate_hybrid(lambda t, y: np.array([y[1], -G]), (0.0, t1), np.array([1.0, 0.0]), np.array([t1]),
                           method="RK45", modes=Bounce(0.8), rtol=1e-10, atol=1e-12, first_step=1e-3)
    assert res.status == 0 and res.segments == 2
    v = 0.8 * np.sqrt(2.0 * G)  # ballistic from the floor after the impact
    np.testing.assert_allclose(res.y[-1], [v * 1e-5 - 0.5 * G * 1e-10, v - G * 1e-5], atol=1e-9)
