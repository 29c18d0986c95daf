"""Static optimization with compliant tendons, dynamically consistent, one small problem per frame.

The unknowns of frame k are the normalized tendon forces ``F_k``. The tendon dynamics
``dF/dt = k_T (v_MT - v_M / cos a) / l_s`` are discretized per frame (quasi-static at the first
frame, implicit Euler at the second, BDF2 after:
:func:`~biomech.inverse.so_tendon_dynamics.discretization`), which gives the fiber velocity from
``F_k`` and the history; the fiber force balance then gives the activation ``a_i(F_k,i)``, one
muscle at a time (:class:`~biomech.inverse.so_activation.ThelenActivation`: in closed form for
Thelen muscles, the exact inverse of the muscle layer's dF/dt; otherwise
:func:`~biomech.inverse.so_tendon_dynamics.activation_for_tendon_force`). Joint moments are
linear in ``F_k``; the cost ``sum w a_i(F_i)^2`` is minimized by Newton steps (diagonal Hessian),
each a QP of the rigid problem's size (docs/ARCHITECTURE.md, "Muscle redundancy"). The
activation bounds of frame k are the activations first-order activation dynamics reach from
``a_{k-1}`` within the frame at excitation 0 and 1 (:func:`~biomech.inverse.so_activation.activation_reach`),
as exact box bounds on F (:class:`~biomech.inverse.so_tendon_dynamics.ForceBox`) and linearized.
The excitations are the ones that, held over each frame, take the activation dynamics exactly
from one frame's activation to the next (:func:`~biomech.inverse.so_activation.held_excitation`):
integrating the MTUs forward with them (:func:`biomech.muscle.simulate.simulate_mtu`) reproduces
the solved activations and tendon forces. ``substeps`` > 1 discretizes m times per frame on
interpolated kinematics (fast movements: running needs 2 at 60 Hz).
"""
from __future__ import annotations

import time as _time

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from biomech.inverse.so_activation import HeldExcitation, ThelenActivation, activation_reach, held_excitation
from biomech.inverse.so_frames import (SLACK_WEIGHT, build_frame_qp, check_tendon_options,
                                       frames_with_lead_in, tendon_bounds, solve_or_none, solve_qp,
                                       tendon_result, tracking_terms)
from biomech.inverse.so_result import CompliantDetails, StaticOptimizationResult
from biomech.inverse.so_tendon_dynamics import ForceBox, activation_for_tendon_force, discretization
from biomech.muscle.fast_activation import FiberActivation
from biomech.muscle.tendon import rigid_tendon, static_equilibrium_tendon_force

#: Gauss–Newton settings of the compliant per-frame problem
GN_MAX_ITER = 25
GN_TOL = 1e-4  # on the activation change of a Newton step
GN_COST_TOL = 1e-6  # on the relative cost change of a Newton step


