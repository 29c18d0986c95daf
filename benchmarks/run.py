"""Run the benchmarks: ``python benchmarks/run.py [--only NAME] [--quick] [--no-opensim] [--list]``.

Discovers ``benchmarks/bench_*.py``; each exposes ``entries(quick=False)`` returning a list of
:class:`harness.Entry`. Every entry is timed on our side and, where the ``opensim`` package is
importable, on OpenSim's in the same run. A full run writes ``benchmarks/RESULTS.md`` and
``benchmarks/results.json``; a partial (``--only``) or ``--quick`` run prints the table and
writes only with ``--write`` (so a quick look does not replace the committed numbers).

BLAS/OpenMP thread pools are pinned to one thread (environment variables set here before
numpy is imported, and threadpoolctl when installed), as OpenSim runs single-threaded.
"""
from __future__ import annotations

import os
import sys

from pathlib import Path

THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
              "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")
for _name in THREAD_ENV:  # before anything imports numpy
    os.environ[_name] = "1"

BENCH_DIR = Path(__file__).resolve().parent
sys.path.insert(0, str(BENCH_DIR))
sys.path.insert(1, str(BENCH_DIR.parent))

import argparse  # noqa: E402
import contextlib  # noqa: E402
import importlib  # noqa: E402
import inspect  # noqa: E402
import shlex  # noqa: E402
import time  # noqa: E402
import warnings  # noqa: E402

import harness  # noqa: E402


def discover() -> list[str]:
    """Module names of benchmarks/bench_*.py, ordered by their ``ORDER`` (default 100), then name."""
    names = sorted(p.stem for p in BENCH_DIR.glob("bench_*.py"))
    return sorted(names, key=lambda n: (getattr(importlib.import_module(n), "ORDER", 100), n))


def load_entries(module_name: str, quick: bool) -> list[harness.Entry]:
    mod = importlib.import_module(module_name)
    if not hasattr(mod, "entries"):
        raise SystemExit(f"benchmarks/{module_name}.py has no entries() function")
    fn = mod.entries
    got = fn(quick=quick) if "quick" in inspect.signature(fn).parameters else fn()
    for e in got:
        if not isinstance(e, harness.Entry):
            raise SystemExit(f"benchmarks/{module_name}.py: entries() returned {type(e).__name__}, expected Entry")
        e.group = e.group or module_name
    return got


def selected(entry: harness.Entry, only: list[str]) -> bool:
    if not only:
        return True
    hay = f"{entry.group} {entry.name}".lower()
    return any(o.lower() in hay for o in only)


def thread_limits():
    """threadpoolctl's limit to one thread when it is installed, else a no-op (the
    environment variables above already apply)."""
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        return contextlib.nullcontext(), "environment variables " + ", ".join(f"{n}=1" for n in THREAD_ENV[:3])
    return threadpool_limits(limits=1), "threadpoolctl limits=1 and environment variables set to 1"


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--only", action="append", default=[], metavar="NAME",
                    help="run entries whose module or name contains NAME (repeatable), e.g. 'paths', 'load'")
    ap.add_argument("--quick", action="store_true", help="fewer samples and OpenSim poses")
    ap.add_argument("--no-opensim", action="store_true", help="time our side only (OpenSim columns n/a)")
    ap.add_argument("--list", action="store_true", help="list the entries and exit")
    ap.add_argument("--write", action="store_true", help="write RESULTS.md/results.json also for a partial or quick run")
    ap.add_argument("--out", type=Path, default=BENCH_DIR, help="folder for RESULTS.md and results.json")
    args = ap.parse_args(argv)

    if args.no_opensim:
        harness.disable_opensim()
    osim = harness.opensim()
    settings = harness.Settings.make(args.quick)
    limits, pinning = thread_limits()
    command = "python benchmarks/run.py" + ("" if argv is None and len(sys.argv) == 1 else
                                            " " + " ".join(shlex.quote(a) for a in (argv if argv is not None else sys.argv[1:])))

    entries = []
    for name in discover():
        entries += [e for e in load_entries(name, args.quick) if selected(e, args.only)]
    if args.list:
        for e in entries:
            print(f"{e.group}: {e.name}")
        return 0
    if not entries:
        print(f"no benchmark matches {args.only} (modules: {', '.join(discover())})", file=sys.stderr)
        return 2

    print(f"{len(entries)} benchmark(s); OpenSim: {osim.__version__ if osim else 'not available'}; "
          f"{'quick' if args.quick else 'full'} run", flush=True)
    info = harness.machine_info(pinning)
    results = []
    with limits:
        info["blas"] = harness.blas_info()
        for e in entries:
            tic = time.perf_counter()
            print(f"- {e.name} ...", end=" ", flush=True)
            with warnings.catch_warnings(record=True) as caught:
                warnings.simplefilter("default")  # each distinct warning once, kept with the result
                r = harness.run_entry(e, settings)
            r["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
            ratio = "n/a" if r["ratio"] is None else f"{r['ratio']:.3g}"
            print(f"ours {harness.format_seconds(r['ours']['median_s'])}/{e.unit}, OpenSim "
                  f"{harness.format_seconds((r['opensim'] or {}).get('median_s'))}/{e.unit}, ratio {ratio}, "
                  f"{r['verdict']} ({time.perf_counter() - tic:.1f} s)", flush=True)
            for w in r["warnings"]:
                print(f"  warning: {w}")
            results.append(r)
    info["load_average_end"] = [round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else []
    print()
    print(harness.results_table(results))
    partial = bool(args.only) or args.quick
    if partial and not args.write:
        print("\n(partial or quick run: RESULTS.md not written; pass --write to write it)")
        return 0
    args.out.mkdir(parents=True, exist_ok=True)
    harness.write_results(results, info, settings, args.out / "RESULTS.md", args.out / "results.json", command)
    print(f"\nwrote {args.out / 'RESULTS.md'} and {args.out / 'results.json'}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
