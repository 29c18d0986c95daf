"""Vectorized segmented quintic Bezier curves (OpenSim's SmoothSegmentedFunction).

Port of OpenSim ``SegmentedQuinticBezierToolkit`` (``calcQuinticBezierCornerControlPoints``,
Bernstein evaluation, ``calcIndex``) and ``SmoothSegmentedFunction::calcValue`` /
``calcDerivative``: a curve is a chain of quintic Bezier segments with control points
``(X_k, Y_k)``, k = 0..5, evaluated at an abscissa by solving X(u) = x for the Bezier parameter
u in [0, 1], and extended linearly outside its domain with the end slopes. OpenSim solves for u
by Newton's method to |X(u) - x| <= 100 eps; here a bracketed Newton iteration solves to the
same precision, for all muscles and samples at once.

Curves for nm muscles carry control points of shape ``(nm, nseg, 6)``; they are evaluated at
abscissae of shape ``(..., nm)``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

_ROOT_EPS = float(np.sqrt(np.finfo(float).eps))


def corner_control_points(x0, y0, dydx0, x1, y1, dydx1, curviness):
    """Control points of one C-shaped corner from (x0, y0) with slope dydx0 to (x1, y1) with
    slope dydx1 (OpenSim calcQuinticBezierCornerControlPoints).

    Arguments are arrays broadcast together (shape S). ``curviness`` is the scaled value
    0.1 + 0.8 c in [0, 1]. Returns ``(X, Y)`` of shape ``S + (6,)`` and a boolean array ``ok``
    that is False where the two tangent lines do not form a C-shaped corner (OpenSim throws).
    """
    x0, y0, dydx0, x1, y1, dydx1, c = np.broadcast_arrays(
        *(np.asarray(a, dtype=float) for a in (x0, y0, dydx0, x1, y1, dydx1, curviness)))
    parallel = np.abs(dydx0 - dydx1) <= _ROOT_EPS
    with np.errstate(divide="ignore", invalid="ignore"):
        xc = np.where(parallel, 0.5 * (x1 + x0),
                      (y1 - y0 - x1 * dydx1 + x0 * dydx0) / (dydx0 - dydx1))
    yc = (xc - x1) * dydx1 + y1
    a = (xc - x0) ** 2 + (yc - y0) ** 2
    b = (xc - x1) ** 2 + (yc - y1) ** 2
    d = (x1 - x0) ** 2 + (y1 - y0) ** 2
    ok = (d > a) & (d > b)
    x0m, y0m = x0 + c * (xc - x0), y0 + c * (yc - y0)
    x1m, y1m = x1 + c * (xc - x1), y1 + c * (yc - y1)
    X = np.stack([x0, x0m, x0m, x1m, x1m, x1], axis=-1)
    Y = np.stack([y0, y0m, y0m, y1m, y1m, y1], axis=-1)
    return X, Y, ok


def scale_curviness(curviness):
    """OpenSim SmoothSegmentedFunctionFactory::scaleCurviness: 0.1 + 0.8 c."""
    return 0.1 + 0.8 * np.asarray(curviness, dtype=float)


_K6 = np.arange(6.0)
_BINOM5 = np.array([1.0, 5.0, 10.0, 10.0, 5.0, 1.0])
_DBINOM4 = 5.0 * np.array([1.0, 4.0, 6.0, 4.0, 1.0])


def _differences(P):
    """5 C(4, k) (P_{k+1} - P_k): the control points of d/du, weighted by the binomials."""
    return _DBINOM4 * (P[..., 1:] - P[..., :-1])


def _bernstein(u, P, dP=None):
    """Quintic Bezier value and d/du; u shape S, P shape S + (6,); ``dP`` from
    :func:`_differences` (computed if omitted). The Bernstein basis is built on a trailing
    axis of 6, so an evaluation is a dozen numpy calls whatever the shape."""
    if dP is None:
        dP = _differences(P)
    uk = np.asarray(u, dtype=float)[..., None]
    U = uk ** _K6                            # u^k
    V = (1.0 - uk) ** (5.0 - _K6)            # (1 - u)^(5 - k)
    b = np.einsum("...k,...k->...", U * V, _BINOM5 * P)
    db = np.einsum("...k,...k->...", U[..., :5] * V[..., 1:], dP)
    return b, db


def _solve_u(a, A, max_iter: int = 60):
    """u in [0, 1] with A(u) = a for monotone non-decreasing Bezier abscissae A (shape S+(6,))."""
    lo = np.zeros_like(a)
    hi = np.ones_like(a)
    span = A[..., 5] - A[..., 0]
    with np.errstate(divide="ignore", invalid="ignore"):
        u = np.clip(np.where(span > 0, (a - A[..., 0]) / span, 0.5), 0.0, 1.0)
    tol = 4 * np.finfo(float).eps * np.maximum(np.abs(a), np.max(np.abs(A), axis=-1))
    dA = _differences(A)
    for _ in range(max_iter):
        val, dval = _bernstein(u, A, dA)
        r = val - a
        done = np.abs(r) <= tol
        if done.all():
            break
        lo = np.where(r < 0, u, lo)
        hi = np.where(r > 0, u, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            un = u - r / dval
        bad = ~((un > lo) & (un < hi))           # also NaN
        un = np.where(bad, 0.5 * (lo + hi), un)
        u = np.where(done, u, un)
        if (done | (hi - lo <= 4 * np.finfo(float).eps)).all():
            break
    return u


@dataclass(frozen=True)
class SegmentedQuinticBezier:
    """A chain of quintic Bezier segments with linear extrapolation, one curve per muscle.

    ``A``, ``B``: abscissa and ordinate control points, shape ``(nm, nseg, 6)``;
    ``a0, a1``: domain ends; ``b0, b1``: values there; ``slope0, slope1``: slopes used outside.
    """

    A: np.ndarray
    B: np.ndarray
    a0: np.ndarray
    a1: np.ndarray
    b0: np.ndarray
    b1: np.ndarray
    slope0: np.ndarray
    slope1: np.ndarray

    def swapped(self, slope0, slope1) -> "SegmentedQuinticBezier":
        """The inverse curve (abscissa and ordinate exchanged) with the given end slopes, as
        OpenSim builds ForceVelocityInverseCurve."""
        return SegmentedQuinticBezier(self.B, self.A, self.b0, self.b1, self.a0, self.a1,
                                      np.asarray(slope0, float), np.asarray(slope1, float))

    def __call__(self, a):
        """Value and first derivative at abscissae ``a`` of shape ``(..., nm)``."""
        a = np.asarray(a, dtype=float)
        nm, nseg, _ = self.A.shape
        shape = np.broadcast_shapes(a.shape, (nm,))
        a = np.broadcast_to(a, shape)
        lead = shape[:-1]
        A = np.broadcast_to(self.A, lead + self.A.shape)
        B = np.broadcast_to(self.B, lead + self.B.shape)
        # segment index (OpenSim calcIndex: A0 <= a < A5, the last end point included)
        inside = (a[..., None] >= A[..., 0]) & (a[..., None] < A[..., 5])
        idx = np.where(inside.any(axis=-1), np.argmax(inside, axis=-1), nseg - 1)
        As = np.take_along_axis(A, idx[..., None, None], axis=-2)[..., 0, :]
        Bs = np.take_along_axis(B, idx[..., None, None], axis=-2)[..., 0, :]
        in_dom = (a >= self.a0) & (a <= self.a1)
        ac = np.clip(a, As[..., 0], As[..., 5])
        u = _solve_u(ac, As)
        av, dav = _bernstein(u, As)
        bv, dbv = _bernstein(u, Bs)
        with np.errstate(divide="ignore", invalid="ignore"):
            slope = dbv / dav
        below = a < self.a0
        value = np.where(in_dom, bv, np.where(below, self.b0 + self.slope0 * (a - self.a0),
                                              self.b1 + self.slope1 * (a - self.a1)))
        deriv = np.where(in_dom, slope, np.where(below, self.slope0 + 0 * a, self.slope1 + 0 * a))
        return value, deriv
