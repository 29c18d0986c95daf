"""A straight path segment over a ``WrapCylinder``, with OpenSim's semantics, vectorized.

Follows OpenSim 4.6 ``WrapCylinder::wrapLine`` (from SIMM): the cylinder's axis is the z
axis of its frame, centred at the origin.

- An end point inside the (infinite) cylinder: ``INSIDE`` (the segment stays straight).
- No quadrant ("all"): the segment wraps only if it cuts the cylinder (its closest approach
  to the axis lies between the end points, nearer than the radius): ``MANDATORY``.
- A quadrant (e.g. "-y"): if an end point lies on the active side, the segment wraps when it
  cuts the cylinder (``MANDATORY``) or when the end points lie on opposite sides and the
  line's closest approach lies on the inactive side (``WRAPPED``, a candidate the path
  compares with its other segments); if neither end point lies on the active side the path
  is forced around the active side (``WRAPPED``).
- Of the two tangent points from each end point, OpenSim picks a pair (the closest pair, or
  by the quadrant's side), which fixes the direction of wrapping.
- No wrap either if both tangent points lie beyond the cylinder's ends (``|z| > length/2``).

Two ways to place the tangent points along the axis:

- ``exact=False``: OpenSim's closed-form construction for a path with a single wrap object
  (and no visualizer), which slides each tangent point along the axis to the plane through
  the two end points and an "apex" on the cylinder, and wraps a helix between them. It is
  not the shortest path (up to ~0.5 mm longer for muscles running along the cylinder).
- ``exact=True``: the shortest path (a helix tangent to both straight parts; straight in
  the cylinder's development). OpenSim iterates toward it, to within 0.1 degree of
  tangency, when a path has several wrap objects.

Inputs and outputs are :class:`~biomech.path.wrap_jet.Jet` values, so the tangent points and
the arc length come with their derivatives with respect to the end points.
"""
from __future__ import annotations

import numpy as np

from biomech.path import wrap_jet as jt
from biomech.path.wrap_jet import Jet

NO_WRAP, INSIDE, WRAPPED, MANDATORY = 0, 1, 2, 3
_TWO_PI = 2.0 * np.pi


def dsign(x):
    """OpenSim's DSIGN: +1 for x >= 0, else -1."""
    return np.where(np.asarray(x) >= 0.0, 1, -1)


def _contiguous(x):
    """A component of a vector Jet as contiguous arrays (the scalar arithmetic runs faster)."""
    if isinstance(x, Jet):
        return Jet(np.ascontiguousarray(x.v), None if x.d is None else np.ascontiguousarray(x.d))
    return np.ascontiguousarray(x)


def _wrap_pi(a):
    """Angle into (-pi, pi]."""
    return a - _TWO_PI * np.ceil((a - np.pi) / _TWO_PI)


def cylinder_code(p1v, p2v, r, ax, sg):
    """The code of segments p1v -> p2v (N, 3) (cylinder frame) before their tangent points are
    placed: NO_WRAP, INSIDE, WRAPPED or MANDATORY; a segment coded WRAPPED or MANDATORY here
    still does not wrap where both tangent points lie beyond the cylinder's ends."""
    rows = np.arange(r.size)
    inside = (p1v[:, 0] ** 2 + p1v[:, 1] ** 2 < r * r) | (p2v[:, 0] ** 2 + p2v[:, 1] ** 2 < r * r)

    # closest approach of the (infinite) muscle line to the axis (WrapMath::IntersectLines)
    dv = p2v - p1v
    mag1 = np.linalg.norm(dv, axis=-1)
    u = dv / np.where(mag1 > 0, mag1, 1.0)[:, None]
    denom = u[:, 0] ** 2 + u[:, 1] ** 2
    parallel = denom <= 2e-13
    s = -(p1v[:, 0] * u[:, 0] + p1v[:, 1] * u[:, 1]) / np.where(parallel, 1.0, denom)
    near12 = p1v + s[:, None] * u
    t12 = s / np.where(mag1 > 0, mag1, 1.0)
    cuts = ~parallel & (near12[:, 0] ** 2 + near12[:, 1] ** 2 < r * r) & (t12 > 0.0) & (t12 < 1.0)

    constrained = sg != 0
    d1, d2 = dsign(p1v[rows, ax]), dsign(p2v[rows, ax])
    on_side = (d1 == sg) | (d2 == sg)
    potential = (d1 != d2) & (dsign(near12[rows, ax]) != sg)
    code = np.where(constrained,
                    np.where(on_side, np.where(cuts, MANDATORY, np.where(potential, WRAPPED, NO_WRAP)), WRAPPED),
                    np.where(cuts, MANDATORY, NO_WRAP))
    return np.where(inside, INSIDE, code)


