"""Reference forward simulation from OpenSim 4.6's ForwardTool: gait2392 with its pelvis locked.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_forward.py

Writes to tests/reference/data/:

* ``forward_gait2392_controls.sto``: sinusoidal excitations of the 92 muscles,
  ``u_m(t) = 0.25 + 0.15 sin(2 pi 2 t + phi_m)``, phases from ``default_rng(SEED)``, sampled every
  2 ms on [0, 0.5] s (the ForwardTool interpolates them linearly: checked below);
* ``forward_gait2392_initial_states.sto``: the initial state (every OpenSim state variable),
  pose = row t = 0.6 s of data/gait2392/subject01_walk1_ik.mot, zero speeds, activations = u(0),
  fiber lengths from ``Model.equilibrateMuscles``;
* ``forward_gait2392.npz``: the ForwardTool's states at the integration steps nearest to a 5 ms
  grid (exact step times kept), with the tendon force of every muscle at those states.

The README section lists the settings and the wall time of ``tool.run()``.
"""
from __future__ import annotations

import tempfile
import time
from pathlib import Path

import numpy as np
import opensim as osim

from make_kinematics import DATA, MODELS, OUT, append_readme, opensim_version, read_mot

SEED = 20240715
T0, T1 = 0.0, 0.5
IK_TIME = 0.6
CONTROL_DT = 0.002
GRID_DT = 0.005
TOLERANCE = 1e-7
MODEL = MODELS["gait2392"]
IK = DATA / "gait2392" / "subject01_walk1_ik.mot"
PELVIS = ["pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz"]
NAME = "forward_gait2392"
SETUP = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <ForwardTool name="{name}">
    <model_file>{model}</model_file>
    <replace_force_set>false</replace_force_set>
    <force_set_files />
    <results_directory>{results}</results_directory>
    <output_precision>20</output_precision>
    <initial_time>{t0}</initial_time>
    <final_time>{t1}</final_time>
    <solve_for_equilibrium_for_auxiliary_states>false</solve_for_equilibrium_for_auxiliary_states>
    <maximum_number_of_integrator_steps>1000000</maximum_number_of_integrator_steps>
    <maximum_integrator_step_size>1</maximum_integrator_step_size>
    <minimum_integrator_step_size>1e-08</minimum_integrator_step_size>
    <integrator_error_tolerance>{tol}</integrator_error_tolerance>
    <AnalysisSet name="Analyses"><objects /><groups /></AnalysisSet>
    <ControllerSet name="Controllers">
      <objects>
        <ControlSetController name="controls">
          <controls_file>{controls}</controls_file>
        </ControlSetController>
      </objects>
      <groups />
    </ControllerSet>
    <external_loads_file />
    <states_file>{states}</states_file>
    <use_specified_dt>false</use_specified_dt>
  </ForwardTool>
