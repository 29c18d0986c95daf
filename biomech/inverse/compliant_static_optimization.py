"""Muscle redundancy with tendon dynamics, still one small QP per frame.

Two formulations, chosen by ``tendon=``:

``fully-activated`` (the thesis this project grew from)
    The fully activated tendon force ``Fmax`` of every muscle is integrated along the whole
    trial at full activation (stiff BDF integrator, diagonal Jacobian, from static
    equilibrium at the first frame). At each frame it gives the maximum active force ``A``
    and the passive force ``P`` along the tendon with tendon compliance, so the tendon force
    ``a A + P`` is linear in activation and the frame is the rigid-tendon QP with ``A``, ``P``.

``compliant`` (the standard elastic tendon, dynamically consistent)
    The unknowns of frame k are the normalized tendon forces ``F_k``. The tendon dynamics
    ``dF/dt = k_T (v_MT - v_M / cos a) / l_s`` are discretized per frame (quasi-static at the
    first frame, implicit Euler at the second, BDF2 after: :func:`discretization`), which gives
    the fiber velocity from ``F_k`` and the history; the fiber force balance then gives the
    activation ``a_i(F_k,i)``, one muscle at a time (:class:`ThelenActivation`: in closed form
    for Thelen muscles, the exact inverse of the muscle layer's dF/dt; otherwise
    :func:`activation_for_tendon_force`). Joint moments are linear in ``F_k``; the cost
    ``sum w a_i(F_i)^2`` is minimized by Newton steps (diagonal Hessian), each a QP of the rigid
    problem's size (see ``shared/notes/per_frame_compliant_qp.md``). The activation bounds of
    frame k are the activations first-order activation dynamics reach from ``a_{k-1}`` within
    the frame at excitation 0 and 1 (:func:`activation_reach`), as exact box bounds on F
    (:class:`_ForceBox`) and linearized. The excitations are the ones that, held over each
    frame, take the activation dynamics exactly from one frame's activation to the next
    (:func:`held_excitation`, :class:`HeldExcitation`): integrating the MTUs forward with them
    (:func:`biomech.muscle.simulate.simulate_mtu`) reproduces the solved activations and tendon
    forces. ``substeps`` > 1 discretizes m times per frame on interpolated kinematics (fast
    movements: running needs 2 at 60 Hz).

Excitations of ``fully-activated`` follow by inverting the activation dynamics (backward
differences of the activations); frames where the needed excitation leaves [0, 1] are flagged.
"""
from __future__ import annotations

import time as _time
import warnings

import numpy as np
import qpsolvers
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline, CubicSpline

from biomech.errors import DataError, SolverError
from biomech.inverse.static_optimization import (StaticOptimizationResult, _weights, build_frame_qp,
                                                 free_coordinates, prepare_frames, solve_frame_qp)
from biomech.muscle.activation import excitation_from_activation
from biomech.muscle.curves import get_curves
from biomech.muscle.geometry import fiber_length_from_along_tendon, pennation_angle
from biomech.muscle.tendon import (STIFFNESS_FLOOR_FORCE, active_force_length_floor, clamp_activation, fully_activated_tendon,
                                   rigid_tendon, static_equilibrium_tendon_force)
from biomech.io.storage import read_storage
from biomech.muscle.fast_compliant import CompliantDerivative
from biomech.inverse.static_optimization import SLACK_WEIGHT
from biomech.muscle.activation import activation_models
from biomech.muscle.tendon import compliant_tendon
from biomech.muscle import curves_thelen2003 as th
from biomech.muscle.geometry import minimum_fiber_length, pennation_minimum_fiber_length

#: Gauss–Newton settings of the compliant per-frame problem
_TRACE = False
GN_MAX_ITER = 25
GN_TOL = 1e-4  # on the activation change of a Newton step
GN_COST_TOL = 1e-6  # on the relative cost change of a Newton step
GN_TRUST_ACTIVATION = 0.3  # largest activation change per SQP step
MERIT_PENALTY = 1e3  # weight of the (relative) equality violation in the step acceptance


def _prepare(model, coordinates, external_loads, actuators, reserves, t0, t1, lowpass, simbody_compat, lead_in):
    """The frames of the trial with an optional lead-in before t0 (the returned frames include
    it; ``first`` is the index of the frame at or before t0)."""

    table = read_storage(coordinates) if not hasattr(coordinates, "labels") else coordinates
    start = table.time[0] if t0 is None else max(float(t0) - lead_in, float(table.time[0]))
    frames = prepare_frames(model, table, external_loads, actuators, reserves, start, t1, lowpass,
                            simbody_compat=simbody_compat)
    kin = frames.kinematics
    # the reported frames start where OpenSim's would: the last sample at or before t0
    first = 0 if t0 is None else max(int(np.searchsorted(kin.time, float(t0) + 1e-9, side="right")) - 1, 0)
    return kin, frames.tau, frames.actuators, frames.geometry, frames.actuator_columns, first


