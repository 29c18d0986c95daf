"""Batch processing of a session: every trial analysed by :func:`analyze_trial` in parallel, on
a local process pool (default) or on a Dask distributed cluster (``scheduler=ADDRESS``).

- **Resumable**: a trial whose folder holds a successful analysis with the same fingerprint
  (settings, input file contents, biomech version) is skipped.
- **Failures isolated**: a trial that raises gets ``<trial>/error.json`` (type, message,
  traceback) and a failed record; the others run on. A worker process that dies fails the
  trials it was running, not the batch.
- **Scaled once per subject**: trials that name a static trial (``static_markers``,
  ``scale_setup``, ``marker_set``) get a model scaled once per subject (trials with the same
  scaling inputs share it) in ``<out>/scaled_models/`` before any trial runs
  (:func:`biomech.pipeline.markers.scale_subject`); a scaling that fails fails its subject's
  trials, each with the error, and the other trials run.
- **Flat memory**: workers return a small record (the results stay on disk); the parent keeps
  only the records.
- Progress on stderr (:class:`~biomech.pipeline.progress.Progress`); at the end
  ``session_summary.json``, ``session_report.html`` and a summary table.

With Dask the workers must see the input files and the results folder at the same paths (one
machine, or a shared file system). The local pool starts its workers with ``spawn``: a script
that calls :func:`run_batch` needs the ``if __name__ == "__main__":`` guard.
"""
from __future__ import annotations

import concurrent.futures as cf
import contextlib
import json
import multiprocessing
import os
import signal
import time as _time
import traceback
import uuid
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

import biomech.validate as validate
from biomech.errors import EXIT_ERROR, EXIT_FLAGGED, EXIT_OK, BiomechError, DataError, Interrupted
from biomech.pipeline.analyze import ERROR_FILE, analyze_trial, up_to_date
from biomech.pipeline.json_files import write_json
from biomech.pipeline.config import TrialConfig, fingerprint
from biomech.pipeline.folder import folder_lock, make_folder
from biomech.pipeline.progress import Progress
from biomech.pipeline.markers import scale_fingerprint, scale_label, scale_subject, scaled_config
from biomech.pipeline.session import Session, load_session
from biomech.io.storage import read_storage
from biomech.io.trc import read_trc

SESSION_SCHEMA = "biomech.session-summary/1"
SESSION_FILE = "session_summary.json"
SESSION_REPORT = "session_report.html"
SCALED_DIR = "scaled_models"
_THREAD_ENV = ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS")
_COST = {"rigid": 1.0, "fully-activated": 30.0, "compliant": 25.0}  # per frame, relative (measured)


@dataclass
class BatchResult:
    """``records``: one dict per trial (name, status ok | partial | failed | skipped, folder,
    seconds, message, metrics), in manifest order; ``wall_s``: the session's wall time."""

    session: str
    out_dir: Path
    records: list
    wall_s: float
    backend: str
    workers: int | None = None
    files: dict = field(default_factory=dict)

    @property
    def failed(self) -> list[dict]:
        return [r for r in self.records if r["status"] == "failed"]

    @property
    def partial(self) -> list[dict]:
        return [r for r in self.records if r["status"] == "partial"]

    @property
    def flagged(self) -> list[dict]:
        """Trials that completed with flagged frames (infeasible or failed SO frames, IK
        frames not converged) or with a part that failed (status partial)."""
        return [r for r in self.records if r["status"] == "partial"
                or (r["status"] in ("ok", "skipped") and r.get("flagged_frames"))]

    def exit_status(self, strict: bool = False) -> int:
        """:data:`~biomech.errors.EXIT_ERROR` when a trial failed (or, with ``strict``, is
        flagged), :data:`~biomech.errors.EXIT_FLAGGED` when trials are flagged, else
        :data:`~biomech.errors.EXIT_OK`."""
        if self.failed:
            return EXIT_ERROR
        if self.flagged:
            return EXIT_ERROR if strict else EXIT_FLAGGED
        return EXIT_OK

    @property
    def exit_code(self) -> int:
        """:meth:`exit_status` without ``strict``: 0 ok, 3 flagged trials, 2 failed trials."""
        return self.exit_status()

    def table(self) -> str:
        return summary_table(self.records)


