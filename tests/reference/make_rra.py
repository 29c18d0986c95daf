"""Reference residual reduction from OpenSim 4.6's RRATool on the gait2392 walk (shipped setup).

Run with the OpenSim environment (never imported by tests or the package):

    nice -n 10 /work/osimvenv/bin/python tests/reference/make_rra.py [--keep DIR]

Setup: data/gait2392/subject01_Setup_RRA.xml unchanged (model subject01_simbody.osim, force set
replaced by gait2392_RRA_Actuators.xml, tasks gait2392_RRA_Tasks.xml, control constraints
gait2392_RRA_ControlConstraints.xml, kinematics subject01_walk1_ik.mot low-passed at 6 Hz,
t = 0.5 .. 2.0 s, torso COM adjusted, window 0.001 s as the tool sets it).

Writes tests/reference/data/rra_gait2392_walk.npz: torso mass centre before/after, the adjusted
model's body masses, the RRA kinematics (Kinematics_q, degrees) and the Actuation forces on a 10 ms
grid, pErr on the same grid, the average residuals the tool wrote, and the wall time of run().
With ``--keep DIR`` the raw results in DIR are re-read (no rerun; the wall time is read back).
"""
from __future__ import annotations

import json
import sys
import time
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from tracking_common import GAIT, OUT, on_grid, read_sto, stage

NAME = "subject01_walk1_RRA"
FILES = ["subject01_Setup_RRA.xml", "gait2392_RRA_Actuators.xml", "gait2392_RRA_ControlConstraints.xml",
         "gait2392_RRA_Tasks.xml", "subject01_simbody.osim", "subject01_walk1_grf.xml", "subject01_walk1_grf.mot",
         "subject01_walk1_ik.mot"]
T0, T1 = 0.5, 2.0


def run(work: Path) -> float:
    import opensim as osim  # the OpenSim environment only
    osim.Logger.addFileSink(str(work / "opensim_rra.log"))
    stage(FILES, work)
    tool = osim.RRATool(str(work / "subject01_Setup_RRA.xml"))
    tic = time.perf_counter()
    ok = tool.run()
    wall = time.perf_counter() - tic
    if not ok:
        raise RuntimeError("RRATool.run() returned false; see opensim_rra.log")
    (work / "wall.json").write_text(json.dumps({"wall_time": wall, "version": osim.GetVersionAndDate()}))
    return wall


def body_props(osim_file: Path) -> dict[str, tuple[float, list[float]]]:
    root = ET.parse(osim_file).getroot()
    out = {}
    for body in root.iter("Body"):
        mass = body.find("mass")
        com = body.find("mass_center")
        if mass is not None and com is not None:
            out[body.get("name")] = (float(mass.text), [float(x) for x in com.text.split()])
    return out


def main() -> None:
    keep = Path(sys.argv[sys.argv.index("--keep") + 1]) if "--keep" in sys.argv else Path("/tmp/i20_ref/rra")
    if "--keep" not in sys.argv:
        run(keep)
    meta = json.loads((keep / "wall.json").read_text())
    res = keep / "ResultsRRA"
    before = body_props(GAIT / "subject01_simbody.osim")
    after = body_props(keep / "subject01_simbody_adjusted.osim")
    qlab, qrows, _ = read_sto(res / f"{NAME}_Kinematics_q.sto")
    tq, q = on_grid(qrows[:, 0], qrows[:, 1:], T0, T1)
    # every row too: OpenSim's CMC tracks these (make_cmc.py), and so do the tests
    q_full_time, q_full = np.unique(qrows[:, 0], return_index=True)
    q_full = qrows[q_full, 1:]
    flab, frows, _ = read_sto(res / f"{NAME}_Actuation_force.sto")
    tf, f = on_grid(frows[:, 0], frows[:, 1:], T0, T1)
    plab, prows, _ = read_sto(res / f"{NAME}_pErr.sto")
    tp, p = on_grid(prows[:, 0], prows[:, 1:], T0, T1)
    avg = {}
    for line in (res / f"{NAME}_avgResiduals.txt").read_text().splitlines():
        if "average =" in line:
            key, val = line.split("average =")
            avg[key.strip()] = float(val)
    names = sorted(before)
    OUT.mkdir(parents=True, exist_ok=True)
    np.savez_compressed(
        OUT / "rra_gait2392_walk.npz",
        torso_com_before=np.array(before["torso"][1]), torso_com_after=np.array(after["torso"][1]),
        body_names=np.array(names), mass_before=np.array([before[n][0] for n in names]),
        mass_after=np.array([after[n][0] for n in names]),
        q_time=tq, q_names=np.array(qlab), q_deg=q, q_full_time=q_full_time, q_full_deg=q_full, force_time=tf, force_names=np.array(flab), force=f,
        perr_time=tp, perr_names=np.array(plab), perr=p,
        avg_residual_names=np.array(list(avg)), avg_residuals=np.array(list(avg.values())),
        wall_time=meta["wall_time"], opensim_version=meta["version"], t0=T0, t1=T1)
    shift = 1e3 * (np.array(after["torso"][1]) - np.array(before["torso"][1]))
    print(f"RRA wall {meta['wall_time']:.1f} s; torso COM shift (mm) {shift}; final average residuals {avg}")


if __name__ == "__main__":
    main()
