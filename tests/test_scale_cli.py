"""``biomech scale`` and the ScaleTool setup reader: the shipped setup end to end, and errors
that name the file and the element."""

import numpy as np
import pytest

import biomech as bm
from biomech.io.scale_setup import read_marker_set, read_scale_setup
from biomech.cli.scale import main
from biomech.pipeline.scale import scale_model
from conftest import DATA, REF, reference

SETUP = DATA / "gait2392" / "subject01_Setup_Scale.xml"
GENERIC = DATA / "gait2392" / "gait2392_thelen2003muscle.osim"

def test_read_shipped_setup():
    s = read_scale_setup(SETUP)
    assert s.name == "subject01" and s.mass == 72.6
    assert s.model_file == DATA / "gait2392" / "gait2392_simbody.osim"  # named, not shipped in data/
    assert s.scaler.scaling_order == ("measurements", "manualScale")
    assert [m.name for m in s.scaler.measurements] == ["torso", "pelvis", "thigh", "shank", "foot"]
    assert s.scaler.measurements[2].marker_pairs == (("R.ASIS", "R.Knee.Lat"), ("L.ASIS", "L.Knee.Lat"))
    assert s.scaler.measurements[2].body_scales[0] == ("femur_r", "XYZ")
    assert [m.segment for m in s.scaler.manual_scales] == ["femur_r", "femur_l", "tibia_r", "tibia_l"]
    assert s.scaler.time_range == (1.0, 2.0) and s.scaler.preserve_mass_distribution
    assert s.placer.apply and s.placer.max_marker_movement == -1.0
    assert len(s.placer.tasks.marker_weights) == 39 and s.placer.tasks.marker_weights["R.ASIS"] == 1000.0
    markers = read_marker_set(s.marker_set_file)
    assert len(markers) == 39 and markers[0].name == "Sternum" and markers[0].frame == "torso"

def test_cli_scales_the_shipped_setup(tmp_path, capsys):
    out = tmp_path / "subject01_scaled.osim"
    rc = main(["--setup", str(SETUP), "--model", str(GENERIC), "--out", str(out),
               "--scale-set", str(tmp_path / "scale_set.xml"), "--static-motion", str(tmp_path / "static.mot")])
    assert rc == 0
    text = capsys.readouterr().out
    assert "measurement thigh: 1.070633" in text and "39 markers moved" in text
    model = bm.load_model(out)
    ref = reference("scale_gait2392.npz")
    assert model.total_mass == pytest.approx(72.6, rel=1e-12)
    np.testing.assert_allclose(model.body_mass, ref["body_mass"], rtol=1e-12)
    # the scale-set file holds the factors
    from xml.etree import ElementTree as ET
    scales = {s.findtext("segment"): [float(v) for v in s.findtext("scales").split()]
              for s in ET.parse(tmp_path / "scale_set.xml").getroot().iter("Scale")}
    np.testing.assert_allclose([scales[b] for b in ref["body_names"]], ref["scale_factors"], rtol=1e-15)
    q = bm.io.storage.read_storage(tmp_path / "static.mot")
    assert q.data.shape == (1, model.nq)

def test_cli_reports_missing_generic_model(tmp_path, capsys):
    rc = main(["--setup", str(SETUP), "--out", str(tmp_path / "x.osim")])
    assert rc == 2
    err = capsys.readouterr().err
    assert "gait2392_simbody.osim" in err and "not found" in err

def _setup_with(tmp_path, old: str, new: str):
    text = (REF / "setup_scale_gait2392.xml").read_text()
    assert old in text
    path = tmp_path / "setup.xml"
    path.write_text(text.replace(old, new, 1).replace("../../../data", str(DATA)))
    return path

@pytest.mark.parametrize("old,new,expect", [
    ("measurements manualScale", "measurements manual", "'manual' unknown"),
    ("<markers> R.ASIS L.ASIS </markers>", "<markers> R.ASIS </markers>", "MarkerPair must name two markers"),
    ("<scales>       1.14724000       1.14724000       1.14724000 </scales>", "<scales> 1.1 1.2 </scales>",
     "three factors"),
    ("<axes> X Y Z </axes>", "<axes> X W </axes>", "<axes> must be some of X Y Z"),
    ("<time_range>       1.00000000       2.00000000 </time_range>", "<time_range> 2 1 </time_range>",
     "before start"),
])
def test_setup_errors_name_the_element(tmp_path, old, new, expect):
    path = _setup_with(tmp_path, old, new)
    with pytest.raises(bm.DataError) as e:
        read_scale_setup(path)
    assert str(path) in str(e.value) and expect in str(e.value)

def test_not_a_scale_setup(tmp_path):
    with pytest.raises(bm.DataError, match="no <ScaleTool>"):
        read_scale_setup(DATA / "gait2392" / "subject01_Setup_IK.xml")
    with pytest.raises(bm.DataError, match="file not found"):
        read_scale_setup(tmp_path / "nope.xml")

def test_measurement_with_unknown_marker_is_skipped_with_a_warning(tmp_path):
    path = _setup_with(tmp_path, "<markers> R.ASIS L.ASIS </markers>", "<markers> R.ASIS NoSuchMarker </markers>")
    with pytest.warns(UserWarning, match="measurement 'pelvis' not used.*'NoSuchMarker' is not in the model"):
        res = scale_model(path)
    assert res.factors.skipped == ("pelvis",)
    np.testing.assert_array_equal(res.factors.of("pelvis"), [1, 1, 1])

@pytest.mark.filterwarnings("ignore:marker tasks without a marker")
def test_marker_missing_from_static_trial_is_deleted(tmp_path):
    """MarkerPlacer deletes model markers the static trial lacks (Model::deleteUnusedMarkers)."""
    trc = tmp_path / "static.trc"
    lines = (DATA / "gait2392" / "subject01_static.trc").read_text().splitlines()
    lines[3] = lines[3].replace("Top.Head", "Top.Hat")
    trc.write_text("\n".join(lines) + "\n")
    path = _setup_with(tmp_path, "", "")
    path.write_text(path.read_text().replace(str(DATA / "gait2392" / "subject01_static.trc"), str(trc)))
    with pytest.warns(UserWarning, match="measurement 'torso' not used"):
        res = scale_model(path)
    assert res.markers_deleted == ("Top.Head",)
    assert res.document.marker("Top.Head") is None and len(res.document.markers()) == 38

def test_max_marker_movement_only_warns(tmp_path):
    """OpenSim's MarkerData::averageFrames warns about markers that move more than
    max_marker_movement (file units, here mm) over the averaged frames; the placement is the same."""
    path = _setup_with(tmp_path, "<max_marker_movement>      -1.00000000 </max_marker_movement>",
                       "<max_marker_movement> 2.0 </max_marker_movement>")
    with pytest.warns(UserWarning, match=r"movement of marker .* mm \(max_marker_movement = 2\)"):
        res = scale_model(path)
    ref = scale_model(REF / "setup_scale_gait2392.xml")
    for m in ref.document.markers():
        n = m.get("name")
        np.testing.assert_array_equal(res.document.vector(res.document.marker(n), "location", 3),
                                      ref.document.vector(m, "location", 3))
