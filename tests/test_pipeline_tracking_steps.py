"""``steps = [..., "rra", "track"]`` in a trial: the pipeline runs residual reduction and
computed muscle control on the gait2392 walk (0.5-0.6 s, the shipped RRA and CMC files), and

- what it writes equals what the file-level front doors (:func:`biomech.tools.tracking.rra`,
  :func:`~biomech.tools.tracking.track`) write for the same inputs, track starting from RRA's
  adjusted model and kinematics (as OpenSim's pipeline), to 1e-12;
- the report's tracking-error table is the RMS of the written pErr files, its residual table the
  RMS of the written residual files (recomputed here with plain numpy);
- a trial without ``steps`` writes exactly the files it wrote before tracking steps existed, and
  keeps its fingerprint;
- a bad ``steps`` gets the same error from Python, the command line and a manifest."""
from __future__ import annotations

import hashlib
import json
from pathlib import Path

import numpy as np
import pytest

from biomech.cli import main
from biomech.errors import DataError
from biomech.io.osim_adjust import write_adjusted_model
from biomech.io.storage import read_storage
from biomech.pipeline.analyze import analyze_trial
from biomech.pipeline.batch import run_batch
from biomech.pipeline.config import TRACKING_KEYS, file_digest, load_trial_config, trial_config
from biomech.pipeline.session import load_session
from biomech.report.results import TrialResults
from biomech.report.session import session_report
from biomech.report.tracking import group_force_rows, residual_rows, session_row, tracking_error_rows
from biomech.tools.tracking import rra, track
from biomech.version import __version__
from conftest import DATA

GAIT = DATA / "gait2392"
T0, T1 = 0.5, 0.6
BASE = {"name": "walk", "task": "walk", "model": str(GAIT / "subject01_simbody.osim"),
        "coordinates": str(GAIT / "subject01_walk1_ik.mot"), "external_loads": str(GAIT / "subject01_walk1_grf.xml"),
        "time_window": [T0, T1], "tendon": ["rigid"], "muscle_analysis": False}
FILES = {"rra_actuators": "gait2392_RRA_Actuators.xml", "rra_tasks": "gait2392_RRA_Tasks.xml",
         "rra_constraints": "gait2392_RRA_ControlConstraints.xml", "track_actuators": "gait2392_CMC_Actuators.xml",
         "track_tasks": "gait2392_CMC_Tasks.xml", "track_constraints": "gait2392_CMC_ControlConstraints.xml"}
TRACKING = dict(BASE, steps=["static_optimization", "rra", "track"], **{k: str(GAIT / f) for k, f in FILES.items()})


@pytest.fixture(scope="module")
def tracked(tmp_path_factory):
    out = tmp_path_factory.mktemp("tracked")
    return out, analyze_trial(trial_config(TRACKING), out)


def _same_tables(a: Path, b: Path) -> None:
    ta, tb = read_storage(a), read_storage(b)
    assert ta.labels == tb.labels, a.name
    assert ta.data.shape == tb.data.shape, a.name
    assert np.abs(ta.time - tb.time).max() <= 1e-12, a.name
    assert np.abs(ta.data - tb.data).max() <= 1e-12, a.name


def test_steps_write_what_the_tools_write(tracked, tmp_path):
    out, s = tracked
    assert s["status"] == "ok", s["errors"]
    assert s["rra"]["flagged_intervals"] == 0 and s["track"]["flagged_intervals"] == 0
    assert s["track"]["start"] == "rra"
    assert not [w for w in s["warnings"] if "tracking window" in w]
    t0, t1 = s["tracking_window"]  # the frames' window, within the coordinates' span
    assert abs(t0 - s["window"][0]) < 1e-5 and abs(t1 - s["window"][1]) < 1e-5
    g = {k: str(GAIT / f) for k, f in FILES.items()}
    direct = rra(BASE["model"], BASE["coordinates"], BASE["external_loads"], actuators=g["rra_actuators"],
                 tasks=g["rra_tasks"], control_constraints=g["rra_constraints"], t0=t0, t1=t1, lowpass=6.0)
    paths = direct.write(tmp_path, "walk_RRA")
    adj = direct.adjustment
    paths["model"] = write_adjusted_model(BASE["model"], tmp_path / "walk_RRA_adjusted.osim", masses=adj.masses,
                                          mass_centers={adj.body: adj.com_after})
    assert set(paths) == set(s["files"]["rra"])
    for key, p in paths.items():
        mine = out / s["files"]["rra"][key]
        if Path(p).suffix == ".sto":
            _same_tables(mine, Path(p))
        else:  # the adjusted model and the average residuals: the same text
            assert mine.read_text() == Path(p).read_text(), key
    # track from the direct RRA's model and kinematics (OpenSim's CMC setup: no filter)
    cmc = track(paths["model"], paths["q"], BASE["external_loads"], actuators=g["track_actuators"],
                tasks=g["track_tasks"], control_constraints=g["track_constraints"], lowpass=None)
    cpaths = cmc.write(tmp_path, "walk_CMC")
    assert set(cpaths) == set(s["files"]["track"])
    for key, p in cpaths.items():
        _same_tables(out / s["files"]["track"][key], Path(p))
    for suffix in ("states", "controls", "Actuation_force", "Kinematics_q", "pErr"):  # OpenSim's names
        assert (out / f"walk_CMC_{suffix}.sto").is_file() and (out / f"walk_RRA_{suffix}.sto").is_file()


