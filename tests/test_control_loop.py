"""Closed-loop tendon-force control of the soleus (issue 12): tracking requirements on the
dynamometer and walking protocols of examples/soleus_force_control.py, saturation and
anti-windup through zero force, the designed error dynamics of feedback linearization on the
closed-form plant (analytic), and the plant integrator against scipy's Radau/DOP853."""
from __future__ import annotations

import importlib.util
import math

import numpy as np
import pytest
from scipy.integrate import solve_ivp

from biomech.control import (ActivationStage, ClosedFormMTU, MTUPlant, MTUTrajectory,
                             feedback_linearization, pi_feedforward, simulate_closed_loop)
from biomech.muscle.activation import activation_derivative
from biomech.muscle.tendon import compliant_tendon, damped_tendon

from conftest import ROOT

CONTROLLERS = ("feedback-linearization", "pi-feedforward")


def _example():
    spec = importlib.util.spec_from_file_location("soleus_force_control", ROOT / "examples" / "soleus_force_control.py")
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    return mod


@pytest.fixture(scope="module")
def ex():
    return _example()


@pytest.fixture(scope="module")
def model(ex):
    return ex.load()


@pytest.fixture(scope="module")
def dynamometer(ex, model):
    cases, traj, params = ex.dynamometer_cases(model)
    return cases, ex.run_cases(params, traj)


@pytest.fixture(scope="module")
def walking(ex, model):
    traj, params, _ = ex.walking_case(model)       # compliant SO of 0.5-2.0 s, ~5 s
    return ex.run_cases(params, traj)


def test_dynamometer_protocol(dynamometer):
    cases, _ = dynamometer
    assert len(cases) == 18  # 3 angles x 3 levels x (step, ramp)
    assert {c["level"] for c in cases} == {0.2, 0.5, 0.8}


@pytest.mark.parametrize("plant,limit", [("damped", 1.0), ("compliant", 5.0)])
def test_tracking_error_dynamometer(dynamometer, plant, limit):
    _, results = dynamometer
    for kind in CONTROLLERS:
        rms = results[kind, plant].rms_error()        # % of F0, one per case
        assert rms.shape == (18,)
        assert np.all(rms < limit), (kind, plant, rms)


@pytest.mark.parametrize("plant,limit", [("damped", 1.0), ("compliant", 5.0)])
def test_tracking_error_walking(walking, plant, limit):
    for kind in CONTROLLERS:
        res = walking[kind, plant]
        assert res.time[0] == pytest.approx(0.5, abs=1e-5) and res.time[-1] > 1.99
        assert res.target.max() > 1500.0        # the push-off peak of the SO soleus force (N)
        assert res.rms_error()[0] < limit, (kind, plant, res.rms_error())


def test_commands_inside_unit_interval(dynamometer, walking):
    for results in (dynamometer[1], walking):
        for (kind, plant), res in results.items():
            for x in (res.command, res.activation_command, res.activation):
                assert np.all(np.isfinite(x))
                assert x.min() >= 0.0 and x.max() <= 1.0, (kind, plant)
            if plant == "compliant":
                assert res.command_kind == "excitation"


def _sine_through_zero(model, ex):
    """0.3 F0 sin(2 pi t) at the 10 deg length: half the time the target is negative
    (unreachable: the muscle cannot push), then it comes back through zero."""
    i = model.muscles.index(ex.MUSCLE)
    _, traj, _ = ex.dynamometer_cases(model, angles_deg=(10.0,), levels=(0.2,))
    l = float(traj.length(0.0)[0, 0])
    p = model.muscles.params.select([i])
    f0 = float(p.max_isometric_force[0])
    t = np.round(np.arange(0.0, 2.0 + 5e-4, 1e-3), 12)
    w = 2 * np.pi
    traj = MTUTrajectory(t, np.full_like(t, l), 0.3 * f0 * np.sin(w * t), mtu_speed=0 * t,
                         target_rate=0.3 * f0 * w * np.cos(w * t))
    return p, traj


@pytest.mark.parametrize("plant", ["damped", "compliant"])
def test_target_through_zero_force(model, ex, plant):
    p, traj = _sine_through_zero(model, ex)
    for kind, build in (("feedback-linearization", feedback_linearization), ("pi-feedforward", pi_feedforward)):
        errors = {}
        for anti_windup in (True, False):
            stage = ActivationStage(p, 1e-3) if plant == "compliant" else None
            ctl = build(ClosedFormMTU(p, scalar=False), stage=stage, anti_windup=anti_windup)
            res = simulate_closed_loop(ctl, MTUPlant(p, plant), traj)
            assert np.all(np.isfinite(res.force))
            assert res.command.min() >= 0.0 and res.command.max() <= 1.0
            # while the target is negative the controller sits at the lower limit
            neg = (res.time > 0.6) & (res.time < 0.95)
            assert np.all(res.saturation[neg] == -1.0)
            k = (res.time > 1.2) & (res.time < 1.45)     # after the target came back through zero
            errors[anti_windup] = np.sqrt(np.mean(res.error[k] ** 2)) / res.f0[0] * 100
            if anti_windup:
                assert abs(ctl.integral[0]) < 0.02          # no wind-up
        limit = 2.0 if plant == "damped" else 5.0
        assert errors[True] < limit, (kind, plant, errors)
        assert errors[False] > 5 * errors[True]             # without anti-windup it winds up


