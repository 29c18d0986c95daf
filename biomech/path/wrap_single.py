"""Paths with a single wrap object: which segment wraps, and the corrections to the straight
path's length and forces, vectorized over muscles and frames.

OpenSim (``GeometryPath::applyWrapObjects`` with one object) tries every segment between the
first and last active path point of the wrap's range, in path order: the first that cuts the
surface wraps (``MANDATORY``); otherwise, of the quadrant-forced candidates (``WRAPPED``), the
one that lengthens the path least.

The wrapped segment a -> b is replaced by ``L_w(e1, e2) = |e1 - T1| + arc + |T2 - e2|``, with
``e1, e2`` the segment's end points in the wrap frame and the tangent points and arc functions
of them. OpenSim's constructions are not shortest paths, so the gradient of ``L_w`` includes
the tangent points' motion: for cylinders it is OpenSim's construction differentiated in
reverse mode (:func:`biomech.path.wrap_cylinder.opensim_length_grad`), for spheres and
ellipsoids :mod:`biomech.path.wrap_jet` carries the derivatives
(:meth:`~biomech.path.wrap_instances.WrapInstances.solve_length_grad`). With
``g = dL_w / d(e1, e2)`` expressed in ground, a virtual motion changes L_w by
``g1 . (da - v_W(a)) + g2 . (db - v_W(b))`` (v_W: velocity of the wrap's body at that point),
so a unit tension pulls a with ``-g1``, b with ``-g2`` and the wrap's body with ``+g1`` at a
and ``+g2`` at b. For a shortest path ``g1`` is the unit vector from T1 to a and these are the
familiar forces along the straight parts.
"""
from __future__ import annotations

import numpy as np

from biomech.path.wrap_cylinder import MANDATORY, WRAPPED
from biomech.path.wrap_instances import WrapInstances, cross

_BIG = np.iinfo(np.int64).max


