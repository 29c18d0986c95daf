"""Reference computed muscle control from OpenSim 4.6's CMCTool on the gait2392 walk (shipped setup).

Run with the OpenSim environment (never imported by tests or the package):

    nice -n 10 /work/osimvenv/bin/python tests/reference/make_cmc.py [--keep DIR]

Setup: data/gait2392/subject01_Setup_CMC.xml unchanged: model subject01_simbody_adjusted.osim
(92 Thelen2003 muscles) with gait2392_CMC_Actuators.xml appended (residuals and reserves), tasks
gait2392_CMC_Tasks.xml, control constraints gait2392_CMC_ControlConstraints.xml, desired
kinematics ResultsRRA/subject01_walk1_RRA_Kinematics_q.sto, t = 0.5 .. 2.0 s, window 0.01 s, fast
target. The adjusted model and the RRA kinematics are OpenSim 4.6's own, from make_rra.py (run
first; its scratch directory /tmp/i20_ref/rra): the shipped
data/gait2392/subject01_walk1_RRA_Kinematics_q.sto says ``inDegrees=no`` over values in degrees
(an old release's file), which OpenSim 4.6 reads as radians, and the shipped adjusted model
carries an older RRA's torso COM.

Writes tests/reference/data/cmc_gait2392_walk.npz on a 10 ms grid: coordinates (states, rad or m),
activations, fiber lengths and excitations (controls) of the 92 muscles, every actuator force
(Actuation_force: muscles, reserves, residuals), pErr, Kinematics_q (degrees), and the wall time
of run(). With ``--keep DIR`` the raw results in DIR are re-read (no rerun); ``--t1 T`` ends the run
at T s (file ``cmc_gait2392_walk_to_<T>.npz``), ``--t0 T`` starts it at T s (file
``cmc_gait2392_walk_from_<T0>_to_<T1>.npz``).
"""
from __future__ import annotations

import json
import sys
import time
from pathlib import Path

import numpy as np

from tracking_common import OUT, on_grid, read_sto, stage

NAME = "subject01_walk1"
FILES = ["subject01_Setup_CMC.xml", "gait2392_CMC_Actuators.xml", "gait2392_CMC_ControlConstraints.xml",
         "gait2392_CMC_Tasks.xml", "subject01_walk1_grf.xml", "subject01_walk1_grf.mot"]
#: make_rra.py's scratch directory: OpenSim 4.6's adjusted model and RRA kinematics feed this CMC run
RRA_DIR = Path("/tmp/i20_ref/rra")
T0, T1 = 0.5, 2.0


def run(work: Path, t1: float | None = None, t0: float | None = None) -> float:
    import opensim as osim  # the OpenSim environment only
    osim.Logger.addFileSink(str(work / "opensim_cmc.log"))
    if not (RRA_DIR / "wall.json").exists():
        import make_rra
        make_rra.run(RRA_DIR)
    stage(FILES, work, {"ResultsRRA/subject01_walk1_RRA_Kinematics_q.sto":
                        RRA_DIR / "ResultsRRA" / "subject01_walk1_RRA_Kinematics_q.sto",
                        "subject01_simbody_adjusted.osim": RRA_DIR / "subject01_simbody_adjusted.osim"})
    tool = osim.CMCTool(str(work / "subject01_Setup_CMC.xml"))
    if t1 is not None:  # a shorter window (the whole stride takes hours on a loaded machine)
        tool.setFinalTime(t1)
    if t0 is not None:
        tool.setInitialTime(t0)
    tic = time.perf_counter()
    ok = tool.run()
    wall = time.perf_counter() - tic
    if not ok:
        raise RuntimeError("CMCTool.run() returned false; see opensim_cmc.log")
    (work / "wall.json").write_text(json.dumps({"wall_time": wall, "version": osim.GetVersionAndDate()}))
    return wall


def main() -> None:
    t1 = float(sys.argv[sys.argv.index("--t1") + 1]) if "--t1" in sys.argv else None
    t0 = float(sys.argv[sys.argv.index("--t0") + 1]) if "--t0" in sys.argv else None
    tag = "" if t0 is None else f"_from_{t0:g}"
    default = Path("/tmp/i20_ref/cmc" + tag if t1 is None else f"/tmp/i20_ref/cmc{tag}_{t1:g}")
    keep = Path(sys.argv[sys.argv.index("--keep") + 1]) if "--keep" in sys.argv else default
    if "--keep" not in sys.argv:
        run(keep, t1, t0)
    global T0, T1
    T1 = T1 if t1 is None else t1
    T0 = T0 if t0 is None else t0
    meta = json.loads((keep / "wall.json").read_text())
    res = keep / "ResultsCMC"
    out: dict[str, np.ndarray] = {}
    for key, suffix in [("states", "states"), ("controls", "controls"), ("force", "Actuation_force"),
                        ("perr", "pErr"), ("kin_q", "Kinematics_q")]:
        labels, rows, _ = read_sto(res / f"{NAME}_{suffix}.sto")
        t, v = on_grid(rows[:, 0], rows[:, 1:], T0, T1)
        out[f"{key}_time"], out[f"{key}_names"], out[key] = t, np.array(labels), v
    # keep from the states only what the tests compare: coordinate values, activations, fiber lengths
    names = list(out["states_names"])
    keep_cols = [i for i, n in enumerate(names) if n.endswith("/value") or n.endswith("/activation")
                 or n.endswith("/fiber_length")]
    out["states"] = out["states"][:, keep_cols]
    out["states_names"] = np.array([names[i] for i in keep_cols])
    OUT.mkdir(parents=True, exist_ok=True)
    name = "cmc_gait2392_walk" + ("" if T0 == 0.5 else f"_from_{T0:g}") + ("" if T1 == 2.0 else f"_to_{T1:g}")
    np.savez_compressed(OUT / f"{name}.npz", wall_time=meta["wall_time"],
                        opensim_version=meta["version"], t0=T0, t1=T1, **out)
    perr = out["perr"]
    rms = np.sqrt(np.mean(perr ** 2, axis=0))
    print(f"CMC wall {meta['wall_time']:.1f} s; pErr RMS max {rms.max():.3g} ({out['perr_names'][rms.argmax()]})")


if __name__ == "__main__":
    main()
