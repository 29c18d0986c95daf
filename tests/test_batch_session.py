"""Batch processing of the bundled trials plus two broken ones (examples/batch_session.py, short
windows): every good trial's results, one clear error record per bad trial, a non-zero exit
code that counts them, a rerun that skips what is up to date, and a Dask ``LocalCluster`` run
whose results are identical to the local process pool's."""
from __future__ import annotations

import io
import json
import sys

import numpy as np
import pytest

from biomech.io.storage import read_storage
from conftest import ROOT

sys.path.insert(0, str(ROOT / "examples"))

GOOD = ["walk", "run", "dropjump1", "dropjump2"]
BAD = {"broken_missing_file": "coordinates file .*walk2_ik.mot does not exist",
       "broken_other_model": "DJ1_ik.mot: column\\(s\\) knee_angle_r_beta.*is the file from another model"}


@pytest.fixture(scope="module")
def local_batch(tmp_path_factory):
    import batch_session
    out = tmp_path_factory.mktemp("session")
    log = io.StringIO()
    result = batch_session.run(out, workers=2, short=True, broken=True, progress=log)
    return out, result, log.getvalue()


def test_good_trials_finish_and_bad_ones_get_one_error_record_each(local_batch):
    import re
    out, result, log = local_batch
    status = {r["name"]: r["status"] for r in result.records}
    assert status == {**{n: "ok" for n in GOOD}, **{n: "failed" for n in BAD}}
    assert result.exit_code == 2
    assert "report_error" not in result.files, result.files.get("report_error")
    for name in GOOD:
        s = json.loads((out / name / "summary.json").read_text())
        assert s["status"] == "ok" and (out / name / "report.html").is_file()
        assert not (out / name / "error.json").exists()
    for name, pattern in BAD.items():
        err = json.loads((out / name / "error.json").read_text())
        assert err["type"] == "DataError" and re.search(pattern, err["message"]), err["message"]
        assert "Traceback" in err["traceback"]
        rec = next(r for r in result.records if r["name"] == name)
        assert re.search(pattern, rec["message"])
    session = json.loads((out / "session_summary.json").read_text())
    assert session["counts"] == {"ok": 4, "partial": 0, "failed": 2, "skipped": 0}
    html = (out / "session_report.html").read_text()
    assert all(n in html for n in BAD) and html.count("<img ") >= 6
    # the task sections rendered in the pool while trials ran are the ones the report renders itself
    from biomech.report import session_report
    again = session_report(out, out / "session_report_serial.html").read_text()
    assert again == html
    for name in GOOD + list(BAD):  # the progress display showed every trial's final state
        assert f"  {name}: {'ok' if name in GOOD else 'failed'}" in log
    assert "[##############################] 6/6" in log


def test_rerun_from_the_command_line_skips_finished_trials(local_batch, tmp_path, capsys):
    import batch_session

    from biomech.cli import main
    from biomech.pipeline.session import write_session

    out, result, _ = local_batch
    before = {n: (out / n / "summary.json").stat().st_mtime_ns for n in GOOD}
    manifest = write_session(batch_session.session(short=True, broken=True), tmp_path / "session.toml")
    rc = main(["batch", str(manifest), "--out", str(out), "--workers", "2", "--quiet"])
    text = capsys.readouterr()
    assert rc == 2
    assert "2 trial(s) failed (exit code 2)" in text.err
    assert "4 skipped as up to date" in text.out
    assert before == {n: (out / n / "summary.json").stat().st_mtime_ns for n in GOOD}
    statuses = {r["name"]: r["status"] for r in json.loads((out / "session_summary.json").read_text())["trials"]}
    assert statuses == {**{n: "skipped" for n in GOOD}, **{n: "failed" for n in BAD}}


def test_a_changed_setting_reruns_only_that_trial(local_batch):
    import dataclasses

    import batch_session

    from biomech.pipeline import run_batch

    out, _, _ = local_batch
    s = batch_session.session(short=True)
    trials = tuple(dataclasses.replace(t, time_window=(1.1, 1.35)) if t.name == "run" else t for t in s.trials)
    result = run_batch(dataclasses.replace(s, trials=trials), out, workers=2, report=False, progress=False)
    assert {r["name"]: r["status"] for r in result.records} == {"walk": "skipped", "run": "ok", "dropjump1": "skipped",
                                                                "dropjump2": "skipped"}
    assert result.exit_code == 0
    assert json.loads((out / "run" / "summary.json").read_text())["window"][1] <= 1.35


def _numbers(folder):
    """Every .sto's data (without the per-frame solve times) and the summary without timings."""
    tables = {}
    for p in sorted(folder.glob("*.sto")):
        t = read_storage(p)
        keep = [i for i, lab in enumerate(t.labels) if lab != "solve_time"]
        tables[p.name] = (t.time, t.labels, t.data[:, keep])
    s = json.loads((folder / "summary.json").read_text())
    for key in ("timings", "files"):
        s.pop(key)
    for rec in s.get("static_optimization", {}).values():
        rec.pop("solve_time_s", None)
    return tables, s


def test_dask_local_cluster_gives_identical_results(local_batch, tmp_path):
    distributed = pytest.importorskip("distributed", reason="dask[distributed] is not installed (pip install 'biomech[dask]')")
    import batch_session

    out, _, _ = local_batch
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as cluster:
        result = batch_session.run(tmp_path, scheduler=cluster.scheduler_address, short=True, broken=True,
                                   report=False, progress=False)
    assert result.backend == "dask" and result.workers == 2 and result.exit_code == 2
    for name in ["walk", "dropjump1", "dropjump2"]:  # 'run' was rerun above with another window
        ours, theirs = _numbers(tmp_path / name), _numbers(out / name)
        assert ours[0].keys() == theirs[0].keys() and len(ours[0]) >= 7
        for f in ours[0]:
            np.testing.assert_array_equal(ours[0][f][0], theirs[0][f][0])
            assert ours[0][f][1] == theirs[0][f][1]
            np.testing.assert_array_equal(ours[0][f][2], theirs[0][f][2], err_msg=f"{name}/{f}")
        assert ours[1] == theirs[1]
    for name in BAD:
        assert json.loads((tmp_path / name / "error.json").read_text())["message"] == \
            json.loads((out / name / "error.json").read_text())["message"]
