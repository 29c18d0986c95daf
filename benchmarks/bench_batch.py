"""Batch processing of a session (biomech.pipeline.run_batch): wall time with 1 and 2 local
workers, peak memory of a 50-trial against a 5-trial batch, and a Dask LocalCluster run
against the local pool. There is no OpenSim counterpart: absolute numbers and ratios between
configurations.

``python benchmarks/bench_batch.py`` (about 3.5 minutes on 2 idle cores) measures (on a shared
machine another load spoils the 2-worker timing: ``--repeat 3`` keeps the best runs):

- time: the bundled session (examples/bundled_session.toml: walking, running and two drop
  jumps with their windows and formulations, every trial with its report, and the session
  report) repeated to 8 trials, on 1 and on 2 workers; target 2 workers <= 0.6 x 1 worker;
- memory: peak resident memory of the whole process tree (parent and workers, sampled every
  50 ms from /proc) of a 5-trial and a 50-trial batch (the bundled trials on short windows,
  rigid formulation, with reports, repeated; 2 workers); target 50 trials <= 1.10 x 5 trials;
- Dask: the short session (4 trials) on a ``distributed.LocalCluster`` (2 worker processes)
  against the local pool: every .sto value (per-frame solve times aside) and every summary
  number (timings aside) compared, target identical.

It prints a table and writes ``results/bench_batch.json``. ``--quick`` uses fewer trials.
For ``benchmarks/run.py`` (``make bench``) :func:`entries` times the 4 bundled trials on 1 and
2 workers.
"""
from __future__ import annotations

import argparse
import json
import os
import shutil
import sys
import tempfile
import threading
import time
from pathlib import Path

BENCH_DIR = Path(__file__).resolve().parent
REPO = BENCH_DIR.parent
sys.path.insert(0, str(REPO / "examples"))

ORDER = 90
TIME_RATIO_TARGET = 0.6
MEMORY_RATIO_TARGET = 1.10


