"""Marker-based inverse kinematics of the gait2392 walking trial against OpenSim's
InverseKinematicsTool with the same model, markers, task weights and window."""
from __future__ import annotations

import tempfile
from pathlib import Path

from common import GAIT2392, our_model
from harness import DATA, Entry, opensim

SETUP = DATA / "gait2392" / "subject01_Setup_IK.xml"
MARKERS = DATA / "gait2392" / "subject01_walk1.trc"
T0, T1 = 0.5, 1.5
ORDER = 40
_KEEP_ALIVE: list = []


def entries(quick: bool = False) -> list[Entry]:
    from biomech.tools.inverse_kinematics import inverse_kinematics
    from biomech.io.ik_setup import read_ik_setup
    from biomech.io.trc import read_trc

    model = our_model()
    setup = read_ik_setup(SETUP)
    table = read_trc(MARKERS)
    n_frames = int(((table.time >= T0 - 1e-9) & (table.time <= T1 + 1e-9)).sum())
    tmp = tempfile.TemporaryDirectory(prefix="biomech-bench-ik-")
    out = Path(tmp.name)

    def ours():
        return inverse_kinematics(model, table, setup, t0=T0, t1=T1)

    theirs = None
    osim = opensim()
    if osim is not None:
        osim_model = osim.Model(str(GAIT2392))
        osim_model.initSystem()

        def theirs():
            tool = osim.InverseKinematicsTool(str(SETUP))
            tool.setModel(osim_model)
            tool.setMarkerDataFileName(str(MARKERS))
            tool.setStartTime(T0)
            tool.setEndTime(T1)
            tool.setResultsDir(str(out))
            tool.setOutputMotionFileName(str(out / "ik.mot"))
            if not tool.run():
                raise RuntimeError("InverseKinematicsTool.run() returned false")

    _KEEP_ALIVE.append(tmp)
    return [Entry(name=f"inverse kinematics: walking trial {T0}-{T1} s, {n_frames} frames", unit="frame",
                  ours=ours, opensim=theirs, ours_units=n_frames, opensim_units=n_frames, target_ratio=10.0,
                  notes="Ours: `inverse_kinematics(model, markers, setup, t0, t1)` (weighted least squares per "
                        "frame, Gauss-Newton/Newton with Pinocchio Jacobians, warm-started). OpenSim: "
                        "`InverseKinematicsTool(setup)` with the model in memory, `run()` (writes the .mot). "
                        "Both use the setup's marker weights and accuracy. Per frame.")]
