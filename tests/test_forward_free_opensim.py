"""Forward dynamics against OpenSim 4.6's Manager on free and hanging models
(tests/reference/make_forward_free.py, RungeKuttaMerson at accuracy 1e-10, every state at 1 kHz).

- ``jumper``: DynamicJumperModel, free pelvis, two HuntCrossleyForces (10 spheres on a half
  space), 8 coupler constraints, 3 CoordinateLimitForces, 54 Thelen muscles at zero excitation
  whose activations fall below the 0.01 floor and below 0 (OpenSim clamps the activation in the
  derivative, not the excitation, and the force uses the clamped activation);
- ``gait10dof``: gait10dof18musc (18 damped Millard muscles) hanging from a locked pelvis, the
  right knee swung through its upper range limit (0.17 rad) to about +1 rad, so that the
  knee's SimmSpline joint functions, the conditional path points and the muscle curves are
  evaluated past their ranges and domains;
- ``gait2392``: subject01_simbody (92 Thelen muscles) hanging the same way (the model the
  gait10dof case was not developed on).

The accelerations are compared at OpenSim's own states (the dependent coordinates of the coupler
constraints recomputed from the independent ones, as our coordinate map eliminates them); the
trajectories from OpenSim's initial state.
"""
import warnings

import numpy as np
import pytest
from conftest import REF, ROOT

import biomech as bm
from biomech.forward.dynamics import ForwardModel
from biomech.forward.simulation import simulate
from biomech.forward.state import coordinate_state_labels

MODEL_FILES = {"jumper": ROOT / "data" / "jumper" / "DynamicJumperModel.osim",
               "gait10dof": ROOT / "data" / "gait10dof18musc" / "gait10dof18musc.osim",
               "gait2392": ROOT / "data" / "gait2392" / "subject01_simbody.osim"}
ACCEL_REL = 1e-8
#: along the jumper's trajectory, after 0.2 s, up to 2.4e-7 (at accelerations of 1e-3 rad/s^2 on
#: a scale of 1e-3 of the largest: 1e-8 rad/s^2 absolute; the fiber velocities agree to 1e-8 m/s).
#: Not a fiber-velocity tolerance: OpenSim's Thelen fiber velocity is closed form (calcdlceN, no
#: Newton). It comes with the contact: the per-body contact forces agree to 4e-11 N up to 0.15 s and
#: to 1e-7 N (1e-9 of 100-1000 N) from 0.2 s; OpenSim's stored states violate the knee couplers by
#: up to 1.5e-12 (m, rad) from 0.1 s, and with OpenSim's own dependent values instead of ours
#: (recomputed from the independent coordinates) the error at 0.3-0.5 s falls 5-30x (to 3e-9 -
#: 2e-8), at 0.2-0.25 s only to 7e-8 - 1e-7 (that rest is not explained).
ACCEL_REL_ALONG = {"jumper": 1e-6}
SAMPLE_ROWS = tuple(range(0, 501, 50))
RMS_DEG, MAX_DEG = 0.5, 2.0
RMS_M, MAX_M = 0.005, 0.02


def _reference(case):
    """The accuracy-1e-10 reference, or the 1e-8 one where 1e-10 was impractically slow (the
    jumper: see tests/reference/data/README.md)."""
    for name in (f"forward_free_{case}.npz", f"forward_free_{case}_acc1e-08.npz"):
        if (REF / name).is_file():
            return dict(np.load(REF / name))
    pytest.skip(f"forward_free_{case}.npz not generated (tests/reference/make_forward_free.py)")


_MODELS = {}


def _model(case):
    if case not in _MODELS:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            _MODELS[case] = bm.load_model(MODEL_FILES[case])
    return _MODELS[case]


def _initial(model, ref, row):
    """q, v (nq,), activations and fiber lengths (nm,) of OpenSim's state ``row``."""
    d = dict(zip(ref["state_names"], ref["states"][row]))
    values, speeds = coordinate_state_labels(model)
    q = np.array([d[v] for v in values])
    v = np.array([d[s] for s in speeds])
    act = np.array([d[f"/forceset/{m}/activation"] for m in model.muscles.names])
    lm = np.array([d[f"/forceset/{m}/fiber_length"] for m in model.muscles.names])
    return dict(q=q, v=v, activation=act, fiber_length=lm)