def _session(n_trials: int, short: bool = True):
    """The bundled session (examples/bundled_session.toml: its windows and formulations, or with
    ``short`` short windows and the rigid formulation) with its trials repeated to ``n_trials``
    (names ``<trial>_<k>``)."""
    import dataclasses

    import batch_session
    base = batch_session.session(short=short)
    if short:
        base = dataclasses.replace(base, trials=tuple(dataclasses.replace(t, tendon=("rigid",))
                                                      for t in base.trials))
    reps = -(-n_trials // len(base.trials))
    trials = [dataclasses.replace(t, name=f"{t.name}_{k}") for k in range(reps) for t in base.trials][:n_trials]
    return dataclasses.replace(base, trials=tuple(trials))


def run_session(n_trials: int, workers: int | None = 2, scheduler=None, out=None, report: bool = True,
                short: bool = True):
    """One batch of ``n_trials`` into a fresh folder; returns (BatchResult, folder)."""
    from biomech.pipeline import run_batch
    folder = Path(out) if out else Path(tempfile.mkdtemp(prefix="bench_batch_"))
    res = run_batch(_session(n_trials, short), folder, workers=workers, scheduler=scheduler, force=True,
                    report=report, progress=False)
    if res.exit_code:
        raise RuntimeError(f"benchmark batch had failures: {[r['message'] for r in res.failed + res.partial]}")
    return res, folder


def _cpu_s() -> float:
    """User + system CPU seconds of this process and its finished children (the pool's workers
    are joined at the end of each batch): with the wall time it shows whether the machine gave
    the batch the cores it asked for (another load on a shared machine hides the speed-up)."""
    import resource
    a, b = resource.getrusage(resource.RUSAGE_SELF), resource.getrusage(resource.RUSAGE_CHILDREN)
    return a.ru_utime + a.ru_stime + b.ru_utime + b.ru_stime


# ------------------------------------------------------------------------------ memory
def _rss_kb(pid: int) -> int:
    try:
        with open(f"/proc/{pid}/status") as fh:
            for line in fh:
                if line.startswith("VmRSS:"):
                    return int(line.split()[1])
    except OSError:
        pass
    return 0


def _children(pid: int) -> list[int]:
    """Every descendant of ``pid`` (from /proc/<p>/stat parent ids)."""
    parent = {}
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/stat") as fh:
                    parent[int(d)] = int(fh.read().rsplit(")", 1)[1].split()[1])
            except (OSError, IndexError, ValueError):
                continue
    out, frontier = [], [pid]
    while frontier:
        p = frontier.pop()
        kids = [c for c, pp in parent.items() if pp == p]
        out += kids
        frontier += kids
    return out


class PeakMemory:
    """Sample the resident memory of this process and its descendants every ``interval`` s;
    ``peak_total_mb`` (the sum at its highest), ``peak_worker_mb`` (the largest single child),
    ``peak_parent_mb``."""

    def __init__(self, interval: float = 0.05):
        self.interval = interval
        self.peak_total = self.peak_worker = self.peak_parent = 0
        self.samples = 0
        self._stop = threading.Event()
        self._thread = threading.Thread(target=self._run, daemon=True)

    def _run(self):
        me = os.getpid()
        while not self._stop.is_set():
            kids = _children(me)
            rss = {p: _rss_kb(p) for p in kids}
            parent = _rss_kb(me)
            self.peak_parent = max(self.peak_parent, parent)
            self.peak_worker = max([self.peak_worker] + list(rss.values()))
            self.peak_total = max(self.peak_total, parent + sum(rss.values()))
            self.samples += 1
            self._stop.wait(self.interval)

    def __enter__(self):
        self._thread.start()
        return self

    def __exit__(self, *exc):
        self._stop.set()
        self._thread.join()

    def as_dict(self) -> dict:
        return {"peak_total_mb": self.peak_total / 1024, "peak_worker_mb": self.peak_worker / 1024,
                "peak_parent_mb": self.peak_parent / 1024, "samples": self.samples}


# ------------------------------------------------------------------------------ comparison
def compare_folders(a: Path, b: Path, names: list[str]) -> dict:
    """Largest difference between two sessions' results: every .sto value (without the
    per-frame solve times) and every summary number (without timings and solve times)."""
    import numpy as np

    from biomech.io.storage import read_storage

    def strip(s):
        s = dict(s)
        s.pop("timings", None)
        s.pop("files", None)
        for rec in s.get("static_optimization", {}).values():
            rec.pop("solve_time_s", None)
        return s

    files, worst, summaries_equal = 0, 0.0, True
    for n in names:
        for p in sorted((a / n).glob("*.sto")):
            ta, tb = read_storage(p), read_storage(b / n / p.name)
            keep = [i for i, lab in enumerate(ta.labels) if lab != "solve_time"]
            if ta.labels != tb.labels or ta.data.shape != tb.data.shape:
                return {"files": files, "identical": False, "why": f"{n}/{p.name} differs in shape"}
            worst = max(worst, float(np.max(np.abs(ta.data[:, keep] - tb.data[:, keep]), initial=0.0)),
                        float(np.max(np.abs(ta.time - tb.time), initial=0.0)))
            files += 1
        sa = json.loads((a / n / "summary.json").read_text())
        sb = json.loads((b / n / "summary.json").read_text())
        summaries_equal &= strip(sa) == strip(sb)
    return {"files": files, "max_abs_difference": worst, "summaries_equal": summaries_equal,
            "identical": worst == 0.0 and summaries_equal}


# ------------------------------------------------------------------------------ main
def measure(quick: bool = False, parts=("time", "memory", "dask"), log=print, repeat: int = 1) -> dict:
    import platform
    n_time, n_small, n_large, n_dask = (4, 5, 20, 4) if quick else (8, 5, 50, 4)
    out: dict = {"machine": {"cpus": os.cpu_count(), "python": platform.python_version(),
                             "load_average": list(os.getloadavg())}, "quick": quick}
    # warm the file caches and the lazy imports once (not measured)
    shutil.rmtree(run_session(1, workers=0, report=True)[1])

    if "time" in parts:
        out["time"] = _measure_time(n_time, quick, log, repeat)
    if "memory" in parts:
        out["memory"] = _measure_memory(n_small, n_large, log)
    if "dask" in parts:
        out["dask"] = _measure_dask(n_dask, log)
    return out


def _measure_time(n_time: int, quick: bool, log, repeat: int = 1) -> dict:
    """Wall and CPU time of the session on 2 and on 1 worker (2 first: on a shared machine the
    2-worker run is the one another load spoils); the best of ``repeat`` runs each."""
    times, cpu, load = {1: [], 2: []}, {1: [], 2: []}, {1: [], 2: []}
    for _ in range(repeat):
        for w in (2, 1):
            tic, c0 = time.perf_counter(), _cpu_s()
            folder = run_session(n_time, workers=w, short=quick)[1]
            times[w].append(time.perf_counter() - tic)
            cpu[w].append(_cpu_s() - c0)
            load[w].append(os.getloadavg()[0])
            shutil.rmtree(folder)
            log(f"  {n_time} trials on {w} worker(s): {times[w][-1]:.1f} s wall, {cpu[w][-1]:.1f} s CPU "
                f"(load average {load[w][-1]:.1f})")
    best = {w: min(v) for w, v in times.items()}
    return {"trials": n_time, "workers_1_s": times[1], "workers_2_s": times[2],
                   "cpu_1_s": cpu[1], "cpu_2_s": cpu[2], "load_average_after": load,
                   "ratio_2_to_1": best[2] / best[1], "target": TIME_RATIO_TARGET,
                   "pass": best[2] / best[1] <= TIME_RATIO_TARGET}


def _measure_memory(n_small: int, n_large: int, log) -> dict:
    mem = {}
    for n in (n_small, n_large):
        with PeakMemory() as pm:
            tic = time.perf_counter()
            folder = run_session(n, workers=2)[1]
        shutil.rmtree(folder)
        mem[n] = dict(pm.as_dict(), wall_s=time.perf_counter() - tic)
        log(f"  {n} trials: peak {mem[n]['peak_total_mb']:.0f} MB (largest worker {mem[n]['peak_worker_mb']:.0f} MB), "
            f"{mem[n]['wall_s']:.1f} s")
    ratio = mem[n_large]["peak_total_mb"] / mem[n_small]["peak_total_mb"]
    out = {f"trials_{n}": v for n, v in mem.items()}
    out.update(ratio_large_to_small=ratio, target=MEMORY_RATIO_TARGET, pass_=ratio <= MEMORY_RATIO_TARGET)
    return out


def _measure_dask(n_dask: int, log) -> dict:
    try:
        import distributed
    except ImportError:
        return {"skipped": "dask[distributed] is not installed"}
    else:
        local, folder_local = run_session(n_dask, workers=2)
        with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True,
                                      dashboard_address=None) as cluster:
            tic = time.perf_counter()
            dask_res, folder_dask = run_session(n_dask, scheduler=cluster.scheduler_address)
            wall = time.perf_counter() - tic
        cmp = compare_folders(folder_local, folder_dask, [r["name"] for r in local.records])
        shutil.rmtree(folder_local)
        shutil.rmtree(folder_dask)
        log(f"  Dask LocalCluster: {cmp['files']} files compared, largest difference "
            f"{cmp.get('max_abs_difference')}, summaries equal {cmp.get('summaries_equal')}, {wall:.1f} s")
        return dict(cmp, wall_s=wall, local_wall_s=local.wall_s, workers=dask_res.workers)


