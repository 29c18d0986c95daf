"""Reference joint angles and marker errors from OpenSim 4.6's InverseKinematicsTool.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_inverse_kinematics.py

Case ``gait2392_walk``: model data/gait2392/subject01_simbody.osim, markers
data/gait2392/subject01_walk1.trc, the tasks, weights, accuracy, constraint weight and time
range (0.5-2.5 s) of data/gait2392/subject01_Setup_IK.xml. Outputs in tests/reference/data/:

* ``ik_gait2392_walk.mot``                          coordinates (degrees for rotational ones)
* ``ik_gait2392_walk_marker_errors.sto``            total squared error, RMS, max per frame (m)
* ``ik_gait2392_walk_model_marker_locations.sto``   model markers in ground per frame (m)
* ``setup_ik_gait2392_walk.xml``                    the exact tool setup that ran

Case ``gait2392_walk_bounded``: the same with the model edited (BOUNDED_EDITS: every
coordinate clamped, narrower knee / hip-adduction ranges, lumbar_rotation locked),
constraint_weight infinite, 0.5-1.5 s; outputs ``ik_gait2392_walk_bounded*``.

The tool is run REPEATS times (wall time of ``tool.run()``), and so is a Python-driven
InverseKinematicsSolver loop set up as the tool does, timing ``track()`` per frame. The
worst marker of each frame from the tool's log is checked against the model marker
locations it wrote.
"""
from __future__ import annotations

import os
import re
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import opensim as osim

from make_kinematics import DATA, MODELS, OUT, REPO, append_readme, opensim_version, read_mot

REPEATS = 5

SETUP_2392 = DATA / "gait2392" / "subject01_Setup_IK.xml"
TRC_2392 = DATA / "gait2392" / "subject01_walk1.trc"

#: Edits of the model for the bounds/locks case (also applied by the tests, on biomech's Model):
#: every coordinate clamped to its range; narrower ranges so bounds become active; knee
#: defaults moved inside the new ranges (the first frame starts from the default pose);
#: lumbar_rotation locked at its default value (0).
BOUNDED_EDITS = dict(
    clamp_all=True,
    ranges={"knee_angle_r": (-2.0943951, -0.15), "knee_angle_l": (-2.0943951, -0.15),
            "hip_adduction_r": (-0.08, 0.08)},
    defaults={"knee_angle_r": -0.3, "knee_angle_l": -0.3},
    lock=["lumbar_rotation"],
)

CASES = {
    "gait2392_walk": dict(model=MODELS["gait2392"], setup=SETUP_2392, markers=TRC_2392),
    # same trial and tasks; constraint_weight infinite (locks strictly enforced), 0.5-1.5 s
    "gait2392_walk_bounded": dict(model=MODELS["gait2392"], setup=SETUP_2392, markers=TRC_2392,
                                  edits=BOUNDED_EDITS, constraint_weight=float("inf"),
                                  time_range=(0.5, 1.5)),
}


def edit_model(model, edits: dict | None) -> None:
    """Apply BOUNDED_EDITS-style edits to an OpenSim model before initSystem."""
    if not edits:
        return
    cs = model.getCoordinateSet()
    if edits.get("clamp_all"):
        for i in range(cs.getSize()):
            cs.get(i).set_clamped(True)
    for name, (lo, hi) in edits.get("ranges", {}).items():
        cs.get(name).setRangeMin(lo)
        cs.get(name).setRangeMax(hi)
    for name, v in edits.get("defaults", {}).items():
        cs.get(name).setDefaultValue(v)
    for name in edits.get("lock", []):
        cs.get(name).set_locked(True)


def case_model_file(case: dict, tmp: Path) -> Path:
    """The case's model file: the original, or an edited copy written to tmp."""
    if not case.get("edits"):
        return case["model"]
    model = osim.Model(str(case["model"]))
    edit_model(model, case["edits"])
    model.finalizeConnections()
    path = tmp / "edited_model.osim"
    model.printToXML(str(path))
    return path


def configure_tool(tool, case: dict) -> None:
    if "constraint_weight" in case:
        tool.set_constraint_weight(case["constraint_weight"])
    if "time_range" in case:
        tool.setStartTime(case["time_range"][0])
        tool.setEndTime(case["time_range"][1])

_FRAME_RE = re.compile(r"Frame (\d+) \(t ?= ?([-0-9.eE+]+)\):.*RMS ?= ?([-0-9.eE+]+), "
                       r"max ?= ?([-0-9.eE+]+) \(([^)]*)\)")


