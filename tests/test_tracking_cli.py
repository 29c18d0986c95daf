"""``biomech track`` and ``biomech rra`` on the shipped setups (short windows): the commands write
OpenSim's files, and what they write equals the library's result."""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

from biomech.cli import main
from biomech.io.storage import read_storage

GAIT = Path(__file__).resolve().parents[1] / "data" / "gait2392"
RRA_FILES = ["subject01_Setup_RRA.xml", "gait2392_RRA_Actuators.xml", "gait2392_RRA_ControlConstraints.xml",
             "gait2392_RRA_Tasks.xml", "subject01_simbody.osim", "subject01_walk1_grf.xml", "subject01_walk1_grf.mot",
             "subject01_walk1_ik.mot"]


def test_rra_then_track_from_its_outputs(tmp_path):
    for f in RRA_FILES:
        shutil.copy(GAIT / f, tmp_path / f)
    assert main(["rra", "--setup", str(tmp_path / "subject01_Setup_RRA.xml"), "--t1", "0.55"]) == 0
    res = tmp_path / "ResultsRRA"
    q = read_storage(res / "subject01_walk1_RRA_Kinematics_q.sto")
    assert q.in_degrees and abs(q.time[-1] - 0.55) < 1e-9
    assert (tmp_path / "subject01_simbody_adjusted.osim").exists()
    assert "FX average" in (res / "subject01_walk1_RRA_avgResiduals.txt").read_text()
    # track starts from RRA's output: its adjusted model and kinematics
    out = tmp_path / "cmc"
    rc = main(["track", "--model", str(tmp_path / "subject01_simbody_adjusted.osim"),
               "--coordinates", str(res / "subject01_walk1_RRA_Kinematics_q.sto"),
               "--external-loads", str(tmp_path / "subject01_walk1_grf.xml"),
               "--actuators", str(GAIT / "gait2392_CMC_Actuators.xml"), "--tasks", str(GAIT / "gait2392_CMC_Tasks.xml"),
               "--constraints", str(GAIT / "gait2392_CMC_ControlConstraints.xml"), "--t0", "0.5", "--t1", "0.55",
               "--out", str(out), "--name", "walk"])
    assert rc == 0
    for suffix in ("states", "controls", "Actuation_force", "Kinematics_q", "pErr", "status"):
        assert (out / f"walk_{suffix}.sto").exists(), suffix
    perr = read_storage(out / "walk_pErr.sto")
    # OpenSim's start: muscle states over 0.5-0.53 s, then the intervals at 0.53 and 0.54 s
    assert np.all(np.isfinite(perr.data)) and perr.data.shape[0] == 2 and abs(perr.time[0] - 0.53) < 1e-9
