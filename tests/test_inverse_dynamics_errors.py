"""Trials that do not fit the model get errors that say exactly what is wrong."""
import numpy as np
import pytest

import biomech as bm
from biomech.errors import DataError
from biomech.io.storage import read_storage, write_storage
from conftest import DATA, load

WALK = DATA / "gait2392/subject01_walk1_ik.mot"
GRF = DATA / "gait2392/subject01_walk1_grf.xml"


def test_missing_coordinate_is_named(tmp_path):
    t = read_storage(WALK)
    keep = [i for i, lab in enumerate(t.labels) if lab != "knee_angle_r"]
    p = tmp_path / "walk_no_knee.mot"
    write_storage(p, t.time, [t.labels[i] for i in keep], t.data[:, keep], in_degrees=True)
    with pytest.raises(DataError, match=r"walk_no_knee.mot.*knee_angle_r.*missing"):
        bm.inverse_dynamics(load("gait2392", muscles=False), p, GRF)


def test_coordinates_from_another_model():
    """The 2D model's IK file lacks most 3D coordinates: all of them are named."""
    ik2d = DATA / "gait10dof18musc/reference/IK/subject01_walk_IK.mot"
    with pytest.raises(DataError, match=r"hip_adduction_r.*hip_rotation_r.*missing"):
        bm.inverse_dynamics(load("gait2392", muscles=False), ik2d, None)


def test_load_on_unknown_body(tmp_path):
    xml = GRF.read_text().replace("<applied_to_body> calcn_r </applied_to_body>", "<applied_to_body> hoof_r </applied_to_body>")
    xml = xml.replace("subject01_walk1_grf.mot", str(DATA / "gait2392/subject01_walk1_grf.mot"))
    p = tmp_path / "grf_bad.xml"
    p.write_text(xml)
    with pytest.raises(DataError, match=r"grf_bad.xml.*hoof_r.*not a body"):
        bm.inverse_dynamics(load("gait2392", muscles=False), WALK, p, t0=0.5, t1=2.0)


@pytest.mark.parametrize("t0, t1, says", [(10.0, 11.0, "outside the data"), (0.0, 1.0, "outside the data"),
                                          (2.0, 1.0, "t0 = 2 s is after t1 = 1 s")])
def test_window_outside_data(t0, t1, says):
    with pytest.raises(DataError, match=says):
        bm.inverse_dynamics(load("gait2392", muscles=False), WALK, GRF, t0=t0, t1=t1)


def test_nan_in_coordinates_is_refused(tmp_path):
    t = read_storage(WALK)
    data = t.data.copy()
    data[5, 3] = np.nan
    p = tmp_path / "walk_nan.mot"
    write_storage(p, t.time, t.labels, data, in_degrees=True)
    with pytest.warns(UserWarning):
        with pytest.raises(DataError, match="NaN"):
            bm.inverse_dynamics(load("gait2392", muscles=False), p, GRF)
