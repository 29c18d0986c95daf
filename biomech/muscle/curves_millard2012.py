"""Millard et al. (2013) curves: OpenSim's quintic Bezier muscle curves.

Source: OpenSim 4.x ``OpenSim/Common/SmoothSegmentedFunctionFactory.cpp``
(createFiberActiveForceLengthCurve, createFiberForceVelocityCurve,
createFiberForceVelocityInverseCurve, createFiberForceLengthCurve,
createTendonForceLengthCurve), ``OpenSim/Actuators/ActiveForceLengthCurve.cpp`` (curviness 1),
``FiberForceLengthCurve.cpp``, ``TendonForceLengthCurve.cpp`` and
``Millard2012EquilibriumMuscle.cpp`` (the inverse force-velocity curve the muscle uses has end
slopes of half the near-vmax slopes). Paper: Millard M, Uchida T, Seth A, Delp SL (2013)
J Biomech Eng 135(2):021005.

Parameters used: the ``afl_*``, ``fv_*``, ``fpe_*``, ``fse_*`` fields of
:class:`~biomech.spec.muscle_parameters.MuscleParameters` (OpenSim's effective values).
The curve builders (``*_curve(p)``) return :class:`SegmentedQuinticBezier` objects.
"""
from __future__ import annotations

import numpy as np

from biomech.errors import ModelError
from biomech.muscle.quintic_bezier import (SegmentedQuinticBezier, corner_control_points,
                                           scale_curviness)


def _f(p, name):
    return np.asarray(getattr(p, name), dtype=float)


def _chain(p, what, corners, a0, a1, b0, b1, slope0, slope1):
    Xs, Ys = [], []
    bad = np.zeros(np.shape(a0), dtype=bool)
    for args in corners:
        X, Y, ok = corner_control_points(*args)
        Xs.append(X)
        Ys.append(Y)
        bad |= ~ok
    if np.any(bad):
        names = np.asarray(getattr(p, "names", np.arange(len(bad))))[bad]
        raise ModelError(f"{what}: the curve properties of muscle(s) {list(names)} do not give "
                         "C-shaped Bezier corners (OpenSim rejects them too)")
    A = np.stack(Xs, axis=-2)
    B = np.stack(Ys, axis=-2)
    return SegmentedQuinticBezier(A, B, *np.broadcast_arrays(
        *(np.asarray(v, dtype=float) for v in (a0, a1, b0, b1, slope0, slope1))))


def active_force_length_curve(p) -> SegmentedQuinticBezier:
    """createFiberActiveForceLengthCurve(x0, x1, 1, x3, ylow, dydx, curviness = 1)."""
    x0 = _f(p, "afl_min_norm_active_fiber_length")
    x1 = _f(p, "afl_transition_norm_fiber_length")
    x3 = _f(p, "afl_max_norm_active_fiber_length")
    dydx = _f(p, "afl_shallow_ascending_slope")
    ylow = _f(p, "afl_minimum_value")
    x2 = np.ones_like(x0)
    c = scale_curviness(1.0) + 0 * x0
    zero = 0 * x0
    x_delta = 0.05 * x2
    xs = x2 - x_delta
    y0 = zero
    y1 = 1.0 - dydx * (xs - x1)
    dydx01 = 1.25 * (y1 - y0) / (x1 - x0)
    x01 = x0 + 0.5 * (x1 - x0)
    y01 = y0 + 0.5 * (y1 - y0)
    x1s = x1 + 0.5 * (xs - x1)
    y1s = y1 + 0.5 * (1.0 - y1)
    y2 = 1.0 + zero
    x23 = (x2 + x_delta) + 0.5 * (x3 - (x2 + x_delta))
    y23 = 0.5 + zero
    dydx23 = (0.0 - y2) / ((x3 - x_delta) - (x2 + x_delta))
    corners = [
        (x0, ylow, zero, x01, y01, dydx01, c),
        (x01, y01, dydx01, x1s, y1s, dydx, c),
        (x1s, y1s, dydx, x2, y2, zero, c),
        (x2, y2, zero, x23, y23, dydx23, c),
        (x23, y23, dydx23, x3, ylow, zero, c),
    ]
    return _chain(p, "ActiveForceLengthCurve", corners, x0, x3, ylow, ylow, zero, zero)