def table(r: dict) -> str:
    rows = ["| measurement | value | target | result |", "|---|---|---|---|"]
    if "time" in r:
        t = r["time"]
        rows += [f"| bundled session of {t['trials']} trials, 1 worker | {min(t['workers_1_s']):.1f} s | | |",
                 f"| same, 2 workers | {min(t['workers_2_s']):.1f} s | | |",
                 f"| CPU time, 1 / 2 workers (whole process tree, best run) | "
                 f"{t['cpu_1_s'][t['workers_1_s'].index(min(t['workers_1_s']))]:.1f} / "
                 f"{t['cpu_2_s'][t['workers_2_s'].index(min(t['workers_2_s']))]:.1f} s | | |",
                 f"| ratio 2 workers / 1 worker | {t['ratio_2_to_1']:.2f} | <= {t['target']} | "
                 f"{'pass' if t['pass'] else 'FAIL'} |"]
    if "memory" in r:
        m = r["memory"]
        small, large = sorted((k for k in m if k.startswith("trials_")), key=lambda k: int(k.split("_")[1]))
        rows += [f"| peak memory, {small.split('_')[1]} trials (parent + workers) | {m[small]['peak_total_mb']:.0f} MB "
                 f"(largest worker {m[small]['peak_worker_mb']:.0f} MB) | | |",
                 f"| peak memory, {large.split('_')[1]} trials | {m[large]['peak_total_mb']:.0f} MB (largest worker "
                 f"{m[large]['peak_worker_mb']:.0f} MB) | | |",
                 f"| ratio {large.split('_')[1]} / {small.split('_')[1]} trials | {m['ratio_large_to_small']:.3f} | "
                 f"<= {m['target']} | {'pass' if m['pass_'] else 'FAIL'} |"]
    if "dask" in r:
        d = r["dask"]
        if "skipped" in d:
            rows.append(f"| Dask LocalCluster vs local pool | skipped: {d['skipped']} | identical | n/a |")
        else:
            rows.append(f"| Dask LocalCluster vs local pool ({d['files']} .sto files + summaries) | largest "
                        f"difference {d.get('max_abs_difference')}, summaries equal: {d.get('summaries_equal')} | "
                        f"identical | {'pass' if d.get('identical') else 'FAIL'} |")
    return "\n".join(rows)


