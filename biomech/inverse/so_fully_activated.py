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

import numpy as np
from scipy import sparse
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicHermiteSpline

from biomech.errors import SolverError
from biomech.inverse.so_frames import (activation_weights, build_frame_qp, check_tendon_options, free_coordinates,
                                       frames_with_lead_in, solve_or_none, tendon_result)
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
    sol = solve_ivp(rhs, (time[0], time[-1]), out[0, elastic], method="BDF", t_eval=time, rtol=rtol, atol=atol,
                    jac_sparsity=sparse.eye(n_el, format="csc"))
    if not sol.success:
        raise SolverError(f"fully-activated tendon integration failed: {sol.message}", time=float(sol.t[-1]))
    out[:, elastic] = sol.y.T
    return out



def fully_activated_static_optimization(model, coordinates, external_loads=None, *, actuators=None, t0=None,
                                        t1=None, lowpass=None, solver: str = "daqp", weights=None,
                                        reserves: float | None = None, curves: str = "native",
                                        lead_in: float = 0.05, simbody_compat: bool = False,
                                        activation_rate_weight: float = 0.0,
                                        substeps: int = 1) -> StaticOptimizationResult:
    """Static optimization with the fully activated tendon state (``tendon='fully-activated'``).

    Arguments as :func:`biomech.inverse.so_compliant.compliant_static_optimization` (objects:
    a Table, an ExternalLoads, an ActuatorSet); ``activation_rate_weight`` and ``substeps`` are
    accepted for a common signature and not used. ``details``: :class:`FullyActivatedDetails`.
    """
    check_tendon_options(model, substeps, solver)
    frames = frames_with_lead_in(model, coordinates, external_loads, actuators, reserves, t0, t1, lowpass,
                                 simbody_compat, lead_in)
    kin, tau, acts, geo, T, first = frames
    p = model.muscles.params
    nm, na, n = model.nm, acts.n, kin.time.size
    free = free_coordinates(model)
    w_act = activation_weights(model, weights)
    f0 = np.asarray(p.max_isometric_force, float)
    lb_a, ub_a = np.asarray(p.min_control, float), np.asarray(p.max_control, float)
    lb_u, ub_u = acts.bounds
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
    _, fa = fully_activated_tendon(p, geo.lengths, geo.speeds, None, fmax, curves=curves)
    A_all, P_all = fa.active_force_at_full_activation, fa.passive_force
    for k in range(n):
        tic = _time.perf_counter()
        R = geo.moment_arms[k][:, free]
        A = np.hstack([R.T * A_all[k][None, :], T[k][free]])
        b = tau[k, free] - R.T @ P_all[k]
        lb = np.concatenate([lb_a, lb_u])
        ub = np.concatenate([ub_a, ub_u])
        x = solve_or_none(build_frame_qp(A, b, lb, ub, wts), solver)
        st = "optimal"
        if x is None or np.abs(A @ x - b).max() > 1e-6 * (1 + np.abs(b).max()):
            x = solve_or_none(build_frame_qp(A, b, lb, ub, wts, slack=True), solver)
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
                         fully_activated_tendon_force=(fmax * f0)[first:])