class _CaptureStdout:
    """Redirect the process's file descriptor 1 (OpenSim's console log sink) to a file."""

    def __init__(self, path: Path):
        self.path = path

    def __enter__(self):
        sys.stdout.flush()
        self._saved = os.dup(1)
        self._file = open(self.path, "w")
        os.dup2(self._file.fileno(), 1)
        return self

    def __exit__(self, *exc):
        sys.stdout.flush()
        os.dup2(self._saved, 1)
        os.close(self._saved)
        self._file.close()


def run_once(case: dict, tmp: Path, log: Path) -> dict:
    tool = osim.InverseKinematicsTool(str(case["setup"]))
    configure_tool(tool, case)
    tool.setName("ik")
    tool.set_model_file(str(case_model_file(case, tmp)))
    tool.set_marker_file(str(case["markers"]))
    tool.setResultsDir(str(tmp))
    tool.setOutputMotionFileName(str(tmp / "ik.mot"))
    tool.set_report_errors(True)
    tool.set_report_marker_locations(True)
    osim.Logger.setLevelString("info")
    with _CaptureStdout(log):
        tic = time.perf_counter()
        ok = tool.run()
        wall = time.perf_counter() - tic
    osim.Logger.setLevelString("error")
    assert ok, "InverseKinematicsTool failed"
    frames = []
    for line in log.read_text().splitlines():
        m = _FRAME_RE.search(line)
        if m:
            frames.append((int(m.group(1)), float(m.group(2)), float(m.group(3)),
                           float(m.group(4)), m.group(5)))
    return dict(tool=tool, wall=wall, frames=frames)


def solver_loop(case: dict) -> dict:
    """The tool's computation driven from Python: InverseKinematicsSolver with the setup's
    marker weights and coordinate references, ``assemble`` at the first frame, then
    ``track`` per frame, each ``track`` timed. Returns times, q (rad/m, CoordinateSet order),
    coordinate names and the per-frame track times (s)."""
    tool = osim.InverseKinematicsTool(str(case["setup"]))
    configure_tool(tool, case)
    model = osim.Model(str(case["model"]))
    edit_model(model, case.get("edits"))
    state = model.initSystem()
    weights = osim.SetMarkerWeights()
    crefs = osim.SimTKArrayCoordinateReference()
    tasks = tool.getIKTaskSet()
    cs = model.getCoordinateSet()
    for i in range(tasks.getSize()):
        task = tasks.get(i)
        if not task.getApply():
            continue
        ct = osim.IKCoordinateTask.safeDownCast(task)
        if ct is None:
            weights.cloneAndAppend(osim.MarkerWeight(task.getName(), task.getWeight()))
            continue
        assert ct.getValueType() in (osim.IKCoordinateTask.DefaultValue,
                                     osim.IKCoordinateTask.ManualValue), "from_file not scripted"
        value = (cs.get(ct.getName()).getDefaultValue()
                 if ct.getValueType() == osim.IKCoordinateTask.DefaultValue else ct.getValue())
        ref = osim.CoordinateReference(ct.getName(), osim.Constant(value))
        ref.setWeight(ct.getWeight())
        crefs.push_back(ref)
    mref = osim.MarkersReference(str(case["markers"]), weights)
    solver = osim.InverseKinematicsSolver(model, mref, crefs, tool.get_constraint_weight())
    solver.setAccuracy(tool.get_accuracy())
    times = np.array(mref.getMarkerTable().getIndependentColumn())
    t0, t1 = tool.getStartTime(), tool.getEndTime()
    i0 = int(np.argmin(np.abs(times - max(t0, times[0]))))
    i1 = int(np.argmin(np.abs(times - min(t1, times[-1]))))
    state.setTime(float(times[i0]))
    tic = time.perf_counter()
    solver.assemble(state)
    assemble = time.perf_counter() - tic
    q, ticks = [], []
    for i in range(i0, i1 + 1):
        state.setTime(float(times[i]))
        tic = time.perf_counter()
        solver.track(state)
        ticks.append(time.perf_counter() - tic)
        q.append([cs.get(j).getValue(state) for j in range(cs.getSize())])
    names = [cs.get(j).getName() for j in range(cs.getSize())]
    return dict(time=times[i0:i1 + 1], q=np.array(q), names=names, track=np.array(ticks),
                assemble=assemble)


