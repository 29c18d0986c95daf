"""Wrap surfaces against analytic geometry, their derivatives against finite differences, and
the wrapped paths' identities (moment arm = -dl/dq, speed = -R v) on arm26 and LaiArnold."""
import numpy as np
import pytest
from scipy.integrate import quad
from scipy.optimize import brentq

import biomech as bm
from biomech.errors import ModelError
from biomech.path import wrap_jet as jt
from biomech.path.continuity import check_paths, wrap_ranges
from biomech.path.wrap_cylinder import INSIDE, MANDATORY, NO_WRAP, WRAPPED, wrap_cylinder
from biomech.path.wrap_ellipsoid import wrap_ellipsoid
from biomech.path.wrap_sphere import wrap_sphere
from conftest import DATA, load

R = 0.02  # m


def cyl(P1, P2, radius=R, length=1.0, axis=0, sign=0, exact=False, deriv=False):
    P1, P2 = np.atleast_2d(P1).astype(float), np.atleast_2d(P2).astype(float)
    n = P1.shape[0]
    X = jt.seed(np.hstack([P1, P2]), 0, 6, deriv)
    return wrap_cylinder(X[:, :3], X[:, 3:], np.full(n, radius), np.full(n, length / 2), np.full(n, axis),
                         np.full(n, sign), exact)


def wrapped_length(P1, P2, T1, T2, arc):
    return np.linalg.norm(P1 - jt.value(T1), axis=-1) + jt.value(arc) + np.linalg.norm(jt.value(T2) - P2, axis=-1)


# ---------------------------------------------------------------- cylinder
@pytest.mark.parametrize("dz", [0.0, 0.03, -0.05])
def test_cylinder_half_turn_forced_by_quadrant_is_the_unrolled_straight_line(dz):
    """+x quadrant, both end points on the -x side at the cylinder's height: the path must go
    round the +x side, a half turn between the tangent points (0, +r) and (0, -r); unrolled,
    the shortest path is a straight line of horizontal length 2 s + pi r."""
    s = 0.05
    P1, P2 = np.array([-s, R, 0.01]), np.array([-s, -R, 0.01 + dz])
    code, T1, T2, arc = cyl(P1, P2, sign=1, axis=0, exact=True)
    H = 2 * s + np.pi * R
    assert code[0] == WRAPPED
    np.testing.assert_allclose(wrapped_length(P1, P2, T1, T2, arc)[0], np.hypot(H, dz), rtol=0, atol=1e-14)
    np.testing.assert_allclose(T1.v[0], [0, R, 0.01 + dz * s / H], atol=1e-14)
    np.testing.assert_allclose(T2.v[0], [0, -R, 0.01 + dz * (s + np.pi * R) / H], atol=1e-14)
    np.testing.assert_allclose(arc.v[0], np.pi * R * np.sqrt(1 + (dz / H) ** 2), atol=1e-15)
    if dz == 0.0:  # OpenSim's single-wrap construction is exact in the plane
        code, T1, T2, arc = cyl(P1, P2, sign=1, axis=0, exact=False)
        np.testing.assert_allclose(wrapped_length(P1, P2, T1, T2, arc)[0], H, atol=1e-14)


def test_cylinder_cut_by_segment_wraps_the_near_side():
    """Symmetric end points at height y0 < r: tangents plus the arc over the top."""
    d, y0 = 0.06, 0.008
    P1, P2 = np.array([-d, y0, 0.0]), np.array([d, y0, 0.0])
    rho = np.hypot(d, y0)
    a2 = np.arctan2(y0, d) + np.arccos(R / rho)  # angle of the top tangent point from P2
    expected = 2 * np.sqrt(rho ** 2 - R ** 2) + R * (np.pi - 2 * a2)
    for exact in (False, True):
        code, T1, T2, arc = cyl(P1, P2, exact=exact)
        assert code[0] == MANDATORY
        np.testing.assert_allclose(wrapped_length(P1, P2, T1, T2, arc)[0], expected, atol=1e-14)
        assert T1.v[0, 1] > 0 and T2.v[0, 1] > 0