def _at_row(case, row):
    model = _model(case)
    ref = _reference(case)
    init = _initial(model, ref, row)
    fm = ForwardModel(model, q_fixed=init["q"], locked=list(ref["locked"]) or None)
    x = fm.initial_state(**init)
    return model, ref, fm, x, fm.evaluate(float(ref["time"][row]), x)


def _osim_derivative(ref, row, name):
    return ref["derivatives"][row][list(ref["state_names"]).index(name)]


def _relative(ours, theirs):
    scale = np.maximum(np.abs(theirs), 1e-3 * np.abs(theirs).max())
    return np.abs(ours - theirs) / scale


@pytest.mark.parametrize("case", ["jumper", "gait10dof", "gait2392"])
def test_accelerations_equal_opensims_at_the_initial_state_and_along_the_trajectory(case):
    """Generalized accelerations, fiber velocities and activation rates at t = 0 and every 50 ms
    of OpenSim's trajectory (contact, couplers, limit forces, negative activations, the knee
    past its range all included)."""
    worst = {}
    for row in SAMPLE_ROWS:
        model, ref, fm, x, ev = _at_row(case, row)
        _, speeds = coordinate_state_labels(model)
        L = fm.layout
        theirs = np.array([_osim_derivative(ref, row, speeds[model.coord_index(n)]) for n in fm.coords.names])
        rel = _relative(ev.xdot[L.w], theirs)
        worst[row] = float(rel.max())
        tol = ACCEL_REL if row == 0 else ACCEL_REL_ALONG.get(case, ACCEL_REL)
        assert rel.max() < tol, (case, row, fm.coords.names[int(np.argmax(rel))], rel.max())
        det = fm.muscles.details(ev.lengths[None], ev.v_mt[None], x[L.a][None], x[L.s][None])
        fiber_v = np.array([_osim_derivative(ref, row, f"/forceset/{m}/fiber_length") for m in model.muscles.names])
        np.testing.assert_allclose(det["fiber_velocity"][0], fiber_v, rtol=1e-7, atol=1e-8, err_msg=f"{case} {row}")
        adot = np.array([_osim_derivative(ref, row, f"/forceset/{m}/activation") for m in model.muscles.names])
        np.testing.assert_allclose(ev.xdot[L.a], adot, rtol=1e-12, atol=1e-12)
    print(f"{case}: largest relative acceleration error per sampled row", worst)


def test_jumper_activations_fall_below_the_floor_as_in_opensim():
    """Zero excitation: OpenSim's Thelen activation keeps falling through its 0.01 floor and
    below 0 (the derivative clamps the activation, not the excitation); ours does too."""
    ref = _reference("jumper")
    model = _model("jumper")
    names = list(ref["state_names"])
    col = names.index(f"/forceset/{model.muscles.names[0]}/activation")
    assert ref["states"][-1, col] < 0.0
    _, _, fm, x, ev = _at_row("jumper", 400)
    assert np.all(x[fm.layout.a] < 0.0)
    np.testing.assert_allclose(ev.xdot[fm.layout.a], [_osim_derivative(ref, 400, f"/forceset/{m}/activation")
                                                      for m in model.muscles.names], rtol=1e-12)


def test_jumper_contact_forces_per_body_equal_hunt_crossley_record_values():
    """Each foot body's total contact force and torque (about its origin, in ground) against
    HuntCrossleyForce.getRecordValues, at every sampled state where a foot touches."""
    touched = 0
    for row in SAMPLE_ROWS:
        model, ref, fm, _, ev = _at_row("jumper", row)
        cm = fm.contact
        slots, W, _ = cm.evaluate(ev.X, fm.frames.twists(ev.J, ev.cs.v_pin))
        labels = list(ref["contact_labels"])
        values = ref["contact"][row]
        for body in ("calcn_r", "toes_r", "calcn_l", "toes_l"):
            side = body[-1]
            k = labels.index(f"foot_{side}.foot_{side}.{body}.force.X")
            theirs_f, theirs_t = values[k:k + 3], values[k + 3:k + 6]
            slot = 1 + model.body_index(body)
            mine = W[slots == slot].sum(axis=0)
            origin = ev.X[slot, :3, 3]
            torque = mine[3:] - np.cross(origin, mine[:3])
            scale = max(1.0, np.abs(theirs_f).max())
            np.testing.assert_allclose(mine[:3], theirs_f, atol=1e-8 * scale, err_msg=f"{body} row {row}")
            np.testing.assert_allclose(torque, theirs_t, atol=1e-8 * scale, err_msg=f"{body} row {row}")
            touched += bool(np.abs(theirs_f).max() > 0)
    assert touched >= 4


