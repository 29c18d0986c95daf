"""Exact, fast evaluation of segmented quintic Bezier curves (OpenSim's SmoothSegmentedFunction)
in the power basis, for the inner loops of the dynamics.

A curve segment is x = X(u), y = Y(u), u in [0, 1], X and Y quintic polynomials. To evaluate
y(x) the abscissa equation X(u) = x is solved for u: here with a starting value interpolated in
a table of u on a uniform grid of x per segment (built once, :data:`GUESS_POINTS` intervals,
cubic Hermite) and Newton steps on the quintic (one reaches round-off from the table's 1e-9), for
every muscle and sample at once. The result is the curve itself, not an interpolation of it
(the tests compare it with :class:`~biomech.muscle.quintic_bezier.SegmentedQuinticBezier`).

:class:`BezierPolynomials` stacks several curves (each for nm muscles) along the muscle axis
so that, for example, the active and passive force-length curves of 18 muscles are one
evaluation of 36 curves. :func:`solve_monotone_quintic` is the safeguarded Newton iteration
the damped fiber-velocity balance (:mod:`biomech.muscle.millard_damped`) uses.

Shapes: curves of N stacked muscles evaluate abscissae of shape (..., N).
"""
from __future__ import annotations

from math import comb

import numpy as np

from biomech.errors import SolverError
from biomech.muscle.quintic_bezier import SegmentedQuinticBezier

#: Intervals of the table of starting values per Bezier segment.
GUESS_POINTS = 256
#: Largest number of Newton steps on X(u) = x; from the table's start one is the rule.
MAX_NEWTON_STEPS = 12
#: Newton step on u below which X(u) = x counts as solved (the error after it is ~ its square).
STEP_TOLERANCE = 1e-8
_EPS = float(np.finfo(float).eps)
_M = np.array([[comb(5, j) * comb(5 - j, k - j) * (-1) ** (k - j) if k >= j else 0.0 for j in range(6)]
               for k in range(6)])


def power_basis(P: np.ndarray) -> np.ndarray:
    """Power-basis coefficients c (..., 6) of the quintic Bezier with control points P (..., 6):
    B(u) = sum_k c_k u^k."""
    return np.asarray(P, float) @ _M.T


def horner(c, u):
    """Value and d/du of sum_k c[k] u^k; ``c`` 6 arrays broadcasting with u (a sequence, or
    an array (6, ...))."""
    val = c[5] * u + c[4]
    der = c[5]
    for k in (3, 2, 1, 0):
        der = der * u + val
        val = val * u + c[k]
    return val, der


def horner_value(c, u):
    """sum_k c[k] u^k (no derivative)."""
    val = c[5] * u + c[4]
    for k in (3, 2, 1, 0):
        val = val * u + c[k]
    return val