def run_case(name: str, case: dict) -> dict:
    walls, tracks, first = [], [], None
    for rep in range(REPEATS):
        with tempfile.TemporaryDirectory() as tmpdir:
            tmp = Path(tmpdir)
            r = run_once(case, tmp, tmp / "ik.log")
            walls.append(r["wall"])
            if rep == 0:
                first = r
                shutil.copy(tmp / "ik.mot", OUT / f"ik_{name}.mot")
                shutil.copy(tmp / "ik_ik_marker_errors.sto", OUT / f"ik_{name}_marker_errors.sto")
                shutil.copy(tmp / "ik_ik_model_marker_locations.sto",
                            OUT / f"ik_{name}_model_marker_locations.sto")
                r["tool"].printToXML(str(OUT / f"setup_ik_{name}.xml"))
        loop = solver_loop(case)
        tracks.append(loop["track"].sum())
    cols, q, in_deg = read_mot(OUT / f"ik_{name}.mot")
    assert in_deg, "IK output not in degrees"
    n = q.shape[0]
    assert len(first["frames"]) == n, f"{len(first['frames'])} frame log lines for {n} rows"
    check = check_worst_markers(name, case, first["frames"])
    # The Python-driven solver loop reproduces the tool's output (written with 8 decimals).
    model = osim.Model(str(case["model"]))
    cs = model.getCoordinateSet()
    rot = [cs.get(c).getMotionType() == 1 for c in loop["names"]]
    qt = np.column_stack([q[:, 1 + cols.index(c)] for c in loop["names"]])
    ql = np.where(rot, np.rad2deg(loop["q"]), loop["q"])
    same = float(np.max(np.abs(qt - ql)))
    assert loop["q"].shape[0] == n and same < 1e-5, f"solver loop differs from the tool by {same}"
    check += (f"; the Python-driven solver loop (used for the per-frame timing) reproduces the "
              f"tool's .mot to {same:.1e} (deg or m)")
    if case.get("edits"):
        check += "; " + bounds_summary(case, loop)
    for f in (f"ik_{name}.mot", f"ik_{name}_marker_errors.sto", f"ik_{name}_model_marker_locations.sto"):
        assert (OUT / f).stat().st_size < 2e6, f"{f} too large"
    return dict(name=name, n=n, t0=q[0, 0], t1=q[-1, 0], ncoords=len(cols),
                wall=min(walls), wall_median=statistics.median(walls), walls=walls,
                track=min(tracks), track_median=statistics.median(tracks), tracks=tracks,
                check=check, **case)


def bounds_summary(case: dict, loop: dict) -> str:
    """Per edited coordinate: frames at a bound (within 1e-6 rad) and the closest approach to
    each bound; the locked coordinates' largest deviation from their default (0)."""
    edits = case["edits"]
    names = loop["names"]
    parts = []
    for c, (lo, hi) in edits.get("ranges", {}).items():
        v = loop["q"][:, names.index(c)]
        assert np.all(v >= lo - 1e-6) and np.all(v <= hi + 1e-6), f"{c} leaves its range"
        parts.append(f"{c} within 1e-6 rad of a bound in "
                     f"{int(np.sum((np.abs(v - lo) < 1e-6) | (np.abs(v - hi) < 1e-6)))} frames, closest "
                     f"approach {np.rad2deg(np.min(v - lo)):.3f} deg to the lower and "
                     f"{np.rad2deg(np.min(hi - v)):.3f} deg to the upper bound")
    for c in edits.get("lock", []):
        v = loop["q"][:, names.index(c)]
        parts.append(f"locked {c} stays within {np.max(np.abs(v)):.1e} of its default 0")
    return "; ".join(parts)


def check_worst_markers(name: str, case: dict, frames: list) -> str:
    """Marker errors recomputed from the written model marker locations and the .trc
    (TimeSeriesTableVec3, mm -> m) agree with the error file and the log's worst marker."""
    cols, loc, _ = read_mot(OUT / f"ik_{name}_model_marker_locations.sto")
    _, err, _ = read_mot(OUT / f"ik_{name}_marker_errors.sto")
    names = [c[:-3] for c in cols[0::3]]
    table = osim.TimeSeriesTableVec3(str(case["markers"]))
    scale = {"mm": 1e-3, "m": 1.0, "cm": 1e-2}[table.getTableMetaDataString("Units")]
    times = np.array(table.getIndependentColumn())
    worst_ok, max_rms_diff = 0, 0.0
    for k in range(loc.shape[0]):
        row = table.getRowAtIndex(int(np.argmin(np.abs(times - loc[k, 0]))))
        labels = list(table.getColumnLabels())
        exp = np.array([[row[labels.index(m)][i] for i in range(3)] for m in names]) * scale
        model = loc[k, 1:].reshape(-1, 3)
        d = np.linalg.norm(model - exp, axis=1)
        rms = np.sqrt(np.mean(d ** 2))
        max_rms_diff = max(max_rms_diff, abs(rms - err[k, 2]))
        if names[int(np.argmax(d))] == frames[k][4]:
            worst_ok += 1
    assert worst_ok == loc.shape[0], f"worst marker disagrees in {loc.shape[0] - worst_ok} frames"
    return (f"{len(names)} markers in use; marker RMS recomputed from the written locations and "
            f"the .trc matches `marker_error_RMS` to {max_rms_diff:.1e} m; the worst marker "
            f"(largest distance) matches the tool's log in {worst_ok}/{loc.shape[0]} frames")


