"""The frames of a trial and their QPs, shared by every static optimization formulation.

:func:`prepare_frames` reads nothing: from the coordinates (a Table), the external loads and
actuators (objects) it computes OpenSim's coordinate processing, the target accelerations,
inverse dynamics, the actuators' generalized forces and the muscle geometry at the frames.
:func:`build_frame_qp` returns one frame's ``qpsolvers.Problem`` (so a frame can be inspected
or saved); :func:`solve_qp` calls DAQP directly for the hundreds of small QPs of the compliant
Newton steps.
"""
from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass

import numpy as np
import qpsolvers

import biomech.validate as validate
from biomech.errors import DataError
from biomech.model.actuators import ActuatorSet, actuator_generalized_forces, reserve_actuators
from biomech.model.constraints import constraint_terms
from biomech.numerics.coordinates import natural_quintic, prepare_coordinates
from biomech.inverse.dynamics import generalized_forces
from biomech.inverse.so_result import StaticOptimizationResult
from biomech.model.loads import sample_external_loads
from biomech.options import require_object
from biomech.path.muscle_set import muscle_geometry

#: weight of the equality slacks when a frame is infeasible (relative to unit activation cost)
SLACK_WEIGHT = 1e6


def build_frame_qp(A: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray, weights: np.ndarray,
                   slack: bool = False, linear: np.ndarray | None = None):
    """The QP of one frame as a ``qpsolvers.Problem``.

    A (m, nx): generalized force per unit of each unknown on the m free coordinates; b (m,):
    the generalized forces to produce; lb, ub (nx,) bounds; weights (nx,) quadratic costs;
    ``linear`` (nx,) optional linear costs (cost ``sum weights x^2 + linear @ x``). With ``slack`` the equalities are softened: m extra unknowns s, ``A x + s = b``, cost
    ``SLACK_WEIGHT |s|^2`` (always feasible; used for frames the hard problem cannot meet).
    """
    qv = np.zeros(A.shape[1]) if linear is None else np.asarray(linear, float)
    if slack:
        m = A.shape[0]
        P = np.diag(np.concatenate([2.0 * weights, np.full(m, 2.0 * SLACK_WEIGHT)]))
        A = np.hstack([A, np.eye(m)])
        lb = np.concatenate([lb, np.full(m, -np.inf)])
        ub = np.concatenate([ub, np.full(m, np.inf)])
        qv = np.concatenate([qv, np.zeros(m)])
    else:
        P = np.diag(2.0 * weights)
    return qpsolvers.Problem(P=P, q=qv, A=A, b=b, lb=lb, ub=ub)


def tracking_terms(tracking, weight: float, time: np.ndarray, nm: int, na: int):
    """Per-frame tracking targets and weights of the unknowns ``[a, u]`` for an EMG-informed
    cost ``weight * sum (a_i - e_i)^2`` (CEINMS's "hybrid" mode): ``tracking(time)`` returns
    (n, nm) target activations, NaN for free muscles. Returns (targets (n, nm + na), 0 where
    untracked; weights (n, nm + na)), or (None, None) without ``tracking``."""
    if tracking is None:
        return None, None
    if not (np.isfinite(weight) and weight > 0):
        raise DataError(f"tracking_weight must be a positive number, got {weight!r}")
    e = np.asarray(tracking(time), float)
    if e.shape != (time.size, nm):
        raise DataError(f"tracking targets must have shape (n_frames, n_muscles) = ({time.size}, {nm}), got {e.shape}")
    tracked = np.isfinite(e)
    if np.any((e[tracked] < 0) | (e[tracked] > 1)):
        raise DataError("tracking targets must be activations in [0, 1] (NaN for free muscles)")
    targets = np.zeros((time.size, nm + na))
    targets[:, :nm] = np.where(tracked, e, 0.0)
    w = np.zeros((time.size, nm + na))
    w[:, :nm] = np.where(tracked, float(weight), 0.0)
    return targets, w


