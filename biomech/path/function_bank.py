"""Many OpenSim functions of one variable evaluated in one vectorized pass.

The forward right-hand side and the muscle path geometry evaluate dozens of scalar functions
per call (knee translations of the coordinate map, coupler constraints, moving path points),
each at its own argument (or its own row of arguments, one per frame).
Calling ``Function.value`` one by one costs a Python round trip each; a :class:`FunctionBank`
stacks the piecewise cubics (SimmSpline, NaturalCubicSpline, PiecewiseLinear, Linear, Constant,
and MultiplierFunctions of these) into padded knot tables and evaluates all of them with a few
numpy operations. The semantics are those of :mod:`biomech.spec.functions` (linear
extrapolation with the end slopes; at the last knot the end values), which the tests check to
round-off. Functions of another kind (e.g. PolynomialFunction) are evaluated one by one.
"""
from __future__ import annotations

import numpy as np

from biomech.spec.functions import Constant, Linear, Multiplier, PiecewiseLinear, PiecewiseCubic


def _as_cubic(fn, scale: float = 1.0):
    """(x, y, b, c, d) knot arrays of a piecewise cubic with linear extrapolation, or None."""
    if isinstance(fn, Multiplier):
        return _as_cubic(fn.inner, scale * fn.scale)
    if isinstance(fn, PiecewiseCubic):
        return fn.x, scale * fn.y, scale * fn.b, scale * fn.c, scale * fn.d
    if isinstance(fn, PiecewiseLinear):
        n = fn.x.size
        b = np.append(fn.slopes, fn.slopes[-1])
        return fn.x, scale * fn.y, scale * b, np.zeros(n), np.zeros(n)
    if isinstance(fn, Linear):
        return (np.zeros(1), np.array([scale * fn.intercept]), np.array([scale * fn.slope]),
                np.zeros(1), np.zeros(1))
    if isinstance(fn, Constant):
        return np.zeros(1), np.array([scale * fn.c]), np.zeros(1), np.zeros(1), np.zeros(1)
    return None


class FunctionBank:
    """``n`` scalar functions, evaluated together: ``bank(x)`` with ``x`` (n,) or (n, k)
    (function i at ``x[i]``; k frames) returns the values, first and second derivatives,
    three arrays of the shape of ``x``.

    Each piecewise cubic becomes a table of pieces: piece 0 is the linear extrapolation below
    the first knot, piece j (1 <= j < n_knots) the cubic on [x_{j-1}, x_j), the last piece the
    linear extrapolation from the last knot on; the piece of ``x`` is the number of knots at or
    below it. (At the last knot itself this gives the end value and slope, as OpenSim's
    SimmSpline; its second derivative there is taken as 0, that of the extrapolation.)
    """

    def __init__(self, functions):
        self.functions = list(functions)
        self.n = len(self.functions)
        cubic = [_as_cubic(f) for f in self.functions]
        self._other = [i for i, c in enumerate(cubic) if c is None]
        self._cubic = np.array([i for i, c in enumerate(cubic) if c is not None], dtype=int)
        parts = [cubic[i] for i in self._cubic]
        k = max((p[0].size for p in parts), default=1)
        m = len(parts)
        self._knots = np.full((m, k), np.inf)
        # pieces: columns (x_start, y, b, c, d)
        self._pieces = np.zeros((m, k + 1, 5))
        for r, (x, y, b, c, d) in enumerate(parts):
            n = x.size
            self._knots[r, :n] = x
            self._pieces[r, 0] = (x[0], y[0], b[0], 0.0, 0.0)
            if n > 1:
                self._pieces[r, 1:n, 0] = x[:-1]
                self._pieces[r, 1:n, 1] = y[:-1]
                self._pieces[r, 1:n, 2] = b[:-1]
                self._pieces[r, 1:n, 3] = c[:-1]
                self._pieces[r, 1:n, 4] = d[:-1]
            self._pieces[r, n:] = (x[-1], y[-1], b[-1], 0.0, 0.0)
        self._rows = np.arange(m)

    def cubic_tables(self):
        """``(knots (n, k), pieces (n, k + 1, 5))`` (columns x_start, y, b, c, d; see the class
        docstring) when every function is a piecewise cubic, else None: for callers that fold
        the pieces into their own products."""
        return None if self._other else (self._knots, self._pieces)

    def __call__(self, x: np.ndarray, second: bool = True):
        """Values, first and second derivatives at x; ``second=False`` skips the second
        derivatives of the functions evaluated one by one (they are then NaN)."""
        x = np.asarray(x, dtype=float)
        if x.ndim == 2 and x.shape[1] == 1:  # one frame: the 1-D path is faster
            return tuple(a[:, None] for a in self(x[:, 0], second))
        if not self._other:
            return self._cubics(x)
        v = np.empty(x.shape)
        d1 = np.empty(x.shape)
        d2 = np.full(x.shape, np.nan)
        if self._cubic.size:
            v[self._cubic], d1[self._cubic], d2[self._cubic] = self._cubics(x[self._cubic])
        shape = x.shape[1:]
        for i in self._other:
            f = self.functions[i]
            xi = np.atleast_1d(x[i])
            v[i], d1[i] = np.reshape(f.value(xi), shape), np.reshape(f.d1(xi), shape)
            if second:
                d2[i] = np.reshape(f.d2(xi), shape)
        return v, d1, d2

    def _cubics(self, x):
        if x.ndim == 1:
            k = (self._knots <= x[:, None]).sum(axis=1)
            pc = self._pieces[self._rows, k]
        else:  # (m, frames)
            k = (self._knots[:, None, :] <= x[:, :, None]).sum(axis=2)
            pc = self._pieces[self._rows[:, None], k]
        dx = x - pc[..., 0]
        b, c, d = pc[..., 2], pc[..., 3], pc[..., 4]
        val = pc[..., 1] + dx * (b + dx * (c + dx * d))
        der = b + dx * (2.0 * c + 3.0 * dx * d)
        sec = 2.0 * c + 6.0 * dx * d
        return val, der, sec