def _qp(P, q, A, b, lb, ub, solver):
    """min x'Px/2 + q'x s.t. A x = b, lb <= x <= ub: the solution, or None. DAQP is called
    directly (the same call qpsolvers makes, without rebuilding its problem each time: the
    per-frame Newton steps solve hundreds of these small QPs); other solvers via qpsolvers."""
    if solver != "daqp":
        return _solve(qpsolvers.Problem(P=P, q=q, A=A, b=b, lb=lb, ub=ub), solver)
    import daqp
    from ctypes import c_int

    nx, m = q.size, b.size
    bu = np.concatenate([ub, b])
    bl = np.concatenate([lb, b])
    sense = np.zeros(nx + m, dtype=c_int)
    sense[nx:] = 5  # equality rows
    x, _, flag, _ = daqp.solve(np.ascontiguousarray(P), np.ascontiguousarray(q), np.ascontiguousarray(A), bu, bl,
                               sense)
    if flag <= 0 or x is None or not np.all(np.isfinite(x)):
        return None
    return np.asarray(x)


def _solve(problem, solver):
    sol = solve_frame_qp(problem, solver)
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
    fl = np.maximum(fl, active_force_length_floor(c, p))
    with np.errstate(divide="ignore", invalid="ignore"):
        fv_req = (fmax / cos - fpe) / fl
    vn, _ = c.force_velocity_inverse(fv_req, p, np.ones_like(fmax))
    vn = np.where(clamped & (vn <= 0.0), 0.0, vn)
    rate = (v_mt - vn * vmax / cos) / (dl_df * lts)
    return np.where(lts / lopt <= 1.0, 0.0, rate)


def integrate_fully_activated(p, time, lengths, speeds, curves="native", rtol=1e-6, atol=1e-8):
    """Fmax(t) (n, nm): the fully activated normalized tendon force along the trial, from
    static equilibrium at the first frame; MTU length and speed follow the cubic Hermite
    interpolant of the frames' lengths and speeds. Each muscle's state depends only on itself:
    BDF gets the diagonal Jacobian pattern and finite-differences it in one extra right-hand
    side (scipy's step control; a fixed relative step of 1e-7 made the Newton iteration fail
    where the fiber crosses the kinks of its curves, on the running trial)."""
    path = CubicHermiteSpline(time, lengths, speeds, axis=0)
    dpath = path.derivative()
    f0 = static_equilibrium_tendon_force(p, lengths[0], 1.0, formulation="fully-activated", curves=curves)

    from scipy import sparse


    # rigid-tendon muscles (l_s <= l_opt) have no tendon dynamics: their state keeps its
    # first value and stays out of the ODE (a zero Jacobian column would let scipy's
    # finite-difference step grow without bound)
    elastic = np.asarray(p.tendon_slack_length, float) / np.asarray(p.optimal_fiber_length, float) > 1.0
    out = np.tile(np.asarray(f0, dtype=float), (np.size(time), 1))
    if not np.any(elastic):
        return out
    sub = p.select(elastic)
    if CompliantDerivative.supports(sub, curves):
        fast = CompliantDerivative(sub, curves)  # the fully activated state is the compliant one at a = 1
        ones = np.ones(int(elastic.sum()))

        def rhs(t, y):
            try:
                return fast(path(t)[elastic], dpath(t)[elastic], ones, y)
            except SolverError:  # a trial state the fiber cannot balance: the solver shrinks its step
                return np.full_like(y, np.nan)
    else:
        def rhs(t, y):
            return fully_activated_rate(sub, path(t)[elastic], dpath(t)[elastic], y, curves)

    n_el = int(elastic.sum())
    sol = solve_ivp(rhs, (time[0], time[-1]), out[0, elastic], method="BDF", t_eval=time, rtol=rtol, atol=atol,
                    jac_sparsity=sparse.eye(n_el, format="csc"))
    if not sol.success:
        raise SolverError(f"fully-activated tendon integration failed: {sol.message}", time=float(sol.t[-1]))
    out[:, elastic] = sol.y.T
    return out


