"""The tracking loop of a torque-driven model (RRA: joint torques and residual actuators, no
muscles), with everything that does not depend on the simulated state computed once.

Per control interval [t_i, t_f] it computes what :meth:`biomech.tracking.cmc.Tracker.control`
and :meth:`~biomech.tracking.cmc.Tracker.advance` compute (OpenSim's CMC/RRA interval with the
QP set up at the desired state plus the errors, ``prediction='desired'``), in the same order:

1. errors at t_i, ``a* = ka udot_exp(t_f) + kv (u_exp(t_i) - u) + kp (q_exp(t_i) - q)``; the
   desired kinematics sampled on the interval grid once (one vectorized spline evaluation);
2. at the predicted state (desired at t_f plus the errors at t_i) the control-affine terms
   ``M_z wdot = f0 + T_z c`` (:class:`~biomech.forward.torque_driven.TorqueDrivenDynamics`);
   ``A = (M_z^-1 T_z)[tasks]``, ``b = a* - (M_z^-1 f0)[tasks]`` (when every free coordinate is
   one task, M_z and F are permuted into task order before the solve); the evaluations go
   through :func:`~biomech.forward.torque_stages.torque_stages` (buffers, few numpy calls);
3. the QP over the controls y: the slow target ``min |y|^2 + sum_j w_j (A y - b)_j^2`` in
   closed form (``(I + A^T W A) y = A^T W b``, a Cholesky solve) when that solution is within
   the control bounds, otherwise daqp on the same problem; the fast target (accelerations met
   exactly) as :meth:`Tracker._solve`;
4. the plant: Heun's 2-stage scheme (or RK4) in the tracker's steps with the actuators ramped
   or stepped as their control constraints say, the external loads' wrenches sampled on the
   stage times once.

:func:`run_torque_driven` returns what :meth:`Tracker.run` assembles into its result.
"""
from __future__ import annotations

import numpy as np
import qpsolvers
from scipy.linalg.lapack import dposv

from biomech.forward.torque_driven import TorqueDrivenDynamics
from biomech.forward.torque_stages import torque_stages
from biomech.inverse.so_frames import solve_frame_qp

#: plants the loop integrates itself: stage nodes (fractions of a step) and weights
_SCHEMES = {"heun": ((0.0, 1.0), (0.5, 0.5)), "rk4": ((0.0, 0.5, 0.5, 1.0), (1 / 6, 1 / 3, 1 / 3, 1 / 6))}
_all = np.logical_and.reduce  # all() without the method's Python wrapper


def supports(tracker) -> bool:
    """True when :func:`run_torque_driven` reproduces ``tracker``'s loop (no muscles, the QP at
    the desired state plus the errors, no couplers, a Heun or RK4 plant, a force model
    :class:`TorqueDrivenDynamics` describes)."""
    return bool(not tracker.nm and tracker.prediction == "desired" and not tracker.model.couplers
                and tracker.method in _SCHEMES and TorqueDrivenDynamics.supports(tracker.fm))


class _Grid:
    """What the loop needs at the interval starts and ends, sampled once: desired q, u (at
    t_i and t_f) and udot (at t_f); the wrenches (the stages' ``wrench_table``) at every stage time."""

    def __init__(self, tracker, dyn, starts: np.ndarray, nodes):
        kin, h = tracker.kin, tracker.interval
        ends = starts + h
        free = tracker.free
        self.qi, self.ui = kin.q(starts)[:, free], kin.u(starts)[:, free]
        self.qf, self.uf = kin.q(ends)[:, free], kin.u(ends)[:, free]
        self.udot_f = kin.udot(ends)[:, free]
        sub, step = tracker.substeps, tracker.step
        # stage times of every step, as the plant forms them (t = t_i + k step, t + c step)
        t_step = starts[:, None] + step * np.arange(sub)[None, :]
        self.stage_t = t_step[:, :, None] + step * np.asarray(nodes)[None, None, :]
        self.loads_f = dyn.wrench_table(ends)
        self.loads_stage = None if self.loads_f is None else \
            dyn.wrench_table(self.stage_t.ravel()).reshape(self.stage_t.shape + self.loads_f.shape[1:])