def test_jumper_limit_forces_equal_coordinate_limit_force_values():
    """CoordinateLimitForce (stiffness and damping blended over the transition) against
    calcLimitForce; the lumbar limit is engaged along the drop."""
    engaged = 0
    for row in SAMPLE_ROWS:
        model, ref, fm, _, ev = _at_row("jumper", row)
        tau = fm.coord_forces.evaluate(ev.cs.q, ev.cs.v)[0]
        for name, coord in zip(ref["limit_names"], ("lumbar_extension", "knee_angle_r", "knee_angle_l")):
            theirs = ref["limit"][row][list(ref["limit_names"]).index(name)]
            assert tau[model.coord_index(coord)] == pytest.approx(theirs, rel=1e-9, abs=1e-9), (name, row)
            engaged += abs(theirs) > 1.0
    assert engaged >= 3


def test_gait10dof_knee_is_driven_past_its_range():
    """The hanging-leg case really evaluates the model past the knee's range (the point of it)."""
    ref = _reference("gait10dof")
    col = list(ref["state_names"]).index("/jointset/knee_r/knee_angle_r/value")
    knee = ref["states"][:, col]
    assert knee.max() > 0.17453293 + 0.5
    assert (knee > 0.17453293).mean() > 0.3


def _trajectory_errors(case, t1, rtol):
    model = _model(case)
    ref = _reference(case)
    k = int(round(t1 / 1e-3))
    te = ref["time"][:k + 1]
    res = simulate(model, None, _initial(model, ref, 0), t0=0.0, t1=float(te[-1]), locked=list(ref["locked"]) or None,
                   rtol=rtol, atol=0.1 * rtol, t_eval=te)
    values, _ = coordinate_state_labels(model)
    names = list(ref["state_names"])
    out = {}
    skip = set(ref["locked"]) | {c.dependent for c in model.couplers}
    for c, name in enumerate(model.coord_names):
        if name in skip:
            continue
        err = res.q[:, c] - ref["states"][:k + 1, names.index(values[c])]
        out[name] = (float(np.sqrt(np.mean(err ** 2))), float(np.abs(err).max()))
    return model, out


def _check_trajectory(model, errors):
    for name, (rms, mx) in errors.items():
        if model.coord_motion[model.coord_index(name)] == "translational":
            assert rms < RMS_M and mx < MAX_M, (name, rms, mx)
        else:
            assert np.rad2deg(rms) < RMS_DEG and np.rad2deg(mx) < MAX_DEG, (name, np.rad2deg(rms), np.rad2deg(mx))


def test_gait10dof_hanging_leg_follows_opensims_trajectory():
    """The first 0.25 s (the knee leaves its range at 0.04 s and swings to +1 rad); the whole
    0.5 s is compared in benchmarks/bench_forward_free.py (0.003 deg RMS, 0.005 deg max at rtol
    1e-5; 0.001 / 0.001 at 3e-6; 8e-5 deg max at 1e-7, since the damped Millard muscles integrate their
    tendon length: the stiffness floor of a force state had held it at 0.02 deg)."""
    model, errors = _trajectory_errors("gait10dof", 0.25, 1e-5)
    worst = max(errors, key=lambda n: errors[n][0])
    print(f"gait10dof: worst {worst} rms {np.rad2deg(errors[worst][0]):.3f} deg, "
          f"max {np.rad2deg(errors[worst][1]):.3f} deg")
    _check_trajectory(model, errors)


def test_jumper_follows_opensims_trajectory_over_half_a_second():
    """All 0.5 s at rtol 1e-4 (about 6 s; benchmarks/bench_forward_free.py runs rtol 1e-5)."""
    model, errors = _trajectory_errors("jumper", 0.5, 1e-4)
    worst = max(errors, key=lambda n: errors[n][0])
    print(f"jumper 0.5 s: worst {worst} rms {errors[worst][0]:.2e}, max {errors[worst][1]:.2e}")
    _check_trajectory(model, errors)
