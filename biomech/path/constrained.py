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

Every other coordinate's column is ``e_c``. Generally the coordinates tied by couplers form
groups, each with one root (an independent coordinate not itself dependent) and a one-dimensional
null space of the velocity constraints, ``w = e_root + sum_k (d q_k / d q_root) e_k`` (chains
multiply the slopes); the projection of any ``e_c`` of the group is along ``w``, so
``C[:, c] = w / w_c``.
"""
from __future__ import annotations

import numpy as np

__all__ = ["coupling_vectors", "constrained_moment_arms"]


def _groups(model, q: np.ndarray) -> list:
    """Per coupler group: (coordinate indices (k,), w (n, k) = d q / d q_root along the
    constraints) at q (n, nq); couplers in any order, chains allowed."""
    slope = {}
    parent = {}
    for c in model.couplers:
        i, d = model.coord_index(c.independent), model.coord_index(c.dependent)
        parent[d] = i
        slope[d] = c.scale_factor * np.asarray(c.function.d1(q[:, i]), dtype=float)

    def root(k):
        while k in parent:
            k = parent[k]
        return k

    def w_of(k):
        return np.ones(q.shape[0]) if k not in parent else slope[k] * w_of(parent[k])

    members: dict = {}
    for d in parent:
        members.setdefault(root(d), [root(d)]).append(d)
    return [(np.array(ks), np.column_stack([w_of(k) for k in ks])) for ks in members.values()]


def coupling_vectors(model, q: np.ndarray) -> np.ndarray:
    """(n, nq, nq) for q (n, nq) (or (nq, nq) for (nq,)): column c is OpenSim's coupling vector
    of coordinate c (see the module docstring); the identity for a model without couplers."""
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q2 = q.reshape(-1, model.nq)
    C = np.broadcast_to(np.eye(model.nq), (q2.shape[0], model.nq, model.nq)).copy()
    for ks, w in _groups(model, q2):
        for j, c in enumerate(ks):
            ok = np.abs(w[:, j]) > 1e-12  # a coordinate that cannot move keeps its raw partial
            C[np.ix_(ok, ks, [c])] = (w[ok] / w[ok, j:j + 1])[:, :, None]
    return C[0] if single else C


def constrained_moment_arms(model, q: np.ndarray, moment_arms: np.ndarray) -> np.ndarray:
    """OpenSim's moment arms (..., nm, nq) about every coordinate with the couplers enforced,
    from the raw partials ``moment_arms`` (..., nm, nq) at q (..., nq); the raw array itself for
    a model without couplers."""
    if not model.couplers:
        return moment_arms
    q2 = np.asarray(q, dtype=float).reshape(-1, model.nq)
    R = np.asarray(moment_arms).reshape(q2.shape[0], -1, model.nq)
    out = R.copy()
    for ks, w in _groups(model, q2):
        total = np.einsum("nmk,nk->nm", R[:, :, ks], w)  # -dL/dq_root with the group following
        for j, c in enumerate(ks):
            ok = np.abs(w[:, j]) > 1e-12
            out[ok, :, c] = total[ok] / w[ok, j:j + 1]
    return out.reshape(np.shape(moment_arms))