def _bounded_slow_qp(A, b, lb, ub, w_col, eye):
    """The slow target's QP when its unconstrained optimum leaves the bounds (or the closed
    form fails): daqp on the same problem, (y, status)."""
    Aw = w_col * A
    P = np.dot(A.T, Aw) + eye
    prob = qpsolvers.Problem(P=2.0 * P, q=-2.0 * np.dot(b, Aw), lb=lb, ub=ub)
    sol = solve_frame_qp(prob, "daqp")
    if not sol.found or sol.x is None:
        return np.clip(np.zeros(lb.size), lb, ub), "least-squares"
    return sol.x, "optimal"


def run_torque_driven(tracker, starts: np.ndarray, x0: np.ndarray):
    """The loop over the intervals starting at ``starts`` (n,) from the state x0 (2 nz,):
    ``(states (n + 1, 2 nz), controls (n, na), status (n,), violation (n,), forces (n, na),
    position errors (n, n_tasks))``."""
    nz, na, n = tracker.fm.nz, tracker.na, starts.size
    S = tracker.S
    # every free coordinate a task once: M_z and F permuted into task order before the solve
    permuted = sorted(np.asarray(S).tolist()) == list(range(nz))
    dyn = torque_stages(tracker.fm, S if permuted else None)
    nodes, weights = _SCHEMES[tracker.method]
    grid = _Grid(tracker, dyn, starts, nodes)
    slot_of_task = S  # free slot of each task's coordinate (no couplers: q[task] = z[S])
    kp, kv, ka = tracker.kp, tracker.kv, tracker.ka
    lb, ub = tracker.lo[tracker.nm:], tracker.hi[tracker.nm:]
    symmetric = bool(np.array_equal(lb, -ub))  # one comparison checks the bounds
    slow = tracker.target == "slow"
    ramp = tracker.ramp[tracker.nm:]
    sub, h = tracker.substeps, tracker.step
    f_opt = tracker.acts.optimal_force
    xs = np.empty((n + 1, 2 * nz))
    ctrl = np.zeros((n, na))
    status = np.empty(n, dtype=object)
    viol = np.zeros(n)
    errors = np.empty((n, 2 * nz))  # [q_err, u_err] at the interval starts
    x = np.asarray(x0, dtype=float).copy()
    xs[0] = x
    w = tracker.w
    w_col, eye = w[:, None], np.eye(na)
    prev = v_prev = None
    ka_udot = ka * grid.udot_f[:, slot_of_task]  # the desired accelerations' part of a*, every interval
    # desired [q, u] at the interval starts and ends; a task's [position, speed] error slots
    x_start, x_end = np.hstack((grid.qi, grid.ui)), np.hstack((grid.qf, grid.uf))
    nt = slot_of_task.size
    gain = np.zeros((nt, 2 * nz))  # a* - ka udot = kp q_err + kv u_err of each task: gain @ [q_err, u_err]
    gain[np.arange(nt), slot_of_task] = kp
    gain[np.arange(nt), nz + slot_of_task] = kv
    all_ramp, no_ramp = bool(ramp.all()), not ramp.any()
    # Heun in one step per interval with the actuators all ramped or all stepped: the stages
    # written out here, each control vector built once (the end's is the next start's)
    heun1 = len(nodes) == 2 and sub == 1 and (all_ramp or no_ramp)
    t_end = (starts + tracker.interval).tolist()
    t_stage = grid.stage_t[:, 0, :].tolist()
    loads_f, loads_st = grid.loads_f, grid.loads_stage
    K1, K2 = np.empty(2 * nz), np.empty(2 * nz)  # Heun's stages
    half_h = 0.5 * h
    for k in range(n):
        err = np.subtract(x_start[k], x, out=errors[k])  # [q_err, u_err]
        a_des = ka_udot[k] + np.dot(gain, err)
        Y = dyn.solved_terms(x_end[k] - err, None if loads_f is None else loads_f[k], t_end[k])
        A, b = (Y[:, 1:], a_des - Y[:, 0]) if permuted else (Y[S, 1:], a_des - Y[S, 0])
        if slow:  # step 3: the closed form, (I + A^T W A) y = A^T W b, P's upper triangle solved in place
            AtW = A.T * w  # (A^T W: A is Fortran-ordered, its transpose C-ordered)
            P = np.dot(AtW, A)
            P += eye
            _, y, info = dposv(P.T, np.dot(AtW, b), lower=1, overwrite_a=1, overwrite_b=1)
            # within the bounds: the QP's solution (a NaN fails either comparison: daqp decides)
            if info == 0 and (_all(np.abs(y) <= ub) if symmetric else _all((y >= lb) & (y <= ub))):
                status[k] = "optimal"
            else:
                y, status[k] = _bounded_slow_qp(A, b, lb, ub, w_col, eye)
        else:
            y, status[k] = tracker._solve(A, b, lb, ub)
        viol[k] = np.maximum.reduce(np.abs(np.dot(A, y) - b)) if nt else 0.0
        ctrl[k] = y
        if heun1:  # x + h/2 (k1 + k2), k1 = f(t, x), k2 = f(t + h, x + h k1)
            v_end = dyn.controls_vector(y)
            v_start = v_end if v_prev is None or no_ramp else v_prev
            t0, t1 = t_stage[k]
            K1[:nz] = x[nz:]
            dyn.accelerations(x, v_start, None if loads_st is None else loads_st[k, 0, 0], t0, out=K1[nz:])
            xp = x + h * K1
            K2[:nz] = xp[nz:]
            dyn.accelerations(xp, v_end, None if loads_st is None else loads_st[k, 0, 1], t1, out=K2[nz:])
            K1 += K2
            K1 *= half_h
            x = np.add(x, K1, out=xs[k + 1])
            v_prev = v_end
            continue
        c_start = y if prev is None or no_ramp else prev if all_ramp else np.where(ramp, prev, y)
        x = _plant(dyn, grid, k, x, c_start, y, nodes, weights, sub, h)
        xs[k + 1] = x
        prev = y
    return xs, ctrl, status, viol, ctrl * f_opt[None, :], errors[:, slot_of_task]


