"""Muscle redundancy as one small QP per frame (static optimization).

Unknowns ``x = [a (nm), u (na)]``: muscle activations and actuator controls. Each frame:

    minimize   sum_i w_i a_i^2 + sum_k u_k^2
    subject to sum_i R_ji F_i a_i + sum_k T_jk u_k = tau_ID,j - tau_passive,j   (free coordinates j)
               lb <= x <= ub

``F_i`` is the force at full activation of the chosen tendon model (``rigid``: OpenSim's
``calcInextensibleTendonActiveFiberForce(s, 1)``), ``T`` the actuators' generalized forces at
unit control. With ``passive='exclude'`` this is exactly OpenSim's StaticOptimization with
``activation_exponent = 2`` (OpenSim solves it with IPOPT to 1e-4; a QP solves it exactly).
A frame the muscles cannot satisfy is solved in the least-squares sense (slack on the
equalities, heavily weighted) and flagged with its violation; no frame is ever replaced by
another frame's answer.

:func:`build_frame_qp` returns the ``qpsolvers.Problem`` so a frame can be inspected or saved.
"""
from __future__ import annotations

import os
import time as _time
import warnings
from dataclasses import dataclass, field

import numpy as np
import qpsolvers

from biomech.errors import DataError
from biomech.io.force_set import read_force_set
from biomech.model.actuators import (ActuatorSet, actuator_generalized_forces, actuators_from_specs,
                                      reserve_actuators)
from biomech.model.actuators import model_actuators as _model_actuators
from biomech.numerics.coordinates import natural_quintic
from biomech.model.constraints import constraint_terms
from biomech.path.muscle_set import muscle_geometry
from biomech.numerics.coordinates import prepare_coordinates
from biomech.inverse.dynamics import generalized_forces
from biomech.io.storage import read_storage
from biomech.model.loads import sample_external_loads
from biomech.muscle.rigid_tendon_forces import (rigid_tendon_active_force_at_full_activation,
                                                rigid_tendon_passive_force)
from biomech.io.storage import write_storage
from biomech.io.external_loads import read_external_loads

def _read_actuators(path, model) -> ActuatorSet:
    """The actuators of a force-set file, on ``model``."""
    return actuators_from_specs(model, read_force_set(path), os.path.basename(str(path)))


#: weight of the equality slacks when a frame is infeasible (relative to unit activation cost)
SLACK_WEIGHT = 1e6


def build_frame_qp(A: np.ndarray, b: np.ndarray, lb: np.ndarray, ub: np.ndarray, weights: np.ndarray,
                   slack: bool = False):
    """The QP of one frame as a ``qpsolvers.Problem``.

    A (m, nx): generalized force per unit of each unknown on the m free coordinates; b (m,):
    the generalized forces to produce; lb, ub (nx,) bounds; weights (nx,) quadratic costs.
    With ``slack`` the equalities are softened: m extra unknowns s, ``A x + s = b``, cost
    ``SLACK_WEIGHT |s|^2`` (always feasible; used for frames the hard problem cannot meet).
    """
    nx = A.shape[1]
    if slack:
        m = A.shape[0]
        P = np.diag(np.concatenate([2.0 * weights, np.full(m, 2.0 * SLACK_WEIGHT)]))
        A = np.hstack([A, np.eye(m)])
        lb = np.concatenate([lb, np.full(m, -np.inf)])
        ub = np.concatenate([ub, np.full(m, np.inf)])
        nx += m
    else:
        P = np.diag(2.0 * weights)
    return qpsolvers.Problem(P=P, q=np.zeros(nx), A=A, b=b, lb=lb, ub=ub)


def solve_frame_qp(problem, solver: str):
    """``qpsolvers.solve_problem`` with the matrices in the form the backend takes: CSC for
    the sparse-only backends (clarabel), which would otherwise convert them on every call."""
    if solver in qpsolvers.sparse_solvers and solver not in qpsolvers.dense_solvers:
        from scipy import sparse
        problem = qpsolvers.Problem(P=sparse.csc_matrix(problem.P), q=problem.q,
                                    A=None if problem.A is None else sparse.csc_matrix(problem.A), b=problem.b,
                                    lb=problem.lb, ub=problem.ub)
    return qpsolvers.solve_problem(problem, solver=solver)