def compliant_static_optimization(model, coordinates, external_loads=None, *, actuators=None, t0=None, t1=None,
                                  lowpass=None, solver: str = "daqp", weights=None,
                                  reserves: float | None = None, curves: str = "native", lead_in: float = 0.05,
                                  simbody_compat: bool = False, activation_rate_weight: float = 0.0,
                                  substeps: int = 1, tracking=None, tracking_weight: float = 1.0,
                                  allow_extra_columns: bool = False) -> StaticOptimizationResult:
    """Static optimization with compliant tendons (``tendon='compliant'``).

    ``coordinates`` a Table, ``external_loads`` an ExternalLoads or None, ``actuators`` an
    ActuatorSet or None, other arguments as :func:`biomech.inverse.so_rigid.rigid_static_optimization`;
    ``lead_in`` seconds of data before ``t0`` (where the file has them) let the tendon states
    settle and are not reported. ``activation_rate_weight`` adds ``weight * sum (a_k - a_{k-1})^2``
    to each frame's cost: with rate-limited tendon forces a purely per-frame cost can buy one
    frame with a burst of activation, which no excitation can produce; 0 gives the plain
    per-frame optimum. ``substeps``: the tendon and activation dynamics are discretized that
    many times per frame, on the cubic Hermite interpolant of the MTU lengths and speeds and
    cubic splines of moment arms, actuator columns and moments (1: at the frames; running at
    60 Hz needs 2 to stay within 2% of F0). ``details``: :class:`~biomech.inverse.so_result.CompliantDetails`
    (the excitation of a frame is the value held over its last sub-interval; ``held_excitation``
    holds every sub-interval). ``tracking``, ``tracking_weight``: EMG-informed cost as in
    :func:`biomech.inverse.so_rigid.rigid_static_optimization`, at every sub-frame, added to the
    activation-rate term.
    """
    check_tendon_options(model, substeps, solver)
    frames = frames_with_lead_in(model, coordinates, external_loads, actuators, reserves, t0, t1, lowpass,
                                 simbody_compat, lead_in, allow_extra_columns)
    kin, tau, acts, geo, T, first = frames
    p = model.muscles.params
    nm, na, n = model.nm, acts.n, kin.time.size
    free, w_act, f0, (lb_a, ub_a), (lb_u, ub_u) = tendon_bounds(model, acts, weights)
    wts = np.concatenate([w_act, np.ones(na)])
    # first tendon state: rigid-tendon activations at the first frame, then equilibrium
    r0 = rigid_tendon(p, geo.lengths[0], geo.speeds[0], np.ones(nm), curves=curves)
    a_first = _rigid_first_frame(model, p, geo, T, tau, free, wts, lb_a, ub_a, lb_u, ub_u, solver, curves, r0)
    if FiberActivation.supports(p, curves):  # the same bisection on the compiled curves
        f_prev = FiberActivation(p).static_equilibrium(geo.lengths[0], a_first)
    else:
        f_prev = static_equilibrium_tendon_force(p, geo.lengths[0], a_first, formulation="compliant", curves=curves)
    # sub-frames: the tendon and activation dynamics discretized m times per frame, on the
    # cubic Hermite interpolant of the MTU lengths and speeds and cubic splines of the
    # moment arms, actuator columns and inverse-dynamics moments; reported at the frames
    m = max(int(substeps), 1)
    if m > 1 and n > 1:
        ts = np.concatenate([kin.time[:1], (kin.time[:-1, None] + np.diff(kin.time)[:, None]
                                            * (np.arange(1, m + 1) / m)[None, :]).ravel()])
        herm = CubicHermiteSpline(kin.time, geo.lengths, geo.speeds, axis=0)
        L, V = herm(ts), herm.derivative()(ts)
        MA = CubicSpline(kin.time, geo.moment_arms[:, :, free], axis=0)(ts)
        TAU = CubicSpline(kin.time, tau[:, free], axis=0)(ts)
        TT = CubicSpline(kin.time, T[:, free, :], axis=0)(ts) if na else np.zeros((ts.size, len(free), 0))
    else:
        m, ts, L, V = 1, kin.time, geo.lengths, geo.speeds
        MA, TAU, TT = geo.moment_arms[:, :, free], tau[:, free], T[:, free, :]
    track = tracking_terms(tracking, tracking_weight, ts, nm, 0) if tracking is not None else None
    sub = _compliant_trial(p, ts, L, V, MA, TAU, TT, f_prev, w_act, lb_a, ub_a, lb_u, ub_u, solver, curves,
                           activation_rate_weight, track)
    pick = slice(0, None, m)
    act, ctl, force_n, status, viol, iters, cost, fiber_len, fiber_vel, passive_f, exc_sub = (
        x[pick] for x in sub[:11])
    starts = np.r_[0, 1 + m * np.arange(n - 1)]  # sub-frames of frame k: (t_{k-1}, t_k]
    dts = np.add.reduceat(sub[11], starts)
    if m > 1:  # a frame is as good as its worst sub-frame
        viol = np.maximum.reduceat(sub[4], starts)
        status = np.where(np.logical_or.reduceat(sub[3] != "optimal", starts), "least-squares", "optimal")
    active_f = f0 * force_n - passive_f
    muscle_force = f0 * force_n
    # the excitation of frame k is held over its last sub-interval; the full hold is in the details
    exc_sub_all = sub[10]
    held = HeldExcitation(ts, exc_sub_all)
    exc = exc_sub
    out_sub = (exc_sub_all < -1e-6) | (exc_sub_all > 1 + 1e-6)
    # any sub-interval of (t_{k-1}, t_k] whose held excitation leaves [0, 1] flags frame k
    exc_out = np.zeros_like(exc, dtype=bool)
    exc_out[0] = out_sub[0]
    if n > 1:
        exc_out[1:] = out_sub[1:].reshape(n - 1, m, nm).any(axis=1)
    per_frame = dict(activation=act, controls=ctl, muscle_force=muscle_force, status=status, violation=viol,
                     cost=cost, solve_time=dts, fiber_length=fiber_len, fiber_velocity=fiber_vel,
                     active_fiber_force=active_f, passive_fiber_force=passive_f, excitation=exc,
                     excitation_out_of_range=exc_out, gauss_newton_iterations=iters)
    return tendon_result(model, "compliant", solver, frames, per_frame, CompliantDetails, held_excitation=held,
                         substeps=m)


