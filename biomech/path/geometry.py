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

from biomech.errors import ModelError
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
            inst_pairs = list(zip(self.wraps.muscles[self.wraps.i_row].tolist(), self.wraps.i_body.tolist()))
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
        self._nq = nq
        self._npin = npin
        self._compile_kinematics(pm)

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
        """Lengths, speeds (if ``v``) and moment arms at ``q`` (see the module docstring)."""
        q = np.asarray(q, dtype=float)
        single = q.ndim == 1
        q = q.reshape(-1, self._nq)
        n = q.shape[0]
        if v is not None:
            v = np.asarray(v, dtype=float).reshape(n, self._nq)
        R, p, J = self._body_kinematics(model, model.cmap.q_pin(q))

        # point positions in ground, point-major (P, n, 3); moving points depend on q
        Rb = R[self.pt_body]  # (P, n, 3, 3)
        pg = np.einsum("pnij,pj->pni", Rb, self.pt_loc, optimize=False) + p[self.pt_body]
        dloc = []  # (point, coord, d location / d q in ground (n, 3))
        for k, slot, R0, p0, axes, default in self.moving:
            local = np.broadcast_to(default, (n, 3)).copy()
            for ax, fn, ci, lo, hi in axes:
                x = q[:, ci] if ci >= 0 else np.zeros(n)
                local[:, ax] = fn.value(np.clip(x, lo, hi) if ci >= 0 else x)
                if ci >= 0:
                    dloc.append((k, ci, np.einsum("nij,j->ni", Rb[k], R0[:, ax]) * fn.d1(x)[:, None]))
            pg[k] = np.einsum("nij,nj->ni", Rb[k], local @ R0.T + p0) + p[slot]

        # conditional points: which are active, frame by frame; frames grouped by pattern
        active = np.ones((n, self.n_points), dtype=bool)
        if self.cond_pt.size:
            qc = np.where(self.cond_coord >= 0, q[:, np.maximum(self.cond_coord, 0)], np.nan)
            active[:, self.cond_pt] = (qc >= self.cond_lo) & (qc <= self.cond_hi)
        patterns, group = np.unique(active, axis=0, return_inverse=True)
        group = np.asarray(group).reshape(-1)

        lengths = np.empty((self.nm, n))
        forces = np.zeros((self.n_points, n, 3))
        for g, pattern in enumerate(patterns):
            rows = np.flatnonzero(group == g) if len(patterns) > 1 else slice(None)
            idx = np.flatnonzero(pattern)
            same = self.pt_muscle[idx[:-1]] == self.pt_muscle[idx[1:]]
            a, b = idx[:-1][same], idx[1:][same]
            d = pg[b][:, rows] - pg[a][:, rows]  # (nseg, ng, 3)
            seg_len = np.sqrt(np.einsum("snc,snc->sn", d, d))
            u = d / np.where(seg_len > 0, seg_len, 1.0)[..., None]
            seg_muscle = self.pt_muscle[a]  # sorted: muscles in order, segments in path order
            starts = np.searchsorted(seg_muscle, np.arange(self.nm))
            if np.any(np.bincount(seg_muscle, minlength=self.nm) == 0):
                empty = [self.names[m] for m in np.flatnonzero(np.bincount(seg_muscle, minlength=self.nm) == 0)]
                raise ModelError(f"{model.source}: muscle(s) {', '.join(empty)} have fewer than two active "
                                 "path points at some pose, so their length is undefined")
            lengths[:, rows] = np.add.reduceat(seg_len, starts, axis=0)
            if isinstance(rows, slice):
                forces[a] += u
                forces[b] -= u
            else:
                fa = forces[:, rows]
                fa[a] += u
                fa[b] -= u
                forces[:, rows] = fa

        if self.wraps.nw:
            wl, pf, wrench, _ = self.wraps.evaluate(R, p, pg, active)
            lengths[self.wraps.muscles] = wl
            forces[self.wraps.pt_global] = pf

        # wrench of each point about the ground origin, summed per (muscle, body) pair
        w = np.concatenate([forces, np.cross(pg, forces)], axis=-1)  # (P, n, 6)
        W = (self.pair_incidence @ w.reshape(self.n_points, n * 6)).reshape(-1, n, 6)  # (K, n, 6)
        if self.wraps.nw:
            np.add.at(W, self.inst_pair, wrench)
        rp = np.matmul(W.transpose(1, 0, 2), J)  # (n, K, npin)
        rp *= self.pair_support
        r_pin = (self.muscle_of_pair @ rp.transpose(1, 0, 2).reshape(rp.shape[1], -1)).reshape(self.nm, n, -1)
        r = np.matmul(r_pin.transpose(1, 0, 2), model.cmap.jacobian(q))  # (n, nm, nq)
        for k, ci, dpg in dloc:
            r[:, self.pt_muscle[k], ci] += np.einsum("ni,ni->n", forces[k], dpg)

        lengths = lengths.T
        speeds = None if v is None else -np.einsum("nmc,nc->nm", r, v)
        if single:
            return MuscleGeometry(lengths[0], None if speeds is None else speeds[0], r[0])
        return MuscleGeometry(lengths, speeds, r)


def _without_wraps(path: MusclePathSpec) -> MusclePathSpec:
    import dataclasses
    return dataclasses.replace(path, wraps=())
