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
        slots = np.concatenate([load_slots, act_slots]).astype(int)
        self._mask = fm.frames.support[slots]  # (k, npin) the dofs that move each wrench's body
        self._W = np.zeros((slots.size, 6))  # the wrenches: loads, then the actuators' unit rows
        # rows -> [the loads' generalized force | each actuator's]
        self._combine = np.zeros((slots.size, 1 + na))
        self._combine[:nl, 0] = 1.0
        self._combine[nl + np.arange(act_slots.size), 1 + act_rows] = 1.0
        self._spatial = act_slots.size > 0
        # the lean map (no couplers, no multi-coordinate joints): q_pin[k] = h_k(z[i_k]) or a constant
        self._lean = bool(not fm.model.couplers and not co.blocks)
        self._F0 = np.zeros((nz, 1 + na))  # the constant part of F: coordinate actuators
        if self._lean:
            self._lean_map(co)
            self._F0[:, 1:] = co.Gsel.T @ self._coord_B  # G = dq/dz is the constant selection

    def _lean_map(self, co):
        nz, npin = self.nz, co.npin
        src = np.asarray(co.pin_free, dtype=int)
        const = np.flatnonzero(src < 0)
        self._consts = np.append(np.asarray(co.q_fixed, dtype=float)[co.pin_coord[const]], 0.0)
        # q_pin and v_pin gathered from [z, w, constant dofs' values, 0]
        self._iq = np.where(src >= 0, src, 0)
        self._iq[const] = 2 * nz + np.arange(const.size)
        self._iw = np.where(src >= 0, nz + src, 2 * nz + const.size)
        self._ni = np.asarray(co._nonident, dtype=int)
        self._h1 = (src >= 0).astype(float)
        self._h2 = np.zeros(npin)
        # h' of a dof: 1 for identity dofs, 0 for constant ones, the function's derivative times
        # 1 (a function of a free coordinate) or 0 (of a locked one); h'' likewise
        m = self._ni.size
        self._h_ends = np.array([1.0, 0.0])
        on_ni = src[self._ni] >= 0
        self._ih1 = np.where(src >= 0, 0, 1)
        self._ih1[self._ni] = np.where(on_ni, 2 + np.arange(m), 1)
        self._ih2 = np.ones(npin, dtype=int)
        self._ih2[self._ni] = np.where(on_ni, 2 + m + np.arange(m), 1)
        self._S = co.S
        tables = co._pin_bank.cubic_tables()
        if self._ni.size and tables is None:  # functions that are not piecewise cubics: the general map
            self._lean = False
            return
        if self._ni.size:
            # piece p of function r: [value, first, second derivative] = C[r, p] @ [1, dx, dx^2, dx^3]
            knots, pc = tables  # pieces (m, pieces, 5): x_start, y, b, c, d
            m, npc = pc.shape[:2]
            C = np.zeros((m, npc, 3, 4))
            C[..., 0, :] = pc[..., 1:5]
            C[..., 1, 0], C[..., 1, 1], C[..., 1, 2] = pc[..., 2], 2.0 * pc[..., 3], 3.0 * pc[..., 4]
            C[..., 2, 0], C[..., 2, 1] = 2.0 * pc[..., 3], 6.0 * pc[..., 4]
            self._cubic_C = C.reshape(m * npc, 3, 4)
            self._cubic_x0 = pc[..., 0].reshape(-1)
            self._cubic_knots = knots
            self._cubic_offset = np.arange(m) * npc
            self._powers = np.arange(4.0)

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

    def _pin_state(self, x: np.ndarray):
        """(q_pin, v_pin, h'' w^2, H, cs) at the state x: :meth:`FreeCoordinates.state` and
        ``H``; for a map without couplers and multi-coordinate joints without the general map's
        bookkeeping (cs None), otherwise through it."""
        nz = self.nz
        if not self._lean:
            cs = self.coords.state(x[:nz], x[nz:2 * nz])
            return cs.q_pin, cs.v_pin, cs.a_bias_pin, self.coords.H(cs), cs
        xe = np.concatenate((x[:2 * nz], self._consts))
        qp, wp = xe[self._iq], xe[self._iw]
        if not self._ni.size:
            return qp, self._h1 * wp, self._h2, self._S * self._h1[:, None], None
        arg = qp[self._ni]  # the non-identity dofs' coordinates (FunctionBank's pieces)
        piece = np.add.reduce(self._cubic_knots <= arg[:, None], axis=1) + self._cubic_offset
        dx = arg - self._cubic_x0[piece]
        vals = (self._cubic_C[piece] @ (dx[:, None] ** self._powers)[:, :, None])[:, :, 0].T  # (3, m)
        qp[self._ni] = vals[0]
        # h' and h'' of every dof: [1 (identity) | 0 (constant) | the functions'] gathered
        h = np.concatenate((self._h_ends, vals[1], vals[2]))
        h1, h2 = h[self._ih1], h[self._ih2]
        return qp, h1 * wp, h2 * wp * wp, self._S * h1[:, None], None

    def terms(self, x: np.ndarray, W: np.ndarray | None = None, t: float | None = None):
        """``(M_z, F)`` at the state x = [z, w] (2 nz,); ``W`` (n_loads, 6) the loads' wrenches
        (None: the loads at time ``t``, evaluated here)."""
        qp, vp, ab, H, cs = self._pin_state(x)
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
        HT = H.T
        Mz = HT @ Mp @ H
        bias = nle + Mp @ ab  # rnea(q_pin, v_pin, h'' w^2)
        Wall, nl = self._W, self.n_loads
        if nl:
            Wall[:nl] = W if W is not None else self.loads.wrenches(t, X)
        if self._spatial:
            self.actuators.unit_wrenches(X, out=Wall[nl:])
        if Wall.shape[0]:
            G = ((Wall @ d.J) * self._mask).T @ self._combine  # (npin, 1 + na)
            G[:, 0] -= bias
        else:
            G = np.zeros((H.shape[0], 1 + self.na))
            G[:, 0] = -bias
        F = HT @ G
        if cs is None:
            F += self._F0
        elif self.actuators.coord_act.size:
            F[:, 1:] += self.coords.G(cs).T @ self._coord_B
        return Mz, F
