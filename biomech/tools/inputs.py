"""Paths to objects: each function takes a path (str or os.PathLike) or the object itself and
returns the object, reading the file with :mod:`biomech.io`. The tools and the facade call
these; the solvers (inverse/, forward/) take the objects only."""
from __future__ import annotations

import os

import numpy as np

from biomech.io.external_loads import ExternalLoads, read_external_loads
from biomech.io.ik_setup import read_ik_setup
from biomech.io.storage import Table, read_storage
from biomech.io.trc import read_trc
from biomech.tools.load import read_actuators


def is_path(value) -> bool:
    return isinstance(value, (str, os.PathLike))


def table(value, window=None) -> Table:
    """A .mot/.sto path or a Table."""
    return read_storage(value, window=window) if is_path(value) else value


def external_loads(value, window=None) -> ExternalLoads | None:
    """An ExternalLoads .xml path (``window``: (lo, hi) s, only the rows the window needs),
    an ExternalLoads, or None."""
    return read_external_loads(value, window=window) if is_path(value) else value


def frame_window(tab: Table, t0, t1) -> tuple[float, float]:
    """The span the frames of ``tab`` within [t0, t1] cover: from the last sample at or before t0
    to t1 (the data's ends when None) — the window a reader of the trial's loads needs."""
    time = np.asarray(tab.time, float)
    lo = time[0] if t0 is None else time[max(int(np.searchsorted(time, float(t0) + 1e-9, side="right")) - 1, 0)]
    hi = time[-1] if t1 is None else min(float(t1), time[-1])
    return float(lo), float(max(hi, lo))


def actuators(value, model):
    """An OpenSim force-set .xml path, an ActuatorSet, or None."""
    return read_actuators(value, model) if is_path(value) else value


def markers(value):
    """A .trc path or a MarkerTable."""
    return read_trc(value) if is_path(value) else value


def ik_setup(value):
    """An OpenSim IK setup .xml path, an IKSetup / IKTaskSet / dict, or None."""
    return read_ik_setup(value) if is_path(value) else value
