"""A straight path segment over a ``WrapEllipsoid``, with OpenSim's semantics, vectorized.

Follows OpenSim 4.6 ``WrapEllipsoid::wrapLine`` (the SIMM algorithm), in the ellipsoid's
frame (centred, semi-axes ``radii`` along x, y, z), in OpenSim's normalized units
(coordinates times ``3 / sum(radii)``):

- An end point inside the ellipsoid: ``INSIDE``. The segment wraps only if it cuts the
  ellipsoid between its end points (``MANDATORY``); quadrants do not create wraps here.
- The path lies in the plane through the two end points and a surface point ``c1``:
  ``hybrid`` blends "Frans' technique" (the closest surface point to where the muscle line
  crosses the coordinate plane of the axis most parallel to it) with the "fan" (the mean
  direction from 298 points of the chord inside the ellipsoid to their closest surface
  points); ``midpoint`` uses the closest surface point to the chord's midpoint; ``axial``
  Frans' point alone. With a quadrant, a ``c1`` on the wrong side is mirrored (and, as far as
  the fan weighs in, pulled back toward the boundary plane).
- In that plane the path is the tangent from each end point to the plane's section of the
  ellipsoid, on ``c1``'s side of the muscle line, and the section's arc between the tangent
  points, the way round that OpenSim's polyline sweeps (seen from the plane's crossing of
  the axis nearest its normal), reversed if the tangents would point back (quadrant only).

Differences from OpenSim, both at the micrometre level: the tangent points are exact (OpenSim
stops its Levenberg-Marquardt iteration at a residual of 1e-4 normalized units) and the arc
length is the exact length of the section's arc (OpenSim sums chords about 1 mm long, and
uses the straight chord when the tangent points are less than 1 mm apart). Both keep the
length a smooth function of the end points.

Inputs and outputs are :class:`~biomech.path.wrap_jet.Jet` values (derivatives included).
"""
from __future__ import annotations

import numpy as np

from biomech.path import wrap_jet as jt
from biomech.path.wrap_cylinder import INSIDE, MANDATORY, NO_WRAP, dsign
from biomech.path.wrap_jet import Jet

MU_BLEND_MIN = 0.7073  # 100% fan below (OpenSim)
MU_BLEND_MAX = 0.9  # 100% Frans above
NUM_FAN_SAMPLES = 300
SV_BOUNDARY_BLEND = 0.3
ROUNDOFF = 2e-13  # OpenSim's EQUAL_WITHIN_ERROR
METHODS = {"hybrid": 0, "midpoint": 1, "axial": 2}
_GL_X, _GL_W = np.polynomial.legendre.leggauss(32)
_TWO_PI = 2.0 * np.pi


# ------------------------------------------------------------------ closest surface point
def closest_point(a: np.ndarray, y, exclude=None):
    """Closest point on the ellipsoid sum (x_i / a_i)^2 = 1 to ``y`` (..., 3) (Jet or array);
    ``a`` broadcasts against y. ``exclude`` (..., 3) bool: coordinates held at y_i (OpenSim's
    reduction to the elliptical cross-section for points on a coordinate plane).

    x_i = a_i^2 y_i / (t + a_i^2) with t the largest root of sum (a_i y_i / (t + a_i^2))^2 = 1
    (OpenSim solves the same equation in polynomial form, after Eberly, Graphics Gems IV),
    found by safeguarded Newton; derivatives by implicit differentiation at the root.
    """
    yv = jt.value(y)
    a2 = np.broadcast_to(a * a, yv.shape)
    if exclude is None:
        exclude = np.zeros(yv.shape, dtype=bool)
    ay2 = np.where(exclude, 0.0, a2 * yv * yv)
    big = np.where(exclude | (ay2 <= 0.0), np.inf, a2)
    lo = -np.min(big, axis=-1)  # t must stay above -min a_i^2 over the axes that count
    lo = np.where(np.isfinite(lo), lo, -np.min(a2, axis=-1))
    t = np.zeros(yv.shape[:-1])
    todo = np.ones(t.shape, dtype=bool)
    for _ in range(100):
        tt, a2t, ay2t, lot = t[todo], a2[todo], ay2[todo], lo[todo]
        den = tt[..., None] + a2t
        g = ay2t / (den * den)
        Sg = g.sum(-1)
        Fp = -2.0 * (g / den).sum(-1)
        # Newton on H(t) = (sum g)^(-1/2) - 1, nearly linear in t both near the pole and far out
        H = 1.0 / np.sqrt(Sg) - 1.0
        Hp = -0.5 * Fp / (Sg * np.sqrt(Sg))
        tn = tt - H / np.where(Hp > 0, Hp, 1.0)
        tn = np.where(tn <= lot, 0.5 * (lot + tt), tn)
        t[todo] = tn
        still = np.abs(tn - tt) > 1e-14 * (1.0 + np.abs(tn))
        if not np.any(still):
            break
        todo[todo] = still
    den = t[..., None] + a2
    x = np.where(exclude, yv, a2 * yv / den)
    if not isinstance(y, Jet) or y.d is None:
        return Jet(x) if isinstance(y, Jet) else x
    # implicit derivative of the root: dF/dy_i = 2 a_i^2 y_i / den_i^2, dF/dt = -2 sum a_i^2 y_i^2 / den_i^3
    Fy = np.where(exclude, 0.0, 2.0 * a2 * yv / (den * den))
    Ft = -2.0 * (ay2 / (den * den * den)).sum(-1)
    dt = -(Fy * y.d).sum(-1) / np.where(Ft < 0, Ft, -1.0)  # (k, ...)
    dx = np.where(exclude, y.d, (a2 / den) * y.d - (a2 * yv / (den * den)) * dt[..., None])
    return Jet(x, dx)


