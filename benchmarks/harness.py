"""Benchmark harness: time an operation of biomech and, where the ``opensim`` package is
installed, the same operation in OpenSim in the same run; write a table of medians and ratios.

An :class:`Entry` names one operation: a zero-argument callable for our side, one for
OpenSim's (or None), how many units (frames, calls) one call of each covers, and the
targets. :func:`measure` times a callable (warm-up, then ``repeats`` samples with
``time.perf_counter``; a sample repeats the call until it lasts at least ``min_sample_s`` so
that microsecond operations are not timer noise). :func:`run_entry` times both sides and
evaluates the targets; :func:`write_results` writes ``RESULTS.md`` and ``results.json``.

Benchmark modules (``benchmarks/bench_*.py``) expose ``entries(quick=False) -> list[Entry]``;
``benchmarks/run.py`` discovers and runs them.
"""
from __future__ import annotations

import contextlib
import datetime as _dt
import gc
import json
import math
import os
import platform
import statistics
import subprocess
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Callable

BENCH_DIR = Path(__file__).resolve().parent
REPO = BENCH_DIR.parent
DATA = REPO / "data"

THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS",
              "VECLIB_MAXIMUM_THREADS", "NUMEXPR_NUM_THREADS")


# ------------------------------------------------------------------------------------------
# OpenSim, optional
# ------------------------------------------------------------------------------------------
_OPENSIM: Any = None
_OPENSIM_TRIED = False
_OPENSIM_DISABLED = False


def disable_opensim() -> None:
    """Run our side only, as if ``opensim`` were not installed (``run.py --no-opensim``)."""
    global _OPENSIM_DISABLED
    _OPENSIM_DISABLED = True


def opensim():
    """The ``opensim`` module with its logging silenced, or None when it is not importable."""
    global _OPENSIM, _OPENSIM_TRIED
    if _OPENSIM_DISABLED:
        return None
    if not _OPENSIM_TRIED:
        _OPENSIM_TRIED = True
        try:
            import opensim as osim
        except Exception:  # ImportError, or a broken binary install
            osim = None
        if osim is not None:
            osim.Logger.setLevelString("off")
            osim.Logger.removeFileSink()  # no opensim.log in the working directory
        _OPENSIM = osim
    return _OPENSIM


@contextlib.contextmanager
def quiet_stdio():
    """Send file descriptors 1 and 2 to /dev/null: OpenSim's tools print model summaries
    (``Model::printBasicInfo``) with std::cout, which its Logger level does not silence."""
    sys.stdout.flush()
    sys.stderr.flush()
    saved = [os.dup(1), os.dup(2)]
    null = os.open(os.devnull, os.O_WRONLY)
    try:
        os.dup2(null, 1)
        os.dup2(null, 2)
        yield
    finally:
        sys.stdout.flush()
        sys.stderr.flush()
        os.dup2(saved[0], 1)
        os.dup2(saved[1], 2)
        for fd in (*saved, null):
            os.close(fd)


# ------------------------------------------------------------------------------------------
# entries and timing
# ------------------------------------------------------------------------------------------
@dataclass
class Entry:
    """One benchmarked operation.

    ``ours`` / ``opensim``: zero-argument callables doing the whole operation once; one call
    covers ``ours_units`` / ``opensim_units`` units of ``unit`` ("frame" or "call"), and the
    table reports time per unit. ``target_ratio``: the least OpenSim/ours ratio of the medians
    per unit that passes; ``target_s``: the most time per unit ours may take. ``check``: run
    once, outside timing, when OpenSim is available; returns a short text that says the two
    sides computed the same thing (e.g. the largest difference). ``notes``: what exactly is
    timed on each side.
    """

    name: str
    ours: Callable[[], Any]
    opensim: Callable[[], Any] | None = None
    unit: str = "call"
    ours_units: int = 1
    opensim_units: int = 1
    target_ratio: float | None = None
    target_s: float | None = None
    check: Callable[[], str] | None = None
    notes: str = ""
    repeats: int | None = None
    opensim_repeats: int | None = None
    group: str = ""


@dataclass
class Timing:
    """Seconds per call: median, first and third quartile of ``samples``; ``number`` calls
    were averaged in each sample; ``warmup`` calls ran before."""

    median: float
    q1: float
    q3: float
    samples: list
    number: int
    warmup: int

    def per_unit(self, units: int) -> "Timing":
        return Timing(self.median / units, self.q1 / units, self.q3 / units,
                      [s / units for s in self.samples], self.number, self.warmup)