def wrap_cylinder(P1: Jet, P2: Jet, radius, half_length, quadrant_axis, quadrant_sign, exact: bool, code=None):
    """Wrap the segments P1 -> P2 (N, 3), in the cylinder frame (m), over cylinders of
    ``radius`` (N,) and half length ``half_length`` (N,), with quadrant axis (N,) int and sign
    (N,) int (0 = all).

    Returns ``code`` (N,) int (NO_WRAP, INSIDE, WRAPPED, MANDATORY) and Jets ``T1``, ``T2``
    (N, 3) (tangent points, meaningful where code >= WRAPPED) and ``arc`` (N,) m. ``code``:
    :func:`cylinder_code` of these segments if known.
    """
    r = np.asarray(radius, dtype=float)
    h = np.asarray(half_length, dtype=float)
    ax = np.asarray(quadrant_axis, dtype=int)
    sg = np.asarray(quadrant_sign, dtype=int)
    code = cylinder_code(jt.value(P1), jt.value(P2), r, ax, sg) if code is None else np.array(code)
    k = np.flatnonzero(code >= WRAPPED)
    if k.size == r.size:  # every segment may wrap
        T1, T2, arc, z_ok = _tangents(P1, P2, r, h, ax, sg, exact)
        return np.where(z_ok, code, NO_WRAP), T1, T2, arc
    # tangent points only where the segment may wrap; elsewhere they are the end points
    T1 = P1.copy() if isinstance(P1, Jet) else Jet(np.array(P1, dtype=float))
    T2 = P2.copy() if isinstance(P2, Jet) else Jet(np.array(P2, dtype=float))
    arc = jt.lift(np.zeros(r.size), P1)
    if k.size:
        t1, t2, a_, z_ok = _tangents(P1[k], P2[k], r[k], h[k], ax[k], sg[k], exact)
        T1[k], T2[k], arc[k] = t1, t2, a_
        code[k] = np.where(z_ok, code[k], NO_WRAP)
    return code, T1, T2, arc