def _plant(dyn, grid, k, x, c_start, c_end, nodes, weights, sub, h):
    """The state one control interval on: ``sub`` explicit Runge-Kutta steps of ``h`` s, the
    controls linear from c_start to c_end over the interval (Heun's scheme written out)."""
    nz = dyn.nz
    loads = grid.loads_stage
    dc = c_end - c_start
    heun = len(nodes) == 2
    for j in range(sub):
        t_st = grid.stage_t[k, j]
        if heun:  # x + h/2 (k1 + k2), k1 = f(t, x), k2 = f(t + h, x + h k1)
            t0, t1 = t_st.tolist()
            v = dyn.controls_vector(c_start + (j / sub) * dc if j else c_start)
            k1 = np.concatenate((x[nz:], dyn.accelerations(x, v, None if loads is None else loads[k, j, 0], t0)))
            xp = x + h * k1
            v = dyn.controls_vector(c_start + ((j + 1) / sub) * dc if j + 1 < sub else c_end)
            k1 += np.concatenate((xp[nz:], dyn.accelerations(xp, v, None if loads is None else loads[k, j, 1], t1)))
            x = x + (0.5 * h) * k1
            continue
        stages = []
        for s, c in enumerate(nodes):
            xs = x + (c * h) * stages[-1] if s else x  # RK4: each stage from the last
            frac = (j + c) / sub
            v = dyn.controls_vector(c_start + frac * dc if frac else c_start)
            wdot = dyn.accelerations(xs, v, None if loads is None else loads[k, j, s], float(t_st[s]))
            stages.append(np.concatenate([xs[nz:], wdot]))
        step = weights[0] * stages[0]
        for wgt, kk in zip(weights[1:], stages[1:]):
            step = step + wgt * kk
        x = x + h * step
    return x
