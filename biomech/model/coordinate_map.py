"""The exact map between the user's (OpenSim) coordinates and Pinocchio's.

Every Pinocchio degree of freedom is a one-dof joint whose value is a function of one
user coordinate: ``q_pin[k] = f_k(q[c_k])``. Hence

- ``q_pin = phi(q)``,
- ``v_pin = J(q) v`` with ``J[k, c_k] = f_k'(q[c_k])``,
- ``a_pin = J a + Jdot v`` with ``(Jdot v)[k] = f_k''(q[c_k]) v[c_k]^2``,
- generalized forces ``tau = J^T tau_pin``.

For a plain OpenSim coordinate ``f_k`` is the identity and ``J`` has a single 1 in that row.
All functions accept a leading batch axis: ``q`` of shape ``(..., nq)``.
"""
from __future__ import annotations

import numpy as np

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

    def __init__(self, pin_coord, functions: list[Function], nq: int):
        self.pin_coord = np.asarray(pin_coord, dtype=int)
        self.functions = list(functions)
        self.nq = int(nq)
        self.npin = self.pin_coord.size
        ident = np.array([f.is_identity for f in self.functions], dtype=bool)
        self._ident = np.flatnonzero(ident)
        self._nonident = np.flatnonzero(~ident)
        #: (npin, nq) 0/1 matrix, selection[k, pin_coord[k]] = 1.
        self.selection = np.zeros((self.npin, self.nq))
        self.selection[np.arange(self.npin), self.pin_coord] = 1.0
        self.is_identity = bool(ident.all() and self.npin == self.nq
                                and np.array_equal(self.pin_coord, np.arange(self.nq)))

    def q_pin(self, q: np.ndarray) -> np.ndarray:
        """(..., nq) -> (..., npin)."""
        q = np.asarray(q, dtype=float)
        out = np.empty(q.shape[:-1] + (self.npin,))
        out[..., self._ident] = q[..., self.pin_coord[self._ident]]
        for k in self._nonident:
            out[..., k] = self.functions[k].value(q[..., self.pin_coord[k]])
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
        return out, d1, d2

    def jacobian(self, q: np.ndarray) -> np.ndarray:
        """J = d q_pin / d q, shape (..., npin, nq)."""
        d1, _ = self.derivatives(q)
        J = np.zeros(d1.shape[:-1] + (self.npin, self.nq))
        J[..., np.arange(self.npin), self.pin_coord] = d1
        return J

    def v_pin(self, q, v):
        """(..., nq), (..., nq) -> (..., npin)."""
        d1, _ = self.derivatives(q)
        return d1 * np.asarray(v)[..., self.pin_coord]

    def a_pin(self, q, v, a):
        """J a + Jdot v, (..., npin)."""
        d1, d2 = self.derivatives(q)
        vc = np.asarray(v)[..., self.pin_coord]
        return d1 * np.asarray(a)[..., self.pin_coord] + d2 * vc * vc

    def states(self, q, v, a=None):
        """q_pin, v_pin and (if a given) a_pin in one pass."""
        q = np.asarray(q, dtype=float)
        qp = self.q_pin(q)
        d1, d2 = self.derivatives(q)
        vc = np.asarray(v, dtype=float)[..., self.pin_coord]
        vp = d1 * vc
        if a is None:
            return qp, vp, None
        ap = d1 * np.asarray(a, dtype=float)[..., self.pin_coord] + d2 * vc * vc
        return qp, vp, ap

    def tau_user(self, q, tau_pin):
        """Generalized forces on the user coordinates: J^T tau_pin, (..., nq)."""
        d1, _ = self.derivatives(q)
        return (d1 * np.asarray(tau_pin, dtype=float)) @ self.selection
