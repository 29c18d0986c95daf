"""One muscle of a model as an isolated MTU (the in-silico
dynamometer), driven by a prescribed MTU length and excitation read from .sto files.

    biomech mtu-simulate --model M.osim --muscle soleus_r --length L.sto --excitation U.sto \\
        [--tendon compliant|fully-activated|rigid|damped] [--curves FAMILY] --out DIR

writes ``DIR/<muscle>_mtu.sto`` with time and the columns of
:data:`biomech.muscle.simulate.MTU_OUTPUTS` (excitation, activation, tendon force [N],
normalized tendon force, fiber length [m], fiber velocity [m/s], pennation angle [rad], MTU
length [m] and velocity [m/s]). See :func:`run_mtu_simulation`.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np
from scipy.interpolate import CubicSpline

from biomech.errors import DataError
from biomech.io.storage import read_storage, write_storage
from biomech.muscle.simulate import MTU_OUTPUTS, PiecewiseLinear, simulate_mtu
from biomech.tools.load import load_model

__all__ = ["run_mtu_simulation"]


def _muscle_column(table, muscle: str, what: str) -> np.ndarray:
    """The column of ``muscle`` in a storage file: labelled with its name, or with a path
    ending in '/<name>' (OpenSim controls), or the file's only data column."""
    for label in table.labels:
        if label == muscle or label.endswith("/" + muscle):
            return table.column(label)
    if len(table.labels) == 1:
        return table.column(table.labels[0])
    raise DataError(f"{table.path}: no {what} column for muscle '{muscle}' (expected a column "
                    f"named '{muscle}' or ending in '/{muscle}', or a single data column; has: "
                    f"{', '.join(table.labels[:12])}{' ...' if len(table.labels) > 12 else ''})")


def run_mtu_simulation(model, muscle: str, length, excitation, out, *, tendon: str = "compliant",
                       curves: str = "native", t0: float | None = None, t1: float | None = None,
                       max_step: float | None = None, activation_dynamics: bool = True) -> Path:
    """Simulate ``muscle`` of ``model`` (a path or a loaded model) and write
    ``out/<muscle>_mtu.sto``; returns the path written.

    ``length``: a .sto/.mot whose column for the muscle (see above) is the MTU length [m],
    e.g. OpenSim MuscleAnalysis' ``..._Length.sto``; it is interpolated by a cubic spline,
    whose derivative is the MTU velocity, and its time stamps (within ``[t0, t1]`` and the
    excitation file's time range) are the output times. ``excitation``: a .sto with the
    muscle's excitation (e.g. an OpenSim controls file), interpolated linearly. ``curves``
    'native' follows the muscle's OpenSim class. ``max_step`` [s] defaults to the smallest
    excitation sample interval, so that no excitation sample is stepped over.
    """
    m = load_model(model) if isinstance(model, (str, Path)) else model
    p = m.muscles.params.select([m.muscles.index(muscle)])
    lt = read_storage(length)
    ut = read_storage(excitation)
    l_mt = _muscle_column(lt, muscle, "length")
    u = _muscle_column(ut, muscle, "excitation")
    if ut.n_rows < 2 or np.any(np.diff(ut.time) <= 0):
        raise DataError(f"{ut.path}: needs at least 2 rows with increasing time")
    if lt.n_rows < 4 or np.any(np.diff(lt.time) <= 0):
        raise DataError(f"{lt.path}: needs at least 4 rows with increasing time")
    lo = max(lt.time[0], ut.time[0], -np.inf if t0 is None else t0)
    hi = min(lt.time[-1], ut.time[-1], np.inf if t1 is None else t1)
    keep = (lt.time >= lo) & (lt.time <= hi)
    if keep.sum() < 2:
        raise DataError(f"{lt.path} and {ut.path}: fewer than 2 length samples in the common time "
                        f"range [{lo:g}, {hi:g}] s")
    spline = CubicSpline(lt.time, l_mt)
    dspline = spline.derivative()
    exc = PiecewiseLinear(ut.time, u)
    step = float(np.min(np.diff(ut.time))) if max_step is None else float(max_step)
    times = lt.time[keep]
    res = simulate_mtu(p, lambda t: spline(t), lambda t: exc(t), times, v_mt=lambda t: dspline(t),
                       tendon=tendon, curves=curves, activation_dynamics=activation_dynamics,
                       max_step=step)
    labels, data = res.muscle_columns(0)
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    path = out / f"{muscle}_mtu.sto"
    header = {"muscle": muscle, "model_class": str(p.osim_class[0]), "tendon": tendon,
              "curves": curves if curves != "native" else f"native ({p.family[0]})",
              "length_file": Path(length).name, "excitation_file": Path(excitation).name,
              "units": "s, m, m/s, N, rad"}
    assert labels == list(MTU_OUTPUTS)  # the documented column order
    write_storage(path, times, labels, data, name=f"{muscle}_mtu", header=header)
    return path