def test_report_tables_are_the_written_files(tracked):
    out, s = tracked
    results = TrialResults(out)
    motion = dict(zip(s["model"]["coord_names"], s["model"]["coord_motion"]))
    perr = {step: read_storage(out / s["files"][step]["pErr"]) for step in ("rra", "track")}
    rows = tracking_error_rows(results)
    assert [r[0] for r in rows] == perr["rra"].labels
    for name, unit, rms_rra, rms_track in rows:
        scale = 180.0 / np.pi if motion[name] == "rotational" else 1.0
        assert unit == ("deg" if scale != 1.0 else "m")
        for step, got in (("rra", rms_rra), ("track", rms_track)):
            e = perr[step].data[:, perr[step].labels.index(name)] * scale
            assert got == pytest.approx(np.sqrt(np.sum(e * e) / e.size), rel=1e-12), (step, name)
    files = [out / s["files"]["id_residuals"], out / s["files"]["rra"]["forces"], out / s["files"]["track"]["forces"]]
    tables = [read_storage(f) for f in files]
    for row in residual_rows(results):
        for got, tab in zip(row[2:], tables):
            x = tab.data[:, tab.labels.index(row[0])]
            assert got == pytest.approx(np.sqrt(np.mean(x * x)), rel=1e-12), row[0]
    # RRA reduces the residual forces it is meant to (the vertical one from 58 N to about 7 N RMS here)
    fy = next(r for r in residual_rows(results) if r[0] == "FY")
    assert fy[3] < 0.2 * fy[2]
    # the group forces: the muscles' columns of the written force files, summed by hand
    cmc = read_storage(out / s["files"]["track"]["forces"])
    so = read_storage(out / s["files"]["static_optimization"]["rigid"]["force"])
    quads = ["rect_fem_r", "vas_med_r", "vas_int_r", "vas_lat_r"]
    row = next(r for r in group_force_rows(results) if r[0] == "quadriceps")
    ft = sum(cmc.data[:, cmc.labels.index(m)] for m in quads)
    fs = np.interp(cmc.time, so.time, sum(so.data[:, so.labels.index(m)] for m in quads))
    assert so.time[0] <= cmc.time[0] and cmc.time[-1] <= so.time[-1] + 1e-9
    assert row[1] == "rigid"
    assert row[2:] == pytest.approx([np.abs(ft).max(), np.abs(fs).max(), np.sqrt(np.mean((ft - fs) ** 2))], rel=1e-12)
    html = (out / "report.html").read_text()
    assert "Tracking: residual reduction and computed muscle control" in html
    assert "Muscle group forces: tracking against static optimization" in html
    assert "static optimization (rigid)" in html  # the figure's legend (data-axes): both beside each other


def test_session_report_summarizes_the_tracking(tracked, tmp_path):
    """The session report's tracking line: the worst rotational coordinate of track's pErr file and
    the FY / MZ residual RMS before and after RRA, recomputed here from the written files."""
    out, s = tracked
    row = session_row(TrialResults(out))
    motion = dict(zip(s["model"]["coord_names"], s["model"]["coord_motion"]))
    perr = read_storage(out / s["files"]["track"]["pErr"])
    rms = {n: float(np.sqrt(np.mean(np.rad2deg(perr.data[:, k]) ** 2)))
           for k, n in enumerate(perr.labels) if motion[n] == "rotational"}
    worst = max(rms, key=rms.get)
    assert row[1:4] == [worst, "deg", pytest.approx(rms[worst], rel=1e-12)]
    before = read_storage(out / s["files"]["id_residuals"])
    after = read_storage(out / s["files"]["rra"]["forces"])
    for k, name in ((4, "FY"), (6, "MZ")):
        for got, tab in ((row[k], before), (row[k + 1], after)):
            x = tab.data[:, tab.labels.index(name)]
            assert got == pytest.approx(np.sqrt(np.mean(x * x)), rel=1e-12), name
    html = session_report([out], tmp_path / "session.html").read_text()
    assert "Tracking (RRA, CMC)" in html and worst in html