def solve_frame_qp(problem, solver: str):
    """``qpsolvers.solve_problem`` with the matrices in the form the backend takes: CSC for
    the sparse-only backends (clarabel), which would otherwise convert them on every call."""
    if solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers:
        from scipy import sparse
        problem = qpsolvers.Problem(P=sparse.csc_matrix(problem.P), q=problem.q,
                                    A=None if problem.A is None else sparse.csc_matrix(problem.A), b=problem.b,
                                    lb=problem.lb, ub=problem.ub)
    return qpsolvers.solve_problem(problem, solver=solver)


def solve_qp(P, q, A, b, lb, ub, solver):
    """min x'Px/2 + q'x s.t. A x = b, lb <= x <= ub: the solution, or None. DAQP is called
    directly (the same call qpsolvers makes, without rebuilding its problem each time: the
    per-frame Newton steps solve hundreds of these small QPs); other solvers via qpsolvers."""
    if solver != "daqp":
        return solve_or_none(qpsolvers.Problem(P=P, q=q, A=A, b=b, lb=lb, ub=ub), solver)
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


def solve_or_none(problem, solver):
    sol = solve_frame_qp(problem, solver)
    if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)):
        return None
    return sol.x


def free_coordinates(model) -> np.ndarray:
    """Indices of the coordinates that get an equation: not locked, not dependent on a coupler."""
    dependents = {c.dependent for c in model.couplers}
    return np.array([i for i, (n, locked) in enumerate(zip(model.coord_names, model.coord_locked))
                     if not locked and n not in dependents], dtype=int)


def coordinate_reduction(model, q: np.ndarray, free: np.ndarray) -> np.ndarray:
    """(n, nq, nfree) ``dq/dq_free`` at q (n, nq): the identity on the free coordinates plus,
    for each CoordinateCouplerConstraint, ``scale f'(q_independent)`` in the dependent's row.
    The frame equations are ``Phi^T (generalized forces)``: the constraint's Lagrange multiplier
    drops out, as in OpenSim, where the independent coordinate's acceleration is met with the
    coupler enforced (the dependent coordinate's generalized forces act through f')."""
    q = np.atleast_2d(q)
    col = {int(c): j for j, c in enumerate(free)}
    phi = np.zeros((q.shape[0], model.nq, free.size))
    phi[:, free, np.arange(free.size)] = 1.0
    for c in model.couplers:
        i, d = model.coord_index(c.independent), model.coord_index(c.dependent)
        if i in col:
            phi[:, d, col[i]] = c.scale_factor * c.function.d1(q[:, i])
    return phi


def constraint_reduction(model, q: np.ndarray, phi: np.ndarray) -> np.ndarray:
    """(n, nq, nfree - m) ``phi N``: the coupler reduction times an orthonormal basis N of the
    speeds that keep the body constraints (PointOnLine, Point, Weld, ConstantDistance; the null
    space of ``G phi``). The frame equations ``(phi N)^T (tau - R F - T u) = 0`` leave the
    constraint forces ``G^T lambda`` free, which is what OpenSim's StaticOptimization gets by
    solving the constrained forward dynamics for the accelerations."""
    out = []
    for qk, pk in zip(np.atleast_2d(q), phi):
        _, G, _ = constraint_terms(model, qk)
        _, sv, Vt = np.linalg.svd(G @ pk)
        rank = int(np.sum(sv > 1e-10 * max(1.0, sv.max(initial=0.0))))
        out.append(pk @ Vt[rank:].T)
    return np.array(out)


def opensim_so_accelerations(ts, qs, at):
    """OpenSim's StaticOptimization takes the target accelerations as the derivative of a
    quintic spline fitted to the speeds (themselves the derivative of the coordinates' spline)."""
    sq = natural_quintic(ts, qs)
    u = sq(ts, 1)
    return natural_quintic(ts, u)(at, 1)