# ------------------------------------------------------------------------ compliant
def compliant_rate(p, l_mt, v_mt, activation, force, curves="native"):
    """dF/dt (…, nm) of the compliant tendon (normalized tendon force state) at the given
    activation: :func:`biomech.muscle.tendon.compliant_tendon`'s derivative without its result
    object (muscles with fiber damping go through that function)."""
    if np.any(np.asarray(p.use_fiber_damping, dtype=bool)):
        return compliant_tendon(p, l_mt, v_mt, activation, force, curves=curves)[0]
    c = _curves(p, curves)
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    a = clamp_activation(p, activation)
    dl_df, l_m, clamped, cos, fl, fpe = _fiber_from_tendon_force(c, p, l_mt, force)
    fl = np.maximum(fl, active_force_length_floor(c, p))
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

    return _bracketed_newton(lambda f, h: (resid(f), resid(f + h)), np.asarray(guess, dtype=float))


def _bracketed_newton(resid_pair, guess):
    """Per-muscle roots F in [0, 3] of an increasing residual, by Newton steps with a
    finite-difference slope, kept inside the bracket the iterates establish (bisection where a
    step leaves it). ``resid_pair(f, h)`` -> (r(f), r(f + h)); a muscle whose residual at 0
    is already >= 0 has no root above zero and goes slack: F = 0 (a tendon that cannot shed
    its force fast enough). Returns (F, dr/dF), both shaped like ``guess``."""
    zeros = np.zeros_like(guess)
    slack = resid_pair(zeros, zeros)[0] >= 0
    lo, hi = zeros.copy(), np.full_like(guess, 3.0)
    f = np.where(slack, 0.0, np.clip(guess, 1e-6, 3.0))
    dr = np.ones_like(f)
    active = ~slack
    for _ in range(40):
        if not np.any(active):
            break
        h = 1e-7 * np.maximum(1.0, f)
        r, rh = resid_pair(f, h)
        dr = np.where(active, (rh - r) / h, dr)
        lo = np.where(r < 0, f, lo)
        hi = np.where(r > 0, f, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            fn = f - r / dr
        # (a bracket end is the current point once its residual has the sign: strict tests)
        bad = ~np.isfinite(fn) | (fn < lo) | (fn > hi)
        fn = np.where(bad, 0.5 * (lo + hi), fn)
        fn = np.where(active, fn, f)
        active = active & (np.abs(fn - f) > 1e-10 * np.maximum(1.0, f))
        f = fn
    return f, dr


class _ForceBox:
    """The box ``[F(a_lo), F(a_hi)]`` of one frame: the tendon forces that satisfy the
    discretized dynamics ``c0 F + c1 = dF/dt(F, a)`` at the lowest and the highest activation,
    by the safeguarded Newton of :func:`tendon_force_for_activation`, both ends and their
    finite-difference points in one call of the fused derivative (built on the muscle set
    repeated four times); other muscle sets go through that function."""

    def __init__(self, p, curves="native"):

        self.p, self.curves, self.nm = p, curves, p.n_muscles
        self.fast = None
        if CompliantDerivative.supports(p, curves):
            self.fast = CompliantDerivative(p.select(np.tile(np.arange(p.n_muscles), 4)), curves)
            self.rate = None
        else:
            self.rate = rate_function(p, curves)

    def __call__(self, l_mt, v_mt, a_lo, a_hi, c0, c1, guess_lo, guess_hi):
        if self.fast is None:
            lo, _ = tendon_force_for_activation(self.p, l_mt, v_mt, a_lo, c0, c1, guess_lo, self.curves, self.rate)
            hi, _ = tendon_force_for_activation(self.p, l_mt, v_mt, a_hi, c0, c1, guess_hi, self.curves, self.rate)
            return lo, hi
        nm = self.nm
        L, V = np.tile(l_mt, 4), np.tile(v_mt, 4)
        A = np.concatenate([np.broadcast_to(a_lo, (nm,)), np.broadcast_to(a_hi, (nm,))] * 2)
        C1 = np.tile(np.broadcast_to(c1, (nm,)), 2)

        def resid(f, h):  # residuals at f (2 nm) and f + h
            r = self.fast(L, V, A, np.concatenate([f, f + h]))
            return c0 * f + C1 - r[:2 * nm], c0 * (f + h) + C1 - r[2 * nm:]

        f, _ = _bracketed_newton(resid, np.concatenate([guess_lo, guess_hi]))
        return f[:nm], f[nm:]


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


def _compliant_frame(act_fn, box, A, tau_free, f_start, w_act, lb_a, ub_a, lb_u, ub_u, solver, a_prev=None,
                     w_rate=0.0, u_start=None):
    """One frame with the normalized tendon forces as unknowns (``per_frame_compliant_qp.md``).

    ``act_fn(F)``: the activation a(F) of every muscle (F of shape (..., nm), stacked rows are
    evaluated together); ``box = (f_lo, f_hi)``: the tendon forces the discretized dynamics
    reach at the lowest and the highest activation; ``A = [R^T F0, T]`` (m, nm + na). The joint
    equations are linear in F; the cost ``sum w a_i(F_i)^2 (+ w_rate (a - a_prev)^2) + u^2``
    is separable and minimized by Newton steps (diagonal Hessian, kept convex), each a QP of
    the rigid problem's size, with a backtracking line search on the cost plus the activation
    bound violation (every trial point keeps the equations exact). Returns
    (a, F, u, feasible, iterations)."""

    f_lo, f_hi = box
    nm, m = f_start.size, A.shape[0]
    na = A.shape[1] - nm
    ref = np.zeros(nm) if a_prev is None else a_prev
    wr = 0.0 if a_prev is None else w_rate
    wt = w_act + wr
    h = 1e-6

    def evaluate(f_):
        a3 = act_fn(np.stack([f_, f_ + h, np.maximum(f_ - h, 0.0)]))
        return a3

    def cost(a_, u_):
        out = float(np.maximum(a_ - ub_a, 0).sum() + np.maximum(lb_a - a_, 0).sum())
        return float(w_act @ a_ ** 2 + wr * np.sum((a_ - ref) ** 2) + u_ @ u_) + 1e3 * out

    f = np.clip(f_start, f_lo, f_hi)
    u = np.zeros(na) if u_start is None else np.asarray(u_start, float).copy()
    a3 = evaluate(f)
    a = a3[0]
    current = np.inf
    feasible = False
    P = np.zeros((nm + na, nm + na))
    diag = np.einsum("ii->i", P)
    diag[nm:] = 2.0
    qv = np.zeros(nm + na)
    lb = np.concatenate([f_lo, lb_u])
    ub = np.concatenate([f_hi, ub_u])
    it = 0
    for it in range(1, GN_MAX_ITER + 1):
        lo_f = np.maximum(f - h, 0.0)
        g = (a3[1] - a3[2]) / (f + h - lo_f)
        g = np.where(np.abs(g) < 1e-6, 1e-6, g)
        curv = np.where(f > h, (a3[1] - 2.0 * a + a3[2]) / (h * h), 0.0)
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
        x = _qp(P, qv, A, b, lb, ub, solver)
        if x is None:  # the muscles cannot meet the moments: least squares, flagged
            Ps = np.diag(np.concatenate([diag, np.full(m, 2.0 * SLACK_WEIGHT)]))
            x = _qp(Ps, np.concatenate([qv, np.zeros(m)]), np.hstack([A, np.eye(m)]), b,
                    np.concatenate([lb, np.full(m, -np.inf)]), np.concatenate([ub, np.full(m, np.inf)]), solver)
            if x is None:
                return a, f, u, False, it
            feasible = False
        else:
            feasible = True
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
        if _TRACE:
            print(f"  it {it}: cost {c_try:.10f} alpha {alpha} step {np.abs(f_try - f).max():.2e}")
        f, u, a, a3, current = f_try, u_try, a_try, a3_try, c_try
        if small:
            break
    return a, f, u, feasible, it


def compliant_static_optimization(model, coordinates, external_loads=None, *, actuators=None, t0=None, t1=None,
                                  lowpass=None, tendon: str = "compliant", solver: str = "daqp", weights=None,
                                  reserves: float | None = None, curves: str = "native", lead_in: float = 0.05,
                                  simbody_compat: bool = False, activation_rate_weight: float = 0.0,
                                  substeps: int = 1) -> StaticOptimizationResult:
    """Static optimization with tendon dynamics (``tendon='compliant'`` or ``'fully-activated'``).

    Arguments as :func:`biomech.inverse.static_optimization.static_optimization`; ``lead_in``
    seconds of data before ``t0`` (where the file has them) let the tendon states settle and
    are not reported. ``activation_rate_weight`` (compliant only) adds
    ``weight * sum (a_k - a_{k-1})^2`` to each frame's cost: with rate-limited tendon forces a
    purely per-frame cost can buy one frame with a burst of activation, which no excitation
    can produce; 0 gives the plain per-frame optimum. ``substeps`` (compliant only): the tendon
    and activation dynamics are discretized that many times per frame, on the cubic Hermite
    interpolant of the MTU lengths and speeds and cubic splines of moment arms, actuator columns
    and moments (1: at the frames; running at 60 Hz needs 2 to stay within 2% of F0). The
    result's ``extras`` hold per-frame tendon force (N), fiber length (m) and velocity (m/s),
    active and passive fiber force along the tendon (N), the excitations (compliant: the value
    held over the frame's last sub-interval), ``excitation_out_of_range`` (n, nm) and, for
    compliant, ``held_excitation`` (a :class:`HeldExcitation` over every sub-interval, to drive
    :func:`biomech.muscle.simulate.simulate_mtu`) and ``substeps``.
    """
    if model.muscles is None:
        raise DataError(f"model {model.name!r} has no muscles to optimize")
    if model.spec.constraints:  # rigid SO projects its equations (static_optimization.constraint_reduction)
        raise DataError(f"model {model.name!r} has body constraints ({', '.join(c.name for c in model.spec.constraints)}), "
                        "which the compliant and fully-activated formulations do not support yet")
    if tendon not in ("compliant", "fully-activated"):
        raise DataError(f"tendon must be 'compliant' or 'fully-activated', got {tendon!r}")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise DataError(f"substeps must be a positive integer, got {substeps!r}")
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
        extras_hold = {}
    else:
        # first tendon state: rigid-tendon activations at the first frame, then equilibrium
        r0 = rigid_tendon(p, geo.lengths[0], geo.speeds[0], np.ones(nm), curves=curves)
        a_first = _rigid_first_frame(model, p, geo, T, tau, free, wts, lb_a, ub_a, lb_u, ub_u, solver, curves, r0)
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
        sub = _compliant_trial(p, ts, L, V, MA, TAU, TT, f_prev, w_act, lb_a, ub_a, lb_u, ub_u, solver, curves,
                               activation_rate_weight)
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
        # the excitation of frame k is held over its last sub-interval; the full hold is in extras
        exc_sub_all = sub[10]
        held = HeldExcitation(ts, exc_sub_all)
        exc = exc_sub
        out_sub = (exc_sub_all < -1e-6) | (exc_sub_all > 1 + 1e-6)
        extras_state = {}
        extras_hold = {"held_excitation": held, "substeps": m}

    if tendon == "compliant":
        # any sub-interval of (t_{k-1}, t_k] whose held excitation leaves [0, 1] flags frame k
        exc_out = np.zeros_like(exc, dtype=bool)
        exc_out[0] = out_sub[0]
        if n > 1:
            exc_out[1:] = out_sub[1:].reshape(n - 1, m, nm).any(axis=1)
    else:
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
                **{k: v[keep] for k, v in extras_state.items()}, **extras_hold})
    return res


