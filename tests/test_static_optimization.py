"""Static optimization (rigid tendon, passive excluded) against OpenSim 4.6's StaticOptimization
(tests/reference/make_static_optimization.py), for each installed QP backend; explicit failure."""
import numpy as np
import pytest
import qpsolvers

from biomech.inverse.static_optimization import build_frame_qp
from biomech.tools.load import read_actuators
from biomech.tools.static_optimization import static_optimization
from biomech.io.storage import read_storage
from conftest import DATA, REF, load

WALK = (DATA / "gait2392/subject01_walk1_ik.mot", DATA / "gait2392/subject01_walk1_grf.xml")
RESIDUALS = DATA / "gait2392/gait2392_SO_Residual_Actuators.xml"
BACKENDS = [s for s in ("daqp", "clarabel") if s in qpsolvers.available_solvers]


@pytest.fixture(scope="module")
def reference_activations():
    return read_storage(REF / "so_gait2392_walk_activation.sto")


@pytest.mark.parametrize("solver", BACKENDS)
def test_rigid_tendon_matches_opensim(solver, reference_activations):
    model = load("gait2392")
    res = static_optimization(model, *WALK, actuators=RESIDUALS, t0=0.5, t1=2.0, lowpass=6.0, solver=solver)
    ref = reference_activations
    assert np.abs(res.time - ref.time).max() < 1e-6
    act_ref = np.column_stack([ref.column(m) for m in res.muscle_names])
    ctl_ref = np.column_stack([ref.column(a) for a in res.actuator_names])
    rms = np.sqrt(np.mean((res.activation - act_ref) ** 2, axis=0))
    print(f"{solver}: activation RMS max {rms.max():.4f} ({res.muscle_names[rms.argmax()]}), "
          f"max abs {np.abs(res.activation - act_ref).max():.4f}; "
          f"controls RMS max {np.sqrt(np.mean((res.controls - ctl_ref) ** 2, axis=0)).max():.2e}")
    assert rms.max() < 0.005
    assert np.abs(res.activation - act_ref).max() < 0.02
    assert np.sqrt(np.mean((res.controls - ctl_ref) ** 2, axis=0)).max() < 0.01
    assert res.violation.max() < 1e-8
    assert np.all(res.status == "optimal")


def test_qp_problem_is_inspectable():
    A = np.array([[1.0, 2.0]])
    prob = build_frame_qp(A, np.array([1.0]), np.zeros(2), np.ones(2), np.ones(2))
    sol = qpsolvers.solve_problem(prob, solver=BACKENDS[0])
    # min a1^2 + a2^2 s.t. a1 + 2 a2 = 1  ->  a = (1, 2)/5
    np.testing.assert_allclose(sol.x, [0.2, 0.4], atol=1e-9)


def test_too_weak_model_is_flagged_not_hidden(tmp_path):
    """Without residual actuators and with a tiny external load mismatch the pelvis cannot be
    balanced by muscles: those frames are least-squares, flagged, with their violation."""
    model = load("gait2392")
    res = static_optimization(model, *WALK, t0=0.5, t1=0.7, lowpass=6.0)
    assert res.activation.shape == (res.time.size, model.nm)
    assert np.all(np.isfinite(res.activation))
    assert res.flagged.all()  # pelvis residual forces cannot come from muscles
    assert np.all(res.violation > 1.0)
    written = res.write(tmp_path, "weak")
    paths = res.output_files(tmp_path, "weak")
    assert written == list(paths.values()) and all(p.is_file() for p in written)
    status = read_storage(paths["status"])
    np.testing.assert_array_equal(status.column("status"), 1.0)
    np.testing.assert_allclose(status.column("equality_violation"), res.violation, rtol=1e-12)
    act = read_storage(paths["activation"])
    assert act.labels == res.muscle_names


def test_actuator_file_errors(tmp_path):
    from biomech.errors import DataError
    bad = tmp_path / "acts.xml"
    bad.write_text(RESIDUALS.read_text().replace("<body> pelvis </body>", "<body> saddle </body>", 1))
    with pytest.raises(DataError, match=r"acts.xml.*FX.*saddle"):
        read_actuators(bad, load("gait2392"))


def test_residual_actuators_generalized_forces():
    """FX pushes along -x of ground at a pelvis point: its generalized force on pelvis_tx is -100 N."""
    from biomech.model.actuators import actuator_generalized_forces
    model = load("gait2392")
    acts = read_actuators(RESIDUALS, model)
    q = model.default_q()
    T = actuator_generalized_forces(model, acts, q)[0]
    fx = acts.names.index("FX")
    assert T[model.coord_index("pelvis_tx"), fx] == pytest.approx(-100.0)
    mz = acts.names.index("MZ")
    assert abs(T[model.coord_index("pelvis_tilt"), mz]) == pytest.approx(80.0)