@dataclass
class StaticOptimizationResult:
    """Per frame: ``activation`` (n, nm), ``muscle_force`` (n, nm) N, ``controls`` (n, na),
    ``actuator_force`` (n, na) (N or N m), ``status`` (n,) 'optimal' | 'least-squares' | 'failed',
    ``violation`` (n,) max |equality residual| (N m), ``cost`` (n,), ``solve_time`` (n,) s."""

    time: np.ndarray
    muscle_names: list
    actuator_names: list
    activation: np.ndarray
    muscle_force: np.ndarray
    controls: np.ndarray
    actuator_force: np.ndarray
    status: np.ndarray
    violation: np.ndarray
    cost: np.ndarray
    solve_time: np.ndarray
    solver: str
    tendon: str
    passive: str
    passive_force: np.ndarray | None = None
    extras: dict = field(default_factory=dict)

    @property
    def flagged(self) -> np.ndarray:
        """Frames that are not a feasible optimum."""
        return self.status != "optimal"

    def write(self, out_dir, name: str) -> dict:
        """OpenSim's ``<name>_StaticOptimization_activation.sto`` and ``_force.sto`` (muscles,
        then actuators) and ``_status.sto`` (status code, violation, cost, solve time)."""
        from pathlib import Path

        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        labels = list(self.muscle_names) + list(self.actuator_names)
        paths = {"activation": out / f"{name}_StaticOptimization_activation.sto",
                 "force": out / f"{name}_StaticOptimization_force.sto",
                 "status": out / f"{name}_StaticOptimization_status.sto"}
        write_storage(paths["activation"], self.time, labels, np.hstack([self.activation, self.controls]),
                      name="Static Optimization")
        write_storage(paths["force"], self.time, labels, np.hstack([self.muscle_force, self.actuator_force]),
                      name="Static Optimization")
        code = np.select([self.status == "optimal", self.status == "least-squares"], [0, 1], 2).astype(float)
        write_storage(paths["status"], self.time, ["status", "equality_violation", "cost", "solve_time"],
                      np.column_stack([code, self.violation, self.cost, self.solve_time]), name="Static Optimization",
                      header={"status_codes": "0 optimal, 1 least-squares (infeasible frame), 2 failed"})
        return paths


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
                   clamp: bool = False) -> Frames:
    """Read and process a trial for static optimization: OpenSim's coordinate processing,
    target accelerations (``'opensim'``: derivative of the speeds' spline; ``'spline'``: the
    coordinates' second derivative), inverse dynamics with the external loads, actuators
    (force-set file and/or ``reserves`` of that optimal force on every free coordinate), and
    muscle geometry. ``clamp``: values of clamped coordinates outside their range are set to
    the range's end (speeds and accelerations kept), as OpenSim's AnalyzeTool does when it
    assembles each frame."""

    table = read_storage(coordinates) if not hasattr(coordinates, "labels") else coordinates
    kin, (ts, qs) = prepare_coordinates(model, table, t0, t1, lowpass, return_samples=True)
    qdd = opensim_so_accelerations(ts, qs, kin.time) if accelerations == "opensim" else kin.a
    if clamp and np.any(model.coord_clamped):
        import dataclasses
        c = np.asarray(model.coord_clamped, bool)
        q = kin.q.copy()
        q[:, c] = np.clip(q[:, c], model.coord_range[c, 0], model.coord_range[c, 1])
        kin = dataclasses.replace(kin, q=q)
    loads = None
    if external_loads is not None:
        el = read_external_loads(external_loads) if not hasattr(external_loads, "forces") else external_loads
        loads = sample_external_loads(model, el, kin.time)
    tau = np.atleast_2d(generalized_forces(model, kin.q, kin.v, qdd, loads, simbody_compat=simbody_compat))
    acts = ActuatorSet(())
    if actuators is not None:
        acts = _read_actuators(actuators, model) if not isinstance(actuators, ActuatorSet) else actuators
    if reserves is not None:
        acts = acts + reserve_actuators(model, reserves)
    geo = muscle_geometry(model, kin.q, kin.v)
    T = actuator_generalized_forces(model, acts, kin.q) if acts.n else np.zeros((kin.time.size, model.nq, 0))
    return Frames(kin, tau, acts, geo, T)