@dataclass(frozen=True)
class Frames:
    """Everything a per-frame muscle-redundancy solve needs, for n frames: ``kinematics``
    (CoordinateSeries), ``tau`` (n, nq) inverse-dynamics generalized forces, ``actuators``
    (ActuatorSet), ``geometry`` (MuscleGeometry at the frames), ``actuator_columns`` (n, nq, na)
    generalized force of each actuator at unit control."""

    kinematics: object
    tau: np.ndarray
    actuators: ActuatorSet
    geometry: object
    actuator_columns: np.ndarray


def prepare_frames(model, coordinates, external_loads, actuators, reserves, t0, t1, lowpass,
                   accelerations: str = "opensim", simbody_compat: bool = False,
                   clamp: bool = False, allow_extra_columns: bool = False) -> Frames:
    """Read and process a trial for static optimization: OpenSim's coordinate processing,
    target accelerations (``'opensim'``: derivative of the speeds' spline; ``'spline'``: the
    coordinates' second derivative), inverse dynamics with the external loads, actuators
    (force-set file and/or ``reserves`` of that optimal force on every free coordinate), and
    muscle geometry. ``clamp``: values of clamped coordinates outside their range are set to
    the range's end (speeds and accelerations kept), as OpenSim's AnalyzeTool does when it
    assembles each frame."""
    require_object(coordinates, "coordinates", "bm.static_optimization")
    require_object(external_loads, "external_loads", "bm.static_optimization")
    require_object(actuators, "actuators", "bm.static_optimization")
    reserves = validate.reserves(reserves)
    simbody_compat = validate.boolean(simbody_compat, "simbody_compat")
    allow_extra_columns = validate.boolean(allow_extra_columns, "allow_extra_columns")
    kin, (ts, qs) = prepare_coordinates(model, coordinates, t0, t1, lowpass, return_samples=True,
                                        allow_extra_columns=allow_extra_columns)
    qdd = opensim_so_accelerations(ts, qs, kin.time) if accelerations == "opensim" else kin.a
    if clamp and np.any(model.coord_clamped):
        c = np.asarray(model.coord_clamped, bool)
        q = kin.q.copy()
        q[:, c] = np.clip(q[:, c], model.coord_range[c, 0], model.coord_range[c, 1])
        kin = dataclasses.replace(kin, q=q)
    loads = None
    if external_loads is not None:
        loads = sample_external_loads(model, external_loads, kin.time)
    tau = np.atleast_2d(generalized_forces(model, kin.q, kin.v, qdd, loads, simbody_compat=simbody_compat))
    acts = ActuatorSet(())
    if actuators is not None:
        acts = actuators
    if reserves is not None:
        acts = acts + reserve_actuators(model, reserves)
    geo = muscle_geometry(model, kin.q, kin.v)
    T = actuator_generalized_forces(model, acts, kin.q) if acts.n else np.zeros((kin.time.size, model.nq, 0))
    return Frames(kin, tau, acts, geo, T)


def frames_with_lead_in(model, coordinates, external_loads, actuators, reserves, t0, t1, lowpass, simbody_compat, lead_in,
                        allow_extra_columns: bool = False):
    """The frames of the trial with an optional lead-in before t0 (the returned frames include
    it; ``first`` is the index of the frame at or before t0)."""
    table = require_object(coordinates, "coordinates", "bm.static_optimization")
    validate.window_order(t0, t1)
    validate.nonnegative(lead_in, "lead_in")
    start = table.time[0] if t0 is None else max(float(t0) - lead_in, float(table.time[0]))
    frames = prepare_frames(model, table, external_loads, actuators, reserves, start, t1, lowpass,
                            simbody_compat=simbody_compat, allow_extra_columns=allow_extra_columns)
    kin = frames.kinematics
    # the reported frames start where OpenSim's would: the last sample at or before t0
    first = 0 if t0 is None else max(int(np.searchsorted(kin.time, float(t0) + 1e-9, side="right")) - 1, 0)
    return kin, frames.tau, frames.actuators, frames.geometry, frames.actuator_columns, first