def _fv_corners(p, slope_c, slope_e):
    fmax = _f(p, "fv_max_eccentric_velocity_force_multiplier")
    near_c = _f(p, "fv_concentric_slope_near_vmax")
    iso = _f(p, "fv_isometric_slope")
    near_e = _f(p, "fv_eccentric_slope_near_vmax")
    cc = scale_curviness(_f(p, "fv_concentric_curviness"))
    ce = scale_curviness(_f(p, "fv_eccentric_curviness"))
    one = np.ones_like(fmax)
    xc, yc = -one, 0 * one
    xnc = -0.9 * one
    ync = yc + 0.5 * near_c * (xnc - xc) + 0.5 * slope_c * (xnc - xc)
    xiso, yiso = 0 * one, one
    xe, ye = one, fmax
    xne = 0.9 * one
    yne = ye + 0.5 * near_e * (xne - xe) + 0.5 * slope_e * (xne - xe)
    corners = [
        (xc, yc, slope_c, xnc, ync, near_c, cc),
        (xnc, ync, near_c, xiso, yiso, iso, cc),
        (xiso, yiso, iso, xne, yne, near_e, ce),
        (xne, yne, near_e, xe, ye, slope_e, ce),
    ]
    return corners, xc, xe, yc, ye


def force_velocity_curve(p) -> SegmentedQuinticBezier:
    """createFiberForceVelocityCurve with the muscle's (effective) slopes at vmax."""
    sc = _f(p, "fv_concentric_slope_at_vmax")
    se = _f(p, "fv_eccentric_slope_at_vmax")
    corners, xc, xe, yc, ye = _fv_corners(p, sc, se)
    return _chain(p, "ForceVelocityCurve", corners, xc, xe, yc, ye, sc, se)


def force_velocity_inverse_curve(p, concentric_slope_at_vmax=None,
                                 eccentric_slope_at_vmax=None) -> SegmentedQuinticBezier:
    """createFiberForceVelocityInverseCurve. By default the end slopes are half the near-vmax
    slopes, as in Millard2012EquilibriumMuscle's fvInvCurve; pass the slopes (of the
    force-velocity curve being inverted) to build an OpenSim ForceVelocityInverseCurve."""
    sc = (0.5 * _f(p, "fv_concentric_slope_near_vmax") if concentric_slope_at_vmax is None
          else np.asarray(concentric_slope_at_vmax, dtype=float))
    se = (0.5 * _f(p, "fv_eccentric_slope_near_vmax") if eccentric_slope_at_vmax is None
          else np.asarray(eccentric_slope_at_vmax, dtype=float))
    sc, se = np.broadcast_arrays(sc, se, _f(p, "fv_isometric_slope"))[:2]
    if np.any(sc <= 0) or np.any(se <= 0):
        raise ModelError("ForceVelocityInverseCurve: the slopes at vmax must be > 0")
    corners, xc, xe, yc, ye = _fv_corners(p, sc, se)
    fwd = _chain(p, "ForceVelocityInverseCurve", corners, xc, xe, yc, ye, sc, se)
    return fwd.swapped(1.0 / sc, 1.0 / se)


def fiber_force_length_curve(p) -> SegmentedQuinticBezier:
    """createFiberForceLengthCurve(eZero, eIso, kLow, kIso, curviness)."""
    e_zero = _f(p, "fpe_strain_at_zero_force")
    e_iso = _f(p, "fpe_strain_at_one_norm_force")
    k_low = _f(p, "fpe_stiffness_at_low_force")
    k_iso = _f(p, "fpe_stiffness_at_one_norm_force")
    c = scale_curviness(_f(p, "fpe_curviness"))
    x_zero = 1.0 + e_zero
    x_iso = 1.0 + e_iso
    zero = 0 * x_zero
    dx = np.minimum(0.1 / k_iso, 0.1 * (x_iso - x_zero))
    x_low = x_zero + dx
    x_foot = x_zero + 0.5 * (x_low - x_zero)
    y_low = k_low * (x_low - x_foot)
    corners = [
        (x_zero, zero, zero, x_low, y_low, k_low, c),
        (x_low, y_low, k_low, x_iso, 1.0 + zero, k_iso, c),
    ]
    return _chain(p, "FiberForceLengthCurve", corners, x_zero, x_iso, zero, 1.0 + zero, zero, k_iso)