def test_cylinder_no_wrap_when_the_line_clears_it_or_misses_its_length():
    clear = cyl([-0.06, 1.5 * R, 0.0], [0.06, 1.5 * R, 0.0])
    assert clear[0][0] == NO_WRAP
    beyond = cyl([-0.06, 0.5 * R, 0.3], [0.06, 0.5 * R, 0.3], length=0.1)  # tangent points at z = 0.3 > L/2
    assert beyond[0][0] == NO_WRAP
    inside = cyl([0.5 * R, 0.0, 0.0], [0.06, 0.0, 0.0])
    assert inside[0][0] == INSIDE


def test_cylinder_quadrant_cases():
    # both end points on the active (+x) side, the line clear of the cylinder: no wrap
    assert cyl([0.03, -0.05, 0], [0.03, 0.05, 0], sign=1)[0][0] == NO_WRAP
    # cutting on the active side: mandatory, over +x
    code, T1, T2, _ = cyl([0.01, -0.05, 0], [0.01, 0.05, 0], sign=1)
    assert code[0] == MANDATORY and T1.v[0, 0] > 0 and T2.v[0, 0] > 0
    # cutting, but both end points off the active (-x) side: forced round the -x side, a
    # candidate (WRAPPED) rather than mandatory
    code, T1, T2, _ = cyl([0.01, -0.05, 0], [0.01, 0.05, 0], sign=-1)
    assert code[0] == WRAPPED and T1.v[0, 0] < 0 and T2.v[0, 0] < 0
    # end points on opposite sides, line clear of the cylinder, its closest approach on the
    # inactive side: a candidate wrap round the active side
    code, T1, T2, _ = cyl([-0.06, -0.01, 0], [0.06, 0.07, 0], sign=-1, axis=1)
    assert code[0] == WRAPPED and T1.v[0, 1] < 0 and T2.v[0, 1] < 0


# ---------------------------------------------------------------- sphere, ellipsoid
def test_sphere_great_circle():
    d, alpha = 0.05, 1.4
    P1 = np.array([[d * np.cos(alpha), d * np.sin(alpha), 0.0]])
    P2 = np.array([[d * np.cos(alpha), -d * np.sin(alpha), 0.0]])
    beta = np.arccos(R / d)
    expected = 2 * np.sqrt(d * d - R * R) + 2 * R * (alpha - beta)
    code, T1, T2, arc = wrap_sphere(jt.Jet(P1), jt.Jet(P2), np.array([R]), np.array([0]), np.array([0]))
    assert code[0] == MANDATORY
    np.testing.assert_allclose(wrapped_length(P1, P2, T1, T2, arc)[0], expected, atol=1e-14)
    # the same segment rotated out of the z = 0 plane wraps the same way
    rot = np.array([[1, 0, 0], [0, np.cos(0.7), -np.sin(0.7)], [0, np.sin(0.7), np.cos(0.7)]])
    code, T1, T2, arc = wrap_sphere(jt.Jet(P1 @ rot.T), jt.Jet(P2 @ rot.T), np.array([R]), np.array([0]),
                                    np.array([0]))
    np.testing.assert_allclose(wrapped_length(P1 @ rot.T, P2 @ rot.T, T1, T2, arc)[0], expected, atol=1e-14)


def test_spherical_ellipsoid_equals_sphere():
    rng = np.random.default_rng(3)
    P1 = rng.normal(size=(20, 3)) * 0.02 + [0.05, 0.0, 0.0]
    P2 = rng.normal(size=(20, 3)) * 0.02 + [-0.05, 0.0, 0.0]
    n = len(P1)
    cs, S1, S2, sa = wrap_sphere(jt.Jet(P1), jt.Jet(P2), np.full(n, R), np.zeros(n, int), np.zeros(n, int))
    ce, E1, E2, ea = wrap_ellipsoid(jt.Jet(P1), jt.Jet(P2), np.full((n, 3), R), np.zeros(n, int),
                                    np.zeros(n, int), np.zeros(n, int))
    assert np.array_equal(cs == MANDATORY, ce == MANDATORY) and np.sum(cs == MANDATORY) >= 5
    ok = cs == MANDATORY
    np.testing.assert_allclose(wrapped_length(P1, P2, E1, E2, ea)[ok], wrapped_length(P1, P2, S1, S2, sa)[ok],
                               atol=1e-12)


