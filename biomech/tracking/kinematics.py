"""Desired kinematics of a tracking run (CMC, RRA) as OpenSim's CMCTool and RRATool prepare them.

Both tools read the desired coordinates, pad them by 60 samples (``Storage::pad``: reflected
about the end values), optionally low-pass them with OpenSim's FIR filter (``Storage::lowpassFIR``:
order 50, a Hamming-windowed sinc normalized to unit DC gain, applied to the signal padded once
more by the order), fit quintic splines to the coordinates (``GCVSplineSet(5, q)``, interpolating),
take the speeds as the splines' derivative at the samples, fit quintic splines to those
(``GCVSplineSet(5, u)``) and take the desired accelerations as *their* derivative.

:class:`DesiredKinematics` evaluates q, u and udot (rad, rad/s, rad/s^2; m for translations) at
any time in the padded span.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from biomech.errors import DataError
from biomech.numerics.coordinates import coordinate_values, natural_quintic, opensim_pad

#: Samples CMCTool and RRATool pad the desired kinematics with before filtering.
TOOL_PAD = 60
#: Order of OpenSim's FIR low-pass (RRATool and CMCTool call ``lowpassFIR(50, cutoff)``).
FIR_ORDER = 50
#: Rows of the desired kinematics closer in time than this (s) to the previous one are dropped.
MIN_SPACING = 1e-6


def lowpass_fir(y: np.ndarray, dt: float, cutoff: float, order: int = FIR_ORDER) -> np.ndarray:
    """OpenSim ``Signal::LowpassFIR``: y (n, ...) sampled every dt s, cut-off in Hz.

    ``y_f[n] = sum_k c_k s[n - k] / sum_k c_k``, k = -order..order,
    ``c_k = sinc(k w dt) dt w / pi * hamming(k)``, ``w = 2 pi cutoff``, ``sinc(x) = sin x / x``,
    ``hamming(k) = 0.54 + 0.46 cos(pi k / order)``, s the signal padded by ``order``."""
    y = np.asarray(y, dtype=float)
    n = y.shape[0]
    if 2 * order > n:
        raise DataError(f"the FIR low-pass of order {order} needs at least {2 * order} samples, got {n}")
    w = 2.0 * np.pi * cutoff
    k = np.arange(-order, order + 1)
    x = k * w * dt
    sinc = np.where(k == 0, 1.0, np.sin(x) / np.where(k == 0, 1.0, x))
    coef = sinc * dt * w / np.pi * (0.54 + 0.46 * np.cos(np.pi * k / order))
    s = opensim_pad(y, order)
    out = np.zeros_like(y)
    for j, c in zip(k, coef):  # sigf[n] = sum_k coef_k s[M + n - k]
        out += c * s[order - j: order - j + n]
    return out / coef.sum()


@dataclass(frozen=True)
class DesiredKinematics:
    """Quintic splines of the desired coordinates (``q_spline``) and of their speeds
    (``u_spline``) over the padded samples ``time`` (n,); ``coord_names`` in model order."""

    time: np.ndarray
    samples: np.ndarray  # (n, nq) padded (and filtered) coordinate samples
    q_spline: object
    u_spline: object
    coord_names: tuple
    source: str = ""

    def q(self, t):
        """(..., nq) desired coordinates at t."""
        return self.q_spline(t)

    def u(self, t):
        """(..., nq) desired speeds at t (the derivative of the coordinates' spline)."""
        return self.u_spline(t)

    def udot(self, t):
        """(..., nq) desired accelerations at t (the derivative of the speeds' spline)."""
        return self.u_spline(t, 1)


def desired_kinematics(model, table, lowpass: float | None = None, pad: int = TOOL_PAD) -> DesiredKinematics:
    """The desired kinematics of a motion table (see the module docstring). ``lowpass``: FIR
    cut-off in Hz (None or negative: no filtering, CMC's default)."""
    where = getattr(table, "path", None) or getattr(table, "name", "desired kinematics")
    t = np.asarray(table.time, dtype=float)
    q = coordinate_values(model, table)
    # rows that repeat a time (a tool's output at integration steps does): the first is kept
    keep = np.concatenate([[True], np.diff(t) > MIN_SPACING])
    t, q = t[keep], q[keep]
    if t.size < 8 or np.any(np.diff(t) <= 0):
        raise DataError(f"{where}: time must increase over at least 8 rows")
    filtering = lowpass is not None and lowpass >= 0
    dt = np.diff(t)
    if filtering and np.ptp(dt) > 1e-9 * max(1.0, dt.mean()):
        # Storage::lowpassFIR resamples at the smallest step with a quintic spline first
        step = dt.min()
        t_new = t[0] + step * np.arange(int(np.floor((t[-1] - t[0]) / step + 1e-9)) + 1)
        q = natural_quintic(t, q)(t_new)
        t = t_new
    npad = min(pad, t.size - 1)
    ts = opensim_pad(t, npad)
    qs = opensim_pad(q, npad)
    if filtering:
        qs = lowpass_fir(qs, float(np.mean(np.diff(t))), float(lowpass))
    q_spline = natural_quintic(ts, qs)
    u_spline = natural_quintic(ts, q_spline(ts, 1))
    return DesiredKinematics(ts, qs, q_spline, u_spline, tuple(model.coord_names), str(where))
