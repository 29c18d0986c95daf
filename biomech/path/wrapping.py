"""Muscle paths over wrap surfaces: which segment wraps, several wrap objects, and the
unit-tension forces that give exact moment arms, vectorized over muscles and frames.

Semantics of OpenSim 4.6 ``GeometryPath::applyWrapObjects``:

- The wrap objects of a path are applied in the order of its ``PathWrapSet``. For each, its
  own tangent points are removed from the current path, then every segment of the current
  path between the first and last active path point of its ``range`` is tried (segments
  between the two tangent points of another object are skipped, segments ending at them are
  not). The first segment that cuts the surface wraps (``MANDATORY``); otherwise, of the
  quadrant-forced candidates (``WRAPPED``), the one that lengthens the path least.
- With two or more wrap objects the sweep is repeated, each object wrapping the path the
  others left, until the path stops changing. OpenSim stops after at most 8 sweeps or once
  the length changes by less than 0.5 mm, so its path can be several millimetres from its
  own fixed point; here the sweeps run until the tangent points move less than 1e-11 m (at
  most ``MAX_SWEEPS``). After the first sweep, if the first object did not wrap and the
  second found a point inside it, OpenSim swaps their order; so does this.
- Cylinders on a path with a single wrap object use OpenSim's closed-form tangent points
  (not the shortest path); with several objects, the shortest path (OpenSim iterates its
  tangent points toward tangency in that case). See :mod:`biomech.path.wrap_cylinder`.

Moment arms. The path length is ``L = sum of straight pieces + sum of arcs``, each wrap's
tangent points and arc being functions of its segment's end points in the wrap frame (with
their Jacobians from :mod:`biomech.path.wrap_jet`), and an end point is either a path point
or a tangent point of another wrap. A virtual motion of the bodies changes L through (a) the
straight pieces' ends moving with their bodies and (b) each wrap's end points moving relative
to the wrap's body, which moves its tangent points and arc. (b) couples the wraps of a path;
its adjoint ``(I - M)^T lambda = c`` (one small system per muscle and frame) turns it into
forces at the wrap's end points, pulling them and, with the opposite sign, the wrap's body.
For a shortest-path wrap ``c = 0`` and only the familiar forces remain: unit tension along
each straight piece, on its two end bodies. Nothing is finite-differenced.
"""
from __future__ import annotations

import numpy as np

from biomech.path import wrap_jet as jt
from biomech.path.wrap_cylinder import INSIDE, MANDATORY, NO_WRAP, WRAPPED, wrap_cylinder
from biomech.path.wrap_ellipsoid import METHODS, wrap_ellipsoid
from biomech.path.wrap_sphere import wrap_sphere

#: Sweeps over the wrap objects of a path with several (OpenSim: at most 8).
MAX_SWEEPS = 60
#: A multi-object path has converged when no tangent point moves more than this (m).
SWEEP_TOLERANCE = 1e-11
#: The same when all its wraps are shortest paths (the length is then second order, and the
#: moment arm first order, in the tangent points' error).
STATIONARY_TOLERANCE = 1e-9

_KINDS = {"cylinder": 0, "sphere": 1, "ellipsoid": 2}


