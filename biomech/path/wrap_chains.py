"""Paths with several wrap objects: OpenSim's repeated sweeps run to their fixed point, and
the unit-tension forces through the chain of wraps, vectorized over paths and frames.

Semantics of OpenSim 4.6 ``GeometryPath::applyWrapObjects``:

- The wrap objects of a path are applied in the order of its ``PathWrapSet``. For each, its
  own tangent points are removed from the current path, then every segment of the current
  path between the first and last active path point of its ``range`` is tried (segments
  between the two tangent points of another object are skipped, segments ending at them are
  not). The first segment that cuts the surface wraps (``MANDATORY``); otherwise, of the
  quadrant-forced candidates (``WRAPPED``), the one that lengthens the path least.
- The sweep is repeated, each object wrapping the path the others left, until the path stops
  changing. OpenSim stops after at most 8 sweeps or once the length changes by less than
  0.5 mm, so its path can be millimetres from its own fixed point. Here the fixed point for the
  chosen segments is solved by Newton's method (the sweeps are a fixed-point iteration whose
  Jacobian the wraps' derivatives give), to ``SWEEP_TOLERANCE`` in the tangent points
  (``STATIONARY_TOLERANCE`` when every wrap of the path is a shortest path), and a full sweep
  then confirms the segments. After the first sweep, if the first object did not wrap and the
  second found a point inside it, OpenSim swaps their order; so does this.
- Cylinders here are shortest paths (OpenSim iterates its tangent points toward tangency, to
  within 0.1 degree, when a path has several wrap objects).

Moment arms. The length is ``L = sum of straight pieces + sum of arcs``; each wrap's tangent
points and arc are functions of its two end points in the wrap frame (Jacobians from
:meth:`~biomech.path.wrap_instances.WrapInstances.solve`: written out for the cylinders'
shortest paths, :mod:`biomech.path.wrap_jet` for the other surfaces), and an end point is
either a path point or a tangent point of another wrap. A virtual motion of the bodies changes
L through (a) the straight pieces' ends moving with their bodies and (b) each wrap's end points
moving relative to the wrap's body, which moves its tangent points and arc. (b) couples the wraps of a path; its adjoint
``(I - M)^T lambda = c`` (one small system per path and frame) turns it into forces at the
wrap's end points, pulling them and, with the opposite sign, the wrap's body. For shortest-
path wraps ``c = 0`` and only unit tension along the straight pieces remains. Nothing is
finite-differenced.
"""
from __future__ import annotations

import numpy as np

from biomech.path.wrap_cylinder import INSIDE, MANDATORY, NO_WRAP, WRAPPED
from biomech.path.wrap_instances import WrapInstances, cross

#: Rounds of (fixed point for the chosen segments, full sweep) (OpenSim: at most 8 sweeps).
MAX_ROUNDS = 8
#: Newton iterations per round.
MAX_NEWTON = 20
#: A path has converged when no tangent point moves more than this (m).
SWEEP_TOLERANCE = 1e-11
#: The same when all its wraps are shortest paths (the length is then second order, and the
#: moment arm first order, in the tangent points' error).
STATIONARY_TOLERANCE = 1e-9


