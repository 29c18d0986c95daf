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

Inputs and outputs of :func:`wrap_cylinder` are :class:`~biomech.path.wrap_jet.Jet` values, so
the tangent points and the arc length come with their derivatives with respect to the end
points. The vectorized engine uses two equivalent forms on plain arrays, with the derivatives
written out (no Jets: a step is one operation on N rows, not on 6 N): :func:`opensim_length_grad`
(OpenSim's single-wrap construction and the reverse-mode gradient of the wrapped length) and
:func:`geodesic_wrap` (the shortest path and the Jacobians of its tangent points and arc).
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


def cylinder_code(p1v, p2v, r, ax, sg):
    """The code of segments p1v -> p2v (N, 3) (cylinder frame) before their tangent points are
    placed: NO_WRAP, INSIDE, WRAPPED or MANDATORY; a segment coded WRAPPED or MANDATORY here
    still does not wrap where both tangent points lie beyond the cylinder's ends."""
    x1, y1, z1 = p1v[:, 0], p1v[:, 1], p1v[:, 2]
    x2, y2, z2 = p2v[:, 0], p2v[:, 1], p2v[:, 2]
    rr = r * r
    inside = (x1 * x1 + y1 * y1 < rr) | (x2 * x2 + y2 * y2 < rr)

    # closest approach of the (infinite) muscle line to the axis (WrapMath::IntersectLines)
    dx, dy, dz = x2 - x1, y2 - y1, z2 - z1
    mag1 = np.sqrt(dx * dx + dy * dy + dz * dz)
    mag = np.where(mag1 > 0, mag1, 1.0)
    ux, uy = dx / mag, dy / mag
    denom = ux * ux + uy * uy
    parallel = denom <= 2e-13
    s = -(x1 * ux + y1 * uy) / np.where(parallel, 1.0, denom)
    nx, ny = x1 + s * ux, y1 + s * uy
    t12 = s / mag
    cuts = ~parallel & (nx * nx + ny * ny < rr) & (t12 > 0.0) & (t12 < 1.0)
    code = np.where(cuts, MANDATORY, NO_WRAP)
    constrained = sg != 0
    if np.any(constrained):
        k = np.flatnonzero(constrained)
        axk, sgk = ax[k], sg[k]
        d1 = dsign(p1v[k, axk])
        d2 = dsign(p2v[k, axk])
        near_ax = np.where(axk == 0, nx[k], np.where(axk == 1, ny[k], z1[k] + s[k] * (dz[k] / mag[k])))
        on_side = (d1 == sgk) | (d2 == sgk)
        potential = (d1 != d2) & (dsign(near_ax) != sgk)
        code[k] = np.where(on_side, np.where(cuts[k], MANDATORY, np.where(potential, WRAPPED, NO_WRAP)), WRAPPED)
    code[inside] = INSIDE
    return code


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
    sig1, sig2, far_side = _branches(p1v, p2v, r, ax, sg, exact)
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


def _branches(p1v, p2v, r, ax, sg, exact):
    """The tangent-point choice of segments p1v -> p2v (N, 3) that may wrap (values only):
    sig1, sig2 (N,) +1 for the +angle tangent point at P1, P2, -1 for the -angle one, and
    far_side (N,) bool."""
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
    pair = np.where((j1 > j2) & (j1 > j3) & (j1 > j4), 0,
                    np.where((j2 > j3) & (j2 > j4), 1, np.where(j3 > j4, 2, 3)))  # aa, ab, ba, bb
    far_side = np.zeros(pair.shape, dtype=bool)
    if np.any(constrained):
        # constrained: by which candidates lie on the active side
        k = np.flatnonzero(constrained)
        axk, sgk, rk = ax[k], sg[k], r[k]

        def active(c, n_, z):
            comp = np.where(axk == 0, rk * c[k], np.where(axk == 1, rk * n_[k], z[k]))
            return dsign(comp) == sgk
        act1a, act1b = active(c1a, n1a, p1v[:, 2]), active(c1b, n1b, p1v[:, 2])
        act2a, act2b = active(c2a, n2a, p2v[:, 2]), active(c2b, n2b, p2v[:, 2])
        ab_far = j2[k] < j3[k]  # far_side_wrap when the pair is (a, b): angle(1a, 2b) > angle(1b, 2a)
        pair_c = np.where(act1a & act1b, np.where(act2a, 2, 1),
                          np.where(act1a, 1, np.where(act1b, 2,
                                                      np.where(act2a, 2, np.where(act2b, 1, np.where(ab_far, 1, 2))))))
        pair[k] = pair_c
        if not exact:
            far_c = np.where(pair_c == 1, ab_far, ~ab_far)
            far_side[k] = np.where(~act1a & ~act1b & ~act2a & ~act2b, True, far_c)

    sig1 = np.where(pair <= 1, 1.0, -1.0)  # +angle (a) or -angle (b) tangent at P1
    if exact:
        # the direction of wrapping follows the tangent point at P1: the +angle one turns the
        # path about +z, whose consistent partner at P2 is the -angle one (OpenSim's pairs are
        # always consistent where it wraps)
        sig2 = -sig1
    else:
        sig2 = np.where((pair == 0) | (pair == 2), 1.0, -1.0)
    return sig1, sig2, far_side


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


# Over 100 lines: OpenSim's wrap construction and its hand-written reverse-mode gradient, kept side by side.
def opensim_length_grad(p1v, p2v, r, h, ax, sg, grad: bool = True):
    """OpenSim's single-wrap construction over cylinders for segments p1v -> p2v (N, 3) (cylinder
    frame, m) that may wrap (:func:`cylinder_code` WRAPPED or MANDATORY), with the gradient of
    the wrapped length ``L_w = |p1 - T1| + arc + |T2 - p2|`` with respect to (p1, p2), by
    reverse-mode differentiation of the construction written out by hand (one pass over
    arrays of N, where forward-mode :class:`~biomech.path.wrap_jet.Jet` values carry six
    derivatives through every step). The values are computed with the same operations, in
    the same order, as :func:`wrap_cylinder` with ``exact=False``.

    Returns T1, T2 (N, 3) (tangent points), arc (N,), z_ok (N,) bool (False where both tangent
    points lie beyond the cylinder's ends: no wrap), L_w (N,) m and its gradient g (N, 6)
    (dL_w/dp1, then dL_w/dp2), None without ``grad``.
    """
    constrained = sg != 0
    sig1, sig2, far_side = _branches(p1v, p2v, r, ax, sg, False)
    x1, y1, z1 = (np.ascontiguousarray(p1v[:, i]) for i in range(3))
    x2, y2, z2 = (np.ascontiguousarray(p2v[:, i]) for i in range(3))
    # ------------------------------------------------------------------ forward (values)
    rq1, rq2 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2
    rr = r * r
    s1, s2 = np.sqrt(rq1 - rr), np.sqrt(rq2 - rr)
    c1 = (x1 * r - s1 * y1 * sig1) / rq1
    n1 = (y1 * r + s1 * x1 * sig1) / rq1
    c2 = (x2 * r - s2 * y2 * sig2) / rq2
    n2 = (y2 * r + s2 * x2 * sig2) / rq2
    # OpenSim's long_wrap (constrained only): do the tangent directions point back?
    rc1, rn1, rc2, rn2 = r * c1, r * n1, r * c2, r * n2
    sx, sy = rc1 + rc2, rn1 + rn2
    long_wrap = constrained & (sx * ((rc1 - x1) + (rc2 - x2)) + sy * ((rn1 - y1) + (rn2 - y2)) < 0.0)
    rho1, rho2 = np.sqrt(rq1), np.sqrt(rq2)
    rsum = rho1 + rho2
    ratio = rho1 / rsum
    mz = z1 + (z2 - z1) * ratio
    a1, a2 = z1 - mz, z2 - mz
    pnx = y1 * a2 - a1 * y2
    pny = a1 * x2 - x1 * a2
    vn0 = np.sqrt(pnx * pnx + pny * pny)
    vpos = vn0 > 0
    vn = np.where(vpos, vn0, 1.0)
    vx, vy = -pny / vn, pnx / vn
    mx, my = x1 + ratio * (x2 - x1), y1 + ratio * (y2 - y1)
    dist1 = (mx - r * vx) ** 2 + (my - r * vy) ** 2
    dist2 = (mx + r * vx) ** 2 + (my + r * vy) ** 2
    take1 = np.where(far_side, dist1 >= dist2, dist1 < dist2)
    sgn = np.where(take1, 1.0, -1.0) * r
    apx, apy = vx * sgn, vy * sgn
    ux, uy = x1 - apx, y1 - apy
    wx, wy = x2 - apx, y2 - apy
    nx = uy * a2 - a1 * wy
    ny = a1 * wx - ux * a2
    nz = ux * wy - uy * wx
    d = -(x1 * nx + y1 * ny + z1 * nz)
    nnorm = np.sqrt(nx ** 2 + ny ** 2 + nz ** 2)
    ok = np.abs(20.0 * nz) >= 1e-5 * nnorm  # WrapMath::IntersectLineSegPlane on r -/+ 10 along the axis
    nzs = np.where(ok, nz, 1.0)
    zp1 = -(d + nx * rc1 + ny * rn1) / nzs
    zp2 = -(d + nx * rc2 + ny * rn2) / nzs
    hit1 = ok & ((zp1 - (z1 - 10.0)) / 20.0 >= -1e-5) & ((zp1 - (z1 - 10.0)) / 20.0 <= 1.0 + 1e-5)
    hit2 = ok & ((zp2 - (z2 - 10.0)) / 20.0 >= -1e-5) & ((zp2 - (z2 - 10.0)) / 20.0 <= 1.0 + 1e-5)
    take_r1 = hit1 & (z2 != 0.0) & ((zp1 - z2) ** 2 < (z1 - z2) ** 2)
    take_r2 = hit2 & (z2 != 0.0) & ((zp2 - z1) ** 2 < (z2 - z1) ** 2)
    zt1 = np.where(take_r1, zp1, z1)
    zt2 = np.where(take_r2, zp2, z2)
    cr = c1 * n2 - n1 * c2
    scr = np.where(cr >= 0, 1.0, -1.0)
    Y, X = cr * scr, c1 * c2 + n1 * n2
    theta = np.arctan2(Y, X)
    theta = np.where(long_wrap, _TWO_PI - theta, theta)
    rt = theta * r
    dz = zt2 - zt1
    arc = np.sqrt(rt * rt + dz * dz)
    T1 = np.stack([rc1, rn1, zt1], axis=-1)
    T2 = np.stack([rc2, rn2, zt2], axis=-1)
    w1 = p1v - T1
    w2 = T2 - p2v
    l1 = np.sqrt(np.einsum("ni,ni->n", w1, w1))
    l2 = np.sqrt(np.einsum("ni,ni->n", w2, w2))
    Lw = l1 + arc + l2
    beyond = ((zt1 < -h) | (zt1 > h)) & ((zt2 < -h) | (zt2 > h))
    if not grad:
        return T1, T2, arc, ~beyond, Lw, None
    # ------------------------------------------------------------------ reverse (adjoints)
    u1 = w1 / np.where(l1 > 0, l1, np.inf)[:, None]
    u2 = w2 / np.where(l2 > 0, l2, np.inf)[:, None]
    inv_arc = 1.0 / np.where(arc > 0, arc, np.inf)
    g_rt, g_dz = rt * inv_arc, dz * inv_arc
    g_zt1 = -u1[:, 2] - g_dz
    g_zt2 = u2[:, 2] + g_dz
    g_th = np.where(long_wrap, -r, r) * g_rt
    r2 = X * X + Y * Y
    r2 = np.where(r2 > 0, r2, 1.0)
    g_Y, g_X = g_th * X / r2, -g_th * Y / r2
    g_cr = g_Y * scr
    g_c1 = g_cr * n2 + g_X * c2 - u1[:, 0] * r
    g_n1 = -g_cr * c2 + g_X * n2 - u1[:, 1] * r
    g_c2 = -g_cr * n1 + g_X * c1 + u2[:, 0] * r
    g_n2 = g_cr * c1 + g_X * n1 + u2[:, 1] * r
    # tangent points slid to the plane: zp = -(d + nx r c + ny r n) / nz
    g_zp1 = np.where(take_r1, g_zt1, 0.0)
    g_zp2 = np.where(take_r2, g_zt2, 0.0)
    g_x1 = g_y1 = g_x2 = g_y2 = 0.0
    g_z1 = np.where(take_r1, 0.0, g_zt1)
    g_z2 = np.where(take_r2, 0.0, g_zt2)
    if np.any(take_r1 | take_r2):
        q1_, q2_ = -g_zp1 / nzs, -g_zp2 / nzs
        g_d = q1_ + q2_
        g_nx = q1_ * rc1 + q2_ * rc2
        g_ny = q1_ * rn1 + q2_ * rn2
        g_nz = q1_ * zp1 + q2_ * zp2
        g_c1 = g_c1 + q1_ * nx * r
        g_n1 = g_n1 + q1_ * ny * r
        g_c2 = g_c2 + q2_ * nx * r
        g_n2 = g_n2 + q2_ * ny * r
        # d = -(x1 nx + y1 ny + z1 nz)
        g_x1 = -g_d * nx
        g_y1 = -g_d * ny
        g_z1 = g_z1 - g_d * nz
        g_nx = g_nx - g_d * x1
        g_ny = g_ny - g_d * y1
        g_nz = g_nz - g_d * z1
        # nx = uy a2 - a1 wy, ny = a1 wx - ux a2, nz = ux wy - uy wx
        g_ux = -g_ny * a2 + g_nz * wy
        g_uy = g_nx * a2 - g_nz * wx
        g_wx = g_ny * a1 - g_nz * uy
        g_wy = -g_nx * a1 + g_nz * ux
        g_a1 = -g_nx * wy + g_ny * wx
        g_a2 = g_nx * uy - g_ny * ux
        # u = P1 - apex, w = P2 - apex; apex = sgn (vx, vy)
        g_x1 = g_x1 + g_ux
        g_y1 = g_y1 + g_uy
        g_x2 = g_wx
        g_y2 = g_wy
        g_vx = -(g_ux + g_wx) * sgn
        g_vy = -(g_uy + g_wy) * sgn
        # vx = -pny / vn, vy = pnx / vn, vn = |(pnx, pny)| (constant 1 where zero)
        g_pny = -g_vx / vn
        g_pnx = g_vy / vn
        g_vn = np.where(vpos, (g_vx * pny - g_vy * pnx) / (vn * vn), 0.0)
        g_pnx = g_pnx + g_vn * pnx / vn
        g_pny = g_pny + g_vn * pny / vn
        # pnx = y1 a2 - a1 y2, pny = a1 x2 - x1 a2
        g_y1 = g_y1 + g_pnx * a2
        g_y2 = g_y2 - g_pnx * a1
        g_x2 = g_x2 + g_pny * a1
        g_x1 = g_x1 - g_pny * a2
        g_a1 = g_a1 - g_pnx * y2 + g_pny * x2
        g_a2 = g_a2 + g_pnx * y1 - g_pny * x1
        # a = z - mz, mz = z1 + (z2 - z1) ratio, ratio = rho1 / (rho1 + rho2)
        g_mz = -(g_a1 + g_a2)
        g_z1 = g_z1 + g_a1 + g_mz * (1.0 - ratio)
        g_z2 = g_z2 + g_a2 + g_mz * ratio
        g_ratio = g_mz * (z2 - z1)
        rs2 = rsum * rsum
        g_rq1 = g_ratio * rho2 / rs2 * (0.5 / rho1)
        g_rq2 = -g_ratio * rho1 / rs2 * (0.5 / rho2)
    else:
        g_rq1 = g_rq2 = 0.0
    # c = (x r - s y sig) / rq, n = (y r + s x sig) / rq, s = sqrt(rq - r^2), rq = x^2 + y^2
    def radial(g_c, g_n, x, y, s, c, n, rq, sig, g_rq):
        g_x = (g_c * r + g_n * s * sig) / rq
        g_y = (g_n * r - g_c * s * sig) / rq
        g_s = (g_n * x - g_c * y) * sig / rq
        g_rq = g_rq - (g_c * c + g_n * n) / rq + g_s * (0.5 / np.where(s > 0, s, np.inf))
        return g_x + 2.0 * x * g_rq, g_y + 2.0 * y * g_rq
    gx1, gy1 = radial(g_c1, g_n1, x1, y1, s1, c1, n1, rq1, sig1, g_rq1)
    gx2, gy2 = radial(g_c2, g_n2, x2, y2, s2, c2, n2, rq2, sig2, g_rq2)
    g = np.empty((x1.size, 6))
    g[:, 0] = gx1 + g_x1 + u1[:, 0]
    g[:, 1] = gy1 + g_y1 + u1[:, 1]
    g[:, 2] = g_z1 + u1[:, 2]
    g[:, 3] = gx2 + g_x2 - u2[:, 0]
    g[:, 4] = gy2 + g_y2 - u2[:, 1]
    g[:, 5] = g_z2 - u2[:, 2]
    return T1, T2, arc, ~beyond, Lw, g


# Over 100 lines: the tangent-point construction and its closed-form Jacobians, kept side by side.
def geodesic_wrap(p1v, p2v, r, h, ax, sg, code=None, with_d=False):
    """The shortest-path wrap (``exact=True`` of :func:`wrap_cylinder`) of segments p1v -> p2v
    (N, 3) (cylinder frame, m) on plain arrays, with the Jacobians of the tangent points and
    the arc with respect to (p1, p2) written out (the tangent points' angles
    ``phi = atan2(y, x) +/- acos(r / rho)`` and tangent lengths have closed-form derivatives,
    and the axial placement is a ratio of unrolled lengths), instead of carried by
    :class:`~biomech.path.wrap_jet.Jet` values. Same values and derivatives as
    :func:`wrap_cylinder` with seeded inputs: where a segment does not wrap (code below
    WRAPPED) the tangent points are the end points and the arc is zero.

    Returns code (N,), T1, T2 (N, 3), arc (N,) and, with ``with_d``, T1d, T2d (6, N, 3) and
    arcd (6, N) (derivatives with respect to (p1, p2)), else None for those.
    """
    code = cylinder_code(p1v, p2v, r, ax, sg) if code is None else np.array(code)
    N = code.size
    T1, T2, arc = p1v.astype(float, copy=True), p2v.astype(float, copy=True), np.zeros(N)
    T1d = T2d = arcd = None
    if with_d:
        T1d, T2d, arcd = np.zeros((6, N, 3)), np.zeros((6, N, 3)), np.zeros((6, N))
        T1d[0, :, 0] = T1d[1, :, 1] = T1d[2, :, 2] = 1.0
        T2d[3, :, 0] = T2d[4, :, 1] = T2d[5, :, 2] = 1.0
    k = np.flatnonzero(code >= WRAPPED)
    if k.size == 0:
        return code, T1, T2, arc, T1d, T2d, arcd
    full = k.size == N
    if full:
        a, b, rk, hk = p1v, p2v, r, h
        sig1, _, _ = _branches(a, b, r, ax, sg, True)
    else:
        a, b, rk, hk = p1v[k], p2v[k], r[k], h[k]
        sig1, _, _ = _branches(a, b, rk, ax[k], sg[k], True)
    sig2 = -sig1
    x1, y1, z1 = (np.ascontiguousarray(a[:, i]) for i in range(3))
    x2, y2, z2 = (np.ascontiguousarray(b[:, i]) for i in range(3))
    r = rk
    rq1, rq2 = x1 * x1 + y1 * y1, x2 * x2 + y2 * y2
    s1, s2 = np.sqrt(rq1 - r * r), np.sqrt(rq2 - r * r)
    c1 = (x1 * r - s1 * y1 * sig1) / rq1
    n1 = (y1 * r + s1 * x1 * sig1) / rq1
    c2 = (x2 * r - s2 * y2 * sig2) / rq2
    n2 = (y2 * r + s2 * x2 * sig2) / rq2
    theta = np.arctan2((c1 * n2 - n1 * c2) * sig1, c1 * c2 + n1 * n2)
    theta = theta + np.where(theta < 0, _TWO_PI, 0.0)  # turning angle in [0, 2 pi)
    rt = theta * r
    H = s1 + rt + s2
    dz = z2 - z1
    Hpos = H > 0
    Hs = np.where(Hpos, H, 1.0)
    zt1 = z1 + dz * s1 / Hs
    zt2 = z1 + dz * (s1 + rt) / Hs
    slope = dz / Hs
    sq = np.sqrt(1.0 + slope * slope)
    arck = rt * sq
    t1 = np.stack([c1 * r, n1 * r, zt1], axis=-1)
    t2 = np.stack([c2 * r, n2 * r, zt2], axis=-1)
    beyond = ((zt1 < -hk) | (zt1 > hk)) & ((zt2 < -hk) | (zt2 > hk))
    if full:
        T1, T2, arc = t1, t2, arck
        code = np.where(beyond, NO_WRAP, code)
    else:
        T1[k], T2[k], arc[k] = t1, t2, arck
        code[k] = np.where(beyond, NO_WRAP, code[k])
    if not with_d:
        return code, T1, T2, arc, None, None, None
    # d phi / d(x, y) of each tangent point's angle, d s / d(x, y) of its tangent length
    inv_s1 = 1.0 / np.where(s1 > 0, s1, np.inf)
    inv_s2 = 1.0 / np.where(s2 > 0, s2, np.inf)
    p1x, p1y = (-y1 + sig1 * r * x1 * inv_s1) / rq1, (x1 + sig1 * r * y1 * inv_s1) / rq1
    p2x, p2y = (-y2 + sig2 * r * x2 * inv_s2) / rq2, (x2 + sig2 * r * y2 * inv_s2) / rq2
    nk = x1.size
    ds1 = np.zeros((6, nk))
    ds1[0], ds1[1] = x1 * inv_s1, y1 * inv_s1
    dst = ds1.copy()  # d(s1 + r theta)
    dth = np.zeros((6, nk))
    dth[0], dth[1], dth[3], dth[4] = -sig1 * p1x, -sig1 * p1y, sig1 * p2x, sig1 * p2y
    dst += r * dth
    dH = dst.copy()
    dH[3] += x2 * inv_s2
    dH[4] += y2 * inv_s2
    dH *= Hpos
    iH = 1.0 / Hs
    A = dz * iH
    f1, f2 = s1 * iH, (s1 + rt) * iH
    dzt1 = ds1 * A - dH * (A * f1)
    dzt1[2] += 1.0 - f1
    dzt1[5] += f1
    dzt2 = dst * A - dH * (A * f2)
    dzt2[2] += 1.0 - f2
    dzt2[5] += f2
    dslope = dH * (-A * iH)
    dslope[2] -= iH
    dslope[5] += iH
    darc = dth * (r * sq) + dslope * (rt * slope / sq)
    d1 = np.zeros((6, nk, 3))
    d2 = np.zeros((6, nk, 3))
    d1[0, :, 0], d1[1, :, 0] = -r * n1 * p1x, -r * n1 * p1y
    d1[0, :, 1], d1[1, :, 1] = r * c1 * p1x, r * c1 * p1y
    d1[:, :, 2] = dzt1
    d2[3, :, 0], d2[4, :, 0] = -r * n2 * p2x, -r * n2 * p2y
    d2[3, :, 1], d2[4, :, 1] = r * c2 * p2x, r * c2 * p2y
    d2[:, :, 2] = dzt2
    if full:
        return code, T1, T2, arc, d1, d2, darc
    T1d[:, k], T2d[:, k], arcd[:, k] = d1, d2, darc
    return code, T1, T2, arc, T1d, T2d, arcd
