"""Running: Hamner et al.'s subject02 running on a treadmill (full-body model with arms), one
gait cycle of the right foot, rigid and compliant tendons, with OpenSim's inverse dynamics as
the reference.

``python examples/run_analysis.py`` writes results/examples/run/."""
from __future__ import annotations

from bundled import RESULTS, bundled_trial

from biomech.pipeline import analyze_trial

# The fully-activated formulation is left out: its stiff tendon integration stops on this
# trial shortly after foot strike (biomech.inverse.so_compliant, SolverError).
FORMULATIONS = ("rigid", "compliant")


def run(out=RESULTS / "examples" / "run", t0: float = 1.05, t1: float = 1.85, formulations=FORMULATIONS,
        report: bool = True) -> dict:
    config = bundled_trial("run", time_window=[t0, t1], tendon=list(formulations))
    summary = analyze_trial(config, out, report=report)
    cycles = summary["cycles"]
    print(f"run: {summary['frames']} frames; cycles: "
          + ", ".join(f"{c['kind']} {c['start']:.3f}-{c['end']:.3f} s" for c in cycles))
    for form, so in summary["static_optimization"].items():
        print(f"  {form}: " + (f"{so['infeasible_frames']} infeasible frames, reserves "
                               f"{'ok' if so['reserves_ok'] else 'above limits'}" if so["status"] == "ok"
                               else so["error"]))
    print(f"  results and report in {out}")
    return summary


def main():
    run()


if __name__ == "__main__":
    main()
