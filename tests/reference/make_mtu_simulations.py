"""Reference isolated-MTU forward simulations from OpenSim 4.6 (the in-silico dynamometer).

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_mtu_simulations.py

Writes tests/reference/data/mtu_sim_<family>.npz (thelen2003, degroote2016, millard2012) and a
README section.

One-muscle models: ground -> slider joint -> body, the muscle from the ground origin to the body
origin, so the MTU length is the slider coordinate. The coordinate is prescribed with a
SimmSpline of time (knots every KNOT_DT s), so path length and speed are exactly the spline
and its derivative; a PrescribedController drives the excitation with a PiecewiseLinearFunction.
Each (muscle, trial) starts from ``Model.equilibrateMuscles`` at t = 0 with activation = u(0)
(the length is held for the first 0.3 s, so the path speed there is ~0) and is integrated by
OpenSim's Manager (RungeKuttaMerson, accuracy ACCURACY), stopping at every output time
(DT_OUT) to read the muscle.

Muscles: soleus_r and vas_int_r of gait2392.
- thelen2003: the Thelen2003Muscle of data/gait2392/subject01_simbody.osim (every property
  copied, path replaced);
- millard2012: the Millard2012EquilibriumMuscle of data/gait2392/gait2392_millard2012muscle.osim
  (default fiber damping 0.1);
- degroote2016: a DeGrooteFregly2016Muscle with the Thelen muscle's F0, l_opt, l_s, pennation,
  v_max and time constants, tendon_strain_at_one_norm_force = FmaxTendonStrain and
  passive_fiber_strain_at_one_norm_force = FmaxMuscleStrain (as DeGrooteFregly2016Muscle::
  replaceMuscles maps them), fiber_damping 0, explicit tendon dynamics.

Excitation floor: min_control of the class (0.01 for Thelen and Millard). DeGroote's min_control
is 0, but its explicit tendon dynamics are singular as a f_L -> 0 (f_V = (F/cos - f_PE)/(a f_L)):
with u = 0 the activation decays to 0 with a ~9 ms time constant and OpenSim's own Manager
stalls (the script's ``degroote_zero_floor_probe`` measures it), so the DeGroote trials use 0.01.
"""
from __future__ import annotations

import math
import sys
import time
from pathlib import Path

import numpy as np
import opensim as osim

sys.path.insert(0, str(Path(__file__).parent))
from make_kinematics import DATA, OUT, append_readme, opensim_version  # noqa: E402

osim.Logger.setLevelString("error")

MUSCLES = ("soleus_r", "vas_int_r")
THELEN_FILE = DATA / "gait2392" / "subject01_simbody.osim"
MILLARD_FILE = DATA / "gait2392" / "gait2392_millard2012muscle.osim"
T_END = 3.0
KNOT_DT = 0.02
DT_OUT = 0.002
ACCURACY = 1e-9
CHECK_ACCURACY = 1e-7   # a second run at this accuracy measures the reference's own error
OUTPUTS = ("activation", "excitation", "tendon_force", "fiber_length", "fiber_velocity",
           "pennation_angle", "mtu_length", "mtu_speed")

# ------------------------------------------------------------------------------------------
# trials: MTU length change in optimal fiber lengths (cosine-blended waypoints), excitation
# knots (piecewise linear; "F" is the class floor)
# ------------------------------------------------------------------------------------------
TRIALS = {
    # active stretch then shortening, a long stretch-shorten at the floor, a maximal burst
    "stretch_shorten": dict(
        waypoints=[(0.0, 0.0), (0.3, 0.0), (0.8, 0.35), (1.2, -0.25), (1.5, 0.0), (1.9, 0.45),
                   (2.3, -0.15), (2.6, 0.1), (3.0, 0.0)],
        excitation=[(0.0, "F"), (0.2, "F"), (0.3, 0.6), (1.2, 0.6), (1.3, "F"), (2.3, "F"),
                    (2.35, 1.0), (2.8, 1.0), (2.9, "F"), (3.0, "F")]),
    # 2 Hz then 4 Hz length cycles (MTU speed up to ~0.5 v_max l_opt) with excitation bursts
    "cyclic": dict(
        sines=[(0.3, 1.8, 0.25, 2.0), (1.8, 3.0, 0.2, 4.0)],
        excitation=[(0.0, "F"), (0.4, "F"), (0.45, 0.9), (0.7, 0.9), (0.75, "F"), (1.0, "F"),
                    (1.05, 0.5), (1.5, 0.5), (1.55, "F"), (2.0, "F"), (2.05, 0.7), (2.6, 0.7),
                    (2.65, "F"), (3.0, "F")]),
}


