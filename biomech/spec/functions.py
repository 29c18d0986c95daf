"""OpenSim's scalar functions of one variable, vectorized, with two derivatives.

These drive CustomJoint transform axes, MovingPathPoint locations and
CoordinateCouplerConstraints. Each reproduces the OpenSim class of the same name
(``OpenSim/Common/<Name>.cpp``), including its extrapolation outside the knots.

Every function object has ``value(x)``, ``d1(x)`` and ``d2(x)`` taking an array of any
shape and returning an array of the same shape, and ``to_dict()`` / :func:`function_from_dict`
for the model sidecar format. The .osim parser is :mod:`biomech.io.osim_functions`.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass

import numpy as np

from biomech.errors import ModelError

#: Tolerance OpenSim's SimmSpline uses to decide that x sits on an end knot.
SIMM_ROUNDOFF = 1e-13
_TINY = 1e-20


class Function:
    """Base: a scalar function of one variable, evaluated elementwise."""

    kind = "Function"

    def value(self, x):
        raise NotImplementedError

    def d1(self, x):
        raise NotImplementedError

    def d2(self, x):
        raise NotImplementedError

    def value_d1_d2(self, x):
        """``(value(x), d1(x), d2(x))`` in one call; subclasses share the work between them."""
        return self.value(x), self.d1(x), self.d2(x)

    @property
    def is_constant(self) -> bool:
        return False

    @property
    def is_identity(self) -> bool:
        """True when f(x) = x exactly (a LinearFunction with slope 1 and intercept 0)."""
        return False

    def to_dict(self) -> dict:
        raise NotImplementedError


@dataclass(frozen=True)
class Constant(Function):
    c: float
    kind = "Constant"

    def value(self, x):
        return np.full(np.shape(x), self.c, dtype=float)

    def d1(self, x):
        return np.zeros(np.shape(x))

    def d2(self, x):
        return np.zeros(np.shape(x))

    @property
    def is_constant(self) -> bool:
        return True

    def to_dict(self):
        return {"type": "Constant", "value": self.c}


@dataclass(frozen=True)
class Linear(Function):
    """OpenSim LinearFunction: f = slope * x + intercept."""

    slope: float
    intercept: float
    kind = "LinearFunction"

    def value(self, x):
        return self.slope * np.asarray(x, dtype=float) + self.intercept

    def d1(self, x):
        return np.full(np.shape(x), self.slope, dtype=float)

    def d2(self, x):
        return np.zeros(np.shape(x))

    @property
    def is_identity(self) -> bool:
        return self.slope == 1.0 and self.intercept == 0.0

    def to_dict(self):
        return {"type": "LinearFunction", "coefficients": [self.slope, self.intercept]}


@dataclass(frozen=True)
class Polynomial(Function):
    """OpenSim PolynomialFunction: coefficients from the highest power down."""

    coefficients: tuple
    kind = "PolynomialFunction"

    def value(self, x):
        return np.polyval(np.asarray(self.coefficients), np.asarray(x, dtype=float))

    def d1(self, x):
        c = np.polyder(np.asarray(self.coefficients)) if len(self.coefficients) > 1 else np.zeros(1)
        return np.polyval(c, np.asarray(x, dtype=float)) * np.ones(np.shape(x))

    def d2(self, x):
        c = np.asarray(self.coefficients)
        c = np.polyder(c, 2) if len(c) > 2 else np.zeros(1)
        return np.polyval(c, np.asarray(x, dtype=float)) * np.ones(np.shape(x))

    def to_dict(self):
        return {"type": "PolynomialFunction", "coefficients": list(self.coefficients)}


class PiecewiseCubic(Function):
    """Cubic pieces y_k + dx (b_k + dx (c_k + dx d_k)) with linear extrapolation (slope b)."""

    def _setup(self, x, y, b, c, d):
        self.x, self.y, self.b, self.c, self.d = (np.asarray(a, dtype=float) for a in (x, y, b, c, d))
        self._lists = tuple(a.tolist() for a in (self.x, self.y, self.b, self.c, self.d))

    def _one(self, xq: float):
        """value, d1, d2 at one abscissa in Python floats: the arithmetic of the array path,
        operation for operation (so the same bits), without numpy's per-call overhead."""
        x, y, b, c, d = self._lists
        n = len(x)
        k = min(max(bisect.bisect_right(x, xq) - 1, 0), max(n - 2, 0))
        dx = xq - x[k]
        if xq < x[0]:
            return y[0] + (xq - x[0]) * b[0], b[0], 0.0
        if xq > x[-1]:
            return y[-1] + (xq - x[-1]) * b[-1], b[-1], 0.0
        if abs(xq - x[-1]) <= SIMM_ROUNDOFF:
            return y[-1], b[-1], 2.0 * c[-1]
        return (y[k] + dx * (b[k] + dx * (c[k] + dx * d[k])), b[k] + dx * (2.0 * c[k] + 3.0 * dx * d[k]),
                2.0 * c[k] + 6.0 * dx * d[k])

    def _single(self, xq, which):
        """The array path's result for a single abscissa (any shape of size 1), or None."""
        a = np.asarray(xq, dtype=float)
        if a.size != 1:
            return None
        v = self._one(float(a.reshape(-1)[0]))
        if which is None:
            return tuple(np.full(a.shape, u) for u in v)
        return np.full(a.shape, v[which])

    def _locate(self, xq):
        xq = np.asarray(xq, dtype=float)
        n = self.x.size
        k = np.clip(np.searchsorted(self.x, xq, side="right") - 1, 0, max(n - 2, 0))
        below = xq < self.x[0]
        above = xq > self.x[-1]
        at_end = np.abs(xq - self.x[-1]) <= SIMM_ROUNDOFF
        return xq, k, below, above, at_end

    def value(self, xq):
        one = self._single(xq, 0)
        if one is not None:
            return one
        xq, k, below, above, at_end = self._locate(xq)
        dx = xq - self.x[k]
        v = self.y[k] + dx * (self.b[k] + dx * (self.c[k] + dx * self.d[k]))
        v = np.where(at_end, self.y[-1], v)
        v = np.where(below, self.y[0] + (xq - self.x[0]) * self.b[0], v)
        v = np.where(above, self.y[-1] + (xq - self.x[-1]) * self.b[-1], v)
        return v

    def d1(self, xq):
        one = self._single(xq, 1)
        if one is not None:
            return one
        xq, k, below, above, at_end = self._locate(xq)
        dx = xq - self.x[k]
        v = self.b[k] + dx * (2.0 * self.c[k] + 3.0 * dx * self.d[k])
        v = np.where(at_end, self.b[-1], v)
        v = np.where(below, self.b[0], v)
        v = np.where(above, self.b[-1], v)
        return v

    def d2(self, xq):
        one = self._single(xq, 2)
        if one is not None:
            return one
        xq, k, below, above, at_end = self._locate(xq)
        dx = xq - self.x[k]
        v = 2.0 * self.c[k] + 6.0 * dx * self.d[k]
        v = np.where(at_end, 2.0 * self.c[-1], v)
        return np.where(below | above, 0.0, v)

    def value_d1_d2(self, xq):
        """value, d1 and d2 (the same arithmetic) from one location of the knots."""
        one = self._single(xq, None)
        if one is not None:
            return one
        xq, k, below, above, at_end = self._locate(xq)
        dx = xq - self.x[k]
        y, b, c, d = self.y[k], self.b[k], self.c[k], self.d[k]
        v = y + dx * (b + dx * (c + dx * d))
        v = np.where(at_end, self.y[-1], v)
        v = np.where(below, self.y[0] + (xq - self.x[0]) * self.b[0], v)
        v = np.where(above, self.y[-1] + (xq - self.x[-1]) * self.b[-1], v)
        v1 = b + dx * (2.0 * c + 3.0 * dx * d)
        v1 = np.where(at_end, self.b[-1], v1)
        v1 = np.where(below, self.b[0], v1)
        v1 = np.where(above, self.b[-1], v1)
        v2 = 2.0 * c + 6.0 * dx * d
        v2 = np.where(at_end, 2.0 * self.c[-1], v2)
        return v, v1, np.where(below | above, 0.0, v2)