def _auto_exclude(y, radii):
    """OpenSim's findClosestPoint without a special axis: a coordinate within 2e-13 of zero
    reduces the problem to the cross-section with the smallest radii sum."""
    yv = jt.value(y)
    near = np.abs(yv) <= ROUNDOFF
    sums = radii.sum(-1, keepdims=True) - radii  # sum of the other two semi-axes
    score = np.where(near, np.broadcast_to(sums, near.shape), np.inf)
    pick = np.argmin(score, axis=-1)
    ex = np.zeros(near.shape, dtype=bool)
    np.put_along_axis(ex, pick[..., None], True, axis=-1)
    return ex & near


def _abs(x):
    return jt.where(jt.value(x) >= 0, x, -x)


# ------------------------------------------------------------------ the wrap
def wrap_ellipsoid(P1: Jet, P2: Jet, radii, quadrant_axis, quadrant_sign, method):
    """Wrap the segments P1 -> P2 (N, 3), in the ellipsoid frame (m), over ellipsoids of
    semi-axes ``radii`` (N, 3), quadrant axis/sign (N,), ``method`` (N,) int (METHODS).

    Returns ``code`` (N,) and Jets ``T1``, ``T2`` (N, 3) m and ``arc`` (N,) m.
    """
    radii = np.asarray(radii, dtype=float)
    ax = np.asarray(quadrant_axis, dtype=int)
    sg = np.asarray(quadrant_sign, dtype=int)
    method = np.asarray(method, dtype=int)
    N = radii.shape[0]
    factor = 3.0 / radii.sum(-1)
    a = radii * factor[:, None]
    p1 = P1 * factor[:, None]
    p2 = P2 * factor[:, None]
    p1v, p2v = jt.value(p1), jt.value(p2)
    p1e = np.sum((p1v / a) ** 2, -1) - 1.0
    p2e = np.sum((p2v / a) ** 2, -1) - 1.0
    inside = (p1e < -1e-4) | (p2e < -1e-4)
    n1 = p1v / np.linalg.norm(p1v, axis=-1, keepdims=True)
    n2 = p2v / np.linalg.norm(p2v, axis=-1, keepdims=True)
    collinear = np.abs(np.sum(n1 * n2, -1) - 1.0) < 1e-4
    p1p2 = p1 - p2
    f1 = p1p2 / a
    f2 = p2 / a
    aa, bb, cc = jt.dot(f1, f1), 2.0 * jt.dot(f1, f2), jt.dot(f2, f2) - 1.0
    disc = bb * bb - 4.0 * aa * cc
    discv = jt.value(disc)
    sq = jt.sqrt(jt.where(discv > 0, disc, 0.0))
    l1 = (-bb + sq) / (2.0 * aa)
    l2 = (-bb - sq) / (2.0 * aa)
    l1v, l2v = jt.value(l1), jt.value(l2)
    cuts = (discv >= 0) & (l1v > 0) & (l1v < 1) & (l2v > 0) & (l2v < 1)
    code = np.where(inside, INSIDE, np.where(collinear | ~cuts, NO_WRAP, MANDATORY))
    # the rest only where the segment wraps; elsewhere the tangent points are the end points
    T1 = P1.copy() if isinstance(P1, Jet) else jt.Jet(np.array(P1, dtype=float))
    T2 = P2.copy() if isinstance(P2, Jet) else jt.Jet(np.array(P2, dtype=float))
    arc = jt.lift(np.zeros(N), P1)
    k = np.flatnonzero(code == MANDATORY)
    if k.size:
        t1, t2, a_ = _wrap_cutting(p1[k], p2[k], p1p2[k], l1[k], l2[k], a[k], radii[k], ax[k], sg[k], method[k],
                                   factor[k])
        T1[k], T2[k], arc[k] = t1, t2, a_
    return code, T1, T2, arc