def _compliant_trial(p, ts, L, V, MA, TAU, TT, f_prev, w_act, lb_a, ub_a, lb_u, ub_u, solver, curves, w_rate):
    """The compliant per-frame problems along (sub-)frames ``ts`` (N,): MTU lengths L and speeds
    V (N, nm), moment arms MA (N, nm, m) and actuator columns TT (N, m, na) on the free
    coordinates, moments TAU (N, m); ``f_prev``: the tendon state at the first frame. Returns
    per-frame arrays (activation, controls, normalized tendon force, status, violation,
    iterations, cost, fiber length, fiber velocity, passive force along the tendon, held
    excitation, time)."""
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
    force_box = _ForceBox(p, curves)
    fused = ThelenActivation(p) if ThelenActivation.supports(p, curves) else None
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
        boxes.append((f_lo, f_hi))
        box = (f_lo, np.maximum(f_hi, f_lo))
        if fused is not None:
            act_fn = fused.frame(l_k, v_k, c0, c1)
        else:
            def act_fn(F, l_k=l_k, v_k=v_k, c0=c0, c1=c1):
                return activation_for_tendon_force(p, l_k, v_k, F, c0, c1, curves)[0]
        # start from the forces extrapolated linearly from the last two frames
        f_start = 2.0 * history[-1] - history[-2] if len(history) > 1 else f_prev
        a, f, u, ok, it = _compliant_frame(act_fn, box, A_k, TAU[k], f_start, w_act, lb_k, ub_k, lb_u, ub_u,
                                           solver, a_prev=act[k - 1] if k else None, w_rate=w_rate, u_start=u_prev)
        if fused is not None:
            l_m, cos, _, fpe, vn = fused.fiber(f)
            v_m = vn * fused.vmax
        else:
            _, kinm = activation_for_tendon_force(p, l_k, v_k, f, c0, c1, curves)
            l_m, cos, fpe, v_m = kinm["fiber_length"], kinm["cos_pennation"], kinm["fpe"], kinm["fiber_velocity"]
        dts[k] = _time.perf_counter() - tic
        iters[k] = it
        resid = A_k[:, :nm] @ f + A_k[:, nm:] @ u - TAU[k]
        viol[k] = float(np.abs(resid).max())
        status[k] = "optimal" if ok and it < GN_MAX_ITER and viol[k] < 1e-6 * (1 + np.abs(TAU[k]).max()) \
            else "least-squares"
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


