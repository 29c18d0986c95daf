"""Forward simulation of the gait2392 walking trial against OpenSim's ForwardTool.

The case (the same on both sides, written into a temporary folder):

- model ``data/gait2392/subject01_simbody.osim``: 92 Thelen2003 muscles with compliant tendons
  (OpenSim's fiber-length states; biomech's tendon-force states), free pelvis, 23 coordinates;
- the measured ground reaction forces ``subject01_walk1_grf.xml`` (prescribed loads);
- excitations: OpenSim's static-optimization activations of the trial
  (``tests/reference/data/so_gait2392_walk_activation.sto``), which also drive the pelvis
  residual actuators of ``gait2392_SO_Residual_Actuators.xml``;
- OpenSim's CorrectionController (kp = 1000 N m/rad, kv = 100 N m s/rad on every coordinate)
  toward the IK trajectory, as the ForwardTool's own example uses one to stay on a walking
  trial (open loop, the model falls within 0.1 s and the measured GRFs then throw it around);
- initial state: IK coordinates at t0 (quintic-spline speeds), activations of the SO file at t0,
  fiber lengths from OpenSim's ``equilibrateMuscles`` (so both start from the same state);
- t = 0.6-1.1 s.

OpenSim: ``ForwardTool(setup).run()`` (Runge-Kutta-Merson, integrator_error_tolerance 1e-5, the
tool's default) over the first 0.1 s of the window only: it takes ~0.5 s per simulated ms, so the
whole window would take minutes per sample. biomech over the whole 0.5 s, writing its result files
too, with two integrators: the fixed-step semi-implicit Euler (2 ms steps, Jacobian every 4 steps;
the real-time integrator) and BDF (rtol 1e-3, the structured Jacobian). Time per simulated
millisecond: at most 1 ms is real time.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np

from common import GAIT2392, WALK_GRF, WALK_IK, our_model
from harness import DATA, REPO, Entry, opensim, require_file

ORDER = 40
T0, T1 = 0.6, 1.1
T1_OPENSIM = 0.7
STEP, JACOBIAN_INTERVAL = 2e-3, 4
KP, KV = 1000.0, 100.0
RTOL, ATOL = 1e-3, 1e-4
OSIM_TOLERANCE = 1e-5
CONTROLS = REPO / "tests" / "reference" / "data" / "so_gait2392_walk_activation.sto"
RESIDUALS = DATA / "gait2392" / "gait2392_SO_Residual_Actuators.xml"
_KEEP_ALIVE: list = []

SETUP = """<?xml version="1.0" encoding="UTF-8" ?>
<OpenSimDocument Version="40000">
  <ForwardTool name="bench">
    <model_file>{model}</model_file>
    <replace_force_set>false</replace_force_set>
    <force_set_files>{residuals}</force_set_files>
    <results_directory>{results}</results_directory>
    <initial_time>{t0}</initial_time>
    <final_time>{t1}</final_time>
    <solve_for_equilibrium_for_auxiliary_states>false</solve_for_equilibrium_for_auxiliary_states>
    <maximum_number_of_integrator_steps>1000000</maximum_number_of_integrator_steps>
    <integrator_error_tolerance>{tol}</integrator_error_tolerance>
    <AnalysisSet name="Analyses"><objects /><groups /></AnalysisSet>
    <ControllerSet name="Controllers">
      <objects>
        <ControlSetController name="controls"><controls_file>{controls}</controls_file></ControlSetController>
        <CorrectionController name="correction"><kp>{kp}</kp><kv>{kv}</kv></CorrectionController>
      </objects>
      <groups />
    </ControllerSet>
    <external_loads_file>{loads}</external_loads_file>
    <states_file>{states}</states_file>
    <use_specified_dt>false</use_specified_dt>
  </ForwardTool>
