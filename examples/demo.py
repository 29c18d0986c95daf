"""``make demo``: the walking, running and jumping analyses of the bundled trials, each with its
OpenSim files, summary.json and report.html, and a report of the three together.

Writes results/demo/{walk,run,jump}/report.html and results/demo/session_report.html."""
from __future__ import annotations

import time

import jump_analysis
import run_analysis
import walk_analysis
from bundled import RESULTS

from biomech.report import build_report


def run(out=RESULTS / "demo") -> dict:
    tic = time.perf_counter()
    reports = {}
    for name, example in (("walk", walk_analysis), ("run", run_analysis), ("jump", jump_analysis)):
        t = time.perf_counter()
        summary = example.run(out / name)
        reports[name] = out / name / summary["files"]["report"]
        print(f"  ({time.perf_counter() - t:.1f} s)")
    reports["all"] = build_report([out / "walk", out / "run", out / "jump"], out / "session_report.html")
    print(f"demo done in {time.perf_counter() - tic:.1f} s; reports:")
    for name, path in reports.items():
        print(f"  {name}: {path}")
    return reports


def main():
    run()


if __name__ == "__main__":
    main()