def activation_weights(model, weights) -> np.ndarray:
    nm = model.nm
    if weights is None:
        return np.ones(nm)
    if isinstance(weights, str):
        if weights == "volume":
            p = model.muscles.params
            vol = np.asarray(p.max_isometric_force, float) * np.asarray(p.optimal_fiber_length, float)
            return vol / vol.mean()
        raise DataError(f"unknown weighting {weights!r} (use 'volume' or an array)")
    w = np.asarray(weights, dtype=float)
    if w.shape != (nm,) or np.any(w <= 0):
        raise DataError(f"weights must be {nm} positive numbers")
    return w



def tendon_bounds(model, acts, weights):
    """What both tendon-state formulations take from the model besides their frames: (free
    coordinate indices, activation weights (nm,), F0 (nm,) N, activation bounds (lb, ub) (nm,),
    control bounds of the actuators ``acts`` (lb, ub) (na,))."""
    p = model.muscles.params
    return (free_coordinates(model), activation_weights(model, weights), np.asarray(p.max_isometric_force, float),
            (np.asarray(p.min_control, float), np.asarray(p.max_control, float)), acts.bounds)


def check_tendon_options(model, substeps, solver) -> None:
    """The checks every tendon-state formulation makes before reading its frames."""
    if model.muscles is None:
        raise DataError(f"model {model.name!r} has no muscles to optimize")
    if model.spec.constraints:  # rigid SO projects its equations (constraint_reduction)
        raise DataError(f"model {model.name!r} has body constraints ({', '.join(c.name for c in model.spec.constraints)}), "
                        "which the compliant and fully-activated formulations do not support yet")
    if isinstance(substeps, bool) or not isinstance(substeps, (int, np.integer)) or substeps < 1:
        raise DataError(f"substeps must be a positive integer, got {substeps!r}")
    if solver not in qpsolvers.available_solvers:
        raise DataError(f"QP solver {solver!r} is not installed (available: {', '.join(qpsolvers.available_solvers)})")


def tendon_result(model, tendon: str, solver: str, frames, per_frame: dict, details_cls, **details):
    """The :class:`~biomech.inverse.so_result.StaticOptimizationResult` of a tendon-state
    formulation from its per-frame arrays (``per_frame``: activation, controls, muscle_force,
    status, violation, cost, solve_time and the :class:`~biomech.inverse.so_result.TendonDetails`
    arrays), the frames (kinematics, tau, actuators, geometry, actuator columns, index of the
    first reported frame) and ``details`` not cut to the reported frames (the lead-in frames
    before ``first`` are dropped from everything else)."""
    kin, tau, acts, geo, T, first = frames
    keep = slice(first, None)
    f = {k: v[keep] for k, v in per_frame.items()}
    status = f["status"].astype(str)
    if np.any(status == "failed"):
        warnings.warn(f"{tendon} static optimization: the QP solver failed on {int(np.sum(status == 'failed'))} "
                      "frame(s); they are NaN and flagged 'failed'", stacklevel=3)
    ctl = f["controls"]
    na = acts.n
    return StaticOptimizationResult(
        time=kin.time[keep], muscle_names=list(model.muscles.names), actuator_names=acts.names,
        activation=f["activation"], muscle_force=f["muscle_force"], controls=ctl,
        actuator_force=ctl * acts.optimal_force[None, :] if na else ctl,
        status=status, violation=f["violation"], cost=f["cost"], solve_time=f["solve_time"], solver=solver,
        tendon=tendon, passive="include",
        details=details_cls(tau_id=tau[keep], coord_names=model.coord_names, free=free_coordinates(model),
                            tendon_force=f["muscle_force"], fiber_length=f["fiber_length"],
                            fiber_velocity=f["fiber_velocity"], active_fiber_force=f["active_fiber_force"],
                            passive_fiber_force=f["passive_fiber_force"], excitation=f["excitation"],
                            excitation_out_of_range=f["excitation_out_of_range"],
                            gauss_newton_iterations=f["gauss_newton_iterations"], mtu_length=geo.lengths[keep],
                            mtu_speed=geo.speeds[keep], moment_arms=geo.moment_arms[keep],
                            actuator_columns=T[keep], **details))
