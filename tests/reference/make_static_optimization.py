"""Reference static optimization from OpenSim 4.6 (AnalyzeTool + StaticOptimization), gait2392.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_static_optimization.py

Writes tests/reference/data/so_gait2392_walk_activation.sto, so_gait2392_walk_force.sto and
setup_so_gait2392_walk.xml, and a README section with settings and wall time.
"""
from __future__ import annotations

import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import opensim as osim

from make_kinematics import DATA, MODELS, OUT, REPO, append_readme, opensim_version, read_mot

NAME = "gait2392_walk"
T0, T1 = 0.5, 2.0
LOWPASS_HZ = 6.0
ACTIVATION_EXPONENT = 2.0
CONVERGENCE = 1e-4
MAX_ITER = 100
REPEATS = 3

MODEL = MODELS["gait2392"]
COORDS = DATA / "gait2392" / "subject01_walk1_ik.mot"
LOADS = DATA / "gait2392" / "subject01_walk1_grf.xml"
ACTUATORS = DATA / "gait2392" / "gait2392_SO_Residual_Actuators.xml"


def build_setup(tmp: Path) -> Path:
    return so_setup(tmp, NAME, MODEL, COORDS, LOADS, [ACTUATORS], T0, T1)


def so_setup(tmp: Path, name: str, model: Path, coords: Path, loads: Path, force_set_files, t0: float,
             t1: float, lowpass: float = LOWPASS_HZ) -> Path:
    """AnalyzeTool setup with one StaticOptimization analysis (settings of this module)."""
    tool = osim.AnalyzeTool()
    tool.setName(name)
    tool.setModelFilename(str(model))
    tool.setReplaceForceSet(False)
    files = osim.ArrayStr()
    for f in force_set_files:
        files.append(str(f))
    tool.setForceSetFiles(files)
    tool.setExternalLoadsFileName(str(loads))
    tool.setCoordinatesFileName(str(coords))
    tool.setLowpassCutoffFrequency(lowpass)
    tool.setInitialTime(t0)
    tool.setFinalTime(t1)
    tool.setSolveForEquilibrium(False)
    tool.setResultsDir(str(tmp))
    so = osim.StaticOptimization()
    so.setName("StaticOptimization")
    so.setStartTime(t0)
    so.setEndTime(t1)
    so.setStepInterval(1)
    so.setInDegrees(True)
    so.setUseModelForceSet(True)
    so.setActivationExponent(ACTIVATION_EXPONENT)
    so.setUseMusclePhysiology(True)
    so.setConvergenceCriterion(CONVERGENCE)
    so.setMaxIterations(MAX_ITER)
    tool.getAnalysisSet().cloneAndAppend(so)
    setup = tmp / f"setup_so_{name}.xml"
    tool.printToXML(str(setup))
    return setup


def run_so(name: str, setup_of, repeats: int, kinds=("activation",)) -> dict:
    """Run the AnalyzeTool ``repeats`` times (setup_of(tmp) writes the setup); copy the first
    run's setup and ``so_<name>_<kind>.sto`` to tests/reference/data. Returns wall times
    (run, load) and the optimizer messages of the first run."""
    OUT.mkdir(parents=True, exist_ok=True)
    logdir = tempfile.TemporaryDirectory()
    log = Path(logdir.name) / "opensim.log"
    walls, loads = [], []
    for rep in range(repeats):
        with tempfile.TemporaryDirectory() as tmpdir:
            tmp = Path(tmpdir)
            setup = setup_of(tmp)
            tic = time.perf_counter()
            tool = osim.AnalyzeTool(str(setup))
            loads.append(time.perf_counter() - tic)
            if rep == 0:
                osim.Logger.setLevelString("warn")
                osim.Logger.addFileSink(str(log))
            tic = time.perf_counter()
            ok = tool.run()
            walls.append(time.perf_counter() - tic)
            if rep == 0:
                osim.Logger.removeFileSink()
                osim.Logger.setLevelString("error")
            assert ok, f"AnalyzeTool (StaticOptimization) failed for {name}"
            if rep == 0:
                shutil.copy(setup, OUT / setup.name)
                for kind in kinds:
                    src = tmp / f"{name}_StaticOptimization_{kind}.sto"
                    assert src.exists(), f"{src.name} missing (have {sorted(p.name for p in tmp.iterdir())})"
                    shutil.copy(src, OUT / f"so_{name}_{kind}.sto")
        print(f"{name} run {rep}: {walls[-1]:.2f} s", flush=True)
    return {"walls": walls, "loads": loads, "messages": optimizer_messages(log)}


