"""Identities of the rigid-body dynamics through the coordinate map (no external reference needed)."""
import numpy as np
import pinocchio as pin
import pytest

from biomech.inverse.dynamics import generalized_forces
from biomech.model.loads import SampledLoad
from conftest import load


def mass_matrix_and_bias(model, q, v):
    """M = J^T M_pin J and b = J^T (nle_pin + M_pin Jdot v) on the user coordinates."""
    d = model.data()
    qp, vp, _ = model.cmap.states(q, v, np.zeros_like(q))
    J = model.cmap.jacobian(q)
    Mp = pin.crba(model.pin, d, qp)
    Mp = np.triu(Mp) + np.triu(Mp, 1).T
    nle = pin.nonLinearEffects(model.pin, d, qp, vp)
    jdv = model.cmap.a_pin(q, v, np.zeros_like(q))
    return J.T @ Mp @ J, J.T @ (nle + Mp @ jdv)


@pytest.mark.parametrize("name", ["gait2392", "laiarnold", "gait10dof"])
def test_mass_matrix_spd_and_rnea_equals_M_a_plus_b(name):
    model = load(name, muscles=False)
    rng = np.random.default_rng(0)
    for _ in range(5):
        q = model.apply_couplers(rng.uniform(*model.coord_range.T))
        v, a = rng.normal(size=(2, model.nq))
        M, b = mass_matrix_and_bias(model, q, v)
        np.testing.assert_allclose(M, M.T, atol=1e-12)
        independent = [i for i, n in enumerate(model.coord_names) if n not in {c.dependent for c in model.couplers}]
        assert np.linalg.eigvalsh(M[np.ix_(independent, independent)]).min() > 0
        tau = generalized_forces(model, q, v, a)
        np.testing.assert_allclose(tau, M @ a + b, atol=1e-8 * (1 + np.abs(tau).max()))


@pytest.mark.parametrize("name", ["gait2392", "gait10dof"])
def test_forward_of_inverse_is_identity(name):
    model = load(name, muscles=False)
    rng = np.random.default_rng(1)
    q = rng.uniform(*model.coord_range.T)
    v, a = rng.normal(size=(2, model.nq))
    tau = generalized_forces(model, q, v, a)
    M, b = mass_matrix_and_bias(model, q, v)
    np.testing.assert_allclose(np.linalg.solve(M, tau - b), a, atol=1e-9)


def test_external_load_on_one_body_is_minus_J_transpose_f():
    """A force f at a point p of a body adds -J_p^T f to the generalized forces."""
    model = load("gait2392", muscles=False)
    rng = np.random.default_rng(2)
    q = rng.uniform(*model.coord_range.T)
    v, a = rng.normal(size=(2, model.nq))
    b = model.body_index("calcn_r")
    f = np.array([30.0, 700.0, -20.0])
    p_local = np.array([0.1, -0.02, 0.01])
    d = model.data()
    qp = model.cmap.q_pin(q)
    pin.framesForwardKinematics(model.pin, d, qp)
    X = d.oMf[int(model.body_frame_ids[b])]
    p = X.act(p_local)
    load_ = SampledLoad("test", b, -1, -1, f[None], p[None], None)
    with_load = generalized_forces(model, q[None], v[None], a[None], [load_])[0]
    without = generalized_forces(model, q, v, a)
    # point Jacobian in ground axes through the coordinate map
    fid = int(model.body_frame_ids[b])
    pin.computeJointJacobians(model.pin, d, qp)
    Jw = pin.getFrameJacobian(model.pin, d, fid, pin.LOCAL_WORLD_ALIGNED)
    Jp = Jw[:3] - pin.skew(p - X.translation) @ Jw[3:]
    np.testing.assert_allclose(with_load - without, -(Jp @ model.cmap.jacobian(q)).T @ f, atol=1e-9)