@dataclass
class Settings:
    """Repeats and minimum sample durations; ``quick`` shrinks them."""

    quick: bool = False
    repeats: int = 15
    warmup: int = 2
    min_sample_s: float = 0.05
    opensim_repeats: int = 7
    opensim_warmup: int = 1

    @classmethod
    def make(cls, quick: bool) -> "Settings":
        if quick:
            return cls(quick=True, repeats=5, warmup=1, min_sample_s=0.01, opensim_repeats=3, opensim_warmup=1)
        return cls()


def quartiles(samples: list[float]) -> tuple[float, float, float]:
    """(q1, median, q3) of at least one sample (inclusive method; q1 = q3 = median for one)."""
    if len(samples) == 1:
        return samples[0], samples[0], samples[0]
    q1, med, q3 = statistics.quantiles(samples, n=4, method="inclusive")
    return q1, statistics.median(samples), q3


def calibrate(fn: Callable[[], Any], *, warmup: int, min_sample_s: float) -> int:
    """Run ``warmup`` (at least one) calls of ``fn``; return how many back-to-back calls make a
    sample of at least ``min_sample_s``, judged by the last warm-up call."""
    last = 0.0
    for _ in range(max(warmup, 1)):
        tic = time.perf_counter()
        fn()
        last = time.perf_counter() - tic
    return max(1, math.ceil(min_sample_s / max(last, 1e-9)))


def sample(fn: Callable[[], Any], number: int) -> float:
    """Mean seconds per call of ``number`` back-to-back calls."""
    tic = time.perf_counter()
    for _ in range(number):
        fn()
    return (time.perf_counter() - tic) / number


def _timing(samples: list[float], number: int, warmup: int) -> Timing:
    q1, med, q3 = quartiles(samples)
    return Timing(med, q1, q3, samples, number, max(warmup, 1))


def measure(fn: Callable[[], Any], *, repeats: int, warmup: int, min_sample_s: float) -> Timing:
    """Time ``fn`` alone: warm-up and calibration (:func:`calibrate`), then ``repeats`` samples
    (:func:`sample`). Garbage is collected before the samples; the collector stays on."""
    if repeats < 1:
        raise ValueError("repeats must be at least 1")
    number = calibrate(fn, warmup=warmup, min_sample_s=min_sample_s)
    gc.collect()
    return _timing([sample(fn, number) for _ in range(repeats)], number, warmup)


def run_entry(entry: Entry, settings: Settings, log=print) -> dict:
    """Time both sides of ``entry`` and evaluate its targets. Returns a result record.

    The two sides' samples alternate (ours, OpenSim, ours, ...), so that a change in the
    machine's load during the run (it is shared) falls on both rather than on one."""
    r_ours = entry.repeats or settings.repeats
    n_ours = calibrate(entry.ours, warmup=settings.warmup, min_sample_s=settings.min_sample_s)
    theirs_fn = entry.opensim if opensim() is not None else None
    r_theirs, n_theirs, error = 0, 0, ""
    if theirs_fn is not None:
        r_theirs = entry.opensim_repeats or settings.opensim_repeats
        try:
            with quiet_stdio():
                n_theirs = calibrate(theirs_fn, warmup=settings.opensim_warmup, min_sample_s=settings.min_sample_s)
        except Exception as exc:  # report it in the table rather than lose the whole run
            error = f"OpenSim side failed: {type(exc).__name__}: {exc}"
            log(f"  {error}")
            theirs_fn = None
    gc.collect()
    s_ours, s_theirs = [], []
    for i in range(max(r_ours, r_theirs if theirs_fn else 0)):
        if i < r_ours:
            s_ours.append(sample(entry.ours, n_ours))
        if theirs_fn is not None and i < r_theirs:
            with quiet_stdio():
                s_theirs.append(sample(theirs_fn, n_theirs))
    ours = _timing(s_ours, n_ours, settings.warmup).per_unit(entry.ours_units)
    theirs = (_timing(s_theirs, n_theirs, settings.opensim_warmup).per_unit(entry.opensim_units)
              if s_theirs else None)
    agreement = ""
    if theirs is not None and entry.check is not None:
        try:
            with quiet_stdio():
                agreement = entry.check()
        except Exception as exc:
            error = f"agreement check failed: {type(exc).__name__}: {exc}"
            log(f"  {error}")
    ratio = theirs.median / ours.median if theirs is not None else None
    checks = []
    if entry.target_s is not None:
        checks.append(ours.median <= entry.target_s)
    if entry.target_ratio is not None:
        checks.append(None if ratio is None else ratio >= entry.target_ratio)
    if not checks:
        verdict = "—"
    elif any(c is False for c in checks):
        verdict = "FAIL"
    elif any(c is None for c in checks):
        verdict = "n/a" if all(c is None for c in checks) else "pass (ratio n/a)"
    else:
        verdict = "pass"
    return dict(name=entry.name, group=entry.group, unit=entry.unit,
                ours=_timing_dict(ours), opensim=_timing_dict(theirs) if theirs else None,
                ours_units=entry.ours_units, opensim_units=entry.opensim_units,
                ratio=ratio, target_ratio=entry.target_ratio, target_s=entry.target_s,
                verdict=verdict, agreement=agreement, error=error, notes=entry.notes)