class SimmSpline(PiecewiseCubic):
    """OpenSim SimmSpline: Forsythe–Malcolm–Moler cubic with end third derivatives from
    divided differences; linear extrapolation with the end slopes outside the knots."""

    kind = "SimmSpline"

    def __init__(self, x, y):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        if x.ndim != 1 or x.shape != y.shape or x.size < 2:
            raise ValueError("SimmSpline needs matching 1-D x and y with at least 2 points")
        if np.any(np.diff(x) <= 0):
            raise ValueError("SimmSpline x values must increase strictly")
        self._setup(x, y, *_fmm_coefficients(x, y))

    def to_dict(self):
        return {"type": "SimmSpline", "x": self.x.tolist(), "y": self.y.tolist()}


def _fmm_coefficients(x, y):
    """Port of OpenSim SimmSpline::calcCoefficients (FMM end conditions)."""
    n = x.size
    b = np.zeros(n)
    c = np.zeros(n)
    d = np.zeros(n)
    if n == 2:
        t = max(_TINY, x[1] - x[0])
        b[:] = (y[1] - y[0]) / t
        return b, c, d
    nm1, nm2 = n - 1, n - 2
    d[0] = max(_TINY, x[1] - x[0])
    c[1] = (y[1] - y[0]) / d[0]
    for i in range(1, nm1):
        d[i] = max(_TINY, x[i + 1] - x[i])
        b[i] = 2.0 * (d[i - 1] + d[i])
        c[i + 1] = (y[i + 1] - y[i]) / d[i]
        c[i] = c[i + 1] - c[i]
    b[0] = -d[0]
    b[nm1] = -d[nm2]
    c[0] = 0.0
    c[nm1] = 0.0
    if n > 3:
        d31 = max(_TINY, x[3] - x[1])
        d20 = max(_TINY, x[2] - x[0])
        d1 = max(_TINY, x[nm1] - x[n - 3])
        d2 = max(_TINY, x[nm2] - x[n - 4])
        d30 = max(_TINY, x[3] - x[0])
        d3 = max(_TINY, x[nm1] - x[n - 4])
        c[0] = c[2] / d31 - c[1] / d20
        c[nm1] = c[nm2] / d1 - c[n - 3] / d2
        c[0] = c[0] * d[0] * d[0] / d30
        c[nm1] = -c[nm1] * d[nm2] * d[nm2] / d3
    for i in range(1, n):
        t = d[i - 1] / b[i - 1]
        b[i] -= t * d[i - 1]
        c[i] -= t * c[i - 1]
    c[nm1] /= b[nm1]
    for j in range(nm1):
        i = nm2 - j
        c[i] = (c[i] - d[i] * c[i + 1]) / b[i]
    b[nm1] = (y[nm1] - y[nm2]) / d[nm2] + d[nm2] * (c[nm2] + 2.0 * c[nm1])
    for i in range(nm1):
        b[i] = (y[i + 1] - y[i]) / d[i] - d[i] * (c[i + 1] + 2.0 * c[i])
        d[i] = (c[i + 1] - c[i]) / d[i]
        c[i] *= 3.0
    c[nm1] *= 3.0
    d[nm1] = d[nm2]
    return b, c, d