</OpenSimDocument>
"""


def excitations(names, t):
    rng = np.random.default_rng(SEED)
    phase = rng.uniform(0.0, 2.0 * np.pi, len(names))
    return 0.25 + 0.15 * np.sin(2.0 * np.pi * 2.0 * t[:, None] + phase[None, :])


def write_sto(path: Path, name: str, labels, time_, data) -> None:
    lines = [name, "version=1", f"nRows={len(time_)}", f"nColumns={len(labels) + 1}", "inDegrees=no", "endheader",
             "\t".join(["time"] + list(labels))]
    lines += ["\t".join(repr(float(x)) for x in row) for row in np.column_stack([time_, data])]
    path.write_text("\n".join(lines) + "\n")


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    model = osim.Model(str(MODEL))
    cs = model.getCoordinateSet()
    coords = [cs.get(i).getName() for i in range(cs.getSize())]
    muscles = model.getMuscles()
    mnames = [muscles.get(i).getName() for i in range(muscles.getSize())]
    # pose of the walking trial at IK_TIME; pelvis locked there
    labels, rows, in_deg = read_mot(IK)
    k = int(np.argmin(np.abs(rows[:, 0] - IK_TIME)))
    assert abs(rows[k, 0] - IK_TIME) < 1e-9, rows[k, 0]
    q = {}
    for c in coords:
        coord = cs.get(c)
        val = rows[k, 1 + labels.index(c)]  # rows hold time first
        if in_deg and coord.getMotionType() == 1:  # Rotational
            val = np.deg2rad(val)
        q[c] = float(val)
        coord.setDefaultValue(q[c])
        coord.setDefaultSpeedValue(0.0)
        if c in PELVIS:
            coord.setDefaultLocked(True)
    # controls
    tc = np.round(np.arange(T0, T1 + 1e-12, CONTROL_DT), 10)
    u = excitations(mnames, tc)
    controls = OUT / f"{NAME}_controls.sto"
    write_sto(controls, "controls", mnames, tc, u)
    tmpdir = tempfile.TemporaryDirectory()
    tmp = Path(tmpdir.name)
    model_path = tmp / "subject01_simbody_pelvis_locked.osim"
    model.printToXML(str(model_path))
    # initial state: pose, zero speeds, activations u(0), equilibrium fiber lengths
    model = osim.Model(str(model_path))
    cs = model.getCoordinateSet()
    muscles = model.getMuscles()
    state = model.initSystem()
    for c in coords:
        cs.get(c).setValue(state, q[c], False)
        cs.get(c).setSpeedValue(state, 0.0)
    for m, name in enumerate(mnames):
        muscles.get(name).setActivation(state, float(u[0, m]))
    model.equilibrateMuscles(state)
    svn = list(model.getStateVariableNames().to_numpy()) if hasattr(model.getStateVariableNames(), "to_numpy") \
        else [model.getStateVariableNames().get(i) for i in range(model.getNumStateVariables())]
    # by name: getStateVariableValues is not in the order of getStateVariableNames
    init_vals = np.array([model.getStateVariableValue(state, n) for n in svn])
    init_path = OUT / f"{NAME}_initial_states.sto"
    write_sto(init_path, "initial_states", svn, np.array([T0]), init_vals[None, :])

    # OpenSim 4's ForwardTool takes its controls from the model's controllers: a setup file with a
    # ControlSetController reading the controls .sto (the Python bindings do not wrap that class)
    setup = tmp / f"setup_{NAME}.xml"
    setup.write_text(SETUP.format(name=NAME, model=model_path, results=tmp, t0=T0, t1=T1, tol=TOLERANCE,
                                  controls=controls, states=init_path))
    tool = osim.ForwardTool(str(setup))
    tic = time.perf_counter()
    tool.run()
    wall = time.perf_counter() - tic
    states = osim.TimeSeriesTable(str(tmp / f"{NAME}_states.sto"))
    ctrl_out = osim.TimeSeriesTable(str(tmp / f"{NAME}_controls.sto"))
    (OUT / f"setup_{NAME}.xml").write_text(setup.read_text())
    st_labels = list(states.getColumnLabels())
    st_time = np.array(states.getIndependentColumn())
    st_data = states.getMatrix().to_numpy()
    # the tool's controls against linear interpolation of the input
    ct_labels = list(ctrl_out.getColumnLabels())
    ct_time = np.array(ctrl_out.getIndependentColumn())
    ct = ctrl_out.getMatrix().to_numpy()
    lin = np.column_stack([np.interp(ct_time, tc, u[:, mnames.index(c.split("/")[-1].replace(".excitation", ""))])
                           for c in ct_labels])
    control_check = float(np.abs(ct - lin).max())
    # states at the steps nearest a 5 ms grid
    grid = np.arange(T0, T1 + 1e-12, GRID_DT)
    pick = np.unique([int(np.argmin(np.abs(st_time - g))) for g in grid])
    sel_t = st_time[pick]
    col = {lab: i for i, lab in enumerate(st_labels)}
    qv = np.empty((pick.size, len(coords)))
    uv = np.empty_like(qv)
    act = np.empty((pick.size, len(mnames)))
    fib = np.empty_like(act)
    ften = np.empty_like(act)
    s2 = model.initSystem()
    for r, i in enumerate(pick):
        s2.setTime(float(st_time[i]))
        for name in svn:  # by name (see above)
            model.setStateVariableValue(s2, name, float(st_data[i, col[name]]))
        model.realizeDynamics(s2)
        for c, name in enumerate(coords):
            qv[r, c] = cs.get(name).getValue(s2)
            uv[r, c] = cs.get(name).getSpeedValue(s2)
        for m, name in enumerate(mnames):
            mus = muscles.get(name)
            act[r, m] = mus.getActivation(s2)
            fib[r, m] = mus.getFiberLength(s2)
            ften[r, m] = mus.getTendonForce(s2)
    f0 = np.array([muscles.get(n).getMaxIsometricForce() for n in mnames])
    np.savez_compressed(OUT / f"{NAME}.npz", time=sel_t, coord_names=np.array(coords), q=qv, u=uv,
                        muscle_names=np.array(mnames), activation=act, fiber_length=fib, tendon_force=ften,
                        max_isometric_force=f0, locked=np.array(PELVIS), n_steps=len(st_time), wall_time=wall,
                        tolerance=TOLERANCE, seed=SEED)
    moved = {c: float(np.rad2deg(np.ptp(qv[:, i]))) for i, c in enumerate(coords) if c not in PELVIS}
    biggest = sorted(moved.items(), key=lambda kv: -kv[1])[:5]
    body = f"""
