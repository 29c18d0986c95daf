"""Coordinates from a motion file to q, v, a, as OpenSim's tools prepare them.

OpenSim's InverseDynamicsTool and AnalyzeTool (``OpenSim/Common/Signal.cpp``,
``Storage.cpp``, ``GCVSplineSet``): optionally pad each column by half its length with a
reflected, negated copy (value and slope kept) and low-pass it with a 3rd-order IIR
Butterworth run forward and backward; then fit a quintic interpolating spline (GCVSpline of
degree 5 with zero error variance: the natural quintic spline through the samples) and take
q, q' and q'' at the file's time stamps inside the window.

Other differentiators are available by name (``differentiator=``): ``"quintic"`` (OpenSim's,
default), ``"cubic"`` (natural cubic spline) and ``"gradient"`` (second-order finite
differences of the samples).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np
from scipy import signal
from scipy.interpolate import CubicSpline, make_interp_spline

from biomech.errors import DataError
from biomech.options import check_lowpass


@dataclass(frozen=True)
class CoordinateSeries:
    """Frames of a trial: ``time`` (n,) s; ``q``, ``v``, ``a`` (n, nq) in rad, rad/s, rad/s^2
    (m, m/s, m/s^2 for translations), in the model's coordinate order."""

    time: np.ndarray
    q: np.ndarray
    v: np.ndarray
    a: np.ndarray
    coord_names: tuple
    source: str = ""


def opensim_pad(y: np.ndarray, npad: int) -> np.ndarray:
    """OpenSim ``Signal::Pad``: prepend and append ``npad`` samples reflected about the end
    values (``2 y_end - y_mirror``). y (n, ...) -> (n + 2 npad, ...)."""
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if npad == 0:
        return y.copy()
    if npad > n - 1:
        raise DataError(f"cannot pad {n} samples by {npad}")
    head = 2.0 * y[0] - y[npad:0:-1]
    tail = 2.0 * y[-1] - y[n - 2:n - 2 - npad:-1]
    return np.concatenate([head, y, tail], axis=0)


def lowpass_iir(y: np.ndarray, dt: float, cutoff: float) -> np.ndarray:
    """OpenSim ``Signal::LowpassIIR``: 3rd-order Butterworth (bilinear transform with
    prewarping), run forward then backward; the first three samples of each pass are
    copied unfiltered, as OpenSim does. y (n, ...) along axis 0; dt s; cutoff Hz."""
    y = np.asarray(y, dtype=float)
    fs = 1.0 / dt
    if cutoff >= 0.5 * fs:
        warnings.warn(f"cut-off {cutoff} Hz is not below half the sampling rate {fs} Hz; using {0.49 * fs} Hz "
                      "as OpenSim does", stacklevel=2)
        cutoff = 0.49 * fs
    wa = np.tan(2.0 * np.pi * cutoff * dt / 2.0)
    wa2, wa3 = wa * wa, wa * wa * wa
    den = (wa + 1.0) * (wa2 + wa + 1.0)
    b = np.array([wa3, 3 * wa3, 3 * wa3, wa3]) / den
    a = np.array([1.0, (3 * wa3 + 2 * wa2 - 2 * wa - 3) / den, (3 * wa3 - 2 * wa2 - 2 * wa + 3) / den,
                  (wa - 1.0) * (wa2 - wa + 1.0) / den])

    def one_pass(x):
        out = np.empty_like(x)
        out[:3] = x[:3]
        if x.shape[0] <= 3:
            return out
        # initial filter state from the three copied samples (past outputs and inputs), per column
        flat_x = x.reshape(x.shape[0], -1)
        flat_o = out.reshape(x.shape[0], -1)
        zi = _initial_state(b, a, flat_x[2::-1], flat_o[2::-1])
        flat_o[3:], _ = signal.lfilter(b, a, flat_x[3:], axis=0, zi=zi)
        return out

    f = one_pass(y)
    return one_pass(f[::-1].copy())[::-1].copy()


def _initial_state(b: np.ndarray, a: np.ndarray, x_past: np.ndarray, y_past: np.ndarray) -> np.ndarray:
    """scipy.signal.lfiltic for many columns at once: the direct-form-II-transposed state from
    past inputs and outputs (most recent first), arrays (order, ncols) -> (order, ncols)."""
    n = a.size - 1
    zi = np.zeros((n, x_past.shape[1]))
    for m in range(n):
        zi[m] = b[m + 1:] @ x_past[: n - m] - a[m + 1:] @ y_past[: n - m]
    return zi


