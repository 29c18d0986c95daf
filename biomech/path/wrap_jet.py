"""Forward-mode derivatives of closed-form wrap geometry, vectorized.

OpenSim's wrap constructions (the cylinder's tangent-point heuristic, the ellipsoid's
wrapping plane) are not shortest paths, so the length of a wrapped path is not stationary in
its tangent points and a moment arm needs the tangent points' own motion. The surface code
is written once on :class:`Jet` values; a Jet carries an array ``v`` (shape S) and its
derivatives ``d`` (shape (k,) + S) with respect to k seed variables (here the six
coordinates of a segment's two end points in the wrap frame), so every result comes with
its exact Jacobian. With ``d is None`` the same code computes values only. The derivative
axis comes first so that every operation runs along the long (rows) axes.

Vectors are the last value axis (size 3). Only what the wrap code uses is implemented.
"""
from __future__ import annotations

import numpy as np


class Jet:
    """Value ``v`` (S) with derivatives ``d`` ((k,) + S) or ``None``."""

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
        return Jet(self.v[key], None if self.d is None else self.d[(slice(None),) + key])

    def __setitem__(self, key, value):
        if not isinstance(key, tuple):
            key = (key,)
        value = lift(value, self)
        self.v[key] = value.v
        if self.d is not None:
            self.d[(slice(None),) + key] = value.d

    def copy(self):
        return Jet(self.v.copy(), None if self.d is None else self.d.copy())

    def expand(self):
        """Append a value axis of size 1 (for broadcasting a scalar field against vectors)."""
        return Jet(self.v[..., None], None if self.d is None else self.d[..., None])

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
            if o.d is None:
                return Jet(self.v - o.v, self.d)
            return Jet(self.v - o.v, -o.d if self.d is None else self.d - o.d)
        return Jet(self.v - o, self.d)

    def __rsub__(self, o):
        return Jet(o - self.v, None if self.d is None else -self.d)

    def __mul__(self, o):
        if isinstance(o, Jet):
            if self.d is None:
                d = None if o.d is None else o.d * self.v
            else:
                d = self.d * o.v
                if o.d is not None:
                    d += o.d * self.v
            return Jet(self.v * o.v, d)
        return Jet(self.v * o, None if self.d is None else self.d * o)

    __rmul__ = __mul__

    def __truediv__(self, o):
        if isinstance(o, Jet):
            inv = 1.0 / o.v
            v = self.v * inv
            if self.d is None:
                d = None if o.d is None else o.d * (-v * inv)
            else:
                d = self.d * inv
                if o.d is not None:
                    d -= o.d * (v * inv)
            return Jet(v, d)
        return Jet(self.v / o, None if self.d is None else self.d / o)

    def __rtruediv__(self, o):
        v = o / self.v
        return Jet(v, None if self.d is None else self.d * (-v / self.v))

    def sum(self, axis=-1):
        """Sum over a value axis (negative axes count from the last value axis)."""
        ax = axis if axis >= 0 else self.v.ndim + axis
        return Jet(self.v.sum(axis=ax), None if self.d is None else self.d.sum(axis=ax + 1))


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
            return Jet(x.v, np.zeros((like.d.shape[0],) + np.shape(x.v)))
        return x
    x = np.asarray(x, dtype=float)
    if like is not None and like.d is not None:
        return Jet(x, np.zeros((like.d.shape[0],) + x.shape))
    return Jet(x)


def seed(values: np.ndarray, offset: int, k: int, with_derivatives: bool = True) -> Jet:
    """Independent variables: ``values`` (N, m) are seeds ``offset .. offset + m - 1`` of k."""
    values = np.asarray(values, dtype=float)
    if not with_derivatives:
        return Jet(values)
    n, m = values.shape
    d = np.zeros((k, n, m))
    d[offset + np.arange(m), :, np.arange(m)] = 1.0
    return Jet(values, d)


def value(x):
    return x.v if isinstance(x, Jet) else np.asarray(x)


# -------------------------------------------------------------------- elementwise
def _unary(x, f, df):
    if not isinstance(x, Jet):
        return f(np.asarray(x, dtype=float))
    v = f(x.v)
    return Jet(v, None if x.d is None else x.d * df(x.v, v))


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
    return Jet(v, _dsum(None if y.d is None else y.d * (xv / r2), None if x.d is None else x.d * (-yv / r2)))


def where(cond, a, b):
    """Elementwise choice; ``cond`` broadcasts against the value shape."""
    if not isinstance(a, Jet) and not isinstance(b, Jet):
        return np.where(cond, a, b)
    cond = np.asarray(cond)
    v = np.where(cond, value(a), value(b))
    ad = a.d if isinstance(a, Jet) else None
    bd = b.d if isinstance(b, Jet) else None
    if ad is None and bd is None:
        return Jet(v)
    nd = v.ndim
    return Jet(v, np.where(cond, 0.0 if ad is None else _dexpand(ad, nd), 0.0 if bd is None else _dexpand(bd, nd)))


def _dexpand(d, ndim):
    """Derivatives (k,) + S reshaped to broadcast against value arrays of ``ndim`` dims."""
    missing = ndim - (d.ndim - 1)
    return d.reshape(d.shape[:1] + (1,) * missing + d.shape[1:]) if missing > 0 else d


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
        d = np.cross(a.d, b.v)
    if b.d is not None:
        t = np.cross(a.v, b.d)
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
    shape = np.broadcast_shapes(*[np.shape(value(p)) for p in parts])
    v = np.stack([np.broadcast_to(value(p), shape) for p in parts], axis=-1)
    ds = [p.d for p in parts if isinstance(p, Jet) and p.d is not None]
    if not ds:
        return Jet(v)
    k = ds[0].shape[0]
    full = (k,) + shape
    if len(ds) == len(parts) and all(x.shape == full for x in ds):
        return Jet(v, np.stack(ds, axis=-1))
    d = np.zeros((k,) + shape + (len(parts),))
    for j, p in enumerate(parts):
        if isinstance(p, Jet) and p.d is not None:
            d[..., j] = _dexpand(p.d, len(shape))
    return Jet(v, d)
