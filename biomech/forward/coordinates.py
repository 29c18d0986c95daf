"""The coordinates forward dynamics integrates, and the map from them to Pinocchio's.

Forward dynamics integrates only the *free* coordinates ``z``: the model's coordinates that
are neither locked nor the dependent of a CoordinateCouplerConstraint. Every user coordinate
is then a function of at most one free coordinate,

- free: ``q[c] = z[i]``;
- dependent: ``q[c] = s f(q[ind])`` with ``ind`` free (or locked: a constant);
- locked: ``q[c]`` held at its initial value (OpenSim's locked coordinates: zero speed),

and every Pinocchio dof a function of one user coordinate (:mod:`biomech.model.coordinate_map`),
so the composed map is diagonal-sparse again: ``q_pin[k] = h_k(z[i_k])`` (or a constant). With
``h'`` and ``h''`` of each dof,

- ``v_pin = H w`` with ``H[k, i_k] = h'_k``, ``a_pin = H wdot + h'' w[i_k]^2``,
- ``M_z = H^T M_pin H``, ``b_z = H^T rnea(q_pin, v_pin, h'' w^2)`` (gravity included),
- generalized forces on user coordinates map as ``tau_z = G^T tau_user`` with
  ``G = dq/dz`` (nq, nz), and Pinocchio's as ``tau_z = H^T tau_pin``.

The six dofs of a multi-coordinate joint (:mod:`biomech.model.joint_blocks`) are functions of
its three coordinates together, ``q_pin[dofs] = phi(q[coords])``: their rows of ``H`` are dense,
``G_b dq[coords]/dz`` with ``G_b = d phi / dq``, and their velocity terms ``G_b qddot_bias[coords]
+ Gdot_b v[coords]``. Forward dynamics integrates the coordinates and their time derivatives
(``qdot = w``, the exact speeds of the joint blocks); OpenSim's own speeds of these joints
(``simbody_compat``) are a different parameterisation of the same motion for the
EllipsoidJoint, and not the derivative of the pose for the ConstantCurvatureJoint.

The state of a :class:`FreeCoordinates` evaluation lives in a :class:`CoordinateState`; the map
itself is immutable.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from biomech.errors import ModelError
from biomech.path.function_bank import FunctionBank


@dataclass
class CoordinateState:
    """One evaluation of the map at (z, w).

    ``q``, ``v`` (nq,) user coordinates and speeds; ``q_pin``, ``v_pin`` (npin,);
    ``h1``, ``h2`` (npin,) first and second derivatives of each Pinocchio dof in its free
    coordinate (0 for constant dofs); ``a_bias_pin`` (npin,) = h'' w^2; ``g1`` (nq,) dq/dz of
    each user coordinate in its free coordinate.
    """

    z: np.ndarray
    w: np.ndarray
    q: np.ndarray
    v: np.ndarray
    q_pin: np.ndarray
    v_pin: np.ndarray
    h1: np.ndarray
    h2: np.ndarray
    a_bias_pin: np.ndarray
    g1: np.ndarray
    #: per multi-coordinate joint, ``G_b = d q_pin[dofs] / d q[coords]`` (6, 3)
    block_G: tuple = ()


class FreeCoordinates:
    """The free coordinates of ``model`` with ``locked`` (names; default: the model's locked
    coordinates) held fixed at the values of ``q_fixed`` (nq,).

    Attributes: ``names`` (nz,), ``index`` (nz,) user-coordinate index of each free coordinate,
    ``user_free`` (nq,) free index driving each user coordinate (-1: constant),
    ``pin_free`` (npin,) free index driving each Pinocchio dof (-1: constant),
    ``S`` (npin, nz) 0/1 selection of ``pin_free``, ``Gsel`` (nq, nz) of ``user_free``.
    """

    def __init__(self, model, q_fixed: np.ndarray, locked=None):
        self.model = model
        nq = model.nq
        names = model.coord_names
        locked_names = set(n for n, lk in zip(names, model.coord_locked) if lk) if locked is None else set(locked)
        for n in locked_names:
            model.coord_index(n)  # raises DataError naming the coordinate
        deps = {c.dependent: c for c in model.couplers}
        for c in model.couplers:
            if c.independent in deps:
                raise ModelError(f"{model.source}: CoordinateCouplerConstraint {c.name!r}: its independent "
                                 f"coordinate {c.independent!r} is itself dependent; chained couplers are not "
                                 "supported by forward dynamics")
            if c.dependent in locked_names and c.independent not in locked_names:
                raise ModelError(f"{model.source}: coordinate {c.dependent!r} is locked but follows "
                                 f"{c.independent!r} through CoordinateCouplerConstraint {c.name!r}, which is not")
        free = [i for i, n in enumerate(names) if n not in locked_names and n not in deps]
        self.index = np.array(free, dtype=int)
        self.names = tuple(names[i] for i in free)
        self.nz = len(free)
        self.nq = nq
        slot = {c: k for k, c in enumerate(free)}
        self.q_fixed = np.asarray(q_fixed, dtype=float).copy()
        self.locked = tuple(n for n in names if n in locked_names)

        # user coordinate -> free index; dependents through their coupler function
        user_free = np.full(nq, -1, dtype=int)
        user_free[self.index] = np.arange(self.nz)
        self._dep = np.array([model.coord_index(c.dependent) for c in model.couplers], dtype=int)
        self._dep_ind = np.array([model.coord_index(c.independent) for c in model.couplers], dtype=int)
        self._dep_scale = np.array([c.scale_factor for c in model.couplers], dtype=float)
        self._dep_bank = FunctionBank([c.function for c in model.couplers])
        for d, i in zip(self._dep, self._dep_ind):
            user_free[d] = slot.get(int(i), -1)
        self.user_free = user_free
        # the dependents of locked independents are constants: fix them now
        self.q_fixed = self._apply_couplers(self.q_fixed)[0]

        cm = model.cmap
        self.npin = cm.npin
        self.pin_coord = cm.pin_coord
        self.pin_free = user_free[cm.pin_coord]
        self.blocks = tuple(cm.blocks)
        self._nonident = np.array([k for k, f in enumerate(cm.functions)
                                   if not f.is_identity and k not in set(cm.block_dofs.tolist())], dtype=int)
        self._pin_bank = FunctionBank([cm.functions[k] for k in self._nonident])
        self.S = np.zeros((self.npin, self.nz))
        on = (self.pin_free >= 0) & ~np.isin(np.arange(self.npin), cm.block_dofs)  # blocks: block_G
        self.S[np.flatnonzero(on), self.pin_free[on]] = 1.0
        self.Gsel = np.zeros((nq, self.nz))
        onq = user_free >= 0
        self.Gsel[np.flatnonzero(onq), user_free[onq]] = 1.0
        self._pin_on = on.astype(float)
        self._user_on = onq.astype(float)
        self._on_idx = np.flatnonzero(onq)
        self._on_src = user_free[onq]
        self._dep_moves = user_free[self._dep] >= 0 if self._dep.size else np.zeros(0, dtype=bool)
        #: True when q_pin = z exactly (no locks, couplers or non-identity joint functions)
        self.is_identity = bool(cm.is_identity and not model.couplers and self.nz == nq)

    # --------------------------------------------------------------------------------------
    def _apply_couplers(self, q):
        """Dependents from independents: q (nq,) -> (q, dq_dep/dq_ind, d2) of each coupler."""
        q = q.copy()
        if self._dep.size == 0:
            return q, np.zeros(0), np.zeros(0)
        f, f1, f2 = self._dep_bank(q[self._dep_ind])
        q[self._dep] = self._dep_scale * f
        return q, self._dep_scale * f1, self._dep_scale * f2

    def full_q(self, z: np.ndarray) -> np.ndarray:
        """User coordinates (nq,) at free coordinates z (nz,)."""
        q = self.q_fixed.copy()
        q[self.index] = z
        return self._apply_couplers(q)[0]

    def state(self, z: np.ndarray, w: np.ndarray) -> CoordinateState:
        """Evaluate the map at free coordinates z and speeds w (nz,)."""
        q = self.q_fixed.copy()
        q[self.index] = z
        wz = np.zeros(self.nq)  # speed of the free coordinate driving each user coordinate
        wz[self._on_idx] = w[self._on_src]
        if self._dep.size:
            q, d1, d2 = self._apply_couplers(q)
            g1 = self._user_on.copy()
            g2 = np.zeros(self.nq)
            g1[self._dep] = np.where(self._dep_moves, d1, 0.0)
            g2[self._dep] = np.where(self._dep_moves, d2, 0.0)
            v = g1 * wz
            gc1, gc2 = g1[self.pin_coord], g2[self.pin_coord]
        else:
            g1, v = self._user_on, wz
            gc1, gc2 = self._pin_on, None
        # Pinocchio dofs: q_pin = f(q[c]), chain rule through g
        qp = q[self.pin_coord]
        if self._nonident.size:
            f1 = np.ones(self.npin)
            f2 = np.zeros(self.npin)
            fv, fd1, fd2 = self._pin_bank(qp[self._nonident])
            qp[self._nonident], f1[self._nonident], f2[self._nonident] = fv, fd1, fd2
            h1 = f1 * gc1
            h2 = f2 * gc1 * gc1 if gc2 is None else f2 * gc1 * gc1 + f1 * gc2
        else:
            h1 = gc1
            h2 = np.zeros(self.npin) if gc2 is None else gc2
        wp = wz[self.pin_coord]
        vp, ab = h1 * wp, h2 * wp * wp
        block_G = ()
        if self.blocks:
            block_G = self._apply_blocks(q, v, g2 * wz * wz if self._dep.size else None, qp, vp, ab)
        return CoordinateState(z=z, w=w, q=q, v=v, q_pin=qp, v_pin=vp, h1=h1, h2=h2,
                               a_bias_pin=ab, g1=g1, block_G=block_G)

    def _apply_blocks(self, q, v, qdd_bias, qp, vp, ab) -> tuple:
        """The multi-coordinate joints' q_pin, v_pin = G_b v and a_pin at zero free accelerations
        ``G_b qdd_bias + Gdot_b v`` (qdd_bias (nq,): the couplers' curvature, or None), written
        into qp, vp, ab in place; returns the G_b."""
        out = []
        for b in self.blocks:
            qb, vb = q[b.coords][None], v[b.coords][None]
            Gb, bias = b.velocity_map(qb, vb, compat=False)
            qp[b.pin_dofs] = b.q_pin(qb)[0]
            vp[b.pin_dofs] = Gb[0] @ vb[0]
            ab[b.pin_dofs] = bias[0] if qdd_bias is None else bias[0] + Gb[0] @ qdd_bias[b.coords]
            out.append(Gb[0])
        return tuple(out)

    # --------------------------------------------------------------------------------------
    def H(self, cs: CoordinateState) -> np.ndarray:
        """d q_pin / d z, (npin, nz)."""
        H = self.S * cs.h1[:, None]
        if self.blocks:
            Gz = self.G(cs)
            for b, Gb in zip(self.blocks, cs.block_G):
                H[b.pin_dofs] = Gb @ Gz[b.coords]
        return H

    def G(self, cs: CoordinateState) -> np.ndarray:
        """d q / d z, (nq, nz)."""
        return self.Gsel * cs.g1[:, None]

    def accelerations(self, cs: CoordinateState, wdot: np.ndarray) -> np.ndarray:
        """User-coordinate accelerations (nq,) for free accelerations wdot (nz,)."""
        q2 = np.zeros(self.nq)
        on = self.user_free >= 0
        wz = np.zeros(self.nq)
        wz[on] = cs.w[self.user_free[on]]
        q2[on] = wdot[self.user_free[on]]
        # d2q/dt2 = g' zdd + g'' w^2 for dependents, zdd for free, 0 for locked
        g2 = np.zeros(self.nq)
        if self._dep.size:
            q = cs.q.copy()
            _, _, d2 = self._apply_couplers(q)
            g2[self._dep] = np.where(self.user_free[self._dep] >= 0, d2, 0.0)
        return cs.g1 * q2 + g2 * wz * wz

    def free_of(self, q: np.ndarray) -> np.ndarray:
        """Free coordinates (nz,) (or speeds) picked out of user values (nq,)."""
        return np.asarray(q, dtype=float)[..., self.index]
