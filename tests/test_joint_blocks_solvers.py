"""The solvers on models with multi-coordinate joints (ConstantCurvatureJoint, EllipsoidJoint,
ScapulothoracicJoint: the JA1 spine model has three ConstantCurvatureJoints and two
ScapulothoracicJoints). References: identities and finite differences (IK: marker Jacobians,
the Newton Hessian, markers from known poses; forward: the free passive skeleton conserves its
energy), and the equations of static optimization on the JA1 sprint."""
from __future__ import annotations

import functools

import numpy as np

from biomech.inverse import kinematics as ik
from biomech.inverse.kinematics import marker_jacobians
from biomech.io.ik_setup import CoordinateTask, IKTaskSet
from biomech.model.kinematics import marker_positions
from biomech.tools.inverse_kinematics import inverse_kinematics
from biomech.tools.load import load_model
from conftest import DATA
from test_inverse_kinematics import smooth_poses, table_from_poses

SPRINT = DATA / "c3d-sprinter"


@functools.lru_cache(maxsize=None)
def spine(muscles: bool = False):
    return load_model(SPRINT / "JA1_withspine_optimized.osim", muscles=muscles)


def _block_coords(model):
    return [int(c) for b in model.cmap.blocks for c in b.coords]


# ----------------------------------------------------------------------------- IK


def test_spine_marker_jacobians_match_finite_differences():
    model = spine()
    assert len(model.cmap.blocks) == 5
    q = smooth_poses(model, 1, seed=3)[0]
    J = marker_jacobians(model, q)
    h = 1e-6
    fd = np.empty_like(J)
    for c in range(model.nq):
        e = np.zeros(model.nq)
        e[c] = h
        fd[:, :, c] = (marker_positions(model, q + e) - marker_positions(model, q - e)) / (2 * h)
    assert np.abs(J[..., _block_coords(model)]).max() > 0.1  # the spine and scapulae move markers
    assert np.abs(J - fd).max() < 1e-8


def test_spine_newton_hessian_matches_finite_differences():
    """The exact Hessian with the blocks' curvature (sum_k g_k d2 phi_k / dq dq) against central
    differences of the gradient J'r, with the walker knees' couplers active."""
    model = spine()
    rng = np.random.default_rng(7)
    nmk = len(model.marker_names)
    prob = ik._Problem(model, list(range(nmk)), [0, 1], [10.0, 5.0], "none")
    x = model.default_q()[prob.free] + rng.normal(0.0, 0.2, prob.nf)
    obs = prob.pose(x)[1] + rng.normal(0.0, 0.05, (nmk, 3))
    sw = np.sqrt(rng.uniform(0.1, 1.0, nmk))
    target = np.array([0.1, -0.2])
    fw = prob.frame_weights(sw)

    def grad(x):
        ev = prob.evaluate(x, obs, sw, fw, target)
        return ev["J"].T @ ev["r"]

    ev = prob.evaluate(x, obs, sw, fw, target)
    H = ev["J"].T @ ev["J"] + prob.second_order(ev)
    h = 1e-6
    fd = np.column_stack([(grad(x + e) - grad(x - e)) / (2 * h) for e in np.eye(prob.nf) * h])
    assert np.abs(H - fd).max() < 1e-7 * max(1.0, np.abs(H).max())


def test_spine_markers_from_known_poses_are_recovered():
    """Markers from known poses (forward kinematics) give the poses back to 1e-8 rad / m,
    spine and scapula coordinates included. The torso markers leave one combination of the
    lumbar and thoracic rotations unseen (the marker Jacobian has rank nq - 1 there), so one
    coordinate task holds thorax_twist at its true value, as a lab's setup would."""
    model = spine()
    q_true = smooth_poses(model, 6, seed=11)
    c = model.coord_index("thorax_twist")
    q_true[:, c] = 0.1
    tasks = IKTaskSet(coordinate_tasks=(CoordinateTask("thorax_twist", 1.0, "manual_value", 0.1),))
    res = inverse_kinematics(model, table_from_poses(model, q_true), tasks)
    assert res.converged.all()
    assert np.abs(res.q - q_true).max() < 1e-8
    assert np.abs(res.q - q_true)[:, _block_coords(model)].max() < 1e-8
    assert res.marker_error_max.max() < 1e-8
    moved = [k for k in _block_coords(model) if k != c]
    assert np.ptp(q_true[:, moved], axis=0).min() > 0.005  # the blocks did move