def optimizer_messages(log: Path) -> list[str]:
    """Lines of the OpenSim log that report optimizer trouble (first run only)."""
    if not log.exists():
        return []
    keys = ("failed", "not converge", "did not", "exceeded", "warning")
    return [ln.strip() for ln in log.read_text(errors="replace").splitlines()
            if any(k in ln.lower() for k in keys) and "vtp" not in ln.lower()]


def main() -> None:
    run = run_so(NAME, build_setup, REPEATS, kinds=("activation", "force"))
    walls, loads = run["walls"], run["loads"]
    cols, act, _ = read_mot(OUT / f"so_{NAME}_activation.sto")
    fcols, force, _ = read_mot(OUT / f"so_{NAME}_force.sto")
    assert np.all(np.isfinite(act)) and np.all(np.isfinite(force))
    n_mus = sum(1 for c in cols if c not in ("FX", "FY", "FZ", "MX", "MY", "MZ"))
    muscle_cols = [i for i, c in enumerate(cols) if c not in ("FX", "FY", "FZ", "MX", "MY", "MZ")]
    a = act[:, 1:][:, muscle_cols]
    msgs = run["messages"]
    sat_rows = np.where(np.any(a >= 0.999, axis=1))[0]
    sat_names = sorted(set(cols[muscle_cols[j]] for j in np.where(a >= 0.999)[1]))
    print(f"optimizer messages: {len(msgs)}; first: {msgs[:3]}")
    print(f"activation {act.shape}, force {force.shape}, muscle activation range "
          f"[{a.min():.4f}, {a.max():.4f}]; wall median {statistics.median(walls):.2f} s")
    body = f"""
Tool: OpenSim {opensim_version()} AnalyzeTool with a StaticOptimization analysis (Python
bindings). Script: `tests/reference/make_static_optimization.py`. No randomness.

Files: `so_{NAME}_activation.sto` ({act.shape[0]} rows; {n_mus} muscles + residual actuators
FX FY FZ MX MY MZ: for these the value is the control, i.e. force / optimal_force),
`so_{NAME}_force.sto` (actuator forces, N or N·m), `setup_so_{NAME}.xml` (exact setup;
absolute paths of the machine that ran it).

Settings: model `{MODEL.relative_to(REPO)}` (92 Thelen2003Muscle), force_set_files
`{ACTUATORS.relative_to(REPO)}` appended (replace_force_set = false; pelvis residuals FX, FY, FZ
(PointActuators, optimal_force as in the file) and MX, MY, MZ (TorqueActuators); no reserve
actuators), external_loads_file `{LOADS.relative_to(REPO)}`, coordinates_file
`{COORDS.relative_to(REPO)}`, lowpass_cutoff_frequency_for_coordinates = {LOWPASS_HZ:g} Hz,
time {T0}–{T1} s, solve_for_equilibrium_for_auxiliary_states = false. StaticOptimization:
step_interval = 1 (every IK frame), use_model_force_set = true, activation_exponent =
{ACTIVATION_EXPONENT:g}, use_muscle_physiology = true, optimizer_convergence_criterion = {CONVERGENCE:g},
optimizer_max_iterations = {MAX_ITER}. Differences from the shipped
`data/gait2392/setup_static_optimization.xml`: that one uses the RRA-adjusted model and RRA
kinematics (subject01_walk1_RRA_Kinematics_q.sto, no filter), gait2392_SO_weak_Residual_Actuators.xml
and step_interval 10.

Frames where some muscle activation is ≥ 0.999 (at its upper bound 1; the hip abductors / psoas
of the left leg cannot meet the moments comfortably without reserve actuators; tests should mask
or loosen these frames):
{len(sat_rows)} of {act.shape[0]}, t = {', '.join(f'{t:.3f}' for t in act[sat_rows, 0])} s; muscles
{', '.join(sat_names)}. OpenSim log lines (level warn, first run) mentioning failure/warnings during the run: {len(msgs)}{(' (first: `' + msgs[0][:160] + '`)') if msgs else ''}.
The force file also carries the applied
external loads (columns `calcn_r_ExternalForce_1_Fx` ... `_Tz`, and `calcn_l_ExternalForce_2_*`).

Wall time of `tool.run()` (filtering, splining, model assembly and the per-frame optimizations;
model loading excluded): median {statistics.median(walls):.2f} s of {REPEATS} ({', '.join(f'{w:.2f}' for w in walls)}),
1 core; `AnalyzeTool(setup)` construction (loads model + force set): median
{statistics.median(loads):.2f} s.
"""
    append_readme("Static optimization (make_static_optimization.py)", body)


if __name__ == "__main__":
    sys.exit(main())