# ------------------------------------------------------------------------ fused a(F), Thelen
class ThelenActivation:
    """Activation from normalized tendon force for Thelen2003 muscles (undamped), fused.

    ``ev = ThelenActivation(p)``; ``ev.frame(l_mt, v_mt, c0, c1)`` fixes the frame (MTU length m,
    speed m/s, the discretization ``dF/dt = c0 F + c1`` of :func:`discretization`); then
    ``ev(F)`` with F of shape (..., nm) returns the activation (..., nm) at which
    :func:`biomech.muscle.tendon.compliant_tendon`'s dF/dt equals ``c0 F + c1``. The fiber
    velocity follows from the tendon velocity, and ``a f_L f_V(v, a) = F / cos - f_PE`` with
    Thelen's activation-dependent f_V(v, a) = FV(v / (0.25 + 0.75 a)) is a quadratic in a on each
    branch of FV (concentric, eccentric, linear eccentric extrapolation), solved in closed form.
    Outside [minimum_activation, 1] the muscle layer clamps the activation inside f_V; there the
    value continues as ``target / (f_L f_V(v, clamped a))``, as
    :func:`activation_for_tendon_force`. Equal to that function where its fixed-point iteration
    converges; tested against the muscle layer's dF/dt (identity)."""

    def __init__(self, p):
        f = lambda name: np.asarray(getattr(p, name), dtype=float)  # noqa: E731

        self.nm = p.n_muscles
        self.lts, self.lopt = f("tendon_slack_length"), f("optimal_fiber_length")
        self.vmax = f("max_contraction_velocity") * self.lopt
        self.etoe, self.klin = th._tendon_constants(p)
        self.A = th.FTOE / (np.exp(th.KTOE) - 1.0)
        self.toe = self.etoe / th.KTOE
        self.FTOE = th.FTOE
        self.w = f("fiber_width")
        mx = f("maximum_pennation_angle")
        self.mx = np.where(np.isfinite(mx), mx, np.pi / 2)
        self.sin_mx, self.cos_mx = np.sin(self.mx), np.cos(self.mx)
        self.lmin_pen = pennation_minimum_fiber_length(p)
        self.lmin_at = np.where(np.isfinite(mx), self.lmin_pen * np.cos(self.mx), -np.inf)
        self.lmin = minimum_fiber_length(p)
        self.pennated = f("pennation_at_optimal") > float(np.finfo(float).eps)
        self.ka = f("KshapeActive")
        self.kpe_e0 = f("KshapePassive") / f("FmaxMuscleStrain")
        self.den_pe = np.expm1(f("KshapePassive"))
        self.af, self.flen, self.c, self.f0, self.w0, self.s_ecc, self.s_con = th._fv_constants(p)
        self.g = self.f0 - self.w0 / self.s_ecc
        self.amin = np.nan_to_num(f("minimum_activation"), nan=0.0)
        self.k_amin = 0.25 + 0.75 * self.amin
        self.fs = STIFFNESS_FLOOR_FORCE

    @staticmethod
    def supports(p, curves="native") -> bool:
        fam = np.asarray(p.family)
        return (isinstance(curves, str) and curves in ("native", "thelen2003") and p.n_muscles > 0
                and bool(np.all(fam == "thelen2003")) and not np.any(np.asarray(p.use_fiber_damping, bool)))

    def frame(self, l_mt, v_mt, c0, c1):
        self.l_mt, self.v_mt = np.asarray(l_mt, float), np.asarray(v_mt, float)
        self.c0, self.c1 = float(c0), np.asarray(c1, float)
        return self

    def fiber(self, F):
        """Fiber length (m), cos pennation, f_L, f_PE and normalized fiber velocity at force F."""
        Fp = np.maximum(F, 0.0)
        x = np.where(F > self.FTOE, self.etoe + (F - self.FTOE) / self.klin, self.toe * np.log1p(Fp / self.A))
        Fs = np.maximum(F, self.fs)
        dl_df = np.where(Fs > self.FTOE, 1.0 / self.klin, self.toe / (Fs + self.A))
        lat = self.l_mt - self.lts * (1.0 + x)
        l = np.where(lat >= self.lmin_at, np.sqrt(self.w * self.w + lat * lat), self.lmin_pen)
        l = np.maximum(l, self.lmin)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = self.w / l
        free = (l > self.lmin_pen) & (s < self.sin_mx)
        cos = np.where(free, np.sqrt(np.maximum(1.0 - s * s, 0.0)), self.cos_mx)
        cos = np.where(self.pennated, cos, 1.0)
        ln = l / self.lopt - 1.0
        fl = np.exp(-ln * ln / self.ka)
        fpe = np.where(ln > 0.0, np.expm1(self.kpe_e0 * ln) / self.den_pe, 0.0)
        v_t = self.lts * dl_df * (self.c0 * F + self.c1)
        vn = cos * (self.v_mt - v_t) / self.vmax
        return l, cos, fl, fpe, vn

    def _fv(self, vn, k):
        """Thelen FV(v~ / k), floored at 1e-3 (as activation_for_tendon_force)."""
        w = vn / k
        with np.errstate(divide="ignore", invalid="ignore"):
            f = np.where(w <= -1.0, 0.0,
                         np.where(w <= 0.0, self.af * (1.0 + w) / (self.af - w),
                                  np.where(w < self.w0, (w * self.flen + self.c) / (self.c + w),
                                           self.f0 + (w - self.w0) / self.s_ecc)))
        return np.maximum(f, 1e-3)

    @staticmethod
    def _root(A2, B, C):
        """The positive root of A2 a^2 + B a + C (A2 > 0, C < 0), stably."""
        q = -0.5 * (B + np.copysign(np.sqrt(np.maximum(B * B - 4.0 * A2 * C, 0.0)), B))
        with np.errstate(divide="ignore", invalid="ignore"):
            return np.maximum(q / A2, C / q)

    def __call__(self, F):
        a, _ = self.activation(F)
        return a

    def activation(self, F):
        """(a, fiber) at normalized tendon force F (..., nm); fiber = (l_M, cos, f_L, f_PE, v~)."""
        fib = self.fiber(F)
        _, cos, fl, fpe, vn = fib
        T = (F / cos - fpe) / np.maximum(fl, 1e-6)        # required a f_V
        Tp = np.maximum(T, 1e-12)
        af, c, g, vs = self.af, self.c, self.g, vn / self.s_ecc
        con = self._root(0.75 * af, af * (0.25 + vn - 0.75 * Tp), Tp * (vn - 0.25 * af))
        ecc = self._root(0.75 * c, vn * self.flen + 0.25 * c - 0.75 * c * Tp, -Tp * (0.25 * c + vn))
        ext = self._root(0.75 * g, 0.25 * g + vs - 0.75 * Tp, -0.25 * Tp)
        ecc = np.where(vn < self.w0 * (0.25 + 0.75 * ecc), ecc, ext)
        a = np.where(vn <= 0.0, con, ecc)
        # outside [a_min, 1] f_V takes the clamped activation (the muscle layer's clamp)
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = T / self._fv(vn, self.k_amin)
            hi = T / self._fv(vn, 1.0)
        a = np.where(a < self.amin, lo, np.where(a > 1.0, hi, a))
        # passive force above the tendon force (T <= 0): Thelen's linear extrapolation below
        # f_V = 0, v~ = k (s_con T / a - 1), a quadratic with two positive roots; the larger
        # one continues the concentric branch at T = 0 (its vertex where there is no root)
        sT = self.s_con * np.minimum(T, 0.0)
        B = vn + 0.25 - 0.75 * sT
        disc = B * B + 0.75 * sT
        neg = (-B + np.sqrt(np.maximum(disc, 0.0))) / 1.5
        a = np.where(T > 0.0, a, neg)
        return a, fib