def record_from_summary(summary: dict, folder: Path, status: str | None = None, seconds: float | None = None) -> dict:
    """The short record of a trial the session keeps (from its summary)."""
    res = summary.get("inverse_dynamics", {}).get("residuals", {})
    so = {}
    for form, r in summary.get("static_optimization", {}).items():
        so[form] = ({"status": "ok", "infeasible_frames": r["infeasible_frames"], "failed_frames": r["failed_frames"],
                     "reserves_ok": r["reserves_ok"]} if r.get("status") == "ok" else
                    {"status": "failed", "error": r.get("error", "")})
    errors = [f"{k}: {v['type']}: {v['message']}" for k, v in summary.get("errors", {}).items()]
    flagged = sum(int(r.get("infeasible_frames") or 0) + int(r.get("failed_frames") or 0)
                  for r in summary.get("static_optimization", {}).values() if r.get("status") == "ok")
    flagged += int(summary.get("inverse_kinematics", {}).get("unconverged_frames") or 0)
    flagged += sum(int(summary.get(step, {}).get("flagged_intervals") or 0) for step in ("rra", "track"))
    return {"flagged_frames": flagged, "name": summary.get("name", folder.name), "status": status or summary.get("status", "unknown"),
            "folder": folder.name, "task": summary.get("task"), "subject": summary.get("subject", ""),
            "fingerprint": summary.get("fingerprint"), "frames": summary.get("frames"),
            "residual_force_pct_bw": res.get("force_peak_pct_bw"), "residual_moment_pct_bw_h": res.get("moment_peak_pct_bw_h"),
            "static_optimization": so, "seconds": seconds if seconds is not None else summary.get("timings", {}).get("total_s"),
            "message": "; ".join(errors)}


def run_trial_task(config: TrialConfig, folder: str, report: bool = True) -> dict:
    """Analyse one trial into ``folder``; never raises. On failure writes ``error.json`` and
    returns a failed record with the message. (Runs in the worker processes.)"""
    tic = _time.perf_counter()
    folder = Path(folder)
    try:
        summary = analyze_trial(config, folder, report=report)
        return record_from_summary(summary, folder, seconds=_time.perf_counter() - tic)
    except Exception as exc:  # isolate: any failure of this trial is its record, not the batch's
        folder.mkdir(parents=True, exist_ok=True)
        err = {"name": config.name, "status": "failed", "type": type(exc).__name__, "message": str(exc),
               "traceback": traceback.format_exc(), "fingerprint": _safe_fingerprint(config),
               "settings": config.settings()}
        write_json(folder / ERROR_FILE, err)
        return failed_record(config.name, folder, type(exc).__name__, str(exc), _time.perf_counter() - tic,
                             task=config.task, subject=config.subject)


def _safe_fingerprint(config) -> str | None:
    try:
        return fingerprint(config)
    except OSError:
        return None


def failed_record(name, folder: Path, error_type: str, message: str, seconds: float | None = None, task=None,
                  subject="") -> dict:
    return {"name": name, "status": "failed", "folder": Path(folder).name, "task": task, "subject": subject,
            "error_type": error_type, "message": f"{error_type}: {message}", "seconds": seconds, "frames": None,
            "static_optimization": {}}


def _cost(config: TrialConfig) -> float:
    """A rough relative cost of a trial (frames in the window x the formulations' per-frame
    cost, plus the report), to start the longest trials first."""
    try:
        if config.coordinates:
            t = read_storage(config.coordinates).time
        elif config.markers:
            t = read_trc(config.markers).time
        else:  # a C3D: not read here (that needs ezc3d and time); a typical trial
            return 40.0 + 100 * sum(_COST.get(f, 1.0) for f in config.tendon)
        frames = int(np.sum((t >= (config.t0 if config.t0 is not None else -np.inf)) &
                            (t <= (config.t1 if config.t1 is not None else np.inf))))
    except Exception:  # an unreadable file fails fast in its worker
        return 0.0
    return 40.0 + frames * sum(_COST.get(f, 1.0) for f in config.tendon)