def length_change(trial: dict, t: np.ndarray) -> np.ndarray:
    """MTU length change / l_opt at times t."""
    if "waypoints" in trial:
        w = np.array(trial["waypoints"])
        k = np.clip(np.searchsorted(w[:, 0], t, side="right") - 1, 0, len(w) - 2)
        s = (t - w[k, 0]) / (w[k + 1, 0] - w[k, 0])
        return w[k, 1] + (w[k + 1, 1] - w[k, 1]) * 0.5 * (1.0 - np.cos(math.pi * s))
    out = np.zeros_like(t)
    for t0, t1, amp, freq in trial["sines"]:
        on = (t >= t0) & (t <= t1)
        ramp = np.clip(np.minimum(t - t0, t1 - t) / 0.1, 0.0, 1.0)  # 0.1 s fade in and out
        env = 0.5 * (1.0 - np.cos(math.pi * ramp))
        out += np.where(on, env * amp * np.sin(2 * math.pi * freq * (t - t0)), 0.0)
    return out


def excitation_knots(trial: dict, floor: float) -> np.ndarray:
    return np.array([(t, floor if u == "F" else u) for t, u in trial["excitation"]], dtype=float)


# ------------------------------------------------------------------------------------------
# muscles
# ------------------------------------------------------------------------------------------
def copy_properties(src, dst) -> None:
    """Every property of ``src`` except its path (and subcomponents) onto ``dst``."""
    for i in range(src.getNumProperties()):
        prop = src.getPropertyByIndex(i)
        if prop.getName() in ("components", "path", "GeometryPath"):
            continue
        dst.updPropertyByName(prop.getName()).assign(prop)


def make_muscle(family: str, name: str, sources: dict):
    if family == "thelen2003":
        mus = osim.Thelen2003Muscle()
        copy_properties(sources["thelen"].getMuscles().get(name), mus)
    elif family == "millard2012":
        mus = osim.Millard2012EquilibriumMuscle()
        copy_properties(sources["millard"].getMuscles().get(name), mus)
    else:
        th = osim.Thelen2003Muscle.safeDownCast(sources["thelen"].getMuscles().get(name))
        mus = osim.DeGrooteFregly2016Muscle()
        mus.set_max_isometric_force(th.getMaxIsometricForce())
        mus.set_optimal_fiber_length(th.getOptimalFiberLength())
        mus.set_tendon_slack_length(th.getTendonSlackLength())
        mus.set_pennation_angle_at_optimal(th.getPennationAngleAtOptimalFiberLength())
        mus.set_max_contraction_velocity(th.getMaxContractionVelocity())
        mus.set_activation_time_constant(th.get_activation_time_constant())
        mus.set_deactivation_time_constant(th.get_deactivation_time_constant())
        mus.set_tendon_strain_at_one_norm_force(th.get_FmaxTendonStrain())
        mus.set_passive_fiber_strain_at_one_norm_force(th.get_FmaxMuscleStrain())
        mus.set_fiber_damping(0.0)
    mus.setName("m")
    return mus


DEGROOTE_PARAMS = ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                   "pennation_angle_at_optimal", "max_contraction_velocity",
                   "activation_time_constant", "deactivation_time_constant",
                   "tendon_strain_at_one_norm_force", "passive_fiber_strain_at_one_norm_force",
                   "fiber_damping", "active_force_width_scale", "activation_dynamics_smoothing")


def build(family: str, name: str, sources: dict, knots_t, knots_l, exc_knots):
    mus = make_muscle(family, name, sources)
    model = osim.Model()
    model.setName(f"mtu_{family}_{name}")
    model.setGravity(osim.Vec3(0))
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
    model.addBody(body)
    joint = osim.SliderJoint("j", model.getGround(), osim.Vec3(0), osim.Vec3(0),
                             body, osim.Vec3(0), osim.Vec3(0))
    coord = joint.updCoordinate()
    coord.setName("x")
    coord.setRangeMin(-10.0)
    coord.setRangeMax(10.0)
    model.addJoint(joint)
    mus.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    mus.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(mus)
    spline = osim.SimmSpline()
    for t, l in zip(knots_t, knots_l):
        spline.addPoint(float(t), float(l))
    coord.setPrescribedFunction(spline)
    coord.setDefaultIsPrescribed(True)
    ctrl = osim.PrescribedController()
    ctrl.addActuator(mus)
    fn = osim.PiecewiseLinearFunction()
    for t, u in exc_knots:
        fn.addPoint(float(t), float(u))
    ctrl.prescribeControlForActuator("m", fn)
    model.addController(ctrl)
    state = model.initSystem()
    m = model.getMuscles().get("m")
    return model, state, m