def natural_quintic(t: np.ndarray, y: np.ndarray):
    """The natural quintic spline interpolating y (n, ...) at t (n,): third and fourth
    derivatives zero at both ends (GCVSPL of half-order 3 with zero error variance)."""
    z = np.zeros(np.shape(y)[1:])
    bc = ([(3, z), (4, z)], [(3, z), (4, z)])
    return make_interp_spline(t, y, k=5, bc_type=bc, axis=0)


def differentiate(t: np.ndarray, y: np.ndarray, at: np.ndarray, differentiator: str = "quintic"):
    """Values, first and second time derivatives of samples y (n, ...) at times ``at``."""
    if differentiator == "quintic":
        if t.size < 6:
            raise DataError(f"a quintic spline needs at least 6 samples, got {t.size}")
        s = natural_quintic(t, y)
        return s(at), s(at, 1), s(at, 2)
    if differentiator == "cubic":
        s = CubicSpline(t, y, bc_type="natural", axis=0)
        return s(at), s(at, 1), s(at, 2)
    if differentiator == "gradient":
        d1 = np.gradient(y, t, axis=0, edge_order=2)
        d2 = np.gradient(d1, t, axis=0, edge_order=2)
        idx = np.searchsorted(t, at)
        idx = np.clip(idx, 0, t.size - 1)
        if not np.allclose(t[idx], at):
            raise DataError("the 'gradient' differentiator only evaluates at the samples' own time stamps")
        return y[idx], d1[idx], d2[idx]
    raise DataError(f"unknown differentiator {differentiator!r} (choose 'quintic', 'cubic' or 'gradient')")


def coordinate_label(label: str) -> str:
    """Coordinate name of a column label: ``knee_angle_r`` or ``/jointset/knee_r/knee_angle_r/value``."""
    if label.startswith("/"):
        parts = [p for p in label.split("/") if p]
        if parts and parts[-1] == "value" and len(parts) >= 2:
            return parts[-2]
        return parts[-1] if parts else label
    return label


def coordinate_values(model, table, missing: str = "error") -> np.ndarray:
    """(n_rows, nq) coordinate values in SI from a motion :class:`~biomech.io.storage.Table`.

    Rotational coordinates are converted from degrees when the file says ``inDegrees=yes``
    (OpenSim converts only coordinates whose motion type is rotational). ``missing``:
    'error' raises a DataError naming the missing coordinates; 'default' holds them at the
    model's default values and warns.
    """
    by_name = {}
    for i, lab in enumerate(table.labels):
        if lab.endswith("/speed"):
            continue
        by_name.setdefault(coordinate_label(lab), i)
    n = table.data.shape[0]
    absent = [name for name in model.coord_names if name not in by_name]
    # one gather of the file's columns in model order (a missing one takes column 0 for now)
    q = (table.data[:, [by_name.get(name, 0) for name in model.coord_names]] if table.data.shape[1]
         else np.empty((n, model.nq)))
    if table.in_degrees:
        rot = [c for c, m in enumerate(model.coord_motion) if m == "rotational" and model.coord_names[c] in by_name]
        q[:, rot] = np.deg2rad(q[:, rot])
    for name in absent:
        c = model.coord_index(name)
        q[:, c] = model.coord_default[c]
    dependents = {c.dependent: c for c in model.couplers}
    for name in [a for a in absent if a in dependents]:
        c = dependents[name]
        q[:, model.coord_index(name)] = c.scale_factor * c.function.value(q[:, model.coord_index(c.independent)])
        absent.remove(name)
    if absent:
        where = getattr(table, "path", None) or getattr(table, "name", "the coordinates file")
        msg = (f"{where}: coordinate(s) {', '.join(absent)} of model {model.name!r} are missing "
               f"(the file has: {', '.join(table.labels)})")
        if missing == "error":
            raise DataError(msg)
        warnings.warn(msg + "; they are held at their default values", stacklevel=2)
    if not np.all(np.isfinite(q)):
        bad = [model.coord_names[c] for c in np.flatnonzero(~np.isfinite(q).all(axis=0))]
        where = getattr(table, "path", None) or "the coordinates file"
        raise DataError(f"{where}: coordinate(s) {', '.join(bad)} contain NaN or infinite values")
    return q


#: Samples beyond each end of the time window that the differentiating spline is fitted to.
SPLINE_MARGIN = 64