def test_default_steps_leave_the_analysis_unchanged(tmp_path):
    """A trial without ``steps`` (and one with the default written out) writes the files an
    analysis wrote before the tracking steps, and its fingerprint is the old recipe's: the
    settings without the new keys (so saved results stay up to date)."""
    default = trial_config(BASE)
    explicit = trial_config(dict(BASE, steps=["static_optimization"]))
    assert default == explicit and default.steps == ("static_optimization",)
    a = analyze_trial(default, tmp_path / "a", report=False)
    b = analyze_trial(explicit, tmp_path / "b", report=False)
    names = sorted(p.name for p in (tmp_path / "a").iterdir())
    assert names == sorted(p.name for p in (tmp_path / "b").iterdir())
    # the list main's code (commit 676e987, before the tracking steps) writes for this trial
    assert names == [".biomech-run.json", ".biomech.lock", "summary.json", "walk_coordinates.sto", "walk_grf.sto", "walk_id.sto", "walk_id_residuals.sto",
                     "walk_rigid_MuscleAnalysis_ActiveFiberForceAlongTendon.sto",
                     "walk_rigid_MuscleAnalysis_FiberLength.sto", "walk_rigid_MuscleAnalysis_FiberVelocity.sto",
                     "walk_rigid_MuscleAnalysis_NormalizedFiberLength.sto",
                     "walk_rigid_MuscleAnalysis_PassiveFiberForceAlongTendon.sto",
                     "walk_rigid_MuscleAnalysis_TendonForce.sto", "walk_rigid_StaticOptimization_activation.sto",
                     "walk_rigid_StaticOptimization_force.sto", "walk_rigid_StaticOptimization_status.sto",
                     "walk_segments.sto", "walk_speeds.sto", "walk_vertical_grf.sto"]
    assert "rra" not in a and "track" not in a and "rra" not in a["files"] and "track" not in a["files"]
    assert a["fingerprint"] == b["fingerprint"]
    old = {k: v for k, v in default.settings().items() if k not in ("steps", "subject", "scale_record", *TRACKING_KEYS)}
    files = {role: [file_digest(p) for p in paths] for role, paths in default.input_files().items()}
    payload = json.dumps({"settings": old, "files": files, "biomech": __version__}, sort_keys=True)
    assert a["fingerprint"] == hashlib.sha256(payload.encode()).hexdigest()


def _cli_error(args, capsys) -> str:
    assert main(args) == 2
    return capsys.readouterr().err


@pytest.mark.parametrize("steps, needs", [(["static_optimization", "cmc"], "unknown step(s) 'cmc'"),
                                          (["track"], "track needs track_actuators"),
                                          (["rra"], "rra needs rra_actuators")])
def test_bad_steps_same_error_from_python_cli_and_manifest(steps, needs, tmp_path, capsys):
    with pytest.raises(DataError) as py:
        trial_config(dict(BASE, steps=steps))
    message = str(py.value).removeprefix("trial: ")
    assert needs in message
    cli = _cli_error(["analyze", "--model", BASE["model"], "--coordinates", BASE["coordinates"], "--out",
                      str(tmp_path / "x"), "--steps", *steps], capsys)
    assert message in cli
    trial = tmp_path / "walk.toml"
    trial.write_text(f'model = "{BASE["model"]}"\ncoordinates = "{BASE["coordinates"]}"\nsteps = {json.dumps(steps)}\n')
    with pytest.raises(DataError) as manifest:
        load_trial_config(trial)
    assert str(manifest.value) == f"{trial}: {message}"  # naming the file and the key
    assert message in _cli_error(["analyze", str(trial)], capsys)
    session = tmp_path / "session.toml"
    session.write_text(f'name = "s"\n[[trial]]\nname = "walk"\nmodel = "{BASE["model"]}"\n'
                       f'coordinates = "{BASE["coordinates"]}"\nsteps = {json.dumps(steps)}\n')
    invalid = load_session(session).invalid  # a batch runs the valid trials, records this one as failed
    assert len(invalid) == 1 and invalid[0].message == f"{session}: trial 'walk': {message}"


def test_rra_on_a_bundled_model_is_refused():
    with pytest.raises(DataError, match="rra needs an OpenSim .osim model"):
        trial_config(dict(TRACKING, model="lowerlimb43", steps=["rra"],
                          **{k: v for k, v in TRACKING.items() if k.startswith("rra_")}))


ONE_TORQUE = """<?xml version="1.0" encoding="UTF-8"?>
<OpenSimDocument Version="20302">
<ForceSet name="no_residuals"><objects>
<CoordinateActuator name="hip_flexion_r"><coordinate> hip_flexion_r </coordinate>
<optimal_force> 300.0 </optimal_force></CoordinateActuator>
</objects><groups/></ForceSet>
</OpenSimDocument>
"""