def rel(p: Path) -> str:
    return str(Path(p).resolve().relative_to(REPO))


def main(argv: list[str]) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    results = []
    for name, case in CASES.items():
        r = run_case(name, case)
        print(f"ik_{name}.mot: {r['n']} frames x {r['ncoords']} coords, t {r['t0']}-{r['t1']} s; "
              f"run() best {r['wall']:.3f} s ({1e3 * r['wall'] / r['n']:.2f} ms/frame, median "
              f"{1e3 * r['wall_median'] / r['n']:.2f}), track() best {r['track']:.3f} s "
              f"({1e3 * r['track'] / r['n']:.2f} ms/frame, median {1e3 * r['track_median'] / r['n']:.2f})",
              flush=True)
        print("  " + r["check"])
        results.append(r)
    rows = "\n".join(
        f"| `ik_{r['name']}.mot` | `{rel(r['model'])}` | `{rel(r['markers'])}` | `{rel(r['setup'])}` | "
        f"{r['t0']:.4f}–{r['t1']:.4f} | {r['n']} | {1e3 * r['wall'] / r['n']:.2f} "
        f"({1e3 * r['wall_median'] / r['n']:.2f}) | {1e3 * r['track'] / r['n']:.2f} "
        f"({1e3 * r['track_median'] / r['n']:.2f}) |" for r in results)
    checks = "\n".join(f"- {r['name']}: {r['check']}" for r in results)
    body = f"""
Tool: OpenSim {opensim_version()} `InverseKinematicsTool` (Python bindings). Script:
`tests/reference/make_inverse_kinematics.py` (`/work/osimenv/bin/python
tests/reference/make_inverse_kinematics.py`). No randomness.

Settings: the setup file listed (its IKTaskSet: marker weights and the four coordinate tasks
subtalar/mtp at their default value with weight 1000; accuracy 1e-5; constraint_weight 20;
time_range 0.5–2.5 s), with model_file and marker_file set to the absolute paths listed,
report_errors = report_marker_locations = true, results in a temporary folder. The exact
setup that ran is `setup_ik_<case>.xml` (absolute paths of the machine that ran it).
Outputs: `ik_<case>.mot` (inDegrees=yes: Rotational coordinates in degrees, pelvis
translations in m), `ik_<case>_marker_errors.sto` (`total_squared_error` m², `marker_error_RMS`,
`marker_error_max` m, over the markers in use), `ik_<case>_model_marker_locations.sto`
(model markers in ground, `<marker>_tx/_ty/_tz` m, markers in use only).

Timing (1 core of this machine, best and (median) of {REPEATS} runs; other jobs shared the
machine, so the best is the fairer figure): `run()` wall = load model, read
markers, first assembly from the default pose, tracking, error reporting and logging, writing
files; track() = the sum over frames of `InverseKinematicsSolver.track` alone, timed with
`time.perf_counter` around each call in a Python-driven loop that sets up the solver exactly
as the tool does (same marker weights, coordinate references, constraint weight, accuracy;
`assemble` at the first frame, then `track` at every frame).

| output | model | markers | setup | time (s) | frames | run() ms/frame | track() ms/frame |
|---|---|---|---|---|---|---|---|
{rows}

Checks done by the script:
{checks}

Case `gait2392_walk_bounded` (bounds and locks, OpenSim semantics: `AssemblySolver` restricts
only clamped coordinates to their range and holds locked ones): the same setup with
constraint_weight = Inf and time_range 0.5–1.5 s; the model edited in memory before the run
(the edited copy is written to the temporary folder, not committed): every coordinate
`clamped = true`; ranges knee_angle_r, knee_angle_l [-2.0943951, -0.15] rad, hip_adduction_r
[-0.08, 0.08] rad; default_value knee_angle_r = knee_angle_l = -0.3 rad (inside the new range;
the first frame starts from the default pose); lumbar_rotation `locked = true` (default 0).
The tests apply the same edits to biomech's Model (`BOUNDED_EDITS` in the script).
OpenSim's bounded solve (the Assembler's optimizer with `restrictQ` bounds) keeps every
coordinate at least ~0.15 deg inside its bounds (see the check line above) and is about five
times slower per frame than the unbounded one; its solutions are feasible but not exact
minimisers of the IK cost, so a solver that reaches the bounds finds a lower cost.

Note: the shipped `data/gait2392/subject01_walk1_ik.mot` was made with another setup and
differs from this run by up to 15 deg (subtalar_angle_l; hip rotation 8 deg, hip adduction
5 deg) at the same time stamps; compare with `ik_<case>.mot`.
"""
    append_readme("Inverse kinematics (make_inverse_kinematics.py)", body)


if __name__ == "__main__":
    main(sys.argv[1:])
