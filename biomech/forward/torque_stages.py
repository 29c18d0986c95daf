"""The torque-driven dynamics (:mod:`biomech.forward.torque_driven`) as a tracking loop calls
them, solved for the accelerations: ``M_z^-1 F`` at the QP's predicted state and ``M_z^-1 F @
[1, c]`` at each plant stage.

:class:`LeanTorqueStages` evaluates both with preallocated buffers and a minimum of numpy calls
(the loop's cost is ~1 us per call on 23-27 element arrays, not arithmetic) for the lean
coordinate map (no couplers or multi-coordinate joints) with the loads given in ground and the
spatial actuators moving through one body-fixed point (the residual forces at the pelvis): the
wrench rows' generalized forces, the bias ``rnea(q, v, h'' w^2)`` and the coordinate actuators'
constant forces are rows of one matrix ``R`` (pin dofs), so that a plant stage's generalized
force is ``H^T (v @ R)`` for a control vector ``v`` (:meth:`LeanTorqueStages.controls_vector`)
built once per control. The values are those of :class:`TorqueDrivenDynamics` (the same
products, in the same order where it matters; the sums of the generalized forces differ by
round-off). :class:`GeneralStages` gives the same interface for every other torque-driven model
through :class:`TorqueDrivenDynamics` itself; :func:`torque_stages` picks one.
"""
from __future__ import annotations

from itertools import compress

import numpy as np
import pinocchio as pin
from scipy.linalg.lapack import dposv

from biomech.errors import SolverError
from biomech.forward.torque_driven import TorqueDrivenDynamics


_WORLD = pin.Convention.WORLD


def _not_positive_definite(t: float | None) -> SolverError:
    return SolverError("tracking: the mass matrix of the free coordinates is not positive definite "
                       "(a coordinate that moves no mass?)", time=t)


class GeneralStages:
    """:meth:`solved_terms`, :meth:`controls_vector` and :meth:`accelerations` of any
    torque-driven model through :meth:`TorqueDrivenDynamics.terms` and ``generalized_force``."""

    def __init__(self, dyn: TorqueDrivenDynamics, row_order=None):
        self.dyn = dyn
        self.nz, self.na = dyn.nz, dyn.na
        self._order = None if row_order is None else np.asarray(row_order, dtype=int)

    def wrench_table(self, times: np.ndarray) -> np.ndarray | None:
        """What the evaluations take as ``W`` at ``times``: :meth:`TorqueDrivenDynamics.load_wrenches`."""
        return self.dyn.load_wrenches(times)

    def solved_terms(self, x: np.ndarray, W: np.ndarray | None, t: float) -> np.ndarray:
        """``(M_z^-1 F)[row_order]`` (nz, 1 + na) at the state x (2 nz,) with ``W`` a row of
        :meth:`wrench_table` (the loads' wrenches (n_loads, 6)) or None (evaluated at ``t``)."""
        Mz, F = self.dyn.terms(x, W, t)
        _, Y, info = dposv(Mz, F)
        if info != 0:
            raise _not_positive_definite(t)
        return Y if self._order is None else Y[self._order]

    def controls_vector(self, c: np.ndarray) -> np.ndarray:
        """What :meth:`accelerations` takes for the controls c (na,): here ``[1, c]``."""
        u = np.empty(1 + self.na)
        u[0] = 1.0
        u[1:] = c
        return u

    def accelerations(self, x: np.ndarray, v: np.ndarray, W: np.ndarray | None, t: float,
                      out: np.ndarray | None = None) -> np.ndarray:
        """``wdot = M_z^-1 F @ [1, c]`` (nz,) at the state x for ``v = controls_vector(c)``
        (into ``out`` (nz,) when given)."""
        Mz, g = self.dyn.generalized_force(x, v, W, t)
        _, wdot, info = dposv(Mz, g)
        if info != 0:
            raise _not_positive_definite(t)
        if out is not None:
            out[:] = wdot
            return out
        return wdot