def _wrap_cutting(p1, p2, p1p2, l1, l2, a, radii, ax, sg, method, factor):
    """The wrap of segments that cut the ellipsoid (normalized units in, metres out)."""
    N = a.shape[0]
    rows = np.arange(N)
    p1v, p2v = jt.value(p1), jt.value(p2)
    r1 = p2 + p1p2 * l1.expand()
    r2 = p2 + p1p2 * l2.expand()
    r1r2 = r2 - r1

    # ---- the wrapping plane's surface point c1
    mu = _abs(jt.normalize(p1p2))
    muv = jt.value(mu)
    best = np.argmax(muv, axis=-1)  # first of equal maxima, as OpenSim
    r1r2v = jt.value(r1r2)
    tpar = (-r1) / jt.where(np.abs(r1r2v) > 0, r1r2, 1.0)  # where the chord crosses each coordinate plane
    t_b = tpar[rows, best]
    sv_frans = r1 + r1r2 * t_b.expand()
    ex = np.zeros((N, 3), dtype=bool)
    ex[rows, best] = True
    c_frans = closest_point(a, sv_frans, ex)
    mu_b = mu[rows, best]
    t_bv = jt.value(t_b)
    # fade Frans out when its crossing point nears the ends of the chord inside the ellipsoid
    s = jt.where((t_bv < 0) | (t_bv > 1), 0.0,
                 jt.where(t_bv < SV_BOUNDARY_BLEND, t_b * (1.0 / SV_BOUNDARY_BLEND),
                          jt.where(t_bv > 1 - SV_BOUNDARY_BLEND, (1.0 - t_b) * (1.0 / SV_BOUNDARY_BLEND), 1.0)))
    hybrid, midpoint, axial = method == 0, method == 1, method == 2
    fade = hybrid & (jt.value(mu_b) > MU_BLEND_MIN) & (jt.value(s) < 1.0)
    mu_b = jt.where(fade, MU_BLEND_MIN + (mu_b - MU_BLEND_MIN) * s, mu_b)
    mub = jt.value(mu_b)
    use_frans = axial | (hybrid & (mub > MU_BLEND_MIN))
    use_fan = hybrid & (mub < MU_BLEND_MAX)
    mid = r1 + r1r2 * 0.5
    c1 = jt.where(use_frans[:, None], c_frans, mid)  # placeholder where unused
    fan_weight = jt.lift(np.full(N, -np.inf), mu_b)  # OpenSim's fanWeight (-inf: fan unused)
    if np.any(use_fan):
        k = np.flatnonzero(use_fan)
        tt = np.arange(1, NUM_FAN_SAMPLES - 1) / NUM_FAN_SAMPLES
        r1k, r1r2k = r1[k], r1r2[k]
        if isinstance(r1k, Jet):
            svj = Jet(r1k.v[:, None, :] + tt[None, :, None] * r1r2k.v[:, None, :],
                      None if r1k.d is None else r1k.d[:, :, None, :] + tt[None, None, :, None] * r1r2k.d[:, :, None, :])
        else:
            svj = r1k[:, None, :] + tt[None, :, None] * r1r2k[:, None, :]
        ak = a[k][:, None, :]
        cs = closest_point(ak, svj, _auto_exclude(svj, radii[k][:, None, :]))
        blades = jt.normalize(cs - svj)
        vsum = jt.normalize(blades.sum(axis=-2))
        c0 = mid[k] + vsum
        c_fan = closest_point(a[k], c0, _auto_exclude(c0, radii[k]))
        fan_only = mub[k] <= MU_BLEND_MIN
        wj = (mu_b[k] - MU_BLEND_MIN) / (MU_BLEND_MAX - MU_BLEND_MIN)
        blend = c_frans[k] * wj.expand() + c_fan * (1.0 - wj).expand()
        c_blend = closest_point(a[k], blend, _auto_exclude(blend, radii[k]))
        c1k = jt.where(fan_only[:, None], c_fan, c_blend)
        c1[k] = c1k
        fan_weight[k] = jt.where(fan_only, 1.0, 1.0 - wj)
    if np.any(midpoint):
        k = np.flatnonzero(midpoint)
        c1[k] = closest_point(a[k], mid[k], _auto_exclude(mid[k], radii[k]))

    # ---- quadrant: mirror c1 to the active side
    if np.any(sg != 0):
        c1v = jt.value(c1)
        flip = (sg != 0) & (dsign(c1v[rows, ax]) != sg)
        if np.any(flip):
            # (OpenSim means to derive a weight where the fan was not used, but its test
            # EQUAL_WITHIN_ERROR(-inf, -inf) is false, so a Frans-only c1 is only mirrored)
            fwv = jt.value(fan_weight)
            fw = jt.where(fwv > 1.0, 1.0, jt.where(np.isfinite(fwv), fan_weight, 0.0))
            scale = jt.where(jt.value(fw) > 0, 1.0 - fw, 1.0)
            sel = np.zeros((N, 3), dtype=bool)
            sel[rows, ax] = True
            mirrored = jt.where(sel & flip[:, None], -c1 * scale.expand(), c1)
            pulled = flip & (jt.value(fw) > 0)
            if np.any(pulled):
                k = np.flatnonzero(pulled)
                mk = mirrored[k]
                mirrored[k] = closest_point(a[k], mk, _auto_exclude(mk, radii[k]))
            c1 = mirrored

    # ---- the plane through p1, p2, c1 and its section of the ellipsoid
    vs = jt.normalize(jt.cross(p1p2, p1 - c1))
    delta = jt.dot(vs, c1)  # plane: vs . x = delta
    T1, T2, arc = _planar_path(p1, p2, p1v, p2v, c1, vs, delta, a, factor, sg)
    inv = (1.0 / factor)[:, None]
    return T1 * inv, T2 * inv, arc * (1.0 / factor)


