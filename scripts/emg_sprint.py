"""EMG of the JA1 sprint against the model: the numbers of docs/EMG.md.

Runs :func:`biomech.tools.emg.emg_analysis` on data/c3d-sprinter (JA1_optimized.osim, its IK, the
trial's GRF, the 11 usable EMG channels mapped by JA1Gait35_emg_map.toml) over the second right
gait cycle (0.812-1.25 s: right foot strike to the end of the data), with rigid and compliant
static optimization (residuals and 10 N m reserves), their EMG-informed versions, and the EMG-driven
pass calibrated on the first right cycle (0.352-0.812 s). Prints the tables and writes the files to
``--out`` (default results/emg_sprint).

    python scripts/emg_sprint.py [--out DIR] [--formulations rigid,compliant]
"""
from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

import numpy as np

from biomech.tools.emg import emg_analysis
from biomech.tools.load import load_model

DATA = Path(__file__).resolve().parents[1] / "data" / "c3d-sprinter"


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="results/emg_sprint")
    ap.add_argument("--formulations", default="rigid,compliant")
    a = ap.parse_args()
    model = load_model(DATA / "JA1_optimized.osim")
    tic = time.perf_counter()
    r = emg_analysis(model, DATA / "JA1Gait35_ik.mot", DATA / "JA1Gait35_external_forces.xml",
                     DATA / "JA1Gait35.c3d", DATA / "JA1Gait35_emg_map.toml", a.out, "JA1Gait35",
                     t0=0.812, t1=1.25, reserves=10.0, formulations=tuple(a.formulations.split(",")),
                     informed=True, driven=True, calibration_window=(0.352, 0.812))
    print(f"{time.perf_counter() - tic:.1f} s")
    print(f"{'formulation':18s} {'mean r':>7s} {'mean RMS':>8s} {'timing':>7s}")
    for label, c in r.comparisons.items():
        print(f"{label:18s} {c.mean('correlation'):7.3f} {c.mean('rms'):8.3f} {c.mean('timing_agreement'):7.3f}")
    for label, c in r.comparisons.items():
        print(f"\n{label}: channel muscle r RMS timing")
        for row in c.rows:
            print(f"  {row.channel:8s} {row.muscle:10s} {row.correlation:+.2f} {row.rms:.2f} {row.timing_agreement:.2f}")
    d = json.loads((Path(a.out) / "JA1Gait35_emg_driven.json").read_text())
    print("\nEMG-driven (", d["tendon"], "), gains", {k: round(v, 2) for k, v in d["gains"].items()})
    for c in d["coordinates"]:
        print(f"  {c['coordinate']:18s} RMS {c['rms_Nm']:6.1f} N m  explained {c['explained']:+.2f}  "
              f"peak ID {c['peak_id_Nm']:.0f} N m")
    for label, so in r.solutions.items():
        print(f"{label}: {int(so.flagged.sum())} of {so.time.size} frames flagged, max violation "
              f"{np.nanmax(so.violation):.1e}")


if __name__ == "__main__":
    main()
