"""Trials in, results out.

- :func:`analyze_trial`: one trial start to finish (inverse dynamics, muscle analysis, static
  optimization in the rigid, fully-activated and compliant formulations, events and cycles),
  every result in one folder with ``summary.json`` and ``report.html``; configured by a
  :class:`TrialConfig` (:func:`load_trial_config` reads a TOML file).
- :mod:`biomech.pipeline.markers`: trials from markers or C3D files (marker inverse kinematics,
  C3D conversion) and scaling to a static trial, run first by :func:`analyze_trial` and
  :func:`run_batch`.
- :func:`run_batch`: a session's trials (:func:`load_session` reads a manifest) in parallel on a
  local process pool or a Dask cluster; resumable, failures isolated.
- :mod:`biomech.pipeline.events`: foot strikes, toe offs and cycles from the ground reaction forces.

The OpenSim tools it runs (one function per tool, writing OpenSim's files) are in
:mod:`biomech.tools`; the command line (:mod:`biomech.cli`) is a thin layer over both.
"""
from __future__ import annotations

from biomech.pipeline.analyze import analyze_trial, up_to_date
from biomech.pipeline.batch import BatchResult, run_batch
from biomech.pipeline.config import FORMULATIONS, TrialConfig, fingerprint, load_trial_config, trial_config
from biomech.pipeline.events import contact_events, task_cycles
from biomech.pipeline.session import Session, load_session, make_session, session_from_dict

__all__ = ["analyze_trial", "up_to_date", "run_batch", "BatchResult", "TrialConfig", "trial_config",
           "load_trial_config", "fingerprint", "FORMULATIONS", "Session", "load_session", "make_session",
           "session_from_dict", "contact_events", "task_cycles"]
