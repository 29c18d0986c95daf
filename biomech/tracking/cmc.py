"""Tracking a measured motion with muscles and actuators: OpenSim's computed muscle control (CMC).

Every control interval [t_i, t_f] (0.01 s by default), from the *simulated* state at t_i:

1. desired accelerations of the tracked coordinates,
   ``a* = ka udot_exp(t_f) + kv (u_exp(t_i) - u) + kp (q_exp(t_i) - q)`` (OpenSim's CMC_Joint:
   errors at t_i, the desired acceleration at t_f; gains from a tasks file or kp 100, kv 20);
2. the state predicted for t_f: the desired trajectory plus the errors at t_i (OpenSim's
   ``CMCActuatorSubsystem``); the forces each actuator can reach there: for a muscle, its
   activation and tendon states integrated over the interval alone (:class:`MusclePredictor`:
   the MTU along a cubic between its lengths and speeds at t_i and at the predicted state,
   activations in closed form, tendon states by a second-order L-stable implicit scheme) at
   constant minimum and maximum excitation (OpenSim's actuator-force predictor); for a torque
   or point actuator its control bounds times its optimal force;
3. one QP over the forces F at t_f (OpenSim's fast target): ``min sum (F_i / F_opt,i)^2``
   (F_opt: the muscle's active fiber force along a rigid tendon at full activation, or the
   actuator's optimal force) subject to ``S M^-1 (R^T F_m + T F_a + tau_ext - b) = a*`` (S picks
   the tracked coordinates) and the reachable bounds. With ``target='slow'`` (what RRA uses),
   the accelerations are a weighted cost instead, ``+ sum_j w_j (a_j - a*_j)^2``;
4. per muscle, the constant excitation that reaches its F at t_f within 4e-3 N (OpenSim's root
   solve; regula falsi on the predictor, vectorized over the muscles);
5. the muscle-driven forward dynamics (:class:`~biomech.forward.dynamics.ForwardModel`) integrate
   joints, tendon states and activations over the interval with those excitations held (and the
   actuators stepped or ramped, as their control constraints say) and the measured external
   loads applied.

The run starts as OpenSim's (``CMC::computeInitialStates``): the muscles' states come from a
0.03 s window of control from t0, and tracking starts at t0 + 0.03 s (:meth:`Tracker.initial_state`).

An interval whose QP has no solution meeting a* exactly is solved in the least-squares sense
and flagged in ``status`` with its acceleration ``violation`` (rad/s^2); nothing is relaxed
silently. The integration grid is ``t_start + k step`` (k integer), the same grid
``biomech forward`` steps on when it restarts from the written states and controls (held
excitations are written as a step: two rows at each interval start), so the written run replays.
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin
import qpsolvers

from biomech.errors import DataError
from biomech.forward.controls import Controls
from biomech.forward.dynamics import ForwardModel
from biomech.forward.integrate import integrate_to
from biomech.forward.results import SimulationResult
from biomech.model.actuators import ActuatorSet, actuator_generalized_forces, model_actuators, reserve_actuators
from biomech.inverse.so_frames import build_frame_qp, coordinate_reduction, solve_frame_qp
from biomech.io.cmc_setup import TrackingTask
from biomech.tracking import torque_loop
from biomech.tracking.kinematics import DesiredKinematics, desired_kinematics
from biomech.muscle.rigid_tendon_forces import rigid_tendon_active_force_at_full_activation
from biomech.tracking.predictor import MusclePredictor, predict_on_grid, solve_excitations

#: CMC's lowest muscle excitation (``CMC::extendAddToSystem`` raises smaller minimum controls to it).
CMC_MIN_EXCITATION = 0.02
#: OpenSim's default task gains (the CMC task files' defaults).
DEFAULT_KP, DEFAULT_KV = 100.0, 20.0
#: The window of OpenSim's initial muscle states (``CMC::computeInitialStates``), s.
INITIAL_WINDOW = 0.03


def default_tasks(model) -> tuple:
    """Every coordinate that is neither locked nor coupler-dependent, kp 100, kv 20 (OpenSim's
    defaults in the CMC task files)."""
    dependents = {c.dependent for c in model.couplers}
    return tuple(TrackingTask(n) for n, lk in zip(model.coord_names, model.coord_locked)
                 if not lk and n not in dependents)


@dataclass
class TrackingResult:
    """A tracking run. ``simulation`` (:class:`SimulationResult`) holds the states at the interval
    ends (``time`` (k+1,)); per interval (k,): ``interval_start``, ``status`` ('optimal' |
    'least-squares'), ``violation`` (rad/s^2, largest |a - a*| the QP leaves), ``excitation``
    (k, nm) and ``actuator_controls`` (k, na) held over it, ``desired_force`` (k, nm + na) at its
    end, ``position_error`` (k, n_tasks) q_exp - q at its start (rad, m)."""

    simulation: SimulationResult
    task_names: list
    interval_start: np.ndarray
    status: np.ndarray
    violation: np.ndarray
    excitation: np.ndarray
    actuator_controls: np.ndarray
    desired_force: np.ndarray
    position_error: np.ndarray
    wall_time: float
    tendon: str
    extras: dict = field(default_factory=dict)

    @property
    def flagged(self) -> np.ndarray:
        return self.status != "optimal"

    @property
    def time(self) -> np.ndarray:
        return self.simulation.time

    def write(self, out_dir, name: str) -> dict:
        """OpenSim's CMC outputs: ``<name>_states.sto``, ``_controls.sto`` (held excitations, a step
        at each interval start), ``_Actuation_force.sto``, ``_Kinematics_q.sto`` (degrees),
        ``_Kinematics_u.sto``, ``_pErr.sto`` (rad, m) and ``_status.sto`` (flag, violation)."""
        from pathlib import Path

        from biomech.io.storage import write_storage  # io writes the files; the result is format-neutral
        out = Path(out_dir)
        held = self.extras.get("controls")
        paths = self.simulation.write_files(out, name, skip=("controls",) if held is not None else ())
        if held is not None:  # the controls as the plant saw them (steps and ramps), not samples
            paths["controls"] = write_storage(out / f"{name}_controls.sto", held.time, list(held.names), held.values,
                                              name="controls", in_degrees=False)
        write_storage(out / f"{name}_pErr.sto", self.interval_start, list(self.task_names), self.position_error,
                      name="pErr")
        paths["pErr"] = out / f"{name}_pErr.sto"
        code = (self.status != "optimal").astype(float)
        paths["status"] = write_storage(out / f"{name}_status.sto", self.interval_start,
                                        ["flagged", "acceleration_violation"],
                                        np.column_stack([code, self.violation]), name="tracking status",
                                        header={"status_codes": "0 optimal, 1 least-squares (infeasible interval)"})
        return paths


def held_controls(names, starts: np.ndarray, t_end: float, values: np.ndarray, ramp=None) -> Controls:
    """The controls of a tracking run as a table linear in time: a control with ``ramp`` False
    (muscles; OpenSim's ``use_steps``) is held over each interval [starts[k], starts[k+1]) (two
    rows at every interval start: the previous value, then the new one); one with ``ramp`` True
    goes linearly from the previous interval's value at starts[k] to values[k] at the interval's
    end (OpenSim's ControlLinear without steps; the first interval starts at values[0])."""
    values = np.asarray(values, float)
    ramp = np.zeros(values.shape[1], bool) if ramp is None else np.asarray(ramp, bool)
    ends = np.append(starts[1:], t_end)
    t, v = [], []
    for k in range(starts.size):
        prev = values[k - 1] if k else values[0]
        t.append(starts[k])
        v.append(np.where(ramp, prev, values[k]))
        t.append(ends[k])
        v.append(values[k])
    # the two rows at each interior start: the end of the previous interval, then this start
    return Controls(tuple(names), np.asarray(t, float), np.asarray(v, float), source="tracking")


def _actuator_set(model, actuators, reserves) -> ActuatorSet:
    acts = ActuatorSet(())
    if actuators is not None:
        if not isinstance(actuators, ActuatorSet):
            raise DataError("actuators must be an ActuatorSet (biomech.tools.tracking reads force-set files)")
        acts = actuators
    if reserves is not None:
        acts = acts + reserve_actuators(model, reserves)
    return acts


def _apply_constraints(names, lo, hi, constraints):
    """Control bounds (lo, hi) with a {name: (min, max)} mapping (control constraints) applied."""
    if not constraints:
        return lo, hi
    lo, hi = lo.copy(), hi.copy()
    for i, n in enumerate(names):
        if n in constraints:
            cmin, cmax = constraints[n]
            lo[i] = cmin if cmin is not None else lo[i]
            hi[i] = cmax if cmax is not None else hi[i]
    return lo, hi


class Tracker:
    """The CMC loop over one model, desired kinematics and force set (see the module docstring).

    ``tendon``: the ForwardModel's tendon formulation ('native' = the muscles' own, compliant
    for Thelen and Millard; 'fully-activated'; 'rigid'); ``muscles`` False drives the model by
    its actuators only (RRA). ``bounds``: {actuator or muscle name: (min, max)} control bounds
    (control constraints) over the actuators' own. ``prediction``: the state the QP is set up
    at, 'desired' (OpenSim's) or 'current' (see :meth:`control`); ``predictor_substeps``: the
    predictor's SDIRK steps per interval; ``method``/``rtol``/``first_step``/``step``: the plant's
    integrator. After each :meth:`control`: ``last_path`` (the MTU path the predictor used),
    ``last_root_error`` (N, the root solve's largest remaining force error) and ``last_qp``
    (A, b, lb, ub of the interval's QP in scaled forces)."""

    def __init__(self, model, kinematics: DesiredKinematics, external_loads=None, *, tasks=None,
                 actuators: ActuatorSet | None = None, tendon: str = "native", muscles: bool = True,
                 interval: float = 0.01, step: float | None = None, target: str = "fast", bounds=None,
                 predictor_substeps: int = 3, method: str = "BDF", rtol: float = 3e-4, first_step: float | None = 2e-4,
                 prediction: str = "desired", steps=None, fast_loop: bool = True):
        if target not in ("fast", "slow"):
            raise DataError(f"target must be 'fast' or 'slow', got {target!r}")
        if not interval > 0:
            raise DataError(f"the control interval must be positive, got {interval}")
        self.model, self.kin, self.target = model, kinematics, target
        self.method, self.rtol = method, float(rtol)
        #: the adaptive plant's first step in every interval (s; None: scipy's estimate)
        self.first_step = first_step
        if prediction not in ("current", "desired"):
            raise DataError(f"prediction must be 'current' or 'desired', got {prediction!r}")
        self.prediction = prediction
        self.interval = float(interval)
        self.substeps = max(int(round(self.interval / step)), 1) if step else max(int(round(self.interval / 0.002)), 1)
        self.step = self.interval / self.substeps
        acts = actuators if actuators is not None else ActuatorSet(())
        self.fm = ForwardModel(model, None, tendon=tendon, external_loads=external_loads, actuators=acts,
                               muscles=muscles)
        self.acts = model_actuators(model) + acts
        if tuple(self.acts.names) != tuple(self.fm.actuators.names):
            raise DataError("tracking: the actuator set does not match the forward model's "
                            f"({self.acts.names} vs {self.fm.actuators.names})")
        fm = self.fm
        self.nm, self.na = fm.nm, self.acts.n
        self.names = list(fm.layout.muscle_names) + list(self.acts.names)
        self.free = fm.coords.index
        tasks = tuple(tasks) if tasks is not None else default_tasks(model)
        slot = {int(c): k for k, c in enumerate(self.free)}
        kept = [t for t in tasks if model.coord_index(t.coordinate) in slot]
        if not kept:
            raise DataError("tracking: no task tracks a free coordinate of the model")
        self.tasks = kept
        self.task_user = np.array([model.coord_index(t.coordinate) for t in kept], dtype=int)
        self.S = np.array([slot[int(c)] for c in self.task_user], dtype=int)
        self.kp = np.array([t.kp for t in kept])
        self.kv = np.array([t.kv for t in kept])
        self.ka = np.array([t.ka for t in kept])
        self.w = np.array([t.weight for t in kept])
        lo, hi = self.acts.bounds
        if self.nm:
            p = model.muscles.params
            mlo = np.maximum(np.asarray(p.min_control, float), CMC_MIN_EXCITATION)
            mhi = np.asarray(p.max_control, float)
            lo, hi = np.concatenate([mlo, lo]), np.concatenate([mhi, hi])
        self.lo, self.hi = _apply_constraints(self.names, lo, hi, bounds)
        self.pred = MusclePredictor(fm.muscles, predictor_substeps) if self.nm else None
        # muscles hold their excitation over an interval (CMC requires it); an actuator ramps to
        # its new control unless ``steps`` (control constraints' use_steps) says it steps
        self.last_path, self.last_root_error, self.last_qp = None, 0.0, None
        self._act_data = model.data()  # Pinocchio work buffer of the actuators' generalized forces
        steps = steps or {}
        self.ramp = np.array([False] * self.nm + [not steps.get(n, False) for n in self.acts.names], bool)
        #: a torque-driven model (RRA) runs the precomputed loop of :mod:`biomech.tracking.torque_loop`
        self.fast_loop = bool(fast_loop)

    # ---------------------------------------------------------------- one interval
    def _frame(self, ti, x):
        """Everything the QP needs at the state x at t_i (loads only, no actuator controls)."""
        fm, model = self.fm, self.model
        fm.set_controls(Controls.constant(self.names, np.zeros(len(self.names))) if self.names else None)
        ev = fm.evaluate(ti, x)
        M = ev.M
        if M is None:
            Mp = pin.crba(fm.pm, fm.data, ev.cs.q_pin)
            M = np.triu(Mp) + np.triu(Mp, 1).T
        wdot = ev.xdot[fm.layout.w]
        q = ev.cs.q
        if self.na:
            T = actuator_generalized_forces(model, self.acts, q[None], data=self._act_data)[0]
            Tz = (coordinate_reduction(model, q[None], self.free)[0].T @ T) if model.couplers else T[self.free]
        else:
            Tz = np.zeros((fm.nz, 0))
        return ev, M, wdot, Tz

    def control(self, ti: float, x: np.ndarray, window: float | None = None):
        """Excitations and controls (nm + na,) for [t_i, t_i + window] (default: the control
        interval) from the state x, with the QP status, its acceleration violation, the desired
        forces and the position errors."""
        fm, L = self.fm, self.fm.layout
        h = self.interval if window is None else float(window)
        tf = ti + h
        # errors at t_i from the simulated state; the QP at the state predicted for t_f: the
        # desired trajectory plus the errors at t_i (OpenSim's CMCActuatorSubsystem; default), or
        # the current state moving with the desired accelerations (prediction='current')
        cs = fm.coords.state(x[L.z], x[L.w])
        q, u = cs.q, cs.v
        q_err, u_err = self.kin.q(ti) - q, self.kin.u(ti) - u
        a_all = self.kin.udot(tf) + DEFAULT_KV * u_err + DEFAULT_KP * q_err
        p_err, v_err = q_err[self.task_user], u_err[self.task_user]
        a_des = self.ka * self.kin.udot(tf)[self.task_user] + self.kv * v_err + self.kp * p_err
        a_all[self.task_user] = a_des
        x_f = x.copy()
        if self.prediction == "desired":  # OpenSim: the desired trajectory plus the current errors
            x_f[L.z] = fm.coords.free_of(self.model.apply_couplers(self.kin.q(tf) - q_err))
            x_f[L.w] = fm.coords.free_of(self.kin.u(tf) - u_err)
        else:  # the current state moving with the desired accelerations
            x_f[L.z] = fm.coords.free_of(self.model.apply_couplers(q + h * u + 0.5 * h * h * a_all))
            x_f[L.w] = fm.coords.free_of(u + h * a_all)
        ev, M, wdot, Tz = self._frame(tf, x_f)
        Minv = np.linalg.inv(M)
        g = wdot - Minv @ (ev.tau_muscle)  # accelerations without muscles and actuators
        cols, lo, hi = [], [], []
        if self.nm:
            p = self.model.muscles.params
            path = fm.mtu_lengths_and_speeds(x) + (ev.lengths, ev.v_mt)
            self.last_path = path
            fopt = np.maximum(rigid_tendon_active_force_at_full_activation(p, ev.lengths, ev.v_mt), 1e-6)
            a0, s0 = x[L.a], x[L.s]
            U, F = predict_on_grid(self.pred, path, a0, s0, self.lo[:self.nm], self.hi[:self.nm], h)
            fmin, fmax = F.min(axis=0), F.max(axis=0)
            cols.append(ev.R.T * fopt[None, :])
            lo.append(fmin / fopt)
            hi.append(fmax / fopt)
        if self.na:
            cols.append(Tz)
            lo.append(self.lo[self.nm:])
            hi.append(self.hi[self.nm:])
        A_full = Minv @ np.hstack(cols)
        A, b = A_full[self.S], a_des - g[self.S]
        lb, ub = np.concatenate(lo), np.concatenate(hi)
        y, status = self._solve(A, b, lb, ub)
        self.last_qp = (A, b, lb, ub)
        viol = float(np.abs(A @ y - b).max()) if b.size else 0.0
        out = np.zeros(len(self.names))
        forces = np.zeros(len(self.names))
        if self.nm:
            target = y[:self.nm] * fopt
            forces[:self.nm] = target
            out[:self.nm], self.last_root_error = solve_excitations(self.pred, path, a0, s0, target, U, F, h)
        if self.na:
            out[self.nm:] = y[self.nm:]
            forces[self.nm:] = y[self.nm:] * self.acts.optimal_force
        return out, status, viol, forces, p_err

    def _solve(self, A, b, lb, ub):
        n = lb.size
        if self.target == "slow":
            W = self.w[:, None] * A
            P = 2.0 * (np.eye(n) + A.T @ W)
            prob = qpsolvers.Problem(P=P, q=-2.0 * (W.T @ b), lb=lb, ub=ub)
            sol = solve_frame_qp(prob, "daqp")
            if not sol.found or sol.x is None:
                return np.clip(np.zeros(n), lb, ub), "least-squares"
            return sol.x, "optimal"
        sol = solve_frame_qp(build_frame_qp(A, b, lb, ub, np.ones(n)), "daqp")
        if sol.found and sol.x is not None and np.all(np.isfinite(sol.x)) and \
                np.abs(A @ sol.x - b).max() <= 1e-6 * (1.0 + np.abs(b).max()):
            return sol.x, "optimal"
        sol = solve_frame_qp(build_frame_qp(A, b, lb, ub, np.ones(n), slack=True), "daqp")
        if not sol.found or sol.x is None:
            return np.clip(np.zeros(n), lb, ub), "least-squares"
        return sol.x[:n], "least-squares"

    def advance(self, ti: float, x: np.ndarray, controls: np.ndarray, previous=None) -> np.ndarray:
        """The state at t_i + interval from x: muscle excitations held at ``controls``, ramped
        actuators (:attr:`ramp`) linear from ``previous`` (default: ``controls``) to them."""
        fm = self.fm
        tf = ti + self.interval
        prev = controls if previous is None else previous
        fm.set_controls(held_controls(self.names, np.array([ti]), tf, np.stack([controls]), self.ramp)
                        if previous is None else
                        Controls(tuple(self.names), np.array([ti, tf]),
                                 np.stack([np.where(self.ramp, prev, controls), controls]), source="tracking"))
        return _integrate_state(fm, x, ti, tf, self.step, self.substeps, self.method, self.rtol, self.first_step)

    # ---------------------------------------------------------------- the run
    def initial_state(self, t0: float) -> tuple[float, np.ndarray]:
        """``(t_start, x)``: where tracking starts and its state (OpenSim's
        ``CMC::computeInitialStates``). Without muscle states: t0 and the desired pose and
        speeds. With muscles: at the desired pose of t0 (speeds held at zero) the muscles at
        equilibrium at excitation 0.01; the controls for a window of :data:`INITIAL_WINDOW` s
        from t0; the muscles at equilibrium at those excitations; the controls again; then the
        muscle states integrated over the window with them (the MTUs moving along the desired
        motion): tracking starts at t0 + INITIAL_WINDOW with the desired pose and speeds there
        and those muscle states."""
        q0, u0 = self.kin.q(t0), self.kin.u(t0)
        fm = self.fm
        if not self.nm:
            return t0, fm.initial_state(q0, u0)
        L = fm.layout
        x = fm.initial_state(q0, u0, activation=np.full(self.nm, 0.01))
        for k in range(2):
            c, *_ = self.control(t0, x, window=INITIAL_WINDOW)
            if k == 0:
                x = fm.initial_state(q0, u0, activation=c[:self.nm])
        _, a, s = self.pred.integrate(self.last_path, x[L.a], x[L.s], c[None, :self.nm], INITIAL_WINDOW)
        t_start = t0 + INITIAL_WINDOW
        q1, u1 = self.kin.q(t_start), self.kin.u(t_start)
        return t_start, fm.initial_state(q1, u1, activation=a[0], tendon_state=s[0] if L.ns else None)

    def _loop(self, starts: np.ndarray, x: np.ndarray):
        """The intervals one by one through :meth:`control` and :meth:`advance`."""
        n = starts.size
        xs = [x]
        ctrl = np.zeros((n, len(self.names)))
        desired = np.zeros_like(ctrl)
        status = np.empty(n, dtype=object)
        viol = np.zeros(n)
        perr = np.zeros((n, len(self.tasks)))
        for k in range(n):
            ti = float(starts[k])
            ctrl[k], status[k], viol[k], desired[k], perr[k] = self.control(ti, x)
            x = self.advance(ti, x, ctrl[k], ctrl[k - 1] if k else None)
            xs.append(x)
        return np.array(xs), ctrl, status, viol, desired, perr

    def run(self, t0: float, t1: float, x0=None) -> TrackingResult:
        tic = _time.perf_counter()
        settle = INITIAL_WINDOW if x0 is None and self.nm else 0.0
        n = int(np.floor((t1 - t0 - settle) / self.interval + 1e-6))  # the intervals that fit in [t0, t1]
        if n < 1:
            raise DataError(f"tracking window [{t0:g}, {t1:g}] s holds no whole control interval of {self.interval:g} s"
                            + (f" after the {settle:g} s of initial muscle states" if settle else ""))
        if x0 is None:
            t0, x = self.initial_state(t0)
        else:
            x = np.asarray(x0, float)
        starts = t0 + self.step * self.substeps * np.arange(n)
        if self.fast_loop and torque_loop.supports(self):  # torque-driven (RRA): the precomputed loop
            xs, ctrl, status, viol, desired, perr = torque_loop.run_torque_driven(self, starts, x)
        else:
            xs, ctrl, status, viol, desired, perr = self._loop(starts, x)
        t_end = t0 + self.step * self.substeps * n
        times = np.append(starts, t_end)
        fm = self.fm
        held = held_controls(self.names, starts, t_end, ctrl, self.ramp)
        fm.set_controls(held)
        sim = SimulationResult.from_integration(fm, time=times, x=xs, status=0,
                                                message="tracked", t_events=[], y_events=[], steps=n * self.substeps,
                                                method="semi-implicit", wall_time=_time.perf_counter() - tic)
        return TrackingResult(sim, [t.coordinate for t in self.tasks], starts, status.astype(str), viol,
                              ctrl[:, :self.nm], ctrl[:, self.nm:], desired, perr,
                              _time.perf_counter() - tic, tendon=str(self.fm.muscles.formulation[0])
                              if self.nm else "none",
                              extras={"step": self.step, "interval": self.interval, "controls": held})


def _integrate_state(fm, x, ti, tf, step, substeps, method="BDF", rtol=1e-4, first_step=None):
    """The state at tf from x at ti with the held controls: BDF (``rtol``; the integrator is
    restarted every interval, where the controls jump), classical Runge-Kutta in ``step`` s steps
    (``method='rk4'``, for a model without muscle states; 'heun' and 'ralston3' the explicit 2-
    and 3-stage schemes: RRA's 1 ms intervals track OpenSim's RRA within 0.017 deg with Heun's,
    0.015 with RK4's, at half the right-hand sides), or linearly implicit Euler in ``step`` s
    steps (``method='semi-implicit'``; first order: on the gait2392 walk it misses the speed
    change of a foot in stance over 10 ms by up to 1.7 rad/s at 2 ms steps, against 0.013 rad/s
    for BDF at rtol 1e-4)."""
    if method == "rk4":  # classical Runge-Kutta in fixed steps: skeletons without muscle states
        h = (tf - ti) / substeps
        for k in range(substeps):
            t = ti + k * h
            k1 = fm(t, x)
            k2 = fm(t + 0.5 * h, x + 0.5 * h * k1)
            k3 = fm(t + 0.5 * h, x + 0.5 * h * k2)
            k4 = fm(t + h, x + h * k3)
            x = x + (h / 6.0) * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        return x
    if method in ("heun", "ralston3"):  # lower-order explicit Runge-Kutta (2 and 3 stages)
        h = (tf - ti) / substeps
        for k in range(substeps):
            t = ti + k * h
            k1 = fm(t, x)
            if method == "heun":
                k2 = fm(t + h, x + h * k1)
                x = x + 0.5 * h * (k1 + k2)
            else:
                k2 = fm(t + 0.5 * h, x + 0.5 * h * k1)
                k3 = fm(t + 0.75 * h, x + 0.75 * h * k2)
                x = x + h * (2.0 * k1 + 3.0 * k2 + 4.0 * k3) / 9.0
        return x
    if method == "semi-implicit":
        return integrate_to(fm, x, ti, tf, method=method, step=step, jacobian_interval=substeps)
    return integrate_to(fm, x, ti, tf, method=method, rtol=rtol, atol=rtol * 1e-2,
                        first_step=None if first_step is None else min(first_step, tf - ti))


def track(model, coordinates, external_loads=None, *, t0: float | None = None, t1: float | None = None,
          tasks=None, actuators=None, reserves: float | None = None, control_bounds=None, tendon: str = "native",
          interval: float = 0.01, step: float | None = None, lowpass: float | None = None,
          target: str = "fast", initial_state=None, **options) -> TrackingResult:
    """Track ``coordinates`` (a motion :class:`~biomech.io.storage.Table`) with the model's muscles and actuators
    (computed muscle control; see the module docstring).

    ``tasks``: :class:`TrackingTask` sequence (default: every free coordinate, kp 100, kv 20);
    ``external_loads``: an ExternalLoads object or None; ``actuators``: an :class:`ActuatorSet`
    (residuals, reserves) or None;
    ``reserves``: also a CoordinateActuator of this optimal force (N m) on every free coordinate;
    ``control_bounds``: {name: (min, max)} (a control-constraints file read by
    :func:`biomech.io.cmc_setup.read_control_constraints`); ``tendon``: 'native' (the muscles'
    own, compliant for Thelen/Millard), 'fully-activated' or 'rigid'; ``interval``: the control
    interval (s); ``step``: the fixed-step plant's step (default interval / 5); ``lowpass``: FIR
    cut-off of the desired kinematics (Hz; None: no filtering, as CMC's default); ``target``:
    'fast' (accelerations met exactly, CMC) or 'slow' (weighted, RRA); ``initial_state``: a
    state vector at t0 (default: OpenSim's initial muscle states over 0.03 s, tracking from
    t0 + 0.03 s, :meth:`Tracker.initial_state`); ``options``: :class:`Tracker`'s (``method``,
    ``rtol``, ``first_step``, ``prediction``, ``predictor_substeps``)."""
    if not hasattr(coordinates, "labels") or (external_loads is not None and not hasattr(external_loads, "forces")):
        raise DataError("track takes a coordinates Table and an ExternalLoads object (biomech.tools.tracking.track "
                        "reads files)")
    table = coordinates
    kin = desired_kinematics(model, table, lowpass)
    lo_t, hi_t = float(np.asarray(table.time)[0]), float(np.asarray(table.time)[-1])
    t0 = lo_t if t0 is None else float(t0)
    t1 = hi_t if t1 is None else float(t1)
    where = getattr(table, "path", None) or "coordinates"
    if t0 < lo_t - 1e-9 or t1 > hi_t + 1e-9:  # OpenSim's CMCTool and RRATool reset the window, and say so
        import warnings
        warnings.warn(f"{where}: tracking window [{t0}, {t1}] s reset to the data's [{max(t0, lo_t)}, "
                      f"{min(t1, hi_t)}] s", stacklevel=2)
        t0, t1 = max(t0, lo_t), min(t1, hi_t)
    if not t0 < t1:
        raise DataError(f"{where}: empty tracking window [{t0}, {t1}] s (the data span [{lo_t}, {hi_t}] s)")
    el = external_loads
    acts = _actuator_set(model, actuators, reserves)
    tracker = Tracker(model, kin, el, tasks=tasks, actuators=acts, tendon=tendon, muscles=model.muscles is not None,
                      interval=interval, step=step, target=target, bounds=control_bounds, **options)
    return tracker.run(t0, t1, initial_state)