@contextlib.contextmanager
def _single_threaded_blas():
    """Worker processes started inside this block use one BLAS/OpenMP thread each (the
    parallelism is across trials); the parent's environment is restored afterwards."""
    saved = {k: os.environ.get(k) for k in _THREAD_ENV}
    for k in _THREAD_ENV:
        os.environ.setdefault(k, "1")
    try:
        yield
    finally:
        for k, v in saved.items():
            if v is None:
                os.environ.pop(k, None)
            else:
                os.environ[k] = v


class _Backend:
    """submit / poll over a process pool, a Dask client or the current process."""

    def __init__(self, kind: str, workers: int, scheduler=None):
        self.kind = kind
        self.workers = workers
        self.client = None
        self._own_client = False
        self.pool = None
        if kind == "dask":
            try:
                from distributed import Client
            except ImportError:
                raise DataError("a Dask scheduler was given but dask.distributed is not installed "
                                "(pip install 'biomech[dask]')") from None
            if isinstance(scheduler, Client):
                self.client = scheduler
            else:
                self.client = Client(scheduler, set_as_default=False)
                self._own_client = True
            self.workers = len(self.client.scheduler_info().get("workers", {}))
        elif kind == "pool":
            self.pool = cf.ProcessPoolExecutor(max_workers=workers, mp_context=multiprocessing.get_context("spawn"),
                                               initializer=_worker_signals)

    def submit(self, config, folder, report):
        if self.kind == "dask":
            key = f"biomech-{config.name}-{uuid.uuid4().hex[:12]}"  # unique: a rerun is a new task
            return self.client.submit(run_trial_task, config, folder, report, key=key, pure=False, retries=0)
        if self.kind == "pool":
            return self.pool.submit(run_trial_task, config, folder, report)
        fut = cf.Future()
        fut.set_result(run_trial_task(config, folder, report))
        return fut

    def running_keys(self, futures: dict) -> set:
        """Names of the trials being computed now (best effort)."""
        if self.kind == "dask":
            try:
                keys = {k for ks in self.client.processing().values() for k in ks}
            except Exception:
                return set()
            return {name for name, f in futures.items() if f.key in keys}
        return {name for name, f in futures.items() if f.running()}

    def close(self, stop: bool = False):
        """Shut down; with ``stop`` (an interruption) the workers are terminated first (then
        killed if they do not exit within 5 s) so none is left running or writing."""
        if self.pool is not None:
            if stop:
                procs = list((getattr(self.pool, "_processes", None) or {}).values())
                self.pool.shutdown(wait=False, cancel_futures=True)
                _stop_processes(procs)
            self.pool.shutdown(wait=True, cancel_futures=True)
        if self.client is not None and self._own_client:
            self.client.close()


def _worker_signals() -> None:
    """In each worker: Ctrl-C (sent to the whole process group) is the parent's to handle; the
    parent stops the workers itself (SIGTERM), without a traceback from each."""
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)


def _stop_processes(procs, timeout: float = 5.0) -> None:
    for p in procs:
        with contextlib.suppress(Exception):
            p.terminate()
    deadline = _time.monotonic() + timeout
    for p in procs:
        with contextlib.suppress(Exception):
            p.join(max(deadline - _time.monotonic(), 0.0))
            if p.is_alive():
                p.kill()
                p.join(1.0)