def _timing_dict(t: Timing) -> dict:
    return dict(median_s=t.median, q1_s=t.q1, q3_s=t.q3, samples_s=t.samples, number=t.number, warmup=t.warmup)


# ------------------------------------------------------------------------------------------
# machine information
# ------------------------------------------------------------------------------------------
def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or platform.machine()


def _version(module: str) -> str:
    try:
        mod = __import__(module)
    except Exception:
        return "not installed"
    return str(getattr(mod, "__version__", "?"))


def _git_commit() -> str:
    try:
        out = subprocess.run(["git", "-C", str(REPO), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10)
        dirty = subprocess.run(["git", "-C", str(REPO), "status", "--porcelain", "--untracked-files=no"],
                               capture_output=True, text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return "unknown"
    if out.returncode != 0:
        return "unknown"
    return out.stdout.strip() + (" (with uncommitted changes)" if dirty.stdout.strip() else "")


def blas_info() -> list[dict]:
    """BLAS / OpenMP thread pools seen by threadpoolctl (empty when it is not installed)."""
    try:
        from threadpoolctl import threadpool_info
    except ImportError:
        return []
    return [{k: p.get(k) for k in ("user_api", "internal_api", "num_threads", "version", "architecture")}
            for p in threadpool_info()]


def machine_info(thread_pinning: str) -> dict:
    osim = opensim()
    mem = ""
    try:
        for line in Path("/proc/meminfo").read_text().splitlines():
            if line.startswith("MemTotal"):
                mem = f"{int(line.split()[1]) / 2**20:.1f} GiB"
    except OSError:
        pass
    return dict(
        date_utc=_dt.datetime.now(_dt.timezone.utc).strftime("%Y-%m-%d %H:%M UTC"),
        cpu=_cpu_model(), logical_cpus=os.cpu_count(), memory=mem,
        load_average=[round(x, 2) for x in os.getloadavg()] if hasattr(os, "getloadavg") else [],
        python=platform.python_version(), platform=platform.platform(),
        numpy=_version("numpy"), scipy=_version("scipy"), pinocchio=_version("pinocchio"),
        biomech=_version("biomech"),
        opensim=(osim.__version__ if osim is not None else
                 "disabled (--no-opensim)" if _OPENSIM_DISABLED else "not installed"),
        opensim_build=(osim.GetVersionAndDate() if osim is not None else ""),
        git_commit=_git_commit(),
        thread_env={k: os.environ.get(k, "") for k in THREAD_ENV},
        thread_pinning=thread_pinning, blas=blas_info(),
        openblas_coretype=os.environ.get("OPENBLAS_CORETYPE", ""),
    )


# ------------------------------------------------------------------------------------------
# output
# ------------------------------------------------------------------------------------------
def format_seconds(s: float | None) -> str:
    """0.0000123 -> '12.3 µs' (3 significant digits)."""
    if s is None or not math.isfinite(s):
        return "n/a"
    for scale, unit in ((1.0, "s"), (1e-3, "ms"), (1e-6, "µs"), (1e-9, "ns")):
        if s >= scale or unit == "ns":
            return f"{s / scale:.3g} {unit}"
    return f"{s:g} s"  # pragma: no cover


def _cell(t: dict | None, unit: str) -> str:
    if t is None:
        return "n/a"
    return (f"{format_seconds(t['median_s'])}/{unit} "
            f"({format_seconds(t['q1_s'])}–{format_seconds(t['q3_s'])})")


def _target(r: dict) -> str:
    parts = []
    if r["target_s"] is not None:
        parts.append(f"≤ {format_seconds(r['target_s'])}/{r['unit']}")
    if r["target_ratio"] is not None:
        parts.append(f"≥ {r['target_ratio']:g}×")
    return ", ".join(parts) or "—"


def _ratio(r: dict) -> str:
    if r["ratio"] is None:
        return "n/a"
    v = r["ratio"]
    return f"{v:.3g}×" if v < 1000 else f"{v:,.0f}×"


def _samples_text(t: dict, units: int, unit: str) -> str:
    calls = f"{t['number']} back-to-back call{'s' if t['number'] > 1 else ''}"
    per = f" of {units} {unit}s" if units > 1 else ""
    return f"{len(t['samples_s'])} samples of {calls}{per}, after {t['warmup']} warm-up call(s)"


def results_table(results: list[dict]) -> str:
    rows = ["| operation | ours: median (IQR) | OpenSim: median (IQR) | ratio OpenSim/ours | target | result |",
            "|---|---|---|---|---|---|"]
    for r in results:
        rows.append(f"| {r['name']} | {_cell(r['ours'], r['unit'])} | {_cell(r['opensim'], r['unit'])} | "
                    f"{_ratio(r)} | {_target(r)} | {r['verdict']} |")
    return "\n".join(rows)


def write_results(results: list[dict], info: dict, settings: Settings, md_path: Path, json_path: Path,
                  command: str) -> None:
    """Write the markdown table (with what each row times, the agreement checks and the
    machine) and the JSON record with every sample."""
    osim_note = ("OpenSim columns are n/a: the `opensim` package is not importable in this environment."
                 if info["opensim"] == "not installed" else
                 "OpenSim columns are n/a: OpenSim was switched off (`--no-opensim`)."
                 if info["opensim"].startswith("disabled") else
                 f"OpenSim {info['opensim']} ({info['opensim_build']}), Python bindings, in the same process "
                 "and run.")
    lines = [
        "# Benchmarks: biomech vs OpenSim",
        "",
        f"Written by `{command}` on {info['date_utc']} (commit {info['git_commit']}). "
        "Regenerate with `make bench` (the project venv with `pip install -e .[bench]`, i.e. with `opensim`).",
        "",
        "Medians per unit (frame or call) over the samples; IQR in brackets. Ratio = OpenSim's median / ours "
        "(higher is better for biomech). Both sides run single-threaded: OpenSim's model computations are "
        "single-threaded, and BLAS/OpenMP pools are pinned to 1 thread for ours "
        f"({info['thread_pinning']}). {osim_note}",
        "",
        results_table(results),
        "",
        "## What each row times",
        "",
    ]
    for r in results:
        lines.append(f"- **{r['name']}** ({r['group']}). {r['notes']}".rstrip())
        if r["agreement"]:
            lines.append(f"  Same result: {r['agreement']}.")
        if r["error"]:
            lines.append(f"  {r['error']}")
        for w in r.get("warnings", []):
            lines.append(f"  Warning during the run: {w}")
        o, t = r["ours"], r["opensim"]
        lines.append(f"  Samples: ours {_samples_text(o, r['ours_units'], r['unit'])}"
                     + (f"; OpenSim {_samples_text(t, r['opensim_units'], r['unit'])}." if t else "."))
    blas = "; ".join(f"{p['internal_api']} {p['version']} ({p['num_threads']} thread(s))" for p in info["blas"]) \
        or "threadpoolctl not installed, pinned through environment variables"
    lines += [
        "",
        "## Machine",
        "",
        f"- CPU: {info['cpu']}, {info['logical_cpus']} logical CPUs, {info['memory']}; load average (1, 5, 15 min) "
        f"at start {', '.join(map(str, info['load_average']))}, at end "
        f"{', '.join(map(str, info.get('load_average_end', [])))}"
        + (" (other processes were running: medians of separate runs can differ by tens of percent; the "
           "alternating samples keep the ratios steadier)" if max(info['load_average'][:1] or [0]) >= 0.5 else ""),
        f"- Python {info['python']} on {info['platform']}",
        f"- numpy {info['numpy']}, scipy {info['scipy']}, pinocchio {info['pinocchio']}, biomech {info['biomech']}, "
        f"opensim {info['opensim']}",
        f"- threads: {', '.join(f'{k}={v}' for k, v in info['thread_env'].items() if v)}; BLAS: {blas}",
        f"- settings: {'quick' if settings.quick else 'full'} run, the two sides' samples alternating; "
        f"ours {settings.repeats} samples "
        f"(≥ {format_seconds(settings.min_sample_s)} each) after {settings.warmup} warm-up call(s), OpenSim "
        f"{settings.opensim_repeats} samples after {settings.opensim_warmup} (unless a row says otherwise)",
        "",
    ]
    md_path.write_text("\n".join(lines))
    json_path.write_text(json.dumps(dict(command=command, machine=info, settings=settings.__dict__,
                                         results=results), indent=1, ensure_ascii=False) + "\n")


# ------------------------------------------------------------------------------------------
# helpers for benchmark modules
# ------------------------------------------------------------------------------------------
def require_file(path: Path) -> Path:
    if not path.is_file():
        raise FileNotFoundError(f"benchmark input {path} not found (data/ is part of the repository)")
    return path


def max_abs(a, b) -> float:
    import numpy as np
    return float(np.max(np.abs(np.asarray(a, dtype=float) - np.asarray(b, dtype=float))))
