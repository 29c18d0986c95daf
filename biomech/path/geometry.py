# Over 600 lines: one compiled object (CompiledPaths) whose point, wrap and moment-arm kernels share its arrays.
"""Musculotendon lengths, lengthening speeds and moment arms of all muscles at once.

A unit tension along a path pulls each of its points along the adjacent segments; summed
per (muscle, body) these pulls are wrenches, and mapping them through Pinocchio's world
joint Jacobians gives the moment-arm rows ``r = -dl/dq`` (OpenSim's definition: a positive
moment arm means tension increases the coordinate). Moving path points add
``f . dp/dq`` on their own coordinates. Paths over wrap surfaces are handled by
:mod:`biomech.path.wrapping`, which returns the forces on their path points and the wrenches
on the wrap surfaces' bodies (tangent points and arcs included). Nothing is finite-differenced.

One evaluator serves both callers: :meth:`CompiledPaths.evaluate` (any number of frames; the
body poses and world Jacobians come from a vectorized forward kinematics over all frames, the
Pinocchio models here being chains of one-dof revolute / prismatic joints) and
:meth:`CompiledPaths.evaluate_state` (one state whose body placements and Jacobians the
caller already has, as the forward right-hand side does). Everything is compiled into index
arrays and sparse incidence matrices once, so an evaluation is a fixed sequence of array
operations over (points or segments) x frames, frames last:

- candidate segments: every (a, b) of a path with only conditional points between them; at a
  pose a candidate is on where a and b are active and the points between are not;
- the wrench of a muscle's pulls on the bodies a Pinocchio dof moves, only for the (muscle,
  dof) pairs that can be non-zero: a dof that moves all or none of a muscle's bodies gets no
  moment arm (the unit tension's total wrench is zero: the length does not change when
  everything moves rigidly);
- user coordinates from Pinocchio dofs through the coordinate map's first derivatives.

Shapes: ``q``, ``v`` are ``(nq,)`` or ``(n_frames, nq)``; results carry the same leading
axis: lengths ``(…, nm)`` m, speeds ``(…, nm)`` m/s, moment arms ``(…, nm, nq)`` m (or m/m
for translational coordinates).
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy import sparse

from biomech.errors import ModelError, SolverError
from biomech.path.constrained import constrained_moment_arms
from biomech.path.function_bank import FunctionBank
from biomech.spec.paths import CONDITIONAL_TOLERANCE, MusclePathSpec
from biomech.path.wrapping import WrapEngine


@dataclass(frozen=True)
class MuscleGeometry:
    """Lengths (…, nm) m, lengthening speeds (…, nm) m/s (None without v), moment arms (…, nm, nq) m,
    with the names on their axes: ``muscle_names`` (nm) and ``coord_names`` (nq).

    ``moment_arms`` are the raw partials ``-dL/dq_c`` (every other coordinate held still: what
    the generalized forces of a muscle are, ``tau = R^T F``). ``constrained_moment_arms``
    (…, nm, nq) m are OpenSim's ``computeMomentArm``/MuscleAnalysis numbers, with every
    CoordinateCouplerConstraint enforced (:mod:`biomech.path.constrained`): about an
    independent coordinate the total ``-dL/dq`` with its dependents following; the same array
    as ``moment_arms`` for a model without couplers."""

    lengths: np.ndarray
    speeds: np.ndarray | None
    moment_arms: np.ndarray
    constrained_moment_arms: np.ndarray | None = None
    muscle_names: tuple = ()
    coord_names: tuple = ()

    def moment_arm(self, muscle: str, coordinate: str) -> np.ndarray:
        """(…,) moment arm of ``muscle`` about ``coordinate``, m."""
        try:
            return self.moment_arms[..., self.muscle_names.index(muscle), self.coord_names.index(coordinate)]
        except ValueError:
            raise ModelError(f"no muscle {muscle!r} or coordinate {coordinate!r} in this geometry") from None

    def __repr__(self) -> str:
        return (f"MuscleGeometry({len(self.muscle_names) or self.lengths.shape[-1]} muscles x "
                f"{len(self.coord_names) or self.moment_arms.shape[-1]} coordinates, shape {self.lengths.shape})")



#: up to this many frames the points are placed with one product over every body (and the
#: segment pattern of the conditional points is cached); above, body by body
_FEW_FRAMES = 4
#: frames per chunk of a batched evaluation
FRAME_CHUNK = 48
_REVOLUTE = ("JointModelRevoluteUnaligned", "JointModelRX", "JointModelRY", "JointModelRZ")
_PRISMATIC = ("JointModelPrismaticUnaligned", "JointModelPX", "JointModelPY", "JointModelPZ")


try:  # scipy's own kernel for CSR times a dense block (A @ X without its dispatch overhead)
    from scipy.sparse._sparsetools import csr_matvecs as _csr_matvecs
except ImportError:  # pragma: no cover - other scipy layouts
    _csr_matvecs = None


def _spmm(A: sparse.csr_matrix, X: np.ndarray) -> np.ndarray:
    """A (m, k) CSR times X (k, c) dense: (m, c)."""
    if _csr_matvecs is None:
        return A @ X
    X = np.ascontiguousarray(X, dtype=float)
    Y = np.zeros((A.shape[0], X.shape[1]))
    _csr_matvecs(A.shape[0], A.shape[1], X.shape[1], A.indptr, A.indices, A.data, X.ravel(), Y.ravel())
    return Y


def _csr(rows, cols, vals, shape):
    return sparse.csr_matrix((np.asarray(vals, dtype=float), (np.asarray(rows, dtype=int),
                                                             np.asarray(cols, dtype=int))), shape=shape)


class CompiledPaths:
    """All muscle paths of a model flattened into arrays for vectorized evaluation.

    Built once with the model (immutable afterwards). Body slot 0 is ground, slot ``1 + b``
    model body ``b``. Points are numbered in path order (``pt_muscle``: each point's path).

    Body poses are held as ``T`` (slots, 4, 3, n): ``T[s, j, i] = R_s[i, j]`` for j < 3 and
    ``T[s, 3, i] = p_s[i]`` (so that a body-fixed point ``x`` is ``[x, 1] @ T[s]``), world
    joint Jacobians as ``J6`` (npin, 6, n) (linear velocity at the ground origin, then angular:
    Pinocchio's ``computeJointJacobians`` layout, dof first).
    """

    # Over 100 lines: compiles every path-point kind and wrap into the flat arrays _core evaluates (one index bookkeeping).
    def __init__(self, model, paths: list[MusclePathSpec]):
        self.names = tuple(p.name for p in paths)
        self.source = model.source
        self.nm = nm = len(paths)
        nq, npin = model.nq, model.cmap.npin
        self._nq, self._npin = nq, npin
        cindex = {n: i for i, n in enumerate(model.coord_names)}
        body_slot = {"ground": 0, **{b: i + 1 for i, b in enumerate(model.body_names)}}
        self.frame_ids = [0] + [int(f) for f in model.body_frame_ids]  # pin frame per body slot
        nbs = len(self.frame_ids)

        muscle, body, loc, kind = [], [], [], []
        cond_pt, cond_coord, cond_lo, cond_hi = [], [], [], []
        moving = []  # (point index, R0 (3,3), p0 (3,), default location, [(axis, fn, coord idx, lo, hi)])
        for m, path in enumerate(paths):
            for pt in path.points:
                if pt.body not in body_slot:
                    raise ModelError(f"{model.source}: muscle {path.name!r}: path point {pt.name!r} is on body "
                                     f"{pt.body!r}, which does not exist")
                k = len(muscle)
                muscle.append(m)
                body.append(body_slot[pt.body])
                kind.append(pt.kind)
                X = np.asarray(pt.X_body_frame, dtype=float)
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
                    moving.append((k, X[:3, :3].copy(), X[:3, 3].copy(), np.asarray(pt.location, float).copy(), axes))
        self.pt_muscle = np.array(muscle, dtype=int)
        self.pt_body = np.array(body, dtype=int)
        self.pt_loc = np.array(loc, dtype=float).reshape(-1, 3)
        self.n_points = P = self.pt_muscle.size
        self.cond_pt = np.array(cond_pt, dtype=int)
        self.cond_coord = np.array(cond_coord, dtype=int)
        self.cond_lo = np.array(cond_lo, dtype=float) - CONDITIONAL_TOLERANCE
        self.cond_hi = np.array(cond_hi, dtype=float) + CONDITIONAL_TOLERANCE
        # wraps the engine can use (a resolved surface); others are reported in has_wrapping
        usable = [p if all(hasattr(w, "surface") for w in p.wraps) else _without_wraps(p) for p in paths]
        self.has_wrapping = tuple(p.name for p, u in zip(paths, usable) if p.wraps and not u.wraps)
        point_start = np.searchsorted(self.pt_muscle, np.arange(nm))
        self.wraps = WrapEngine(usable, point_start, body_slot)

        # fixed and conditional points, grouped by body (their locations as (3, k, 1, 1) columns)
        mv_set = {k for k, *_ in moving}
        self._by_body = []
        for b in range(nbs):
            pts = np.array([k for k in np.flatnonzero(self.pt_body == b) if k not in mv_set], dtype=int)
            if pts.size:
                self._by_body.append((b, pts, self.pt_loc[pts].T[:, :, None, None].copy()))

        self._loc3 = self.pt_loc.T[:, :, None, None].copy()  # (3, P, 1, 1)
        self._loc1 = np.column_stack([self.pt_loc, np.ones(P)])  # [x, 1] rows (lean single states)
        self._pt_flat = (np.arange(P)[:, None] * (3 * nbs) + 3 * self.pt_body[:, None] + np.arange(3)).ravel()
        self._patterns = {}  # active-point pattern (few frames) -> segments on (S, n)
        # candidate segments (a, b): only conditional points between a and b
        seg_a, seg_b, between = [], [], []
        for m in range(nm):
            k0, k1 = point_start[m], (point_start[m + 1] if m + 1 < nm else P)
            for a in range(k0, k1 - 1):
                for b in range(a + 1, k1):
                    seg_a.append(a)
                    seg_b.append(b)
                    between.append(list(range(a + 1, b)))
                    if kind[b] != "conditional":
                        break
        S = len(seg_a)
        self._seg_a = np.array(seg_a, dtype=int)
        self._seg_b = np.array(seg_b, dtype=int)
        self._seg_muscle = self.pt_muscle[self._seg_a] if S else np.zeros(0, dtype=int)
        gap = max((len(x) for x in between), default=0)
        self._seg_between = np.full((S, max(gap, 1)), P, dtype=int)  # P: a never-active padding row
        for s, x in enumerate(between):
            self._seg_between[s, :len(x)] = x
        self._seg_has_between = gap > 0
        self._conditional = self.cond_pt.size > 0
        self._cond_all_coord = bool(np.all(self.cond_coord >= 0))
        self._cond_lo2, self._cond_hi2 = self.cond_lo[:, None], self.cond_hi[:, None]
        self._act1 = np.ones((P + 1, 1), dtype=bool)
        # forces on points: +u at a, -u at b; lengths: sum over a muscle's segments
        self._seg_incidence = _csr(np.r_[self._seg_a, self._seg_b], np.r_[np.arange(S), np.arange(S)],
                                   np.r_[np.ones(S), -np.ones(S)], (P, S))
        self._seg_sum = _csr(self._seg_muscle, np.arange(S), np.ones(S), (nm, S))
        if not self._conditional:
            nseg = np.bincount(self._seg_muscle, minlength=nm)
            if np.any(nseg == 0):
                empty = [self.names[m] for m in np.flatnonzero(nseg == 0)]
                raise ModelError(f"{model.source}: muscle(s) {', '.join(empty)} have fewer than two path points, so "
                                 "their length is undefined")
            # each point's successor on its path (static): for the wrap engine
            self._succ = np.full(P, -1)
            self._succ[self._seg_a] = self._seg_b

        # Pinocchio dofs that move each body slot
        pm = model.pin
        support = np.zeros((nbs, npin), dtype=bool)
        for slot, fid in enumerate(self.frame_ids):
            if slot == 0:
                continue
            for s in pm.supports[pm.frames[fid].parentJoint]:
                if s > 0:
                    support[slot, pm.joints[s].idx_v] = True
        self.support = support
        self._blocks = tuple(model.cmap.blocks)
        self._block_dofs = set(model.cmap.block_dofs.tolist())
        # (muscle, dof) pairs z with a possibly non-zero moment arm: the dof moves some but not
        # all of the muscle's bodies (path points' and wrap surfaces')
        ni = self.wraps.ni
        inst_muscle = self.wraps.inst_muscle if ni else np.zeros(0, dtype=int)
        inst_body = self.wraps.inst_body if ni else np.zeros(0, dtype=int)
        z_m, z_j, zb_m, zb_j = [], [], [], []
        for m in range(nm):
            bodies = np.unique(np.r_[self.pt_body[self.pt_muscle == m], inst_body[inst_muscle == m]])
            moved = support[bodies].sum(axis=0)
            for j in np.flatnonzero((moved > 0) & (moved < bodies.size)):
                if j in self._block_dofs:  # multi-coordinate joints: after the others, see _block_moment_arms
                    zb_m.append(m)
                    zb_j.append(j)
                    continue
                z_m.append(m)
                z_j.append(j)
        self._nz_plain = len(z_m)  # the z of one-coordinate dofs come first
        self._z_m = np.array(z_m + zb_m, dtype=int)
        self._z_j = np.array(z_j + zb_j, dtype=int)
        nz = self._z_m.size
        # block z: (block, local dof 0..5) of each, for r[m, coords] += r_z G_b[local]
        dof_block = {int(d): (k, i) for k, b in enumerate(self._blocks) for i, d in enumerate(b.pin_dofs)}
        self._zb_block = np.array([dof_block[int(j)][0] for j in zb_j], dtype=int)
        self._zb_local = np.array([dof_block[int(j)][1] for j in zb_j], dtype=int)
        self._zb_muscle = np.array(zb_m, dtype=int)
        # point -> z incidence (the point's muscle is z's and z's dof moves the point's body)
        rows, cols = [], []
        pts_of = [np.flatnonzero(self.pt_muscle == m) for m in range(nm)]
        inst_of = [np.flatnonzero(inst_muscle == m) for m in range(nm)]
        irows, icols = [], []
        for z, (m, j) in enumerate(zip(self._z_m, self._z_j)):
            k = pts_of[m][support[self.pt_body[pts_of[m]], j]]
            rows += [z] * k.size
            cols += k.tolist()
            i = inst_of[m][support[inst_body[inst_of[m]], j]]
            irows += [z] * i.size
            icols += i.tolist()
        self._z_points = _csr(rows, cols, np.ones(len(rows)), (nz, P))
        self._z_inst = _csr(irows, icols, np.ones(len(irows)), (nz, ni)) if ni else None
        self._z_flat_pin = self._z_m * npin + self._z_j  # into (nm, npin)

        # user coordinates: r[m, c] = sum over the dofs j of c of r_z f_j'(q_c) (+ moving points)
        cmap = model.cmap
        pin_coord = np.asarray(cmap.pin_coord, dtype=int)
        self._pin_coord = pin_coord
        self._cmap_nonident = np.asarray(cmap._nonident, dtype=int)
        self._cmap_bank = FunctionBank([cmap.functions[k] for k in self._cmap_nonident])
        nonident = np.zeros(npin, dtype=bool)
        nonident[self._cmap_nonident] = True
        self._z_scaled = np.flatnonzero(nonident[self._z_j])  # z whose dof has f' != 1
        self._z_scaled_row = np.searchsorted(self._cmap_nonident, self._z_j[self._z_scaled])

        # moving points: in-body location = c0 + B (f(x) - default), one bank for every function
        nk = len(moving)
        fns, fpoint, fcoord, flo, fhi, fdir, fdef = [], [], [], [], [], [], []
        c0 = np.zeros((nk, 3))
        for r, (k, R0, p0, default, axes) in enumerate(moving):
            c0[r] = R0 @ default + p0
            for ax, fn, ci, lo, hi in axes:
                fns.append(fn)
                fpoint.append(r)
                fcoord.append(ci)
                flo.append(lo)
                fhi.append(hi)
                fdir.append(R0[:, ax])
                fdef.append(default[ax])
        nf = len(fns)
        self._nf = nf
        self._mv_pt = np.array([k for k, *_ in moving], dtype=int)
        self._mv_body = self.pt_body[self._mv_pt] if nk else np.zeros(0, dtype=int)
        self._mv_c0 = c0
        self._mv_bank = FunctionBank(fns)
        self._mv_B = np.zeros((3 * nk, nf))  # the same as one product (lean single states)
        for f, (r, direction) in enumerate(zip(fpoint, fdir)):
            self._mv_B[3 * r:3 * r + 3, f] = direction
        per_point = [[f for f in range(nf) if fpoint[f] == r] for r in range(nk)]
        self._mv_layers = []
        for layer in range(max((len(x) for x in per_point), default=0)):
            fl = np.array([x[layer] if layer < len(x) else nf for x in per_point], dtype=int)
            dirs = np.array([fdir[f] if f < nf else np.zeros(3) for f in fl], dtype=float).reshape(-1, 3)
            self._mv_layers.append((fl, dirs[:, :, None]))
        self._mvf_point = np.array(fpoint, dtype=int)
        self._mvf_coord = np.array(fcoord, dtype=int)
        self._mvf_has_coord = self._mvf_coord >= 0
        self._mvf_lo = np.array(flo, dtype=float)
        self._mvf_hi = np.array(fhi, dtype=float)
        self._mvf_lo2, self._mvf_hi2 = self._mvf_lo[:, None], self._mvf_hi[:, None]
        self._mvf_all_coord = bool(np.all(self._mvf_has_coord))
        self._mvf_dir = np.array(fdir, dtype=float).reshape(-1, 3)
        self._mvf_default = np.array(fdef, dtype=float)
        self._mvf_dir3 = self._mvf_dir[:, :, None, None].copy()  # (nf, 3, 1, 1)
        self._mvf_pt = self._mv_pt[self._mvf_point] if nf else np.zeros(0, dtype=int)
        self._mvf_body = self.pt_body[self._mvf_pt] if nf else np.zeros(0, dtype=int)
        self._mvf_muscle = self.pt_muscle[self._mvf_pt] if nf else np.zeros(0, dtype=int)
        # (muscle, coordinate) outputs u: from the z (through their dof's coordinate) and from the
        # moving points' direct terms
        nz0 = self._nz_plain
        zc = self._z_m[:nz0] * nq + pin_coord[self._z_j[:nz0]]
        on = self._mvf_has_coord
        fc = self._mvf_muscle[on] * nq + self._mvf_coord[on]
        self._out_flat = np.unique(np.r_[zc, fc]).astype(int)
        nu = self._out_flat.size
        z_rows = np.searchsorted(self._out_flat, zc)
        self._z_out = _csr(z_rows, np.arange(nz0), np.ones(nz0), (nu, nz))
        self._z_out_identity = bool(nu == nz and np.array_equal(z_rows, np.arange(nz)))
        fon = np.flatnonzero(on)
        self._mvf_out = _csr(np.searchsorted(self._out_flat, fc), fon, np.ones(fon.size), (nu, nf))
        self._out_muscle = self._out_flat // nq
        self._compile_kinematics(pm)

    # ------------------------------------------------------------------ kinematics
    def _compile_kinematics(self, pm):
        """Joint chain of the Pinocchio model as small matrices for :meth:`_kinematics`."""
        joints = []
        for j in range(1, pm.njoints):
            jm = pm.joints[j]
            sc = jm.shortname()
            if jm.nq != 1 or jm.nv != 1 or sc not in _REVOLUTE + _PRISMATIC:
                raise ModelError(f"muscle geometry: Pinocchio joint {pm.names[j]!r} is a {sc}; only one-dof "
                                 "revolute and prismatic joints are supported")
            if sc.endswith("Unaligned"):
                axis = np.array(jm.extract().axis, dtype=float)
            else:
                axis = np.eye(3)["XYZ".index(sc[-1])]
            revolute = sc in _REVOLUTE
            pl = pm.jointPlacements[j]
            K = np.array([[0, -axis[2], axis[1]], [axis[2], 0, -axis[0]], [-axis[1], axis[0], 0]])
            Rpl = np.array(pl.rotation)
            t = np.array(pl.translation)
            a_par = Rpl @ axis
            # rows multiply the parent's transposed rotation (3, 3 n): R^T of the joint frame
            # (Rp (Rpl + s Rpl K + (1 - c) Rpl K^2))^T, then Rp t and Rp a_par
            if revolute:
                C = np.vstack([Rpl.T, (Rpl @ K).T, (Rpl @ K @ K).T, t, a_par])
            else:
                C = np.vstack([Rpl.T, t, a_par])
            joints.append((int(pm.parents[j]), revolute, C, jm.idx_q, jm.idx_v))
        self._joints = joints
        self._frame_joint = np.array([pm.frames[f].parentJoint for f in self.frame_ids], dtype=int)
        F = np.zeros((len(self.frame_ids), 4, 4))
        for s, f in enumerate(self.frame_ids):
            pl = pm.frames[f].placement
            F[s, :3, :3] = np.array(pl.rotation).T
            F[s, 3, :3] = np.array(pl.translation)
            F[s, 3, 3] = 1.0
        self._frame_F = F

    def q_pin(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pinocchio configuration (n, npin) for q (n, nq), and the coordinate map's first
        derivatives of its non-identity dofs (n_nonident, n)."""
        qp = q[:, self._pin_coord]
        if self._cmap_nonident.size:
            val, d1, _ = self._cmap_bank(q.T[self._pin_coord[self._cmap_nonident]], second=False)
            qp[:, self._cmap_nonident] = val.T
        else:
            d1 = np.zeros((0, q.shape[0]))
        for b in self._blocks:
            qp[:, b.pin_dofs] = b.q_pin(q[:, b.coords])
        return qp, d1

    def _block_moment_arms(self, q: np.ndarray, r_block: np.ndarray, r: np.ndarray) -> None:
        """Moment arms about the coordinates of multi-coordinate joints added into r (n, nm, nq):
        ``-dL/dq[coords] = r_pin[dofs] G_b`` with ``r_block`` (nzb, n) the moment arms about the
        block dofs of the (muscle, dof) pairs that have one and ``G_b = d q_pin[dofs] / dq[coords]``
        (n, 6, 3) (:meth:`biomech.model.joint_blocks.JointBlock.velocity_map`, exact speeds)."""
        for k, b in enumerate(self._blocks):
            sel = np.flatnonzero(self._zb_block == k)
            if not sel.size:
                continue
            qb = q[:, b.coords]
            G, _ = b.velocity_map(qb, np.zeros_like(qb), compat=False)
            contrib = r_block[sel].T[:, :, None] * G[:, self._zb_local[sel], :]  # (n, pairs, 3)
            for i, c in enumerate(b.coords):
                np.add.at(r[:, :, c].T, self._zb_muscle[sel], contrib[:, :, i].T)

    def _kinematics(self, qp: np.ndarray):
        """Body slot poses ``T`` (slots, 4, 3, n) and world joint Jacobians ``J6`` (npin, 6, n)
        (see the class docstring) at Pinocchio configurations qp (n, npin)."""
        n = qp.shape[0]
        nj = len(self._joints) + 1
        T = np.empty((nj, 4, 3, n))
        T[0, :3] = np.eye(3)[:, :, None]
        T[0, 3] = 0.0
        J6 = np.zeros((self._npin, 6, n))
        for j, (parent, revolute, C, iq, iv) in enumerate(self._joints, start=1):
            x = qp[:, iq]
            Tp = T[parent]
            G = (C @ Tp[:3].reshape(3, 3 * n)).reshape(-1, 3, n)
            Tj = T[j]
            if revolute:
                np.multiply(G[3:6], np.sin(x), out=Tj[:3])
                Tj[:3] += G[0:3]
                Tj[:3] += G[6:9] * (1.0 - np.cos(x))
                np.add(Tp[3], G[9], out=Tj[3])
                w = G[10]
                J6[iv, 3:] = w
                p = Tj[3]
                Jl = J6[iv]
                np.multiply(p[1], w[2], out=Jl[0])
                Jl[0] -= p[2] * w[1]
                np.multiply(p[2], w[0], out=Jl[1])
                Jl[1] -= p[0] * w[2]
                np.multiply(p[0], w[1], out=Jl[2])
                Jl[2] -= p[1] * w[0]
            else:
                Tj[:3] = G[0:3]
                np.add(Tp[3], G[3], out=Tj[3])
                Tj[3] += G[4] * x
                J6[iv, :3] = G[4]
        Tb = np.matmul(self._frame_F, T[self._frame_joint].reshape(-1, 4, 3 * n)).reshape(-1, 4, 3, n)
        return Tb, J6

    def _body_kinematics(self, model, qp: np.ndarray, data: pin.Data | None = None):
        """Per body slot and frame: rotations (nbs, n, 3, 3), origins (nbs, n, 3); and the
        world joint Jacobians (n, 6, npin) (spatial velocity at the ground origin, as
        Pinocchio's ``computeJointJacobians``)."""
        Tb, J6 = self._kinematics(np.asarray(qp, dtype=float).reshape(-1, self._npin))
        return Tb[:, :3].transpose(0, 3, 2, 1), Tb[:, 3].transpose(0, 2, 1), J6.transpose(2, 1, 0)

    # ------------------------------------------------------------------ public evaluation
    def evaluate(self, model, q: np.ndarray, v: np.ndarray | None = None, data: pin.Data | None = None) -> MuscleGeometry:
        """Lengths, speeds (if ``v``) and moment arms at ``q`` (see the module docstring).
        ``data`` is accepted for the ``algo(model, data, ...)`` convention and not needed (the
        kinematics are computed for all frames at once)."""
        geo = self._evaluate(q, v)[0]
        return dataclasses.replace(geo, constrained_moment_arms=constrained_moment_arms(model, q, geo.moment_arms))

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
        status = self._evaluate(q, None, status=True)[1]
        return status[0] if q.ndim == 1 else status

    def active(self, q: np.ndarray) -> np.ndarray:
        """(n_points,) bool for q (nq,), or (n, n_points) for q (n, nq): the points in the
        path (conditional points within their range)."""
        q = np.asarray(q, dtype=float)
        act = self._active(q.reshape(-1, self._nq))
        return act[:-1, 0] if q.ndim == 1 else act[:-1].T

    def switch_bounds(self) -> np.ndarray:
        """(k, 2) unique (user coordinate, value) at which some conditional point enters or
        leaves its path (range limits widened by OpenSim's tolerance)."""
        on = self.cond_coord >= 0
        rows = np.concatenate([np.column_stack([self.cond_coord[on], self.cond_lo[on]]),
                               np.column_stack([self.cond_coord[on], self.cond_hi[on]])])
        return np.unique(rows, axis=0) if rows.size else np.zeros((0, 2))

    def _evaluate(self, q, v, status: bool = False, lengths_only: bool = False):
        q = np.asarray(q, dtype=float)
        single = q.ndim == 1
        q = q.reshape(-1, self._nq)
        n = q.shape[0]
        if v is not None:
            v = np.asarray(v, dtype=float).reshape(n, self._nq)
        qp, d1 = self.q_pin(q)
        Tb, J6 = self._kinematics(qp)
        # frames in chunks: the temporaries stay small (cache, and no fresh pages per call)
        C = FRAME_CHUNK
        lengths = np.empty((self.nm, n))
        out = np.empty((self._out_flat.size, n))
        status_parts = []
        wrapped = None
        nz0 = self._nz_plain
        r_block = np.empty((self._z_m.size - nz0, n)) if self._blocks else None
        if self.wraps.nw and not status:  # the wrap engine is faster on all frames at once
            lengths, wrapped = self._core(q, Tb, J6, split=True)
        for k0 in range(0, n, C):
            sl = slice(k0, min(k0 + C, n))
            chunked = n > C
            if chunked:
                Jc = np.ascontiguousarray(J6[..., sl])
            else:
                Jc = J6
            if wrapped is not None:
                args = [x if x is None or not chunked else np.ascontiguousarray(x[..., sl]) for x in wrapped]
                r_z, contrib, _ = self._post(*args[:3], Jc, *args[3:])
            else:
                Tc = np.ascontiguousarray(Tb[..., sl]) if chunked else Tb
                core = self._core(q[sl], Tc, Jc, None, status)
                if status:
                    status_parts.append(core)
                    continue
                lengths[:, sl], r_z, contrib, _ = core
            if r_block is not None:
                r_block[:, sl] = r_z[nz0:]
            # user coordinates: the dofs' moment arms times f_j'(q_c), summed per (muscle, coordinate)
            if self._z_scaled.size:
                r_z[self._z_scaled] *= d1[self._z_scaled_row, sl]
            out[:, sl] = r_z if self._z_out_identity else _spmm(self._z_out, r_z)
            if self._nf:
                out[:, sl] += _spmm(self._mvf_out, contrib)
        if status:
            return None, np.concatenate(status_parts, axis=0)
        if not (np.isfinite(lengths).all() and np.isfinite(out).all()):
            bad = ~np.isfinite(lengths)
            np.logical_or.at(bad, self._out_muscle, ~np.isfinite(out))
            self._degenerate(bad)
        if lengths_only:
            return lengths.T
        r = np.zeros((n, self.nm * self._nq))
        r[:, self._out_flat] = out.T
        r = r.reshape(n, self.nm, self._nq)
        lengths = lengths.T
        if self._blocks:
            self._block_moment_arms(q, r_block, r)
        speeds = None if v is None else -np.einsum("nmc,nc->nm", r, v)
        if single:
            return MuscleGeometry(lengths[0], None if speeds is None else speeds[0], r[0]), None
        return MuscleGeometry(lengths, speeds, r), None

    def _degenerate(self, bad):
        """Raise for (nm, n) bad: non-finite lengths or moment arms."""
        m, k = np.argwhere(bad)[0]
        names = sorted({self.names[j] for j in np.flatnonzero(bad.any(axis=1))})
        raise SolverError(f"{self.source}: the path of {', '.join(names)} is degenerate at "
                          f"{bad.any(axis=0).sum()} pose(s) (non-finite length or moment arm; first: "
                          f"{self.names[m]}, e.g. a path point on a wrap surface's axis or centre)", frame=int(k))

    def evaluate_state(self, q: np.ndarray, X: np.ndarray, J: np.ndarray, Hmap: np.ndarray,
                       coord_col: np.ndarray | None = None, coord_gain: np.ndarray | None = None,
                       with_kinematic: bool = False, active: np.ndarray | None = None):
        """Lengths (nm,) m and moment arms (nm, ncols) at one state, user coordinates ``q`` (nq,),
        from kinematics the caller has.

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
        q = np.asarray(q, dtype=float)
        Tb = np.empty((X.shape[0], 4, 3, 1))
        Tb[:, :, :, 0] = X[:, :3, :].transpose(0, 2, 1)
        J6 = J.T[:, :, None]
        lengths, r_z, contrib, beyond = self._core(q[None], Tb, J6, active, lean=True)
        r_pin = np.zeros(self.nm * self._npin)
        r_pin[self._z_flat_pin] = r_z[:, 0]
        r = r_pin.reshape(self.nm, self._npin) @ Hmap
        lengths = lengths[:, 0]
        if self._nf:
            on = self._mvf_has_coord
            coord = np.maximum(self._mvf_coord, 0)
            if coord_col is None:
                col, gain = coord, np.ones(self._nf)
            else:
                col, gain = coord_col[coord], coord_gain[coord]
                on = on & (col >= 0)
            w = contrib[:, 0] * gain
            flat = self._mvf_muscle * r.shape[1] + np.maximum(col, 0)
            r += np.bincount(flat[on], weights=w[on], minlength=r.size).reshape(r.shape)
            beyond = on & beyond[:, 0]
            if with_kinematic and np.any(beyond):
                # the point is held at its coordinate's range limit: the true -dl/dq lacks its term
                r_kin = r - np.bincount(flat[beyond], weights=w[beyond], minlength=r.size).reshape(r.shape)
                return lengths, r, r_kin
        if with_kinematic:
            return lengths, r, r
        return lengths, r

    # ------------------------------------------------------------------ the core
    def _active(self, q: np.ndarray) -> np.ndarray:
        """(P + 1, n) bool: active points (row P: padding, never active)."""
        n = q.shape[0]
        act = self._act1.copy() if n == 1 else np.ones((self.n_points + 1, n), dtype=bool)
        act[-1] = False
        if self._conditional:
            if self._cond_all_coord:
                qc = q.T[self.cond_coord]
            else:
                qc = np.where((self.cond_coord >= 0)[:, None], q.T[np.maximum(self.cond_coord, 0)], np.nan)
            act[self.cond_pt] = (qc >= self._cond_lo2) & (qc <= self._cond_hi2)
        return act

    # Over 100 lines: the hot loop of lengths, speeds and moment arms, one function so its arrays stay local.
    def _core(self, q, Tb, J6, active=None, status=False, lean=False, split=False):
        """Lengths (nm, n), the moment arms of the (muscle, dof) pairs z (nz, n) (before the
        coordinate map), the moving points' direct terms (nf, n) and where their coordinate is
        beyond its range (nf, n) bool; with ``status`` only the wrap status (n, ni). With
        ``split``: lengths, then the arguments of :meth:`_post` but J6 (the rest of the work,
        which can run on chunks of frames)."""
        n = q.shape[0]
        P = self.n_points
        # every point in ground: (P, 3, n)
        # (the same elementwise operations in the same order for any n: a pose gives the same
        # bits alone or in a batch)
        if lean:  # one state for the forward right-hand side: one product for every body
            allb = self._loc1 @ Tb.reshape(-1, 4, 3).transpose(1, 0, 2).reshape(4, -1)
            pg = np.take(allb, self._pt_flat).reshape(P, 3, 1)
        elif n <= _FEW_FRAMES:  # every point's body pose gathered at once
            Tp = np.take(Tb, self.pt_body, axis=0)
            L = self._loc3
            pg = L[0] * Tp[:, 0]
            pg += L[1] * Tp[:, 1]
            pg += L[2] * Tp[:, 2]
            pg += Tp[:, 3]
        else:
            pg = np.empty((P, 3, n))
            for b, pts, L in self._by_body:
                x = L[0] * Tb[b, 0]
                x += L[1] * Tb[b, 1]
                x += L[2] * Tb[b, 2]
                x += Tb[b, 3]
                pg[pts] = x
        if self._nf:
            if self._mvf_all_coord:
                x = q.T[self._mvf_coord]
                xc = np.clip(x, self._mvf_lo2, self._mvf_hi2)
            else:
                x = np.where(self._mvf_has_coord[:, None], q.T[np.maximum(self._mvf_coord, 0)], 0.0)
                xc = np.clip(x, self._mvf_lo2, self._mvf_hi2, where=self._mvf_has_coord[:, None], out=x.copy())
            val, der, _ = self._mv_bank(xc, second=False)
            beyond = xc != x
            if beyond.any():
                der = self._mv_bank(x, second=False)[1]  # OpenSim's getdPointdQ: at the unclamped value
            if lean:
                inbody = self._mv_c0[:, :, None] + (self._mv_B @ (val - self._mvf_default[:, None])).reshape(-1, 3, 1)
            else:
                dv = np.concatenate([val - self._mvf_default[:, None], np.zeros((1, n))])  # row nf: padding
                inbody = np.repeat(self._mv_c0[:, :, None], n, axis=2)
                for fl, dl in self._mv_layers:  # each point's first, second, third function
                    inbody += dl * dv[fl][:, None, :]
            Tm = Tb[self._mv_body]
            if lean:
                pg[self._mv_pt] = np.einsum("kjn,kjin->kin", inbody, Tm[:, :3]) + Tm[:, 3]
            else:
                x_ = inbody[:, 0, None] * Tm[:, 0]
                x_ += inbody[:, 1, None] * Tm[:, 1]
                x_ += inbody[:, 2, None] * Tm[:, 2]
                x_ += Tm[:, 3]
                pg[self._mv_pt] = x_
        # straight segments
        a, b = self._seg_a, self._seg_b
        pa = np.take(pg, a, axis=0)
        d = np.take(pg, b, axis=0) - pa  # (S, 3, n)
        if lean:
            seg_len = np.sqrt(np.einsum("sin,sin->sn", d, d))
        else:
            seg_len = d[:, 0] * d[:, 0]
            seg_len += d[:, 1] * d[:, 1]
            seg_len += d[:, 2] * d[:, 2]
            np.sqrt(seg_len, out=seg_len)
        act = None
        seg_on = None
        if self._conditional:
            act = self._active(q) if active is None else np.r_[np.asarray(active, dtype=bool), False][:, None]
            seg_on = self._segments_on(act, n)
            seg_len *= seg_on
            u = d * (seg_on / np.where(seg_len > 0, seg_len, 1.0))[:, None]
        else:
            u = d / np.where(seg_len > 0, seg_len, 1.0)[:, None]
        lengths = _spmm(self._seg_sum, seg_len)  # (nm, n)
        # unit-tension forces and their moments about the ground origin: (P, 6, n). Without
        # wraps from the segments': both ends of a segment get the moment pa x u (pb x u is the
        # same, u being along pb - pa)
        if self.wraps.nw:
            fm = np.empty((P, 6, n))
            fm[:, :3] = _spmm(self._seg_incidence, u.reshape(-1, 3 * n)).reshape(P, 3, n)
        else:
            su = np.empty((u.shape[0], 6, n))
            su[:, :3] = u
            _cross(pa, u, su[:, 3:])
            fm = _spmm(self._seg_incidence, su.reshape(-1, 6 * n)).reshape(P, 6, n)
        forces = fm[:, :3]

        wrench = None
        if self.wraps.nw:
            if seg_on is None:
                succ = None
                valid = np.broadcast_to((self._succ >= 0)[:, None], (P, n))
            else:
                succ = np.full((P, n), -1)
                s, f = np.nonzero(seg_on)
                succ[a[s], f] = b[s]
                valid = succ >= 0
            R = Tb[:, :3].transpose(0, 3, 2, 1)
            p = Tb[:, 3].transpose(0, 2, 1)
            act_t = None if act is None else act[:-1].T
            wr, seg = self.wraps.evaluate(R, p, pg.transpose(0, 2, 1), succ, valid, act_t, lengths,
                                          forces.transpose(0, 2, 1))
            if status:
                return seg.T
            wrench = np.ascontiguousarray(wr.transpose(0, 2, 1))  # (ni, 6, n)
            _cross(pg, forces, fm[:, 3:])
        elif status:
            return np.zeros((n, 0), dtype=int)
        if not self._nf:
            der = beyond = None
        if split:
            return lengths, (fm, wrench, Tb, der, beyond)
        return (lengths,) + self._post(fm, wrench, Tb, J6, der, beyond, lean)

    def _post(self, fm, wrench, Tb, J6, der, beyond, lean=False):
        """From the unit-tension forces and moments on the points fm (P, 6, n) and on the wrap
        bodies wrench (ni, 6, n) or None: the moment arms of the z (nz, n), the moving points'
        direct terms (nf, n) and ``beyond`` (see :meth:`_core`)."""
        P, n = self.n_points, fm.shape[-1]
        forces = fm[:, :3]
        # wrench of each (muscle, dof) pair z on the bodies the dof moves, mapped through J
        B = _spmm(self._z_points, fm.reshape(P, 6 * n))
        if wrench is not None:
            B += _spmm(self._z_inst, wrench.reshape(-1, 6 * n))
        if lean:
            r_z = np.einsum("zcn,zcn->zn", B.reshape(-1, 6, n), np.take(J6, self._z_j, axis=0))
        else:
            B = B.reshape(-1, 6, n)
            B *= np.take(J6, self._z_j, axis=0)
            r_z = B[:, 0] + B[:, 1]
            for c in range(2, 6):
                r_z += B[:, c]

        contrib = beyond_out = None
        if self._nf:
            Tf = Tb[self._mvf_body, :3]  # (nf, 3, 3, n)
            if lean:
                dpg = np.einsum("fj,fjin->fin", self._mvf_dir, Tf)
                contrib = np.einsum("fin,fin->fn", forces[self._mvf_pt], dpg)
            else:
                dr = self._mvf_dir3
                dpg = dr[:, 0] * Tf[:, 0]
                dpg += dr[:, 1] * Tf[:, 1]
                dpg += dr[:, 2] * Tf[:, 2]
                dpg *= forces[self._mvf_pt]
                contrib = dpg[:, 0] + dpg[:, 1]
                contrib += dpg[:, 2]
            contrib *= der if self._mvf_all_coord else der * self._mvf_has_coord[:, None]
            beyond_out = beyond
        return r_z, contrib, beyond_out

    def _segments_on(self, act: np.ndarray, n: int) -> np.ndarray:
        """(S, n) float 0/1: the candidate segments in the paths for active points act (P + 1, n)."""
        key = act.tobytes() if n <= _FEW_FRAMES else None
        if key is not None:
            hit = self._patterns.get(key)
            if hit is not None:
                return hit
        a, b = self._seg_a, self._seg_b
        on = act[a] & act[b]
        if self._seg_has_between:
            on &= ~act[self._seg_between].any(axis=1)
        on = on.astype(float)
        nseg = _spmm(self._seg_sum, on)
        if np.any(nseg == 0):
            empty = [self.names[m] for m in np.flatnonzero((nseg == 0).any(axis=1))]
            raise ModelError(f"{self.source}: muscle(s) {', '.join(empty)} have fewer than two active "
                             "path points at some pose, so their length is undefined")
        if key is not None and len(self._patterns) < 4096:
            self._patterns[key] = on
        return on


_I1, _I2 = np.array([1, 2, 0]), np.array([2, 0, 1])


def _cross(a: np.ndarray, b: np.ndarray, out: np.ndarray) -> None:
    """out = a x b over axis 1 (size 3) of (k, 3, n) arrays."""
    if a.shape[-1] == 1:  # one frame: fewer, larger operations
        out[:] = a[:, _I1] * b[:, _I2] - a[:, _I2] * b[:, _I1]
        return
    a0, a1, a2 = a[:, 0], a[:, 1], a[:, 2]
    b0, b1, b2 = b[:, 0], b[:, 1], b[:, 2]
    np.multiply(a1, b2, out=out[:, 0])
    out[:, 0] -= a2 * b1
    np.multiply(a2, b0, out=out[:, 1])
    out[:, 1] -= a0 * b2
    np.multiply(a0, b1, out=out[:, 2])
    out[:, 2] -= a1 * b0


def _without_wraps(path: MusclePathSpec) -> MusclePathSpec:
    return dataclasses.replace(path, wraps=())
