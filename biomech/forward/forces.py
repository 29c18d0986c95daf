"""Force elements of the model other than muscles and contact: coordinate forces, springs and
actuators, at one state.

- ``CoordinateLimitForce`` (OpenSim ``CoordinateLimitForce.cpp``): with limits, stiffnesses
  and damping converted to SI (OpenSim gives them per degree for rotational coordinates),
  ``K_up = Step(0, K_upper; q_up, q_up + dq)``, ``K_lo = Step(K_lower, 0; q_lo - dq, q_lo)``,
  ``tau = -K_up (q - q_up) + K_lo (q_lo - q) - damping (K_up/K_upper + K_lo/K_lower) qdot``, where
  ``Step`` is Simbody's quintic smooth step ``10 t^3 - 15 t^4 + 6 t^5``.
- ``SpringGeneralizedForce``: ``tau = -stiffness (q - rest_length) - viscosity qdot``.
- ``PointToPointSpring``: a linear spring between two body points, force
  ``stiffness (L - rest_length)`` along the line.
- Actuators (``CoordinateActuator``, ``PointActuator``, ``TorqueActuator``, from the model or an
  actuator file): force = control x optimal_force (:mod:`biomech.model.actuators` semantics).

Coordinate forces act on user coordinates (``tau_user`` (nq,)); body forces return ``tau_pin``
(npin,) through :class:`~biomech.forward.bodies.BodyFrames`.
"""
from __future__ import annotations

import numpy as np

from biomech.forward.bodies import cross


def _step(x, x0, x1):
    """Simbody Function::Step shape on [x0, x1]: 0 below, 1 above, and its derivative."""
    t = np.clip((x - x0) / (x1 - x0), 0.0, 1.0)
    f = t * t * t * (10.0 + t * (-15.0 + 6.0 * t))
    df = np.where((t > 0) & (t < 1), 30.0 * t * t * (1.0 - t) ** 2 / (x1 - x0), 0.0)
    return f, df


class CoordinateForces:
    """CoordinateLimitForces and SpringGeneralizedForces of a model (diagonal in the user
    coordinates): :meth:`evaluate` returns tau (nq,) and its partial derivatives in q and qdot."""

    def __init__(self, model, limit_specs=(), spring_specs=()):
        self.nq = model.nq
        self.names = tuple(s.name for s in limit_specs) + tuple(s.name for s in spring_specs)
        c = np.array([model.coord_index(s.coordinate) for s in limit_specs], dtype=int)
        rot = np.array([model.coord_motion[i] == "rotational" for i in c], dtype=bool)
        w = np.where(rot, np.pi / 180.0, 1.0)
        self.lim_coord = c
        self.q_up = w * np.array([s.upper_limit for s in limit_specs], dtype=float)
        self.q_lo = w * np.array([s.lower_limit for s in limit_specs], dtype=float)
        self.k_up = np.array([s.upper_stiffness for s in limit_specs], dtype=float) / w
        self.k_lo = np.array([s.lower_stiffness for s in limit_specs], dtype=float) / w
        self.damp = np.array([s.damping for s in limit_specs], dtype=float) / w
        self.trans = w * np.array([s.transition for s in limit_specs], dtype=float)
        self.spr_coord = np.array([model.coord_index(s.coordinate) for s in spring_specs], dtype=int)
        self.spr_k = np.array([s.stiffness for s in spring_specs], dtype=float)
        self.spr_rest = np.array([s.rest_length for s in spring_specs], dtype=float)
        self.spr_c = np.array([s.viscosity for s in spring_specs], dtype=float)
        self.empty = not self.names

    def evaluate(self, q: np.ndarray, v: np.ndarray):
        """Generalized forces tau (nq,) and diagonals d tau/d q, d tau/d qdot (nq,)."""
        tau = np.zeros(self.nq)
        dq = np.zeros(self.nq)
        dv = np.zeros(self.nq)
        if self.lim_coord.size:
            x, xd = q[self.lim_coord], v[self.lim_coord]
            su, dsu = _step(x, self.q_up, self.q_up + self.trans)
            sl, dsl = _step(x, self.q_lo - self.trans, self.q_lo)
            sl, dsl = 1.0 - sl, -dsl
            K_up, K_lo = self.k_up * su, self.k_lo * sl
            with np.errstate(invalid="ignore", divide="ignore"):
                ru = np.where(self.k_up != 0, su, 0.0)
                rl = np.where(self.k_lo != 0, sl, 0.0)
            f = -K_up * (x - self.q_up) + K_lo * (self.q_lo - x) - self.damp * (ru + rl) * xd
            dfx = (-self.k_up * dsu * (x - self.q_up) - K_up + self.k_lo * dsl * (self.q_lo - x) - K_lo
                   - self.damp * (np.where(self.k_up != 0, dsu, 0.0) + np.where(self.k_lo != 0, dsl, 0.0)) * xd)
            np.add.at(tau, self.lim_coord, f)
            np.add.at(dq, self.lim_coord, dfx)
            np.add.at(dv, self.lim_coord, -self.damp * (ru + rl))
        if self.spr_coord.size:
            x, xd = q[self.spr_coord], v[self.spr_coord]
            np.add.at(tau, self.spr_coord, -self.spr_k * (x - self.spr_rest) - self.spr_c * xd)
            np.add.at(dq, self.spr_coord, -self.spr_k)
            np.add.at(dv, self.spr_coord, -self.spr_c)
        return tau, dq, dv


