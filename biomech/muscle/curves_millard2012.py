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


# ------------------------------------------------------------------ compiled kernels
#: knots per Bezier segment and muscle of the tabulated kernels (interpolation error tested)
SEGMENT_KNOTS = 513


def _power_basis(P):
    """Coefficients c (..., 6) of a quintic Bezier with control points P (..., 6) in the power
    basis, B(u) = sum_k c_k u^k (build-time evaluation by Horner's rule)."""
    from math import comb

    M = np.array([[comb(5, j) * comb(5 - j, k - j) * (-1) ** (k - j) if k >= j else 0.0 for j in range(6)]
                  for k in range(6)])
    return P @ M.T


def _horner(c, u):
    """Value and d/du of the power-basis polynomial c (nm, 6) at u (k, nm)."""
    val = np.broadcast_to(c[:, 5], u.shape).copy()
    der = np.zeros_like(u)
    for k in range(4, -1, -1):
        der = der * u + val
        val = val * u + c[:, k]
    return val, der


def _segment_abscissae(As, x):
    """u in [0, 1] with X(u) = x for one Bezier segment of every muscle: As (nm, 6) control
    abscissae, x (k, nm) inside the segment. Starting values from 257 samples of X(u)
    (monotone), then Newton steps on the quintic to convergence (build time only)."""
    cx = _power_basis(As)
    us = np.linspace(0.0, 1.0, 257)
    X, _ = _horner(cx, np.broadcast_to(us[:, None], (257, As.shape[0])))
    u = np.column_stack([np.interp(x[:, m], X[:, m], us) for m in range(As.shape[0])])
    tol = 4 * np.finfo(float).eps * np.max(np.abs(As), axis=-1)
    for _ in range(60):  # (linear convergence where X(u) starts as u^3: the tendon's first segment)
        val, dval = _horner(cx, u)
        r = val - x
        if np.all(np.abs(r) <= tol):
            break
        with np.errstate(divide="ignore", invalid="ignore"):
            step = np.where(dval > 0, r / dval, 0.0)
        u = np.clip(u - step, 0.0, 1.0)
    return u


