"""Forward-mode derivatives of closed-form wrap geometry, vectorized.

OpenSim's wrap constructions (the cylinder's tangent-point heuristic, the ellipsoid's
wrapping plane) are not shortest paths, so the length of a wrapped path is not stationary in
its tangent points and a moment arm needs the tangent points' own motion. The surface code
is written once on :class:`Jet` values; a Jet carries an array ``v`` (shape S) and its
derivatives ``d`` (shape S + (k,)) with respect to k seed variables (here the six
coordinates of a segment's two end points in the wrap frame), so every result comes with
its exact Jacobian. With ``d is None`` the same code computes values only.

Vectors are the last value axis (size 3). Only what the wrap code uses is implemented.
"""
from __future__ import annotations

import numpy as np


class Jet:
    """Value ``v`` (S) with derivatives ``d`` (S + (k,)) or ``None``."""

    __slots__ = ("v", "d")
    __array_priority__ = 1000  # ndarray (op) Jet -> Jet's reflected operator

    def __init__(self, v, d=None):
        self.v = v
        self.d = d

    # ---------------------------------------------------------------- structure
    @property
    def shape(self):
        return self.v.shape

    def __getitem__(self, key):
        if not isinstance(key, tuple):
            key = (key,)
        return Jet(self.v[key], None if self.d is None else self.d[key + (slice(None),)])

    def __setitem__(self, key, value):
        if not isinstance(key, tuple):
            key = (key,)
        value = lift(value, self)
        self.v[key] = value.v
        if self.d is not None:
            self.d[key + (slice(None),)] = value.d

    def copy(self):
        return Jet(self.v.copy(), None if self.d is None else self.d.copy())

    def expand(self):
        """Append a value axis of size 1 (for broadcasting a scalar field against vectors)."""
        return Jet(self.v[..., None], None if self.d is None else self.d[..., None, :])

    # ---------------------------------------------------------------- arithmetic
    def __neg__(self):
        return Jet(-self.v, None if self.d is None else -self.d)

    def __add__(self, o):
        if isinstance(o, Jet):
            return Jet(self.v + o.v, _dsum(self.d, o.d))
        return Jet(self.v + o, self.d)

    __radd__ = __add__

    def __sub__(self, o):
        if isinstance(o, Jet):
            return Jet(self.v - o.v, _dsum(self.d, None if o.d is None else -o.d))
        return Jet(self.v - o, self.d)

    def __rsub__(self, o):
        return Jet(o - self.v, None if self.d is None else -self.d)

    def __mul__(self, o):
        if isinstance(o, Jet):
            d = _dsum(None if self.d is None else self.d * np.asarray(o.v)[..., None],
                      None if o.d is None else o.d * np.asarray(self.v)[..., None])
            return Jet(self.v * o.v, d)
        o = np.asarray(o)
        return Jet(self.v * o, None if self.d is None else self.d * o[..., None])

    __rmul__ = __mul__

    def __truediv__(self, o):
        if isinstance(o, Jet):
            inv = 1.0 / o.v
            v = self.v * inv
            d = _dsum(None if self.d is None else self.d * inv[..., None],
                      None if o.d is None else -o.d * (v * inv)[..., None])
            return Jet(v, d)
        o = np.asarray(o)
        return Jet(self.v / o, None if self.d is None else self.d / o[..., None])

    def __rtruediv__(self, o):
        v = o / self.v
        return Jet(v, None if self.d is None else -self.d * (v / self.v)[..., None])

    def sum(self, axis=-1):
        """Sum over a value axis (negative axes count from the last value axis)."""
        ax = axis if axis >= 0 else self.v.ndim + axis
        return Jet(self.v.sum(axis=ax), None if self.d is None else self.d.sum(axis=ax))


def _dsum(a, b):
    if a is None:
        return b
    if b is None:
        return a
    return a + b


def lift(x, like: Jet | None = None) -> Jet:
    """``x`` as a Jet (constants get zero derivatives when ``like`` carries derivatives)."""
    if isinstance(x, Jet):
        if x.d is None and like is not None and like.d is not None:
            return Jet(x.v, np.zeros(np.shape(x.v) + (like.d.shape[-1],)))
        return x
    x = np.asarray(x, dtype=float)
    if like is not None and like.d is not None:
        return Jet(x, np.zeros(x.shape + (like.d.shape[-1],)))
    return Jet(x)


def seed(values: np.ndarray, offset: int, k: int, with_derivatives: bool = True) -> Jet:
    """Independent variables: ``values`` (N, m) are seeds ``offset .. offset + m - 1`` of k."""
    values = np.asarray(values, dtype=float)
    if not with_derivatives:
        return Jet(values)
    n, m = values.shape
    d = np.zeros((n, m, k))
    d[:, np.arange(m), offset + np.arange(m)] = 1.0
    return Jet(values, d)