class PointSprings:
    """PointToPointSprings: body-point pairs with linear springs along their line."""

    def __init__(self, model, specs=()):
        self.names = tuple(s.name for s in specs)
        self.slot1 = np.array([1 + model.body_index(s.body1) for s in specs], dtype=int)
        self.slot2 = np.array([1 + model.body_index(s.body2) for s in specs], dtype=int)
        self.p1 = np.array([s.point1 for s in specs], dtype=float).reshape(-1, 3)
        self.p2 = np.array([s.point2 for s in specs], dtype=float).reshape(-1, 3)
        self.k = np.array([s.stiffness for s in specs], dtype=float)
        self.rest = np.array([s.rest_length for s in specs], dtype=float)
        self.empty = not self.names

    def wrenches(self, X: np.ndarray):
        """(slots (2k,), wrenches (2k, 6)) of the springs at placements X."""
        g1 = np.einsum("kij,kj->ki", X[self.slot1, :3, :3], self.p1) + X[self.slot1, :3, 3]
        g2 = np.einsum("kij,kj->ki", X[self.slot2, :3, :3], self.p2) + X[self.slot2, :3, 3]
        d = g2 - g1
        L = np.linalg.norm(d, axis=1)
        u = d / np.where(L > 0, L, 1.0)[:, None]
        f = (self.k * (L - self.rest))[:, None] * u  # pulls point 1 toward point 2 when stretched
        W = np.concatenate([np.concatenate([f, cross(g1, f)], axis=1), np.concatenate([-f, cross(g2, -f)], axis=1)])
        return np.concatenate([self.slot1, self.slot2]), W


