"""Moment arms with the model's coupler constraints enforced (OpenSim's definition).

A raw moment arm ``R[m, c] = -dL_m/dq_c`` (:class:`biomech.path.geometry.MuscleGeometry`
``moment_arms``) moves one coordinate with every other held still. OpenSim's
``Muscle::computeMomentArm(s, coordinate)`` (``MomentArmSolver``) moves the coordinate with the
constraints enforced: it sets that coordinate's speed to 1 and every other to 0, projects the
speeds onto the velocity constraints (``projectU``, least squares), and divides the projected
speeds by the coordinate's own projected speed. This is the coupling vector ``C[:, c]``, and
the moment arm is ``R @ C[:, c]``.

For a CoordinateCouplerConstraint ``q_d = s f(q_i)`` the velocity constraint is
``u_d - s f'(q_i) u_i = 0``; the projection gives, whatever the mobility weights,

* about the independent coordinate i: ``C[:, i] = e_i + s f' e_d``, the total derivative
  ``-dL/dq_i`` with the dependent coordinate following (``R_indep = R_partial @ dq/dq_indep``);
* about the dependent coordinate d: ``C[:, d] = e_d + e_i / (s f')``, i.e. the constrained
  moment arm per unit of the *dependent* coordinate's motion (``R_indep / (s f')``; the same
  number as the independent one where ``s f' = 1``, as the LaiArnold and Rajagopal
  ``knee_angle_*_beta``). Where ``s f' = 0`` the dependent coordinate cannot move and OpenSim's
  division is undefined; the raw partial is returned there.

Every other coordinate's column is ``e_c``. Couplers are applied as a linear projection with the
general formula (several couplers, one independent coordinate driving several dependents).
"""
from __future__ import annotations

import numpy as np

__all__ = ["coupling_vectors", "constrained_moment_arms"]


def _coupler_rows(model, q: np.ndarray) -> tuple[np.ndarray, list]:
    """G (n, k, nq): the velocity-constraint rows ``e_d - s f'(q_i) e_i`` of the k couplers."""
    rows = np.zeros((q.shape[0], len(model.couplers), model.nq))
    pairs = []
    for j, c in enumerate(model.couplers):
        i, d = model.coord_index(c.independent), model.coord_index(c.dependent)
        rows[:, j, d] = 1.0
        rows[:, j, i] -= c.scale_factor * np.asarray(c.function.d1(q[:, i]), dtype=float)
        pairs.append((i, d))
    return rows, pairs


def coupling_vectors(model, q: np.ndarray) -> np.ndarray:
    """(n, nq, nq) for q (n, nq) (or (nq, nq) for (nq,)): column c is OpenSim's coupling vector
    of coordinate c (see the module docstring); the identity for a model without couplers."""
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q2 = q.reshape(-1, model.nq)
    n, nq = q2.shape
    C = np.broadcast_to(np.eye(nq), (n, nq, nq)).copy()
    if not model.couplers:
        return C[0] if single else C
    G, pairs = _coupler_rows(model, q2)
    involved = sorted({k for pair in pairs for k in pair})
    GG = np.einsum("nkq,nlq->nkl", G, G)
    for c in involved:
        # project e_c onto the null space of G: u = e_c - G^T (G G^T)^-1 G e_c
        lam = np.linalg.solve(GG, G[:, :, c][..., None])[..., 0]
        u = -np.einsum("nkq,nk->nq", G, lam)
        u[:, c] += 1.0
        own = u[:, c]
        ok = np.abs(own) > 1e-12
        C[:, :, c] = np.where(ok[:, None], u / np.where(ok, own, 1.0)[:, None], C[:, :, c])
    return C[0] if single else C


def constrained_moment_arms(model, q: np.ndarray, moment_arms: np.ndarray) -> np.ndarray:
    """OpenSim's moment arms (..., nm, nq) about every coordinate with the couplers enforced,
    from the raw partials ``moment_arms`` (..., nm, nq) at q (..., nq); the raw array itself for
    a model without couplers."""
    if not model.couplers:
        return moment_arms
    C = coupling_vectors(model, np.asarray(q, dtype=float).reshape(-1, model.nq))
    R = np.asarray(moment_arms).reshape(C.shape[0], -1, model.nq)
    return np.matmul(R, C).reshape(np.shape(moment_arms))