def prepare_coordinates(model, table, t0: float | None = None, t1: float | None = None,
                        lowpass: float | None = None, differentiator: str = "quintic",
                        missing: str = "error", return_samples: bool = False):
    """q, v, a at the table's time stamps within [t0, t1], as OpenSim's tools compute them.

    ``lowpass`` is the cut-off in Hz (None: no filtering; 0, negative, NaN, inf or at or above
    the data's Nyquist frequency: DataError, :func:`biomech.options.check_lowpass`). A dependent coordinate
    of a CoordinateCouplerConstraint that the file lacks is computed from its independent one.
    Returns a :class:`CoordinateSeries`; with ``return_samples`` also the (padded, resampled,
    filtered) samples ``(t, q)`` (the differentiating spline is fitted to those within
    :data:`SPLINE_MARGIN` samples of the window).
    """
    where = getattr(table, "path", None) or getattr(table, "name", "coordinates")
    t = np.asarray(table.time, dtype=float)
    if t.size < 2 or np.any(np.diff(t) <= 0):
        raise DataError(f"{where}: time must increase strictly")
    q = coordinate_values(model, table, missing=missing)
    lo = t[0] if t0 is None else float(t0)
    hi = t[-1] if t1 is None else float(t1)
    tol = 1e-9 * max(1.0, abs(t[-1]))
    if lo > hi or lo < t[0] - tol or hi > t[-1] + tol:
        raise DataError(f"{where}: time window [{lo}, {hi}] s lies outside the data [{t[0]}, {t[-1]}] s")
    ts, qs = t, q
    lowpass = check_lowpass(lowpass, 1.0 / float(np.diff(t).min()), f"{where}: lowpass")
    if lowpass is not None:
        ts, qs = _pad_resample_filter(t, q, lowpass, where)
    # OpenSim's Storage::findIndex: the last sample at or before each end of the window
    lo, hi = max(lo, ts[0]), min(hi, ts[-1])
    first = max(int(np.searchsorted(ts, lo + tol, side="right")) - 1, 0)
    last = max(int(np.searchsorted(ts, hi + tol, side="right")) - 1, 0)
    at = ts[first:last + 1]
    if at.size == 0:
        raise DataError(f"{where}: no sample lies in the time window [{lo}, {hi}] s")
    # The splines are fitted to the samples within SPLINE_MARGIN of the window only: their end
    # conditions reach into the data by 0.43 (quintic) or 0.27 (cubic) per sample, so 64
    # samples away they change nothing at the window (< 1e-23 relative).
    lo_i, hi_i = 0, ts.size
    if differentiator in ("quintic", "cubic"):
        lo_i, hi_i = max(first - SPLINE_MARGIN, 0), min(last + 1 + SPLINE_MARGIN, ts.size)
    qv, vv, av = differentiate(ts[lo_i:hi_i], qs[lo_i:hi_i], at, differentiator)
    series = CoordinateSeries(at, qv, vv, av, model.coord_names, str(where))
    return (series, (ts, qs)) if return_samples else series



def _pad_resample_filter(t, q, cutoff, where):
    """OpenSim's ``Storage::pad(size/2)`` then ``Storage::lowpassIIR``: times and values are
    reflected about the ends; if the padded sampling is not uniform (by more than machine
    epsilon) it is resampled at the smallest step with the quintic spline, as OpenSim does;
    then the 3rd-order Butterworth runs forward and backward."""
    npad = t.size // 2
    tp = opensim_pad(t, npad)
    qp = opensim_pad(q, npad)
    steps = np.diff(tp)
    dtmin = float(steps.min())
    if dtmin <= np.finfo(float).eps:
        raise DataError(f"{where}: repeated time stamps; the coordinates cannot be resampled for filtering")
    avg = (tp[-1] - tp[0]) / (tp.size - 1)
    if avg - dtmin > np.finfo(float).eps:
        times = _accumulated_times(tp[0], tp[-1], dtmin)
        qp = natural_quintic(tp, qp)(times)
        tp = times
    return tp, lowpass_iir(qp, dtmin, cutoff)


def _accumulated_times(start: float, stop: float, step: float) -> np.ndarray:
    """``start, start + step, (start + step) + step, ...`` while ``<= stop``: the times
    GCVSplineSet::constructStorage produces by accumulating the step (a running sum, so the
    rounding of each addition carries on, exactly as a loop of ``x += step`` does; numpy's
    cumulative sum adds in that order)."""
    m = int((stop - start) / step) + 3
    while True:
        steps = np.full(m, step)
        steps[0] = start
        acc = np.cumsum(steps)
        if acc[-1] > stop:
            return acc[:int(np.searchsorted(acc, stop, side="right"))]
        m *= 2