def _compliant_trial(p, ts, L, V, MA, TAU, TT, f_prev, w_act, lb_a, ub_a, lb_u, ub_u, solver, curves, w_rate,
                     track=None):
    """The compliant per-frame problems along (sub-)frames ``ts`` (N,): MTU lengths L and speeds
    V (N, nm), moment arms MA (N, nm, m) and actuator columns TT (N, m, na) on the free
    coordinates, moments TAU (N, m); ``f_prev``: the tendon state at the first frame. Returns
    per-frame arrays (activation, controls, normalized tendon force, status, violation,
    iterations, cost, fiber length, fiber velocity, passive force along the tendon, held
    excitation, time). ``track``: (targets, weights), each (N, nm), of an EMG-informed cost."""
    N, nm = L.shape
    na = TT.shape[2]
    f0 = np.asarray(p.max_isometric_force, float)
    act, force_n, fiber_len, fiber_vel, passive_f, exc = (np.zeros((N, nm)) for _ in range(6))
    ctl = np.zeros((N, na))
    status = np.empty(N, dtype=object)
    viol, cost, dts = np.zeros(N), np.zeros(N), np.zeros(N)
    iters = np.zeros(N, dtype=int)
    dt_frames = np.diff(ts, prepend=ts[0] - (ts[1] - ts[0] if N > 1 else 1.0))
    history: list = []  # tendon states of the previous frames (the first frame is quasi-static)
    fused = (ThelenActivation(p) if ThelenActivation.supports(p, curves)
             else FiberActivation(p) if FiberActivation.supports(p, curves) else None)
    force_box = ForceBox(p, curves, fused if isinstance(fused, FiberActivation) else None)
    box = (f_prev, f_prev)
    boxes: list = []
    u_prev = None
    A_k = np.zeros((TAU.shape[1], nm + na))
    for k in range(N):
        tic = _time.perf_counter()
        l_k, v_k = L[k], V[k]
        A_k[:, :nm] = MA[k].T * f0[None, :]
        A_k[:, nm:] = TT[k]
        c0, c1 = discretization(history[-2:], dt_frames[k])
        lb_k, ub_k = lb_a, ub_a
        if k:  # the activations the activation dynamics reach within the frame
            reach_lo, reach_hi = activation_reach(p, act[k - 1], dt_frames[k])
            lb_k = np.maximum(lb_a, reach_lo)
            ub_k = np.maximum(np.minimum(ub_a, reach_hi), lb_k)
        guess = box if len(boxes) < 2 else tuple(2.0 * x - y for x, y in zip(boxes[-1], boxes[-2]))
        f_lo, f_hi = force_box(l_k, v_k, lb_k, ub_k, c0, c1, guess[0], guess[1])
        held = _slack_tendons(fused, f_hi)
        if held is not None:
            f_lo, f_hi = np.where(held, 0.0, f_lo), np.where(held, 0.0, f_hi)
        boxes.append((f_lo, f_hi))
        box = (f_lo, np.maximum(f_hi, f_lo))
        if fused is not None:
            act_fn = fused.frame(l_k, v_k, c0, c1)
        else:
            def act_fn(F, l_k=l_k, v_k=v_k, c0=c0, c1=c1):
                return activation_for_tendon_force(p, l_k, v_k, F, c0, c1, curves)[0]
        # start from the forces extrapolated linearly from the last two frames
        f_start = 2.0 * history[-1] - history[-2] if len(history) > 1 else f_prev
        ref, w_ref = (act[k - 1], w_rate) if k else (None, 0.0)
        if track is not None:  # w_rate (a - a_prev)^2 + w_e (a - e)^2 = (w_rate + w_e) (a - ref)^2 + const
            w_sum = w_ref + track[1][k]
            ref = np.where(w_sum > 0, (w_ref * (ref if k else 0.0) + track[1][k] * track[0][k])
                           / np.where(w_sum > 0, w_sum, 1.0), 0.0)
            w_ref = w_sum
        a, f, u, ok, it = _compliant_frame(act_fn, box, A_k, TAU[k], f_start, w_act, lb_k, ub_k, lb_u, ub_u,
                                           solver, a_prev=ref, w_rate=w_ref, u_start=u_prev, held=held)
        if fused is not None:
            l_m, cos, _, fpe, vn = fused.fiber(f)
            v_m = vn * fused.vmax
            if held is not None:  # the clamped fiber does not move (OpenSim: the tendon takes v_MT)
                v_m = np.where(held, 0.0, v_m)
        else:
            _, kinm = activation_for_tendon_force(p, l_k, v_k, f, c0, c1, curves)
            l_m, cos, fpe, v_m = kinm["fiber_length"], kinm["cos_pennation"], kinm["fpe"], kinm["fiber_velocity"]
        dts[k] = _time.perf_counter() - tic
        iters[k] = it
        resid = A_k[:, :nm] @ f + A_k[:, nm:] @ u - TAU[k]
        viol[k] = float(np.abs(resid).max())
        # a frame whose activations leave [0, max_control] (a(F) of a clamped fiber with a slack
        # tendon can blow up: 1.7e4 on the JA1 sprint) is no feasible optimum either: flagged,
        # never reported as optimal. (An activation between 0 and the minimum activation is the
        # slack tendon's a(F) and stays as it was; a small excess over the activation dynamics'
        # reach within the frame is the linearized bound's, shown in excitation_out_of_range.)
        in_bounds = bool(np.all(a >= -1e-6) and np.all(a <= ub_a + 1e-6))
        status[k] = "optimal" if ok and in_bounds and it < GN_MAX_ITER and \
            viol[k] < 1e-6 * (1 + np.abs(TAU[k]).max()) else "least-squares"
        act[k], ctl[k], force_n[k] = a, u, f
        cost[k] = float(w_act @ a ** 2 + u @ u)
        fiber_len[k], fiber_vel[k] = l_m, v_m
        passive_f[k] = f0 * fpe * cos
        u_prev = u
        f_prev = f
        history.append(f)
    # the excitations held over (t_{k-1}, t_k] that reach each activation from the previous one
    exc[0] = act[0]
    if N > 1:
        exc[1:] = held_excitation(p, act[:-1], act[1:], np.diff(ts))
    return act, ctl, force_n, status, viol, iters, cost, fiber_len, fiber_vel, passive_f, exc, dts


