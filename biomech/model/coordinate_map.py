"""The exact map between the user's (OpenSim) coordinates and Pinocchio's.

Every Pinocchio degree of freedom is a one-dof joint whose value is a function of one
user coordinate: ``q_pin[k] = f_k(q[c_k])``. Hence

- ``q_pin = phi(q)``,
- ``v_pin = J(q) v`` with ``J[k, c_k] = f_k'(q[c_k])``,
- ``a_pin = J a + Jdot v`` with ``(Jdot v)[k] = f_k''(q[c_k]) v[c_k]^2``,
- generalized forces ``tau = J^T tau_pin``.

For a plain OpenSim coordinate ``f_k`` is the identity and ``J`` has a single 1 in that row.
All functions accept a leading batch axis: ``q`` of shape ``(..., nq)``.

Multi-coordinate joints (ConstantCurvatureJoint, EllipsoidJoint, ScapulothoracicJoint) are
*blocks* of six dofs that depend on three coordinates together (:mod:`biomech.model.joint_blocks`):
their rows of ``J`` are dense, and their velocity terms may follow OpenSim's mobilizer
(``compat=True``) instead of the derivative of the pose. In the one-coordinate tables
(``pin_coord``, ``functions``) a block dof is a :class:`~biomech.model.joint_blocks.BlockDof`
with ``d1 = d2 = 0`` here, so the diagonal formulas give nothing for it and the block terms
are added by :meth:`CoordinateMap.apply_blocks` and :meth:`CoordinateMap.block_tau`.
"""
from __future__ import annotations

import numpy as np

from biomech.model.joint_blocks import euler_chain
from biomech.spec.functions import Function


