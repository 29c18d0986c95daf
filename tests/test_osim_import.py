"""The .osim importer: every shared model loads; bad files give errors naming file, element and problem."""
import warnings

import numpy as np
import pytest

import biomech as bm
from biomech.errors import ModelError
from conftest import DATA, load

ALL_OSIM = sorted(DATA.rglob("*.osim"))


@pytest.mark.parametrize("path", ALL_OSIM, ids=[p.name for p in ALL_OSIM])
def test_every_bundled_model_loads(path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = bm.load_model(path)
    assert model.nq > 0 and len(model.body_names) > 0
    q = model.default_q()
    pos, rot = bm.body_poses(model, q)
    assert np.all(np.isfinite(pos))


def _write(tmp_path, text, name="bad.osim"):
    p = tmp_path / name
    p.write_text(text)
    return p


GOOD = (DATA / "arm26/arm26.osim").read_text()


@pytest.mark.parametrize("mutate, message", [
    (lambda s: s[: len(s) // 2], "not a valid XML file"),
    (lambda s: "<foo/>", "expected <OpenSimDocument>"),
    (lambda s: s.replace('Version="40000"', 'Version="30000"'), "OpenSim 3.x"),
    (lambda s: s.replace("<PinJoint", "<EllipsoidJoint").replace("</PinJoint>", "</EllipsoidJoint>")
     if "<PinJoint" in s else s.replace("<CustomJoint name=\"r_shoulder\"", "<EllipsoidJoint name=\"r_shoulder\"")
     .replace("</CustomJoint>", "</EllipsoidJoint>", 1), "EllipsoidJoint"),
    (lambda s: s.replace("<socket_parent_frame>/bodyset/r_humerus</socket_parent_frame>",
                         "<socket_parent_frame>/bodyset/no_such_body</socket_parent_frame>", 1), "no_such_body"),
    (lambda s: s.replace("<PathPoint name", "<FancyPathPoint name", 1).replace("</PathPoint>", "</FancyPathPoint>", 1),
     "FancyPathPoint"),
    (lambda s: s.replace("<mass>", "<mass>abc", 1), "must be a number"),
])
def test_malformed_osim_gives_clear_error(tmp_path, mutate, message):
    p = _write(tmp_path, mutate(GOOD))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        with pytest.raises(ModelError) as exc:
            bm.load_model(p)
    assert "bad.osim" in str(exc.value)
    assert message in str(exc.value)


def test_missing_file():
    with pytest.raises(ModelError, match="no_such.osim"):
        bm.load_model("no_such.osim")


def test_coordinate_motion_types_follow_opensim():
    """OpenSim 4.6 calls pelvis_tx of gait2392 'coupled' (a MultiplierFunction), of LaiArnold
    'translational'; LaiArnold's knee_angle_r_beta is coupled, hip_adduction_l (slope -1) rotational."""
    g = load("gait2392", muscles=False)
    la = load("laiarnold", muscles=False)
    assert g.coord_motion[g.coord_index("pelvis_tx")] == "coupled"
    assert g.coord_motion[g.coord_index("knee_angle_r")] == "rotational"
    assert la.coord_motion[la.coord_index("pelvis_tx")] == "translational"
    assert la.coord_motion[la.coord_index("knee_angle_r_beta")] == "coupled"
    assert la.coord_motion[la.coord_index("hip_adduction_l")] == "rotational"
