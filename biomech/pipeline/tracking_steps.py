"""The tracking steps of a trial (``steps = [..., "rra", "track"]``): residual reduction, then
computed muscle control, as OpenSim's pipeline runs them (track starts from RRA's adjusted
model and kinematics when both run).

Files written in the trial's folder, OpenSim's names (``<n>`` the trial name):

- rra: ``<n>_RRA_Kinematics_q.sto``, ``_Kinematics_u.sto``, ``_states.sto``,
  ``_Actuation_force.sto``, ``_controls.sto``, ``_pErr.sto``, ``_status.sto``,
  ``_avgResiduals.txt`` and the adjusted model ``<n>_RRA_adjusted.osim``;
- track: ``<n>_CMC_states.sto``, ``_controls.sto``, ``_Actuation_force.sto``,
  ``_Kinematics_q.sto``, ``_Kinematics_u.sto``, ``_pErr.sto``, ``_status.sto``.

Each step's failure is recorded in the summary (``errors["rra"]``, ``errors["track"]``), as
the other steps' are; track does not run when rra was asked for and failed (its inputs are
RRA's outputs).
"""
from __future__ import annotations

import time
import traceback
from pathlib import Path

import numpy as np

from biomech.io.osim_adjust import write_adjusted_model
from biomech.pipeline.config import TrialConfig
from biomech.tools.tracking import rra, track


def _interval_record(tr) -> dict:
    """The per-interval verdicts of a :class:`~biomech.tracking.cmc.TrackingResult`."""
    return {"status": "ok", "intervals": int(tr.interval_start.size), "flagged_intervals": int(tr.flagged.sum()),
            "flagged_times": [float(x) for x in tr.interval_start[tr.flagged][:200]],
            "max_violation": float(tr.violation.max()) if tr.violation.size else 0.0,
            "wall_time_s": float(tr.wall_time), "tendon": tr.tendon,
            "window": [float(tr.time[0]), float(tr.time[-1])]}


def _failure(summary: dict, step: str, exc: Exception) -> None:
    trace = "".join(traceback.format_exception(type(exc), exc, exc.__traceback__))
    summary["errors"][step] = {"type": type(exc).__name__, "message": str(exc), "traceback": trace}
    summary[step] = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}


def run_rra(config: TrialConfig, coordinates, loads_file, window, out: Path, summary: dict) -> dict | None:
    """Residual reduction over ``window`` (t0, t1) s of ``coordinates`` (a .mot/.sto path) with
    the trial's ``rra_*`` files, FIR low-pass at the trial's ``lowpass`` (RRATool's), the torso
    mass centre adjusted from the average residuals over the window; returns the written paths
    (None when it failed; the failure is in ``summary``)."""
    name = f"{config.name}_RRA"
    try:
        res = rra(config.model, coordinates, loads_file, actuators=config.rra_actuators, tasks=config.rra_tasks,
                  control_constraints=config.rra_constraints, t0=window[0], t1=window[1], lowpass=config.lowpass)
        paths = res.write(out, name)
        rec = _interval_record(res.tracking)
        rec["residuals_after"] = dict(res.residuals_after)
        if res.adjustment is not None:
            adj = res.adjustment
            paths["model"] = write_adjusted_model(config.model, out / f"{name}_adjusted.osim", masses=adj.masses,
                                                  mass_centers={adj.body: adj.com_after})
            rec["residuals_before"] = dict(adj.average_residuals)
            rec["adjustment"] = {"body": adj.body, "com_before_m": adj.com_before.tolist(),
                                 "com_after_m": adj.com_after.tolist(), "mass_change_kg": adj.mass_change}
    except Exception as exc:  # recorded: the trial's other results stand
        _failure(summary, "rra", exc)
        return None
    summary["files"]["rra"] = {k: Path(v).name for k, v in paths.items()}
    summary["rra"] = rec
    return paths


def run_track(config: TrialConfig, model, coordinates, loads_file, window, out: Path, summary: dict,
              rra_paths: dict | None = None) -> dict | None:
    """Computed muscle control over ``window`` with the trial's ``track_*`` files: from RRA's
    adjusted model and kinematics (``rra_paths``, not filtered again, as the shipped CMC setup;
    over the span of RRA's kinematics) when given, else from ``model`` and ``coordinates`` low-passed (FIR) at the trial's
    ``lowpass``. Returns the written paths (None when it failed, recorded in ``summary``)."""
    try:
        t0, t1 = window
        if rra_paths is not None:  # RRA's kinematics span its window (the tracked interval ends)
            model = rra_paths.get("model", config.model)
            coordinates, lowpass, start, t0, t1 = rra_paths["q"], None, "rra", None, None
        else:
            lowpass, start = config.lowpass, "coordinates"
        res = track(model, coordinates, loads_file, actuators=config.track_actuators, tasks=config.track_tasks,
                    control_constraints=config.track_constraints, t0=t0, t1=t1, lowpass=lowpass)
        paths = res.write(out, f"{config.name}_CMC")
    except Exception as exc:  # recorded: the trial's other results stand
        _failure(summary, "track", exc)
        return None
    summary["files"]["track"] = {k: Path(v).name for k, v in paths.items()}
    summary["track"] = dict(_interval_record(res), start=start,
                            position_error_rms=dict(zip(res.task_names,
                                                        np.sqrt(np.mean(res.position_error ** 2, axis=0)).tolist())))
    return paths


def run_tracking_steps(config: TrialConfig, model, coordinates, loads_file, window, out: Path, summary: dict,
                       progress=None) -> None:
    """The trial's rra and track steps (those of ``config.steps``), in OpenSim's order."""
    step = progress or (lambda name: None)
    timings = summary.setdefault("timings", {})
    rra_paths = None
    if "rra" in config.steps:
        step("residual reduction (rra)")
        tic = time.perf_counter()
        rra_paths = run_rra(config, coordinates, loads_file, window, out, summary)
        timings["rra_s"] = time.perf_counter() - tic
    if "track" in config.steps:
        if "rra" in config.steps and rra_paths is None:
            _failure(summary, "track", RuntimeError("not run: the rra step it starts from failed"))
            return
        step("tracking (track)")
        tic = time.perf_counter()
        run_track(config, model, coordinates, loads_file, window, out, summary, rra_paths)
        timings["track_s"] = time.perf_counter() - tic