</OpenSimDocument>
"""


def _states_file(model, out: Path, osim) -> Path:
    """The IK trajectory over the window as OpenSim states (the correction controller's target;
    its first row is the initial state), with the initial activations and, from OpenSim when
    it is installed, the equilibrium fiber lengths."""
    from biomech.forward.state import coordinate_state_labels
    from biomech.numerics.coordinates import coordinate_values, natural_quintic
    from biomech.io.storage import read_storage, write_storage

    ik = read_storage(require_file(WALK_IK))
    spline = natural_quintic(ik.time, coordinate_values(model, ik))
    t = ik.time[(ik.time >= T0 - 1e-9) & (ik.time <= T1 + 0.05)]
    q, u = spline(t), spline(t, 1)
    so = read_storage(require_file(CONTROLS))
    act = np.array([np.interp(T0, so.time, so.column(n)) for n in model.muscles.names])
    values, speeds = coordinate_state_labels(model)
    labels, cols = [], []
    for c in range(model.nq):
        labels += [values[c], speeds[c]]
        cols += [q[:, c], u[:, c]]
    for m, name in enumerate(model.muscles.names):
        labels.append(f"/forceset/{name}/activation")
        cols.append(np.full(t.size, act[m]))
    if osim is not None:
        om = osim.Model(str(GAIT2392))
        s = om.initSystem()
        cs = om.getCoordinateSet()
        for c, name in enumerate(model.coord_names):
            cs.get(name).setValue(s, float(q[0, c]), False)
            cs.get(name).setSpeedValue(s, float(u[0, c]))
        muscles = om.getMuscles()
        for m, name in enumerate(model.muscles.names):
            muscles.get(name).setActivation(s, float(act[m]))
        om.equilibrateMuscles(s)
        for name in model.muscles.names:
            labels.append(f"/forceset/{name}/fiber_length")
            cols.append(np.full(t.size, muscles.get(name).getFiberLength(s)))
    path = out / "bench_states.sto"
    write_storage(path, t, labels, np.column_stack(cols), name="desired_states")
    return path


def entries(quick: bool = False) -> list[Entry]:
    from biomech.tools.forward import correction_from_states
    from biomech.tools.forward import simulate
    from biomech.io.storage import read_storage

    osim = opensim()
    model = our_model()
    tmp = tempfile.TemporaryDirectory(prefix="biomech-bench-forward-")
    _KEEP_ALIVE.append(tmp)
    out = Path(tmp.name)
    states = _states_file(model, out, osim)
    correction = correction_from_states(model, states, KP, KV)
    t_eval = np.round(np.arange(T0, T1 + 1e-9, 0.01), 10)
    last = {}

    def run_ours(method: str):
        kw = dict(step=STEP, jacobian_interval=JACOBIAN_INTERVAL) if method == "semi-implicit" else dict(rtol=RTOL,
                                                                                                         atol=ATOL)
        res = simulate(model, CONTROLS, states, t0=T0, t1=T1, external_loads=WALK_GRF, actuators=RESIDUALS,
                       tendon="compliant", correction=correction, method=method, t_eval=t_eval, **kw)
        res.write(out / "ours", f"bench_{method}")
        last[method] = res
        return res

    theirs = None
    checks = {}
    if osim is not None:
        setup = out / "setup_forward.xml"
        setup.write_text(SETUP.format(model=GAIT2392, residuals=RESIDUALS, results=out / "osim", t0=T0,
                                      t1=T1_OPENSIM, tol=OSIM_TOLERANCE, controls=CONTROLS, kp=KP, kv=KV,
                                      loads=WALK_GRF, states=states))

        def theirs():
            tool = osim.ForwardTool(str(setup))
            tool.run()

        def make_check(method):
            def check():
                res = last.get(method) or run_ours(method)
                path = out / "osim" / "bench_states.sto"
                if not path.exists():
                    theirs()
                table = read_storage(path)
                sel = res.time <= T1_OPENSIM + 1e-9
                q = np.column_stack([np.interp(res.time[sel], table.time, table.column(f"/jointset/{j}/{c}/value"))
                                     for c, j in zip(model.coord_names, model.coord_joint)])
                rot = np.array([mo == "rotational" for mo in model.coord_motion])
                dq = np.abs(res.q[sel] - q)
                lm = np.column_stack([np.interp(res.time[sel], table.time, table.column(f"/forceset/{n}/fiber_length"))
                                      for n in model.muscles.names])
                return (f"over the {T1_OPENSIM - T0:.1f} s both simulate: largest coordinate difference "
                        f"{np.rad2deg(dq[:, rot]).max():.3f} deg, pelvis translation {1e3 * dq[:, ~rot].max():.2f} mm, "
                        f"fiber length {1e3 * np.abs(res.fiber_length[sel] - lm).max():.3f} mm; ours over "
                        f"{T1 - T0:.1f} s: {res.n_rhs} right-hand sides, {res.n_jac} Jacobians")
            return check
        def check_both():
            return "semi-implicit: " + make_check("semi-implicit")() + "; BDF: " + make_check("BDF")()
        checks = {"semi-implicit": check_both}

    span_ms = int(round((T1 - T0) * 1000))
    span_osim_ms = int(round((T1_OPENSIM - T0) * 1000))
    common = ("Same model, controls, loads, controller and initial state on both sides (see "
              "benchmarks/bench_forward.py); model in memory for ours, `ForwardTool(setup).run()` (loads the model, "
              "Runge-Kutta-Merson at error tolerance 1e-5, writes its states) for OpenSim, which is timed on the "
              f"first {T1_OPENSIM - T0:.1f} s of the window and ours on all {T1 - T0:.1f} s. Per simulated millisecond: "
              "1 ms is real time.")
    return [
        Entry(name=f"forward simulation: gait2392, 92 compliant muscles, measured GRFs, semi-implicit Euler "
                   f"{STEP * 1e3:.0f} ms", unit="simulated ms",
              ours=lambda: run_ours("semi-implicit"), opensim=theirs, ours_units=span_ms, opensim_units=span_osim_ms,
              target_s=1e-3, target_ratio=10.0, check=checks.get("semi-implicit"), repeats=5 if quick else 9,
              opensim_repeats=1 if quick else 2,
              notes=common + f" Ours: `simulate(..., method='semi-implicit', step={STEP}, jacobian_interval="
                             f"{JACOBIAN_INTERVAL})`. **The real-time and 10x targets are judged on this row.**"),
        Entry(name="forward simulation: the same, BDF (rtol 1e-3)", unit="simulated ms",
              ours=lambda: run_ours("BDF"), opensim=None, ours_units=span_ms, check=None,
              repeats=3 if quick else 5,
              notes=common + " Ours: `simulate(..., method='BDF', rtol=1e-3, atol=1e-4)`, the accurate integrator "
                             "(its difference to OpenSim is in the agreement line of the row above); OpenSim: see "
                             "the row above."),
    ]