# ------------------------------------------------------------------------ activation dynamics
class HeldExcitation:
    """The excitations of a compliant static-optimization result as a function of time: the
    value of frame k held over (t_{k-1}, t_k] (a zero-order hold ending at each frame, the
    input under which :func:`activation_reach` and :func:`held_excitation` are exact); before
    the first frame its value. ``HeldExcitation(time (n,), excitation (n, nm))(t)`` -> (nm,),
    to pass to :func:`biomech.muscle.simulate.simulate_mtu` as ``excitation``."""

    def __init__(self, time, excitation):
        self.time = np.asarray(time, dtype=float)
        self.values = np.asarray(excitation, dtype=float)
        if self.time.ndim != 1 or self.values.shape[:1] != self.time.shape:
            raise DataError(f"HeldExcitation: time {self.time.shape} and excitation {self.values.shape} "
                            "must have the same number of frames")

    def __call__(self, t):
        k = int(np.searchsorted(self.time, float(t), side="left"))
        return self.values[min(k, self.time.size - 1)]


def _first_order_mask(p):
    """Muscles with OpenSim's first-order activation dynamics (nm,) bool. (Not cached: a
    module-level cache of parameter sets would keep every model of a batch alive.)"""
    return activation_models(p, "native") == "first_order"


def activation_reach(p, a_prev, dt):
    """The activations (nm,) first-order activation dynamics reach after ``dt`` s from
    ``a_prev`` under a constant excitation of 0 and of 1 (OpenSim's first-order model,
    tau = tau_a (0.5 + 1.5 a) rising, tau_d / (0.5 + 1.5 a) falling; exact solutions: closed
    form falling, Newton on the implicit solution rising). Muscles of other activation models
    get (-inf, inf)."""
    a0 = np.clip(np.asarray(a_prev, float), 1e-9, 1.0 - 1e-12)
    ta = np.asarray(p.activation_time_constant, float)
    td = np.asarray(p.deactivation_time_constant, float)
    # falling at u = 0: ln(a0 / a1) + ln((0.5 + 1.5 a1)/(0.5 + 1.5 a0)) = 0.5 dt / td
    M = np.exp(0.5 * dt / td) * (0.5 + 1.5 * a0) / a0
    low = 0.5 / (M - 1.5)
    # rising at u = 1: 2 ln((1 - a0)/(1 - a1)) - 1.5 (a1 - a0) = dt / ta (increasing, convex in a1)
    target = dt / ta
    a1 = a0.copy()
    for _ in range(30):
        r = 2.0 * np.log((1.0 - a0) / (1.0 - a1)) - 1.5 * (a1 - a0) - target
        step = r / (2.0 / (1.0 - a1) - 1.5)
        a1 = np.minimum(a1 - step, 1.0 - 0.5 * (1.0 - a1))
        if np.abs(step).max() < 1e-13:
            break
    fo = _first_order_mask(p)
    return np.where(fo, low, -np.inf), np.where(fo, a1, np.inf)