def tendon_force_length_curve(p) -> SegmentedQuinticBezier:
    """createTendonForceLengthCurve(eIso, kIso, fToe, curviness)."""
    e_iso = _f(p, "fse_strain_at_one_norm_force")
    k_iso = _f(p, "fse_stiffness_at_one_norm_force")
    f_toe = _f(p, "fse_norm_force_at_toe_end")
    c = scale_curviness(_f(p, "fse_curviness"))
    one = np.ones_like(e_iso)
    zero = 0 * one
    x_iso = 1.0 + e_iso
    x_toe = (f_toe - 1.0) / k_iso + x_iso
    x_foot = 1.0 + (x_toe - 1.0) / 10.0
    y_mid = 0.5 * f_toe
    x_mid = (y_mid - 1.0) / k_iso + x_iso
    dydx_mid = y_mid / (x_mid - x_foot)
    x_ctrl = x_foot + 0.5 * (x_mid - x_foot)
    y_ctrl = dydx_mid * (x_ctrl - x_foot)
    corners = [
        (one, zero, zero, x_ctrl, y_ctrl, dydx_mid, c),
        (x_ctrl, y_ctrl, dydx_mid, x_toe, f_toe, k_iso, c),
    ]
    return _chain(p, "TendonForceLengthCurve", corners, one, x_toe, zero, f_toe, zero, k_iso)


# ------------------------------------------------------------------ the family interface
#: Fields a Millard curve is built from (the cache key of :func:`_built`).
_CURVE_FIELDS = (
    "afl_min_norm_active_fiber_length", "afl_transition_norm_fiber_length",
    "afl_max_norm_active_fiber_length", "afl_shallow_ascending_slope", "afl_minimum_value",
    "fv_concentric_slope_at_vmax", "fv_concentric_slope_near_vmax", "fv_isometric_slope",
    "fv_eccentric_slope_at_vmax", "fv_eccentric_slope_near_vmax",
    "fv_max_eccentric_velocity_force_multiplier", "fv_concentric_curviness",
    "fv_eccentric_curviness", "fpe_strain_at_zero_force", "fpe_strain_at_one_norm_force",
    "fpe_stiffness_at_low_force", "fpe_stiffness_at_one_norm_force", "fpe_curviness",
    "fse_strain_at_one_norm_force", "fse_stiffness_at_one_norm_force", "fse_norm_force_at_toe_end",
    "fse_curviness")
_CACHE_SIZE = 64
_cache: dict = {}


def _built(builder, p) -> SegmentedQuinticBezier:
    """``builder(p)``, remembered for the last few distinct parameter sets.

    Building a curve (control points of every corner) costs more than evaluating it, and the
    dynamics evaluate the same curves thousands of times. The key is the builder and the
    bytes of the curve properties, so a new MuscleParameters object with the same values
    (``p.select(...)``) reuses the curve; a changed value builds a new one.
    """
    try:
        key = (builder.__name__,) + tuple(np.ascontiguousarray(getattr(p, f), dtype=float).tobytes()
                                          for f in _CURVE_FIELDS)
    except (AttributeError, TypeError, ValueError):
        return builder(p)
    curve = _cache.get(key)
    if curve is None:
        curve = builder(p)
        if len(_cache) >= _CACHE_SIZE:
            _cache.pop(next(iter(_cache)))
        _cache[key] = curve
    return curve


def _tendon_inverse_curve(p) -> SegmentedQuinticBezier:
    curve = tendon_force_length_curve(p)
    return curve.swapped(0.0 * curve.slope0, 1.0 / curve.slope1)


def active_force_length(l, p):
    """ActiveForceLengthCurve value and derivative at normalized fiber length."""
    return _built(active_force_length_curve, p)(l)


def passive_force_length(l, p):
    """FiberForceLengthCurve value and derivative."""
    return _built(fiber_force_length_curve, p)(l)


def force_velocity(v, p, activation=1.0):
    """ForceVelocityCurve value and derivative (independent of activation)."""
    return _built(force_velocity_curve, p)(v)


def force_velocity_inverse(f, p, activation=1.0):
    """The muscle's fvInvCurve (end slopes 1/(0.5 near-vmax slope)): fiber velocity for a
    force-velocity multiplier. It is the exact inverse of :func:`force_velocity` when the slopes
    at vmax are half the near slopes, as OpenSim sets them for an undamped compliant muscle whose
    file leaves them at 0; otherwise (damped muscles, slope 0 at vmax) the concentric and
    eccentric shapes differ and OpenSim uses it only as the starting guess of the damped solve."""
    return _built(force_velocity_inverse_curve, p)(f)


def tendon_force_length(l, p):
    """TendonForceLengthCurve value and derivative (0 when slack)."""
    return _built(tendon_force_length_curve, p)(l)


def tendon_force_length_inverse(f, p):
    """Tendon length for a tendon force; slack length for f <= 0. The curve leaves the slack
    length with zero slope, so dl/df is infinite at f = 0."""
    inv = _built(_tendon_inverse_curve, p)
    f = np.asarray(f, dtype=float)
    l, dl = inv(np.maximum(f, 0.0))
    return l, np.where(f <= 0.0, np.inf, dl)