def test_ellipsoid_in_a_principal_plane_matches_the_planar_shortest_path():
    """End points in the z = 0 plane of an ellipsoid: the wrapping plane is z = 0 and the path
    is the 2-D shortest path round the ellipse x^2/a^2 + y^2/b^2 = 1: tangent points solved
    with brentq, the arc length with quad."""
    a, b, c = 0.03, 0.018, 0.022
    P1, P2 = np.array([-0.06, 0.006, 0.0]), np.array([0.05, 0.012, 0.0])
    X = lambda t: np.array([a * np.cos(t), b * np.sin(t), 0.0])  # noqa: E731
    dX = lambda t: np.array([-a * np.sin(t), b * np.cos(t), 0.0])  # noqa: E731

    def tangency(P):  # cross(X - P, X') = 0, the root on the upper (y > 0) side
        f = lambda t: np.cross(X(t) - P, dX(t))[2]  # noqa: E731
        ts = np.linspace(0, np.pi, 2001)
        vals = [f(t) for t in ts]
        roots = [brentq(f, ts[i], ts[i + 1], xtol=1e-15) for i in range(len(ts) - 1) if vals[i] * vals[i + 1] < 0]
        return roots
    t1 = max(tangency(P1))  # the tangent point from P1 (left) nearest the top, going right
    t2 = min(tangency(P2))
    arc = quad(lambda t: np.linalg.norm(dX(t)), t2, t1, epsabs=1e-15, epsrel=1e-14)[0]
    expected = np.linalg.norm(X(t1) - P1) + arc + np.linalg.norm(P2 - X(t2))
    code, T1, T2, warc = wrap_ellipsoid(jt.Jet(P1[None]), jt.Jet(P2[None]), np.array([[a, b, c]]), np.array([0]),
                                        np.array([0]), np.array([0]))
    assert code[0] == MANDATORY
    np.testing.assert_allclose(T1.v[0], X(t1), atol=1e-12)
    np.testing.assert_allclose(T2.v[0], X(t2), atol=1e-12)
    np.testing.assert_allclose(wrapped_length(P1, P2, T1, T2, warc)[0], expected, atol=1e-12)


# ---------------------------------------------------------------- derivatives of the surfaces
def _random_cutting_segments(rng, n, scale):
    d = rng.normal(size=(n, 3))
    d /= np.linalg.norm(d, axis=1, keepdims=True)
    mid = rng.normal(size=(n, 3)) * 0.4 * scale
    return mid - 3 * scale * d, mid + 3 * scale * d


@pytest.mark.parametrize("surface", ["cylinder", "cylinder exact", "cylinder quadrant", "sphere", "ellipsoid",
                                     "ellipsoid quadrant"])
def test_surface_derivatives_match_finite_differences(surface):
    rng = np.random.default_rng(11)
    P1, P2 = _random_cutting_segments(rng, 200, R)
    n = len(P1)
    radii = np.tile([1.4 * R, R, 0.8 * R], (n, 1))
    sign = np.full(n, -1 if "quadrant" in surface else 0)

    def f(X):
        a, b = X[:, :3], X[:, 3:]
        if surface.startswith("cylinder"):
            out = wrap_cylinder(a, b, np.full(n, R), np.full(n, 1.0), np.full(n, 1), sign, "exact" in surface)
        elif surface == "sphere":
            out = wrap_sphere(a, b, np.full(n, R), np.full(n, 1), sign)
        else:
            out = wrap_ellipsoid(a, b, radii, np.full(n, 1), sign, np.zeros(n, int))
        code, T1, T2, arc = out
        return code, jt.stack([T1[:, 0], T1[:, 1], T1[:, 2], T2[:, 0], T2[:, 1], T2[:, 2], arc])

    X0 = np.hstack([P1, P2])
    code, Y = f(jt.seed(X0, 0, 6))
    ok = code >= WRAPPED
    assert ok.sum() > 50
    h = 1e-7
    fd = np.empty((6, n, 7))
    for k in range(6):
        dX = np.zeros_like(X0)
        dX[:, k] = h
        cp, Yp = f(jt.Jet(X0 + dX))
        cm, Ym = f(jt.Jet(X0 - dX))
        ok &= (cp == code) & (cm == code)
        fd[k] = (Yp.v - Ym.v) / (2 * h)
    err = np.abs(fd - Y.d)[:, ok]
    # central differences of smooth pieces: error O(h^2) plus round-off O(1e-16 / h)
    assert np.quantile(err, 0.99) < 1e-6 and err.max() < 1e-4, (err.max(), np.quantile(err, 0.99))


