"""The wrap objects of the wrapped paths of a model, as arrays: one row per (path, PathWrap).

Shared by :mod:`biomech.path.wrap_single` (paths with one wrap object) and
:mod:`biomech.path.wrap_chains` (paths with several): surface parameters, the wrap frame in
its body, the point range, and one vectorized call that wraps segments over any mix of
surfaces (:meth:`WrapInstances.solve`).
"""
from __future__ import annotations

import numpy as np

from biomech.path import wrap_jet as jt
from biomech.path.wrap_cylinder import (NO_WRAP, WRAPPED, cylinder_code, geodesic_wrap, opensim_length_grad,
                                        wrap_cylinder)
from biomech.path.wrap_ellipsoid import METHODS, wrap_ellipsoid
from biomech.path.wrap_sphere import wrap_sphere

KINDS = {"cylinder": 0, "sphere": 1, "ellipsoid": 2}
#: rows per chunk in :meth:`WrapInstances.solve` (values only / with derivatives)
CHUNK = 4096
CHUNK_D = 2048


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b for (..., 3) arrays (``np.cross`` has a high fixed cost on small stacks)."""
    a0, a1, a2 = a[..., 0], a[..., 1], a[..., 2]
    b0, b1, b2 = b[..., 0], b[..., 1], b[..., 2]
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    np.subtract(a1 * b2, a2 * b1, out=out[..., 0])
    np.subtract(a2 * b0, a0 * b2, out=out[..., 1])
    np.subtract(a0 * b1, a1 * b0, out=out[..., 2])
    return out


class WrapInstances:
    """``paths``: the model's path specs; ``rows``: the indices of the paths to compile (each
    with at least one wrap); ``body_slot``: body name -> body slot (0 = ground).

    Per instance i: ``muscle[i]`` (path index), ``pos[i]`` (position in its PathWrapSet),
    surface ``kind``, ``radius``, ``half`` (cylinder half length), ``radii`` (3,), quadrant
    ``qaxis``/``qsign``, ellipsoid ``method``, ``body`` slot, wrap frame ``R``/``p`` in the body,
    ``exact`` (a cylinder on a path with several wrap objects: shortest path), ``active``,
    point ``start``/``end`` (0-based, inclusive) of its range.
    """

    def __init__(self, paths, rows, body_slot):
        cols = {k: [] for k in ("muscle", "pos", "kind", "radius", "half", "radii", "qaxis", "qsign", "method",
                                "body", "R", "p", "exact", "active", "start", "end")}
        for m in rows:
            path = paths[m]
            P = len(path.points)
            for j, w in enumerate(path.wraps):
                sf = w.surface
                cols["muscle"].append(m)
                cols["pos"].append(j)
                cols["kind"].append(KINDS[sf.kind])
                cols["radius"].append(sf.radius if sf.kind != "ellipsoid" else np.nan)
                cols["half"].append(0.5 * sf.length if sf.kind == "cylinder" else np.nan)
                cols["radii"].append(sf.radii)
                cols["qaxis"].append(sf.quadrant_axis)
                cols["qsign"].append(sf.quadrant_sign)
                cols["method"].append(METHODS[w.method])
                cols["body"].append(body_slot[sf.body])
                cols["R"].append(sf.X_body_wrap[:3, :3])
                cols["p"].append(sf.X_body_wrap[:3, 3])
                cols["exact"].append(len(path.wraps) >= 2)
                cols["active"].append(bool(sf.active))
                lo, hi = w.range
                cols["start"].append(0 if lo < 1 else lo - 1)
                cols["end"].append(P - 1 if hi < 1 else hi - 1)
        self.n = len(cols["muscle"])
        self.muscle = np.array(cols["muscle"], dtype=int)
        self.pos = np.array(cols["pos"], dtype=int)
        self.kind = np.array(cols["kind"], dtype=int)
        self.radius = np.array(cols["radius"], dtype=float)
        self.half = np.array(cols["half"], dtype=float)
        self.radii = np.array(cols["radii"], dtype=float).reshape(-1, 3)
        self.qaxis = np.array(cols["qaxis"], dtype=int)
        self.qsign = np.array(cols["qsign"], dtype=int)
        self.method = np.array(cols["method"], dtype=int)
        self.body = np.array(cols["body"], dtype=int)
        self.R = np.array(cols["R"], dtype=float).reshape(-1, 3, 3)
        self.p = np.array(cols["p"], dtype=float).reshape(-1, 3)
        self.exact = np.array(cols["exact"], dtype=bool)
        self.active = np.array(cols["active"], dtype=bool)
        self.start = np.array(cols["start"], dtype=int)
        self.end = np.array(cols["end"], dtype=int)
        #: shortest-path wraps (length stationary in the tangent points): cylinders on paths
        #: with several wrap objects, and spheres; OpenSim's single-wrap cylinder and its
        #: ellipsoid are not
        self.stationary = ((self.kind == 0) & self.exact) | (self.kind == 1)

    def frames(self, R, p):
        """Wrap frames in ground at n frames: rotations (ni, n, 3, 3), origins (ni, n, 3), from
        the body slot poses R (nbs, n, 3, 3), p (nbs, n, 3)."""
        Rb = R[self.body]
        return np.matmul(Rb, self.R[:, None]), np.einsum("inab,ib->ina", Rb, self.p) + p[self.body]

    def precode(self, inst, e1, e2) -> np.ndarray:
        """A cheap first code of the local segments e1 -> e2 (nv, 3) over instances ``inst``:
        below WRAPPED the segment does not wrap (:meth:`solve` gives the same code); WRAPPED or
        MANDATORY it may (for spheres and ellipsoids always WRAPPED: not decided here)."""
        cyl = self.kind[inst] == 0
        if np.all(cyl):
            return cylinder_code(e1, e2, self.radius[inst], self.qaxis[inst], self.qsign[inst])
        code = np.full(inst.size, WRAPPED)
        if np.any(cyl):
            ii = inst[cyl]
            code[cyl] = cylinder_code(e1[cyl], e2[cyl], self.radius[ii], self.qaxis[ii], self.qsign[ii])
        return code

    def solve(self, inst, e1, e2, with_d: bool, chunk: int | None = None, pre=None):
        """Wrap the local segments e1 -> e2 (nv, 3) over instances ``inst`` (nv,).

        Returns code (nv,) (see :mod:`biomech.path.wrap_cylinder`), Jets T1, T2 (nv, 3) and
        arc (nv,), with derivatives (6, nv, ...) with respect to (e1, e2) when ``with_d``. Long inputs are
        processed in chunks of ``chunk`` rows (the geometry is many small array operations,
        faster while their operands stay in cache). ``pre``: :meth:`precode` of these rows, if
        known (not recomputed).
        """
        nv = inst.size
        chunk = chunk or (CHUNK_D if with_d else CHUNK)
        if nv > chunk:
            parts = [self.solve(inst[k:k + chunk], e1[k:k + chunk], e2[k:k + chunk], with_d, chunk,
                                None if pre is None else pre[k:k + chunk])
                     for k in range(0, nv, chunk)]
            code = np.concatenate([pt[0] for pt in parts])
            out = [code]
            for j in (1, 2, 3):
                v = np.concatenate([pt[j].v for pt in parts])
                d = np.concatenate([pt[j].d for pt in parts], axis=1) if with_d else None
                out.append(jt.Jet(v, d))
            return tuple(out)
        kind = self.kind[inst]
        if np.all((kind == 0) & self.exact[inst]):  # shortest paths over cylinders only: no Jets
            code, v1, v2, va, d1, d2, da = geodesic_wrap(e1, e2, self.radius[inst], self.half[inst], self.qaxis[inst],
                                                         self.qsign[inst], pre, with_d)
            return code, jt.Jet(v1, d1), jt.Jet(v2, d2), jt.Jet(va, da)
        else:
            X = jt.seed(np.concatenate([e1, e2], axis=1), 0, 6, with_d)
            E1, E2 = X[:, :3], X[:, 3:]
        code = np.zeros(nv, dtype=int)
        T1v, T2v, arcv = np.zeros((nv, 3)), np.zeros((nv, 3)), np.zeros(nv)
        T1d = np.zeros((6, nv, 3)) if with_d else None
        T2d = np.zeros((6, nv, 3)) if with_d else None
        arcd = np.zeros((6, nv)) if with_d else None
        for k, exact in ((0, False), (0, True), (1, None), (2, None)):
            sel = (kind == k) if exact is None else ((kind == k) & (self.exact[inst] == exact))
            if not np.any(sel):
                continue
            idx = np.flatnonzero(sel) if not np.all(sel) else slice(None)
            ii = inst[idx]
            if k == 0 and exact:  # shortest paths: closed-form values and Jacobians, no Jets
                c, v1, v2, va, d1, d2, da = geodesic_wrap(e1[idx], e2[idx], self.radius[ii], self.half[ii],
                                                          self.qaxis[ii], self.qsign[ii],
                                                          None if pre is None else pre[idx], with_d)
                code[idx] = c
                T1v[idx], T2v[idx], arcv[idx] = v1, v2, va
                if with_d:
                    T1d[:, idx], T2d[:, idx], arcd[:, idx] = d1, d2, da
                continue
            if k == 0 and not with_d:  # OpenSim's single-wrap construction, values only: no Jets
                c = cylinder_code(e1[idx], e2[idx], self.radius[ii], self.qaxis[ii], self.qsign[ii]) \
                    if pre is None else np.array(pre[idx])
                T1v[idx], T2v[idx] = e1[idx], e2[idx]
                w = np.flatnonzero(c >= WRAPPED)
                if w.size:
                    iw = ii[w]
                    ew1, ew2 = e1[idx][w], e2[idx][w]
                    t1, t2, ar, z_ok, _, _ = opensim_length_grad(ew1, ew2, self.radius[iw], self.half[iw],
                                                                 self.qaxis[iw], self.qsign[iw], grad=False)
                    c[w] = np.where(z_ok, c[w], NO_WRAP)
                    rows = np.arange(nv)[idx][w]
                    T1v[rows], T2v[rows], arcv[rows] = t1, t2, ar
                code[idx] = c
                continue
            a, b = (E1, E2) if isinstance(idx, slice) else (E1[idx], E2[idx])
            if k == 0:
                c, t1, t2, arc = wrap_cylinder(a, b, self.radius[ii], self.half[ii], self.qaxis[ii], self.qsign[ii],
                                               exact, None if pre is None else pre[idx])
            elif k == 1:
                c, t1, t2, arc = wrap_sphere(a, b, self.radius[ii], self.qaxis[ii], self.qsign[ii])
            else:
                c, t1, t2, arc = wrap_ellipsoid(a, b, self.radii[ii], self.qaxis[ii], self.qsign[ii], self.method[ii])
            code[idx] = c
            T1v[idx], T2v[idx], arcv[idx] = t1.v, t2.v, arc.v
            if with_d:
                T1d[:, idx], T2d[:, idx], arcd[:, idx] = t1.d, t2.d, arc.d
        return code, jt.Jet(T1v, T1d), jt.Jet(T2v, T2d), jt.Jet(arcv, arcd)

    def solve_length_grad(self, inst, e1, e2, pre):
        """Wrap the local segments e1 -> e2 (nv, 3) over instances ``inst`` (nv,) where they may
        wrap (``pre``: :meth:`precode`, WRAPPED or MANDATORY everywhere), and the gradient of
        the wrapped length ``L_w = |e1 - T1| + arc + |T2 - e2|``.

        Returns code (nv,), T1, T2 (nv, 3), arc (nv,), L_w (nv,) and its gradient (nv, 6) with
        respect to (e1, e2). OpenSim's single-wrap cylinder construction is differentiated in
        reverse mode (:func:`~biomech.path.wrap_cylinder.opensim_length_grad`); other surfaces
        through :meth:`solve`'s forward-mode derivatives.
        """
        nv = inst.size
        if nv > CHUNK:  # in chunks, as :meth:`solve`
            parts = [self.solve_length_grad(inst[k:k + CHUNK], e1[k:k + CHUNK], e2[k:k + CHUNK], pre[k:k + CHUNK])
                     for k in range(0, nv, CHUNK)]
            return tuple(np.concatenate([pt[j] for pt in parts]) for j in range(6))
        fast = (self.kind[inst] == 0) & ~self.exact[inst]
        if np.all(fast):
            T1, T2, arc, z_ok, Lw, g = opensim_length_grad(e1, e2, self.radius[inst], self.half[inst],
                                                           self.qaxis[inst], self.qsign[inst])
            return np.where(z_ok, pre, NO_WRAP), T1, T2, arc, Lw, g
        code = np.array(pre, dtype=int)
        T1, T2 = np.zeros((nv, 3)), np.zeros((nv, 3))
        arc, Lw, g = np.zeros(nv), np.zeros(nv), np.zeros((nv, 6))
        for sel, is_fast in ((fast, True), (~fast, False)):
            if not np.any(sel):
                continue
            idx = slice(None) if np.all(sel) else np.flatnonzero(sel)
            ii = inst[idx]
            a, b = e1[idx], e2[idx]
            if is_fast:
                t1, t2, ar, z_ok, lw, gg = opensim_length_grad(a, b, self.radius[ii], self.half[ii], self.qaxis[ii],
                                                               self.qsign[ii])
                code[idx] = np.where(z_ok, code[idx], NO_WRAP)
            else:
                c, J1, J2, A = self.solve(ii, a, b, with_d=True, pre=pre[idx])
                code[idx] = c
                t1, t2, ar = J1.v, J2.v, A.v
                w1, w2 = a - t1, t2 - b
                n1, n2 = np.linalg.norm(w1, axis=1), np.linalg.norm(w2, axis=1)
                u1 = w1 / np.where(n1 > 0, n1, np.inf)[:, None]
                u2 = w2 / np.where(n2 > 0, n2, np.inf)[:, None]
                gg = (A.d - np.einsum("kva,va->kv", J1.d, u1) + np.einsum("kva,va->kv", J2.d, u2)).T
                gg[:, :3] += u1
                gg[:, 3:] -= u2
                lw = n1 + ar + n2
            T1[idx], T2[idx], arc[idx], Lw[idx], g[idx] = t1, t2, ar, lw, gg
        return code, T1, T2, arc, Lw, g