def _newton_step(diag, qv, A, b, lb, ub, solver):
    """One Newton step of :func:`_compliant_frame`: min x' diag(d) x / 2 + qv' x s.t. A x = b,
    lb <= x <= ub, solved on variables scaled to a unit Hessian diagonal (x = s y, s = sqrt(2 / d);
    the same QP: a nearly slack muscle's a(F) is steep, its curvature reached 1e12 against 2 for a
    reserve, and DAQP ran into its iteration limit on such frames). Returns (x, feasible); where
    the muscles cannot meet the moments, the least-squares step (equality slacks, weighted by
    SLACK_WEIGHT) with feasible False; (None, False) if that fails too."""
    s = np.sqrt(2.0 / diag)
    nx, m = diag.size, b.size
    As = A * s[None, :]
    y = solve_qp(2.0 * np.eye(nx), qv * s, As, b, lb / s, ub / s, solver)
    if y is not None:
        return s * y, True
    Ps = np.diag(np.concatenate([np.full(nx, 2.0), np.full(m, 2.0 * SLACK_WEIGHT)]))
    y = solve_qp(Ps, np.concatenate([qv * s, np.zeros(m)]), np.hstack([As, np.eye(m)]), b,
                 np.concatenate([lb / s, np.full(m, -np.inf)]), np.concatenate([ub / s, np.full(m, np.inf)]), solver)
    return (None, False) if y is None else (s * y[:nx], False)