def held_excitation(p, a_prev, a, dt):
    """Excitations u (..., nm) that, held constant over ``dt`` (s, scalar or (...,)), take
    first-order activation dynamics from ``a_prev`` to ``a`` exactly (bisection on the exact
    solutions; see :func:`activation_reach`). Muscles of other activation models: the
    backward-difference inversion of :func:`biomech.muscle.activation.excitation_from_activation`."""
    a0 = np.asarray(a_prev, float)
    a1 = np.asarray(a, float)
    dt = np.asarray(dt, float)
    if dt.ndim:
        dt = dt[..., None]
    ta = np.asarray(p.activation_time_constant, float)
    td = np.asarray(p.deactivation_time_constant, float)
    rising = a1 > a0
    # rising (u > a1): (0.5 + 1.5 u) ln((u - a0)/(u - a1)) - 1.5 (a1 - a0) = dt / ta, decreasing in u
    # falling (u < a1): [ln((a0 - u)/(a1 - u)) + ln((0.5 + 1.5 a1)/(0.5 + 1.5 a0))]/(0.5 + 1.5 u) = dt / td
    span = np.abs(a1 - a0)
    lo = np.where(rising, a1, a1 - 50.0 - span)
    hi = np.where(rising, a1 + 50.0 + span, a1)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(64):
            u = 0.5 * (lo + hi)
            up = (0.5 + 1.5 * u) * np.log((u - a0) / (u - a1)) - 1.5 * (a1 - a0) - dt / ta
            down = (np.log((a0 - u) / (a1 - u)) + np.log((0.5 + 1.5 * a1) / (0.5 + 1.5 * a0))) \
                / (0.5 + 1.5 * u) - dt / td
            # both residuals fall as u moves away from a1: too close to a1 -> move away
            away = np.where(rising, up > 0, down > 0)
            lo = np.where(rising & away, u, np.where(~rising & ~away, u, lo))
            hi = np.where(rising & ~away, u, np.where(~rising & away, u, hi))
    u = np.where(span < 1e-13, a1, 0.5 * (lo + hi))
    fo = _first_order_mask(p)
    if not np.all(fo):
        other = excitation_from_activation(p, a1, (a1 - a0) / dt)
        u = np.where(fo, u, other)
    return u
