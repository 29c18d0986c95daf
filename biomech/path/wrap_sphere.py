"""A straight path segment over a ``WrapSphere``, with OpenSim's semantics, vectorized.

Follows OpenSim 4.6 ``WrapSphere::wrapLine`` in the sphere's frame (centred at the origin):

- An end point inside the sphere: ``INSIDE``. Otherwise the segment wraps only if it cuts
  the sphere between its end points.
- The path is a great circle arc in the plane of the end points and the centre, between the
  tangent points from each end point: the pair nearest each other (``MANDATORY``).
- With a quadrant: if an end point is on the active side the wrap is ``MANDATORY`` (the
  segment cuts the sphere); if an end point is off the active side the tangent points are
  chosen toward the centre and mirrored to the active side if needed (``WRAPPED`` when no
  end point is on the active side), and the wrap goes the long way round when the tangent
  directions point back.

Difference from OpenSim: a long-way ("far side") wrap has length r (2 pi - angle); OpenSim
4.6 stores -r (2 pi - angle) (a sign slip that shortens the path).
"""
from __future__ import annotations

import numpy as np

from biomech.path import wrap_jet as jt
from biomech.path.wrap_cylinder import INSIDE, MANDATORY, NO_WRAP, WRAPPED, dsign
from biomech.path.wrap_jet import Jet

_TWO_PI = 2.0 * np.pi


def wrap_sphere(P1: Jet, P2: Jet, radius, quadrant_axis, quadrant_sign):
    """Wrap the segments P1 -> P2 (N, 3), in the sphere frame (m), over spheres of ``radius``
    (N,), quadrant axis/sign (N,). Returns ``code`` (N,), Jets ``T1``, ``T2`` (N, 3), ``arc`` (N,)."""
    r = np.asarray(radius, dtype=float)
    ax = np.asarray(quadrant_axis, dtype=int)
    sg = np.asarray(quadrant_sign, dtype=int)
    rows = np.arange(r.size)
    p1v, p2v = jt.value(P1), jt.value(P2)
    d1, d2 = jt.norm(P1), jt.norm(P2)
    d1v, d2v = jt.value(d1), jt.value(d2)
    inside = (d1v < r) | (d2v < r)
    ri = p1v - p2v
    A = np.sum(ri * ri, -1)
    B = 2.0 * np.sum(p2v * ri, -1)
    C = np.sum(p2v * p2v, -1) - r * r
    disc = B * B - 4 * A * C
    sq = np.sqrt(np.where(disc > 0, disc, 0.0))
    l1, l2 = (-B + sq) / (2 * A), (-B - sq) / (2 * A)
    cuts = (disc >= 0) & (l1 > 0) & (l1 < 1) & (l2 > 0) & (l2 < 1) & (l1 >= l2)
    code = np.where(inside, INSIDE, np.where(cuts, MANDATORY, NO_WRAP))

    # plane of the great circle; tangent point candidates from each end point
    u12 = jt.normalize(P1 - P2)
    n = jt.normalize(jt.cross(u12, jt.normalize(P2)))
    # (OpenSim reuses the previous pose's points when the line passes within 1e-5 of the
    # centre; any plane through the line is then as good, the one above stays defined)

    def candidates(P, dist):
        y = -P / dist.expand()
        z = jt.cross(n, y)
        dd = jt.where(jt.value(dist) > r, dist, r * (1 + 1e-12))
        sa = r / dd  # sin of the half angle seen from the point
        ca = jt.sqrt(1.0 - sa * sa)
        tl = (dd * ca).expand()  # tangent length
        return P + (y * ca.expand() - z * sa.expand()) * tl, P + (y * ca.expand() + z * sa.expand()) * tl

    r1a, r1b = candidates(P1, d1)
    r2a, r2b = candidates(P2, d2)
    ua, ub, va, vb = (jt.value(x) / np.linalg.norm(jt.value(x), axis=-1, keepdims=True) for x in (r1a, r1b, r2a, r2b))
    j1, j2, j3, j4 = (np.sum(x * y, -1) for x, y in ((ua, va), (ua, vb), (ub, va), (ub, vb)))
    pick1a = ((j1 > j2) & (j1 > j3) & (j1 > j4)) | (~((j1 > j2) & (j1 > j3) & (j1 > j4)) & (j2 > j3) & (j2 > j4))
    pick2a = ((j1 > j2) & (j1 > j3) & (j1 > j4)) | (~((j1 > j2) & (j1 > j3) & (j1 > j4)) & ~((j2 > j3) & (j2 > j4))
                                                     & (j3 > j4))
    far = np.zeros(r.size, dtype=bool)
    s1, s2 = dsign(p1v[rows, ax]), dsign(p2v[rows, ax])
    constrained = sg != 0
    on_side = constrained & ((s1 == sg) | (s2 == sg))
    # a segment that cuts the sphere is mandatory when an end point is on the active side;
    # with neither on it, the wrap is forced round the active side
    code = np.where(constrained & ~on_side & (code == MANDATORY), WRAPPED, code)
    off = constrained & ((s1 != sg) | (s2 != sg))
    if np.any(off):
        m = -(p1v + p2v)
        m = m / np.linalg.norm(m, axis=-1, keepdims=True)
        c1a = np.sum(ua * m, -1) > np.sum(ub * m, -1)
        c2a = np.sum(va * m, -1) > np.sum(vb * m, -1)
        r1c = np.where(c1a[:, None], jt.value(r1a), jt.value(r1b))
        r2c = np.where(c2a[:, None], jt.value(r2a), jt.value(r2b))
        wrapaxis = np.zeros((r.size, 3))
        wrapaxis[rows, ax] = sg
        flipc = np.sum(((r1c - p1v) + (r2c - p2v)) * wrapaxis, -1) < 0
        c1a = np.where(flipc, ~c1a, c1a)
        c2a = np.where(flipc, ~c2a, c2a)
        pick1a = np.where(off, c1a, pick1a)
        pick2a = np.where(off, c2a, pick2a)
        r1c = np.where(c1a[:, None], jt.value(r1a), jt.value(r1b))
        r2c = np.where(c2a[:, None], jt.value(r2a), jt.value(r2b))
        sum_musc = (r1c - p1v) + (r2c - p2v)
        far = off & (np.sum((r1c + r2c) * sum_musc, -1) < 0)
    T1 = jt.where(pick1a[:, None], r1a, r1b)
    T2 = jt.where(pick2a[:, None], r2a, r2b)
    c = jt.dot(T1, T2) / (r * r)
    angle = jt.arccos(c)
    angle = jt.where(far, _TWO_PI - angle, angle)
    return code, T1, T2, angle * r
