"""The state-space model of a muscle-driven forward simulation: ``xdot = f(t, x)`` and its
Jacobian.

State layout: :mod:`biomech.forward.state` (``x = [z, w, s, a]``: free coordinates, their
speeds, tendon-force states, activations). At each state:

1. the coordinate map (:mod:`biomech.forward.coordinates`) gives q, v and Pinocchio's q_pin,
   v_pin; one ``computeJointJacobians`` + ``updateFramePlacements`` serves every body force;
2. muscle paths give MTU lengths l and moment arms R (nm, nz) in the free coordinates
   (``v_mt = -R w``); the muscle layer gives tendon forces F_T and ds/dt
   (:mod:`biomech.forward.muscles`); excitations u(t) give da/dt;
3. generalized forces ``tau_z = R^T F_T + H^T tau_pin(loads, contact, springs, point/torque
   actuators) + G^T tau_user(limit forces, coordinate springs, coordinate actuators)``;
4. ``M_z wdot = tau_z - b_z`` with ``M_z = H^T M_pin H`` (crba) and
   ``b_z = H^T rnea(q_pin, v_pin, h'' w^2)`` (gravity and velocity terms); where the map is the
   identity Pinocchio's ``aba`` solves it directly.

Two OpenSim semantics are kept: the generalized muscle force uses OpenSim's moment arms (a
MovingPathPoint pulls with its derivative at the *unclamped* coordinate, also beyond the
coordinate's range where the point itself is held), while the tendon states follow the true rate
of change of the MTU length, as OpenSim's fiber-length states do; and where a conditional path
point switches (the MTU length jumps) the integrators carry the fiber lengths across
(:meth:`ForwardModel.remap_tendon_states`), as OpenSim's continuous fiber-length states do.

The Jacobian (:meth:`ForwardModel.jacobian`) uses the structure: given the kinematics each
muscle's states depend only on themselves, so the muscle blocks ``d(ds/dt)/ds``, ``d(ds/dt)/da``,
``d(da/dt)/da`` are diagonal (one batched, central-difference evaluation of all muscles);
``d wdot/ds = M^-1 R^T diag(dF/ds)``; the muscles' dependence on z and w goes through l and
v_mt (``dl/dz = dv_mt/dw = -R``; the change of R itself with z is left out); the skeleton's
``d wdot/d(z, w)`` comes from Pinocchio's RNEA derivatives through the map, the limit forces
analytically, the loads and actuators fixed in ground by their geometric stiffness, the contact
forces by central differences.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from biomech.errors import DataError, SolverError
from biomech.model.actuators import ActuatorSet, actuator_from_spec
from biomech.spec.forces import ForceSpecs, checked_forces
from biomech.forward.bodies import BodyFrames, cross
from biomech.forward.constraints import constrained_free_accelerations
from biomech.forward.contact import ContactModel
from biomech.forward.controls import ControlMap
from biomech.forward.coordinates import FreeCoordinates
from biomech.forward.forces import ActuatorForces, CoordinateForces, PointSprings
from biomech.forward.loads import PrescribedLoads
from biomech.forward.muscle_paths import PathEvaluator
from biomech.forward.muscles import MuscleDynamics
from biomech.forward.state import StateLayout
from biomech.options import require_object


def _skew(p):
    """(k, 3, 3) matrices [p]x with [p]x a = p x a."""
    S = np.zeros(p.shape[:-1] + (3, 3))
    S[..., 0, 1], S[..., 0, 2], S[..., 1, 2] = -p[..., 2], p[..., 1], -p[..., 0]
    S[..., 1, 0], S[..., 2, 0], S[..., 2, 1] = p[..., 2], -p[..., 1], p[..., 0]
    return S


@dataclass
class Evaluation:
    """Everything one right-hand side computed (kept for the Jacobian and for outputs)."""

    t: float
    x: np.ndarray
    xdot: np.ndarray
    cs: object
    X: np.ndarray | None
    J: np.ndarray | None
    H: np.ndarray
    G: np.ndarray
    lengths: np.ndarray
    v_mt: np.ndarray
    R: np.ndarray  # (nm, nz)
    tendon_force: np.ndarray
    excitation: np.ndarray
    controls: np.ndarray
    tau_muscle: np.ndarray  # (nz,)
    tau_other: np.ndarray  # (nz,) everything but muscles, gravity and velocity terms
    bias: np.ndarray  # (nz,)
    M: np.ndarray | None
    contact_force: np.ndarray | None  # (n_pairs, 3) on the sphere bodies
    fixed_wrenches: tuple | None = None  # (slots, W) of the wrenches fixed in ground


def _actuator_list(model, actuators):
    """Model actuators (osim ForceSet) + an ActuatorSet / file, as inverse.actuators.Actuator."""
    if actuators is None:
        return ()
    require_object(actuators, "actuators", "bm.simulate")
    if isinstance(actuators, ActuatorSet):
        return actuators.actuators
    return tuple(actuators)


def _model_actuators(model, specs):
    return tuple(actuator_from_spec(model, s) for s in specs)


class ForwardModel:
    """The forward dynamics of ``model`` as an ODE.

    Parameters
    ----------
    model : biomech Model
    controls : Controls, path of a controls .sto, or None (all excitations and controls 0)
    q_fixed : (nq,) values at which locked coordinates are held (default: model defaults)
    locked : names of coordinates to hold fixed (default: the model's locked coordinates)
    tendon : 'native' | 'compliant' | 'rigid' | 'fully-activated' (see :mod:`biomech.forward.muscles`)
    external_loads : ExternalLoads .xml path or object (prescribed, e.g. measured GRFs)
    actuators : an OpenSim force-set .xml of reserves/residuals, or an ActuatorSet (added to
        the model's own actuators)
    model_forces : include the .osim's non-muscle force elements (limit forces, springs,
        contact, actuators); False gives a skeleton driven by muscles and loads only
    muscles : include the muscles (False: a passive skeleton)
    correction : a :class:`~biomech.forward.controllers.CorrectionController` (OpenSim's PD
        correction toward a desired trajectory), or None
    """

    def __init__(self, model, controls=None, *, q_fixed=None, locked=None, tendon="native",
                 activation_model: str = "native", external_loads=None, actuators=None,
                 model_forces: bool = True, muscles: bool = True, gravity: bool = True, correction=None):
        self.model = model
        q_fixed = model.default_q() if q_fixed is None else model.apply_couplers(np.asarray(q_fixed, float))
        self.coords = FreeCoordinates(model, q_fixed, locked)
        self.nz = self.coords.nz
        self.pm = model.pin
        if not gravity:
            self.pm = model.pin.copy()
            self.pm.gravity = pin.Motion.Zero()
        self.data = self.pm.createData()
        self.frames = BodyFrames(model)
        specs = checked_forces(model.spec) if model_forces else ForceSpecs()
        self.force_specs = specs
        self.coord_forces = CoordinateForces(model, specs.limit_forces, specs.springs)
        self.point_springs = PointSprings(model, specs.point_springs)
        self.contact = ContactModel(model, specs)
        acts = _model_actuators(model, specs.actuators) + _actuator_list(model, actuators)
        self.actuators = ActuatorForces(model, acts)
        # muscles
        self.has_muscles = bool(muscles and model.muscles is not None and model.nm > 0)
        if self.has_muscles:
            self.muscles = MuscleDynamics(model.muscles.params, tendon, activation_model)
            self.paths = PathEvaluator(model)
            muscle_names = model.muscles.names
        else:
            self.muscles = None
            self.paths = None
            muscle_names = ()
        nm = len(muscle_names)
        stateful = self.muscles.stateful if self.muscles is not None else np.zeros(0, dtype=int)
        forms = tuple(self.muscles.formulation[stateful]) if self.muscles is not None else ()
        self.layout = StateLayout(self.coords.names, tuple(muscle_names), stateful, forms)
        # loads and controls
        self.loads = None
        if external_loads is not None:
            self.loads = PrescribedLoads(model, require_object(external_loads, "external_loads", "bm.simulate"))
            self._load_slots = 1 + self.loads.body
        require_object(controls, "controls", "bm.simulate")
        self.control_map = ControlMap(controls, muscle_names, self.actuators.names)
        self.need_frames = bool(self.has_muscles or self.loads is not None or not self.contact.empty
                                or not self.point_springs.empty or self.actuators.spatial)
        #: body constraints (PointOnLine, Point, Weld, ConstantDistance): wdot from the KKT system
        self.constrained = bool(model.spec.constraints)
        self.use_aba = self.coords.is_identity and not self.constrained
        pm = self.pm
        anc = np.zeros((self.coords.npin, self.coords.npin))
        for j in range(1, pm.njoints):  # strict ancestors (in the kinematic tree) of each dof
            for i in pm.supports[j]:
                if 0 < i < j:
                    anc[pm.joints[i].idx_v, pm.joints[j].idx_v] = 1.0
        self._strict_ancestor = anc
        self.correction = correction
        self._free_user = np.zeros(model.nq, dtype=bool)
        self._free_user[self.coords.index] = True
        self.nm = nm
        self.n_rhs = 0
        self.n_jac = 0
        self.rhs_time = 0.0
        self.jac_time = 0.0
        self._last = None

    def set_controls(self, controls) -> None:
        """Replace the controls (a :class:`~biomech.forward.controls.Controls` or None) between two
        integrations (a tracking controller does, every interval); the cached evaluation is
        dropped so that no right-hand side uses the old controls."""
        self.control_map = ControlMap(controls, self.layout.muscle_names, self.actuators.names)
        self._last = None

    # ------------------------------------------------------------------ pieces
    def _kinematics(self, z, w):
        cs = self.coords.state(z, w)
        X = J = None
        if self.need_frames:
            pin.computeJointJacobians(self.pm, self.data, cs.q_pin)
            pin.updateFramePlacements(self.pm, self.data)
            X = self.frames.placements(self.data)
            J = self.data.J.copy()
        return cs, X, J

    def _other_forces(self, t, cs, X, J, H, G, controls, with_wrenches: bool = False):
        """Generalized forces (nz,) of everything but muscles, gravity and velocity terms; the
        contact forces on the sphere bodies; with ``with_wrenches`` also the body wrenches that
        are fixed in ground (external loads, actuators) as (slots, W) for the Jacobian."""
        tau_user = None
        contact_force = None
        slots, wrenches = [], []
        fixed = 0
        if not self.coord_forces.empty:
            tau_user = self.coord_forces.evaluate(cs.q, cs.v)[0]
        if self.correction is not None:
            tc = self.correction.generalized(t, cs.q, cs.v, self._free_user)
            tau_user = tc if tau_user is None else tau_user + tc
        if self.loads is not None:
            slots.append(self._load_slots)
            wrenches.append(self.loads.wrenches(t, X))
        if not self.actuators.empty:
            tu, (sl, W) = self.actuators.evaluate(controls, X)
            if self.actuators.coord_act.size:
                tau_user = tu if tau_user is None else tau_user + tu
            if sl.size:
                slots.append(sl)
                wrenches.append(W)
        fixed = len(slots)
        if not self.point_springs.empty:
            sl, W = self.point_springs.wrenches(X)
            slots.append(sl)
            wrenches.append(W)
        if not self.contact.empty:
            sl, W, contact_force = self.contact.evaluate(X, self.frames.twists(J, cs.v_pin))
            slots.append(sl)
            wrenches.append(W)
        tau = np.zeros(self.nz)
        if slots:
            sl = np.concatenate(slots) if len(slots) > 1 else slots[0]
            W = np.concatenate(wrenches) if len(wrenches) > 1 else wrenches[0]
            tau = H.T @ self.frames.generalized(sl, W, J)
        if tau_user is not None:
            tau = tau + G.T @ tau_user
        if with_wrenches:
            fixed_w = ((np.concatenate(slots[:fixed]), np.concatenate(wrenches[:fixed])) if fixed else None)
            return tau, contact_force, fixed_w
        return tau, contact_force

    def _bias(self, cs, H):
        b_pin = pin.rnea(self.pm, self.data, cs.q_pin, cs.v_pin, cs.a_bias_pin)
        return H.T @ b_pin

    def _mass(self, cs, H):
        Mp = pin.crba(self.pm, self.data, cs.q_pin)
        Mp = np.triu(Mp) + np.triu(Mp, 1).T
        if self.coords.is_identity:
            return Mp
        return H.T @ Mp @ H

    def _mtu_kinematics(self, cs, X, J, H, w):
        """MTU lengths (nm,), moment arms R (nm, nz) and lengthening speeds (nm,)."""
        lengths, R, R_kin = self.paths.evaluate(cs.q, X, J, H, self.coords.user_free, cs.g1, with_kinematic=True)
        # the tendon-force states follow the true rate of change of the MTU length (OpenSim's
        # fiber-length states do: l_T = l_MT(q) - l_M cos(alpha)); the rigid tendons take
        # OpenSim's lengthening speed, and the generalized force OpenSim's moment arms
        v_mt = -(R_kin @ w) if R_kin is R else np.where(self.muscles.rigid_mask, -(R @ w), -(R_kin @ w))
        return lengths, R, v_mt

    def mtu_lengths_and_speeds(self, x: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """MTU lengths [m] and lengthening speeds [m/s] (nm,) at state x (n,): the
        :meth:`evaluate` values (``lengths``, ``v_mt``) without the rest of the right-hand side."""
        L = self.layout
        cs, X, J = self._kinematics(x[L.z], x[L.w])
        lengths, _, v_mt = self._mtu_kinematics(cs, X, J, self.coords.H(cs), x[L.w])
        return lengths, v_mt

    # ------------------------------------------------------------------ the RHS
    def evaluate(self, t: float, x: np.ndarray) -> Evaluation:
        """One right-hand side with its intermediate quantities."""
        last = self._last
        if last is not None and last.t == t and np.array_equal(last.x, x):
            return last
        tic = _time.perf_counter()
        L = self.layout
        z, w, s, a = x[L.z], x[L.w], x[L.s], x[L.a]
        cs, X, J = self._kinematics(z, w)
        H = self.coords.H(cs)
        G = self.coords.G(cs)
        exc, ctrl = self.control_map(t)
        if self.has_muscles:
            lengths, R, v_mt = self._mtu_kinematics(cs, X, J, H, w)
            F, ds = self.muscles.evaluate(lengths, v_mt, a, s)
            tau_m = R.T @ F
            adot = self.muscles.activation_rate(a, exc)
        else:
            lengths = v_mt = F = np.zeros(0)
            R = np.zeros((0, self.nz))
            ds = adot = np.zeros(0)
            tau_m = np.zeros(self.nz)
        tau_o, contact_force, fixed_w = self._other_forces(t, cs, X, J, H, G, ctrl, with_wrenches=True)
        if self.use_aba:
            wdot = pin.aba(self.pm, self.data, cs.q_pin, cs.v_pin, tau_m + tau_o)
            bias = M = None
        else:
            bias = self._bias(cs, H)
            M = self._mass(cs, H)
            try:
                wdot = np.linalg.solve(M, tau_m + tau_o - bias)
            except np.linalg.LinAlgError:
                raise SolverError("forward dynamics: the mass matrix of the free coordinates is singular "
                                  "(a coordinate that moves no mass?)", time=t) from None
            if self.constrained:
                wdot = constrained_free_accelerations(self.model, cs.q, cs.v, G, self.coords.accelerations(
                    cs, np.zeros(self.nz)), M, tau_m + tau_o - bias)
        xdot = np.concatenate([w, wdot, ds, adot])
        if not np.all(np.isfinite(xdot)):
            raise SolverError("forward dynamics: non-finite state derivative", time=t)
        ev = Evaluation(t, x.copy(), xdot, cs, X, J, H, G, lengths, v_mt, R, F, exc, ctrl, tau_m, tau_o,
                        bias, M, contact_force, fixed_w)
        self._last = ev
        self.n_rhs += 1
        self.rhs_time += _time.perf_counter() - tic
        return ev

    def __call__(self, t: float, x: np.ndarray) -> np.ndarray:
        """xdot (n,) at time t and state x (n,) (scipy's ``fun``)."""
        return self.evaluate(t, x).xdot

    # ------------------------------------------------------------------ Jacobian
    def _contact_tau(self, z, w):
        """Generalized force (nz,) of the contact forces at (z, w)."""
        cs, X, J = self._kinematics(z, w)
        slots, W, _ = self.contact.evaluate(X, self.frames.twists(J, cs.v_pin))
        return self.coords.H(cs).T @ self.frames.generalized(slots, W, J)

    def _contact_stiffness(self, ev):
        """d tau_pin / d(q_pin, v_pin) (npin, npin) each of contact with the ground:
        ``sum_k Jp_k^T (dF_k/dc) Jp_k`` and ``sum_k Jp_k^T (dF_k/dv) Jp_k`` with Jp_k the Jacobian
        of the contact point on its sphere body (the change of the Jacobians themselves, a
        geometric stiffness of the order of F, is left out; the contact law's is of the order of
        its stiffness)."""
        point, dF_dc, dF_dv = self.contact.derivatives(ev.X, self.frames.twists(ev.J, ev.cs.v_pin))
        Js = ev.J[None] * self.frames.support[self.contact.sphere_slot][:, None, :]  # (k, 6, npin)
        Jp = Js[:, :3] - np.einsum("kij,kjn->kin", _skew(point), Js[:, 3:])  # v_p = v_o + w x p
        K = np.einsum("kin,kij,kjm->nm", Jp, dF_dc, Jp)
        C = np.einsum("kin,kij,kjm->nm", Jp, dF_dv, Jp)
        return K, C

    def _fixed_wrench_stiffness(self, J, slots, W) -> np.ndarray:
        """d tau_pin / d q_pin (npin, npin) of wrenches W (k, 6) fixed in ground (about the ground
        origin) on body slots: tau_j = S_j . W, and a world joint axis S_j moves with every joint
        i above it, dS_j/dq_i = S_i x S_j (spatial cross product), so
        K[j, i] = W . (S_i x S_j) for i a strict ancestor of j in the body's chain."""
        v, om = J[:3].T, J[3:].T  # (npin, 3) each
        K = np.zeros((J.shape[1], J.shape[1]))
        for b in np.unique(slots):
            Wb = W[slots == b].sum(axis=0)
            F, T = Wb[:3], Wb[3:]
            C = cross(F, om) @ v.T + cross(F, v) @ om.T + cross(T, om) @ om.T  # C[i, j] = W.(S_i x S_j)
            sup = self.frames.support[b]
            K += (C * self._strict_ancestor * sup[:, None] * sup[None, :]).T
        return K

    def jacobian(self, t: float, x: np.ndarray) -> np.ndarray:
        """d xdot / d x (n, n), dense (scipy's ``jac``); see the module docstring.

        The skeleton block is ``M^-1 d(tau - M a - b)/d(z, w)`` at the current acceleration, from
        Pinocchio's RNEA derivatives mapped through H (the curvature of the coordinate map is
        left out), plus the limit forces (analytic), the contact forces (central differences)
        and the muscles through l and v_mt; external loads, springs and point actuators, whose
        dependence on the state is weak, are left out. scipy's implicit methods only need the
        Jacobian for their Newton iterations, so these approximations cost iterations, not
        accuracy."""
        tic = _time.perf_counter()
        ev = self.evaluate(t, x)
        L = self.layout
        nz, ns, nm = L.nz, L.ns, L.nm
        n = L.n
        Jx = np.zeros((n, n))
        z, w, s, a = x[L.z], x[L.w], x[L.s], x[L.a]
        Jx[L.z, L.w] = np.eye(nz)
        cs, H, G = ev.cs, ev.H, ev.G
        wdot = ev.xdot[L.w]
        dtau_dq, dtau_dv, _ = pin.computeRNEADerivatives(self.pm, self.data, cs.q_pin, cs.v_pin,
                                                         H @ wdot + cs.a_bias_pin)
        Kz = -(H.T @ dtau_dq @ H)  # products: new arrays, the data buffers may be reused below
        Cw = -(H.T @ dtau_dv @ H)
        if not self.coord_forces.empty:
            _, dq, dv = self.coord_forces.evaluate(cs.q, cs.v)
            Kz += G.T @ (dq[:, None] * G)
            Cw += G.T @ (dv[:, None] * G)
        if self.correction is not None:
            Kz -= self.correction.kp * (G.T @ (self._free_user[:, None] * G))
            Cw -= self.correction.kv * (G.T @ (self._free_user[:, None] * G))
        if ev.fixed_wrenches is not None:
            Kz += H.T @ self._fixed_wrench_stiffness(ev.J, *ev.fixed_wrenches) @ H
        if not self.contact.empty and self.contact.all_on_ground:
            Kc, Cc = self._contact_stiffness(ev)
            Kz += H.T @ Kc @ H
            Cw += H.T @ Cc @ H
        elif not self.contact.empty:
            hz = 1e-7 * np.maximum(1.0, np.abs(z))
            hw = 1e-6 * np.maximum(1.0, np.abs(w))
            for i in range(nz):
                e = np.zeros(nz)
                e[i] = hz[i]
                Kz[:, i] += (self._contact_tau(z + e, w) - self._contact_tau(z - e, w)) / (2 * hz[i])
                e[i] = hw[i]
                Cw[:, i] += (self._contact_tau(z, w + e) - self._contact_tau(z, w - e)) / (2 * hw[i])
        Minv = self._minv(ev)
        if self.has_muscles:
            R = ev.R
            l, v = ev.lengths, ev.v_mt
            # one batched evaluation of all muscles: base, +-l, +-v, +-s, +-a
            hl = 1e-7 * np.maximum(1e-2, np.abs(l))
            hv = 1e-6 * np.maximum(1e-2, np.abs(v))
            ha = np.full(nm, 1e-7)
            hs = 1e-7 * np.maximum(1e-2, np.abs(s))
            Lb = np.tile(l, (9, 1))
            Vb = np.tile(v, (9, 1))
            Ab = np.tile(a, (9, 1))
            Sb = np.tile(s, (9, 1))
            Lb[1] += hl
            Lb[2] -= hl
            Vb[3] += hv
            Vb[4] -= hv
            Sb[5] += hs
            Sb[6] -= hs
            Ab[7] += ha
            Ab[8] -= ha
            Fb, Db = self.muscles.evaluate(Lb, Vb, Ab, Sb)
            dF_dl = (Fb[1] - Fb[2]) / (2 * hl)
            dF_dv = (Fb[3] - Fb[4]) / (2 * hv)
            dF_da = (Fb[7] - Fb[8]) / (2 * ha)
            Kz -= R.T @ (dF_dl[:, None] * R)
            Cw -= R.T @ (dF_dv[:, None] * R)
            Jx[L.w, L.a] = Minv @ (R.T * dF_da)
            if ns:
                st = self.muscles.stateful
                dF_ds = (Fb[5][st] - Fb[6][st]) / (2 * hs)
                Jx[L.w, L.s] = Minv @ (R[st].T * dF_ds)
                dD_dl = (Db[1] - Db[2]) / (2 * hl[st])
                dD_dv = (Db[3] - Db[4]) / (2 * hv[st])
                dD_ds = (Db[5] - Db[6]) / (2 * hs)
                dD_da = (Db[7] - Db[8]) / (2 * ha[st])
                Jx[L.s, L.z] = dD_dl[:, None] * -R[st]
                Jx[L.s, L.w] = dD_dv[:, None] * -R[st]
                rows = np.arange(L.s.start, L.s.stop)
                Jx[rows, rows] = dD_ds
                Jx[rows, L.a.start + st] = dD_da
            ra = self.muscles.activation_rate(np.stack([a + ha, a - ha]), np.broadcast_to(ev.excitation, (2, nm)))
            rows = np.arange(L.a.start, L.a.stop)
            Jx[rows, rows] = (ra[0] - ra[1]) / (2 * ha)
        Jx[L.w, L.z] = Minv @ Kz
        Jx[L.w, L.w] = Minv @ Cw
        self.n_jac += 1
        self.jac_time += _time.perf_counter() - tic
        return Jx

    def _minv(self, ev):
        if ev.M is not None:
            return np.linalg.inv(ev.M)
        Mi = pin.computeMinverse(self.pm, self.data, ev.cs.q_pin)
        return np.triu(Mi) + np.triu(Mi, 1).T

    # ------------------------------------------------------------------ initial states
    def initial_state(self, q=None, v=None, activation=None, tendon_state=None, fiber_length=None) -> np.ndarray:
        """State x0 (n,) from user coordinates q and speeds v (nq,) (default: the model's
        defaults and default speeds), activations (nm,) (default: each muscle's
        ``default_activation``), and tendon states (ns,) or fiber lengths (nm,) [m]; muscles
        without either (NaN entries) start at static equilibrium (zero fiber velocity) at
        their initial activation, as OpenSim's ``equilibrateMuscles``."""
        model = self.model
        q = model.default_q() if q is None else model.apply_couplers(np.asarray(q, dtype=float))
        v = model.coord_default_speed.copy() if v is None else np.asarray(v, dtype=float)
        locked = self.coords.user_free < 0
        fixed = self.coords.q_fixed
        moved = locked & ~np.isclose(q, fixed, atol=1e-12)
        if np.any(moved):
            import warnings
            names = [model.coord_names[i] for i in np.flatnonzero(moved)]
            warnings.warn(f"initial values of locked coordinate(s) {', '.join(names)} differ from the values the "
                          "model holds them at; using the held values", stacklevel=2)
        L = self.layout
        x = np.zeros(L.n)
        x[L.z] = self.coords.free_of(q)
        x[L.w] = self.coords.free_of(v)
        if not self.has_muscles:
            return x
        p = model.muscles.params
        a = np.nan_to_num(np.asarray(p.default_activation, float), nan=0.05) if activation is None else \
            np.asarray(activation, dtype=float).copy()
        if a.shape != (L.nm,):
            raise DataError(f"initial activations: expected {L.nm} values, got shape {a.shape}")
        a = np.where(np.isfinite(a), a, np.nan_to_num(np.asarray(p.default_activation, float), nan=0.05))
        x[L.a] = a
        if L.ns == 0:
            return x
        cs = self.coords.state(x[L.z], np.zeros(self.nz))
        pin.computeJointJacobians(self.pm, self.data, cs.q_pin)
        pin.updateFramePlacements(self.pm, self.data)
        X = self.frames.placements(self.data)
        H = self.coords.H(cs)
        l_mt, _ = self.paths.evaluate(cs.q, X, self.data.J, H, self.coords.user_free, cs.g1)
        s = np.full(L.ns, np.nan)
        if tendon_state is not None:
            s = np.asarray(tendon_state, dtype=float).copy()
            if s.shape != (L.ns,):
                raise DataError(f"initial tendon states: expected {L.ns} values, got shape {s.shape}")
        if fiber_length is not None:
            from_fiber = self.muscles.states_from_fiber_length(l_mt, np.asarray(fiber_length, dtype=float))
            use = ~np.isfinite(s) & np.isfinite(from_fiber)
            s[use] = from_fiber[use]
        missing = ~np.isfinite(s)
        if np.any(missing):
            eq = self.muscles.equilibrium_states(l_mt, a)
            s[missing] = eq[missing]
        x[L.s] = s
        return x

    # ------------------------------------------------------------------ path switches
    def path_switch_events(self):
        """Event functions (t, x) -> q_c - value, one per value at which a conditional path
        point enters or leaves a path (:meth:`PathEvaluator.switch_bounds`), restricted to
        coordinates that move. There the MTU length jumps; OpenSim's fiber-length state is
        continuous across the jump and the tendon force jumps with it, so the integrator stops
        there and :meth:`remap_tendon_states` carries the fiber lengths across."""
        if not self.has_muscles or self.muscles.ns == 0:
            return []
        bounds = self.paths.switch_bounds()
        moving = self.coords.user_free >= 0
        bounds = bounds[moving[bounds[:, 0].astype(int)]] if bounds.size else bounds
        cache = {"key": None, "q": None}
        L = self.layout

        def q_of(x):
            key = x.tobytes()
            if cache["key"] != key:
                cache["key"], cache["q"] = key, self.coords.full_q(x[L.z])
            return cache["q"]

        events = []
        for c, value in bounds:
            c = int(c)

            def event(t, x, c=c, value=value):
                return q_of(x)[c] - value
            event.terminal = True
            event.direction = 0
            event.path_switch = True
            events.append(event)
        return events

    def remap_tendon_states(self, t: float, x: np.ndarray, step: float = 1e-6, before=None) -> np.ndarray:
        """State after a conditional path point switched at (t, x): the compliant muscles whose
        MTU length jumps keep their fiber lengths (OpenSim's states) and get the tendon states
        that go with them at the new length. The two sides are evaluated ``step`` rad (or m)
        before and after x along the coordinates' velocity, or ``before`` gives the pattern of
        active path points (:meth:`PathEvaluator.active`) the state came from and x is after."""
        L = self.layout
        z, w = x[L.z], x[L.w]
        if before is None:
            speed = np.linalg.norm(w)
            if speed == 0:
                return x
            dz = step * w / speed
            qb, qa = self.coords.full_q(z - dz), self.coords.full_q(z + dz)
            before, after = self.paths.active(qb), self.paths.active(qa)
        else:
            after = self.paths.active(self.coords.full_q(z))
        if np.array_equal(before, after):
            return x
        cs = self.coords.state(z, w)
        pin.computeJointJacobians(self.pm, self.data, cs.q_pin)
        pin.updateFramePlacements(self.pm, self.data)
        X = self.frames.placements(self.data)
        H = self.coords.H(cs)
        l_b = self.paths.evaluate(cs.q, X, self.data.J, H, active=before)[0]
        l_a = self.paths.evaluate(cs.q, X, self.data.J, H, active=after)[0]
        jumped = np.abs(l_a - l_b) > 1e-12
        st = self.muscles.stateful
        s = x[L.s].copy()
        det = self.muscles.details(l_b[None], np.zeros((1, L.nm)), x[L.a][None], s[None])
        new = self.muscles.states_from_fiber_length(l_a, det["fiber_length"][0])
        take = jumped[st] & np.isfinite(new)
        s[take] = new[take]
        out = x.copy()
        out[L.s] = s
        return out