def _slack_tendons(fused, f_hi):
    """(nm,) bool of the muscles whose tendon is slack in the frame (or None if there is none),
    for the fused Millard/DeGroote a(F) (:class:`~biomech.muscle.fast_activation.FiberActivation`):
    the MTU is not longer than the slack tendon plus the fiber at its minimum length (any force
    would need a fiber shorter than its clamp; OpenSim's clamped state: the fiber does not move,
    the tendon takes the MTU velocity), or even the highest reachable activation cannot hold
    the tendon taut (its box is [0, 0]: the discretized dynamics have no root above F = 0).
    Their tendon force is 0 and their activation is not set by it: a slack tendon lets the fiber
    take whatever velocity balances its own forces, so every activation is consistent."""
    if not isinstance(fused, FiberActivation):
        return None
    held = fused.slack_at_minimum_length() | (f_hi <= 0.0)
    return held if held.any() else None


def _rigid_first_frame(model, p, geo, T, tau, free, wts, lb_a, ub_a, lb_u, ub_u, solver, curves, r0):
    """Rigid-tendon activations of the first frame (with passive force), to start the tendon state."""
    f_act = np.asarray(p.max_isometric_force, float) * r0.active_force_length_multiplier * \
        r0.force_velocity_multiplier * r0.cos_pennation
    f_pas = r0.passive_fiber_force * r0.cos_pennation
    R = geo.moment_arms[0][:, free]
    A = np.hstack([R.T * f_act[None, :], T[0][free]])
    b = tau[0, free] - R.T @ f_pas
    lb, ub = np.concatenate([lb_a, lb_u]), np.concatenate([ub_a, ub_u])
    x = solve_or_none(build_frame_qp(A, b, lb, ub, wts), solver)
    if x is None:
        x = solve_or_none(build_frame_qp(A, b, lb, ub, wts, slack=True), solver)
    if x is None:
        return np.full(model.nm, 0.05)
    return np.clip(x[: model.nm], 0.01, 1.0)