def read(model, state, m, family) -> list[float]:
    model.realizeDynamics(state)
    return [m.getActivation(state), m.getExcitation(state), m.getTendonForce(state),
            m.getFiberLength(state), m.getFiberVelocity(state), m.getPennationAngle(state),
            m.getLength(state), m.getLengtheningSpeed(state)]


def simulate(model, state0, m, family, times, accuracy):
    state = osim.State(state0)
    manager = osim.Manager(model)
    manager.setIntegratorAccuracy(accuracy)
    state.setTime(float(times[0]))
    manager.initialize(state)
    rows = [read(model, state, m, family)]
    for t in times[1:]:
        state = manager.integrate(float(t))
        rows.append(read(model, state, m, family))
    return np.array(rows)


def run(family: str, sources: dict) -> tuple[dict, list[str]]:
    times = np.round(np.arange(0.0, T_END + 0.5 * DT_OUT, DT_OUT), 12)
    knots_t = np.round(np.arange(0.0, T_END + 0.5 * KNOT_DT, KNOT_DT), 12)
    data: dict = {"time": times, "length_knot_time": knots_t,
                  "muscles": np.array(MUSCLES), "trials": np.array(list(TRIALS))}
    notes = []
    for name in MUSCLES:
        probe = make_muscle(family, name, sources)
        floor = 0.01 if family == "degroote2016" else probe.getMinControl()
        lopt, lts = probe.getOptimalFiberLength(), probe.getTendonSlackLength()
        l0 = lts + lopt * math.cos(probe.getPennationAngleAtOptimalFiberLength())
        data[f"{name}__floor"] = np.array(floor)
        if family == "degroote2016":
            for prop in DEGROOTE_PARAMS:
                data[f"{name}__param_{prop}"] = np.array(getattr(probe, f"get_{prop}")())
        for trial_name, trial in TRIALS.items():
            knots_l = l0 + lopt * length_change(trial, knots_t)
            exc = excitation_knots(trial, floor)
            model, state, m = build(family, name, sources, knots_t, knots_l, exc)
            m.setActivation(state, float(exc[0, 1]))
            model.equilibrateMuscles(state)
            tic = time.perf_counter()
            rows = simulate(model, state, m, family, times, ACCURACY)
            wall = time.perf_counter() - tic
            check = simulate(model, state, m, family, times, CHECK_ACCURACY)
            f0 = m.getMaxIsometricForce()
            self_err = np.sqrt(np.mean((check[:, 2] - rows[:, 2]) ** 2)) / f0
            key = f"{name}__{trial_name}__"
            for j, out in enumerate(OUTPUTS):
                data[key + out] = rows[:, j]
            data[key + "length_knots"] = knots_l
            data[key + "excitation_knots"] = exc
            data[key + "wall_s"] = np.array(wall)
            data[key + "accuracy_check_rms_over_f0"] = np.array(self_err)
            notes.append(f"{family} {name} {trial_name}: {wall:.2f} s wall at accuracy {ACCURACY:g}; "
                         f"tendon force RMS change at accuracy {CHECK_ACCURACY:g}: "
                         f"{100 * self_err:.2g}% F0; peak tendon force {rows[:, 2].max() / f0:.2f} F0")
            print(notes[-1], flush=True)
    return data, notes


