"""The running and jumping examples on short windows (the walking example is the fixture of
tests/test_pipeline_analyze.py, the batch example that of tests/test_batch_session.py), and
``biomech report`` rebuilding reports from their folders."""
from __future__ import annotations

import sys

import pytest

from conftest import ROOT, REF

sys.path.insert(0, str(ROOT / "examples"))


@pytest.fixture(scope="module")
def run_and_jump(tmp_path_factory):
    import jump_analysis
    import run_analysis
    base = tmp_path_factory.mktemp("examples")
    run = run_analysis.run(base / "run", t0=1.1, t1=1.45, formulations=("rigid",))
    jump = jump_analysis.run(base / "jump", t0=1.45, t1=1.8, formulations=("rigid",))
    return base, run, jump


def test_running_example(run_and_jump):
    base, s, _ = run_and_jump
    assert s["status"] == "ok" and s["task"] == "run" and s["model"]["nq"] == 37
    assert s["reference"]["id"]["max_rms"] < 1e-6  # OpenSim 4.6 InverseDynamicsTool (tests/reference/data)
    assert s["static_optimization"]["rigid"]["failed_frames"] == 0
    assert (base / "run" / "report.html").is_file()


def test_jumping_example(run_and_jump):
    base, _, s = run_and_jump
    assert s["status"] == "ok" and s["task"] == "jump" and s["settings"]["simbody_compat"]
    assert s["reference"]["id"]["max_rms"] < 1e-6  # OpenSim's, with Simbody's walker-knee terms
    assert [c["kind"] for c in s["cycles"]] == ["window"]  # the short window lies inside the contact
    assert s["events"]["DJ1_R"]["foot_strike"][0] == pytest.approx(1.497, abs=2e-3)


def test_report_command_rebuilds_trial_and_session_reports(run_and_jump, tmp_path, capsys):
    from biomech.cli import main
    base, _, _ = run_and_jump
    out = tmp_path / "both.html"
    assert main(["report", str(base / "run"), str(base / "jump"), "--out", str(out)]) == 0
    html = out.read_text()
    assert "Task: run" in html and "Task: jump" in html and html.count("<img ") >= 4
    one = tmp_path / "jump.html"
    assert main(["report", str(base / "jump"), "--out", str(one), "--reference-so-force",
                 str(REF / "so_gait2392_walk_force.sto")]) == 0
    text = one.read_text()
    assert "so_force: rigid force against so_gait2392_walk_force.sto" in text
    assert "frames compared" in text and "soleus_r" in text  # columns both files have
    assert "wrote" in capsys.readouterr().out