class ActuatorForces:
    """Non-muscle actuators: generalized forces per unit control.

    ``actuators``: sequence of :class:`biomech.model.actuators.Actuator` (coordinate index,
    body indices). :meth:`evaluate` gives tau_user (nq,) of the coordinate actuators and the
    body wrenches of point and torque actuators for controls c (na,)."""

    def __init__(self, model, actuators=()):
        self.actuators = tuple(actuators)
        self.names = tuple(a.name for a in self.actuators)
        self.n = len(self.actuators)
        self.nq = model.nq
        self.optimal_force = np.array([a.optimal_force for a in self.actuators], dtype=float)
        self.bounds = (np.array([a.min_control for a in self.actuators], dtype=float),
                       np.array([a.max_control for a in self.actuators], dtype=float))
        coord = [k for k, a in enumerate(self.actuators) if a.kind == "CoordinateActuator"]
        self.coord_act = np.array(coord, dtype=int)
        self.coord_of = np.array([self.actuators[k].coordinate for k in coord], dtype=int)
        self.spatial = [k for k, a in enumerate(self.actuators) if a.kind != "CoordinateActuator"]
        self.empty = self.n == 0
        self._compile_spatial()

    def coordinate_matrix(self) -> np.ndarray:
        """(nq, na) generalized force of each coordinate actuator at unit control."""
        B = np.zeros((self.nq, self.n))
        B[self.coord_of, self.coord_act] = self.optimal_force[self.coord_act]
        return B

    def evaluate(self, c: np.ndarray, X: np.ndarray):
        """tau_user (nq,), (slots (k,), wrenches (k, 6)) for controls c (na,)."""
        tau = np.zeros(self.nq)
        if self.coord_act.size:
            np.add.at(tau, self.coord_of, c[self.coord_act] * self.optimal_force[self.coord_act])
        if not self.spatial:
            return tau, (np.zeros(0, dtype=int), np.zeros((0, 6)))
        return tau, (self._slots, self._wrenches(c, X))

    def unit_wrench_rows(self):
        """(slots (k,), actuator (k,)): the body slot and the actuator of each row of
        :meth:`unit_wrenches` (a TorqueActuator with a second body has two rows)."""
        if not self.spatial:
            return np.zeros(0, dtype=int), np.zeros(0, dtype=int)
        return self._slots, self._row_act

    def frame_slots(self) -> list:
        """The body slots whose placements :meth:`unit_wrenches` reads."""
        return [] if not self.spatial else sorted(set(int(s) for s in self._row_frame))

    def moving_point(self):
        """``(slot, point (3,) in that body, rows (m,), moments (3 m, 3))`` when the unit wrenches
        (:meth:`unit_wrenches`) depend on the pose only through one body-fixed point (the
        residual forces at the pelvis): rows ``rows`` have the moments ``(moments @ p).reshape(m,
        3)`` for the point at ``p`` in ground, every other entry is :meth:`constant_unit_wrenches`';
        None otherwise."""
        if not self.spatial or not self._all_global or self._unit_frame is None:
            return None
        return self._unit_frame, self._unit_point.copy(), self._unit_moving.copy(), self._unit_skew_flat.copy()

    def constant_unit_wrenches(self) -> np.ndarray:
        """(k, 6) the unit wrenches' pose-independent entries (directions in ground), zeros where
        a body-fixed point's moment goes; see :meth:`moving_point`."""
        return self._unit_const.copy()

    def unit_wrenches(self, X: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """(k, 6) wrenches in ground about the origin of the spatial actuators' rows at unit
        control (times the optimal force): the columns of the control-affine form (the same
        as :meth:`evaluate`'s wrenches at controls 1). Directions given in ground (residual
        actuators are) make all but the moments of body-fixed points constant."""
        W = np.empty((self._row_act.size, 6)) if out is None else out
        if not self._all_global:
            W[:] = self._wrenches(np.ones(self.n), X)
            return W
        W[:] = self._unit_const
        k = self._unit_moving
        if not k.size:
            return W
        if self._unit_frame is not None:  # one point of one body (the residual forces): two products
            Xf = X[self._unit_frame]
            p = Xf[:3, :3] @ self._unit_point + Xf[:3, 3]
            W[k, 3:] = (self._unit_skew_flat @ p).reshape(-1, 3)
            return W
        Xb = X[self._row_frame[k]]
        p = np.einsum("kij,kj->ki", Xb[:, :3, :3], self._pt[k]) + Xb[:, :3, 3]
        W[k, 3:] = np.einsum("kij,kj->ki", self._unit_skew, p)  # (-[f]x) p = p x f
        return W

    def _compile_spatial(self):
        """Per spatial actuator: its body slot(s) and the constant parts of its wrench."""
        slots, rows = [], []
        for k in self.spatial:
            a = self.actuators[k]
            if a.kind == "PointActuator":
                slots.append(1 + a.body)
                rows.append((k, 1 + a.body, 1.0, "point"))
            else:
                for body, sign in ((a.body, 1.0), (a.body_b, -1.0)):
                    if body >= 0:
                        slots.append(1 + body)
                        rows.append((k, 1 + a.body, sign, "torque"))
        self._slots = np.array(slots, dtype=int)
        self._rows = rows
        acts = [self.actuators[k] for k, *_ in rows]
        self._row_act = np.array([k for k, *_ in rows], dtype=int)
        self._row_frame = np.array([fs for _, fs, _, _ in rows], dtype=int)
        self._sign = np.array([sg for _, _, sg, _ in rows], dtype=float)
        self._is_point = np.array([kind == "point" for *_, kind in rows], dtype=bool)
        self._dir = np.array([a.direction for a in acts], dtype=float).reshape(-1, 3)
        self._dir_global = np.array([a.direction_is_global for a in acts], dtype=bool)
        self._pt = np.array([a.point if a.point is not None else np.zeros(3) for a in acts], dtype=float).reshape(-1, 3)
        self._pt_global = np.array([a.point_is_global for a in acts], dtype=bool)
        self._row_force = self.optimal_force[self._row_act] if rows else np.zeros(0)
        self._point_gain = self._is_point.astype(float)  # a point actuator's force; torques have none
        self._torque_gain = np.where(self._is_point, 0.0, self._sign)
        self._all_global = bool(np.all(self._dir_global))
        # unit wrenches with directions in ground: constant but for body-fixed points' moments
        f_unit = (self._row_force * self._point_gain)[:, None] * self._dir
        pt_g = np.where(self._pt_global[:, None], self._pt, 0.0)
        self._unit_const = np.concatenate([f_unit, cross(pt_g, f_unit) + (self._row_force * self._torque_gain)[:, None]
                                           * self._dir], axis=1) if rows else np.zeros((0, 6))
        self._unit_moving = np.flatnonzero(self._is_point & ~self._pt_global)
        fm = f_unit[self._unit_moving]
        sk = np.zeros((fm.shape[0], 3, 3))
        sk[:, 0, 1], sk[:, 0, 2], sk[:, 1, 2] = fm[:, 2], -fm[:, 1], fm[:, 0]
        sk[:, 1, 0], sk[:, 2, 0], sk[:, 2, 1] = -fm[:, 2], fm[:, 1], -fm[:, 0]
        self._unit_skew = sk
        frames = set(self._row_frame[self._unit_moving].tolist())
        pts = self._pt[self._unit_moving]
        one = len(frames) == 1 and bool(np.all(pts == pts[:1]))
        self._unit_frame = frames.pop() if one else None
        self._unit_point = pts[0].copy() if one else None
        self._unit_skew_flat = sk.reshape(-1, 3)

    def _wrenches(self, c, X):
        """(k, 6) wrenches in ground about the origin of the spatial actuators' rows."""
        mag = c[self._row_act] * self._row_force
        Xb = X[self._row_frame]
        R = Xb[:, :3, :3]
        d = self._dir if self._all_global else np.where(self._dir_global[:, None], self._dir,
                                                        np.matmul(R, self._dir[..., None])[..., 0])
        p = np.where(self._pt_global[:, None], self._pt, np.matmul(R, self._pt[..., None])[..., 0] + Xb[:, :3, 3])
        f = (mag * self._point_gain)[:, None] * d
        W = np.empty((mag.size, 6))
        W[:, :3] = f
        W[:, 3:] = cross(p, f) + (mag * self._torque_gain)[:, None] * d
        return W