def entries(quick: bool = False):
    """For benchmarks/run.py: the 4 bundled trials (short windows, with reports) as one session
    on 1 and on 2 local workers, per trial."""
    from harness import Entry
    n = 4
    notes = ("run_batch of the bundled trials (examples/bundled_session.toml, short windows, rigid), reports included, "
             "fresh results folder each call; no OpenSim counterpart")
    return [Entry(name=f"batch session, {n} trials, {w} worker(s)",
                  ours=lambda w=w: shutil.rmtree(run_session(n, workers=w)[1]),
                  unit="trial", ours_units=n, repeats=1 if quick else 2, notes=notes) for w in (1, 2)]


def main(argv=None) -> int:
    for name in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
        os.environ.setdefault(name, "1")
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--quick", action="store_true", help="fewer trials (a smoke run, no targets)")
    ap.add_argument("--out", type=Path, default=REPO / "results" / "bench_batch.json")
    ap.add_argument("--repeat", type=int, default=1, help="time runs per worker count (the best counts)")
    ap.add_argument("--only", choices=["time", "memory", "dask"], action="append",
                    help="run only these parts (repeatable)")
    a = ap.parse_args(argv)
    tic = time.perf_counter()
    r = measure(a.quick, tuple(a.only or ("time", "memory", "dask")), repeat=a.repeat)
    r["total_s"] = time.perf_counter() - tic
    a.out.parent.mkdir(parents=True, exist_ok=True)
    a.out.write_text(json.dumps(r, indent=1))
    print(table(r))
    print(f"\n{r['total_s']:.0f} s; wrote {a.out}")
    ok = (r.get("time", {}).get("pass", True) and r.get("memory", {}).get("pass_", True)
          and r.get("dask", {}).get("identical", True))
    return 0 if ok or a.quick else 1


if __name__ == "__main__":
    sys.exit(main())