def _tangents(P1, P2, r, h, ax, sg, exact):
    """Tangent points and arc of segments that may wrap; ``z_ok`` False where both tangent
    points lie beyond the cylinder's ends.

    The tangent points from a point at distance rho from the axis lie at angles
    alpha +/- acos(r / rho); their cosines and sines are algebraic,
    ``(r x -/+ s y, r y +/- s x) / rho^2`` with ``s = sqrt(rho^2 - r^2)`` (the tangent length), so
    no trigonometry is needed. The choices are made on values; derivatives are carried (in
    scalar components) only along the chosen branch."""
    p1v, p2v = jt.value(P1), jt.value(P2)
    constrained = sg != 0
    x1v, y1v, x2v, y2v = p1v[:, 0], p1v[:, 1], p2v[:, 0], p2v[:, 1]
    q1, q2 = x1v * x1v + y1v * y1v, x2v * x2v + y2v * y2v
    s1v, s2v = np.sqrt(np.maximum(q1 - r * r, 0.0)), np.sqrt(np.maximum(q2 - r * r, 0.0))
    # candidate radial directions (cos, sin): a = +angle, b = -angle
    c1a, n1a = (r * x1v - s1v * y1v) / q1, (r * y1v + s1v * x1v) / q1
    c1b, n1b = (r * x1v + s1v * y1v) / q1, (r * y1v - s1v * x1v) / q1
    c2a, n2a = (r * x2v - s2v * y2v) / q2, (r * y2v + s2v * x2v) / q2
    c2b, n2b = (r * x2v + s2v * y2v) / q2, (r * y2v - s2v * x2v) / q2

    # unconstrained: the pair of radial directions closest to each other
    j1, j2, j3, j4 = c1a * c2a + n1a * n2a, c1a * c2b + n1a * n2b, c1b * c2a + n1b * n2a, c1b * c2b + n1b * n2b
    pair_u = np.where((j1 > j2) & (j1 > j3) & (j1 > j4), 0,
                      np.where((j2 > j3) & (j2 > j4), 1, np.where(j3 > j4, 2, 3)))  # aa, ab, ba, bb
    # constrained: by which candidates lie on the active side
    def active(c, n_, z):
        comp = np.where(ax == 0, r * c, np.where(ax == 1, r * n_, z))
        return dsign(comp) == sg
    act1a, act1b = active(c1a, n1a, p1v[:, 2]), active(c1b, n1b, p1v[:, 2])
    act2a, act2b = active(c2a, n2a, p2v[:, 2]), active(c2b, n2b, p2v[:, 2])
    ab_far = j2 < j3  # far_side_wrap when the pair is (a, b): angle(1a, 2b) > angle(1b, 2a)
    pair_c = np.where(act1a & act1b, np.where(act2a, 2, 1),
                      np.where(act1a, 1, np.where(act1b, 2,
                                                  np.where(act2a, 2, np.where(act2b, 1, np.where(ab_far, 1, 2))))))
    far_c = np.where(pair_c == 1, ab_far, ~ab_far)
    far_c = np.where(~act1a & ~act1b & ~act2a & ~act2b, True, far_c)
    pair = np.where(constrained, pair_c, pair_u)
    far_side = constrained & far_c

    sig1 = np.where(pair <= 1, 1.0, -1.0)  # +angle (a) or -angle (b) tangent at P1
    if exact:
        # the direction of wrapping follows the tangent point at P1: the +angle one turns the
        # path about +z, whose consistent partner at P2 is the -angle one (OpenSim's pairs are
        # always consistent where it wraps)
        sig2 = -sig1
    else:
        sig2 = np.where((pair == 0) | (pair == 2), 1.0, -1.0)
    x1, y1, z1 = (_contiguous(P1[..., i]) for i in range(3))
    x2, y2, z2 = (_contiguous(P2[..., i]) for i in range(3))
    rq1, rq2 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2
    s1, s2 = jt.sqrt(rq1 - r * r), jt.sqrt(rq2 - r * r)
    c1 = (x1 * r - s1 * y1 * sig1) / rq1
    n1 = (y1 * r + s1 * x1 * sig1) / rq1
    c2 = (x2 * r - s2 * y2 * sig2) / rq2
    n2 = (y2 * r + s2 * x2 * sig2) / rq2
    if exact:
        T1, T2, arc = _geodesic(z1, z2, r, s1, s2, c1, n1, c2, n2, sig1)
    else:
        c1v, n1v, c2v, n2v = jt.value(c1), jt.value(n1), jt.value(c2), jt.value(n2)
        # OpenSim's long_wrap (constrained only): do the tangent directions point back?
        r1v = np.stack([r * c1v, r * n1v, p1v[:, 2]], axis=-1)
        r2v = np.stack([r * c2v, r * n2v, p2v[:, 2]], axis=-1)
        sum_musc = (r1v - p1v) + (r2v - p2v)
        sum_r = r1v + r2v
        sum_r[:, 2] = 0.0
        long_wrap = constrained & (np.einsum("ni,ni->n", sum_r, sum_musc) < 0.0)
        T1, T2, arc = _opensim_tangents(x1, y1, z1, x2, y2, z2, r, jt.sqrt(rq1), jt.sqrt(rq2), c1, n1, c2, n2,
                                        far_side, long_wrap)
    z1v, z2v = jt.value(T1)[:, 2], jt.value(T2)[:, 2]
    beyond = ((z1v < -h) | (z1v > h)) & ((z2v < -h) | (z2v > h))
    return T1, T2, arc, ~beyond