class WrapChains:
    """The paths ``rows`` (indices into ``paths``, each with two or more wrap objects) and their
    wrap instances ``W``. ``point_start[m]``: index of path m's first point in the flattened
    point arrays.

    Per path (row) and frame the current path is a list of node slots: its path points (slot =
    point index) and two tangent-point slots per wrap object; a node's ``key`` orders the path
    (path points have their index, tangent points fractional keys between their segment's
    nodes; inactive nodes infinity)."""

    def __init__(self, W: WrapInstances, paths, rows, point_start):
        self.W = W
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
        row_inst = np.full((self.nw, self.max_wraps), -1)
        row_of = {m: r for r, m in enumerate(rows)}
        self.i_row = np.array([row_of[m] for m in W.muscle], dtype=int)
        self.i_slot1 = np.zeros(W.n, dtype=int)
        for r, m in enumerate(rows):
            P = len(paths[m].points)
            slot_point[r, :P] = point_start[m] + np.arange(P)
        for i in range(W.n):
            r = self.i_row[i]
            s1 = n_pts[r] + 2 * W.pos[i]
            row_inst[r, W.pos[i]] = i
            slot_inst[r, s1:s1 + 2] = i
            self.i_slot1[i] = s1
        self.slot_point, self.slot_inst = slot_point, slot_inst
        self.slot_is_point = slot_point >= 0
        self.n_wraps_row = np.array(n_wraps)
        self.row_inst = row_inst
        self.ni = W.n
        rr, ss = np.nonzero(self.slot_is_point)
        self.pt_rows, self.pt_slots, self.pt_global = rr, ss, slot_point[rr, ss]

    # ------------------------------------------------------------------ evaluation
    def evaluate(self, Rw, ow, pg, active):
        """The paths at n frames.

        Rw (ni, n, 3, 3), ow (ni, n, 3): wrap frames in ground; pg (P, n, 3): path points in
        ground; active (n, P): which path points are active.

        Returns lengths (nw, n) m; point_force (Q, n, 3), the unit-tension force on each path
        point of these paths (Q = ``len(self.pt_global)``, in that order); inst_wrench
        (ni, n, 6), the unit-tension wrench (force, moment about the ground origin) on each wrap
        instance's body; seg (ni, n) int, the index (0-based, in its path) of the last path point
        before each wrap's tangent points, -1 where it does not wrap.
        """
        n = pg.shape[1]
        nw, S = self.nw, self.S
        pos = np.zeros((nw, n, S, 3))
        pos[self.pt_rows, :, self.pt_slots] = pg[self.pt_global]
        key = np.full((nw, n, S), np.inf)
        act = np.zeros((nw, n, S), dtype=bool)
        act[self.pt_rows, :, self.pt_slots] = active[:, self.pt_global].T
        key[self.pt_rows, :, self.pt_slots] = np.where(act[self.pt_rows, :, self.pt_slots],
                                                       self.pt_slots[:, None].astype(float), np.inf)
        state = dict(pos=pos, key=key, act=act, Tloc=np.zeros((self.ni, n, 2, 3)),
                     on=np.zeros((self.ni, n), dtype=bool), Rw=Rw, ow=ow)  # per-call scratch, not on self
        frames = np.arange(n)
        state["nb"] = np.full((self.ni, n, 2), -1)
        # sweep 0: every path, every wrap object in PathWrapSet order; then the fixed point
        results = np.zeros((nw, n, self.max_wraps), dtype=int)
        self._sweep(state, np.arange(nw), frames, None, results)
        self._converge(state, frames, results)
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

    def _converge(self, state, frames, results):
        """Paths with several wrap objects: OpenSim's repeated sweeps, run to the fixed point.
        Each round solves the fixed point for the segments the last sweep chose (Newton), then a
        full sweep confirms those segments (or changes them, and another round follows), frame by
        frame, for at most ``MAX_ROUNDS`` rounds."""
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
        rows = np.arange(nw)
        mi = np.arange(self.ni)
        tol = STATIONARY_TOLERANCE if self.W.stationary.all() else SWEEP_TOLERANCE
        todo = np.ones(n, dtype=bool)
        for _ in range(MAX_ROUNDS):
            # the fixed point for the segments chosen by the last full sweep (Newton; where a wrap
            # stops wrapping on its segment, the full sweep that follows chooses again)
            self._newton(state, frames, tol, todo)
            # a full sweep confirms the segments (OpenSim's semantics) or changes them
            before = np.where(state["on"][mi][..., None, None], state["Tloc"][mi], 0.0)
            on_before = state["on"][mi].copy()
            self._sweep(state, rows, frames, swapped)
            after = np.where(state["on"][mi][..., None, None], state["Tloc"][mi], 0.0)
            moved = np.max(np.abs(after - before), axis=(0, 2, 3)) >= tol
            todo = moved | np.any(on_before != state["on"][mi], axis=0)
            if not np.any(todo):
                return
        # frames still changing after MAX_ROUNDS sit on a transition between wrap states (the
        # last full sweep's path is kept, as OpenSim keeps its last sweep)

    def _neighbours(self, state, frames):
        """state["nb"] (ni, n, 2): the node slots before T1 and after T2 of every active wrap,
        in the current path order."""
        order, _, _ = self._sorted(state, np.arange(self.nw))
        rank = np.argsort(order, axis=-1)
        ii, ff = np.nonzero(state["on"])
        r, s1 = self.i_row[ii], self.i_slot1[ii]
        k1 = rank[r, ff, s1]
        state["nb"][ii, ff, 0] = order[r, ff, k1 - 1]
        state["nb"][ii, ff, 1] = order[r, ff, k1 + 2]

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
        st, en = self.W.start[inst], self.W.end[inst]
        inr = pt_act & (idx >= st[..., None]) & (idx <= en[..., None])
        has = inr.any(-1) & self.W.active[inst]
        kmin = np.argmax(inr, axis=-1).astype(float)
        kmax = (Pm - 1 - np.argmax(inr[..., ::-1], axis=-1)).astype(float)
        valid = (As[..., :-1] & As[..., 1:] & (Ks[..., :-1] >= kmin[..., None]) & (Ks[..., 1:] <= kmax[..., None])
                 & ~((Os[..., :-1] == Os[..., 1:]) & (Os[..., :-1] >= 0)) & has[..., None])
        ri, fi, ci = np.nonzero(valid)
        if ri.size == 0:
            return np.zeros((nr, n), dtype=int)
        pos, rw = state["pos"], rows[ri]
        ii = inst[ri, fi]
        Rw, ow = state["Rw"][ii, fi], state["ow"][ii, fi]
        e1 = np.einsum("vba,vb->va", Rw, pos[rw, fi, order[ri, fi, ci]] - ow)
        e2 = np.einsum("vba,vb->va", Rw, pos[rw, fi, order[ri, fi, ci + 1]] - ow)
        # the tangent points only where the cheap code says the segment may wrap
        code = self.W.precode(ii, e1, e2)
        may = np.flatnonzero(code >= WRAPPED)
        change = np.zeros(ii.size)
        T1v, T2v = np.zeros((ii.size, 3)), np.zeros((ii.size, 3))
        if may.size:
            code_k, T1, T2, arc = self.W.solve(ii[may], e1[may], e2[may], with_d=False, pre=code[may])
            code[may] = code_k
            T1v[may], T2v[may] = T1.v, T2.v
            Lw = np.linalg.norm(e1[may] - T1.v, axis=1) + arc.v + np.linalg.norm(T2.v - e2[may], axis=1)
            change[may] = Lw - np.linalg.norm(e1[may] - e2[may], axis=1)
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
        t1, t2 = T1v[v], T2v[v]
        R_, o_ = state["Rw"][i_on, ff], state["ow"][i_on, ff]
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
        Rw, ow = state["Rw"][ii, ff], state["ow"][ii, ff]
        Xp, Xn = pos[r_of, ff, prev_slot], pos[r_of, ff, next_slot]
        e1 = np.einsum("vba,vb->va", Rw, Xp - ow)
        e2 = np.einsum("vba,vb->va", Rw, Xn - ow)
        # derivatives only matter where some wrap is not a shortest path (else c = 0, lambda = 0)
        need_d = not bool(self.W.stationary.all())
        code, T1, T2, arc = self.W.solve(ii, e1, e2, with_d=need_d)
        pos[r_of, ff, s1] = np.einsum("vab,vb->va", Rw, T1.v) + ow
        pos[r_of, ff, s1 + 1] = np.einsum("vab,vb->va", Rw, T2.v) + ow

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
        wrench = np.zeros((self.ni, n, 6))
        if need_d:  # (else lambda = 0: no extra forces)
            # c: what each wrap's tangent points and arc feed back, in its local end-point variables
            Ft1 = np.einsum("vba,vb->va", Rw, F[r_of, ff, s1])
            Ft2 = np.einsum("vba,vb->va", Rw, F[r_of, ff, s1 + 1])
            c = (np.einsum("kva,va->vk", T1.d, Ft1) + np.einsum("kva,va->vk", T2.d, Ft2) + arc.d.T)  # (nv, 6)
            lam = self._adjoint(ii, ff, r_of, prev_slot, next_slot, Rw, T1.d.transpose(1, 2, 0),
                                T2.d.transpose(1, 2, 0), c, n)
            g1 = np.einsum("vab,vb->va", Rw, lam[:, :3])
            g2 = np.einsum("vab,vb->va", Rw, lam[:, 3:])
            # end points pulled (whatever body carries them), the wrap's body pulled back there
            np.add.at(F, (r_of, ff, prev_slot), g1)
            np.add.at(F, (r_of, ff, next_slot), g2)
            wrench[ii, ff, :3] = -(g1 + g2)
            wrench[ii, ff, 3:] = -(cross(Xp, g1) + cross(Xn, g2))
        for s in (s1, s1 + 1):
            f = F[r_of, ff, s]
            x = pos[r_of, ff, s]
            wrench[ii, ff, :3] += f
            wrench[ii, ff, 3:] += cross(x, f)
        point_force = -F[self.pt_rows, :, self.pt_slots]  # (Q, n, 3)
        seg = np.full((self.ni, n), -1)
        seg[ii, ff] = np.floor(state["key"][r_of, ff, s1]).astype(int)
        return lengths, point_force, -wrench, seg

    def _coupling(self, ii, ff, prev_slot, next_slot, Rw, JT1, JT2, n, tangent_space: bool):
        """The linearized coupling of each path's wraps, one dense (6W x 6W) matrix per (path,
        frame) (W = most wraps on a path; unused blocks are identity).

        For wrap i with end points e_i = (e1, e2) (local) and tangent points X_i = (T1, T2)
        (local), J_i = dX_i/de_i (6 x 6, rows JT1 then JT2); an end point that is a tangent point
        of wrap v (its T2 for e1, its T1 for e2) gives de_i/dX_v = R_i^T R_v. Returns
        ``A = I - C J`` (variables e, ``tangent_space`` False) or ``I - J C`` (variables X),
        one matrix per (path, frame) with an active wrap (in path row * n + frame order), and
        each active wrap's index (matrix, slot = 6 * pos).
        """
        Wm = self.max_wraps
        nv = ii.size
        r_of = self.i_row[ii]
        rowf = r_of * n + ff
        used = np.bincount(rowf, minlength=self.nw * n) > 0
        rowf = (np.cumsum(used) - 1)[rowf]  # compact: only the (path, frame) pairs in use
        pos = self.W.pos[ii]
        A = np.zeros((int(used.sum()), 6 * Wm, 6 * Wm))
        A[:, np.arange(6 * Wm), np.arange(6 * Wm)] = 1.0
        where_v = np.full((self.ni, n), -1)
        where_v[ii, ff] = np.arange(nv)
        J = np.concatenate([JT1, JT2], axis=1)  # (nv, 6, 6): d(T1, T2) / d(e1, e2)
        for side, nb_slot, part in ((0, prev_slot, 1), (1, next_slot, 0)):
            j_inst = self.slot_inst[r_of, nb_slot]
            has = j_inst >= 0
            if not np.any(has):
                continue
            v = np.flatnonzero(has)
            vo = where_v[j_inst[v], ff[v]]
            C = np.einsum("vba,vbc->vac", Rw[v], Rw[vo])  # de_side(i) / dT_part(j) (3 x 3)
            if tangent_space:
                # rows X_i (6), cols T_part of j: J_i[:, e_side] C
                blk = np.einsum("vka,vac->vkc", J[v][:, :, 3 * side:3 * side + 3], C)
                rr = 6 * pos[v][:, None, None] + np.arange(6)[None, :, None]
                cc = 6 * self.W.pos[j_inst[v]][:, None, None] + 3 * part + np.arange(3)[None, None, :]
            else:
                # rows e_side of i (3), cols e of j (6): C J_j[T_part rows]
                blk = np.einsum("vac,vck->vak", C, J[vo][:, 3 * part:3 * part + 3, :])
                rr = 6 * pos[v][:, None, None] + 3 * side + np.arange(3)[None, :, None]
                cc = 6 * self.W.pos[j_inst[v]][:, None, None] + np.arange(6)[None, None, :]
            M = 6 * Wm
            flat = (rowf[v][:, None, None] * M + rr) * M + cc
            A.reshape(-1)[flat.ravel()] -= blk.ravel()  # (distinct entries)
        return A, rowf, 6 * pos

    def _adjoint(self, ii, ff, r_of, prev_slot, next_slot, Rw, JT1, JT2, c, n):
        """lambda = (I - M)^-T c per (path, frame); M couples a wrap's end points to the
        tangent points of the wraps next to it (none for a wrap between path points)."""
        if ii.size == 0:
            return c.copy()
        A, rowf, off = self._coupling(ii, ff, prev_slot, next_slot, Rw, JT1, JT2, n, tangent_space=False)
        b = np.zeros(A.shape[:2])
        b[rowf[:, None], off[:, None] + np.arange(6)] = c
        sol = np.linalg.solve(np.transpose(A, (0, 2, 1)), b[..., None])[..., 0]
        return sol[rowf[:, None], off[:, None] + np.arange(6)]

    def _newton(self, state, frames, tol, todo):
        """Newton's method on the paths' fixed point X = Phi(E(X)) (X: all tangent points,
        E: each wrap's end points from its neighbours, Phi: the wraps), with the segments
        fixed, in the frames ``todo`` (n,) bool. Returns the frames where it did not converge
        or a wrap stopped wrapping on its segment (n,) bool."""
        n = frames.size
        todo = todo.copy()
        failed = np.zeros(n, dtype=bool)
        self._neighbours(state, frames)  # the path order does not change during the iteration
        for _ in range(MAX_NEWTON):
            ii, ff = np.nonzero(state["on"] & todo[None, :])
            if ii.size == 0:
                return failed
            r_of = self.i_row[ii]
            nb = state["nb"][ii, ff]
            Rw, ow = state["Rw"][ii, ff], state["ow"][ii, ff]
            e1 = np.einsum("vba,vb->va", Rw, state["pos"][r_of, ff, nb[:, 0]] - ow)
            e2 = np.einsum("vba,vb->va", Rw, state["pos"][r_of, ff, nb[:, 1]] - ow)
            code, T1, T2, _ = self.W.solve(ii, e1, e2, with_d=True)
            lost = np.zeros(n, dtype=bool)
            lost[ff[code < WRAPPED]] = True
            phi = np.concatenate([T1.v, T2.v], axis=1)
            X = state["Tloc"][ii, ff].reshape(-1, 6)
            F = X - phi
            err = np.zeros((self.ni, n))
            err[ii, ff] = np.max(np.abs(F), axis=1)
            err = err.max(axis=0)
            done = (err < tol) & ~lost
            d = done[ff]
            if np.any(d):
                self._set_tangents(state, ii[d], ff[d], r_of[d], T1.v[d], T2.v[d])
            failed |= lost
            todo &= ~(done | lost)
            keep = todo[ff]
            if not np.any(keep):
                return failed
            ii, ff, r_of, nb, Rw, F, X = ii[keep], ff[keep], r_of[keep], nb[keep], Rw[keep], F[keep], X[keep]
            T1d, T2d = T1.d[:, keep].transpose(1, 2, 0), T2.d[:, keep].transpose(1, 2, 0)
            A, rowf, off = self._coupling(ii, ff, nb[:, 0], nb[:, 1], Rw, T1d, T2d, n, tangent_space=True)
            b = np.zeros(A.shape[:2])
            b[rowf[:, None], off[:, None] + np.arange(6)] = -F
            sol = np.linalg.solve(A, b[..., None])[..., 0]
            step = sol[rowf[:, None], off[:, None] + np.arange(6)]
            Xn = X + step
            self._set_tangents(state, ii, ff, r_of, Xn[:, :3], Xn[:, 3:])
            # quadratic convergence: a step this small leaves an error of its square
            small = np.zeros((self.ni, n))
            small[ii, ff] = np.max(np.abs(step), axis=1)
            small = small.max(axis=0)
            todo &= ~((small < np.sqrt(tol) * 1e-2) & todo)
        return failed | todo

    def _set_tangents(self, state, ii, ff, r_of, t1, t2):
        Rw, ow = state["Rw"][ii, ff], state["ow"][ii, ff]
        s1 = self.i_slot1[ii]
        state["Tloc"][ii, ff, 0] = t1
        state["Tloc"][ii, ff, 1] = t2
        state["pos"][r_of, ff, s1] = np.einsum("vab,vb->va", Rw, t1) + ow
        state["pos"][r_of, ff, s1 + 1] = np.einsum("vab,vb->va", Rw, t2) + ow