def static_optimization(model, coordinates, external_loads=None, *, actuators=None, t0=None, t1=None,
                        lowpass=None, tendon: str = "rigid", passive: str = "exclude", solver: str = "daqp",
                        weights=None, reserves: float | None = None, simbody_compat: bool = False,
                        accelerations: str = "opensim", model_actuators: bool = True,
                        clamp: bool = True) -> StaticOptimizationResult:
    """Static optimization of a trial.

    ``actuators``: an OpenSim force-set XML path or an :class:`ActuatorSet` (reserves and
    residuals); ``reserves``: add a CoordinateActuator of this optimal force on every free
    coordinate. ``tendon``: 'rigid' (the compliant formulations are in
    :mod:`biomech.inverse.compliant_static_optimization`). ``passive``: 'exclude' (OpenSim) or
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
    """

    if model.muscles is None:
        raise DataError(f"model {model.name!r} has no muscles to optimize")
    if tendon != "rigid":
        raise DataError(f"tendon={tendon!r}: use biomech.inverse.compliant_static_optimization for compliant tendons")
    if passive not in ("exclude", "include"):
        raise DataError(f"passive must be 'exclude' or 'include', got {passive!r}")
    if solver not in qpsolvers.available_solvers:
        raise DataError(f"QP solver {solver!r} is not installed (available: {', '.join(qpsolvers.available_solvers)})")
    if model_actuators:
        own = _model_actuators(model)
        if own.n:
            if actuators is not None and not isinstance(actuators, ActuatorSet):
                actuators = _read_actuators(actuators, model)
            actuators = own + actuators if actuators is not None else own
    frames = prepare_frames(model, coordinates, external_loads, actuators, reserves, t0, t1, lowpass,
                            accelerations=accelerations, simbody_compat=simbody_compat, clamp=clamp)
    kin, tau, acts, geo, T = frames.kinematics, frames.tau, frames.actuators, frames.geometry, frames.actuator_columns
    p = model.muscles.params
    fmax = rigid_tendon_active_force_at_full_activation(p, geo.lengths, geo.speeds)
    fpass = rigid_tendon_passive_force(p, geo.lengths, geo.speeds) if passive == "include" else None
    free = free_coordinates(model)
    phi = coordinate_reduction(model, kin.q, free) if model.couplers or model.spec.constraints else None
    if model.spec.constraints:  # body constraints: the equations along the constrained motions
        phi = constraint_reduction(model, kin.q, phi)
    nm, na = model.nm, acts.n
    w_act = _weights(model, weights)
    wts = np.concatenate([w_act, np.ones(na)])
    lb = np.concatenate([np.asarray(p.min_control, float), acts.bounds[0]])
    ub = np.concatenate([np.asarray(p.max_control, float), acts.bounds[1]])

    n = kin.time.size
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
        sol = solve_frame_qp(build_frame_qp(A, b, lb, ub, wts), solver)
        st = "optimal"
        if not sol.found or sol.x is None or not np.all(np.isfinite(sol.x)) or \
                np.abs(A @ sol.x - b).max() > 1e-6 * (1 + np.abs(b).max()):
            sol = solve_frame_qp(build_frame_qp(A, b, lb, ub, wts, slack=True), solver)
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
        cost[k] = float(wts @ xk ** 2)
    a, u = x[:, :nm], x[:, nm:]
    if np.any(status == "failed"):
        warnings.warn(f"static optimization: the QP solver failed on {int(np.sum(status == 'failed'))} frame(s); "
                      "they are NaN and flagged 'failed'", stacklevel=2)
    res = StaticOptimizationResult(
        time=kin.time, muscle_names=list(model.muscles.names), actuator_names=acts.names,
        activation=a, muscle_force=a * fmax + (fpass if fpass is not None else 0.0), controls=u,
        actuator_force=u * acts.optimal_force[None, :] if na else u,
        status=status.astype(str), violation=viol, cost=cost, solve_time=dt, solver=solver, tendon=tendon,
        passive=passive, passive_force=fpass,
        extras={"tau_id": tau, "coord_names": model.coord_names, "free": free, "max_force": fmax,
                "kinematics": kin})
    return res


def _weights(model, weights) -> np.ndarray:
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
