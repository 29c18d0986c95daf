"""Walking: the gait2392 subject's walking trial on the bundled lowerlimb43 model, through
inverse dynamics and static optimization with the rigid (OpenSim's), fully-activated (the
thesis) and compliant tendon, compared with OpenSim 4.6's own ID and SO results.

``python examples/walk_analysis.py`` writes results/examples/walk/ (OpenSim files,
summary.json, report.html)."""
from __future__ import annotations

from bundled import DATA, REFERENCE, RESULTS, bundled_trial

from biomech.pipeline import FORMULATIONS, analyze_trial


def run(out=RESULTS / "examples" / "walk", t0: float = 0.5, t1: float = 2.0, formulations=FORMULATIONS,
        report: bool = True) -> dict:
    config = bundled_trial(
        "walk", time_window=[t0, t1], tendon=list(formulations),
        # OpenSim's SO setup for this trial: the pelvis residual actuators of gait2392 (its output is the reference)
        actuators=str(DATA / "gait2392" / "gait2392_SO_Residual_Actuators.xml"),
        reference_so_activation=str(REFERENCE / "so_gait2392_walk_activation.sto"))
    summary = analyze_trial(config, out, report=report)
    r = summary["inverse_dynamics"]["residuals"]
    print(f"walk: {summary['frames']} frames, residual force peak {r['force_peak_pct_bw']:.1f}% BW")
    for key, ref in summary["reference"].items():
        print(f"  against OpenSim ({key}): largest RMS {ref['max_rms']:.2g} ({ref['worst']})")
    for key, comp in summary["comparison"].items():
        for group, g in comp["groups"].items():
            a, b = comp["formulations"]
            print(f"  {key} {group:>13}: peak force {g['force_peak_N'][a]:6.0f} vs {g['force_peak_N'][b]:6.0f} N, "
                  f"passive share {100 * g['passive_share'][a]:4.1f} vs {100 * g['passive_share'][b]:4.1f} %")
    print(f"  results and report in {out}")
    return summary


def main():
    run()


if __name__ == "__main__":
    main()
