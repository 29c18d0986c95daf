"""The benchmarks still build: every ``benchmarks/bench_*.py`` imports and makes its entries
(their inputs: copied setups, adjusted models, sampled poses) with OpenSim disabled, so a
change to the package that breaks a benchmark fails here and not first in ``make bench``.
Nothing is timed."""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

BENCH = Path(__file__).resolve().parents[1] / "benchmarks"


def test_every_benchmark_module_builds_its_entries():
    out = subprocess.run([sys.executable, str(BENCH / "run.py"), "--list", "--no-opensim"], capture_output=True,
                         text=True, timeout=300, cwd=BENCH.parent)
    assert out.returncode == 0, out.stderr[-2000:]
    groups = {line.split(":", 1)[0].removeprefix("bench_") for line in out.stdout.splitlines() if ":" in line}
    modules = {p.stem.removeprefix("bench_") for p in BENCH.glob("bench_*.py")}
    assert modules <= groups, sorted(modules - groups)