class CoordinateMap:
    """``npin`` Pinocchio dofs driven by ``nq`` user coordinates.

    Parameters
    ----------
    pin_coord : (npin,) int
        Index of the user coordinate that drives each Pinocchio dof.
    functions : list of Function, length npin
        ``q_pin[k] = functions[k](q[pin_coord[k]])``.
    nq : int
        Number of user coordinates.
    """

    def __init__(self, pin_coord, functions: list[Function], nq: int, blocks: tuple = (), angular: tuple = ()):
        self.pin_coord = np.asarray(pin_coord, dtype=int)
        self.functions = list(functions)
        self.nq = int(nq)
        self.npin = self.pin_coord.size
        #: multi-coordinate joints (biomech.model.joint_blocks.JointBlock)
        self.blocks = tuple(blocks)
        #: Ball/Free joint rotations whose OpenSim speeds are angular velocities (compat only;
        #: biomech.model.joint_blocks.AngularVelocitySpeeds)
        self.angular = tuple(angular)
        in_block = np.zeros(self.npin, dtype=bool)
        for b in self.blocks:
            in_block[b.pin_dofs] = True
        self.block_dofs = np.flatnonzero(in_block)
        ident = np.array([f.is_identity for f in self.functions], dtype=bool)
        self._ident = np.flatnonzero(ident & ~in_block)
        self._nonident = np.flatnonzero(~ident & ~in_block)
        #: (npin, nq) 0/1 matrix, selection[k, pin_coord[k]] = 1.
        self.selection = np.zeros((self.npin, self.nq))
        self.selection[np.arange(self.npin), self.pin_coord] = 1.0
        self.is_identity = bool(ident.all() and self.npin == self.nq and not self.blocks
                                and np.array_equal(self.pin_coord, np.arange(self.nq)))

    def q_pin(self, q: np.ndarray) -> np.ndarray:
        """(..., nq) -> (..., npin)."""
        q = np.asarray(q, dtype=float)
        out = np.empty(q.shape[:-1] + (self.npin,))
        out[..., self._ident] = q[..., self.pin_coord[self._ident]]
        for k in self._nonident:
            out[..., k] = self.functions[k].value(q[..., self.pin_coord[k]])
        for b in self.blocks:
            qb = q[..., b.coords].reshape(-1, b.coords.size)
            out[..., b.pin_dofs] = b.q_pin(qb).reshape(q.shape[:-1] + (6,))
        return out

    def derivatives(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """First and second derivatives of every f_k at q: two arrays (..., npin)."""
        q = np.asarray(q, dtype=float)
        d1 = np.ones(q.shape[:-1] + (self.npin,))
        d2 = np.zeros(q.shape[:-1] + (self.npin,))
        for k in self._nonident:
            x = q[..., self.pin_coord[k]]
            d1[..., k] = self.functions[k].d1(x)
            d2[..., k] = self.functions[k].d2(x)
        d1[..., self.block_dofs] = 0.0
        return d1, d2

    def values_and_derivatives(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``q_pin(q)`` and ``derivatives(q)`` (same values) with one evaluation of each
        function: three arrays (..., npin)."""
        q = np.asarray(q, dtype=float)
        out = np.empty(q.shape[:-1] + (self.npin,))
        out[..., self._ident] = q[..., self.pin_coord[self._ident]]
        d1 = np.ones(q.shape[:-1] + (self.npin,))
        d2 = np.zeros(q.shape[:-1] + (self.npin,))
        for k in self._nonident:
            out[..., k], d1[..., k], d2[..., k] = self.functions[k].value_d1_d2(q[..., self.pin_coord[k]])
        d1[..., self.block_dofs] = 0.0
        for b in self.blocks:
            qb = q[..., b.coords].reshape(-1, b.coords.size)
            out[..., b.pin_dofs] = b.q_pin(qb).reshape(q.shape[:-1] + (6,))
        return out, d1, d2

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J = d q_pin / d q, shape (..., npin, nq)."""
        q = np.asarray(q, dtype=float)
        d1, _ = self.derivatives(q)
        J = np.zeros(d1.shape[:-1] + (self.npin, self.nq))
        J[..., np.arange(self.npin), self.pin_coord] = d1
        for b in self.blocks:
            qb = q[..., b.coords].reshape(-1, b.coords.size)
            G, _ = b.velocity_map(qb, np.zeros_like(qb), compat=False)
            J[..., b.pin_dofs[:, None], b.coords[None, :]] = G.reshape(q.shape[:-1] + (6, b.coords.size))
        return J

    def v_pin(self, q, v, compat: bool = False):
        """(..., nq), (..., nq) -> (..., npin)."""
        return self.states(q, v, None, compat)[1]

    def a_pin(self, q, v, a, compat: bool = False):
        """J a + Jdot v, (..., npin)."""
        return self.states(q, v, a, compat)[2]

    def states(self, q, v, a=None, compat: bool = False):
        """q_pin, v_pin and (if a given) a_pin in one pass; ``compat`` gives multi-coordinate
        joints OpenSim's velocity terms."""
        q = np.asarray(q, dtype=float)
        qp = self.q_pin(q)
        d1, d2 = self.derivatives(q)
        vc = np.asarray(v, dtype=float)[..., self.pin_coord]
        vp = d1 * vc
        ap = None
        if a is not None:
            ap = d1 * np.asarray(a, dtype=float)[..., self.pin_coord] + d2 * vc * vc
        self.apply_blocks(q, v, a, vp, ap, compat)
        return qp, vp, ap

    def apply_blocks(self, q, v, a, vp, ap, compat: bool = False) -> None:
        """Write the multi-coordinate joints' ``v_pin = G v`` into vp and (if ``a`` given)
        ``a_pin = G a + b`` into ap, in place; arrays (..., nq) and (..., npin)."""
        if not self.blocks and not (compat and self.angular):
            return
        q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
        lead = q.shape[:-1]
        for g in self.angular if compat else ():
            qb, ub = q[..., g.coords].reshape(-1, 3), v[..., g.coords].reshape(-1, 3)
            G, bias = g.velocity_map(qb, ub)
            vp[..., g.pin_dofs] = np.einsum("nij,nj->ni", G, ub).reshape(lead + (3,))
            if a is not None and ap is not None:
                ab = np.asarray(a, dtype=float)[..., g.coords].reshape(-1, 3)
                ap[..., g.pin_dofs] = (np.einsum("nij,nj->ni", G, ab) + bias).reshape(lead + (3,))
        for b in self.blocks:
            k = b.coords.size
            qb, ub = q[..., b.coords].reshape(-1, k), v[..., b.coords].reshape(-1, k)
            G, bias = b.velocity_map(qb, ub, compat)
            vp[..., b.pin_dofs] = np.einsum("nij,nj->ni", G, ub).reshape(lead + (6,))
            if a is not None and ap is not None:
                ab = np.asarray(a, dtype=float)[..., b.coords].reshape(-1, k)
                ap[..., b.pin_dofs] = (np.einsum("nij,nj->ni", G, ab) + bias).reshape(lead + (6,))

    def block_tau(self, q, tau_pin, compat: bool = False) -> np.ndarray:
        """The multi-coordinate joints' generalized forces ``G^T tau_pin`` (..., nq)."""
        q, tau_pin = np.asarray(q, dtype=float), np.asarray(tau_pin, dtype=float)
        out = np.zeros(q.shape[:-1] + (self.nq,))
        for g in self.angular if compat else ():  # G^T replaces the identity of the diagonal map
            G, _ = g.velocity_map(q[..., g.coords].reshape(-1, 3), np.zeros((int(np.prod(q.shape[:-1])), 3)))
            tb = tau_pin[..., g.pin_dofs].reshape(-1, 3)
            out[..., g.coords] += (np.einsum("nij,ni->nj", G, tb) - tb).reshape(q.shape[:-1] + (3,))
        for b in self.blocks:
            k = b.coords.size
            qb = q[..., b.coords].reshape(-1, k)
            G, _ = b.velocity_map(qb, np.zeros_like(qb), compat)
            tb = tau_pin[..., b.pin_dofs].reshape(-1, 6)
            out[..., b.coords] += np.einsum("nij,ni->nj", G, tb).reshape(q.shape[:-1] + (k,))
        return out

    def _angular_groups(self):
        """(coords, Euler order) of every rotation whose OpenSim speeds are an angular velocity:
        EllipsoidJoint/ScapulothoracicJoint blocks and Ball/Free joint rotations."""
        out = [(b.coords, b.order) for b in self.blocks if b.kind == "ellipsoid"]
        return out + [(g.coords, "xyz") for g in self.angular]

    def rates_from_opensim_speeds(self, q, u) -> np.ndarray:
        """Coordinate rates ``qdot`` (..., nq) from OpenSim's generalized speeds ``u`` (..., nq)
        at q: the same but for the rotations of EllipsoidJoints, ScapulothoracicJoints, Ball and
        Free joints, whose OpenSim speeds are the angular velocity of M in F expressed in F
        (Simbody's mobilizers with Euler angles: ``qdot = E(q)^-1 u``). A ConstantCurvatureJoint's
        speeds are its rates (Simbody's custom mobilizer has N = 1)."""
        return self._convert_speeds(q, u, inverse=True)

    def opensim_speeds(self, q, qdot) -> np.ndarray:
        """OpenSim's generalized speeds ``u = E(q) qdot`` (..., nq) from coordinate rates (the
        inverse of :meth:`rates_from_opensim_speeds`)."""
        return self._convert_speeds(q, qdot, inverse=False)

    def _convert_speeds(self, q, x, inverse: bool) -> np.ndarray:
        q, x = np.asarray(q, dtype=float), np.asarray(x, dtype=float)
        out = x.copy()
        for coords, order in self._angular_groups():
            qb, xb = q[..., coords].reshape(-1, 3), x[..., coords].reshape(-1, 3)
            _, E = euler_chain(order, qb)
            y = np.linalg.solve(E, xb[..., None])[..., 0] if inverse else np.einsum("nij,nj->ni", E, xb)
            out[..., coords] = y.reshape(x.shape[:-1] + (3,))
        return out

    def tau_user(self, q, tau_pin, compat: bool = False):
        """Generalized forces on the user coordinates: J^T tau_pin, (..., nq)."""
        d1, _ = self.derivatives(q)
        tau = (d1 * np.asarray(tau_pin, dtype=float)) @ self.selection
        if self.blocks or (compat and self.angular):
            tau = tau + self.block_tau(q, tau_pin, compat)
        return tau