# ---------------------------------------------------------------- wrapped paths
def _total(model, r, q):
    """Moment arms along coupler constraints (independent coordinates), as OpenSim reports."""
    r = r.copy()
    for cp in model.couplers:
        ci, cd = model.coord_index(cp.independent), model.coord_index(cp.dependent)
        r[..., ci] += r[..., cd] * (cp.scale_factor * cp.function.d1(q[:, ci]))[:, None]
    return r


def _fd_moment_arms(model, q, h):
    dep = {c.dependent for c in model.couplers}
    ind = [c for c in range(model.nq) if model.coord_names[c] not in dep]
    fd = np.zeros((q.shape[0], model.nm, model.nq))
    same = np.ones((q.shape[0], len(model.muscles.paths.wrap_objects)), dtype=bool)
    s0 = model.muscles.paths.wrap_status(model, q)
    for c in ind:
        dq = np.zeros(model.nq)
        dq[c] = h
        qp, qm = model.apply_couplers(q + dq), model.apply_couplers(q - dq)
        fd[:, :, c] = -(bm.muscle_geometry(model, qp).lengths - bm.muscle_geometry(model, qm).lengths) / (2 * h)
        same &= (model.muscles.paths.wrap_status(model, qp) == s0) & (model.muscles.paths.wrap_status(model, qm) == s0)
    return fd, ind, same


@pytest.mark.parametrize("name, n_poses", [("arm26", 40), ("laiarnold", 12)])
def test_wrapped_moment_arms_are_minus_dl_dq_and_speeds_minus_R_v(name, n_poses):
    model = load(name)
    rng = np.random.default_rng(5)
    lo, hi = model.coord_range.T
    q = model.apply_couplers(rng.uniform(lo + 0.02 * (hi - lo), hi - 0.02 * (hi - lo), size=(n_poses, model.nq)))
    v = rng.normal(size=q.shape)
    geo = bm.muscle_geometry(model, q, v)
    np.testing.assert_allclose(geo.speeds, -np.einsum("nmc,nc->nm", geo.moment_arms, v), rtol=0, atol=1e-12)
    fd, ind, same = _fd_moment_arms(model, q, 1e-6)
    paths = model.muscles.paths
    inst_m = np.array([model.muscles.names.index(m) for m, _ in paths.wrap_objects])
    steady = np.ones((n_poses, model.nm), dtype=bool)
    for i, m in enumerate(inst_m):
        steady[:, m] &= same[:, i]
    err = np.abs(_total(model, geo.moment_arms, q) - fd)[:, :, ind].max(axis=2)
    wrapped = np.zeros(model.nm, dtype=bool)
    wrapped[inst_m] = True
    on = paths.wrap_status(model, q) >= 0
    print(f"{name}: {(~steady).sum()} (pose, muscle) entries next to a wrap transition left out; "
          f"{on.sum()} wraps active; max |r + dl/dq| {err[steady].max():.2e} m")
    assert on.sum() > n_poses  # wrapping does happen
    assert err[steady][wrapped[None].repeat(n_poses, 0)[steady]].max() < 2e-8