class LeanTorqueStages(TorqueDrivenDynamics):
    """The torque-driven terms with buffers (see the module docstring); :meth:`qualifies` says
    for which forward models. The arrays it returns are new; its buffers are its own."""

    def __init__(self, fm, row_order=None):
        super().__init__(fm)
        if not self.qualifies(self):
            raise ValueError("LeanTorqueStages: the lean coordinate map with loads in ground and the spatial "
                             "actuators at one body-fixed point only (see qualifies)")
        nz, na, npin = self.nz, self.na, self.pm.nv
        nl, nw = self.n_loads, self._W.shape[0]
        self._nw = nw
        self._with_consts = self._consts.size > 1
        # rows of R: the wrench rows' generalized forces (loads, actuators' unit wrenches), the bias
        # (weight -1), the coordinate actuators' forces per unit control on one identity dof of
        # each free coordinate (H^T maps that dof to its coordinate alone, with h' = 1)
        self._R = np.zeros((nw + 1 + na, npin))
        self._Rw = self._R[:nw]
        self._mask_w = np.ascontiguousarray(self._mask, dtype=float)
        src = np.asarray(self.coords.pin_free, dtype=int)
        ident = np.ones(npin, dtype=bool)
        ident[self._ni] = False
        ident &= src >= 0
        home = np.full(nz, -1)
        for k in np.flatnonzero(ident)[::-1]:
            home[src[k]] = k
        self._fold = bool((home >= 0).all())
        if self._fold:  # F0 = H^T B_pin for any H
            self._R[nw + 1:, home] = self._F0[:, 1:].T
        # the QP's F = (H^T R_wb^T) C + F0, C (nw + 1, 1 + na) the combination of the wrench rows
        # and the bias row into [f0 | T_z]
        self._C = np.zeros((nw + 1, 1 + na))
        self._C[:nw] = self._combine
        self._C[nw, 0] = -1.0
        self._Rwb = self._R[:nw + 1]
        self._Ct = np.ascontiguousarray(self._C.T)
        # a control vector: [1 per load row, c of each actuator row, -1, c]
        _, act_rows = self.actuators.unit_wrench_rows()
        # gathered from [c, 1, -1]: the controls and the two constants
        self._c_ext = np.array([0.0] * na + [1.0, -1.0])
        self._v_from = np.concatenate((np.full(nl, na), np.asarray(act_rows, dtype=int), [na + 1], np.arange(na)))
        self._nl = nl
        self._order = np.arange(nz) if row_order is None else np.asarray(row_order, dtype=int)
        if sorted(self._order.tolist()) != list(range(nz)):
            raise ValueError("LeanTorqueStages: row_order must be a permutation of the free coordinates")
        self._F0oT = np.ascontiguousarray(self._F0[self._order].T)
        # one buffer for what a state writes: [q_pin, v_pin | h'' w^2 | H^T | H^T in row_order]
        # (npin, npin, npin, nz npin, nz npin), so that the non-identity dofs' values go in at once
        self._buf = buf = np.zeros(3 * npin + 2 * nz * npin)
        self._qv, self._qp, self._vp = buf[:2 * npin], buf[:npin], buf[npin:2 * npin]
        self._abias = buf[2 * npin:3 * npin]
        ht0 = 3 * npin
        self._HT = buf[ht0:ht0 + nz * npin].reshape(nz, npin)
        self._HTo = buf[ht0 + nz * npin:].reshape(nz, npin)
        self._HT[:] = self._HT1
        self._HTo[:] = self._HT1[self._order]
        self._iqw = np.concatenate((self._iq, self._iw))  # [q_pin, v_pin] gathered from the state
        if self._ni.size:
            on = np.asarray(self._on_ni, dtype=bool)
            ni, ni_on = self._ni, self._ni[on]
            # flat buffer positions of: the values and speeds of the non-identity dofs, their h''
            # w^2, their H^T entries (in H^T, or in the reordered H^T)
            head = np.concatenate((ni, npin + ni, 2 * npin + ni))
            ht = ht0 + src[ni_on] * npin + ni_on
            hto = ht0 + nz * npin + np.argsort(self._order)[src[ni_on]] * npin + ni_on
            self._at_plain, self._at_ordered = np.concatenate((head, ht)), np.concatenate((head, hto))
            # the state entries the non-identity dofs read (argument, speed), gathered as a list
            self._ni_args = np.array(self._ni_q + self._ni_w, dtype=int)
            self._n_ni = len(self._ni_q)
        self._J = self.data.J  # a view of the joint Jacobians crba fills (the data's own storage)
        if self._moving is not None:
            fid, point, rows, moments, m = self._moving
            r = np.asarray(rows)
            rows = slice(int(r[0]), int(r[-1]) + 1) if np.array_equal(r, np.arange(r[0], r[-1] + 1)) else rows
            self._moving = (fid, point, rows, np.ascontiguousarray(moments.reshape(m, 3, 3)))

    def wrench_table(self, times: np.ndarray) -> np.ndarray | None:
        """What the evaluations take as ``W`` at ``times``: (n_times, k, 6) every wrench row at
        each time, the loads' (:meth:`load_wrenches`) and the actuators' unit wrenches' constant
        entries; an evaluation writes the moving point's moments into the row it is given (its
        scratch). None without loads."""
        loads = self.load_wrenches(times)
        if loads is None:
            return None
        table = np.empty((loads.shape[0],) + self._W.shape)
        table[:] = self._W
        table[:, :self._nl] = loads
        return table

    @staticmethod
    def qualifies(dyn: TorqueDrivenDynamics) -> bool:
        """True for a lean map (no couplers, no multi-coordinate joints, piecewise-cubic
        functions) whose wrenches need no body placements but the moving point's."""
        return bool(dyn._lean and not dyn._need and (dyn._moving is not None or not dyn._spatial))

    def _fill(self, x: np.ndarray, W: np.ndarray | None, ordered: bool):
        """``(M_z, H^T)`` at the state x, and R's rows updated: what :meth:`TorqueDrivenDynamics.
        _common` does (``ordered``: M_z's rows and columns and H^T's rows in ``row_order``)."""
        if self._with_consts:
            x = np.concatenate((x[:2 * self.nz], self._consts))
        x.take(self._iqw, out=self._qv)
        if self._ni.size:  # the knee translations (TorqueDrivenDynamics._nonidentity)
            xl = x[self._ni_args].tolist()
            k = self._n_ni
            speeds = xl[k:]
            vals, d1s, bias = self._nonidentity(xl[:k], speeds)
            d1w = [d1 * w for d1, w in zip(d1s, speeds)]
            self._buf[self._at_ordered if ordered else self._at_plain] = \
                vals + d1w + bias + list(compress(d1s, self._on_ni))
        HT = self._HTo if ordered else self._HT
        pm, d, qp = self.pm, self.data, self._qp
        Mp = pin.crba(pm, d, qp, _WORLD)
        R, nw = self._R, self._nw
        # the bias rnea(q_pin, v_pin, h'' w^2), as the forward model's right-hand side has it
        R[nw] = pin.rnea(pm, d, qp, self._vp, self._abias) if self._ni.size else \
            pin.nonLinearEffects(pm, d, qp, self._vp)
        if not self._symmetric:
            Mp = np.where(self._upper, Mp, Mp.T)
        Mz = np.dot(np.dot(HT, Mp), HT.T)
        if nw:
            Wall = self._W if W is None else W  # (a row of wrench_table: loads in place)
            if self._moving is not None:  # the moments p x f of the forces at the body-fixed point p
                fid, point, rows, moments = self._moving
                Wall[rows, 3:] = np.dot(moments, pin.updateFramePlacement(pm, d, fid).act(point))
            Rw = self._Rw
            np.dot(Wall, self._J, out=Rw)
            np.multiply(Rw, self._mask_w, out=Rw)
        return Mz, HT

    def solved_terms(self, x: np.ndarray, W: np.ndarray | None, t: float) -> np.ndarray:
        """``(M_z^-1 F)[row_order]`` (nz, 1 + na), ``F = [f0 | T_z]`` (:meth:`TorqueDrivenDynamics.
        terms`) at the state x with ``W`` a row of :meth:`wrench_table` (None: the loads at time
        ``t``, tabulated here): M_z and F permuted before the solve."""
        if W is None and self._nl:
            W = self.wrench_table(np.array([t]))[0]
        Mz, HT = self._fill(x, W, True)
        Ft = np.dot(self._Ct, np.dot(self._Rwb, HT.T))  # F^T: F in Fortran order, solved in place
        Ft += self._F0oT
        # M_z's upper triangle as Fortran's lower one of M_z^T (no copies)
        _, Y, info = dposv(Mz.T, Ft.T, lower=1, overwrite_a=1, overwrite_b=1)
        if info != 0:
            raise _not_positive_definite(t)
        return Y

    def controls_vector(self, c: np.ndarray) -> np.ndarray:
        """The weights of R's rows for the controls c (na,): 1 for the loads, c of each
        actuator wrench row, -1 for the bias, c for the coordinate actuators."""
        c_ext = self._c_ext
        c_ext[:-2] = c
        return c_ext.take(self._v_from)

    def accelerations(self, x: np.ndarray, v: np.ndarray, W: np.ndarray | None, t: float,
                      out: np.ndarray | None = None) -> np.ndarray:
        """``wdot = M_z^-1 F @ [1, c]`` (nz,) at the state x for ``v = controls_vector(c)`` and
        ``W`` as :meth:`solved_terms` (into ``out`` (nz,), contiguous, when given)."""
        if W is None and self._nl:
            W = self.wrench_table(np.array([t]))[0]
        Mz, HT = self._fill(x, W, False)
        f = np.dot(HT, np.dot(v, self._R), out=out)
        if not self._fold:
            f += np.dot(self._F0[:, 1:], v[self._nw + 1:])
        _, wdot, info = dposv(Mz.T, f, lower=1, overwrite_a=1, overwrite_b=1)
        if info != 0:
            raise _not_positive_definite(t)
        return wdot


def torque_stages(fm, row_order=None) -> LeanTorqueStages | GeneralStages:
    """The stage evaluator of the torque-driven forward model ``fm``: the lean one when it
    qualifies, else :class:`GeneralStages`. ``row_order`` (nz,) a permutation of the free
    coordinates: the rows of ``solved_terms`` (default their order)."""
    dyn = TorqueDrivenDynamics(fm)
    if LeanTorqueStages.qualifies(dyn):
        return LeanTorqueStages(fm, row_order)
    return GeneralStages(dyn, row_order)
