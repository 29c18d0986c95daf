"""The forward dynamics of a skeleton driven by torque, point and coordinate actuators only
(no muscles), in the control-affine form a tracking loop needs:

    M_z(z) wdot = f0(t, z, w) + T_z(z) c,

``M_z = H^T M_pin H`` the mass matrix of the free coordinates, ``f0 = H^T (tau_pin(loads) -
rnea(q_pin, v_pin, h'' w^2))`` everything but the actuators (gravity, velocity terms, the
prescribed external loads), ``T_z`` (nz, na) the generalized force of each actuator at unit
control (times its optimal force). The terms are those of :class:`~biomech.forward.dynamics.
ForwardModel` (its coordinate map, body frames, load and actuator wrenches), assembled once per
state for any controls: the residual reduction's QP needs ``M_z^-1 T_z`` and ``M_z^-1 f0`` at a
predicted state, and its plant the same terms at the integration stages. The velocity terms come
from ``computeAllTerms`` (``nle + M_pin h'' w^2``, the RNEA of the full model's bias, to round-off).

Only models whose ForwardModel holds nothing else (no muscles, coordinate limit forces or
springs, point springs, contact, body constraints or correction controller) qualify:
:meth:`TorqueDrivenDynamics.supports`.
"""
from __future__ import annotations

from bisect import bisect_right

import numpy as np
import pinocchio as pin

from biomech.errors import DataError


