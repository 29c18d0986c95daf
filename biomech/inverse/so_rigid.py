"""Static optimization with rigid tendons: one small QP per frame (OpenSim's StaticOptimization).

Unknowns ``x = [a (nm), u (na)]``: muscle activations and actuator controls. Each frame:

    minimize   sum_i w_i a_i^2 + sum_k u_k^2
    subject to sum_i R_ji F_i a_i + sum_k T_jk u_k = tau_ID,j - tau_passive,j   (free coordinates j)
               lb <= x <= ub

``F_i`` is the force at full activation (OpenSim's ``calcInextensibleTendonActiveFiberForce(s, 1)``),
``T`` the actuators' generalized forces at unit control. With ``passive='exclude'`` this is
exactly OpenSim's StaticOptimization with ``activation_exponent = 2`` (OpenSim solves it with
IPOPT to 1e-4; a QP solves it exactly). A frame the muscles cannot satisfy is solved in the
least-squares sense (slack on the equalities, heavily weighted) and flagged with its violation;
no frame is ever replaced by another frame's answer.
"""
from __future__ import annotations

import time as _time
import warnings

import numpy as np
import qpsolvers

from biomech.errors import DataError
from biomech.model.actuators import model_actuators as actuators_of_model
from biomech.inverse.so_frames import (activation_weights, build_frame_qp, constraint_reduction,
                                       coordinate_reduction, free_coordinates, prepare_frames, solve_frame_qp,
                                       tracking_terms)
from biomech.inverse.so_result import RigidDetails, StaticOptimizationResult
from biomech.muscle.rigid_tendon_forces import (rigid_tendon_active_force_at_full_activation,
                                                rigid_tendon_passive_force)


