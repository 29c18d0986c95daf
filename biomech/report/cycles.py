"""Time series normalized to a cycle (0-100 %), and means across cycles or trials."""
from __future__ import annotations

import warnings

import numpy as np

#: samples of a normalized cycle (0, 1, ..., 100 %)
N_CYCLE = 101


def normalize_to_cycle(time, values, start: float, end: float, n: int = N_CYCLE) -> np.ndarray:
    """``values`` (n_frames, ...) sampled at ``time`` (n_frames,) resampled linearly at ``n``
    points from ``start`` to ``end`` (0 to 100 % of the cycle). Points outside the sampled times
    are NaN (never extrapolated)."""
    t = np.asarray(time, dtype=float)
    v = np.asarray(values, dtype=float)
    grid = np.linspace(start, end, n)
    flat = v.reshape(v.shape[0], -1)
    out = np.full((n, flat.shape[1]), np.nan)
    inside = (grid >= t[0] - 1e-9) & (grid <= t[-1] + 1e-9)
    for j in range(flat.shape[1]):
        out[inside, j] = np.interp(grid[inside], t, flat[:, j])
    return out.reshape((n,) + v.shape[1:])


def cycle_curves(time, values, cycles, n: int = N_CYCLE) -> np.ndarray:
    """(n_cycles, n, ...) ``values`` normalized to each cycle (dicts or objects with ``start``
    and ``end``)."""
    out = []
    for c in cycles:
        start, end = (c["start"], c["end"]) if isinstance(c, dict) else (c.start, c.end)
        out.append(normalize_to_cycle(time, values, start, end, n))
    return np.stack(out) if out else np.empty((0, n) + np.shape(values)[1:])


def mean_and_spread(curves: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Mean and standard deviation over the first axis (cycles or trials), NaN-aware (a sample
    with no data stays NaN); the spread of a single curve is 0."""
    c = np.asarray(curves, dtype=float)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)  # all-NaN samples ("mean of empty slice")
        mean = np.nanmean(c, axis=0)
        sd = np.nanstd(c, axis=0) if c.shape[0] > 1 else np.where(np.isnan(mean), np.nan, 0.0)
    return mean, sd
