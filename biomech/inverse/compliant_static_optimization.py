"""Muscle redundancy with tendon dynamics, still one small QP per frame.

Two formulations, chosen by ``tendon=``:

``fully-activated`` (the thesis this project grew from)
    The fully activated tendon force ``Fmax`` of every muscle is integrated along the whole
    trial at full activation (stiff BDF integrator, diagonal Jacobian, from static
    equilibrium at the first frame). At each frame it gives the maximum active force ``A``
    and the passive force ``P`` along the tendon with tendon compliance, so the tendon force
    ``a A + P`` is linear in activation and the frame is the rigid-tendon QP with ``A``, ``P``.

``compliant`` (the standard elastic tendon, dynamically consistent)
    The unknowns of frame k are the normalized tendon forces ``F_k``. Implicit Euler on
    ``dF/dt = k_T (v_MT - v_M / cos a) / l_s`` gives the fiber velocity from ``F_k`` and
    ``F_{k-1}``; the fiber force balance then gives the activation ``a_i(F_k,i)``, one muscle
    at a time. Joint moments are linear in ``F_k``; the cost ``sum w a_i(F_i)^2`` is
    minimized by Gauss–Newton steps, each a QP of the rigid problem's size with the
    activation bounds as box bounds on the step (see ``shared/notes/per_frame_compliant_qp.md``).
    The state is carried from frame to frame with the activation actually solved for.

Excitations follow by inverting the activation dynamics (backward differences of the
activations); frames where the needed excitation leaves [0, 1] are flagged.
"""
from __future__ import annotations

import time as _time
import warnings

import numpy as np
import qpsolvers
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from biomech.errors import DataError, SolverError
from biomech.inverse.static_optimization import (StaticOptimizationResult, _weights, build_frame_qp,
                                                 free_coordinates, prepare_frames)
from biomech.muscle.activation import excitation_from_activation
from biomech.muscle.curves import get_curves
from biomech.muscle.geometry import fiber_length_from_along_tendon, pennation_angle
from biomech.muscle.tendon import (STIFFNESS_FLOOR_FORCE, _fl_floor, clamp_activation, fully_activated_tendon,
                                   rigid_tendon, static_equilibrium_tendon_force)

#: Gauss–Newton settings of the compliant per-frame problem
_TRACE = False
GN_MAX_ITER = 25
GN_TOL = 1e-5  # on the activation change of a Gauss–Newton step
GN_TRUST_ACTIVATION = 0.3  # largest activation change per SQP step
MERIT_PENALTY = 1e3  # weight of the (relative) equality violation in the step acceptance


def _prepare(model, coordinates, external_loads, actuators, reserves, t0, t1, lowpass, simbody_compat, lead_in):
    """The frames of the trial with an optional lead-in before t0 (the returned frames include
    it; ``first`` is the index of the frame at or before t0)."""
    from biomech.io.storage import read_storage

    table = read_storage(coordinates) if not hasattr(coordinates, "labels") else coordinates
    start = table.time[0] if t0 is None else max(float(t0) - lead_in, float(table.time[0]))
    frames = prepare_frames(model, table, external_loads, actuators, reserves, start, t1, lowpass,
                            simbody_compat=simbody_compat)
    kin = frames.kinematics
    # the reported frames start where OpenSim's would: the last sample at or before t0
    first = 0 if t0 is None else max(int(np.searchsorted(kin.time, float(t0) + 1e-9, side="right")) - 1, 0)
    return kin, frames.tau, frames.actuators, frames.geometry, frames.actuator_columns, first


def _solve(problem, solver):
    sol = qpsolvers.solve_problem(problem, solver=solver)
    if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
        return None
    return sol.x


# ------------------------------------------------------------------------ fully activated
def _curves(p, curves):
    """The curve family object; 'native' resolves to the muscles' own family when they share one
    (skipping the per-family dispatch, which dominates the cost of small evaluations)."""
    if isinstance(curves, str) and curves == "native":
        fams = set(np.asarray(p.family).tolist())
        if len(fams) == 1:
            return get_curves(fams.pop())
    return get_curves(curves)


