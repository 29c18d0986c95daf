"""The fast paths of the inverse-dynamics pipeline against independent references: the load
spline against scipy's CubicSpline (bit for bit), the load wrenches of inverse and forward
dynamics (one implementation) against the rigid-body formula, the storage reader's one-call
block parse against its careful parser, the in-place file rewrite, and the residuals
without loads against the identity that links them to the residuals with loads."""
import numpy as np
import pinocchio as pin
import pytest
from scipy.interpolate import CubicSpline

import biomech as bm
from biomech.errors import DataError
from biomech.forward.loads import PrescribedLoads
from biomech.inverse.dynamics import generalized_forces
from biomech.io.external_loads import ExternalForce, ExternalLoads, read_external_loads
from biomech.io.storage import _careful_block, _fast_block, read_storage, write_storage
from biomech.model.loads import NaturalCubic, sample_external_loads, world_wrench
from conftest import DATA, load

WALK = DATA / "gait2392/subject01_walk1_ik.mot"
GRF = DATA / "gait2392/subject01_walk1_grf.xml"


@pytest.mark.parametrize("n", [3, 4, 7, 60])
def test_natural_cubic_is_scipys_cubic_spline_bit_for_bit(n):
    rng = np.random.default_rng(n)
    x = np.cumsum(rng.uniform(0.001, 0.02, n))
    y = rng.normal(size=(n, 5)) * np.array([1e-3, 1.0, 1e2, 1e4, 0.0])
    at = np.concatenate([x, rng.uniform(x[0] - 0.01, x[-1] + 0.01, 40), [x[0], x[-1]]])
    ref = CubicSpline(x, y, axis=0, bc_type="natural")(at)
    np.testing.assert_array_equal(NaturalCubic(x, y)(at), ref)
    np.testing.assert_array_equal(NaturalCubic(x, y)(at[3]), ref[3])
    np.testing.assert_array_equal(NaturalCubic(x, y).ppoly()(at), ref)


def _pose_placements(model, q):
    """(1 + n_bodies, 4, 4) placements of ground and the bodies at user coordinates q."""
    d = model.data()
    pin.framesForwardKinematics(model.pin, d, model.cmap.q_pin(q))
    X = np.tile(np.eye(4), (1 + len(model.body_names), 1, 1))
    for b in range(len(model.body_names)):
        X[1 + b] = d.oMf[int(model.body_frame_ids[b])].homogeneous
    return X


def test_body_frame_load_wrench_forward_and_inverse_equal_the_rigid_body_formula():
    """A force and torque expressed in the tibia acting at a point given in the femur, applied
    to the calcaneus: wrench = [R_t f, p x R_t f + R_t tau], p = X_femur p_local."""
    model = load("gait2392", muscles=False)
    rng = np.random.default_rng(4)
    t = np.linspace(0.0, 1.0, 11)
    f, p, tau = (rng.normal(size=(11, 3)) * s for s in (100.0, 0.1, 5.0))
    el = ExternalLoads(path="in-memory", time=t, forces=[ExternalForce(
        "mixed", "calcn_r", "tibia_r", "femur_r", f, p, tau)])
    q = model.apply_couplers(rng.uniform(*model.coord_range.T))
    X = _pose_placements(model, q)
    tib, fem = 1 + model.body_index("tibia_r"), 1 + model.body_index("femur_r")
    at = 0.43
    cs = CubicSpline(t, np.hstack([f, p, tau]), axis=0, bc_type="natural")(at)
    Fw = X[tib, :3, :3] @ cs[:3]
    pw = X[fem, :3, :3] @ cs[3:6] + X[fem, :3, 3]
    expected = np.concatenate([Fw, np.cross(pw, Fw) + X[tib, :3, :3] @ cs[6:]])
    forward = PrescribedLoads(model, el).wrenches(at, X)[0]
    np.testing.assert_allclose(forward, expected, rtol=1e-13, atol=1e-11)
    (sampled,) = sample_external_loads(model, el, np.array([at]))
    placements = {b - 1: X[b][None] for b in (tib, fem)}
    np.testing.assert_allclose(world_wrench(sampled, placements)[0], expected, rtol=1e-13, atol=1e-11)


