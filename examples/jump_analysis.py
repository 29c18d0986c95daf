"""Drop jump: the OpenCap LabValidation subject's first drop jump on the LaiArnold model
(walker knees, Simbody-compatible velocity terms so OpenSim's ID is the reference), landing to
take-off, rigid tendon with reserves and the fully-activated tendon.

The LaiArnold model's muscles route over wrap surfaces: where biomech does not apply a wrap,
``load_model`` warns and the summary's ``warnings`` list it (inverse dynamics is unaffected).

``python examples/jump_analysis.py`` writes results/examples/jump/."""
from __future__ import annotations

from bundled import RESULTS, bundled_trial

from biomech.pipeline import analyze_trial

FORMULATIONS = ("rigid", "fully-activated")


def run(out=RESULTS / "examples" / "jump", t0: float = 1.19, t1: float = 2.29, formulations=FORMULATIONS,
        report: bool = True, trial: str = "dropjump1") -> dict:
    config = bundled_trial(trial, time_window=[t0, t1], tendon=list(formulations))
    summary = analyze_trial(config, out, report=report)
    phase = [c for c in summary["cycles"] if c["kind"] == "contact"]
    if phase:
        print(f"{trial}: contact {phase[0]['start']:.3f}-{phase[0]['end']:.3f} s")
    peak = summary["inverse_dynamics"]["peak_abs"]
    print("  peak moments (N m): " + ", ".join(f"{c} {peak[c + '_moment']:.0f}"
                                               for c in ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")))
    ref = summary["reference"].get("id", {})
    if "max_rms" in ref:
        print(f"  against OpenSim ID: largest RMS {ref['max_rms']:.2g} ({ref['worst']})")
    print(f"  results and report in {out}")
    return summary


def main():
    run()


if __name__ == "__main__":
    main()
