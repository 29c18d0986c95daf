"""Fiber geometry of a musculotendon unit with constant fiber width (constant thickness).

l_MT = l_T + l_M cos(alpha), with l_M sin(alpha) = w = l_opt sin(alpha_opt) constant.
OpenSim's MuscleFixedWidthPennationModel (Thelen2003, Millard2012) also clamps the pennation
at ``maximum_pennation_angle`` and the fiber at a minimum length; DeGrooteFregly2016 uses the
same relation without clamps. Here the clamps apply where ``maximum_pennation_angle`` is finite
(NaN: no clamp).

Lengths in m, angles in rad; arrays of shape (..., nm).
"""
from __future__ import annotations

import numpy as np

from biomech.spec.muscle_parameters import SIGNIFICANT_REAL

_EPS = float(np.finfo(float).eps)


def pennation_minimum_fiber_length(p) -> np.ndarray:
    """Minimum fiber length of the fixed-width pennation model [m], shape (nm,).

    w / sin(max pennation) for a pennated muscle, 0 for a straight one (OpenSim's formula;
    1% of l_opt if the maximum pennation angle is 0). 0 where there is no clamp (NaN maximum).
    """
    w = p.fiber_width
    mx = np.asarray(p.maximum_pennation_angle, dtype=float)
    with np.errstate(invalid="ignore", divide="ignore"):
        lmin = np.where(mx > SIGNIFICANT_REAL, np.sqrt(w * w + (w * np.cos(mx) / np.sin(mx)) ** 2),
                        0.01 * np.asarray(p.optimal_fiber_length, float))
    return np.where(np.isfinite(mx), lmin, 0.0)


def minimum_fiber_length(p) -> np.ndarray:
    """The fiber-length clamp the muscle's OpenSim class uses [m], shape (nm,).

    Millard2012: max(SignificantReal, min_norm_active_fiber_length l_opt, pennation minimum);
    every other family: the pennation minimum (0 for DeGroote, which has no clamp).
    """
    lmin = pennation_minimum_fiber_length(p)
    millard = np.asarray(p.family) == "millard2012"
    if np.any(millard):
        act = np.asarray(p.afl_min_norm_active_fiber_length, float) * np.asarray(p.optimal_fiber_length, float)
        lmin = np.where(millard, np.maximum(SIGNIFICANT_REAL, np.maximum(np.nan_to_num(act), lmin)), lmin)
    return lmin


def pennation_angle(p, fiber_length) -> np.ndarray:
    """alpha = asin(w / l_M), at most ``maximum_pennation_angle`` (OpenSim calcPennationAngle:
    the maximum for l_M at or below the pennation minimum; 0 for alpha_opt <= eps)."""
    l = np.asarray(fiber_length, dtype=float)
    w = p.fiber_width
    mx = np.asarray(p.maximum_pennation_angle, dtype=float)
    lmin = pennation_minimum_fiber_length(p)
    with np.errstate(invalid="ignore", divide="ignore"):
        s = w / l
        free = np.arcsin(np.clip(s, -1.0, 1.0))
    clamped = np.where((l > lmin) & (s < np.sin(mx)), free, mx)
    alpha = np.where(np.isfinite(mx), clamped, free)
    return np.where(np.asarray(p.pennation_at_optimal) > _EPS, alpha, 0.0)


def fiber_length_from_along_tendon(p, fiber_length_along_tendon, clamp: bool = True):
    """Fiber length [m] from its projection on the tendon line, and whether it was clamped.

    OpenSim calcFiberLength: sqrt(w^2 + l_AT^2) when l_AT is at least the pennation model's
    minimum along-tendon length, else the minimum fiber length; then, with ``clamp``, at least
    :func:`minimum_fiber_length` (OpenSim clampFiberLength).
    """
    lat = np.asarray(fiber_length_along_tendon, dtype=float)
    w = p.fiber_width
    mx = np.asarray(p.maximum_pennation_angle, dtype=float)
    lmin_pen = pennation_minimum_fiber_length(p)
    with np.errstate(invalid="ignore"):
        lmin_at = np.where(np.isfinite(mx), lmin_pen * np.cos(mx), -np.inf)
    l = np.where(lat >= lmin_at, np.sqrt(w * w + lat * lat), lmin_pen)
    if not clamp:
        return l, np.zeros(np.shape(l), dtype=bool)
    lmin = minimum_fiber_length(p)
    clamped = l <= lmin
    return np.maximum(l, lmin), clamped
