"""Muscle path geometry at one state, lean enough for a right-hand side evaluated thousands of
times per simulated second.

The same physics as :class:`biomech.path.geometry.CompiledPaths` (fixed, conditional and
moving path points; lengths as sums of straight segments; moment arms ``r = -dl/dq`` from the
unit tension's pulls mapped through the world joint Jacobians; moving points adding
``f . dp/dq`` on their own coordinate), specialised to a single state: the body placements
and joint Jacobians come from the caller (computed once per right-hand side and shared with
loads and contact); the points are stored grouped by (muscle, body) so that their pulls sum
to one wrench per pair without a gather; the moving-point functions are one
:class:`~biomech.forward.function_bank.FunctionBank`; the segment topology of each pattern of
active conditional points is kept between calls. The tests check it against
:func:`biomech.muscle_geometry` to round-off. Paths over wrap objects are not handled here
(:attr:`PathEvaluator.supported` is False; the caller then uses the general evaluator).
"""
from __future__ import annotations

import numpy as np
from scipy import sparse

from biomech.errors import ModelError
from biomech.forward.function_bank import FunctionBank
from biomech.path.points import CONDITIONAL_TOLERANCE


class PathEvaluator:
    """All muscle paths of ``model`` (from ``model.muscles.specs``), for one state at a time.

    Body slot 0 is ground, slot ``1 + b`` model body ``b`` (``model.body_names`` order).
    """

    def __init__(self, model):
        specs = model.muscles.specs
        self.model = model
        self.nm = len(specs)
        self.nq = model.nq
        self.wraps = tuple(s.name for s in specs if s.wraps)
        self.supported = not self.wraps
        cindex = {n: i for i, n in enumerate(model.coord_names)}
        slot = {"ground": 0, **{b: i + 1 for i, b in enumerate(model.body_names)}}
        muscle, body, loc = [], [], []
        cond_pt, cond_coord, cond_lo, cond_hi = [], [], [], []
        moving = []  # (path index, R0, p0, default location, [(axis, fn, coord, lo, hi)])
        for m, spec in enumerate(specs):
            for pt in spec.points:
                if pt.body not in slot:
                    raise ModelError(f"{model.source}: muscle {spec.name!r}: path point {pt.name!r} is on body "
                                     f"{pt.body!r}, which does not exist")
                k = len(muscle)
                muscle.append(m)
                body.append(slot[pt.body])
                X = np.asarray(pt.X_body_frame, dtype=float)
                loc.append(X[:3, :3] @ pt.location + X[:3, 3])
                if pt.kind == "conditional":
                    cond_pt.append(k)
                    cond_coord.append(cindex[pt.coordinate] if pt.coordinate is not None else -1)
                    cond_lo.append(pt.range[0] - CONDITIONAL_TOLERANCE)
                    cond_hi.append(pt.range[1] + CONDITIONAL_TOLERANCE)
                elif pt.kind == "moving":
                    axes = []
                    for ax, (fn, cn) in enumerate(zip(pt.functions, pt.coordinates)):
                        if fn is None:
                            continue
                        ci = cindex[cn] if cn is not None else -1
                        lo, hi = (model.coord_range[ci] if ci >= 0 else (0.0, 0.0))
                        axes.append((ax, fn, ci, float(lo), float(hi)))
                    moving.append((k, X[:3, :3].copy(), X[:3, 3].copy(), np.asarray(pt.location, float).copy(), axes))
        self.n_points = P = len(muscle)
        pt_muscle = np.array(muscle, dtype=int)
        pt_body = np.array(body, dtype=int)
        self.pt_muscle = pt_muscle  # path order
        self.cond_pt = np.array(cond_pt, dtype=int)
        self.cond_coord = np.array(cond_coord, dtype=int)
        self.cond_lo = np.array(cond_lo, dtype=float)
        self.cond_hi = np.array(cond_hi, dtype=float)

        # storage order: points grouped by (muscle, body) pair
        pairs = sorted(set(zip(muscle, body)))
        pair_of = {pq: i for i, pq in enumerate(pairs)}
        pt_pair = np.array([pair_of[(m, b)] for m, b in zip(muscle, body)], dtype=int)
        order = np.argsort(pt_pair, kind="stable")  # storage position -> path index
        self.pos_of = np.empty(P, dtype=int)
        self.pos_of[order] = np.arange(P)  # path index -> storage position
        self.body = pt_body[order]
        self.loc1 = np.concatenate([np.array(loc, float).reshape(-1, 3)[order], np.ones((P, 1))], axis=1).T.copy()
        self._cols = np.arange(P)
        self.pair_starts = np.searchsorted(pt_pair[order], np.arange(len(pairs)))
        pair_muscle = np.array([m for m, _ in pairs], dtype=int)
        self.muscle_of_pair = sparse.csr_matrix((np.ones(len(pairs)), (pair_muscle, np.arange(len(pairs)))),
                                                shape=(self.nm, len(pairs)))
        pm = model.pin
        frame_ids = [0] + [int(f) for f in model.body_frame_ids]
        self.n_slots = len(frame_ids)
        support = np.zeros((self.n_slots, model.cmap.npin))
        for s, fid in enumerate(frame_ids):
            if s == 0:
                continue
            for j in pm.supports[pm.frames[fid].parentJoint]:
                if j > 0:
                    support[s, pm.joints[j].idx_v] = 1.0
        self.pair_support = support[[b for _, b in pairs]]  # (K, npin)

        # moving points: in-body location = c0 + B (f(x) - default), one bank for every function
        nk = len(moving)
        fns, self.mv_point, self.mv_coord, lo_, hi_, col_dirs, defaults = [], [], [], [], [], [], []
        self.mv_pos = np.array([self.pos_of[k] for k, *_ in moving], dtype=int)
        self.mv_body = pt_body[[k for k, *_ in moving]] if nk else np.zeros(0, int)
        c0 = np.zeros((nk, 3))
        B = np.zeros((nk, 3, 0))
        cols = []
        for r, (k, R0, p0, default, axes) in enumerate(moving):
            c0[r] = R0 @ default + p0
            for ax, fn, ci, lo, hi in axes:
                fns.append(fn)
                self.mv_point.append(r)
                self.mv_coord.append(ci)
                lo_.append(lo), hi_.append(hi)
                col_dirs.append(R0[:, ax])
                defaults.append(default[ax])
                cols.append((r, R0[:, ax]))
        nf = len(fns)
        B = np.zeros((nk * 3, nf))
        for f, (r, direction) in enumerate(cols):
            B[3 * r:3 * r + 3, f] = direction
        self.mv_c0 = c0
        self.mv_B = B
        self.mv_bank = FunctionBank(fns)
        self.mv_point = np.array(self.mv_point, dtype=int)
        self.mv_coord = np.array(self.mv_coord, dtype=int)
        self.mv_has_coord = self.mv_coord >= 0
        self.mv_lo = np.array(lo_, dtype=float)
        self.mv_hi = np.array(hi_, dtype=float)
        self.mv_dir = np.array(col_dirs, dtype=float).reshape(-1, 3).T.copy()  # (3, nf) in the body
        self.mv_default = np.array(defaults, dtype=float)
        self.mv_fbody = self.mv_body[self.mv_point] if nf else np.zeros(0, int)
        self.mv_fmuscle = pt_muscle[[moving[r][0] for r in self.mv_point]] if nf else np.zeros(0, int)
        self.mv_fpos = self.mv_pos[self.mv_point] if nf else np.zeros(0, int)
        self._nf = np.arange(nf)
        self._nk = np.arange(nk)
        # flat indices into (3 n_slots, k) products: row 3 body + axis, column k
        ax = np.arange(3)[:, None]
        self._gather = (3 * self.body[None, :] + ax) * P + np.arange(P)[None, :]
        self._mv_gather = (3 * self.mv_body[None, :] + ax) * nk + np.arange(nk)[None, :]
        self._mvf_gather = (3 * self.mv_fbody[None, :] + ax) * nf + np.arange(nf)[None, :]
        self._topology = {}

    def active(self, q: np.ndarray) -> np.ndarray:
        """(n_points,) bool, path order: the points in the path at user coordinates q."""
        active = np.ones(self.n_points, dtype=bool)
        if self.cond_pt.size:
            qc = np.where(self.cond_coord >= 0, q[np.maximum(self.cond_coord, 0)], np.nan)
            active[self.cond_pt] = (qc >= self.cond_lo) & (qc <= self.cond_hi)
        return active

    def switch_bounds(self) -> np.ndarray:
        """(k, 2) unique (user coordinate, value) at which some conditional point enters or
        leaves its path (range limits widened by OpenSim's tolerance)."""
        on = self.cond_coord >= 0
        rows = np.concatenate([np.column_stack([self.cond_coord[on], self.cond_lo[on]]),
                               np.column_stack([self.cond_coord[on], self.cond_hi[on]])])
        return np.unique(rows, axis=0) if rows.size else np.zeros((0, 2))

    def _segments(self, active: np.ndarray):
        """Segment ends (storage positions) and each segment's muscle for a pattern of active
        points (path order)."""
        key = active.tobytes()
        topo = self._topology.get(key)
        if topo is None:
            idx = np.flatnonzero(active)
            same = self.pt_muscle[idx[:-1]] == self.pt_muscle[idx[1:]]
            a, b = idx[:-1][same], idx[1:][same]
            seg_muscle = self.pt_muscle[a]
            counts = np.bincount(seg_muscle, minlength=self.nm)
            if np.any(counts == 0):
                names = [self.model.muscles.names[m] for m in np.flatnonzero(counts == 0)]
                raise ModelError(f"{self.model.source}: muscle(s) {', '.join(names)} have fewer than two active "
                                 "path points at this pose, so their length is undefined")
            topo = (self.pos_of[a], self.pos_of[b], seg_muscle)
            if len(self._topology) < 4096:
                self._topology[key] = topo
        return topo

    def evaluate(self, q: np.ndarray, X: np.ndarray, J: np.ndarray, Hmap: np.ndarray,
                 coord_col: np.ndarray | None = None, coord_gain: np.ndarray | None = None,
                 with_kinematic: bool = False, active: np.ndarray | None = None):
        """Lengths (nm,) m and moment arms (nm, ncols) at user coordinates ``q`` (nq,).

        ``X`` (1 + n_bodies, 4, 4): placements of ground and of every body frame; ``J`` (6,
        npin): Pinocchio's world joint Jacobian at the same pose; ``Hmap`` (npin, ncols) maps
        Pinocchio dofs to the output coordinates (the coordinate map's ``d q_pin / d q`` for user
        coordinates, or ``d q_pin / d z`` for free ones). A moving point's direct term on user
        coordinate c goes to column ``coord_col[c]`` (skipped if -1) times ``coord_gain[c]``;
        by default the columns are the user coordinates.

        These moment arms are OpenSim's: a moving point contributes ``f . dp/dq`` with the
        derivative at the *unclamped* coordinate (``MovingPathPoint::getdPointdQ``), also where the
        coordinate is beyond its range and the point is held at the range limit. There the true
        derivative of the length lacks that term; ``with_kinematic`` also returns those
        moment arms, ``(lengths, r, r_kinematic)`` (the same array where no point is held).
        ``active`` (n_points,) overrides which conditional points are in the path (default: from q)."""
        A = X[:, :3, :].reshape(-1, 4)  # every body transform, stacked: (3 n_slots, 4)
        pg = (A @ self.loc1).ravel()[self._gather]  # (3, P): every point in ground
        nf = self._nf.size
        if nf:
            x = np.where(self.mv_has_coord, q[np.maximum(self.mv_coord, 0)], 0.0)
            xc = np.where(self.mv_has_coord, np.clip(x, self.mv_lo, self.mv_hi), x)
            val, der, _ = self.mv_bank(xc)
            if np.any(xc != x):
                der = self.mv_bank(x)[1]  # OpenSim's getdPointdQ: derivative at the unclamped value
            inbody = self.mv_c0 + (self.mv_B @ (val - self.mv_default)).reshape(-1, 3)
            inb1 = np.concatenate([inbody.T, np.ones((1, inbody.shape[0]))], axis=0)
            pg[:, self.mv_pos] = (A @ inb1).ravel()[self._mv_gather]
            rot = (X[:, :3, :3].reshape(-1, 3) @ self.mv_dir).ravel()[self._mvf_gather]  # (3, nf)
            dpg = rot * der
        a, b, seg_muscle = self._segments(self.active(q) if active is None else active)
        d = pg[:, b] - pg[:, a]
        seg_len = np.sqrt(d[0] * d[0] + d[1] * d[1] + d[2] * d[2])
        u = d / np.where(seg_len > 0, seg_len, 1.0)
        lengths = np.bincount(seg_muscle, weights=seg_len, minlength=self.nm)
        f = np.zeros((3, self.n_points))
        f[:, a] = u  # a point starts at most one segment and ends at most one
        f[:, b] -= u
        # each point's pull as a wrench about the ground origin, summed per (muscle, body) pair
        w = np.empty((6, self.n_points))
        w[:3] = f
        w[3] = pg[1] * f[2] - pg[2] * f[1]
        w[4] = pg[2] * f[0] - pg[0] * f[2]
        w[5] = pg[0] * f[1] - pg[1] * f[0]
        W = np.add.reduceat(w, self.pair_starts, axis=1)  # (6, K)
        r_pin = self.muscle_of_pair @ ((W.T @ J) * self.pair_support)
        r = r_pin @ Hmap
        if nf:
            contrib = np.einsum("if,if->f", f[:, self.mv_fpos], dpg)
            on = self.mv_has_coord
            coord = np.maximum(self.mv_coord, 0)
            if coord_col is None:
                col, gain = coord, np.ones(nf)
            else:
                col, gain = coord_col[coord], coord_gain[coord]
                on = on & (col >= 0)
            flat = self.mv_fmuscle * r.shape[1] + np.maximum(col, 0)
            r += np.bincount(flat[on], weights=(contrib * gain)[on], minlength=r.size).reshape(r.shape)
            beyond = on & (xc != x)
            if with_kinematic and np.any(beyond):
                # the point is held at its coordinate's range limit: the true -dl/dq lacks its term
                r_kin = r - np.bincount(flat[beyond], weights=(contrib * gain)[beyond],
                                        minlength=r.size).reshape(r.shape)
                return lengths, r, r_kin
        if with_kinematic:
            return lengths, r, r
        return lengths, r
