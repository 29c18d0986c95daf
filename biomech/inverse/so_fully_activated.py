"""Static optimization with the fully activated tendon state (the thesis this project grew from).

The fully activated tendon force ``Fmax`` of every muscle is integrated along the whole trial at
full activation (stiff BDF integrator, diagonal Jacobian, from static equilibrium at the first
frame). At each frame it gives the maximum active force ``A`` and the passive force ``P`` along
the tendon with tendon compliance, so the tendon force ``a A + P`` is linear in activation and
the frame is the rigid-tendon QP with ``A``, ``P``. Excitations follow by inverting the
activation dynamics (backward differences of the activations); frames where the needed
excitation leaves [0, 1] are flagged in the details.
"""
from __future__ import annotations

import time as _time
import warnings

import numpy as np
from scipy import sparse
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from biomech.errors import SolverError
from biomech.inverse.so_frames import (build_frame_qp, check_tendon_options, frames_with_lead_in, solve_or_none,
                                       tendon_bounds, tendon_result, tracking_terms)
from biomech.inverse.so_result import FullyActivatedDetails, StaticOptimizationResult
from biomech.inverse.so_tendon_dynamics import fully_activated_rate
from biomech.muscle.activation import excitation_from_activation
from biomech.muscle.fast_compliant import CompliantDerivative
from biomech.muscle.tendon import fully_activated_tendon, static_equilibrium_tendon_force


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
    # a failed integration loses the frames up to the next one, not the trial: the state
    # restarts from static equilibrium there, and the lost frames are NaN (the caller flags them)
    start = 0
    while start < np.size(time) - 1:
        y0 = out[start, elastic] if start == 0 else static_equilibrium_tendon_force(
            sub, lengths[start][elastic], 1.0, formulation="fully-activated", curves=curves)
        try:
            with np.errstate(all="ignore"):
                sol = solve_ivp(rhs, (time[start], time[-1]), y0, method="BDF", t_eval=time[start:], rtol=rtol,
                                atol=atol, jac_sparsity=sparse.eye(n_el, format="csc"))
            done = sol.y.shape[1] if sol.success else max(sol.y.shape[1] - 1, 0)
            message = sol.message
        except (RuntimeError, ValueError, SolverError) as exc:  # e.g. a singular Newton matrix
            sol, done, message = None, 0, str(exc)
        if done:
            out[start:start + done, elastic] = sol.y[:, :done].T
        if sol is not None and sol.success:
            break
        when = time[start + done - 1] if done else time[start]
        warnings.warn(f"fully-activated tendon integration failed after t = {when:.4f} s ({message}); "
                      "restarted from static equilibrium at the next frame", stacklevel=2)
        out[start + done, :] = np.nan
        start += done + 1
    if start == np.size(time) - 1 and start > 0 and np.all(np.isnan(out[start - 1])):
        out[start, elastic] = static_equilibrium_tendon_force(sub, lengths[start][elastic], 1.0,
                                                              formulation="fully-activated", curves=curves)
    return out