def _compliant_frame(act_fn, box, A, tau_free, f_start, w_act, lb_a, ub_a, lb_u, ub_u, solver, a_prev=None,
                     w_rate=0.0, u_start=None, held=None):
    """One frame with the normalized tendon forces as unknowns (see the module docstring).

    ``act_fn(F)``: the activation a(F) of every muscle (F of shape (..., nm), stacked rows are
    evaluated together); ``box = (f_lo, f_hi)``: the tendon forces the discretized dynamics
    reach at the lowest and the highest activation; ``A = [R^T F0, T]`` (m, nm + na). The joint
    equations are linear in F; the cost ``sum w a_i(F_i)^2 (+ w_rate (a - a_prev)^2) + u^2``
    is separable and minimized by Newton steps (diagonal Hessian, kept convex), each a QP of
    the rigid problem's size, with a backtracking line search on the cost plus the activation
    bound violation (every trial point keeps the equations exact). Returns
    (a, F, u, feasible, iterations). ``held`` (nm,) bool or None: muscles whose force the
    activation does not set (a slack tendon with the fiber at its minimum length; their box is
    [0, 0]): their activation is the cost's minimizer within [lb_a, ub_a], a constant of F."""
    f_lo, f_hi = box
    nm = f_start.size
    na = A.shape[1] - nm
    ref = np.zeros(nm) if a_prev is None else a_prev
    wr = 0.0 if a_prev is None else w_rate
    wt = w_act + wr
    h = 1e-6
    if held is not None:
        with np.errstate(divide="ignore", invalid="ignore"):
            a_held = np.clip(np.where(wt > 0, wr * ref / wt, 0.0), lb_a, ub_a)

    def evaluate(f_):
        a3 = act_fn(np.stack([f_, f_ + h, np.maximum(f_ - h, 0.0)]))
        if held is not None:
            a3[:, held] = a_held[held]
        return a3

    def cost(a_, u_):
        out = float(np.maximum(a_ - ub_a, 0).sum() + np.maximum(lb_a - a_, 0).sum())
        return float(w_act @ a_ ** 2 + np.sum(wr * (a_ - ref) ** 2) + u_ @ u_) + 1e3 * out

    f = np.clip(f_start, f_lo, f_hi)
    u = np.zeros(na) if u_start is None else np.asarray(u_start, float).copy()
    a3 = evaluate(f)
    a = a3[0]
    current = np.inf
    feasible = False
    diag = np.full(nm + na, 2.0)
    qv = np.zeros(nm + na)
    lb = np.concatenate([f_lo, lb_u])
    ub = np.concatenate([f_hi, ub_u])
    it = 0
    for it in range(1, GN_MAX_ITER + 1):
        lo_f = np.maximum(f - h, 0.0)
        g = (a3[1] - a3[2]) / (f + h - lo_f)
        g = np.where(np.abs(g) < 1e-6, 1e-6, g)
        curv = np.where(f > h, (a3[1] - 2.0 * a + a3[2]) / (h * h), 0.0)
        if held is not None:  # fixed by their box: any well-scaled curvature
            g, curv = np.where(held, 1.0, g), np.where(held, 0.0, curv)
        # Newton on the separable cost w a^2 + wr (a - a_prev)^2: its second derivative in F is
        # 2 (w + wr) g^2 + 2 (w a + wr (a - a_prev)) a''; kept convex
        slope = w_act * a + wr * (a - ref)
        hess = np.maximum(wt * g * g + slope * curv, 0.1 * wt * g * g)
        # a(F) need not be monotone (the tendon velocity depends on F): keep the linearized
        # activation inside its bounds too, where that is reachable
        inv = 1.0 / g
        a_lo = np.where(g > 0, (lb_a - a) * inv, (ub_a - a) * inv)
        a_hi = np.where(g > 0, (ub_a - a) * inv, (lb_a - a) * inv)
        lo, hi = f_lo - f, f_hi - f
        lo2, hi2 = np.maximum(lo, a_lo), np.minimum(hi, a_hi)
        ok_box = lo2 <= hi2
        lb[:nm] = np.where(ok_box, lo2, lo)
        ub[:nm] = np.where(ok_box, hi2, hi)
        lb[nm:] = lb_u - u
        ub[nm:] = ub_u - u
        diag[:nm] = 2.0 * hess
        qv[:nm] = 2.0 * slope * g
        qv[nm:] = 2.0 * u
        b = tau_free - A[:, :nm] @ f - A[:, nm:] @ u
        x, feasible = _newton_step(diag, qv, A, b, lb, ub, solver)
        if x is None:
            return a, f, u, False, it
        step, du = x[:nm], x[nm:nm + na]
        # backtracking: the first trial point re-establishes the equations; later ones must lower the cost
        alpha = 1.0
        while True:
            f_try = np.clip(f + alpha * step, f_lo, f_hi)
            u_try = u + alpha * du
            a3_try = evaluate(f_try)
            c_try = cost(a3_try[0], u_try)
            if not np.isfinite(current) or c_try <= current + 1e-12 or alpha < 1e-4:
                break
            alpha *= 0.5
        if c_try > current + 1e-12:  # no descent along the step: keep the current point
            break
        a_try = a3_try[0]
        small = (np.abs(a_try - a).max() < GN_TOL) or (abs(current - c_try) <= GN_COST_TOL * (1.0 + c_try))
        f, u, a, a3, current = f_try, u_try, a_try, a3_try, c_try
        if small:
            break
    return a, f, u, feasible, it