class NaturalCubicSpline(SimmSpline):
    """OpenSim's ``NaturalCubicSpline`` as OpenSim 4.6 evaluates it: a SimmSpline.

    OpenSim 4 registers the name as an alias (``Object::renameType("NaturalCubicSpline",
    "SimmSpline")`` in RegisterTypes_osimCommon.cpp: the old class was not a natural spline), so a
    model file's NaturalCubicSpline is the Forsythe-Malcolm-Moler cubic with linear extrapolation
    (checked against OpenSim in tests/test_out_of_range_opensim.py). The kind is kept so that a
    written model says what it read."""

    kind = "NaturalCubicSpline"

    def to_dict(self):
        return {"type": "NaturalCubicSpline", "x": self.x.tolist(), "y": self.y.tolist()}


class PiecewiseLinear(Function):
    """OpenSim PiecewiseLinearFunction: linear between knots, end-segment slopes outside."""

    kind = "PiecewiseLinearFunction"

    def __init__(self, x, y):
        self.x = np.asarray(x, dtype=float)
        self.y = np.asarray(y, dtype=float)
        if self.x.size < 2:
            raise ValueError("PiecewiseLinearFunction needs at least 2 points")
        self.slopes = np.diff(self.y) / np.diff(self.x)

    def _k(self, xq):
        """Segment of each abscissa as OpenSim's binary search finds it (at an interior knot
        it may be the segment on either side, which matters to the slope there); outside the
        knots the end segments."""
        xq = np.asarray(xq, dtype=float)
        n = self.x.size
        i = np.zeros(xq.shape, dtype=int)
        j = np.full(xq.shape, n)
        k = np.zeros(xq.shape, dtype=int)
        open_ = (xq > self.x[0]) & (xq < self.x[-1])
        for _ in range(int(np.ceil(np.log2(n))) + 2):
            k = np.where(open_, (i + j) // 2, k)
            kc = np.minimum(k, n - 2)
            lower = xq < self.x[kc]
            upper = ~lower & (xq > self.x[kc + 1])
            j = np.where(open_ & lower, k, j)
            i = np.where(open_ & upper, k, i)
            open_ = open_ & (lower | upper)
        k = np.where(xq <= self.x[0], 0, np.where(xq >= self.x[-1], n - 2, k))
        return np.clip(k, 0, n - 2)

    def value(self, xq):
        xq = np.asarray(xq, dtype=float)
        k = self._k(xq)
        return self.y[k] + self.slopes[k] * (xq - self.x[k])

    def d1(self, xq):
        return self.slopes[self._k(np.asarray(xq, dtype=float))]

    def d2(self, xq):
        return np.zeros(np.shape(xq))

    def to_dict(self):
        return {"type": "PiecewiseLinearFunction", "x": self.x.tolist(), "y": self.y.tolist()}


@dataclass(frozen=True)
class Multiplier(Function):
    """OpenSim MultiplierFunction: f = scale * g(x)."""

    inner: Function
    scale: float
    kind = "MultiplierFunction"

    def value(self, x):
        return self.scale * self.inner.value(x)

    def d1(self, x):
        return self.scale * self.inner.d1(x)

    def d2(self, x):
        return self.scale * self.inner.d2(x)

    def value_d1_d2(self, x):
        v, v1, v2 = self.inner.value_d1_d2(x)
        return self.scale * v, self.scale * v1, self.scale * v2

    @property
    def is_constant(self) -> bool:
        return self.inner.is_constant

    @property
    def is_identity(self) -> bool:
        return self.scale == 1.0 and self.inner.is_identity

    def to_dict(self):
        return {"type": "MultiplierFunction", "scale": self.scale, "function": self.inner.to_dict()}


def function_from_dict(d: dict) -> Function:
    """Rebuild a function written by ``to_dict`` (the model sidecar format)."""
    t = d["type"]
    if t == "Constant":
        return Constant(float(d["value"]))
    if t == "LinearFunction":
        return Linear(float(d["coefficients"][0]), float(d["coefficients"][1]))
    if t == "PolynomialFunction":
        return Polynomial(tuple(float(c) for c in d["coefficients"]))
    if t == "SimmSpline":
        return SimmSpline(d["x"], d["y"])
    if t == "NaturalCubicSpline":
        return NaturalCubicSpline(d["x"], d["y"])
    if t == "PiecewiseLinearFunction":
        return PiecewiseLinear(d["x"], d["y"])
    if t == "MultiplierFunction":
        return Multiplier(function_from_dict(d["function"]), float(d["scale"]))
    raise ModelError(f"unknown function type {t!r} in model sidecar")