def test_ground_loads_forward_equal_inverse_sampling():
    model = load("gait2392", muscles=False)
    el = read_external_loads(GRF)
    times = np.array([0.5, 0.731, 1.2, 2.0])
    sampled = sample_external_loads(model, el, times)
    pl = PrescribedLoads(model, el)
    X = _pose_placements(model, np.zeros(model.nq))
    for k, t in enumerate(times):
        np.testing.assert_array_equal(pl.wrenches(t, X), np.array([world_wrench(L, {})[k] for L in sampled]))


def test_fast_block_parse_equals_careful_parse(tmp_path):
    text = ("name x\nversion=1\ninDegrees=no\nendheader\ntime\ta\tb\n"
            "0.0\t1.5\t-2\n\n   \n0.1\t+3.25e-3\t-0.0\r\n\t\n0.2   .5  7.\n")
    p = tmp_path / "blank_lines.sto"
    p.write_bytes(text.encode())
    table = read_storage(p)
    lines = p.read_text().splitlines()
    careful = _careful_block(str(p), lines, 4, ["time", "a", "b"])
    np.testing.assert_array_equal(_fast_block(lines[5:], 3), careful)
    np.testing.assert_array_equal(table.data, careful[:, 1:])
    assert np.signbit(table.data[1, 1])


def test_rewriting_a_longer_file_leaves_exactly_the_new_content(tmp_path):
    p = tmp_path / "again.sto"
    write_storage(p, np.arange(50.0), ["a"], np.arange(50.0)[:, None] * np.pi)
    write_storage(p, [0.0, 1.0], ["a"], [[1.0], [2.0]], name="short")
    assert p.read_text() == "short\nversion=1\nnRows=2\nnColumns=2\ninDegrees=no\nendheader\ntime\ta\n0.0\t1.0\n1.0\t2.0\n"


def test_residuals_without_loads_are_those_with_loads_plus_the_loads():
    """Removing the loads adds their wrench, moved to the root body's COM, to the residuals."""
    model = load("gait2392", muscles=False)
    res = bm.inverse_dynamics(model, WALK, GRF, t0=0.5, t1=2.0, lowpass=6.0)
    kin = res.kinematics
    loads = sample_external_loads(model, read_external_loads(GRF), kin.time)
    _, f0, m0, _ = generalized_forces(model, kin.q, kin.v, kin.a, None, with_residuals=True)
    W = sum(world_wrench(L, {}) for L in loads)
    d = model.data()
    root = model.body_index(res.root_body)
    com = []
    for qp in model.cmap.q_pin(kin.q):
        pin.framesForwardKinematics(model.pin, d, qp)
        com.append(d.oMf[int(model.body_frame_ids[root])].act(model.spec.bodies[root].com))
    com = np.array(com)
    np.testing.assert_allclose(f0, res.residual_force + W[:, :3], atol=1e-9)
    np.testing.assert_allclose(m0, res.residual_moment + W[:, 3:] - np.cross(com, W[:, :3]), atol=1e-9)


def test_repeated_load_time_stamps_are_refused():
    model = load("gait2392", muscles=False)
    t = np.array([0.0, 0.1, 0.1, 0.2, 0.3])
    el = ExternalLoads(path="grf_repeat.mot", time=t, forces=[ExternalForce(
        "right", "calcn_r", "ground", "ground", np.ones((5, 3)), np.zeros((5, 3)), None)])
    with pytest.raises(DataError, match=r"grf_repeat.mot.*increase strictly.*sample 3"):
        sample_external_loads(model, el, np.array([0.15]))
    with pytest.raises(DataError, match=r"grf_repeat.mot.*increase strictly"):
        PrescribedLoads(model, el)


@pytest.mark.parametrize("name", ["gait2392", "laiarnold"])
def test_one_pass_coordinate_map_equals_value_and_derivatives(name):
    """values_and_derivatives (one evaluation per function) is q_pin and derivatives, bit for
    bit, inside and outside the knots and on the end knots."""
    model = load(name, muscles=False)
    cmap = model.cmap
    rng = np.random.default_rng(5)
    q = rng.uniform(-4.0, 4.0, size=(200, model.nq))
    for k in cmap._nonident:  # the end knots of every spline
        x = getattr(cmap.functions[k], "x", getattr(getattr(cmap.functions[k], "inner", None), "x", None))
        if x is not None:
            q[:2, cmap.pin_coord[k]] = x[0], x[-1]
    qp, d1, d2 = cmap.values_and_derivatives(q)
    np.testing.assert_array_equal(qp, cmap.q_pin(q))
    for got, ref in zip((d1, d2), cmap.derivatives(q)):
        np.testing.assert_array_equal(got, ref)