class CurveTable:
    """A Millard curve of every muscle as cubic splines on a uniform grid per Bezier segment: the
    compiled kernel the fast paths evaluate instead of solving the Bezier parameter at each call.

    ``CurveTable(curve)`` tabulates a :class:`SegmentedQuinticBezier` (nm muscles) with
    :data:`SEGMENT_KNOTS` points on each segment (values of the exact curve, interpolated by
    scipy's not-a-knot cubic spline, fourth order), with the curve's own linear extension
    outside its domain. ``table(x)`` -> (value, d/dx) for x of shape (..., nm), a few dozen numpy
    calls whatever the curve. ``root_first=True`` tabulates the first segment in s =
    (x - a0)^(1/3) (the inverse tendon curve: the tendon curve leaves the slack length as the
    cube of the strain, its first three ordinate control points being equal, so the inverse is
    smooth in the cube root of the force, its slope infinite at zero force)."""

    def __init__(self, curve: SegmentedQuinticBezier, root_first: bool = False, knots: int = SEGMENT_KNOTS):
        from scipy.interpolate import CubicSpline  # build time only

        nm, nseg, _ = curve.A.shape
        self.n, self.nseg, self.root_first = knots, nseg, root_first
        self.a0, self.a1 = np.asarray(curve.a0, float), np.asarray(curve.a1, float)
        self.b0, self.b1 = np.asarray(curve.b0, float), np.asarray(curve.b1, float)
        self.slope0, self.slope1 = np.asarray(curve.slope0, float), np.asarray(curve.slope1, float)
        lo, hi = curve.A[:, :, 0], curve.A[:, :, 5]              # (nm, nseg)
        self.joints = [np.ascontiguousarray(lo[:, j]) for j in range(1, nseg)]
        t = np.arange(knots, dtype=float)
        frac = t / (knots - 1)
        self.seg_lo = np.ascontiguousarray(lo).ravel()
        inv_h = np.empty((nm, nseg))
        coef = np.empty((4, nm, nseg, knots - 1))
        for j in range(nseg):
            span = hi[:, j] - lo[:, j]
            root = root_first and j == 0
            x = lo[:, j] + (frac[:, None] ** 3 if root else frac[:, None]) * span
            u = _segment_abscissae(curve.A[:, j], x)
            y, _ = _horner(_power_basis(curve.B[:, j]), u)
            inv_h[:, j] = (knots - 1) / (np.cbrt(span) if root else span)
            coef[:, :, j] = np.moveaxis(CubicSpline(t, y, axis=0).c, 2, 1)
        self.inv_h = inv_h.ravel()
        self.coef = [np.ascontiguousarray(coef[k]).ravel() for k in range(4)]
        self.base = np.arange(nm) * nseg

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        seg = np.zeros(x.shape, dtype=np.intp)
        for jx in self.joints:
            seg += x >= jx
        g = seg + self.base
        d = x - self.seg_lo.take(g)
        ih = self.inv_h.take(g)
        if self.root_first:
            first = seg == 0
            root = np.cbrt(np.maximum(d, 0.0))
            t = np.where(first, root, d) * ih
        else:
            t = d * ih
        tc = np.clip(t, 0.0, self.n - 1.0)
        i = np.minimum(tc.astype(np.intp), self.n - 2)
        s = tc - i
        k = i + g * (self.n - 1)
        c3, c2, c1, c0 = (cf.take(k) for cf in self.coef)
        y = ((c3 * s + c2) * s + c1) * s + c0
        dy = ((3.0 * c3 * s + 2.0 * c2) * s + c1) * ih
        if self.root_first:
            with np.errstate(divide="ignore", invalid="ignore"):
                dy = np.where(first, dy / (3.0 * root * root), dy)
        below, above = x < self.a0, x > self.a1
        y = np.where(below, self.b0 + self.slope0 * (x - self.a0),
                     np.where(above, self.b1 + self.slope1 * (x - self.a1), y))
        dy = np.where(below, self.slope0, np.where(above, self.slope1, dy))
        return y, dy