def test_several_wrap_objects_reach_the_locally_shortest_path(monkeypatch):
    """LaiArnold's gastrocnemii wrap two cylinders (shortest-path cylinders on such paths):
    the fixed point of the sweeps makes the length stationary in the four tangent points, each
    moved on its cylinder (angle, axial position): the taut string over both surfaces. (Not a
    minimum of this unconstrained function: moving a tangent point on along the surface lets
    the straight part cut through the cylinder, which is shorter.)"""
    from biomech.path.wrap_chains import WrapChains
    model = load("laiarnold")
    paths = model.muscles.paths
    chains = paths.wraps.chains
    seen = {}
    finish = WrapChains._finish

    def spy(self, state, frames):
        out = finish(self, state, frames)
        seen.update(Tloc=state["Tloc"].copy(), on=state["on"].copy())
        return out
    monkeypatch.setattr(WrapChains, "_finish", spy)
    rng = np.random.default_rng(8)
    lo, hi = model.coord_range.T
    q = model.apply_couplers(rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), size=(16, model.nq)))
    geo = bm.muscle_geometry(model, q)
    R_, p_, _ = paths._body_kinematics(model, model.cmap.q_pin(q))
    Rw, ow = chains.W.frames(R_, p_)
    checked = 0
    for muscle in ("gasmed_r", "gaslat_r", "gasmed_l", "gaslat_l"):
        m = model.muscles.names.index(muscle)
        insts = [i for i in range(chains.W.n) if chains.W.muscle[i] == m]
        pts = [s for s in model.muscles.specs if s.name == muscle][0].points
        for k in range(q.shape[0]):
            if not all(seen["on"][i, k] for i in insts):
                continue
            A = _ground(model, paths, pts[0], k, R_, p_)
            B = _ground(model, paths, pts[-1], k, R_, p_)
            cyls = [(Rw[i, k], ow[i, k], chains.W.radius[i]) for i in insts]
            T = seen["Tloc"][insts, k]  # (2 wraps, 2 points, 3)
            x0 = np.concatenate([[np.arctan2(t[1], t[0]), t[2]] for w in T for t in w])
            for j in (2, 6):  # the end angle continues the start angle by the turn
                x0[j] = x0[j - 2] + ((x0[j] - x0[j - 2] + np.pi) % (2 * np.pi) - np.pi)
            L0 = geo.lengths[k, m]
            order = min(((0, 1), (1, 0)), key=lambda o: abs(_chain_length(x0, o, A, B, cyls) - L0))
            assert _chain_length(x0, order, A, B, cyls) == pytest.approx(L0, abs=1e-9)
            h = 1e-6
            grad = [(_chain_length(x0 + h * e, order, A, B, cyls) - _chain_length(x0 - h * e, order, A, B, cyls))
                    / (2 * h) for e in np.eye(8)]
            # a length change of ~1 mm per unit of these coordinates would be a gradient of 1e-3
            assert np.max(np.abs(grad)) < 1e-7, (muscle, k, grad)  # converged to 1e-9 m (STATIONARY_TOLERANCE)
            checked += 1
    assert checked >= 6


def _ground(model, paths, pt, k, R_, p_):
    slot = 0 if pt.body == "ground" else 1 + model.body_names.index(pt.body)
    loc = pt.X_body_frame[:3, :3] @ pt.location + pt.X_body_frame[:3, 3]
    return R_[slot, k] @ loc + p_[slot, k]


def _chain_length(x, order, A, B, cyls):
    """Length of A -> (helix on each cylinder, in ``order``) -> B for tangent points given as
    (angle, z) pairs: x[4 w + 2 t], x[4 w + 2 t + 1] for cylinder w, point t."""
    pts = []
    for w in order:
        Rw, ow, r = cyls[w]
        for t in range(2):
            th, z = x[4 * w + 2 * t], x[4 * w + 2 * t + 1]
            pts.append(Rw @ np.array([r * np.cos(th), r * np.sin(th), z]) + ow)
    tot = np.linalg.norm(pts[0] - A) + np.linalg.norm(B - pts[-1])
    for j, w in enumerate(order):
        r = cyls[w][2]
        tot += np.hypot(r * (x[4 * w + 2] - x[4 * w]), x[4 * w + 3] - x[4 * w + 1])
        if j + 1 < len(order):
            tot += np.linalg.norm(pts[2 * j + 2] - pts[2 * j + 1])
    return tot


# ---------------------------------------------------------------- import and continuity
def test_wrap_objects_are_imported_with_their_frames():
    model = load("arm26")
    specs = {s.name: s for s in model.muscles.specs}
    w = {x.wrap_object: x for x in specs["TRIlong"].wraps}
    assert [x.wrap_object for x in specs["TRIlong"].wraps] == ["TRI", "TRIlonghh", "TRIlongglen"]
    hh = w["TRIlonghh"].surface
    assert hh.kind == "ellipsoid" and hh.body == "r_humerus" and (hh.quadrant_axis, hh.quadrant_sign) == (2, 1)
    np.testing.assert_allclose(hh.radii, [0.035, 0.02, 0.02])
    glen = w["TRIlongglen"].surface
    assert glen.kind == "cylinder" and glen.body == "base" and (glen.quadrant_axis, glen.quadrant_sign) == (0, 1)
    a, b, c = 1.37532, -0.294612, 2.43596  # xyz_body_rotation in the file
    Rx = np.array([[1, 0, 0], [0, np.cos(a), -np.sin(a)], [0, np.sin(a), np.cos(a)]])
    Ry = np.array([[np.cos(b), 0, np.sin(b)], [0, 1, 0], [-np.sin(b), 0, np.cos(b)]])
    Rz = np.array([[np.cos(c), -np.sin(c), 0], [np.sin(c), np.cos(c), 0], [0, 0, 1]])
    np.testing.assert_allclose(glen.X_body_wrap[:3, :3], Rx @ Ry @ Rz, atol=1e-12)
    np.testing.assert_allclose(glen.X_body_wrap[:3, 3], [-0.043905, -0.0039, 0.1478])
    assert (specs["BIClong"].wraps[0].range == (2, 3)) and glen.radius == 0.003 and glen.length == 0.03