class WrapEngine:
    """The wrapped muscles of a :class:`~biomech.path.geometry.CompiledPaths`, compiled.

    ``point_start[m]``: index of muscle m's first path point in the flattened point arrays.
    ``body_slot``: body name -> body slot (0 = ground).
    """

    def __init__(self, paths, point_start, body_slot):
        rows = [m for m, p in enumerate(paths) if p.wraps]
        self.muscles = np.array(rows, dtype=int)
        self.nw = len(rows)
        if not rows:
            return
        n_pts = [len(paths[m].points) for m in rows]
        n_wraps = [len(paths[m].wraps) for m in rows]
        self.max_points = max(n_pts)
        self.max_wraps = max(n_wraps)
        S = max(p + 2 * w for p, w in zip(n_pts, n_wraps))
        self.S = S
        slot_point = np.full((self.nw, S), -1)
        slot_inst = np.full((self.nw, S), -1)
        slot_body = np.zeros((self.nw, S), dtype=int)
        inst = {k: [] for k in ("row", "pos", "kind", "radius", "half", "radii", "qaxis", "qsign", "method",
                                "body", "R", "p", "exact", "active", "start", "end", "slot1")}
        row_inst = np.full((self.nw, self.max_wraps), -1)
        for r, m in enumerate(rows):
            path = paths[m]
            P = len(path.points)
            for s in range(P):
                slot_point[r, s] = point_start[m] + s
                slot_body[r, s] = body_slot[path.points[s].body]
            for j, w in enumerate(path.wraps):
                sf = w.surface
                i = len(inst["row"])
                row_inst[r, j] = i
                s1 = P + 2 * j
                slot_inst[r, s1:s1 + 2] = i
                slot_body[r, s1:s1 + 2] = body_slot[sf.body]
                inst["row"].append(r)
                inst["pos"].append(j)
                inst["kind"].append(_KINDS[sf.kind])
                inst["radius"].append(sf.radius if sf.kind != "ellipsoid" else np.nan)
                inst["half"].append(0.5 * sf.length if sf.kind == "cylinder" else np.nan)
                inst["radii"].append(sf.radii)
                inst["qaxis"].append(sf.quadrant_axis)
                inst["qsign"].append(sf.quadrant_sign)
                inst["method"].append(METHODS[w.method])
                inst["body"].append(body_slot[sf.body])
                inst["R"].append(sf.X_body_wrap[:3, :3])
                inst["p"].append(sf.X_body_wrap[:3, 3])
                inst["exact"].append(len(path.wraps) >= 2)
                inst["active"].append(bool(sf.active))
                lo, hi = w.range
                inst["start"].append(0 if lo < 1 else lo - 1)
                inst["end"].append(P - 1 if hi < 1 else hi - 1)
                inst["slot1"].append(s1)
        self.slot_point, self.slot_inst, self.slot_body = slot_point, slot_inst, slot_body
        self.slot_is_point = slot_point >= 0
        self.n_points_row = np.array(n_pts)
        self.n_wraps_row = np.array(n_wraps)
        self.row_inst = row_inst
        self.ni = len(inst["row"])
        self.i_row = np.array(inst["row"], dtype=int)
        self.i_pos = np.array(inst["pos"], dtype=int)
        self.i_kind = np.array(inst["kind"], dtype=int)
        self.i_radius = np.array(inst["radius"], dtype=float)
        self.i_half = np.array(inst["half"], dtype=float)
        self.i_radii = np.array(inst["radii"], dtype=float).reshape(-1, 3)
        self.i_qaxis = np.array(inst["qaxis"], dtype=int)
        self.i_qsign = np.array(inst["qsign"], dtype=int)
        self.i_method = np.array(inst["method"], dtype=int)
        self.i_body = np.array(inst["body"], dtype=int)
        self.i_R = np.array(inst["R"], dtype=float).reshape(-1, 3, 3)
        self.i_p = np.array(inst["p"], dtype=float).reshape(-1, 3)
        self.i_exact = np.array(inst["exact"], dtype=bool)
        #: shortest-path wraps (a length stationary in the tangent points): cylinders on paths
        #: with several wrap objects and spheres; OpenSim's single-wrap cylinder and its
        #: ellipsoid are not
        self.i_stationary = ((self.i_kind == 0) & self.i_exact) | (self.i_kind == 1)
        self.i_active = np.array(inst["active"], dtype=bool)
        self.i_start = np.array(inst["start"], dtype=int)
        self.i_end = np.array(inst["end"], dtype=int)
        self.i_slot1 = np.array(inst["slot1"], dtype=int)
        self.multi_rows = np.flatnonzero(self.n_wraps_row >= 2)
        # point slot -> (row, slot) lists for scatter/gather
        rr, ss = np.nonzero(self.slot_is_point)
        self.pt_rows, self.pt_slots, self.pt_global = rr, ss, slot_point[rr, ss]

    # ------------------------------------------------------------------ surfaces
    def _wrap(self, inst, e1, e2, with_d: bool):
        """Evaluate wrap instances ``inst`` (nv,) on local segments e1 -> e2 (nv, 3).
        Returns code (nv,), T1, T2 (Jets (nv, 3)), arc (Jet (nv,)); derivatives with respect
        to (e1, e2) when ``with_d``."""
        nv = inst.size
        X = jt.seed(np.concatenate([e1, e2], axis=1), 0, 6, with_d)
        E1, E2 = X[:, :3], X[:, 3:]
        code = np.zeros(nv, dtype=int)
        T1v, T2v, arcv = np.zeros((nv, 3)), np.zeros((nv, 3)), np.zeros(nv)
        T1d = np.zeros((nv, 3, 6)) if with_d else None
        T2d = np.zeros((nv, 3, 6)) if with_d else None
        arcd = np.zeros((nv, 6)) if with_d else None
        kind = self.i_kind[inst]
        groups = []
        for k, exact in ((0, False), (0, True), (1, None), (2, None)):
            sel = (kind == k) if exact is None else ((kind == k) & (self.i_exact[inst] == exact))
            if np.any(sel):
                groups.append((k, exact, np.flatnonzero(sel)))
        for k, exact, idx in groups:
            ii = inst[idx]
            a, b = E1[idx], E2[idx]
            if k == 0:
                out = wrap_cylinder(a, b, self.i_radius[ii], self.i_half[ii], self.i_qaxis[ii], self.i_qsign[ii], exact)
            elif k == 1:
                out = wrap_sphere(a, b, self.i_radius[ii], self.i_qaxis[ii], self.i_qsign[ii])
            else:
                out = wrap_ellipsoid(a, b, self.i_radii[ii], self.i_qaxis[ii], self.i_qsign[ii], self.i_method[ii])
            c, t1, t2, arc = out
            code[idx] = c
            T1v[idx], T2v[idx], arcv[idx] = t1.v, t2.v, arc.v
            if with_d:
                T1d[idx], T2d[idx], arcd[idx] = t1.d, t2.d, arc.d
        return code, jt.Jet(T1v, T1d), jt.Jet(T2v, T2d), jt.Jet(arcv, arcd)

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, R, p, pg, active):
        """Wrapped muscles at n frames.

        R (nbs, n, 3, 3), p (nbs, n, 3): body slot poses; pg (P, n, 3): path points in
        ground; active (n, P): which path points are active.

        Returns lengths (nw, n) m; point_force (Q, n, 3), the unit-tension force on each path
        point of the wrapped muscles (Q = ``len(self.pt_global)``, in that order);
        inst_wrench (ni, n, 6), the unit-tension wrench (force, moment about the ground
        origin) on each wrap instance's body; inst_on (ni, n) bool.
        """
        n = pg.shape[1]
        nw, S = self.nw, self.S
        Rb = R[self.i_body]
        self.Rw = Rw = np.matmul(Rb, self.i_R[:, None])  # (ni, n, 3, 3)
        self.ow = ow = np.einsum("inab,ib->ina", Rb, self.i_p) + p[self.i_body]
        pos = np.zeros((nw, n, S, 3))
        pos[self.pt_rows, :, self.pt_slots] = pg[self.pt_global]
        key = np.full((nw, n, S), np.inf)
        act = np.zeros((nw, n, S), dtype=bool)
        act[self.pt_rows, :, self.pt_slots] = active[:, self.pt_global].T
        key[self.pt_rows, :, self.pt_slots] = np.where(act[self.pt_rows, :, self.pt_slots],
                                                       self.pt_slots[:, None].astype(float), np.inf)
        state = dict(pos=pos, key=key, act=act, Tloc=np.zeros((self.ni, n, 2, 3)),
                     on=np.zeros((self.ni, n), dtype=bool))
        frames = np.arange(n)
        state["nb"] = np.full((self.ni, n, 2), -1)
        # sweep 0: every wrapped path, every wrap object in PathWrapSet order
        results = np.zeros((nw, n, self.max_wraps), dtype=int)
        self._sweep(state, np.arange(nw), frames, None, results)
        if self.multi_rows.size:
            self._converge_multi(state, frames, results)
        return self._finish(state, frames)

    def _sweep(self, state, rows, frames, swapped, results=None):
        """One OpenSim sweep over the wrap objects of ``rows`` (all candidate segments)."""
        n = frames.size
        base = self.row_inst
        for j in range(self.max_wraps):
            rj = rows[self.n_wraps_row[rows] > j]
            if rj.size == 0:
                continue
            inst = np.repeat(base[rj, j][:, None], n, axis=1)
            if j < 2 and swapped is not None:
                other = base[rj, 1 - j]
                sw = swapped[rj] & (other[:, None] >= 0)
                inst = np.where(sw, other[:, None], inst)
            res = self._apply(state, rj, inst, frames)
            if results is not None:
                results[rj, :, j] = res

    def _converge_multi(self, state, frames, results):
        """Paths with several wrap objects: OpenSim's repeated sweeps, run to the fixed point.
        Between full sweeps, each wrap is recomputed on the segment it wrapped last ("lean"
        sweeps, with Aitken-Steffensen acceleration); a full sweep then confirms the choice of
        segments (or changes it, and the iteration goes on)."""
        nw, n = self.nw, frames.size
        base = self.row_inst
        # OpenSim: first object no wrap, second a point inside it -> swap them from sweep 1 on
        swapped = (self.n_wraps_row[:, None] >= 2) & (results[:, :, 0] == NO_WRAP) & (
            results[:, :, min(1, self.max_wraps - 1)] == INSIDE)
        if np.any(swapped):
            rr, ff = np.nonzero(swapped)
            i0 = base[rr, 0]
            s1 = self.i_slot1[i0]
            for s in (s1, s1 + 1):
                state["act"][rr, ff, s] = False
                state["key"][rr, ff, s] = np.inf
            state["on"][i0, ff] = False
        rows = self.multi_rows
        mi = self._multi_inst()
        tol = np.where(self.i_stationary[mi].all(), STATIONARY_TOLERANCE, SWEEP_TOLERANCE)
        prev_T = None
        for _ in range(MAX_SWEEPS):
            self._sweep(state, rows, frames, swapped)
            T_now = np.where(state["on"][mi][..., None, None], state["Tloc"][mi], 0.0)
            if prev_T is not None and np.max(np.abs(T_now - prev_T), initial=0.0) < tol:
                return
            # lean sweeps on the segments just chosen
            history = [(T_now, state["on"][mi].copy())]
            for _ in range(MAX_SWEEPS):
                broken = self._lean_sweep(state, rows, frames, swapped)
                T_new = np.where(state["on"][mi][..., None, None], state["Tloc"][mi], 0.0)
                step = np.max(np.abs(T_new - history[-1][0]), initial=0.0)
                history.append((T_new, state["on"][mi].copy()))
                if broken or step < tol:
                    break
                if len(history) == 3:
                    T_x = self._extrapolate(state, mi, history)
                    history = [(T_x, history[-1][1])]
            prev_T = history[-1][0]

    def _lean_sweep(self, state, rows, frames, swapped) -> bool:
        """Recompute each active wrap of ``rows`` on its current end-point nodes. Returns True
        if some wrap no longer wraps there (the caller's next full sweep decides)."""
        n = frames.size
        base = self.row_inst
        broken = False
        for j in range(self.max_wraps):
            rj = rows[self.n_wraps_row[rows] > j]
            if rj.size == 0:
                continue
            inst = np.repeat(base[rj, j][:, None], n, axis=1)
            if j < 2 and swapped is not None:
                other = base[rj, 1 - j]
                sw = swapped[rj] & (other[:, None] >= 0)
                inst = np.where(sw, other[:, None], inst)
            on = state["on"][inst, frames]
            rr, ff = np.nonzero(on)
            if rr.size == 0:
                continue
            ii = inst[rr, ff]
            row = rj[rr]
            nb = state["nb"][ii, ff]
            Rw, ow = self.Rw[ii, ff], self.ow[ii, ff]
            e1 = np.einsum("vba,vb->va", Rw, state["pos"][row, ff, nb[:, 0]] - ow)
            e2 = np.einsum("vba,vb->va", Rw, state["pos"][row, ff, nb[:, 1]] - ow)
            code, T1, T2, _ = self._wrap(ii, e1, e2, with_d=False)
            ok = code >= WRAPPED
            broken |= not np.all(ok)
            ii, ff, row, Rw, ow = ii[ok], ff[ok], row[ok], Rw[ok], ow[ok]
            t1, t2 = T1.v[ok], T2.v[ok]
            sl = self.i_slot1[ii]
            state["pos"][row, ff, sl] = np.einsum("vab,vb->va", Rw, t1) + ow
            state["pos"][row, ff, sl + 1] = np.einsum("vab,vb->va", Rw, t2) + ow
            state["Tloc"][ii, ff, 0] = t1
            state["Tloc"][ii, ff, 1] = t2
        return broken

    def _extrapolate(self, state, mi, history):
        """Aitken's extrapolation of the sweeps' tangent points, per (muscle, frame), where the
        last three sweeps wrapped the same objects and converged at a steady linear rate (the
        sweeps are a fixed-point iteration whose error shrinks by a constant factor)."""
        (T0, on0), (T1, on1), (T2, on2) = history
        same = (on0 == on1) & (on1 == on2)  # (nmi, n)
        rows = self.i_row[mi]
        nr = self.nw
        n = T0.shape[1]
        d1 = (T2 - T1).reshape(len(mi), n, 6)
        d0 = (T1 - T0).reshape(len(mi), n, 6)
        a = np.zeros((nr, n))
        b = np.zeros((nr, n))
        ab = np.zeros((nr, n))
        ok = np.ones((nr, n), dtype=bool)
        np.add.at(a, rows, np.einsum("ink,ink->in", d1, d1))
        np.add.at(b, rows, np.einsum("ink,ink->in", d0, d0))
        np.add.at(ab, rows, np.einsum("ink,ink->in", d1, d0))
        np.logical_and.at(ok, rows, same)
        rho = np.sqrt(a / np.where(b > 0, b, np.inf))
        aligned = ab > 0.9 * np.sqrt(a * b)
        go = ok & aligned & (rho > 0) & (rho < 0.95) & (a > 0)
        if not np.any(go):
            return T2
        gain = np.where(go, rho / (1.0 - rho), 0.0)[rows]  # (nmi, n)
        Tx = T2 + (T2 - T1) * gain[..., None, None]
        sel = go[rows] & on2
        ii, ff = np.nonzero(sel)
        inst = mi[ii]
        state["Tloc"][inst, ff] = Tx[ii, ff]
        Rw, ow = self.Rw[inst, ff], self.ow[inst, ff]
        s1 = self.i_slot1[inst]
        r = self.i_row[inst]
        state["pos"][r, ff, s1] = np.einsum("vab,vb->va", Rw, Tx[ii, ff, 0]) + ow
        state["pos"][r, ff, s1 + 1] = np.einsum("vab,vb->va", Rw, Tx[ii, ff, 1]) + ow
        return np.where(sel[..., None, None], Tx, T2)

    def _multi_inst(self):
        if not hasattr(self, "_mi"):
            self._mi = np.flatnonzero(np.isin(self.i_row, self.multi_rows))
        return self._mi

    def _sorted(self, state, rows):
        key = state["key"][rows]
        order = np.argsort(key, axis=-1, kind="stable")
        return order, np.take_along_axis(key, order, -1), np.take_along_axis(state["act"][rows], order, -1)

    def _apply(self, state, rows, inst, frames):
        """One wrap object per (row, frame) (``inst`` (nr, n)) re-applied to the current paths."""
        nr, n = inst.shape
        S = self.S
        rb = rows[:, None]
        s1 = self.i_slot1[inst]
        for s in (s1, s1 + 1):
            state["act"][rb, frames, s] = False
            state["key"][rb, frames, s] = np.inf
        state["on"][inst, frames] = False
        order, Ks, As = self._sorted(state, rows)
        Os = np.take_along_axis(np.broadcast_to(self.slot_inst[rows][:, None, :], (nr, n, S)), order, -1)
        # the first and last active path points of the wrap's range, as keys (= point index)
        Pm = self.max_points
        pt_act = state["act"][rows][..., :Pm] & self.slot_is_point[rows][:, None, :Pm]
        idx = np.arange(Pm)
        st, en = self.i_start[inst], self.i_end[inst]
        inr = pt_act & (idx >= st[..., None]) & (idx <= en[..., None])
        has = inr.any(-1) & self.i_active[inst]
        kmin = np.argmax(inr, axis=-1).astype(float)
        kmax = (Pm - 1 - np.argmax(inr[..., ::-1], axis=-1)).astype(float)
        valid = (As[..., :-1] & As[..., 1:] & (Ks[..., :-1] >= kmin[..., None]) & (Ks[..., 1:] <= kmax[..., None])
                 & ~((Os[..., :-1] == Os[..., 1:]) & (Os[..., :-1] >= 0)) & has[..., None])
        ri, fi, ci = np.nonzero(valid)
        if ri.size == 0:
            return np.zeros((nr, n), dtype=int)
        Ps = np.take_along_axis(state["pos"][rows], order[..., None], axis=2)
        ii = inst[ri, fi]
        Rw, ow = self.Rw[ii, fi], self.ow[ii, fi]
        e1 = np.einsum("vba,vb->va", Rw, Ps[ri, fi, ci] - ow)
        e2 = np.einsum("vba,vb->va", Rw, Ps[ri, fi, ci + 1] - ow)
        code, T1, T2, arc = self._wrap(ii, e1, e2, with_d=False)
        Lw = np.linalg.norm(e1 - T1.v, axis=1) + arc.v + np.linalg.norm(T2.v - e2, axis=1)
        change = Lw - np.linalg.norm(e1 - e2, axis=1)
        C = np.full((nr, n, S - 1), NO_WRAP)
        C[ri, fi, ci] = code
        CH = np.full((nr, n, S - 1), np.inf)
        CH[ri, fi, ci] = np.where(code == WRAPPED, change, np.inf)
        mand = C == MANDATORY
        any_m = mand.any(-1)
        best_w = np.argmin(CH, axis=-1)
        any_w = np.isfinite(np.min(CH, axis=-1))
        choice = np.where(any_m, np.argmax(mand, axis=-1), best_w)
        on = any_m | any_w
        # OpenSim's per-object result: the mandatory wrap, else the last segment tried
        last = (S - 2) - np.argmax(valid[..., ::-1], axis=-1)
        result = np.where(any_m, MANDATORY, np.where(valid.any(-1), np.take_along_axis(C, last[..., None], -1)[..., 0],
                                                       NO_WRAP))
        if not np.any(on):
            return result
        # insert the chosen wrap's tangent points between the segment's nodes
        flat = np.full((nr, n, S - 1), -1)
        flat[ri, fi, ci] = np.arange(ri.size)
        rr, ff = np.nonzero(on)
        cc = choice[rr, ff]
        v = flat[rr, ff, cc]
        i_on = inst[rr, ff]
        t1, t2 = T1.v[v], T2.v[v]
        R_, o_ = self.Rw[i_on, ff], self.ow[i_on, ff]
        k0, k1 = Ks[rr, ff, cc], Ks[rr, ff, cc + 1]
        row = rows[rr]
        sl = self.i_slot1[i_on]
        state["pos"][row, ff, sl] = np.einsum("vab,vb->va", R_, t1) + o_
        state["pos"][row, ff, sl + 1] = np.einsum("vab,vb->va", R_, t2) + o_
        state["key"][row, ff, sl] = k0 + (k1 - k0) / 3.0
        state["key"][row, ff, sl + 1] = k0 + 2.0 * (k1 - k0) / 3.0
        state["act"][row, ff, sl] = True
        state["act"][row, ff, sl + 1] = True
        state["Tloc"][i_on, ff, 0] = t1
        state["Tloc"][i_on, ff, 1] = t2
        state["on"][i_on, ff] = True
        state["nb"][i_on, ff, 0] = order[rr, ff, cc]
        state["nb"][i_on, ff, 1] = order[rr, ff, cc + 1]
        return result

    def _finish(self, state, frames):
        """Final path: Jacobians of every active wrap at its final end points, the length,
        and the unit-tension forces (see the module docstring)."""
        nw, S, n = self.nw, self.S, frames.size
        rows = np.arange(nw)
        order, Ks, As = self._sorted(state, rows)
        rank = np.argsort(order, axis=-1)
        pos = state["pos"]
        ii, ff = np.nonzero(state["on"])
        r_of = self.i_row[ii]
        s1 = self.i_slot1[ii]
        k1 = rank[r_of, ff, s1]
        prev_slot = order[r_of, ff, k1 - 1]
        next_slot = order[r_of, ff, k1 + 2]
        Rw, ow = self.Rw[ii, ff], self.ow[ii, ff]
        Xp, Xn = pos[r_of, ff, prev_slot], pos[r_of, ff, next_slot]
        e1 = np.einsum("vba,vb->va", Rw, Xp - ow)
        e2 = np.einsum("vba,vb->va", Rw, Xn - ow)
        code, T1, T2, arc = self._wrap(ii, e1, e2, with_d=True)
        pos[r_of, ff, s1] = np.einsum("vab,vb->va", Rw, T1.v) + ow
        pos[r_of, ff, s1 + 1] = np.einsum("vab,vb->va", Rw, T2.v) + ow
        arc_full = np.zeros((self.ni, n))
        arc_full[ii, ff] = arc.v

        # length: straight pieces between consecutive active nodes, arcs between a wrap's own
        Ps = np.take_along_axis(pos, order[..., None], axis=2)
        Os = np.take_along_axis(np.broadcast_to(self.slot_inst[:, None, :], (nw, n, S)), order, -1)
        both = As[..., :-1] & As[..., 1:]
        same = (Os[..., :-1] == Os[..., 1:]) & (Os[..., :-1] >= 0)
        straight = both & ~same
        d = Ps[..., 1:, :] - Ps[..., :-1, :]
        seg = np.sqrt(np.einsum("rfsi,rfsi->rfs", d, d))
        u = np.where(straight[..., None], d / np.where(seg > 0, seg, 1.0)[..., None], 0.0)
        lengths = np.where(straight, seg, 0.0).sum(-1)
        np.add.at(lengths, (r_of, ff), arc.v)

        # direct terms dL = u . (d end - d start) of the straight pieces, per sorted node
        Fs = np.zeros((nw, n, S, 3))
        Fs[..., :-1, :] -= u
        Fs[..., 1:, :] += u
        F = np.zeros_like(Fs)
        np.put_along_axis(F, order[..., None], Fs, axis=2)
        # c: what each wrap's tangent points and arc feed back, in its local end-point variables
        Ft1 = np.einsum("vba,vb->va", Rw, F[r_of, ff, s1])
        Ft2 = np.einsum("vba,vb->va", Rw, F[r_of, ff, s1 + 1])
        c = (np.einsum("vak,va->vk", T1.d, Ft1) + np.einsum("vak,va->vk", T2.d, Ft2) + arc.d)  # (nv, 6)
        lam = self._adjoint(ii, ff, r_of, prev_slot, next_slot, Rw, T1.d, T2.d, c, n)
        g1 = np.einsum("vab,vb->va", Rw, lam[:, :3])
        g2 = np.einsum("vab,vb->va", Rw, lam[:, 3:])
        # end points pulled (whatever body carries them), the wrap's body pulled back there
        np.add.at(F, (r_of, ff, prev_slot), g1)
        np.add.at(F, (r_of, ff, next_slot), g2)
        extra = np.zeros((self.ni, n, 6))
        extra[ii, ff, :3] = -(g1 + g2)
        extra[ii, ff, 3:] = -(np.cross(Xp, g1) + np.cross(Xn, g2))
        wrench = extra
        for s in (s1, s1 + 1):
            f = F[r_of, ff, s]
            x = pos[r_of, ff, s]
            wrench[ii, ff, :3] += f
            wrench[ii, ff, 3:] += np.cross(x, f)
        point_force = -F[self.pt_rows, :, self.pt_slots]  # (Q, n, 3)
        on = state["on"]
        self.last_state = dict(on=on, code=state["on"], arc=arc_full)
        return lengths, point_force, -wrench, on

    def _adjoint(self, ii, ff, r_of, prev_slot, next_slot, Rw, JT1, JT2, c, n):
        """lambda = (I - M)^-T c per (muscle, frame); M couples a wrap's end points to the
        tangent points of the wraps next to it (none for a single wrap: lambda = c)."""
        lam = c.copy()
        if self.multi_rows.size == 0 or ii.size == 0:
            return lam
        prev_inst = self.slot_inst[r_of, prev_slot]
        next_inst = self.slot_inst[r_of, next_slot]
        coupled = (prev_inst >= 0) | (next_inst >= 0)
        if not np.any(coupled):
            return lam
        # index of each active (instance, frame) in the flat list
        where_v = np.full((self.ni, n), -1)
        where_v[ii, ff] = np.arange(ii.size)
        W = self.max_wraps
        rows_c = np.unique(r_of[coupled])
        for r in rows_c:
            insts = self.row_inst[r][self.row_inst[r] >= 0]
            w = insts.size
            sel_f = np.unique(ff[(r_of == r)])
            # per frame a (6w x 6w) system; inactive wraps get identity rows
            A = np.zeros((sel_f.size, 6 * w, 6 * w))
            b = np.zeros((sel_f.size, 6 * w))
            A[:, np.arange(6 * w), np.arange(6 * w)] = 1.0
            fpos = {f: k for k, f in enumerate(sel_f)}
            for a_i, i in enumerate(insts):
                vi = where_v[i, sel_f]
                okf = vi >= 0
                if not np.any(okf):
                    continue
                v = vi[okf]
                kf = np.flatnonzero(okf)
                b[kf, 6 * a_i:6 * a_i + 6] = c[v]
                for side, nb_inst, J_other in ((0, prev_inst[v], JT2), (1, next_inst[v], JT1)):
                    for b_i, jn in enumerate(insts):
                        m = nb_inst == jn
                        if not np.any(m):
                            continue
                        vv = v[m]
                        vo = where_v[jn, ff[vv]]
                        # d e_side(local of i) / d z_jn = R_i^T R_jn J_(T2 or T1),jn
                        blk = np.einsum("vba,vbc,vck->vak", Rw[vv], Rw[vo], J_other[vo])
                        A[kf[m][:, None, None], 6 * a_i + 3 * side + np.arange(3)[None, :, None],
                          6 * b_i + np.arange(6)[None, None, :]] -= blk
            sol = np.linalg.solve(np.transpose(A, (0, 2, 1)), b[..., None])[..., 0]
            for a_i, i in enumerate(insts):
                vi = where_v[i, sel_f]
                okf = vi >= 0
                lam[vi[okf]] = sol[np.flatnonzero(okf), 6 * a_i:6 * a_i + 6]
        return lam