def value(x):
    return x.v if isinstance(x, Jet) else np.asarray(x)


# -------------------------------------------------------------------- elementwise
def _unary(x, f, df):
    if not isinstance(x, Jet):
        return f(np.asarray(x, dtype=float))
    v = f(x.v)
    return Jet(v, None if x.d is None else x.d * df(x.v, v)[..., None])


def sqrt(x):
    return _unary(x, np.sqrt, lambda u, v: 0.5 / np.where(v > 0, v, np.inf))


def sin(x):
    return _unary(x, np.sin, lambda u, v: np.cos(u))


def cos(x):
    return _unary(x, np.cos, lambda u, v: -np.sin(u))


def arccos(x):
    """acos with the argument clipped to [-1, 1] (the derivative is 0 where clipped)."""
    def f(u):
        return np.arccos(np.clip(u, -1.0, 1.0))

    def df(u, v):
        s = 1.0 - u * u
        return np.where(s > 0, -1.0 / np.sqrt(np.where(s > 0, s, 1.0)), 0.0)
    return _unary(x, f, df)


def arctan2(y, x):
    yv, xv = value(y), value(x)
    v = np.arctan2(yv, xv)
    if not (isinstance(y, Jet) and y.d is not None) and not (isinstance(x, Jet) and x.d is not None):
        return Jet(v) if isinstance(y, Jet) or isinstance(x, Jet) else v
    r2 = xv * xv + yv * yv
    r2 = np.where(r2 > 0, r2, 1.0)
    y, x = lift(y, x if isinstance(x, Jet) else None), lift(x, y if isinstance(y, Jet) else None)
    return Jet(v, _dsum(None if y.d is None else y.d * (xv / r2)[..., None],
                        None if x.d is None else -x.d * (yv / r2)[..., None]))


def where(cond, a, b):
    """Elementwise choice; ``cond`` broadcasts against the value shape."""
    if not isinstance(a, Jet) and not isinstance(b, Jet):
        return np.where(cond, a, b)
    like = a if isinstance(a, Jet) and a.d is not None else (b if isinstance(b, Jet) else None)
    a, b = lift(a, like), lift(b, like)
    cond = np.asarray(cond)
    v = np.where(cond, a.v, b.v)
    if a.d is None and b.d is None:
        return Jet(v)
    shape = np.broadcast_shapes(a.v.shape, b.v.shape, cond.shape)
    ad = np.broadcast_to(a.d, shape + a.d.shape[-1:]) if a.d is not None else 0.0
    bd = np.broadcast_to(b.d, shape + b.d.shape[-1:]) if b.d is not None else 0.0
    return Jet(v, np.where(cond[..., None], ad, bd))


# -------------------------------------------------------------------- vectors (last axis)
def dot(a, b):
    if isinstance(a, Jet) or isinstance(b, Jet):
        return (a * b).sum(-1)
    return np.einsum("...i,...i->...", a, b)


def cross(a, b):
    if not isinstance(a, Jet) and not isinstance(b, Jet):
        return np.cross(a, b)
    like = a if isinstance(a, Jet) else b
    a, b = lift(a, like), lift(b, like)
    v = np.cross(a.v, b.v)
    d = None
    if a.d is not None:
        d = np.cross(a.d, np.asarray(b.v)[..., None], axisa=-2, axisb=-2, axisc=-2)
    if b.d is not None:
        t = np.cross(np.asarray(a.v)[..., None], b.d, axisa=-2, axisb=-2, axisc=-2)
        d = t if d is None else d + t
    return Jet(v, d)


def norm(a):
    return sqrt(dot(a, a))


def normalize(a):
    """a / |a| (a zero vector stays zero, as OpenSim's ``NormalizeOrZero``)."""
    n = norm(a)
    nv = value(n)
    safe = where(nv > 0, n, 1.0)
    if isinstance(a, Jet):
        return a / safe.expand()
    return a / np.asarray(safe)[..., None]


def stack(parts, axis=-1):
    """Stack scalar fields into vectors along a new last value axis."""
    if not any(isinstance(p, Jet) for p in parts):
        return np.stack([np.asarray(p, dtype=float) for p in parts], axis=-1)
    like = next(p for p in parts if isinstance(p, Jet) and p.d is not None) if any(
        isinstance(p, Jet) and p.d is not None for p in parts) else None
    parts = [lift(p, like) for p in parts]
    shape = np.broadcast_shapes(*[p.v.shape for p in parts])
    v = np.stack([np.broadcast_to(p.v, shape) for p in parts], axis=-1)
    if like is None:
        return Jet(v)
    k = like.d.shape[-1]
    d = np.stack([np.broadcast_to(p.d, shape + (k,)) for p in parts], axis=-2)
    return Jet(v, d)