def degroote_zero_floor_probe(sources: dict, budget_s: float = 4.0) -> str:
    """How far OpenSim's Manager gets on the stretch-shorten soleus trial with DeGroote at the
    class floor u = 0 within a wall-time budget."""
    knots_t = np.round(np.arange(0.0, T_END + 0.5 * KNOT_DT, KNOT_DT), 12)
    probe = make_muscle("degroote2016", "soleus_r", sources)
    lopt, lts = probe.getOptimalFiberLength(), probe.getTendonSlackLength()
    l0 = lts + lopt * math.cos(probe.getPennationAngleAtOptimalFiberLength())
    trial = TRIALS["stretch_shorten"]
    exc = excitation_knots(trial, 0.0)
    exc[0, 1] = exc[1, 1] = 0.6  # start active so that the decay to 0 happens inside the run
    model, state, m = build("degroote2016", "soleus_r", sources, knots_t,
                            l0 + lopt * length_change(trial, knots_t), exc)
    m.setActivation(state, 0.6)
    model.equilibrateMuscles(state)
    manager = osim.Manager(model)
    manager.setIntegratorAccuracy(ACCURACY)
    state.setTime(0.0)
    manager.initialize(state)
    tic = time.perf_counter()
    t = 0.0
    while time.perf_counter() - tic < budget_s and t < T_END:
        t = round(t + 0.01, 10)
        state = manager.integrate(t)
    model.realizeDynamics(state)
    return (f"DeGroote soleus_r, stretch_shorten trial with u = 0 floor (from 1.3 s): in "
            f"{time.perf_counter() - tic:.1f} s wall the Manager reached t = {state.getTime():.3f} s "
            f"of {T_END} s (activation {m.getActivation(state):.2e})")


def main() -> None:
    sources = {"thelen": osim.Model(str(THELEN_FILE)), "millard": osim.Model(str(MILLARD_FILE))}
    notes_all = []
    for family in ("thelen2003", "degroote2016", "millard2012"):
        data, notes = run(family, sources)
        path = OUT / f"mtu_sim_{family}.npz"
        np.savez_compressed(path, **data)
        print(f"wrote {path.name} ({path.stat().st_size / 1024:.0f} kB)")
        notes_all += notes
    probe = degroote_zero_floor_probe(sources)
    print(probe)
    append_readme("Isolated MTU simulations (make_mtu_simulations.py)", f"""
Tool: OpenSim {opensim_version()} Python bindings, `Manager` (RungeKuttaMerson, accuracy
{ACCURACY:g}). Script: `tests/reference/make_mtu_simulations.py`
(`/work/osimenv/bin/python tests/reference/make_mtu_simulations.py`). No randomness.

One-muscle models: ground -> slider -> body, the muscle from the ground origin to the body
origin (MTU length = slider coordinate). The coordinate is prescribed by a SimmSpline through
knots every {KNOT_DT} s (`<muscle>__<trial>__length_knots` at `length_knot_time`), the excitation by a
PrescribedController with a PiecewiseLinearFunction (`..._excitation_knots`, rows (t, u)).
Start: activation = u(0), `Model.equilibrateMuscles` at t = 0 (length held for 0.3 s). Outputs
every {DT_OUT} s from 0 to {T_END} s (`time`): activation, excitation, tendon_force [N],
fiber_length [m], fiber_velocity [m/s], pennation_angle [rad], mtu_length [m], mtu_speed [m/s].

Muscles soleus_r and vas_int_r of gait2392. `mtu_sim_thelen2003.npz`: the Thelen2003Muscle of
`data/gait2392/subject01_simbody.osim` (all properties copied). `mtu_sim_millard2012.npz`: the
Millard2012EquilibriumMuscle of `data/gait2392/gait2392_millard2012muscle.osim` (fiber damping 0.1).
`mtu_sim_degroote2016.npz`: a DeGrooteFregly2016Muscle with the Thelen muscle's F0, l_opt, l_s,
pennation, v_max and time constants, tendon strain = FmaxTendonStrain, passive strain =
FmaxMuscleStrain, damping 0 (`<muscle>__param_*`). Trials (`trials`): `stretch_shorten` (active
stretch and shortening at u = 0.6, a stretch-shorten cycle at the excitation floor, a burst at
u = 1) and `cyclic` (2 Hz then 4 Hz length cycles, MTU speed up to ~0.5 v_max l_opt, bursts at
0.9, 0.5, 0.7). Excitation floor (`<muscle>__floor`): min_control, 0.01 for Thelen and Millard;
0.01 for DeGroote too, whose min_control is 0 but whose explicit tendon dynamics are singular
at a f_L -> 0: {probe}.

Reference accuracy (`..._accuracy_check_rms_over_f0`: tendon-force RMS change when the same run is
repeated at accuracy {CHECK_ACCURACY:g}) and wall times:
""" + "\n".join(f"- {n}" for n in notes_all))


if __name__ == "__main__":
    main()