def _opensim_tangents(x1, y1, z1, x2, y2, z2, r, rho1, rho2, c1, s1, c2, s2, far_side, long_wrap):
    """OpenSim's single-wrap construction (WrapCylinder::wrapLine after the tangent choice,
    then _make_spiral_path without tangency adjustment), from the tangent points' radial
    directions (c, s). Scale factors that do not change a direction or a plane (OpenSim's
    intermediate normalizations) are left out."""
    z1v, z2v = jt.value(z1), jt.value(z2)
    # apex: on the cylinder, in the plane through the end points and the axis point level
    # with the point that divides P1P2 in the ratio of the end points' axis distances
    ratio = rho1 / (rho1 + rho2)
    mz = z1 + (z2 - z1) * ratio
    a1, a2 = z1 - mz, z2 - mz
    # normal of the plane through P1, P2 and the axis point; its horizontal perpendicular
    pnx = y1 * a2 - a1 * y2
    pny = a1 * x2 - x1 * a2
    vn = jt.sqrt(pnx * pnx + pny * pny)
    if np.any(jt.value(vn) <= 0):  # OpenSim's NormalizeOrZero: no apex offset if the plane is level
        vn = jt.where(jt.value(vn) > 0, vn, 1.0)
    vx, vy = -pny / vn, pnx / vn
    # the apex on the side of the muscle line's point mpt (or away from it, for a far-side wrap)
    t = jt.value(ratio)
    mx, my = jt.value(x1) + t * (jt.value(x2) - jt.value(x1)), jt.value(y1) + t * (jt.value(y2) - jt.value(y1))
    vxv, vyv = jt.value(vx), jt.value(vy)
    dist1 = (mx - r * vxv) ** 2 + (my - r * vyv) ** 2
    dist2 = (mx + r * vxv) ** 2 + (my + r * vyv) ** 2
    take1 = np.where(far_side, dist1 >= dist2, dist1 < dist2)
    sgn = np.where(take1, 1.0, -1.0) * r
    apx, apy = vx * sgn, vy * sgn
    # plane through P1, P2 and the apex: n = (P1 - apex) x (P2 - apex), n . x + d = 0
    ux, uy = x1 - apx, y1 - apy
    wx, wy = x2 - apx, y2 - apy
    nx = uy * a2 - a1 * wy
    ny = a1 * wx - ux * a2
    nz = ux * wy - uy * wx
    d = -(x1 * nx + y1 * ny + z1 * nz)
    nzv = jt.value(nz)
    nnorm = np.sqrt(jt.value(nx) ** 2 + jt.value(ny) ** 2 + nzv ** 2)
    ok = np.abs(20.0 * nzv) >= 1e-5 * nnorm  # WrapMath::IntersectLineSegPlane on r -/+ 10 along the axis
    nzs = nz if np.all(ok) else jt.where(ok, nz, 1.0)

    def slide(c, s, z_own_v):
        zp = -(d + nx * (r * c) + ny * (r * s)) / nzs
        zpv = jt.value(zp)
        tt = (zpv - (z_own_v - 10.0)) / 20.0
        hit = ok & (tt >= -1e-5) & (tt <= 1.0 + 1e-5)
        return hit, zp, zpv

    hit1, zp1, zp1v = slide(c1, s1, z1v)
    hit2, zp2, zp2v = slide(c2, s2, z2v)
    # OpenSim keeps the slid point if it is nearer (axially) to the other end point's level;
    # its test line is "p11 along p22" (p22 used as a direction): degenerate when z2 == 0
    take_r1 = hit1 & (z2v != 0.0) & ((zp1v - z2v) ** 2 < (z1v - z2v) ** 2)
    take_r2 = hit2 & (z2v != 0.0) & ((zp2v - z1v) ** 2 < (z2v - z1v) ** 2)
    zt1 = jt.where(take_r1, zp1, z1)
    zt2 = jt.where(take_r2, zp2, z2)
    T1 = jt.stack([c1 * r, s1 * r, zt1])
    T2 = jt.stack([c2 * r, s2 * r, zt2])
    # helix between the tangent points: angle between their radial directions, the long way
    # round for a long wrap
    cr = c1 * s2 - s1 * c2
    theta = jt.arctan2(cr * np.where(jt.value(cr) >= 0, 1.0, -1.0), c1 * c2 + s1 * s2)  # in [0, pi]
    if np.any(long_wrap):
        theta = jt.where(long_wrap, _TWO_PI - theta, theta)
    rt = theta * r
    dz = zt2 - zt1
    arc = jt.sqrt(rt * rt + dz * dz)
    return T1, T2, arc


def _geodesic(z1, z2, r, s1, s2, c1, n1, c2, n2, sense):
    """The shortest path turning about ``sense`` * z between the tangent points with radial
    directions (c1, n1) and (c2, n2), s1 and s2 the tangent lengths: in the cylinder's
    development it is a straight line, so the axial positions of the tangent points divide
    the end points' axial distance in proportion to the unrolled lengths."""
    theta = jt.arctan2((c1 * n2 - n1 * c2) * sense, c1 * c2 + n1 * n2)
    theta = theta + np.where(jt.value(theta) < 0, _TWO_PI, 0.0)  # turning angle in [0, 2 pi)
    rt = theta * r
    H = s1 + rt + s2
    dz = z2 - z1
    Hs = H if np.all(jt.value(H) > 0) else jt.where(jt.value(H) > 0, H, 1.0)
    zt1 = z1 + dz * s1 / Hs
    zt2 = z1 + dz * (s1 + rt) / Hs
    T1 = jt.stack([c1 * r, n1 * r, zt1])
    T2 = jt.stack([c2 * r, n2 * r, zt2])
    slope = dz / Hs
    arc = rt * jt.sqrt(1.0 + slope * slope)
    return T1, T2, arc