GOOD = (DATA / "arm26/arm26.osim").read_text()


@pytest.mark.parametrize("mutate, message", [
    (lambda s: s.replace("<wrap_object>TRIlonghh</wrap_object>", "<wrap_object>nope</wrap_object>"), "'nope'"),
    (lambda s: s.replace("<WrapEllipsoid name=\"TRIlonghh\">", "<WrapTorus name=\"TRIlonghh\">", 1)
     .replace("</WrapEllipsoid>", "</WrapTorus>", 1), "torus"),
    (lambda s: s.replace("<quadrant>z</quadrant>", "<quadrant>up</quadrant>", 1), "<quadrant> 'up'"),
    (lambda s: s.replace("<method>hybrid</method>", "<method>magic</method>", 1), "'magic'"),
])
def test_bad_wrap_definitions_give_clear_errors(tmp_path, mutate, message):
    p = tmp_path / "bad.osim"
    p.write_text(mutate(GOOD))
    with pytest.raises(ModelError) as exc:
        bm.load_model(p)
    assert "bad.osim" in str(exc.value) and message in str(exc.value), str(exc.value)


def test_continuity_reports_wrap_transitions_with_their_jumps_and_ranges():
    """arm26's BIClong over BIClonghh (an ellipsoid): as the shoulder elevates, the path stops
    wrapping (a path point enters the ellipsoid, OpenSim's "inside" case) with a 1.7 mm drop of
    length, and later starts wrapping again with a 0.13 mm step (OpenSim 4.6 has both, at the
    same angles: 413.525 -> 411.848 mm at 0.54567 -> 0.54577 rad, 403.331 -> 403.457 mm at
    1.59067 +/- 1e-6 rad, elbow at its default). The check locates them, measures them, and
    gives the range over which the wrap is active; the numbers agree with evaluating both sides."""
    import dataclasses

    from biomech.tools.load import make_muscle_set
    full = load("arm26")
    spec = [s for s in full.muscles.specs if s.name == "BIClong"]
    params = full.muscles.params.select([full.muscles.names.index("BIClong")])
    model = dataclasses.replace(full, muscles=make_muscle_set(full, spec, params))  # BIClong alone
    jumps = check_paths(model, coordinates=["r_shoulder_elev"], n_samples=91)
    bic = sorted((j for j in jumps if j.muscle == "BIClong" and j.wrap_object == "BIClonghh"), key=lambda j: j.at)
    assert [j.cause for j in bic] == ["stops wrapping", "starts wrapping"]
    c = model.coord_index("r_shoulder_elev")
    m = model.muscles.names.index("BIClong")
    for j, (at, dl) in zip(bic, [(0.5457, -1.677e-3), (1.5907, 0.126e-3)]):
        assert j.at == pytest.approx(at, abs=2e-4)
        q = np.repeat(model.default_q()[None], 2, axis=0)
        q[:, c] = [j.at - 1e-6, j.at + 1e-6]
        g = bm.muscle_geometry(model, q)
        np.testing.assert_allclose(g.lengths[1, m] - g.lengths[0, m], j.length_jump, atol=1e-7)
        assert j.length_jump == pytest.approx(dl, abs=2e-5)
        lo, hi = j.wrap_range
        assert (hi <= j.at if j.cause == "stops wrapping" else lo >= j.at) and abs(j.at - (hi if hi <= j.at else lo)) < 0.06
    ranges = {(r.muscle, r.wrap_object): r.ranges for r in wrap_ranges(model, n_samples=91,
                                                                        coordinates=["r_shoulder_elev"])}
    assert ranges[("BIClong", "BIClonghh")][0][1] == pytest.approx(bic[0].wrap_range[1])
    assert ranges[("BIClong", "BIClonghh")][1][0] == pytest.approx(bic[1].wrap_range[0])