@contextlib.contextmanager
def _interruptible():
    """SIGTERM (and SIGINT) raise :class:`~biomech.errors.Interrupted` in the main thread for
    the block, so the batch stops its workers and says so instead of dying with orphans. Off
    the main thread (signals cannot be caught there) nothing changes."""
    import threading

    if threading.current_thread() is not threading.main_thread():
        yield
        return

    hit = []

    def handler(signum, frame):
        if hit:  # a second signal while the workers are being stopped: let the stopping finish
            return
        hit.append(signum)
        raise Interrupted(signum, f"stopped by {signal.Signals(signum).name}")

    saved = {s: signal.signal(s, handler) for s in (signal.SIGTERM, signal.SIGINT)}
    try:
        yield
    finally:
        for s, h in saved.items():
            signal.signal(s, h)


def _invalid_entry(bad, out: Path) -> dict:
    """A failed record for a manifest entry that is not valid, with its ``error.json`` when
    its name can name a folder."""
    try:
        validate.safe_name(bad.name, "name", "trial")
    except DataError:
        return failed_record(bad.name, out, "DataError", bad.message)
    folder = out / bad.name
    with contextlib.suppress(BiomechError):
        make_folder(folder)
        write_json(folder / ERROR_FILE, {"name": bad.name, "status": "failed", "type": "DataError",
                                         "message": bad.message, "traceback": ""})
    return failed_record(bad.name, folder, "DataError", bad.message)


def _scale_subjects(trials, folder: Path, records: dict, prog) -> list:
    """The trials with their scaled models (one scaling per distinct set of scaling inputs,
    named after the subject); trials whose scaling fails get a failed record (and
    ``error.json``) instead and are left out."""

    done: dict = {}
    out = []
    for cfg in trials:
        if not cfg.scales_model:
            out.append(cfg)
            continue
        try:
            key = scale_fingerprint(cfg)
            if key not in done:
                label = scale_label(cfg)
                used = {r["label"] for r in done.values() if isinstance(r, dict)}
                if label in used:
                    label = f"{label}_{key[:8]}"
                try:
                    done[key] = scale_subject(cfg, folder, label)
                except Exception as exc:  # noqa: BLE001  recorded for every trial of the subject
                    done[key] = exc
            rec = done[key]
            if isinstance(rec, Exception):
                raise rec
            out.append(scaled_config(cfg, rec))
        except Exception as exc:
            trial_dir = folder.parent / cfg.name
            trial_dir.mkdir(parents=True, exist_ok=True)
            message = f"scaling the model of subject {scale_label(cfg)!r} failed: {type(exc).__name__}: {exc}"
            write_json(trial_dir / ERROR_FILE, {"name": cfg.name, "status": "failed", "type": type(exc).__name__,
                                               "message": message, "traceback": "".join(
                                                   traceback.format_exception(type(exc), exc, exc.__traceback__)),
                                               "settings": cfg.settings()})
            records[cfg.name] = failed_record(cfg.name, trial_dir, type(exc).__name__, message,
                                              task=cfg.task, subject=cfg.subject)
            prog.update(cfg.name, "failed", message)
    return out


def _result(fut, name, folder, config) -> dict:
    try:
        return fut.result()
    except BaseException as exc:  # the worker died (BrokenProcessPool, a Dask KilledWorker, ...)
        return failed_record(name, folder, type(exc).__name__, f"the worker running this trial failed: {exc}",
                             task=config.task, subject=config.subject)


class _SectionJobs:
    """The session report's task sections (:func:`biomech.report.session.task_section`) submitted
    to the local pool as soon as every trial of their task has its record, so the figures render
    while other trials run instead of after the last one (``backend`` None: none submitted, the
    report renders them itself). A section that fails here is rendered by the report again."""

    def __init__(self, backend, trials, records: dict, out: Path):
        self.backend, self.records, self.out = backend, records, out
        self.trials = list(trials)
        self.pending: dict = {}
        for cfg in self.trials:
            self.pending[cfg.task] = self.pending.get(cfg.task, 0) + (cfg.name not in records)
        self.jobs: dict = {}
        for task, n in self.pending.items():
            if n == 0:
                self._submit(task)

    def trial_done(self, task: str) -> None:
        self.pending[task] -= 1
        if self.pending[task] == 0:
            self._submit(task)

    def _submit(self, task: str) -> None:
        if self.backend is None:
            return
        from biomech.report.session import task_section  # the report layer, only when reports are written

        folders = [str(self.out / c.name) for c in self.trials if c.task == task
                   and self.records.get(c.name, {}).get("status") in ("ok", "partial", "skipped")]
        self.jobs[task] = self.backend.pool.submit(task_section, task, folders)

    def results(self) -> dict:
        out = {}
        for task, fut in self.jobs.items():
            try:
                out[task] = fut.result()
            except Exception:  # noqa: BLE001 - the session report renders this section itself
                pass
        return out


