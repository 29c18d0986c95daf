"""Constrained accelerations with body constraints (what forward dynamics needs to enforce
the model's PointOnLine, Point, Weld and ConstantDistance constraints; the constraint
equations are in :mod:`biomech.model.constraints`).

``M a + h = tau + G^T lambda``, ``G a + b = 0``: the KKT system of the user's coordinates,
``M = J^T M_pin J`` and ``h = J^T rnea(q, v, Jdot v)`` through the coordinate map, solved
densely (least squares if the constraints are redundant). ``compat`` uses OpenSim's speeds
and velocity terms (multi-coordinate joints, Ball/Free joints, walker knees) so that the
accelerations are OpenSim's ``getUDot``.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from biomech.model.constraints import constraint_terms, velocity_jacobian
from biomech.model.simbody_compat import simbody_acceleration_correction


def constrained_accelerations(model, q, v, tau=None, compat: bool = False):
    """Accelerations (nq,) and constraint multipliers (m,) (generalized constraint forces
    ``G^T lambda`` in N m or N along the user coordinates) at q, v (nq,) under generalized
    forces ``tau`` (nq,; default 0) and gravity."""
    q, v = np.asarray(q, dtype=float), np.asarray(v, dtype=float)
    tau = np.zeros(model.nq) if tau is None else np.asarray(tau, dtype=float)
    qp, vp, ap = model.cmap.states(q, v, np.zeros(model.nq), compat)
    if compat:
        ap = ap + simbody_acceleration_correction(model, q[None], v[None])[0]
    d = model.data()
    h = model.cmap.tau_user(q, pin.rnea(model.pin, d, qp, vp, ap), compat)
    J = velocity_jacobian(model, q, compat)
    Mp = pin.crba(model.pin, d, qp)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T  # crba fills the upper triangle
    M = J.T @ Mp @ J
    _, G, b = constraint_terms(model, q, v, compat)
    m = G.shape[0]
    K = np.block([[M, -G.T], [G, np.zeros((m, m))]])
    rhs = np.concatenate([tau - h, -b])
    sol = np.linalg.lstsq(K, rhs, rcond=None)[0]
    return sol[:model.nq], sol[model.nq:]


def constrained_free_accelerations(model, q, v, dq_dz, a_bias_user, M, rhs):
    """The forward model's free accelerations ``wdot`` (nz,) with the body constraints:
    ``M wdot = rhs + Gz^T lambda``, ``Gz wdot + Gc a_bias_user + b = 0``, where
    ``Gz = Gc dq/dz`` and ``a_bias_user`` (nq,) the user accelerations at ``wdot = 0``
    (couplers' curvature). Exact speeds (``u = dq/dt``), as forward dynamics integrates."""
    _, Gc, b = constraint_terms(model, q, v)
    Gz = Gc @ dq_dz
    m = Gz.shape[0]
    K = np.block([[M, -Gz.T], [Gz, np.zeros((m, m))]])
    sol = np.linalg.lstsq(K, np.concatenate([rhs, -(b + Gc @ a_bias_user)]), rcond=None)[0]
    return sol[:M.shape[0]]
