"""The common surface of results and tables: write(out_dir, name) returns the paths it wrote;
to_pandas() holds the same numbers with a time index, named columns and units; reprs are short;
MuscleGeometry names its axes; inverse_kinematics takes a .trc path with t0/t1 as keywords."""
import numpy as np
import pytest

import biomech as bm
from biomech.io.storage import read_storage
from biomech.io.trc import read_trc
from conftest import DATA, load

pd = pytest.importorskip("pandas")

WALK = DATA / "gait2392/subject01_walk1_ik.mot"
GRF = DATA / "gait2392/subject01_walk1_grf.xml"
TRC = DATA / "gait2392/subject01_walk1.trc"
IK_SETUP = DATA / "gait2392/subject01_Setup_IK.xml"
ACTS = DATA / "gait2392/gait2392_SO_Residual_Actuators.xml"
REPR_LIMIT = 300


@pytest.fixture(scope="module")
def model():
    return load("gait2392")


def _check_frame(df, time, columns, values):
    assert isinstance(df, pd.DataFrame) and df.index.name == "time"
    np.testing.assert_array_equal(df.index.to_numpy(), time)
    assert list(df.columns[:len(columns)]) == list(columns)
    np.testing.assert_array_equal(df[list(columns)].to_numpy(), values)
    assert set(df.attrs["units"]) >= set(columns)


def _check_written(paths):
    assert isinstance(paths, list) and paths
    for p in paths:
        assert p.is_file() and p.stat().st_size > 0


def test_inverse_dynamics_result(model, tmp_path):
    res = bm.inverse_dynamics(model, WALK, GRF, t0=0.6, t1=0.7, lowpass=6.0)
    _check_frame(res.to_pandas(), res.time, res.labels, res.tau)
    assert res.to_pandas().attrs["units"]["knee_angle_r_moment"] == "N m"
    paths = res.write(tmp_path, "walk")
    _check_written(paths)
    assert [p.name for p in paths] == ["walk_id.sto", "walk_id_residuals.sto"]
    np.testing.assert_allclose(read_storage(paths[0]).column("knee_angle_r_moment"), res.column("knee_angle_r"),
                               rtol=1e-6, atol=1e-6)
    assert len(repr(res)) < REPR_LIMIT


@pytest.mark.parametrize("tendon", ["rigid", "compliant"])
def test_static_optimization_result(model, tmp_path, tendon):
    res = bm.static_optimization(model, WALK, GRF, actuators=ACTS, t0=0.6, t1=0.65, lowpass=6.0, tendon=tendon,
                                 reserves=10.0 if tendon == "compliant" else None)
    df = res.to_pandas()
    _check_frame(df, res.time, res.muscle_names, res.activation)
    np.testing.assert_array_equal(df.attrs["force"][res.muscle_names].to_numpy(), res.muscle_force)
    assert list(df["status"]) == list(res.status)
    paths = res.write(tmp_path, "walk")
    _check_written(paths)
    assert paths == list(res.output_files(tmp_path, "walk").values())
    assert len(repr(res)) < REPR_LIMIT
    details = {"rigid": "RigidDetails", "compliant": "CompliantDetails"}[tendon]
    assert type(res.details).__name__ == details
    with pytest.warns(DeprecationWarning):
        assert set(res.extras) >= {"tau_id", "free"}


def test_inverse_kinematics_takes_a_trc_path_and_keyword_window(model, tmp_path):
    res = bm.inverse_kinematics(model, TRC, IK_SETUP, t0=1.0, t1=1.03)
    ref = bm.inverse_kinematics(model, read_trc(TRC), bm.read_ik_setup(IK_SETUP), t0=1.0, t1=1.03)
    np.testing.assert_array_equal(res.q, ref.q)
    with pytest.raises(TypeError):
        bm.inverse_kinematics(model, TRC, None, 1.0, 1.03)  # t0, t1 are keywords
    _check_frame(res.to_pandas(), res.time, res.coord_names, res.q)
    _check_written(res.write(tmp_path, "walk"))
    assert len(repr(res)) < REPR_LIMIT


def test_simulation_result(model, tmp_path):
    res = bm.simulate(model, None, None, t0=0.0, t1=0.01, locked=list(model.coord_names), t_eval=[0.0, 0.005, 0.01])
    _check_frame(res.to_pandas(), res.time, res.coord_names, res.q)
    _check_written(res.write(tmp_path, "sim"))
    assert len(repr(res)) < REPR_LIMIT


def test_tables_to_pandas_and_repr():
    table = read_storage(WALK)
    _check_frame(table.to_pandas(), table.time, table.labels, table.data)
    assert table.to_pandas().attrs["in_degrees"] == table.in_degrees
    markers = read_trc(TRC)
    df = markers.to_pandas()
    np.testing.assert_array_equal(df.to_numpy(), markers.xyz.reshape(markers.n_frames, -1))
    assert df.columns[0] == f"{markers.marker_names[0]}_X" and df.attrs["units"][df.columns[0]] == "m"
    assert len(repr(table)) < REPR_LIMIT and len(repr(markers)) < REPR_LIMIT


def test_model_repr_is_short_and_summary_is_the_long_form(model):
    assert len(repr(model)) < REPR_LIMIT and "92 muscles" in repr(model)
    assert model.name in model.summary() and len(model.summary().splitlines()) >= 4


def test_muscle_geometry_names_its_axes(model):
    q = np.tile(model.default_q(), (3, 1))
    geo = bm.muscle_geometry(model, q)
    assert geo.muscle_names == tuple(model.muscles.names) and geo.coord_names == tuple(model.coord_names)
    m, c = model.muscles.names[5], model.coord_names.index("knee_angle_r")
    np.testing.assert_array_equal(geo.moment_arm(model.muscles.names[5], "knee_angle_r"), geo.moment_arms[:, 5, c])
    assert m in geo.muscle_names and len(repr(geo)) < REPR_LIMIT
