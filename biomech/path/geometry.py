"""Musculotendon lengths, lengthening speeds and moment arms of all muscles at once.

A unit tension along a path pulls each of its points along the adjacent segments; summed
per (muscle, body) these pulls are wrenches, and mapping them through Pinocchio's world
joint Jacobians gives the moment-arm rows ``r = -dl/dq`` (OpenSim's definition: a positive
moment arm means tension increases the coordinate). Moving path points add
``f . dp/dq`` on their own coordinates. Paths over wrap surfaces are handled by
:mod:`biomech.path.wrapping`, which returns the forces on their path points and the wrenches
on the wrap surfaces' bodies (tangent points and arcs included). Nothing is finite-differenced.

Body poses and world Jacobians come from a vectorized forward kinematics over all frames
(the Pinocchio models here are chains of one-dof revolute / prismatic joints).

Shapes: ``q``, ``v`` are ``(nq,)`` or ``(n_frames, nq)``; results carry the same leading
axis: lengths ``(…, nm)`` m, speeds ``(…, nm)`` m/s, moment arms ``(…, nm, nq)`` m (or m/m
for translational coordinates).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy import sparse

from biomech.errors import ModelError, SolverError
from biomech.path.points import CONDITIONAL_TOLERANCE, MusclePathSpec
from biomech.path.wrapping import WrapEngine


@dataclass(frozen=True)
class MuscleGeometry:
    """Lengths (…, nm) m, lengthening speeds (…, nm) m/s (None without v), moment arms (…, nm, nq)."""

    lengths: np.ndarray
    speeds: np.ndarray | None
    moment_arms: np.ndarray


class CompiledPaths:
    """All muscle paths of a model flattened into arrays for vectorized evaluation.

    Built once with the model (immutable afterwards). ``bodies`` indexes are 0 for ground
    and 1 + the model body index otherwise.
    """

    def __init__(self, model, paths: list[MusclePathSpec]):
        self.names = tuple(p.name for p in paths)
        self.nm = len(paths)
        nq, npin = model.nq, model.cmap.npin
        cindex = {n: i for i, n in enumerate(model.coord_names)}
        body_slot = {"ground": 0, **{b: i + 1 for i, b in enumerate(model.body_names)}}
        self.frame_ids = [0] + [int(f) for f in model.body_frame_ids]  # pin frame per body slot

        muscle, body, loc = [], [], []
        cond_pt, cond_coord, cond_lo, cond_hi = [], [], [], []
        self.moving = []  # (point index, body slot, R0 (3,3), p0 (3,), [(axis, fn, coord idx, lo, hi)], default loc)
        for m, path in enumerate(paths):
            for pt in path.points:
                if pt.body not in body_slot:
                    raise ModelError(f"{model.source}: muscle {path.name!r}: path point {pt.name!r} is on body "
                                     f"{pt.body!r}, which does not exist")
                k = len(muscle)
                muscle.append(m)
                body.append(body_slot[pt.body])
                X = pt.X_body_frame
                loc.append(X[:3, :3] @ pt.location + X[:3, 3])
                if pt.kind == "conditional":
                    cond_pt.append(k)
                    cond_coord.append(cindex[pt.coordinate] if pt.coordinate is not None else -1)
                    cond_lo.append(pt.range[0])
                    cond_hi.append(pt.range[1])
                elif pt.kind == "moving":
                    axes = []
                    for ax, (fn, cn) in enumerate(zip(pt.functions, pt.coordinates)):
                        if fn is None:
                            continue
                        ci = cindex[cn] if cn is not None else -1
                        lo, hi = (model.coord_range[ci] if ci >= 0 else (0.0, 0.0))
                        axes.append((ax, fn, ci, float(lo), float(hi)))
                    self.moving.append((k, body_slot[pt.body], X[:3, :3].copy(), X[:3, 3].copy(), axes,
                                        pt.location.copy()))
        self.pt_muscle = np.array(muscle, dtype=int)
        self.pt_body = np.array(body, dtype=int)
        self.pt_loc = np.array(loc, dtype=float).reshape(-1, 3)
        self.n_points = self.pt_muscle.size
        self.cond_pt = np.array(cond_pt, dtype=int)
        self.cond_coord = np.array(cond_coord, dtype=int)
        self.cond_lo = np.array(cond_lo, dtype=float) - CONDITIONAL_TOLERANCE
        self.cond_hi = np.array(cond_hi, dtype=float) + CONDITIONAL_TOLERANCE
        # wraps the engine can use (a resolved surface); others are reported in has_wrapping
        usable = [p if all(hasattr(w, "surface") for w in p.wraps) else _without_wraps(p) for p in paths]
        self.has_wrapping = tuple(p.name for p, u in zip(paths, usable) if p.wraps and not u.wraps)
        point_start = np.searchsorted(self.pt_muscle, np.arange(self.nm))
        self.wraps = WrapEngine(usable, point_start, body_slot)

        # (muscle, body) pairs for wrench sums (path points' bodies and wrap surfaces' bodies),
        # and which Pinocchio dofs move each body slot.
        pairs = set(zip(self.pt_muscle.tolist(), self.pt_body.tolist()))
        if self.wraps.nw:
            inst_pairs = list(zip(self.wraps.inst_muscle.tolist(), self.wraps.inst_body.tolist()))
            pairs |= set(inst_pairs)
        pairs = sorted(pairs)
        pair_of = {pq: i for i, pq in enumerate(pairs)}
        self.pt_pair = np.array([pair_of[(a, b)] for a, b in zip(self.pt_muscle, self.pt_body)], dtype=int)
        self.inst_pair = (np.array([pair_of[pq] for pq in inst_pairs], dtype=int) if self.wraps.nw
                          else np.zeros(0, dtype=int))
        self.pair_muscle = np.array([a for a, _ in pairs], dtype=int)
        self.pair_body = np.array([b for _, b in pairs], dtype=int)
        self.pair_incidence = sparse.csr_matrix(
            (np.ones(self.n_points), (self.pt_pair, np.arange(self.n_points))), shape=(len(pairs), self.n_points))
        nbs = len(self.frame_ids)
        support = np.zeros((nbs, npin))
        pm = model.pin
        for slot, fid in enumerate(self.frame_ids):
            if slot == 0:
                continue
            jid = pm.frames[fid].parentJoint
            for s in pm.supports[jid]:
                if s > 0:
                    support[slot, pm.joints[s].idx_v] = 1.0
        self.support = support
        # muscle x pair incidence with the support mask folded in: (nm, npairs) and (npairs, npin)
        self.muscle_of_pair = sparse.csr_matrix(
            (np.ones(len(pairs)), (self.pair_muscle, np.arange(len(pairs)))), shape=(self.nm, len(pairs)))
        self.pair_support = support[self.pair_body]  # (npairs, npin)
        # moment arms are assembled body by body: the pairs on a body and the dofs that move it
        self._by_body = []
        for b in range(nbs):
            ks = np.flatnonzero(self.pair_body == b)
            dofs = np.flatnonzero(support[b])
            if ks.size and dofs.size:
                self._by_body.append((ks, self.pair_muscle[ks], dofs))
        # each point's successor on its path (static when no point is conditional)
        nxt = np.arange(1, self.n_points + 1)
        last = np.r_[self.pt_muscle[1:] != self.pt_muscle[:-1], True]
        self._succ = np.where(last, -1, nxt)
        self._muscle_start = np.searchsorted(self.pt_muscle, np.arange(self.nm))
        self._max_points = int(np.max(np.bincount(self.pt_muscle, minlength=self.nm))) if self.nm else 0
        self._coupled = not model.cmap.is_identity
        self._points_by_body = [(b, np.flatnonzero(self.pt_body == b)) for b in np.unique(self.pt_body)]
        pin_coord = np.asarray(model.cmap.pin_coord, dtype=int)
        self._first_dof = np.array([np.flatnonzero(pin_coord == c)[0] if np.any(pin_coord == c) else 0
                                    for c in range(nq)], dtype=int)
        self._extra_dofs = [(c, j) for c in range(nq) for j in np.flatnonzero(pin_coord == c)[1:]]
        self._unused = np.array([not np.any(pin_coord == c) for c in range(nq)], dtype=bool)
        self._nq = nq
        self._npin = npin
        self._compile_kinematics(pm)

    @staticmethod
    def _pin_derivatives(cmap, q):
        """d q_pin_k / d q_coord(k) (n, npin) (the coordinate map's first derivatives only)."""
        d1 = np.ones(q.shape[:-1] + (cmap.npin,))
        for k in cmap._nonident:
            d1[..., k] = cmap.functions[k].d1(q[..., cmap.pin_coord[k]])
        return d1

    def _successors(self, active: np.ndarray) -> np.ndarray:
        """(P, n): index of the next active point of the same path, -1 if none."""
        P = self.n_points
        succ = np.full((P, active.shape[0]), -1)
        act = active.T
        for step in range(self._max_points - 1, 0, -1):  # nearest wins: longest step first
            k = np.arange(P - step)
            same = self.pt_muscle[k] == self.pt_muscle[k + step]
            ok = same[:, None] & act[k + step]
            succ[k] = np.where(ok, (k + step)[:, None], succ[k])
        return succ

    # ------------------------------------------------------------------ kinematics
    def _compile_kinematics(self, pm):
        """Joint chain of the Pinocchio model as arrays for :meth:`_body_kinematics`."""
        joints = []
        for j in range(1, pm.njoints):
            jm = pm.joints[j]
            sc = jm.shortname()
            if jm.nq != 1 or jm.nv != 1 or sc not in ("JointModelRevoluteUnaligned", "JointModelPrismaticUnaligned",
                                                       "JointModelRX", "JointModelRY", "JointModelRZ",
                                                       "JointModelPX", "JointModelPY", "JointModelPZ"):
                raise ModelError(f"muscle geometry: Pinocchio joint {pm.names[j]!r} is a {sc}; only one-dof "
                                 "revolute and prismatic joints are supported")
            if sc.endswith("Unaligned"):
                axis = np.array(jm.extract().axis, dtype=float)
            else:
                axis = np.eye(3)["XYZ".index(sc[-1])]
            revolute = "Revolute" in sc or sc[-2] == "R"
            pl = pm.jointPlacements[j]
            K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            Rpl = np.array(pl.rotation)
            joints.append((int(pm.parents[j]), revolute, Rpl, Rpl @ K, Rpl @ K @ K, np.array(pl.translation),
                           Rpl @ axis, jm.idx_q, jm.idx_v, axis))
        self._joints = joints
        self._frame_joint = np.array([pm.frames[f].parentJoint for f in self.frame_ids], dtype=int)
        self._frame_R = np.array([np.array(pm.frames[f].placement.rotation) for f in self.frame_ids])
        self._frame_p = np.array([np.array(pm.frames[f].placement.translation) for f in self.frame_ids])

    def _body_kinematics(self, model, qp: np.ndarray, data: pin.Data | None = None):
        """Per body slot and frame: rotations (nbs, n, 3, 3), origins (nbs, n, 3); and the
        world joint Jacobians (n, 6, npin) (spatial velocity at the ground origin, as
        Pinocchio's ``computeJointJacobians``)."""
        n = qp.shape[0]
        nj = len(self._joints) + 1
        Rj = np.empty((nj, n, 3, 3))
        pj = np.empty((nj, n, 3))
        Rj[0] = np.eye(3)
        pj[0] = 0.0
        J = np.zeros((n, 6, self._npin))
        for j, (parent, revolute, A0, A1, A2, t, a_par, iq, iv, axis) in enumerate(self._joints, start=1):
            x = qp[:, iq]
            Rp, pp = Rj[parent], pj[parent]
            if revolute:
                s, c = np.sin(x), np.cos(x)
                Rj[j] = np.matmul(Rp, A0 + s[:, None, None] * A1 + (1.0 - c)[:, None, None] * A2)
                pj[j] = pp + Rp @ t
                w = Rp @ a_par
                J[:, 3:, iv] = w
                J[:, :3, iv] = np.cross(pj[j], w)
            else:
                Rj[j] = Rp @ A0
                pj[j] = pp + np.einsum("nab,nb->na", Rp, t + x[:, None] * a_par[None, :])
                J[:, :3, iv] = Rp @ a_par
        fj = self._frame_joint
        R = np.matmul(Rj[fj], self._frame_R[:, None])
        p = np.einsum("snab,sb->sna", Rj[fj], self._frame_p) + pj[fj]
        return R, p, J

    def evaluate(self, model, q: np.ndarray, v: np.ndarray | None = None, data: pin.Data | None = None) -> MuscleGeometry:
        """Lengths, speeds (if ``v``) and moment arms at ``q`` (see the module docstring).
        ``data`` is accepted for the ``algo(model, data, ...)`` convention and not needed (the
        kinematics are computed for all frames at once)."""
        return self._evaluate(model, q, v)[0]

    @property
    def wrap_objects(self) -> tuple:
        """(muscle name, wrap object name) of every wrap instance, in the order of
        :meth:`wrap_status`."""
        return tuple((self.names[m], w) for m, w in zip(self.wraps.inst_muscle, self.wraps.inst_names)) \
            if self.wraps.nw else ()

    def wrap_status(self, model, q: np.ndarray) -> np.ndarray:
        """Where each wrap instance (:attr:`wrap_objects`) wraps at ``q`` (nq,) or (n, nq):
        (..., ni) int, the 0-based index in its path of the path point before its tangent
        points, -1 where it does not wrap."""
        q = np.asarray(q, dtype=float)
        status = self._evaluate(model, q, None, status=True)[1]
        return status[0] if q.ndim == 1 else status

    def _evaluate(self, model, q, v, status: bool = False):
        q = np.asarray(q, dtype=float)
        single = q.ndim == 1
        q = q.reshape(-1, self._nq)
        n = q.shape[0]
        if v is not None:
            v = np.asarray(v, dtype=float).reshape(n, self._nq)
        R, p, J = self._body_kinematics(model, model.cmap.q_pin(q))

        # point positions in ground, point-major (P, n, 3); moving points depend on q
        pg = np.empty((self.n_points, n, 3))
        for b, pts in self._points_by_body:
            pg[pts] = np.einsum("nij,pj->pni", R[b], self.pt_loc[pts]) + p[b]
        Rb = R[self.pt_body] if self.moving else None  # (P, n, 3, 3)
        dloc = []  # (point, coord, d location / d q in ground (n, 3))
        for k, slot, R0, p0, axes, default in self.moving:
            local = np.broadcast_to(default, (n, 3)).copy()
            for ax, fn, ci, lo, hi in axes:
                x = q[:, ci] if ci >= 0 else np.zeros(n)
                local[:, ax] = fn.value(np.clip(x, lo, hi) if ci >= 0 else x)
                if ci >= 0:
                    dloc.append((k, ci, np.einsum("nij,j->ni", Rb[k], R0[:, ax]) * fn.d1(x)[:, None]))
            pg[k] = np.einsum("nij,nj->ni", Rb[k], local @ R0.T + p0) + p[slot]

        # straight segments from each active point to the next active point of its path
        frames = np.arange(n)
        if self.cond_pt.size:
            active = np.ones((n, self.n_points), dtype=bool)
            qc = np.where(self.cond_coord >= 0, q[:, np.maximum(self.cond_coord, 0)], np.nan)
            active[:, self.cond_pt] = (qc >= self.cond_lo) & (qc <= self.cond_hi)
            succ = self._successors(active)  # (P, n)
            valid = (succ >= 0) & active.T
            d = pg[np.maximum(succ, 0), frames] - pg
        else:
            active = None
            valid = np.broadcast_to((self._succ >= 0)[:, None], (self.n_points, n))
            succ = None
            d = np.zeros_like(pg)
            d[:-1] = pg[1:] - pg[:-1]
        seg_len = np.sqrt(np.einsum("pnc,pnc->pn", d, d))
        seg_len = np.where(valid, seg_len, 0.0)
        u = d / np.where(seg_len > 0, seg_len, 1.0)[..., None]
        u *= valid[..., None]
        lengths = np.add.reduceat(seg_len, self._muscle_start, axis=0)  # (nm, n)
        forces = u.copy()
        if succ is None:
            forces[1:] -= u[:-1]
        else:
            idx = (np.maximum(succ, 0) * n + frames).ravel()
            for c in range(3):
                forces[..., c] -= np.bincount(idx, weights=u[..., c].ravel(), minlength=self.n_points * n
                                              ).reshape(self.n_points, n)
            nseg = np.add.reduceat(valid, self._muscle_start, axis=0)
            if np.any(nseg == 0):
                empty = [self.names[m] for m in np.flatnonzero((nseg == 0).any(axis=1))]
                raise ModelError(f"{model.source}: muscle(s) {', '.join(empty)} have fewer than two active "
                                 "path points at some pose, so their length is undefined")

        seg = np.zeros((n, 0), dtype=int)
        if self.wraps.nw:
            wrench, seg = self.wraps.evaluate(R, p, pg, succ, valid, active, lengths, forces)
            seg = seg.T
            if status:
                return None, seg

        # wrench of each point about the ground origin, summed per (muscle, body) pair
        Wf = (self.pair_incidence @ forces.reshape(self.n_points, n * 3)).reshape(-1, n, 3)
        Wm = (self.pair_incidence @ _cross(pg, forces).reshape(self.n_points, n * 3)).reshape(-1, n, 3)
        W = np.concatenate([Wf, Wm], axis=-1)  # (K, n, 6)
        if self.wraps.nw:
            np.add.at(W, self.inst_pair, wrench)
        Wt = W.transpose(1, 0, 2)  # (n, K, 6)
        # r_pin[:, m, j] = sum over the muscle's bodies of W . J_j, for the dofs that move the body
        r_pin = np.zeros((n, self.nm, self._npin))
        for ks, ms, dofs in self._by_body:
            r_pin[:, ms[:, None], dofs[None, :]] += np.matmul(Wt[:, ks], J[:, :, dofs])
        # user coordinates: r[:, :, c] = sum over the pin dofs j of c of r_pin[:, :, j] f_j'(q_c)
        if self._coupled:
            d1 = self._pin_derivatives(model.cmap, q)
            r = r_pin[:, :, self._first_dof] * d1[:, None, self._first_dof]
            for c, j in self._extra_dofs:
                r[:, :, c] += r_pin[:, :, j] * d1[:, None, j]
        else:
            r = r_pin[:, :, self._first_dof]
        if np.any(self._unused):
            r[:, :, self._unused] = 0.0
        for k, ci, dpg in dloc:
            r[:, self.pt_muscle[k], ci] += np.einsum("ni,ni->n", forces[k], dpg)

        lengths = lengths.T
        bad = ~(np.isfinite(lengths) & np.isfinite(r).all(axis=2))
        if np.any(bad):
            k, m = np.argwhere(bad)[0]
            names = sorted({self.names[j] for j in np.flatnonzero(bad.any(axis=0))})
            raise SolverError(f"{model.source}: the path of {', '.join(names)} is degenerate at "
                              f"{bad.any(axis=1).sum()} pose(s) (non-finite length or moment arm; first: "
                              f"{self.names[m]}, e.g. a path point on a wrap surface's axis or centre)", frame=int(k))
        speeds = None if v is None else -np.einsum("nmc,nc->nm", r, v)
        if single:
            return MuscleGeometry(lengths[0], None if speeds is None else speeds[0], r[0]), seg
        return MuscleGeometry(lengths, speeds, r), seg


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (size 3), faster than np.cross for large stacks."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def _without_wraps(path: MusclePathSpec) -> MusclePathSpec:
    import dataclasses
    return dataclasses.replace(path, wraps=())