def _planar_path(p1, p2, p1v, p2v, c1, vs, delta, a, factor, sg):
    """Tangent points and arc in the plane (normalized units). The affine map x = a * y takes
    the ellipsoid to the unit sphere and the section to a circle, where tangency is simple."""
    m = vs * a  # plane normal in y-space (not unit): m . y = delta
    mv = jt.value(m)
    mm = jt.dot(m, m)
    cy = m * (delta / mm).expand()  # circle centre
    rho = jt.sqrt(jt.where(1.0 - jt.value(delta) ** 2 / jt.value(mm) > 0, 1.0 - delta * delta / mm, 1e-30))
    # in-plane orthonormal basis of y-space
    k = np.argmin(np.abs(mv), axis=-1)
    ek = np.zeros(mv.shape)
    ek[np.arange(mv.shape[0]), k] = 1.0
    f1 = jt.normalize(jt.cross(m, ek))
    f2 = jt.cross(jt.normalize(m), f1)

    def local(p):  # in-plane circle coordinates of a point (y-space, radius units)
        d = p / a - cy
        return jt.dot(d, f1) / rho, jt.dot(d, f2) / rho

    def tangent(p):
        xi, eta = local(p)
        q = jt.sqrt(xi * xi + eta * eta)
        qv = jt.value(q)
        al = jt.arctan2(eta, xi)
        be = jt.arccos(1.0 / jt.where(qv > 1.0, q, 1.0 + 1e-12))
        return al, be

    # c1's side of the muscle line, in the plane
    def side(x):
        return np.einsum("ni,ni->n", np.cross(p1v - p2v, p1v - x), jt.value(vs))

    al1, be1 = tangent(p1)
    al2, be2 = tangent(p2)
    E1 = (f1 * rho.expand()) * a  # x(phi) = a * (cy + rho (f1 cos phi + f2 sin phi))
    E2 = (f2 * rho.expand()) * a
    C = cy * a

    def X(phi):
        return C + E1 * jt.cos(phi).expand() + E2 * jt.sin(phi).expand()

    cand1 = [al1 + be1, al1 - be1]
    cand2 = [al2 + be2, al2 - be2]
    s1p = side(jt.value(X(cand1[0]))) > 0
    s2p = side(jt.value(X(cand2[0]))) > 0
    phi1 = jt.where(s1p, cand1[0], cand1[1])
    phi2 = jt.where(s2p, cand2[0], cand2[1])
    T1, T2 = X(phi1), X(phi2)
    T1v, T2v = jt.value(T1), jt.value(T2)
    # direction of the arc as OpenSim's polyline sweeps it: the short way round the point a0
    # where the plane crosses the coordinate axis most parallel to its normal
    vsv = jt.value(vs)
    imax = np.argmax(np.abs(vsv), axis=-1)
    rows = np.arange(vsv.shape[0])
    a0 = np.zeros(vsv.shape)
    a0[rows, imax] = jt.value(delta) / vsv[rows, imax]
    turn = np.einsum("ni,ni->n", np.cross(T1v - a0, T2v - a0), vsv)
    orient = np.einsum("ni,ni->n", np.cross(jt.value(E1), jt.value(E2)), vsv)  # > 0: phi turns about vs
    direction = np.where(turn * orient >= 0, 1.0, -1.0)

    def arc_for(direction):
        dphi = (phi2 - phi1) * direction
        dv = jt.value(dphi)
        span = dphi + (np.mod(dv, _TWO_PI) - dv)
        # Gauss-Legendre over the span of |x'(phi)|
        nodes = (_GL_X[None, :] + 1.0) * 0.5  # (1, G)
        phis_v = jt.value(phi1)[:, None] + direction[:, None] * jt.value(span)[:, None] * nodes
        E1v, E2v = jt.value(E1), jt.value(E2)
        spd_vec = -E1v[:, None, :] * np.sin(phis_v)[..., None] + E2v[:, None, :] * np.cos(phis_v)[..., None]
        spd = np.linalg.norm(spd_vec, axis=-1)
        length_v = 0.5 * jt.value(span) * (spd * _GL_W[None, :]).sum(-1)
        if not isinstance(span, Jet) or span.d is None:
            return Jet(length_v), span
        # derivatives (k, N): through span, phi1, E1, E2
        u = spd_vec / spd[..., None]  # unit tangent (N, G, 3)
        c, s_ = np.cos(phis_v), np.sin(phis_v)
        # d spd = u . (-dE1 sin + dE2 cos + (-E1 cos - E2 sin) dphi)
        acc = -E1v[:, None, :] * c[..., None] - E2v[:, None, :] * s_[..., None]
        dphis = phi1.d[:, :, None] + direction[None, :, None] * span.d[:, :, None] * nodes[None]
        dspd = (np.einsum("ngi,kni->kng", u * (-s_)[..., None], E1.d)
                + np.einsum("ngi,kni->kng", u * c[..., None], E2.d)
                + np.einsum("ngi,ngi->ng", u, acc)[None] * dphis)
        dlen = 0.5 * (span.d * (spd * _GL_W[None, :]).sum(-1)[None]
                      + jt.value(span)[None] * np.einsum("kng,g->kn", dspd, _GL_W))
        return Jet(length_v, dlen), span

    arc, span = arc_for(direction)
    # quadrant: if the arc would leave a tangent point heading back toward its end point
    # (OpenSim tests its first and last polyline chords, when it has more than one)
    if np.any(sg != 0):
        chord = np.linalg.norm(T1v - T2v, axis=-1) / factor
        t1dir = direction[:, None] * (-jt.value(E1) * np.sin(jt.value(phi1))[:, None]
                                      + jt.value(E2) * np.cos(jt.value(phi1))[:, None])
        t2dir = -direction[:, None] * (-jt.value(E1) * np.sin(jt.value(phi2))[:, None]
                                       + jt.value(E2) * np.cos(jt.value(phi2))[:, None])
        back = (np.einsum("ni,ni->n", p1v - T1v, t1dir) > 0) | (np.einsum("ni,ni->n", p2v - T2v, t2dir) > 0)
        far = (sg != 0) & (chord >= 0.002) & back
        if np.any(far):
            arc_far, _ = arc_for(-direction)
            arc = jt.where(far, arc_far, arc)
    return T1, T2, arc