def test_feedback_linearization_error_dynamics_on_closed_form_plant(model, ex):
    """Exact linearization: from an initial error e0 at a constant target the error follows
    e'' + kp e' + ki e = 0, here a double pole at w: e(t) = e0 (1 + w t) exp(-w t)."""
    i = model.muscles.index(ex.MUSCLE)
    p = model.muscles.params.select([i])
    _, traj, _ = ex.dynamometer_cases(model, angles_deg=(10.0,), levels=(0.5,))
    l = float(traj.length(0.0)[0, 0])
    f0 = float(p.max_isometric_force[0])
    t = np.linspace(0.0, 0.1, 11)
    target = 0.5 * f0
    tr = MTUTrajectory(t, np.full_like(t, l), np.full_like(t, target), mtu_speed=0 * t, target_rate=0 * t)
    w = 100.0
    e0 = -0.03 * f0                                       # start 3 % F0 above the target
    devs = {}
    for dt in (1e-3, 1e-4):
        ctl = feedback_linearization(ClosedFormMTU(p, scalar=False), kp=2 * w, ki=w * w, dt=dt)
        res = simulate_closed_loop(ctl, MTUPlant(p, "damped", substeps=4), tr, dt=dt,
                                   initial_force=target - e0, initial_activation=0.5)
        assert np.all(res.saturation == 0)
        # e(0) = e0 and de/dt(0) = -kp e0 (integrator at 0): e(t) = e0 (1 - w t) exp(-w t)
        e_analytic = -e0 * (1 - w * res.time) * np.exp(-w * res.time)     # force - target
        devs[dt] = np.max(np.abs(res.error[:, 0] - e_analytic)) / abs(e0)
    # the only deviation is the zero-order hold: first order in dt
    assert devs[1e-3] < 0.04 and devs[1e-4] < 0.004, devs
    assert 6 < devs[1e-3] / devs[1e-4] < 14, devs


def test_scalar_loop_equals_array_loop(model, ex):
    i = model.muscles.index(ex.MUSCLE)
    p = model.muscles.params.select([i])
    cases, traj, params = ex.dynamometer_cases(model, angles_deg=(10.0,), levels=(0.5,))
    col = 0
    t = traj.time
    tr = MTUTrajectory(t, traj.length(t)[:, col], traj.target(t)[:, col], mtu_speed=0 * t,
                       target_rate=traj.target_rate(t)[:, col])
    for build in (feedback_linearization, pi_feedforward):
        res = simulate_closed_loop(build(ClosedFormMTU(p, scalar=False)), MTUPlant(p, "damped"), tr, t1=0.8)
        ctl = build(ClosedFormMTU(p))
        plant = MTUPlant(p, "damped", scalar=True)
        assert ctl.model.scalar
        f0 = plant.f0
        plant.reset(res.force[0, 0] / f0, res.activation[0, 0])
        ctl.reset(activation=res.activation[0, 0])
        h = res.dt / plant.substeps
        force = []
        for k, tk in enumerate(res.time):
            force.append(plant.force * f0)
            grid = tk + h * np.arange(plant.substeps + 1)
            lengths = [float(x) for x in tr.length(grid)[:, 0]]
            speeds = [float(x) for x in tr.speed(grid)[:, 0]]
            u = ctl(lengths[0], speeds[0], plant.force * f0, float(res.target[k, 0]),
                    float(tr.target_rate(tk)[0, 0]))
            assert isinstance(u, float)
            plant.step(u, lengths, speeds, h)
        np.testing.assert_allclose(force, res.force[:, 0], rtol=1e-9, atol=1e-6)


@pytest.mark.parametrize("plant,method,window", [("damped", "DOP853", (0.25, 0.40)),
                                                 ("compliant", "Radau", (0.28, 0.34)),
                                                 ("compliant", "Radau", (1.27, 1.33))])
def test_plant_integration_against_scipy(model, ex, plant, method, window):
    """Replay the commands of a closed-loop run open loop with scipy (tight tolerances, the
    generic MTU functions) over each 1 ms interval: the ROS2 substeps agree to < 0.1 % F0."""
    i = model.muscles.index(ex.MUSCLE)
    p = model.muscles.params.select([i])
    _, traj, _ = ex.dynamometer_cases(model, angles_deg=(10.0,), levels=(0.8,))
    t = traj.time
    tr = MTUTrajectory(t, traj.length(t)[:, 0], traj.target(t)[:, 0], mtu_speed=0 * t,
                       target_rate=traj.target_rate(t)[:, 0])
    ctl = ex.make_controller("feedback-linearization", p, plant)
    res = simulate_closed_loop(ctl, MTUPlant(p, plant), tr, t0=window[0], t1=window[1])
    l = float(tr.length(0.0)[0, 0])
    f0 = res.f0[0]
    y = [res.activation[0, 0], res.force[0, 0] / f0] if plant == "compliant" else [res.force[0, 0] / f0]
    ref = [res.force[0, 0]]
    for k in range(res.time.size - 1):
        u = res.command[k, 0]
        if plant == "compliant":
            def rhs(_, y):
                return [activation_derivative(p, y[0], u)[0], compliant_tendon(p, l, 0.0, y[0], y[1])[0][0]]
        else:
            def rhs(_, y):
                return [damped_tendon(p, l, 0.0, u, y[0])[0][0]]
        sol = solve_ivp(rhs, (res.time[k], res.time[k + 1]), y, method=method, rtol=1e-10, atol=1e-12)
        assert sol.success
        y = sol.y[:, -1]
        ref.append(y[-1] * f0)
    diff = np.max(np.abs(np.array(ref) - res.force[:, 0])) / f0 * 100
    assert diff < 0.1, diff
    assert math.isfinite(diff)