def _fiber_from_tendon_force(c, p, l_mt, force):
    """Fiber state implied by a normalized tendon force: tendon compliance dl~T/dF (at the
    stiffness floor below it), fiber length (m), whether it is clamped at its minimum, cos of
    pennation, f_L and f_PE. Shared by every tendon-force-state right-hand side here."""
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    l_tn, _ = c.tendon_force_length_inverse(force, p)
    _, dl_df = c.tendon_force_length_inverse(np.maximum(force, STIFFNESS_FLOOR_FORCE), p)
    l_m, clamped = fiber_length_from_along_tendon(p, l_mt - lts * l_tn)
    cos = np.cos(pennation_angle(p, l_m))
    fl, _ = c.active_force_length(l_m / lopt, p)
    fpe, _ = c.passive_force_length(l_m / lopt, p)
    return dl_df, l_m, clamped, cos, fl, fpe


def fully_activated_rate(p, l_mt, v_mt, fmax, curves="native"):
    """dFmax/dt (…, nm): the fully activated tendon-force derivative of
    :func:`biomech.muscle.tendon.fully_activated_tendon`, without building its result object
    (this is the integrator's right-hand side; tested equal to the full function)."""
    c = _curves(p, curves)
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    dl_df, l_m, clamped, cos, fl, fpe = _fiber_from_tendon_force(c, p, l_mt, fmax)
    fl = np.maximum(fl, _fl_floor(c, p))
    with np.errstate(divide="ignore", invalid="ignore"):
        fv_req = (fmax / cos - fpe) / fl
    vn, _ = c.force_velocity_inverse(fv_req, p, np.ones_like(fmax))
    vn = np.where(clamped & (vn <= 0.0), 0.0, vn)
    rate = (v_mt - vn * vmax / cos) / (dl_df * lts)
    return np.where(lts / lopt <= 1.0, 0.0, rate)


def integrate_fully_activated(p, time, lengths, speeds, curves="native", rtol=1e-6, atol=1e-8):
    """Fmax(t) (n, nm): the fully activated normalized tendon force along the trial, from
    static equilibrium at the first frame; MTU length and speed follow the cubic Hermite
    interpolant of the frames' lengths and speeds. Each muscle's state depends only on itself,
    so the Jacobian is diagonal (one extra right-hand side per Jacobian)."""
    from scipy import sparse

    path = CubicHermiteSpline(time, lengths, speeds, axis=0)
    dpath = path.derivative()
    f0 = static_equilibrium_tendon_force(p, lengths[0], 1.0, formulation="fully-activated", curves=curves)

    def rhs(t, y):
        return fully_activated_rate(p, path(t), dpath(t), y, curves)

    def jac(t, y):
        h = 1e-7 * np.maximum(1.0, np.abs(y))
        l, v = path(t), dpath(t)
        return sparse.diags((fully_activated_rate(p, l, v, y + h, curves) - fully_activated_rate(p, l, v, y, curves)) / h)

    sol = solve_ivp(rhs, (time[0], time[-1]), f0, method="BDF", t_eval=time, rtol=rtol, atol=atol, jac=jac)
    if not sol.success:
        raise SolverError(f"fully-activated tendon integration failed: {sol.message}", time=float(sol.t[-1]))
    return sol.y.T


# ------------------------------------------------------------------------ compliant
def compliant_rate(p, l_mt, v_mt, activation, force, curves="native"):
    """dF/dt (…, nm) of the compliant tendon (normalized tendon force state) at the given
    activation: :func:`biomech.muscle.tendon.compliant_tendon`'s derivative without its result
    object (muscles with fiber damping go through that function)."""
    if np.any(np.asarray(p.use_fiber_damping, dtype=bool)):
        from biomech.muscle.tendon import compliant_tendon
        return compliant_tendon(p, l_mt, v_mt, activation, force, curves=curves)[0]
    c = _curves(p, curves)
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    a = clamp_activation(p, activation)
    dl_df, l_m, clamped, cos, fl, fpe = _fiber_from_tendon_force(c, p, l_mt, force)
    fl = np.maximum(fl, _fl_floor(c, p))
    with np.errstate(divide="ignore", invalid="ignore"):
        fv_req = (force / cos - fpe) / (a * fl)
    vn, _ = c.force_velocity_inverse(fv_req, p, a)
    vn = np.where(clamped & (vn <= 0.0), 0.0, vn)
    return (v_mt - vn * vmax / cos) / (dl_df * lts)