# Over 100 lines: argument checks and the frame loop of OpenSim's static optimization in one flow (the pieces are so_frames').
def rigid_static_optimization(model, coordinates, external_loads=None, *, actuators=None, t0=None, t1=None,
                              lowpass=None, passive: str = "exclude", solver: str = "daqp",
                              weights=None, reserves: float | None = None, simbody_compat: bool = False,
                              accelerations: str = "opensim", model_actuators: bool = True,
                              clamp: bool = True, tracking=None, tracking_weight: float = 1.0,
                              allow_extra_columns: bool = False) -> StaticOptimizationResult:
    """Static optimization of a trial with rigid tendons (OpenSim's StaticOptimization).

    ``coordinates``: a Table; ``external_loads``: an ExternalLoads or None; ``actuators``: an
    :class:`ActuatorSet` (reserves and residuals) or None; ``reserves``: add a CoordinateActuator
    of this optimal force on every free coordinate. ``passive``: 'exclude' (OpenSim) or
    'include' (rigid-tendon passive fiber force as a known term). ``weights``: per-muscle
    activation weights (nm,) or 'volume' (weights proportional to muscle volume F0 l0).
    ``accelerations``: 'opensim' (derivative of the speeds' spline, as StaticOptimization does)
    or 'spline' (second derivative of the coordinates' spline, as inverse dynamics does).
    ``model_actuators``: also optimize the actuators in the model's own ForceSet (first, then
    ``actuators``), as OpenSim does with ``use_model_force_set = true``.
    ``clamp``: clamped coordinates are held within their range (OpenSim's AnalyzeTool assembles
    every frame and so clamps them; speeds and accelerations are not changed).
    Coordinates driven by a CoordinateCouplerConstraint get no equation of their own: their
    generalized forces act on the independent coordinate through the coupling's derivative.
    ``tracking`` (EMG-informed, CEINMS's "hybrid" mode): a function of the frame times (n,) s
    returning target activations (n, nm), NaN for muscles left free; each frame's cost gains
    ``tracking_weight * sum (a_i - e_i)^2`` over the targeted muscles, the joint equations stay.
    """
    if model.muscles is None:
        raise DataError(f"model {model.name!r} has no muscles to optimize")
    if passive not in ("exclude", "include"):
        raise DataError(f"passive must be 'exclude' or 'include', got {passive!r}")
    if solver not in qpsolvers.available_solvers:
        raise DataError(f"QP solver {solver!r} is not installed (available: {', '.join(qpsolvers.available_solvers)})")
    if model_actuators:
        own = actuators_of_model(model)
        if own.n:
            actuators = own + actuators if actuators is not None else own
    frames = prepare_frames(model, coordinates, external_loads, actuators, reserves, t0, t1, lowpass,
                            accelerations=accelerations, simbody_compat=simbody_compat, clamp=clamp,
                            allow_extra_columns=allow_extra_columns)
    kin, tau, acts, geo, T = frames.kinematics, frames.tau, frames.actuators, frames.geometry, frames.actuator_columns
    p = model.muscles.params
    fmax = rigid_tendon_active_force_at_full_activation(p, geo.lengths, geo.speeds)
    fpass = rigid_tendon_passive_force(p, geo.lengths, geo.speeds) if passive == "include" else None
    free = free_coordinates(model)
    phi = coordinate_reduction(model, kin.q, free) if model.couplers or model.spec.constraints else None
    if model.spec.constraints:  # body constraints: the equations along the constrained motions
        phi = constraint_reduction(model, kin.q, phi)
    nm, na = model.nm, acts.n
    w_act = activation_weights(model, weights)
    wts = np.concatenate([w_act, np.ones(na)])
    lb = np.concatenate([np.asarray(p.min_control, float), acts.bounds[0]])
    ub = np.concatenate([np.asarray(p.max_control, float), acts.bounds[1]])

    n = kin.time.size
    targets, w_track = tracking_terms(tracking, tracking_weight, kin.time, nm, na)
    x = np.zeros((n, nm + na))
    status = np.empty(n, dtype=object)
    viol = np.zeros(n)
    cost = np.zeros(n)
    dt = np.zeros(n)
    for k in range(n):
        if phi is None:
            R = geo.moment_arms[k][:, free]  # (nm, nfree)
            A = np.hstack([R.T * fmax[k][None, :], T[k][free]])
            b = tau[k, free] - (R.T @ fpass[k] if fpass is not None else 0.0)
        else:
            R = geo.moment_arms[k] @ phi[k]  # (nm, nfree), through the couplers
            A = np.hstack([R.T * fmax[k][None, :], phi[k].T @ T[k]])
            b = phi[k].T @ tau[k] - (R.T @ fpass[k] if fpass is not None else 0.0)
        tic = _time.perf_counter()
        wk, lin = (wts, None) if targets is None else (wts + w_track[k], -2.0 * w_track[k] * targets[k])
        sol = solve_frame_qp(build_frame_qp(A, b, lb, ub, wk, linear=lin), solver)
        st = "optimal"
        if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)) or \
                np.abs(A @ sol.x - b).max() > 1e-6 * (1 + np.abs(b).max()):
            sol = solve_frame_qp(build_frame_qp(A, b, lb, ub, wk, slack=True, linear=lin), solver)
            st = "least-squares"
            if not sol.found or sol.x is None:
                dt[k] = _time.perf_counter() - tic
                status[k] = "failed"
                x[k] = np.nan
                viol[k] = np.nan
                cost[k] = np.nan
                continue
        dt[k] = _time.perf_counter() - tic
        xk = sol.x[: nm + na]
        x[k] = xk
        status[k] = st
        viol[k] = float(np.abs(A @ xk - b).max())
        cost[k] = float(wts @ xk ** 2) + (0.0 if targets is None else float(w_track[k] @ (xk - targets[k]) ** 2))
    a, u = x[:, :nm], x[:, nm:]
    if np.any(status == "failed"):
        warnings.warn(f"static optimization: the QP solver failed on {int(np.sum(status == 'failed'))} frame(s); "
                      "they are NaN and flagged 'failed'", stacklevel=2)
    res = StaticOptimizationResult(
        time=kin.time, muscle_names=list(model.muscles.names), actuator_names=acts.names,
        activation=a, muscle_force=a * fmax + (fpass if fpass is not None else 0.0), controls=u,
        actuator_force=u * acts.optimal_force[None, :] if na else u,
        status=status.astype(str), violation=viol, cost=cost, solve_time=dt, solver=solver, tendon="rigid",
        passive=passive, passive_force=fpass,
        details=RigidDetails(tau_id=tau, coord_names=model.coord_names, free=free, max_force=fmax, kinematics=kin))
    return res