def run_batch(session, out_dir=None, *, workers: int | None = None, scheduler=None, force: bool = False,
              report: bool = True, progress: bool | object = True, poll_s: float = 0.2) -> BatchResult:
    """Analyse every trial of ``session`` (a :class:`~biomech.pipeline.session.Session` or a
    manifest path) into ``out_dir/<trial>/`` and write ``out_dir/session_summary.json`` (and
    ``session_report.html`` with ``report``).

    ``workers``: processes of the local pool (default: CPU count; 0 runs in this process);
    ``scheduler``: a Dask scheduler address (or a ``distributed.Client``) to run on instead;
    ``force``: rerun trials that are up to date; ``progress``: True (stderr), False, or a
    stream."""

    tic0 = _time.perf_counter()
    if not isinstance(session, Session):
        session = load_session(session)
    out = Path(out_dir) if out_dir is not None else Path(session.results or Path("results") / session.name)
    with folder_lock(out), _interruptible():
        return _run_locked(session, out, tic0, workers=workers, scheduler=scheduler, force=force, report=report,
                           progress=progress, poll_s=poll_s)


def _run_locked(session, out: Path, tic0: float, *, workers, scheduler, force, report, progress,
                poll_s) -> BatchResult:  # the body of run_batch, over ~100 lines: one flow, kept together
    names = session.names
    stream = progress if progress not in (True, False, None) else None
    prog = Progress(names, stream=stream, enabled=bool(progress))
    records: dict = {}
    for bad in session.invalid:
        records[bad.name] = _invalid_entry(bad, out)
        prog.update(bad.name, "failed", bad.message)
    trials = _scale_subjects(session.trials, out / SCALED_DIR, records, prog)
    todo = []
    for cfg in trials:
        saved = None if force else up_to_date(cfg, out / cfg.name, report=report)
        if saved is not None:
            records[cfg.name] = record_from_summary(saved, out / cfg.name, status="skipped")
            prog.update(cfg.name, "skipped", "inputs and settings unchanged")
        else:
            todo.append(cfg)
    todo.sort(key=_cost, reverse=True)  # longest first: the pool stays busy to the end
    if scheduler is not None:
        kind = "dask"
    elif workers == 0:
        kind = "serial"
    else:
        kind = "pool"
        workers = max(1, min(workers or os.cpu_count() or 1, len(todo) or 1))
    backend = None
    sections: dict = {}
    if todo:
        with _single_threaded_blas():
            backend = _Backend(kind, workers or 1, scheduler)
            stopped = False
            try:
                futures = {}
                configs = {c.name: c for c in todo}
                # the session report's task sections render in the pool as soon as their trials are done
                section_jobs = _SectionJobs(backend if report and kind == "pool" else None, trials, records, out)
                for cfg in todo:
                    futures[cfg.name] = backend.submit(cfg, str(out / cfg.name), report)
                    if kind == "serial":
                        rec = futures.pop(cfg.name).result()
                        records[cfg.name] = rec
                        prog.update(cfg.name, rec["status"], _detail(rec))
                while futures:
                    for name in backend.running_keys(futures):
                        prog.update(name, "running")
                    finished = [n for n, f in futures.items() if f.done()]
                    for name in finished:
                        rec = _result(futures.pop(name), name, out / name, configs[name])
                        records[name] = rec
                        prog.update(name, rec["status"], _detail(rec))
                        section_jobs.trial_done(configs[name].task)
                    if futures and not finished:
                        if kind == "pool":  # wake up as soon as a trial ends (no polling latency)
                            cf.wait(list(futures.values()), timeout=poll_s, return_when=cf.FIRST_COMPLETED)
                        else:
                            _time.sleep(poll_s)
                sections = section_jobs.results()
            except BaseException as exc:
                stopped = True
                if isinstance(exc, KeyboardInterrupt) and not isinstance(exc, Interrupted):
                    exc = Interrupted(signal.SIGINT, "stopped by SIGINT")
                prog.close()
                done = sum(1 for n in names if n in records and records[n]["status"] in ("ok", "partial", "skipped"))
                if isinstance(exc, Interrupted):
                    raise Interrupted(exc.signal, f"{exc}: {done} of {len(names)} trials finished and kept in {out}; "
                                                  "the others were stopped. Rerun the same command to finish them "
                                                  "(finished trials are skipped)") from None
                raise
            finally:
                backend.close(stop=stopped)
    prog.close()
    ordered = [records[n] for n in names]
    wall = _time.perf_counter() - tic0
    result = BatchResult(session.name, out, ordered, wall, kind, backend.workers if backend else workers)
    session_summary = {"schema": SESSION_SCHEMA, "name": session.name, "manifest": session.path,
                       "results": str(out), "backend": kind, "workers": result.workers,
                       "scheduler": scheduler if isinstance(scheduler, str) else None,
                       "wall_s": wall, "counts": {s: sum(r["status"] == s for r in ordered)
                                                  for s in ("ok", "partial", "failed", "skipped")},
                       "trials": ordered}
    write_json(out / SESSION_FILE, session_summary)
    result.files["summary"] = out / SESSION_FILE
    if report:
        from biomech.report import session_report  # deferred: report/ loads matplotlib (1.5-1.9 s measured)
        try:
            result.files["report"] = session_report(out, out / SESSION_REPORT, sections=sections)
        except Exception as exc:  # the trials' results stand; say why the report is missing
            result.files["report_error"] = f"{type(exc).__name__}: {exc}"
            session_summary["report_error"] = {"type": type(exc).__name__, "message": str(exc),
                                               "traceback": traceback.format_exc()}
            write_json(out / SESSION_FILE, session_summary)
    return result