def solve_monotone_quintic(c, u0, tol, max_iter: int = 60):
    """u in [0, 1] with p(u) = sum_k c[k] u^k = 0 for p non-decreasing on [0, 1] with
    p(0) <= 0 <= p(1): Newton's method from ``u0`` kept inside the bracket (bisection when a
    step leaves it). ``tol``: residual accepted (broadcasts with u0).

    Returns ``(u, converged)``; ``converged`` False where |p(u)| > tol after ``max_iter``
    steps (the bracket is then below 2^-max_iter wide)."""
    u = np.clip(u0, 0.0, 1.0)
    lo = hi = None
    for _ in range(max_iter):
        r, dr = horner(c, u)
        done = np.abs(r) <= tol
        if (np.abs(r) - tol).max() <= 0.0:
            return u, done
        if lo is None:
            lo, hi = np.zeros_like(u), np.ones_like(u)
        lo = np.where(r < 0.0, u, lo)
        hi = np.where(r > 0.0, u, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            un = u - r / dr
        un = np.where((un > lo) & (un < hi), un, 0.5 * (lo + hi))  # also NaN steps
        u = np.where(done, u, un)
    return u, np.abs(horner_value(c, u)) <= tol


class BezierPolynomials:
    """Segmented quintic Bezier curves in the power basis with tabulated starting values.

    ``BezierPolynomials([curve_1, curve_2, ...])`` stacks the curves' muscles (N = the sum of
    their nm) in that order; ``poly(x)`` -> (y, dy/dx) for x of shape (..., N), exact to
    round-off, with each curve's linear extension outside its domain. ``knots`` (N, nseg + 1)
    and ``knot_values`` are the segment ends and the curve there; ``cx``, ``cy`` (N, nseg, 6) the
    power-basis coefficients of X(u) and Y(u) (segments of curves with fewer segments than the
    most are repeated and never selected)."""

    def __init__(self, curves: list[SegmentedQuinticBezier], guess_points: int = GUESS_POINTS):
        nseg = max(c.A.shape[1] for c in curves)
        A, B = [], []
        for c in curves:
            pad = nseg - c.A.shape[1]
            A.append(np.concatenate([c.A] + [c.A[:, -1:]] * pad, axis=1))
            B.append(np.concatenate([c.B] + [c.B[:, -1:]] * pad, axis=1))
        self.nseg_of = np.concatenate([np.full(c.A.shape[0], c.A.shape[1]) for c in curves])
        A, B = np.concatenate(A), np.concatenate(B)                       # (N, nseg, 6)
        n = A.shape[0]
        self.n, self.nseg, self.g = n, nseg, int(guess_points)
        for name in ("a0", "a1", "b0", "b1", "slope0", "slope1"):
            setattr(self, name, np.concatenate([np.broadcast_to(np.asarray(getattr(c, name), float), (c.A.shape[0],))
                                                for c in curves]))
        lo, hi = A[:, :, 0].copy(), A[:, :, 5].copy()
        real = np.arange(nseg)[None, :] < self.nseg_of[:, None]
        self.joints = [np.where(real[:, j], lo[:, j], np.inf) for j in range(1, nseg)]
        last = self.nseg_of - 1
        self.knots = np.concatenate([np.where(real, lo, np.nan), np.full((n, 1), np.nan)], axis=1)
        self.knots[np.arange(n), last + 1] = hi[np.arange(n), last]
        yk = np.concatenate([np.where(real, B[:, :, 0], np.nan), np.full((n, 1), np.nan)], axis=1)
        yk[np.arange(n), last + 1] = B[np.arange(n), last, 5]
        self.knot_values = yk
        self.cx, self.cy = power_basis(A), power_basis(B)
        self.base = np.arange(n) * nseg
        self.lo, self.hi = lo.ravel(), hi.ravel()
        span = hi - lo
        with np.errstate(divide="ignore"):
            inv_h = np.where(span > 0, self.g / span, 0.0).ravel()
        self._seg = np.stack([self.lo, self.hi, inv_h])                    # (3, N nseg)
        self._CX = np.ascontiguousarray(self.cx.reshape(-1, 6).T)           # (6, N nseg)
        self._CY = np.ascontiguousarray(self.cy.reshape(-1, 6).T)
        self._start = np.ascontiguousarray(self._guess_table(A).T)          # (4, N nseg g)

    def _guess_table(self, A):
        """The cubic Hermite interpolant of u(x) on each of g equal intervals of every segment,
        from u and du/dx at the interval ends (bisection on the monotone X(u); build time
        only): rows (N nseg g, 4) of coefficients in the interval's local coordinate f in
        [0, 1], u = c0 + f (c1 + f (c2 + f c3)); the start of :meth:`parameter` (error ~1e-9)."""
        frac = np.linspace(0.0, 1.0, self.g + 1)
        span = A[:, :, 5:] - A[:, :, :1]
        x = A[:, :, :1] + frac * span                                        # (N, nseg, g+1)
        c = [self.cx[:, :, k, None] for k in range(6)]
        lo, hi = np.zeros_like(x), np.ones_like(x)
        for _ in range(60):
            mid = 0.5 * (lo + hi)
            below = horner(c, mid)[0] < x
            lo, hi = np.where(below, mid, lo), np.where(below, hi, mid)
        u = 0.5 * (lo + hi)
        dX = horner(c, u)[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            d = np.where(dX > 0, span / self.g / dX, 0.0)                  # du/df
        u0, u1, d0, d1 = u[..., :-1], u[..., 1:], d[..., :-1], d[..., 1:]
        du = u1 - u0
        return np.stack([u0, d0, 3.0 * du - 2.0 * d0 - d1, d0 + d1 - 2.0 * du], axis=-1).reshape(-1, 4)

    def segment(self, x):
        """Flat index (..., N) of the segment holding x (OpenSim calcIndex; the ends beyond)."""
        seg = np.zeros(np.shape(x), dtype=np.intp)
        for jx in self.joints:
            seg += x >= jx
        return seg + self.base

    def coefficients(self, g, which: str = "x"):
        """The power-basis coefficients (6, ...) of segments ``g`` (flat indices) of X or Y."""
        return (self._CX if which == "x" else self._CY)[:, g]

    def parameter(self, x, g=None):
        """u (..., N) with X(u) = x clamped to the segment, the segment ``g`` and None when
        converged, else the flags (..., N) of the converged entries (see :meth:`__call__`). The start is the cubic Hermite
        interpolant of the table (error ~1e-9), then Newton steps until a step is at most
        :data:`STEP_TOLERANCE` (one, as a rule; the error after it is of the order of its
        square)."""
        x = np.asarray(x, dtype=float)
        if g is None:
            g = self.segment(x)
        lo, hi, inv_h = self._seg[:, g]
        xc = np.minimum(np.maximum(x, lo), hi)
        t = (xc - lo) * inv_h
        i = np.minimum(np.fmax(t, 0.0).astype(np.intp), self.g - 1)  # (fmax: NaN -> 0, then not converged)
        f = t - i
        c0, c1, c2, c3 = self._start[:, g * self.g + i]
        u = c0 + f * (c1 + f * (c2 + f * c3))
        cx = self.coefficients(g, "x")
        for _ in range(MAX_NEWTON_STEPS):
            X, dX = horner(cx, u)
            step = (X - xc) / dX  # dX > 0 on every segment; NaN only from NaN input (quiet)
            u = np.minimum(np.maximum(u - step, 0.0), 1.0)
            if np.abs(step).max() <= STEP_TOLERANCE:
                return u, g, None
        return u, g, np.abs(step) <= STEP_TOLERANCE

    def __call__(self, x, what: str = "curve", derivative: bool = True):
        """Value and dy/dx (..., N) at abscissae x (..., N) (dy/dx None unless ``derivative``).
        Raises SolverError if the Newton steps on X(u) = x do not converge (``what`` names the
        curves in the message)."""
        x = np.asarray(x, dtype=float)
        u, g, ok = self.parameter(x)
        if ok is not None:
            raise SolverError(f"{what}: the Bezier parameter did not converge at x = {x[~ok][:4]}")
        below, above = x < self.a0, x > self.a1
        out = below | above
        if not derivative:
            y = horner_value(self.coefficients(g, "y"), u)
            if out.any():
                y = np.where(below, self.b0 + self.slope0 * (x - self.a0),
                             np.where(above, self.b1 + self.slope1 * (x - self.a1), y))
            return y, None
        y, dY = horner(self.coefficients(g, "y"), u)
        dX = horner(self.coefficients(g, "x"), u)[1]
        with np.errstate(divide="ignore", invalid="ignore"):
            dy = dY / dX
        if out.any():
            y = np.where(below, self.b0 + self.slope0 * (x - self.a0),
                         np.where(above, self.b1 + self.slope1 * (x - self.a1), y))
            dy = np.where(below, self.slope0, np.where(above, self.slope1, dy))
        return y, dy
