"""Tracking (CMC) and residual reduction (RRA) of the gait2392 walk against OpenSim 4.6's
CMCTool and RRATool on the shipped setups (as tests/reference/make_cmc.py and make_rra.py).

CMC side by side on the same window, 0.5-0.6 s (both sides: the 0.03 s of initial muscle
states, then the 10 ms intervals from 0.53 s, six of them: OpenSim integrates to t1 - 0.01),
since OpenSim's whole stride takes hours here; ours alone over the whole stride (0.5-1.99 s:
initial states and 146 intervals) against real time. RRA is timed per call over the whole
stride on both sides (ours: the median of 5 calls, OpenSim one call, which takes 30 s)."""
from __future__ import annotations

import shutil
import tempfile
from pathlib import Path

import numpy as np

from harness import DATA, Entry, opensim

ORDER = 60
GAIT = DATA / "gait2392"
REF = Path(__file__).resolve().parents[1] / "tests" / "reference" / "data" / "rra_gait2392_walk.npz"
CMC_FILES = ["subject01_Setup_CMC.xml", "gait2392_CMC_Actuators.xml", "gait2392_CMC_ControlConstraints.xml",
             "gait2392_CMC_Tasks.xml", "subject01_walk1_grf.xml", "subject01_walk1_grf.mot"]
RRA_FILES = ["subject01_Setup_RRA.xml", "gait2392_RRA_Actuators.xml", "gait2392_RRA_ControlConstraints.xml",
             "gait2392_RRA_Tasks.xml", "subject01_simbody.osim", "subject01_walk1_grf.xml", "subject01_walk1_grf.mot",
             "subject01_walk1_ik.mot"]
T0, T1, OSIM_CMC_T1 = 0.5, 2.0, 0.6
_KEEP_ALIVE: list = []


def _cmc_inputs(folder: Path) -> None:
    """The shipped CMC setup with OpenSim 4.6's RRA outputs (adjusted model, kinematics) beside it."""
    from biomech.io.osim_adjust import write_adjusted_model
    from biomech.io.storage import write_storage
    ref = np.load(REF)
    for f in CMC_FILES:
        shutil.copy(GAIT / f, folder / f)
    write_adjusted_model(GAIT / "subject01_simbody.osim", folder / "subject01_simbody_adjusted.osim",
                         mass_centers={"torso": ref["torso_com_after"]})
    (folder / "ResultsRRA").mkdir(exist_ok=True)
    write_storage(folder / "ResultsRRA" / "subject01_walk1_RRA_Kinematics_q.sto", ref["q_full_time"],
                  [str(n) for n in ref["q_names"]], ref["q_full_deg"], name="Coordinates", in_degrees=True)


def entries(quick: bool = False) -> list[Entry]:
    from biomech.tools.tracking import run_setup

    tmp = tempfile.TemporaryDirectory(prefix="biomech-bench-tracking-")
    _KEEP_ALIVE.append(tmp)
    cmc_dir, rra_dir = Path(tmp.name) / "cmc", Path(tmp.name) / "rra"
    cmc_dir.mkdir()
    rra_dir.mkdir()
    _cmc_inputs(cmc_dir)
    for f in RRA_FILES:
        shutil.copy(GAIT / f, rra_dir / f)
    t1 = 0.6 if quick else T1
    cmc_t1 = 0.6 if quick else 1.99  # OpenSim 4.6's RRA kinematics end at 1.999 s
    n_stride = int(round((cmc_t1 - T0 - 0.03) / 0.01))
    n_window = int(round((OSIM_CMC_T1 - 0.01 - T0 - 0.03) / 0.01))

    def ours_cmc_window():
        res, _ = run_setup(cmc_dir / "subject01_Setup_CMC.xml", out_dir=cmc_dir / "ours_window",
                           t1=OSIM_CMC_T1 - 0.01)
        return res

    def ours_cmc():
        res, _ = run_setup(cmc_dir / "subject01_Setup_CMC.xml", out_dir=cmc_dir / "ours", t1=cmc_t1)
        return res

    def ours_rra():
        res, _ = run_setup(rra_dir / "subject01_Setup_RRA.xml", out_dir=rra_dir / "ours", t1=t1)
        return res

    theirs_cmc = theirs_rra = None
    osim = opensim()
    if osim is not None:
        def theirs_cmc():
            tool = osim.CMCTool(str(cmc_dir / "subject01_Setup_CMC.xml"))
            tool.setFinalTime(OSIM_CMC_T1)
            tool.setResultsDir(str(cmc_dir / "opensim"))
            if not tool.run():
                raise RuntimeError("CMCTool.run() returned false")

        def theirs_rra():
            tool = osim.RRATool(str(rra_dir / "subject01_Setup_RRA.xml"))
            tool.setFinalTime(t1)
            tool.setResultsDir(str(rra_dir / "opensim"))
            if not tool.run():
                raise RuntimeError("RRATool.run() returned false")

    note = ("gait2392 walk, shipped setups (data/gait2392/subject01_Setup_CMC.xml, _Setup_RRA.xml with their "
            "tasks, actuators and control constraints). ")
    return [
        Entry(name="tracking (CMC): gait2392 walk 0.5-0.6 s, 92 Thelen muscles, per 10 ms interval", unit="interval",
              ours=ours_cmc_window, opensim=theirs_cmc, ours_units=n_window, opensim_units=n_window,
              target_ratio=50.0, repeats=1, opensim_repeats=1,
              notes=note + "Both sides over 0.5-0.6 s: reading the files, the 0.03 s of initial muscle states, "
                           f"then {n_window} intervals from 0.53 s (OpenSim integrates to its final time minus "
                           "one interval; ours is given that end), writing the results; ours "
                           "`biomech.tools.tracking.run_setup`, OpenSim `CMCTool(setup).run()`. Per interval: the "
                           "whole call divided by the intervals. Model: the scaled model with OpenSim 4.6's RRA "
                           "torso COM; desired kinematics: OpenSim 4.6's RRA output."),
        Entry(name="tracking (CMC): gait2392 walk, the whole stride, per 10 ms interval", unit="interval",
              ours=ours_cmc, opensim=None, ours_units=n_stride, target_s=0.01, repeats=1,
              notes=note + f"Ours alone over {T0}-{cmc_t1} s (the initial muscle states and {n_stride} intervals: "
                           "every interval's predictor, QP, root solve and BDF plant); real time is 0.01 s per "
                           "interval."),
        Entry(name="residual reduction (RRA): gait2392 walk, torso COM adjusted, 1 ms intervals", unit="call",
              ours=ours_rra, opensim=theirs_rra, target_ratio=50.0, repeats=5, opensim_repeats=1,
              notes=note + f"Both: {T0}-{t1} s, kinematics low-passed at 6 Hz, the torso COM adjusted from the "
                           "average residuals, then the torque-driven tracking with 1 ms intervals; ours "
                           "`run_setup(subject01_Setup_RRA.xml)`, OpenSim `RRATool(setup).run()`."),
    ]