Tool: OpenSim {opensim_version()} `ForwardTool` (Python bindings). Script:
`tests/reference/make_forward.py` (`/work/osimenv/bin/python tests/reference/make_forward.py`).
Seed {SEED} (`numpy.random.default_rng`, the excitation phases).

Case `{NAME}`: model `data/gait2392/subject01_simbody.osim` (92 Thelen2003Muscle, compliant tendons,
fiber-length states), its six pelvis coordinates locked (`setDefaultLocked(true)`) at the pose of
`data/gait2392/subject01_walk1_ik.mot` row t = {IK_TIME} s (degrees converted for rotational
coordinates); all speeds 0; no external loads, gravity as in the model. Excitations
`u_m(t) = 0.25 + 0.15 sin(2 pi 2 t + phi_m)`, phi_m ~ U(0, 2 pi), sampled every {CONTROL_DT * 1e3:.0f} ms
(`{NAME}_controls.sto`, one column per muscle). Initial state (`{NAME}_initial_states.sto`, every
state variable by its OpenSim name): activations u(0), fiber lengths from `Model.equilibrateMuscles`.
ForwardTool built from a setup file (`setup_{NAME}.xml`, copied here; absolute paths of the machine
that ran it): the model with the pelvis locked (written to a temporary file), t = {T0}–{T1} s,
states_file as above, solve_for_equilibrium false, integrator error tolerance {TOLERANCE:g}, default
integrator (Runge-Kutta-Merson); the controls through a `ControlSetController` in the tool's
ControllerSet (OpenSim 4's ForwardTool takes its controls from controllers, and the Python
bindings do not wrap ControlSetController); {len(st_time)} steps.
The tool's `_controls.sto` equals the linear interpolation of the input samples to
{control_check:.1e} (ControlLinear, linear between nodes).

`{NAME}.npz`: `time` (k,) the step times nearest a {GRID_DT * 1e3:.0f} ms grid ({pick.size} rows), `q`, `u`
(k, 23) rad, rad/s, m (model CoordinateSet order, `coord_names`), `activation`, `fiber_length` [m],
`tendon_force` [N] (k, 92) (`getTendonForce` after `realizeDynamics` at the stored states),
`max_isometric_force` (92,), `locked`, `n_steps`, `wall_time`.
Largest motions over the run (range, degrees): {', '.join(f'{c} {v:.1f}' for c, v in biggest)}.
Wall time of `tool.run()`: {wall:.2f} s for {T1 - T0:.1f} s simulated ({(T1 - T0) / wall:.3f}x real time), 1 core.
"""
    append_readme("Forward simulation (make_forward.py)", body)
    print(body)


if __name__ == "__main__":
    main()
