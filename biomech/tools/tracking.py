"""Tracking (CMC) and residual reduction (RRA) from files: OpenSim's setup, tasks, control
constraints and force-set files in; OpenSim-named results out (``<name>_controls.sto``,
``_states.sto``, ``_Actuation_force.sto``, ``_Kinematics_q.sto``, ``_pErr.sto``; RRA also
``_avgResiduals.txt`` and the adjusted model)."""
from __future__ import annotations

import os
from pathlib import Path

from biomech.errors import DataError
from biomech.model.actuators import ActuatorSet, model_actuators
from biomech.tools.load import read_actuators
from biomech.tracking.rra import RRAResult
from biomech.tracking.rra import rra as _rra
from biomech.tracking.cmc import TrackingResult
from biomech.tracking.cmc import track as _track
from biomech.tracking.kinematics import desired_kinematics
from biomech.io.cmc_setup import (read_control_constraints, read_control_steps, read_tracking_setup,
                                  read_tracking_tasks)
from biomech.io.external_loads import read_external_loads
from biomech.io.osim_adjust import write_adjusted_model
from biomech.io.storage import read_storage
from biomech.tools.load import load_model


def _is_path(x) -> bool:
    return isinstance(x, (str, os.PathLike))


def _table(x):
    return read_storage(x) if _is_path(x) else x


def _loads(x):
    return read_external_loads(x) if _is_path(x) else x


def _actuators(model, files) -> ActuatorSet | None:
    if files is None:
        return None
    if isinstance(files, ActuatorSet):
        return files
    files = [files] if _is_path(files) else list(files)
    acts = ActuatorSet(())
    for f in files:
        acts = acts + (f if isinstance(f, ActuatorSet) else read_actuators(f, model))
    return acts


def track(model, coordinates, external_loads=None, *, actuators=None, tasks=None, control_constraints=None,
          **options) -> TrackingResult:
    """:func:`biomech.tracking.cmc.track` with paths accepted: ``coordinates`` (.mot/.sto),
    ``external_loads`` (ExternalLoads .xml), ``actuators`` (force-set .xml, or several),
    ``tasks`` (CMC tasks .xml), ``control_constraints`` (ControlSet .xml)."""
    if _is_path(model):
        model = load_model(model)
    if _is_path(tasks):
        tasks = read_tracking_tasks(tasks)
    bounds = read_control_constraints(control_constraints) if _is_path(control_constraints) else control_constraints
    if _is_path(control_constraints):
        options.setdefault("steps", read_control_steps(control_constraints))
    return _track(model, _table(coordinates), _loads(external_loads), actuators=_actuators(model, actuators),
                  tasks=tasks, control_bounds=bounds, **options)


def rra(model, coordinates, external_loads=None, *, actuators, tasks=None, control_constraints=None,
        t0: float, t1: float, lowpass: float | None = 6.0, **options) -> RRAResult:
    """:func:`biomech.tracking.rra.rra` with paths accepted (as :func:`track`); ``lowpass``: the
    FIR cut-off (Hz) of the desired kinematics (the shipped setup's 6 Hz)."""
    if _is_path(model):
        model = load_model(model, muscles=False)
    if _is_path(tasks):
        tasks = read_tracking_tasks(tasks)
    bounds = read_control_constraints(control_constraints) if _is_path(control_constraints) else control_constraints
    if _is_path(control_constraints):
        options.setdefault("steps", read_control_steps(control_constraints))
    kin = desired_kinematics(model, _table(coordinates), lowpass)
    acts = _actuators(model, actuators)
    if acts is None:
        raise DataError("rra needs a force set of residual and joint actuators (actuators=)")
    return _rra(model, kin, _loads(external_loads), acts, t0=t0, t1=t1, tasks=tasks, control_bounds=bounds,
                **options)


def run_setup(setup, *, out_dir=None, t0: float | None = None, t1: float | None = None, **options):
    """Run a CMCTool or RRATool setup file; writes the results into its ``results_directory``
    (or ``out_dir``) under the tool's name. Returns ``(result, paths)``."""
    s = read_tracking_setup(setup)
    if s.model_file is None or s.desired_kinematics_file is None:
        raise DataError(f"{setup}: model_file and desired_kinematics_file are required")
    t0 = s.initial_time if t0 is None else t0
    t1 = s.final_time if t1 is None else t1
    out = Path(out_dir) if out_dir is not None else s.results_directory
    if s.tool == "RRATool":
        model = load_model(s.model_file, muscles=False)
        acts = _actuators(model, list(s.force_set_files))
        if not s.replace_force_set:
            acts = model_actuators(model) + acts
        res = rra(model, s.desired_kinematics_file, s.external_loads_file, actuators=acts, tasks=s.task_set_file,
                  control_constraints=s.constraints_file, t0=t0, t1=t1,
                  lowpass=s.lowpass if s.lowpass >= 0 else None,
                  adjust_body=s.adjusted_com_body if s.adjust_com else None, **options)
        paths = res.write(out, s.name)
        if res.adjustment is not None:
            target = s.output_model_file or (out / "adjusted_model.osim")
            adj = res.adjustment
            paths["model"] = write_adjusted_model(s.model_file, target, masses=adj.masses,
                                                  mass_centers={adj.body: adj.com_after})
        return res, paths
    model = load_model(s.model_file)
    acts = _actuators(model, list(s.force_set_files)) if s.force_set_files else None
    options.setdefault("interval", s.interval)
    res = track(model, s.desired_kinematics_file, s.external_loads_file, actuators=acts, tasks=s.task_set_file,
                control_constraints=s.constraints_file, t0=t0, t1=t1,
                lowpass=s.lowpass if s.lowpass >= 0 else None, **options)
    return res, res.write(out, s.name)


__all__ = ["track", "rra", "run_setup"]