class SingleWraps:
    """Instances ``inst`` (indices into ``W``), each the only wrap object of its path;
    ``point_start[m]``: index of path m's first point in the flattened point arrays."""

    def __init__(self, W: WrapInstances, inst: np.ndarray, point_start: np.ndarray):
        self.W = W
        self.inst = np.asarray(inst, dtype=int)
        self.point_start = np.asarray(point_start, dtype=int)
        cand_inst, cand_pt, cand_last = [], [], []
        for i in self.inst:
            g0 = point_start[W.muscle[i]]
            for a in range(W.start[i], W.end[i]):
                cand_inst.append(i)
                cand_pt.append(g0 + a)
                cand_last.append(g0 + W.end[i])
        self.cand_inst = np.array(cand_inst, dtype=int)
        self.cand_pt = np.array(cand_pt, dtype=int)
        self.cand_last = np.array(cand_last, dtype=int)
        # candidates of an instance are contiguous: group starts for reduceat
        inst_of = {i: k for k, i in enumerate(self.inst)}
        self.cand_group = np.array([inst_of[i] for i in cand_inst], dtype=int)
        self.has_cand = np.bincount(self.cand_group, minlength=self.inst.size) > 0
        self.group_start = np.searchsorted(self.cand_group, np.arange(self.inst.size))
        # every (instance, point of its range), instance by instance: the points' local
        # coordinates are computed once per row, each candidate's ends being rows r, r + 1
        kp, ki, first = [], [], {}
        for i in self.inst:
            g0 = point_start[W.muscle[i]]
            first[i] = len(kp)
            for a in range(W.start[i], W.end[i] + 1):
                kp.append(g0 + a)
                ki.append(i)
        self.k_pt = np.array(kp, dtype=int)
        self.k_inst = np.array(ki, dtype=int)
        self.cand_row = np.array([first[i] + (p - point_start[W.muscle[i]] - W.start[i])
                                  for i, p in zip(cand_inst, cand_pt)], dtype=int)

    def evaluate(self, Rw, ow, pg, succ, valid, lengths, forces, wrench):
        """Apply the wraps at n frames, in place.

        Rw, ow: wrap frames of all instances of ``W`` (ni, n, 3, 3), (ni, n, 3); pg (P, n, 3)
        path points; succ (P, n) the next active point of each point's path (None: the next
        point), valid (P, n) whether point and successor are active; lengths (nm, n) and
        forces (P, n, 3) of the straight paths, corrected here; wrench (ni, n, 6) receives the
        unit-tension wrench on each wrap's body (force, moment about the ground origin).
        Returns seg (len(inst), n) int: the index (0-based, in its path) of the first point of
        the wrapped segment, -1 where the path does not wrap.
        """
        n = pg.shape[1]
        ns = self.inst.size
        on = np.full((ns, n), -1)
        if self.cand_pt.size == 0:
            return on
        a = self.cand_pt
        b = (a + 1)[:, None] if succ is None else succ[a]
        b = np.broadcast_to(b, (a.size, n))
        ok = valid[a] & (b <= self.cand_last[:, None]) & self.W.active[self.cand_inst][:, None]
        cc, ff = np.nonzero(ok)
        if cc.size == 0:
            return on
        ii = self.cand_inst[cc]
        if cc.size == ok.size and succ is None:  # every candidate at every frame: whole blocks
            ki = self.k_inst
            x = np.take(pg, self.k_pt, axis=0) - np.take(ow, ki, axis=0)
            loc = np.einsum("knba,knb->kna", np.take(Rw, ki, axis=0), x)
            e1 = np.take(loc, self.cand_row, axis=0).reshape(-1, 3)
            e2 = np.take(loc, self.cand_row + 1, axis=0).reshape(-1, 3)
        else:
            bb = b[cc, ff]
            R_, o_ = Rw[ii, ff], ow[ii, ff]
            e1 = np.einsum("vba,vb->va", R_, pg[a[cc], ff] - o_)
            e2 = np.einsum("vba,vb->va", R_, pg[bb, ff] - o_)
        # a cheap code first; the tangent points (the expensive part) are placed here only where
        # an (instance, frame) has several candidates that may wrap: with one, it is the choice,
        # and the pass with derivatives below confirms it
        code = self.W.precode(ii, e1, e2)
        may = code >= WRAPPED
        flat = self.cand_group[cc] * n + ff
        count = np.bincount(flat, weights=may, minlength=ns * n)
        several = may & (count[flat] >= 2)
        change = np.zeros(cc.size)
        if np.any(several):
            k = np.flatnonzero(several)
            code_k, T1, T2, arc = self.W.solve(ii[k], e1[k], e2[k], with_d=False, pre=code[k])
            code[k] = code_k
            Lw = np.linalg.norm(e1[k] - T1.v, axis=1) + arc.v + np.linalg.norm(T2.v - e2[k], axis=1)
            change[k] = Lw - np.linalg.norm(e1[k] - e2[k], axis=1)
        # per (instance, frame): the first mandatory candidate, else the least lengthening one
        cidx = np.full((a.size, n), _BIG)
        cidx[cc, ff] = np.where(code == MANDATORY, cc, _BIG)
        first_m = np.minimum.reduceat(cidx, self.group_start, axis=0)
        ch = np.full((a.size, n), np.inf)
        ch[cc, ff] = np.where(code == WRAPPED, change, np.inf)
        best = np.minimum.reduceat(ch, self.group_start, axis=0)
        at_best = (ch == best[self.cand_group]) & np.isfinite(ch)
        cidx_w = np.where(at_best, np.arange(a.size)[:, None], _BIG)
        first_w = np.minimum.reduceat(cidx_w, self.group_start, axis=0)
        choice = np.where(first_m < _BIG, first_m, first_w)
        choice = np.where(self.has_cand[:, None], choice, _BIG)
        gs, fs = np.nonzero(choice < _BIG)
        if gs.size == 0:
            return on
        c = choice[gs, fs]
        i = self.cand_inst[c]
        pa, pb = a[c], b[c, fs]
        R_, o_ = Rw[i, fs], ow[i, fs]
        xa, xb = pg[pa, fs], pg[pb, fs]
        e1 = np.einsum("vba,vb->va", R_, xa - o_)
        e2 = np.einsum("vba,vb->va", R_, xb - o_)
        row = np.full((a.size, n), -1)
        row[cc, ff] = np.arange(cc.size)
        code, T1, T2, arc, Lw, g = self.W.solve_length_grad(i, e1, e2, code[row[c, fs]])
        keep = code >= WRAPPED  # a lone candidate whose tangent points both lie beyond the ends
        if not np.all(keep):
            k = np.flatnonzero(keep)
            gs, fs, i, pa, pb, R_, xa, xb, Lw, g = (x[k] for x in (gs, fs, i, pa, pb, R_, xa, xb, Lw, g))
        on[gs, fs] = pa - self.point_start[self.W.muscle[i]]
        seg = xb - xa
        seg_len = np.linalg.norm(seg, axis=1)
        u = seg / np.where(seg_len > 0, seg_len, 1.0)[:, None]
        m = self.W.muscle[i]
        lengths[m, fs] += Lw - seg_len
        G1 = np.einsum("vab,vb->va", R_, g[:, :3])
        G2 = np.einsum("vab,vb->va", R_, g[:, 3:])
        forces[pa, fs] += -G1 - u
        forces[pb, fs] += -G2 + u
        wrench[i, fs, :3] += G1 + G2
        wrench[i, fs, 3:] += cross(xa, G1) + cross(xb, G2)
        return on