def test_a_failed_rra_is_recorded_and_track_not_run(tmp_path, capsys):
    """A force set without residual actuators: rra fails, recorded per step; track (which starts
    from its outputs) is recorded as not run; static optimization's results stand (status partial,
    the command's exit code 3: completed with failed parts)."""
    acts = tmp_path / "no_residuals.xml"
    acts.write_text(ONE_TORQUE)
    cfg = trial_config(dict(TRACKING, rra_actuators=str(acts)))
    s = analyze_trial(cfg, tmp_path / "t", report=False)
    assert s["status"] == "partial" and s["rra"]["status"] == "failed"
    assert "needs residual actuators named FX" in s["errors"]["rra"]["message"]
    assert s["track"]["status"] == "failed" and "rra step it starts from failed" in s["errors"]["track"]["message"]
    assert s["static_optimization"]["rigid"]["status"] == "ok"
    assert "rra" not in s["files"] and "track" not in s["files"]
    trial = tmp_path / "walk.toml"
    lines = [f"{k} = {json.dumps(v)}" for k, v in dict(TRACKING, rra_actuators=str(acts)).items()]
    trial.write_text("\n".join(lines) + "\n")
    assert main(["analyze", str(trial), "--out", str(tmp_path / "cli"), "--no-report", "--quiet"]) == 3
    assert "rra: FAILED" in capsys.readouterr().out


def test_a_batch_runs_the_steps_of_its_manifest(tracked, tmp_path):
    """The same trial from a session manifest (``steps`` and the force sets in ``[defaults]``):
    the batch writes the same tracking files with the same numbers, and a rerun skips it as up
    to date (the fingerprint covers the steps and their files)."""
    out, s = tracked
    lines = ['name = "s"', "[defaults]"] + [f"{k} = {json.dumps(v)}" for k, v in TRACKING.items() if k != "name"]
    manifest = tmp_path / "session.toml"
    manifest.write_text("\n".join(lines + ["[[trial]]", 'name = "walk"']) + "\n")
    res = run_batch(manifest, tmp_path / "results", workers=0, report=False, progress=False)
    assert [r["status"] for r in res.records] == ["ok"] and res.exit_status() == 0
    folder = tmp_path / "results" / "walk"
    batch = json.loads((folder / "summary.json").read_text())
    assert batch["files"]["rra"] == s["files"]["rra"] and batch["files"]["track"] == s["files"]["track"]
    for step in ("rra", "track"):
        _same_tables(folder / batch["files"][step]["pErr"], out / s["files"][step]["pErr"])
        _same_tables(folder / batch["files"][step]["forces"], out / s["files"][step]["forces"])
    again = run_batch(manifest, tmp_path / "results", workers=0, report=False, progress=False)
    assert [r["status"] for r in again.records] == ["skipped"]


def test_flagged_tracking_intervals_make_the_status_check(tracked):
    """The report's verdict counts flagged tracking intervals: one more reason, status check."""
    from biomech.report.status import assess
    out, s = tracked
    _, before = assess(TrialResults(out, s))
    assert not any(r.startswith(("rra:", "track:")) for r in before)  # none flagged in this run
    flagged = dict(s, track=dict(s["track"], flagged_intervals=1))
    verdict, reasons = assess(TrialResults(out, flagged))
    assert verdict == "check" and reasons == before + [
        f"track: 1 of {s['track']['intervals']} intervals flagged (desired accelerations not met, largest violation "
        f"{s['track']['max_violation']:.3g} rad/s²)"]


def test_track_alone_starts_from_the_trial_coordinates(tmp_path):
    """steps = ["track"]: no static optimization, no RRA; tracking from the trial's model and
    coordinates (FIR at the trial's lowpass) equals the front door's; the report is still written."""
    g = {k: str(GAIT / f) for k, f in FILES.items() if k.startswith("track_")}
    cfg = trial_config(dict(BASE, steps=["track"], **g))
    s = analyze_trial(cfg, tmp_path / "t")
    assert s["status"] == "ok", s["errors"]
    assert s["static_optimization"] == {} and "rra" not in s and s["track"]["start"] == "coordinates"
    assert "report" in s["files"] and not [w for w in s["warnings"] if "tracking window" in w]
    t0, t1 = s["tracking_window"]
    direct = track(BASE["model"], BASE["coordinates"], BASE["external_loads"], actuators=g["track_actuators"],
                   tasks=g["track_tasks"], control_constraints=g["track_constraints"], t0=t0, t1=t1, lowpass=6.0)
    for key, p in direct.write(tmp_path / "direct", "walk_CMC").items():
        _same_tables(tmp_path / "t" / s["files"]["track"][key], Path(p))
    rows = tracking_error_rows(TrialResults(tmp_path / "t"))
    assert rows and all(r[2] is None and r[3] is not None for r in rows)  # no RRA column values