class StackedTables:
    """Several :class:`CurveTable` of the same muscles evaluated at the same abscissae in one
    pass (the fused a(F) evaluates f_L and f_PE at one fiber length): ``StackedTables(t1, t2,
    ...)(x)`` with x (..., nm) -> [(value, d/dx) of t1, of t2, ...], equal to ``[t(x) for t in
    tables]`` bit for bit (the same arithmetic, one row per table and muscle; a table with fewer
    Bezier segments gets unreachable ones). Fewer numpy calls than the tables one by one: the
    segment start and grid scale in one gather, the four spline coefficients in another.
    ``rows`` (nm,): the muscles as indices into the tables' muscles (the tables of the distinct
    curve sets, shared; :func:`stacked_tables` builds them so)."""

    def __init__(self, *tables: CurveTable, rows=None):
        self.k, self.n = len(tables), tables[0].n
        nu = tables[0].a0.size
        nseg = max(t.nseg for t in tables)
        if any(t.n != self.n or t.a0.size != nu for t in tables):
            raise ModelError("StackedTables: the tables must have the same muscles and knots")
        lo_ih = np.zeros((self.k * nu, nseg, 2))
        lo_ih[:, :, 1] = 1.0
        coef = np.zeros((self.k * nu, nseg, self.n - 1, 4))
        for r, t in enumerate(tables):
            at = slice(r * nu, (r + 1) * nu)
            lo_ih[at, :t.nseg, 0] = t.seg_lo.reshape(nu, t.nseg)
            lo_ih[at, :t.nseg, 1] = t.inv_h.reshape(nu, t.nseg)
            for c in range(4):
                coef[at, :t.nseg, :, c] = t.coef[c].reshape(nu, t.nseg, self.n - 1)
        self.lo_ih, self.coef = lo_ih.reshape(-1, 2), coef.reshape(-1, 4)
        self.nseg = nseg
        cat = lambda name: np.concatenate([getattr(t, name) for t in tables])  # noqa: E731
        self._rows = dict(joints=[np.concatenate([t.joints[j] if j < t.nseg - 1 else np.full(nu, np.inf)
                                                  for t in tables]) for j in range(nseg - 1)],
                          a0=cat("a0"), a1=cat("a1"), b0=cat("b0"), b1=cat("b1"), slope0=cat("slope0"),
                          slope1=cat("slope1"), root=np.concatenate([np.full(nu, t.root_first) for t in tables]))
        self._nu = nu
        self._select(np.arange(nu) if rows is None else np.asarray(rows, dtype=np.intp))

    def _select(self, rows):
        """Point the per-row constants at muscles ``rows`` (indices into the tables' muscles)."""
        idx = (np.arange(self.k)[:, None] * self._nu + rows[None, :]).ravel()
        r = self._rows
        self.joints = [j[idx] for j in r["joints"]]
        self.a0, self.a1, self.b0, self.b1 = r["a0"][idx], r["a1"][idx], r["b0"][idx], r["b1"][idx]
        self.slope0, self.slope1, self.root = r["slope0"][idx], r["slope1"][idx], r["root"][idx]
        self.any_root = bool(self.root.any())
        self.base = idx * self.nseg

    def select(self, rows) -> "StackedTables":
        """The same tables for muscles ``rows`` (indices into the tables' muscles), sharing the
        coefficient arrays."""
        out = object.__new__(StackedTables)
        out.__dict__.update(self.__dict__)
        out._select(np.asarray(rows, dtype=np.intp))
        return out

    def __call__(self, x):
        x = np.asarray(x, dtype=float)
        X = np.concatenate([x] * self.k, axis=-1) if self.k > 1 else x
        seg = (X >= self.joints[0]).astype(np.intp) if self.joints else np.zeros(X.shape, np.intp)
        for jx in self.joints[1:]:
            seg += X >= jx
        g = seg + self.base
        lo_ih = self.lo_ih.take(g, axis=0)
        d = X - lo_ih[..., 0]
        ih = lo_ih[..., 1]
        if self.any_root:
            first = (seg == 0) & self.root
            root = np.cbrt(np.maximum(d, 0.0))
            t = np.where(first, root, d) * ih
        else:
            t = d * ih
        np.maximum(t, 0.0, out=t)
        np.minimum(t, self.n - 1.0, out=t)
        i = t.astype(np.intp)
        np.minimum(i, self.n - 2, out=i)
        s = t - i
        c = self.coef.take(i + g * (self.n - 1), axis=0)
        c3, c2, c1, c0 = c[..., 0], c[..., 1], c[..., 2], c[..., 3]
        y = ((c3 * s + c2) * s + c1) * s + c0
        dy = ((3.0 * c3 * s + 2.0 * c2) * s + c1) * ih
        if self.any_root:
            with np.errstate(divide="ignore", invalid="ignore"):
                dy = np.where(first, dy / (3.0 * root * root), dy)
        below, above = X < self.a0, X > self.a1
        y = np.where(below, self.b0 + self.slope0 * (X - self.a0),
                     np.where(above, self.b1 + self.slope1 * (X - self.a1), y))
        dy = np.where(below, self.slope0, np.where(above, self.slope1, dy))
        nm = x.shape[-1]
        return [(y[..., r * nm:(r + 1) * nm], dy[..., r * nm:(r + 1) * nm]) for r in range(self.k)]


def _take_table(table: CurveTable, rows) -> CurveTable:
    """The table of muscles ``rows`` (indices into the table's muscles)."""
    out = object.__new__(CurveTable)
    out.__dict__.update(table.__dict__)
    rows = np.asarray(rows, dtype=np.intp)
    for name in ("a0", "a1", "b0", "b1", "slope0", "slope1"):
        setattr(out, name, getattr(table, name)[rows])
    out.joints = [j[rows] for j in table.joints]
    nseg, n = table.nseg, table.n
    out.seg_lo = table.seg_lo.reshape(-1, nseg)[rows].ravel()
    out.inv_h = table.inv_h.reshape(-1, nseg)[rows].ravel()
    out.coef = [c.reshape(-1, nseg, n - 1)[rows].ravel() for c in table.coef]
    out.base = np.arange(rows.size) * nseg
    return out