def fully_activated_static_optimization(model, coordinates, external_loads=None, *, actuators=None, t0=None,
                                        t1=None, lowpass=None, solver: str = "daqp", weights=None,
                                        reserves: float | None = None, curves: str = "native",
                                        lead_in: float = 0.05, simbody_compat: bool = False,
                                        activation_rate_weight: float = 0.0,
                                        substeps: int = 1, tracking=None, tracking_weight: float = 1.0,
                                        allow_extra_columns: bool = False) -> StaticOptimizationResult:
    """Static optimization with the fully activated tendon state (``tendon='fully-activated'``).

    Arguments as :func:`biomech.inverse.so_compliant.compliant_static_optimization` (objects:
    a Table, an ExternalLoads, an ActuatorSet); ``activation_rate_weight`` and ``substeps`` are
    accepted for a common signature and not used; ``tracking``, ``tracking_weight``: EMG-informed
    cost as in :func:`biomech.inverse.so_rigid.rigid_static_optimization`. ``details``:
    :class:`FullyActivatedDetails`.
    """
    check_tendon_options(model, substeps, solver)
    frames = frames_with_lead_in(model, coordinates, external_loads, actuators, reserves, t0, t1, lowpass,
                                 simbody_compat, lead_in, allow_extra_columns)
    kin, tau, acts, geo, T, first = frames
    p = model.muscles.params
    nm, na, n = model.nm, acts.n, kin.time.size
    free, w_act, f0, (lb_a, ub_a), (lb_u, ub_u) = tendon_bounds(model, acts, weights)
    act = np.zeros((n, nm))
    ctl = np.zeros((n, na))
    status = np.empty(n, dtype=object)
    viol = np.zeros(n)
    cost = np.zeros(n)
    dts = np.zeros(n)
    iters = np.zeros(n, dtype=int)
    wts = np.concatenate([w_act, np.ones(na)])

    tic = _time.perf_counter()
    fmax = integrate_fully_activated(p, kin.time, geo.lengths, geo.speeds, curves)
    integ = _time.perf_counter() - tic
    lost = ~np.all(np.isfinite(fmax), axis=1)
    _, fa = fully_activated_tendon(p, geo.lengths, geo.speeds, None, np.where(lost[:, None], 0.0, fmax),
                                   curves=curves)
    A_all, P_all = fa.active_force_at_full_activation, fa.passive_force
    targets, w_track = tracking_terms(tracking, tracking_weight, kin.time, nm, na)
    for k in range(n):
        tic = _time.perf_counter()
        if lost[k]:  # the tendon integration failed over this frame
            status[k], act[k], ctl[k], viol[k], cost[k] = "failed", np.nan, np.nan, np.nan, np.nan
            continue
        R = geo.moment_arms[k][:, free]
        A = np.hstack([R.T * A_all[k][None, :], T[k][free]])
        b = tau[k, free] - R.T @ P_all[k]
        lb = np.concatenate([lb_a, lb_u])
        ub = np.concatenate([ub_a, ub_u])
        wk, lin = (wts, None) if targets is None else (wts + w_track[k], -2.0 * w_track[k] * targets[k])
        x = solve_or_none(build_frame_qp(A, b, lb, ub, wk, linear=lin), solver)
        st = "optimal"
        if x is None or np.abs(A @ x - b).max() > 1e-6 * (1 + np.abs(b).max()):
            x = solve_or_none(build_frame_qp(A, b, lb, ub, wk, slack=True, linear=lin), solver)
            st = "least-squares"
        dts[k] = _time.perf_counter() - tic + integ / n
        if x is None:
            status[k], act[k], ctl[k], viol[k], cost[k] = "failed", np.nan, np.nan, np.nan, np.nan
            continue
        x = x[: nm + na]
        act[k], ctl[k] = x[:nm], x[nm:]
        status[k], viol[k], cost[k] = st, float(np.abs(A @ x - b).max()), float(wts @ x ** 2)
    full = fa.at_full_activation
    active_f = act * A_all
    passive_f = P_all + 0 * act
    muscle_force = active_f + passive_f
    # excitations by inverting the activation dynamics (backward differences)
    adot = np.zeros_like(act)
    adot[1:] = np.diff(act, axis=0) / np.diff(kin.time)[:, None]
    adot[0] = adot[1] if n > 1 else 0.0
    exc = excitation_from_activation(p, np.clip(act, 1e-4, 1.0), adot)
    exc_out = (exc < -1e-6) | (exc > 1 + 1e-6)
    per_frame = dict(activation=act, controls=ctl, muscle_force=muscle_force, status=status, violation=viol,
                     cost=cost, solve_time=dts, fiber_length=full.fiber_length, fiber_velocity=full.fiber_velocity,
                     active_fiber_force=active_f, passive_fiber_force=passive_f, excitation=exc,
                     excitation_out_of_range=exc_out, gauss_newton_iterations=iters)
    return tendon_result(model, "fully-activated", solver, frames, per_frame, FullyActivatedDetails,
                         fully_activated_tendon_force=(fmax * f0)[first:],
                         flag_reason=np.where(lost, "fully activated tendon integration failed", "")[first:])