def _detail(rec: dict) -> str:
    if rec["status"] in ("failed", "partial"):
        return rec.get("message", "")
    s = f"{rec['seconds']:.1f} s" if rec.get("seconds") is not None else ""
    return s


def summary_table(records: list[dict]) -> str:
    """A plain-text table of the session: one row per trial."""
    head = ["trial", "task", "status", "frames", "resid F %BW", "infeasible", "reserves", "time s", "message"]
    rows = []
    for r in records:
        so = r.get("static_optimization", {})
        ok = [v for v in so.values() if v.get("status") == "ok"]
        infeasible = "/".join(str(v["infeasible_frames"]) for v in ok) if ok else "-"
        reserves = ("ok" if all(v["reserves_ok"] for v in ok) else "above") if ok else "-"
        rf = r.get("residual_force_pct_bw")
        rows.append([r["name"], r.get("task") or "-", r["status"], str(r.get("frames") or "-"),
                     f"{rf:.1f}" if rf is not None else "-", infeasible, reserves,
                     f"{r['seconds']:.1f}" if r.get("seconds") is not None else "-", (r.get("message") or "")[:120]])
    widths = [max(len(h), *(len(row[i]) for row in rows)) for i, h in enumerate(head)]
    line = lambda cells: "  ".join(c.ljust(w) for c, w in zip(cells, widths)).rstrip()  # noqa: E731
    return "\n".join([line(head), line(["-" * w for w in widths])] + [line(r) for r in rows])


def read_session_summary(out_dir) -> dict:
    return json.loads((Path(out_dir) / SESSION_FILE).read_text())