class MillardKernels:
    """The compiled curves of a Millard muscle set (nm,): ``fl``, ``fpe``, ``fv``, ``fv_inverse``
    (the muscle's fvInvCurve) and ``tendon_length`` (normalized tendon length and d l~T/dF~ from
    the normalized tendon force, l_s for F <= 0), each ``(x (..., nm)) -> (value, derivative)``
    equal to :func:`active_force_length`, :func:`passive_force_length`, :func:`force_velocity`,
    :func:`force_velocity_inverse` and :func:`tendon_force_length_inverse` to interpolation
    accuracy (tested: 2e-7 of the value at worst, near the isometric corner of f_V). Build with
    :func:`kernels` (shared between muscle sets with the same curves)."""

    names = ("fl", "fpe", "fv", "fv_inverse", "tendon")

    def __init__(self, p):
        self.fl = CurveTable(_built(active_force_length_curve, p))
        self.fpe = CurveTable(_built(fiber_force_length_curve, p))
        self.fv = CurveTable(_built(force_velocity_curve, p))
        self.fv_inverse = CurveTable(_built(force_velocity_inverse_curve, p))
        self.tendon = CurveTable(_built(_tendon_inverse_curve, p), root_first=True)

    def take(self, rows) -> "MillardKernels":
        out = object.__new__(MillardKernels)
        for name in self.names:
            setattr(out, name, _take_table(getattr(self, name), rows))
        return out

    def tendon_length(self, force):
        """(l~T, d l~T / dF~) at normalized tendon force (..., nm); slack length and infinite
        slope at F~ <= 0, as :func:`tendon_force_length_inverse`."""
        f = np.asarray(force, dtype=float)
        l, dl = self.tendon(np.maximum(f, 0.0))
        return l, np.where(f <= 0.0, np.inf, dl)


_kernel_cache: dict = {}


def kernels(p) -> MillardKernels:
    """The :class:`MillardKernels` of muscle set ``p``, built once per distinct set of curve
    properties (a muscle set repeated, ``p.select(np.tile(...))``, reuses its muscles' tables)."""
    rows = np.column_stack([np.asarray(getattr(p, f), dtype=float) for f in _CURVE_FIELDS])
    uniq, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    key = uniq.tobytes()
    k = _kernel_cache.get(key)
    if k is None:
        k = MillardKernels(p.select(first))
        if len(_kernel_cache) >= 8:
            _kernel_cache.pop(next(iter(_kernel_cache)))
        _kernel_cache[key] = k
    return k.take(np.asarray(inverse).ravel())


_stacked_cache: dict = {}


def stacked_tables(p, *names: str) -> StackedTables:
    """:class:`StackedTables` of the :class:`MillardKernels` tables ``names`` (of
    :attr:`MillardKernels.names`) for muscle set ``p``, stacked once per distinct set of curve
    properties and shared (the coefficient arrays are not copied per muscle set)."""
    rows = np.column_stack([np.asarray(getattr(p, f), dtype=float) for f in _CURVE_FIELDS])
    uniq, first, inverse = np.unique(rows, axis=0, return_index=True, return_inverse=True)
    key = (uniq.tobytes(), names)
    st = _stacked_cache.get(key)
    if st is None:
        k = _kernel_cache.get(uniq.tobytes())
        if k is None:
            k = MillardKernels(p.select(first))
        st = StackedTables(*(getattr(k, n) for n in names))
        if len(_stacked_cache) >= 16:
            _stacked_cache.pop(next(iter(_stacked_cache)))
        _stacked_cache[key] = st
    return st.select(np.asarray(inverse).ravel())