class TorqueDrivenDynamics:
    """The control-affine terms of ``fm`` (a :class:`~biomech.forward.dynamics.ForwardModel`
    without muscles; see the module docstring). ``terms(x, W)`` at the state x = [z, w] (2 nz,)
    with ``W`` (n_loads, 6) the external loads' wrenches in ground about the origin
    (:meth:`load_wrenches`) returns ``(M_z (nz, nz), F (nz, 1 + na))``, ``F = [f0 | T_z]``:
    ``M_z wdot = F @ [1, c]``."""

    def __init__(self, fm):
        if not self.supports(fm):
            raise DataError("the torque-driven dynamics need a forward model without muscles, coordinate or "
                            "point springs, contact, constraints or a correction controller")
        self.fm = fm
        co = self.coords = fm.coords
        self.nz = nz = fm.nz
        self.pm = fm.pm
        self.data = self.pm.createData()
        npin = co.npin
        self._upper = np.triu(np.ones((npin, npin), dtype=bool))
        # crba fills the upper triangle; Pinocchio 4 also mirrors it: checked once here
        probe = pin.crba(self.pm, self.data, pin.neutral(self.pm), pin.Convention.WORLD)
        self._symmetric = bool(np.array_equal(probe, probe.T) and np.any(np.tril(probe, -1) != 0.0))
        acts = self.actuators = fm.actuators
        self.na = na = acts.n
        self._coord_B = acts.coordinate_matrix()  # (nq, na) user-coordinate forces per unit control
        self._frame_ids = fm.frames.frame_ids
        self._X = np.zeros((fm.frames.n_slots, 4, 4))
        self.loads = fm.loads
        nl = self.n_loads = 0 if fm.loads is None else fm.loads.n
        # body slots whose placements the wrenches need: the spatial actuators' (and every body
        # for loads expressed in a body)
        act_slots, act_rows = acts.unit_wrench_rows()
        need = set(acts.frame_slots())
        load_slots = np.zeros(0, dtype=int)
        if fm.loads is not None:
            load_slots = 1 + np.asarray(fm.loads.body, dtype=int)
            if not fm.loads.in_ground:
                need |= set(range(1, fm.frames.n_slots))
        self._need = [(s, self._frame_ids[s]) for s in sorted(need) if s > 0]
        # residual forces at one body-fixed point with directions in ground (and loads given in
        # ground): only the forces' moments move, p x f from the point's position in ground
        self._moving = acts.moving_point() if (fm.loads is None or fm.loads.in_ground) else None
        if self._moving is not None:
            slot, point, rows, moments = self._moving
            self._moving = (self._frame_ids[slot], point, (nl + rows).tolist(), moments, rows.size)
            self._need = []
        slots = np.concatenate([load_slots, act_slots]).astype(int)
        self._mask = fm.frames.support[slots]  # (k, npin) the dofs that move each wrench's body
        self._W = np.zeros((slots.size, 6))  # the wrenches: loads, then the actuators' unit rows
        # rows -> [the loads' generalized force | each actuator's]
        self._combine = np.zeros((slots.size, 1 + na))
        self._combine[:nl, 0] = 1.0
        self._combine[nl + np.arange(act_slots.size), 1 + act_rows] = 1.0
        self._spatial = act_slots.size > 0
        if self._moving is not None:
            self._W[nl:] = acts.constant_unit_wrenches()
        # the lean map (no couplers, no multi-coordinate joints): q_pin[k] = h_k(z[i_k]) or a constant
        self._lean = bool(not fm.model.couplers and not co.blocks)
        self._F0 = np.zeros((nz, 1 + na))  # the constant part of F: coordinate actuators
        if self._lean:
            self._lean_map(co)
            self._F0[:, 1:] = co.Gsel.T @ self._coord_B  # G = dq/dz is the constant selection

    def _lean_map(self, co):
        nz = self.nz
        src = np.asarray(co.pin_free, dtype=int)
        const = np.flatnonzero(src < 0)
        self._consts = np.append(np.asarray(co.q_fixed, dtype=float)[co.pin_coord[const]], 0.0)
        # q_pin and v_pin gathered from [z, w, constant dofs' values, 0]
        self._iq = np.where(src >= 0, src, 0)
        self._iq[const] = 2 * nz + np.arange(const.size)
        self._iw = np.where(src >= 0, nz + src, 2 * nz + const.size)
        self._ni = np.asarray(co._nonident, dtype=int)
        self._h1 = (src >= 0).astype(float)
        # H^T = S^T diag(h'): h' of a dof is 1 for identity dofs, 0 for constant ones, the
        # function's derivative for a function of a free coordinate and 0 of a locked one
        self._ST = np.ascontiguousarray(co.S.T)
        self._HT1 = self._ST * self._h1
        self._on_ni = (src[self._ni] >= 0).tolist()
        # where in the state (or [state, constants]) each non-identity dof's argument and speed are
        self._ni_q, self._ni_w = self._iq[self._ni].tolist(), self._iw[self._ni].tolist()
        tables = co._pin_bank.cubic_tables()
        if self._ni.size and tables is None:  # functions that are not piecewise cubics: the general map
            self._lean = False
            return
        if self._ni.size:
            knots, pc = tables  # knots (m, k) padded with inf; pieces (m, k + 1, 5): x_start, y, b, c, d
            self._knot_lists = [row[np.isfinite(row)].tolist() for row in knots]
            self._piece_lists = [[tuple(piece) for piece in rows] for rows in pc.tolist()]

    @staticmethod
    def supports(fm) -> bool:
        """True when ``fm`` is a torque-driven skeleton these terms describe in full."""
        return bool(not fm.has_muscles and fm.coord_forces.empty and fm.point_springs.empty and fm.contact.empty
                    and fm.correction is None and not fm.constrained)

    def load_wrenches(self, times: np.ndarray) -> np.ndarray | None:
        """(n_times, n_loads, 6) wrenches in ground of loads given in ground at ``times`` (one
        vectorized spline evaluation), or None (no loads, or loads expressed in a body: those
        are evaluated per state by :meth:`terms` with ``W=None`` and ``t``)."""
        if self.loads is None or not self.loads.in_ground:
            return None
        return self.loads.ground_wrenches_at(np.asarray(times, float))

    def _nonidentity(self, args: list, speeds: list):
        """The non-identity dofs (knee translations) at their coordinates' values ``args`` and
        speeds ``speeds`` (lists, in their order): ``(values, h', h'' w^2)``, lists; h' = h'' = 0
        for a function of a locked coordinate. One by one in Python floats (a handful of scalars
        costs less than a dozen numpy calls), on FunctionBank's pieces with its Horner forms, so
        the values are those of the forward model's map to the last bit."""
        vals, d1s, bias = [], [], []
        for a, w, knots, pieces, on in zip(args, speeds, self._knot_lists, self._piece_lists, self._on_ni):
            x0, y, b, c, d = pieces[bisect_right(knots, a)]
            dx = a - x0
            vals.append(y + dx * (b + dx * (c + dx * d)))
            d1s.append(b + dx * (2.0 * c + 3.0 * dx * d) if on else 0.0)
            bias.append((2.0 * c + 6.0 * dx * d) * w * w if on else 0.0)
        return vals, d1s, bias

    def _pin_state(self, x: np.ndarray):
        """(q_pin, v_pin, the bias acceleration h'' w^2, H^T, cs) at the state x: what
        :meth:`FreeCoordinates.state` and ``H`` give (H^T (nz, npin)). For a map without couplers
        and multi-coordinate joints (cs None) without the general map's bookkeeping, and the bias
        acceleration as its values at the non-identity dofs only (a list, in their order)."""
        nz = self.nz
        if not self._lean:
            cs = self.coords.state(x[:nz], x[nz:2 * nz])
            return cs.q_pin, cs.v_pin, cs.a_bias_pin, self.coords.H(cs).T, cs
        if self._consts.size > 1:
            xe = np.concatenate((x[:2 * nz], self._consts))
            qp, wp = xe[self._iq], xe[self._iw]
        else:  # no constant dofs: q_pin and v_pin straight from the state
            qp, wp = x[self._iq], x[self._iw]
        if not self._ni.size:
            return qp, self._h1 * wp, [], self._HT1, None
        xl = x.tolist() if self._consts.size <= 1 else xe.tolist()
        vals, d1s, bias = self._nonidentity([xl[i] for i in self._ni_q], [xl[i] for i in self._ni_w])
        qp[self._ni] = vals
        h1 = self._h1.copy()
        h1[self._ni] = d1s
        return qp, h1 * wp, bias, self._ST * h1, None

    def _common(self, x: np.ndarray, W: np.ndarray | None, t: float | None):
        """What :meth:`terms` and :meth:`generalized_force` share at the state x: ``(M_z, the
        bias rnea(q_pin, v_pin, h'' w^2) (npin,), the wrench rows' generalized forces (k, npin),
        H^T, cs)``."""
        qp, vp, ab, HT, cs = self._pin_state(x)
        pm, d = self.pm, self.data
        pin.crba(pm, d, qp, pin.Convention.WORLD)  # M (upper triangle) and the joint Jacobians J
        nle = pin.nonLinearEffects(pm, d, qp, vp)
        X = self._X
        if self._need:
            pin.updateFramePlacements(pm, d)
            oMf = d.oMf
            for s, fid in self._need:
                X[s] = oMf[fid].homogeneous
        Mp = d.M
        if not self._symmetric:
            Mp = np.where(self._upper, Mp, Mp.T)  # crba filled the upper triangle only
        Mz = np.dot(np.dot(HT, Mp), HT.T)
        if cs is not None:
            bias = nle + Mp @ ab  # rnea(q_pin, v_pin, h'' w^2)
        elif ab:
            a_bias = np.zeros(Mp.shape[0])  # h'' w^2: zero but at the non-identity dofs
            a_bias[self._ni] = ab
            bias = nle + np.dot(Mp, a_bias)
        else:
            bias = nle
        Wall, nl = self._W, self.n_loads
        if nl:
            Wall[:nl] = W if W is not None else self.loads.wrenches(t, X)
        if self._moving is not None:
            fid, point, rows, moments, m = self._moving
            pin.updateFramePlacement(pm, d, fid)
            Wall[rows, 3:] = np.dot(moments, d.oMf[fid].act(point)).reshape(m, 3)
        elif self._spatial:
            self.actuators.unit_wrenches(X, out=Wall[nl:])
        rows = np.dot(Wall, d.J) * self._mask if Wall.shape[0] else None
        return Mz, bias, rows, HT, cs

    def terms(self, x: np.ndarray, W: np.ndarray | None = None, t: float | None = None):
        """``(M_z, F)`` at the state x = [z, w] (2 nz,); ``W`` (n_loads, 6) the loads' wrenches
        (None: the loads at time ``t``, evaluated here)."""
        Mz, bias, rows, HT, cs = self._common(x, W, t)
        if rows is not None:  # H^T (rows^T combine) - [H^T bias | 0], the cheaper product order
            F = np.dot(np.dot(HT, rows.T), self._combine)
            F[:, 0] -= np.dot(HT, bias)
        else:
            F = np.zeros((HT.shape[0], 1 + self.na))
            F[:, 0] = -np.dot(HT, bias)
        if cs is None:
            F += self._F0
        elif self.actuators.coord_act.size:
            F[:, 1:] += self.coords.G(cs).T @ self._coord_B
        return Mz, F

    def generalized_force(self, x: np.ndarray, u: np.ndarray, W: np.ndarray | None = None,
                          t: float | None = None):
        """``(M_z, F @ u)`` at the state x for ``u = [1, controls]`` (1 + na,): what
        :meth:`terms` gives, without forming F's columns (a plant stage needs only the sum)."""
        Mz, bias, rows, HT, cs = self._common(x, W, t)
        g = -bias if rows is None else np.dot(np.dot(self._combine, u), rows) - bias
        f = np.dot(HT, g)
        if cs is None:
            f += np.dot(self._F0, u)
        elif self.actuators.coord_act.size:
            f += self.coords.G(cs).T @ (self._coord_B @ u[1:])
        return Mz, f
