"""The main job on bundled data: load the gait2392 model, compute the walking trial's
kinematics, muscle geometry and inverse dynamics, and write OpenSim files to results/demo/.

Run with ``make demo`` (or ``python examples/demo.py``)."""
from __future__ import annotations

import time
from pathlib import Path

import numpy as np

import biomech as bm
from biomech.pipeline.tools import body_kinematics, inverse_dynamics_tool, muscle_analysis

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "gait2392"


def run(out: Path = ROOT / "results" / "demo", t0: float = 0.5, t1: float = 2.0) -> dict:
    tic = time.perf_counter()
    model = bm.load_model(DATA / "subject01_simbody.osim")
    print(model.summary())
    coords, loads = DATA / "subject01_walk1_ik.mot", DATA / "subject01_walk1_grf.xml"
    written = {"kinematics": body_kinematics(model, coords, out)}
    ma = muscle_analysis(model, coords, out, t0=t0, t1=t1, lowpass=6.0)
    written["muscle_lengths"] = ma["length"]
    id_ = inverse_dynamics_tool(model, coords, loads, out, t0=t0, t1=t1, lowpass=6.0)
    written["inverse_dynamics"] = id_["id"]
    res = id_["result"]
    peak = {c: float(np.abs(res.column(c)).max()) for c in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")}
    print("peak joint moments (N m): " + ", ".join(f"{c} {v:.1f}" for c, v in peak.items()))
    s = id_["summary"]
    print(f"pelvis residual force peak {s['force_peak_pct_bw']:.1f}% of body weight")
    print(f"done in {time.perf_counter() - tic:.2f} s; results in {out}")
    return written


def main():
    run()


if __name__ == "__main__":
    main()