def discretization(history, dt):
    """Coefficients (c0, c1) of the tendon-force rate of the new frame, ``dF/dt = c0 F + c1``:
    quasi-static without history, implicit Euler with one previous state, BDF2 with two
    (second order and L-stable, for stiff tendons)."""
    if not history:
        return 0.0, 0.0
    if len(history) == 1:
        return 1.0 / dt, -history[-1] / dt
    return 1.5 / dt, (-4.0 * history[-1] + history[-2]) / (2.0 * dt)


def rate_function(p, curves="native"):
    """A callable ``(l_mt, v_mt, a, F) -> dF/dt`` for (nm,) arrays, built once: the fused
    :class:`biomech.muscle.fast_compliant.CompliantDerivative` where it supports the muscle set
    (equal to the muscle layer to 1e-12), else :func:`compliant_rate`."""
    from biomech.muscle.fast_compliant import CompliantDerivative

    if CompliantDerivative.supports(p, curves):
        return CompliantDerivative(p, curves)
    return lambda l_mt, v_mt, a, f: compliant_rate(p, l_mt, v_mt, a, f, curves)


def tendon_force_for_activation(p, l_mt, v_mt, activation, c0, c1, guess, curves="native", rate=None):
    """The normalized tendon force F (nm,) that satisfies the discretized tendon dynamics
    ``c0 F + c1 = dF/dt(F, a)`` (see :func:`discretization`), per muscle by safeguarded Newton
    on [0, 3]; ``rate`` is a :func:`rate_function` (built here if omitted). Returns (F, dr/dF)
    with r the residual."""
    rate = rate_function(p, curves) if rate is None else rate
    activation = np.broadcast_to(np.asarray(activation, dtype=float), np.shape(guess))

    def resid(f):
        return c0 * f + c1 - rate(l_mt, v_mt, activation, f)

    # a tendon that cannot shed its force fast enough goes slack: F = 0 (no root above zero)
    slack = resid(np.zeros_like(guess)) >= 0
    lo = np.zeros_like(guess)
    hi = np.full_like(guess, 3.0)
    f = np.where(slack, 0.0, np.clip(guess, 1e-6, 3.0))
    dr = np.ones_like(f)
    active = ~slack
    for _ in range(40):
        if not np.any(active):
            break
        r = resid(f)
        h = 1e-7 * np.maximum(1.0, f)
        dr = np.where(active, (resid(f + h) - r) / h, dr)
        lo = np.where(r < 0, f, lo)
        hi = np.where(r > 0, f, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            fn = f - r / dr
        bad = ~np.isfinite(fn) | (fn <= lo) | (fn >= hi)
        fn = np.where(bad, 0.5 * (lo + hi), fn)
        fn = np.where(active, fn, f)
        active = active & (np.abs(fn - f) > 1e-11 * np.maximum(1.0, f))
        f = fn
    return f, dr


def activation_for_tendon_force(p, l_mt, v_mt, force, c0, c1, curves="native"):
    """Activation (nm,) at which normalized tendon force ``force`` satisfies the discretized
    tendon dynamics ``dF/dt = c0 F + c1`` (see :func:`discretization`), and the fiber kinematics
    it implies (dict of arrays: fiber length m, fiber velocity m/s, cos pennation, f_L, f_PE,
    f_V). Thelen's activation-dependent force-velocity curve is handled by fixed-point iteration."""
    c = _curves(p, curves)
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    # damping enters the velocity balance only for muscles that use it (Millard), as in
    # compliant_rate / the muscle layer
    beta = np.where(np.asarray(p.use_fiber_damping, dtype=bool),
                    np.nan_to_num(np.asarray(p.fiber_damping, float), nan=0.0), 0.0)
    dl_df, l_m, _, cos, fl, fpe = _fiber_from_tendon_force(c, p, l_mt, force)
    v_t = lts * dl_df * (c0 * force + c1)
    vn = cos * (v_mt - v_t) / vmax
    target = force / cos - fpe - beta * vn
    fl = np.maximum(fl, 1e-6)
    fv, dfv = c.force_velocity(vn, p, np.ones_like(force))
    fv = np.maximum(fv, 1e-3)  # at the maximum shortening speed no activation suffices
    a = target / (fl * fv)
    if np.any(np.asarray(p.family) == "thelen2003"):
        # Thelen's f_V(v, a) = FV(v / (0.25 + 0.75 a)): Newton on a f_L f_V(v, a) = target
        for _ in range(6):
            ac = np.clip(a, 0.01, 1.0)
            fv, dfv = c.force_velocity(vn, p, ac)
            fv = np.maximum(fv, 1e-3)
            k = 0.25 + 0.75 * ac
            dfv_da = np.where((a > 0.01) & (a < 1.0), -0.75 * vn * dfv / k, 0.0)
            g = a * fl * fv - target
            dg = fl * (fv + a * dfv_da)
            step = g / np.where(np.abs(dg) > 1e-12, dg, 1e-12)
            a = a - step
            if np.abs(step).max() < 1e-12:
                break
    return a, {"fiber_length": l_m, "fiber_velocity": vn * vmax, "cos_pennation": cos, "fl": fl, "fpe": fpe,
               "fv": fv}


def _compliant_frame(p, l_mt, v_mt, RF, T_free, tau_free, c0, c1, f_start, w_act, lb_a, ub_a,
                     lb_u, ub_u, solver, curves, a_prev=None, w_rate=0.0, rate=None, box_guess=None):
    """One frame with the normalized tendon forces as unknowns (``per_frame_compliant_qp.md``).

    The joint equations are linear in F; the activation bounds become exact box bounds on F
    (the implicit-Euler forces at the lowest and at full activation); the cost
    ``sum w a_i(F_i)^2`` is minimized by Gauss–Newton steps with a backtracking line search
    (every trial point keeps the equations exact). Returns (a, F, u, feasible, iterations)."""
    from biomech.inverse.static_optimization import SLACK_WEIGHT

    nm, na, m = f_start.size, T_free.shape[1], RF.shape[0]
    g_lo, g_hi = (f_start, f_start) if box_guess is None else box_guess
    f_lo, _ = tendon_force_for_activation(p, l_mt, v_mt, lb_a, c0, c1, g_lo, curves, rate)
    f_hi, _ = tendon_force_for_activation(p, l_mt, v_mt, ub_a, c0, c1, g_hi, curves, rate)
    f_hi = np.maximum(f_hi, f_lo)

    def act(f):
        return activation_for_tendon_force(p, l_mt, v_mt, f, c0, c1, curves)[0]

    ref = np.zeros_like(f_start) if a_prev is None else a_prev
    wr = 0.0 if a_prev is None else w_rate

    def cost(a_, u_):
        return float(w_act @ a_ ** 2 + wr * np.sum((a_ - ref) ** 2) + u_ @ u_)

    f = np.clip(f_start, f_lo, f_hi)
    u = np.zeros(na)
    a = act(f)
    current = np.inf
    feasible = False
    h = 1e-5
    it = 0
    for it in range(1, GN_MAX_ITER + 1):
        a_plus, a_minus = act(f + h), act(np.maximum(f - h, 0.0))
        g = (a_plus - a_minus) / (f + h - np.maximum(f - h, 0.0))
        g = np.where(np.abs(g) < 1e-6, 1e-6, g)
        curv = (a_plus - 2.0 * a + a_minus) / (h * h)
        # Newton on the separable cost w a^2 + wr (a - a_prev)^2: its second derivative in F is
        # 2 (w + wr) g^2 + 2 (w a + wr (a - a_prev)) a''; keep it convex
        slope = w_act * a + wr * (a - ref)
        hess = np.maximum((w_act + wr) * g * g + slope * np.where(f > h, curv, 0.0), 0.1 * (w_act + wr) * g * g)
        lo, hi = f_lo - f, f_hi - f
        # a(F) need not be monotone (the tendon velocity depends on F): keep the linearized
        # activation inside its bounds too, where that is reachable
        a_lo = np.where(g > 0, (lb_a - a) / g, (ub_a - a) / g)
        a_hi = np.where(g > 0, (ub_a - a) / g, (lb_a - a) / g)
        lo2, hi2 = np.maximum(lo, a_lo), np.minimum(hi, a_hi)
        ok_box = lo2 <= hi2
        lo, hi = np.where(ok_box, lo2, lo), np.where(ok_box, hi2, hi)
        P = np.diag(np.concatenate([2.0 * hess, np.full(na, 2.0)]))
        qv = np.concatenate([2.0 * slope * g, np.zeros(na)])
        A = np.hstack([RF, T_free])
        b = tau_free - RF @ f
        x = _solve(qpsolvers.Problem(P=P, q=qv, A=A, b=b, lb=np.concatenate([lo, lb_u]),
                                     ub=np.concatenate([hi, ub_u])), solver)
        if x is None:  # the muscles cannot meet the moments: least squares, flagged
            P = np.diag(np.concatenate([np.diag(P), np.full(m, 2.0 * SLACK_WEIGHT)]))
            x = _solve(qpsolvers.Problem(P=P, q=np.concatenate([qv, np.zeros(m)]), A=np.hstack([A, np.eye(m)]), b=b,
                                         lb=np.concatenate([lo, lb_u, np.full(m, -np.inf)]),
                                         ub=np.concatenate([hi, ub_u, np.full(m, np.inf)])), solver)
            if x is None:
                return a, f, u, False, it
            feasible = False
        else:
            feasible = True
        step, du = x[:nm], x[nm:nm + na] - u
        # backtracking: the first trial point re-establishes the equations; later ones must lower the cost
        alpha = 1.0
        while True:
            f_try = np.clip(f + alpha * step, f_lo, f_hi)
            u_try = u + alpha * du
            a_try = act(f_try)
            c_try = cost(a_try, u_try)
            out = float(np.maximum(a_try - ub_a, 0).sum() + np.maximum(lb_a - a_try, 0).sum())
            c_try += 1e3 * out  # bound violations are paid for in the line search
            if not np.isfinite(current) or c_try <= current + 1e-12 or alpha < 1e-4:
                break
            alpha *= 0.5
        small = (np.abs(a_try - a).max() < GN_TOL) or (abs(current - c_try) <= 1e-11 * (1.0 + c_try))
        if _TRACE:
            print(f"  it {it}: cost {c_try:.10f} alpha {alpha} step {np.abs(f_try - f).max():.2e}")
        f, u, a, current = f_try, u_try, a_try, c_try
        if small:
            break
    return a, f, u, feasible, it, (f_lo, f_hi)


def compliant_static_optimization(model, coordinates, external_loads=None, *, actuators=None, t0=None, t1=None,
                                  lowpass=None, tendon: str = "compliant", solver: str = "daqp", weights=None,
                                  reserves: float | None = None, curves: str = "native", lead_in: float = 0.05,
                                  simbody_compat: bool = False, activation_rate_weight: float = 0.0
                                  ) -> StaticOptimizationResult:
    """Static optimization with tendon dynamics (``tendon='compliant'`` or ``'fully-activated'``).

    Arguments as :func:`biomech.inverse.static_optimization.static_optimization`; ``lead_in``
    seconds of data before ``t0`` (where the file has them) let the tendon states settle and
    are not reported. ``activation_rate_weight`` (compliant only) adds
    ``weight * sum (a_k - a_{k-1})^2`` to each frame's cost: with rate-limited tendon forces a
    purely per-frame cost can buy one frame with a burst of activation, which no excitation
    can produce; 0 gives the plain per-frame optimum. The result's ``extras`` hold per-frame tendon force (N), fiber length
    (m) and velocity (m/s), active and passive fiber force along the tendon (N), and the
    excitations.
    """
    if model.muscles is None:
        raise DataError(f"model {model.name!r} has no muscles to optimize")
    if tendon not in ("compliant", "fully-activated"):
        raise DataError(f"tendon must be 'compliant' or 'fully-activated', got {tendon!r}")
    if solver not in qpsolvers.available_solvers:
        raise DataError(f"QP solver {solver!r} is not installed (available: {', '.join(qpsolvers.available_solvers)})")
    kin, tau, acts, geo, T, first = _prepare(model, coordinates, external_loads, actuators, reserves, t0, t1,
                                             lowpass, simbody_compat, lead_in)
    p = model.muscles.params
    nm, na, n = model.nm, acts.n, kin.time.size
    free = free_coordinates(model)
    w_act = _weights(model, weights)
    f0 = np.asarray(p.max_isometric_force, float)
    lb_a, ub_a = np.asarray(p.min_control, float), np.asarray(p.max_control, float)
    lb_u, ub_u = acts.bounds
    act = np.zeros((n, nm))
    ctl = np.zeros((n, na))
    force_n = np.zeros((n, nm))
    status = np.empty(n, dtype=object)
    viol = np.zeros(n)
    cost = np.zeros(n)
    dts = np.zeros(n)
    fiber_len = np.zeros((n, nm))
    fiber_vel = np.zeros((n, nm))
    active_f = np.zeros((n, nm))
    passive_f = np.zeros((n, nm))
    iters = np.zeros(n, dtype=int)
    wts = np.concatenate([w_act, np.ones(na)])

    if tendon == "fully-activated":
        tic = _time.perf_counter()
        fmax = integrate_fully_activated(p, kin.time, geo.lengths, geo.speeds, curves)
        integ = _time.perf_counter() - tic
        _, fa = fully_activated_tendon(p, geo.lengths, geo.speeds, None, fmax, curves=curves)
        A_all, P_all = fa.active_force_at_full_activation, fa.passive_force
        for k in range(n):
            tic = _time.perf_counter()
            R = geo.moment_arms[k][:, free]
            A = np.hstack([R.T * A_all[k][None, :], T[k][free]])
            b = tau[k, free] - R.T @ P_all[k]
            lb = np.concatenate([lb_a, lb_u])
            ub = np.concatenate([ub_a, ub_u])
            x = _solve(build_frame_qp(A, b, lb, ub, wts), solver)
            st = "optimal"
            if x is None or np.abs(A @ x - b).max() > 1e-6 * (1 + np.abs(b).max()):
                x = _solve(build_frame_qp(A, b, lb, ub, wts, slack=True), solver)
                st = "least-squares"
            dts[k] = _time.perf_counter() - tic + integ / n
            if x is None:
                status[k], act[k], ctl[k], viol[k], cost[k] = "failed", np.nan, np.nan, np.nan, np.nan
                continue
            x = x[: nm + na]
            act[k], ctl[k] = x[:nm], x[nm:]
            status[k], viol[k], cost[k] = st, float(np.abs(A @ x - b).max()), float(wts @ x ** 2)
        full = fa.at_full_activation
        fiber_len, fiber_vel = full.fiber_length, full.fiber_velocity
        active_f = act * A_all
        passive_f = P_all + 0 * act
        muscle_force = active_f + passive_f
        force_n = muscle_force / f0
        extras_state = {"fully_activated_tendon_force": fmax * f0}
    else:
        # first tendon state: rigid-tendon activations at the first frame, then equilibrium
        r0 = rigid_tendon(p, geo.lengths[0], geo.speeds[0], np.ones(nm), curves=curves)
        a_first = _rigid_first_frame(model, p, geo, T, tau, free, wts, lb_a, ub_a, lb_u, ub_u, solver, curves, r0)
        f_prev = static_equilibrium_tendon_force(p, geo.lengths[0], a_first, formulation="compliant", curves=curves)
        dt_frames = np.diff(kin.time, prepend=kin.time[0] - (kin.time[1] - kin.time[0]))
        history: list = []  # tendon states of the previous frames (the first frame is quasi-static)
        rate = rate_function(p, curves)
        box = None
        for k in range(n):
            tic = _time.perf_counter()
            R = geo.moment_arms[k][:, free]
            RF = R.T * f0[None, :]
            c0, c1 = discretization(history[-2:], dt_frames[k])
            a, f, u, ok, it, box = _compliant_frame(p, geo.lengths[k], geo.speeds[k], RF, T[k][free], tau[k, free], c0,
                                                    c1, f_prev, w_act, lb_a, ub_a, lb_u, ub_u, solver, curves,
                                                    a_prev=act[k - 1] if k else None, w_rate=activation_rate_weight,
                                                    rate=rate, box_guess=box)
            _, kinm = activation_for_tendon_force(p, geo.lengths[k], geo.speeds[k], f, c0, c1, curves)
            dts[k] = _time.perf_counter() - tic
            iters[k] = it
            resid = RF @ f + T[k][free] @ u - tau[k, free]
            viol[k] = float(np.abs(resid).max())
            status[k] = "optimal" if ok and it < GN_MAX_ITER and viol[k] < 1e-6 * (1 + np.abs(tau[k, free]).max()) \
                else "least-squares"
            act[k], ctl[k], force_n[k] = a, u, f
            cost[k] = float(w_act @ a ** 2 + u @ u)
            fiber_len[k], fiber_vel[k] = kinm["fiber_length"], kinm["fiber_velocity"]
            passive_f[k] = f0 * kinm["fpe"] * kinm["cos_pennation"]
            active_f[k] = f0 * force_n[k] - passive_f[k]
            f_prev = f
            history.append(f)
        muscle_force = f0 * force_n
        extras_state = {}

    # excitations by inverting the activation dynamics (backward differences)
    adot = np.zeros_like(act)
    adot[1:] = np.diff(act, axis=0) / np.diff(kin.time)[:, None]
    adot[0] = adot[1] if n > 1 else 0.0
    exc = excitation_from_activation(p, np.clip(act, 1e-4, 1.0), adot)
    exc_out = (exc < -1e-6) | (exc > 1 + 1e-6)

    keep = slice(first, None)
    status = status[keep].astype(str)
    if np.any(status == "failed"):
        warnings.warn(f"{tendon} static optimization: the QP solver failed on {int(np.sum(status == 'failed'))} "
                      "frame(s); they are NaN and flagged 'failed'", stacklevel=2)
    res = StaticOptimizationResult(
        time=kin.time[keep], muscle_names=list(model.muscles.names), actuator_names=acts.names,
        activation=act[keep], muscle_force=muscle_force[keep], controls=ctl[keep],
        actuator_force=(ctl * acts.optimal_force[None, :])[keep] if na else ctl[keep],
        status=status, violation=viol[keep], cost=cost[keep], solve_time=dts[keep], solver=solver,
        tendon=tendon, passive="include",
        extras={"tau_id": tau[keep], "coord_names": model.coord_names, "free": free,
                "tendon_force": muscle_force[keep], "fiber_length": fiber_len[keep],
                "fiber_velocity": fiber_vel[keep], "active_fiber_force": active_f[keep],
                "passive_fiber_force": passive_f[keep], "excitation": exc[keep],
                "excitation_out_of_range": exc_out[keep], "gauss_newton_iterations": iters[keep],
                "mtu_length": geo.lengths[keep], "mtu_speed": geo.speeds[keep],
                "moment_arms": geo.moment_arms[keep], "actuator_columns": T[keep],
                **{k: v[keep] for k, v in extras_state.items()}})
    return res


def _rigid_first_frame(model, p, geo, T, tau, free, wts, lb_a, ub_a, lb_u, ub_u, solver, curves, r0):
    """Rigid-tendon activations of the first frame (with passive force), to start the tendon state."""
    f_act = np.asarray(p.max_isometric_force, float) * r0.active_force_length_multiplier * \
        r0.force_velocity_multiplier * r0.cos_pennation
    f_pas = r0.passive_fiber_force * r0.cos_pennation
    R = geo.moment_arms[0][:, free]
    A = np.hstack([R.T * f_act[None, :], T[0][free]])
    b = tau[0, free] - R.T @ f_pas
    lb, ub = np.concatenate([lb_a, lb_u]), np.concatenate([ub_a, ub_u])
    x = _solve(build_frame_qp(A, b, lb, ub, wts), solver)
    if x is None:
        x = _solve(build_frame_qp(A, b, lb, ub, wts, slack=True), solver)
    if x is None:
        return np.full(model.nm, 0.05)
    return np.clip(x[: model.nm], 0.01, 1.0)
