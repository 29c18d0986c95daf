"""``biomech analyze`` / ``biomech batch`` from markers and C3D files: marker inverse kinematics
first (identity with our own ``inverse_kinematics`` on the same .trc, and OpenSim 4.6's IK of
the walk within a small tolerance), scaling to a static trial first (identity with a direct
``scale_model`` call), C3D conversion first (identity with ``convert_c3d`` then the .trc path),
failure isolation in a batch, and the manifest keys' validation errors."""
from __future__ import annotations

import importlib.util
import json
import re
import warnings

import numpy as np
import pytest

from biomech.errors import DataError
from biomech.io.storage import read_storage
from biomech.pipeline.markers import IK_MARGIN
from conftest import DATA, REF

G = DATA / "gait2392"
TRC = G / "subject01_walk1.trc"
IK_SETUP = G / "subject01_Setup_IK.xml"
MODEL = G / "subject01_simbody.osim"
GENERIC = G / "gait2392_thelen2003muscle.osim"
STATIC = G / "subject01_static.trc"
SCALE_SETUP = G / "subject01_Setup_Scale.xml"
LOADS = G / "subject01_walk1_grf.xml"
T0, T1 = 0.5, 0.8
FAST = dict(tendon=["rigid"], muscle_analysis=False, task="walk", time_window=[T0, T1])
HAVE_EZC3D = importlib.util.find_spec("ezc3d") is not None


def _analyze(out, **values):
    from biomech.pipeline.analyze import analyze_trial
    from biomech.pipeline.config import trial_config

    cfg = trial_config({"name": "t", **FAST, **values})
    return analyze_trial(cfg, out, report=False)


def _load(path):
    import biomech as bm
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.load_model(path)


@pytest.fixture(scope="module")
def from_markers(tmp_path_factory):
    """``biomech analyze --markers`` of the walk with OpenSim's IK setup (the command line)."""
    from biomech.cli import main
    out = tmp_path_factory.mktemp("from_markers")
    rc = main(["analyze", "--model", str(MODEL), "--markers", str(TRC), "--ik-setup", str(IK_SETUP),
               "--external-loads", str(LOADS), "--t0", str(T0), "--t1", str(T1), "--task", "walk",
               "--tendon", "rigid", "--no-muscle-analysis", "--no-report", "--name", "walk",
               "--out", str(out)])
    assert rc == 0
    return out, json.loads((out / "summary.json").read_text())


def test_markers_trial_equals_analysis_of_our_own_ik_result(from_markers, tmp_path):
    from biomech.tools.inverse_kinematics import inverse_kinematics
    from biomech.io.ik_setup import read_ik_setup
    from biomech.io.trc import read_trc

    out, s = from_markers
    assert s["status"] == "ok", s["errors"]
    assert s["files"]["ik"] == "walk_ik.mot" and (out / "walk_ik_marker_errors.sto").is_file()
    ik = s["inverse_kinematics"]
    assert ik["weights"] == "ik_setup" and len(ik["markers"]) == 31 and ik["unconverged_frames"] == 0
    # our own IK on the same markers, written, then analysed as a coordinates file
    res = inverse_kinematics(_load(MODEL), read_trc(TRC), read_ik_setup(IK_SETUP), t0=T0 - IK_MARGIN,
                             t1=T1 + IK_MARGIN)
    mot, _ = res.write(tmp_path, "direct")
    s2 = _analyze(tmp_path / "from_mot", coordinates=str(mot), model=str(MODEL), external_loads=str(LOADS))
    a, b = read_storage(out / "walk_ik.mot"), read_storage(mot)
    np.testing.assert_array_equal(a.data, b.data)
    id_a, id_b = read_storage(out / s["files"]["id"]), read_storage(tmp_path / "from_mot" / s2["files"]["id"])
    np.testing.assert_array_equal(id_a.time, id_b.time)
    np.testing.assert_array_equal(id_a.data, id_b.data)  # identical joint moments
    act = s["files"]["static_optimization"]["rigid"]["activation"]
    np.testing.assert_array_equal(read_storage(out / act).data,
                                  read_storage(tmp_path / "from_mot" / s2["files"]["static_optimization"]["rigid"]
                                               ["activation"]).data)
    assert ik["marker_error_rms_max_m"] == pytest.approx(float(np.nanmax(res.marker_error_rms)), rel=1e-12)


def test_markers_trial_ik_agrees_with_opensim(from_markers):
    """OpenSim 4.6 InverseKinematicsTool, same model, markers and setup
    (tests/reference/make_inverse_kinematics.py)."""
    out, s = from_markers
    ours = read_storage(out / "walk_ik.mot")
    ref = read_storage(REF / "ik_gait2392_walk.mot")
    assert ours.time[0] <= T0 - IK_MARGIN + 1e-9 and ours.time[-1] >= T1 + IK_MARGIN - 1e-9  # the margin is solved
    both = np.flatnonzero((ours.time >= ref.time[0] - 1e-9) & (ours.time <= ref.time[-1] + 1e-9))
    assert both.size >= 19
    rows = [int(np.argmin(np.abs(ref.time - t))) for t in ours.time[both]]
    np.testing.assert_allclose(ref.time[rows], ours.time[both], atol=1e-9)
    rot = [c for c in ours.labels if not c.endswith(("_tx", "_ty", "_tz"))]
    d_rot = np.array([ours.column(c)[both] - ref.column(c)[rows] for c in rot])  # degrees
    d_tr = np.array([ours.column(c)[both] - ref.column(c)[rows] for c in ("pelvis_tx", "pelvis_ty", "pelvis_tz")])
    assert np.sqrt(np.mean(d_rot ** 2)) < 0.05 and np.abs(d_rot).max() < 0.3  # measured 0.011, 0.14
    assert np.abs(d_tr).max() < 1e-4  # m (measured 1.9e-5)


def test_default_weights_and_garbage_markers(tmp_path):
    from biomech.tools.inverse_kinematics import inverse_kinematics
    from biomech.io.trc import read_trc, write_trc

    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        # a .trc given as "coordinates" is taken as the markers (auto-detection by extension)
        s = _analyze(tmp_path / "a", coordinates=str(TRC), model=str(MODEL), external_loads=str(LOADS))
    assert s["status"] == "ok" and s["inverse_kinematics"]["weights"].startswith("1 for every")
    assert any("model markers not in subject01_walk1.trc" in w and "R.Knee.Lat" in w for w in s["warnings"])
    table = read_trc(TRC)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = inverse_kinematics(_load(MODEL), table, None, t0=T0 - IK_MARGIN, t1=T1 + IK_MARGIN)
    np.testing.assert_array_equal(read_storage(tmp_path / "a" / "t_ik.mot").data,
                                  np.where([m == "rotational" for m in res.coord_motion], np.rad2deg(res.q), res.q))
    # markers of another marker set: a clear error naming what is missing
    keep = 5
    names = [n if k < keep else f"X{k}" for k, n in enumerate(table.marker_names)]
    write_trc(tmp_path / "few.trc", table.time, names, table.xyz, units="mm", rate=table.rate)
    with pytest.raises(DataError, match=r"only \d marker\(s\) of .*few.trc are in model .* needs at least 8"):
        _analyze(tmp_path / "b", markers=str(tmp_path / "few.trc"), model=str(MODEL))


def test_session_scales_once_and_isolates_a_broken_trial(tmp_path):
    from biomech.io.trc import read_trc, write_trc
    from biomech.pipeline.batch import run_batch
    from biomech.pipeline.scale import scale_model

    t = read_trc(TRC)
    write_trc(tmp_path / "garbage.trc", t.time, [f"M{k}" for k in range(len(t.marker_names))], t.xyz,
              units="mm", rate=t.rate)
    (tmp_path / "session.toml").write_text(f"""
schema_version = 1
name = "scaled"
[defaults]
tendon = ["rigid"]
muscle_analysis = false
time_window = [{T0}, {T1}]
task = "walk"
external_loads = "{LOADS}"
[subjects.s01]
model = "{GENERIC}"
static_markers = "{STATIC}"
scale_setup = "{SCALE_SETUP}"
mass = 72.6
[[trial]]
name = "walk"
subject = "s01"
markers = "{TRC}"
ik_setup = "{IK_SETUP}"
[[trial]]
name = "broken"
subject = "s01"
markers = "garbage.trc"
[[trial]]
name = "unscaled"
model = "{MODEL}"
coordinates = "{G / 'subject01_walk1_ik.mot'}"
[subjects.s02]
model = "{GENERIC}"
static_markers = "no_such_static.trc"
scale_setup = "{SCALE_SETUP}"
[[trial]]
name = "s02_walk"
subject = "s02"
markers = "{TRC}"
""")
    res = run_batch(tmp_path / "session.toml", tmp_path / "out", workers=0, report=False, progress=False)
    status = {r["name"]: r["status"] for r in res.records}
    assert status == {"walk": "ok", "broken": "failed", "unscaled": "ok", "s02_walk": "failed"}
    err = json.loads((tmp_path / "out" / "broken" / "error.json").read_text())
    assert err["type"] == "DataError" and "garbage.trc" in err["message"] and "needs at least" in err["message"]
    err = json.loads((tmp_path / "out" / "s02_walk" / "error.json").read_text())
    assert re.search(r"scaling the model of subject 's02' failed: DataError: .*static_markers file "
                     r".*no_such_static.trc does not exist", err["message"]), err["message"]
    scaled = tmp_path / "out" / "scaled_models" / "s01_scaled.osim"
    s = json.loads((tmp_path / "out" / "walk" / "summary.json").read_text())
    assert s["model"]["source"] == str(scaled) and s["scaling"]["label"] == "s01"
    # the same scaling, called directly
    direct = scale_model(SCALE_SETUP, model_file=GENERIC, out=tmp_path / "direct.osim")
    f = direct.factors
    np.testing.assert_array_equal([s["scaling"]["factors"][b] for b in f.body_names], f.factors)
    assert not np.allclose(f.factors, 1.0)
    a, b = _load(scaled), _load(tmp_path / "direct.osim")
    np.testing.assert_array_equal(a.body_mass, b.body_mass)
    assert a.marker_names == b.marker_names
    from biomech.model.kinematics import marker_positions
    np.testing.assert_array_equal(marker_positions(a, a.default_q()), marker_positions(b, b.default_q()))
    # a rerun reuses the scaled model and skips the finished trials
    mtime = scaled.stat().st_mtime_ns
    again = run_batch(tmp_path / "session.toml", tmp_path / "out", workers=0, report=False, progress=False)
    assert {r["name"]: r["status"] for r in again.records} == {"walk": "skipped", "broken": "failed",
                                                              "unscaled": "skipped", "s02_walk": "failed"}
    assert scaled.stat().st_mtime_ns == mtime


def test_marker_set_and_mass_without_a_scale_setup(tmp_path):
    """Marker set + static trial + mass: the markers placed on the static pose (each coincides
    with its experimental mean position there), masses normalised, segments not resized."""
    from biomech.io.storage import read_storage as rs
    from biomech.io.trc import read_trc
    from biomech.model.kinematics import marker_positions

    s = _analyze(tmp_path, model=str(GENERIC), static_markers=str(STATIC), mass=80.0,
                 marker_set=str(G / "gait2392_Scale_MarkerSet.xml"), markers=str(TRC), external_loads=str(LOADS))
    assert s["status"] == "ok"
    model = _load(tmp_path / "t_scaled.osim")
    assert s["model"]["source"] == str(tmp_path / "t_scaled.osim")
    assert model.total_mass == pytest.approx(80.0, rel=1e-12)
    assert np.all(np.array(list(s["scaling"]["factors"].values())) == 1.0)
    pose = rs(tmp_path / "t_static_pose.mot")
    q = np.where(model.coord_is_rotational, np.deg2rad(pose.data[0]), pose.data[0])
    static = read_trc(STATIC)
    mean = np.nanmean(static.xyz, axis=0)  # the whole static trial (no time range without a setup)
    p = marker_positions(model, q)
    idx = [static.marker_names.index(n) for n in model.marker_names]
    np.testing.assert_allclose(p, mean[idx], atol=1e-9)


@pytest.mark.skipif(not HAVE_EZC3D, reason="ezc3d not installed (pip install biomech[c3d])")
def test_c3d_trial_equals_converted_files_then_markers(tmp_path):
    """The JA1 sprinter C3D on gait2392 carrying markers named as the sprinter's (an
    anatomical stand-in: ASIS, sacrum, epicondyles, malleoli, heels, toes, metatarsals,
    shoulders), 0.3 s of the run."""
    from biomech.io.c3d_convert import convert_c3d
    from biomech.io.osim_write import OsimDocument

    names = {"RASI": "R.ASIS", "LASI": "L.ASIS", "SACR": "V.Sacral", "MAN": "Sternum", "RSH": "R.Acromium",
             "LSH": "L.Acromium", "RLEPI": "R.Knee.Lat", "LLEPI": "L.Knee.Lat", "RLMAL": "R.Ankle.Lat",
             "LLMAL": "L.Ankle.Lat", "RHEEL": "R.Heel", "LHEEL": "L.Heel", "RTOE": "R.Toe.Tip",
             "LTOE": "L.Toe.Tip", "RP1MT": "R.Toe.Med", "LP1MT": "L.Toe.Med", "RP5MT": "R.Toe.Lat",
             "LP5MT": "L.Toe.Lat"}
    doc = OsimDocument.read(MODEL)
    for new, old in names.items():
        m = doc.marker(old)
        doc.put_marker(new, m.findtext("socket_parent_frame"), doc.vector(m, "location", 3), False)
    doc.remove_markers([m.get("name") for m in doc.markers() if m.get("name") not in names])
    model = str(doc.write(tmp_path / "ja1_model.osim"))
    c3d = DATA / "c3d-sprinter" / "JA1Gait35.c3d"
    run = dict(model=model, task="run", time_window=[3.7, 4.0], c3d_rotation="y-forward-z-up")
    s = _analyze(tmp_path / "c3d", c3d=str(c3d), **run)
    assert s["status"] == "ok", s["errors"]
    assert s["c3d"]["plates"] == {"ForcePlate2": "calcn_r", "ForcePlate4": "calcn_l", "ForcePlate7": "calcn_r",
                                  "ForcePlate8": "calcn_l"}
    assert any("RTOE: 1 gap" in w for w in s["warnings"])  # the converter's warnings are kept
    assert sorted(s["inverse_kinematics"]["markers"]) == sorted(names)
    assert s["inverse_kinematics"]["marker_error_rms_max_m"] < 0.06  # a stand-in model, not the sprinter's
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        conv = convert_c3d(c3d, tmp_path / "conv", rotation="y-forward-z-up")
    s2 = _analyze(tmp_path / "trc", markers=str(conv["trc"]), external_loads=str(conv["external_loads"]),
                  **{k: v for k, v in run.items() if k != "c3d_rotation"})
    a = read_storage(tmp_path / "c3d" / s["files"]["id"])
    b = read_storage(tmp_path / "trc" / s2["files"]["id"])
    np.testing.assert_array_equal(a.data, b.data)
    # a plate mapping given by hand replaces the assignment by markers; a wrong one is an error
    s3 = _analyze(tmp_path / "mapped", c3d=str(c3d), c3d_plates={"2": "calcn_l", "7": "none"}, **run)
    assert s3["c3d"]["plates"] == {"ForcePlate2": "calcn_l", "ForcePlate4": "calcn_l", "ForcePlate8": "calcn_l"}
    with pytest.raises(DataError, match="mapping names plate 12"):
        _analyze(tmp_path / "bad", c3d=str(c3d), c3d_plates={"12": "calcn_r"}, **run)


def test_manifest_keys_are_validated():
    from biomech.pipeline.config import trial_config

    base = {"name": "t", "model": str(MODEL)}
    cases = [({"coordinates": "a.mot", "markers": "a.trc"}, "exactly one of coordinates .* got coordinates, markers"),
             ({}, "exactly one of coordinates .* got none"),
             ({"markers": "a.mot"}, r"markers = 'a.mot' should be a .trc file"),
             ({"c3d": "a.c3d", "c3d_rotation": "sideways"}, "c3d_rotation 'sideways' is not one of"),
             ({"c3d": "a.c3d", "c3d_plates": {"left": "calcn_l"}}, "c3d_plates must map plate numbers"),
             ({"markers": "a.trc", "static_markers": "s.trc"}, "scaling needs a scale_setup, or a marker_set"),
             ({"markers": "a.trc", "static_markers": "s.trc", "marker_set": "m.xml"}, "needs the subject's mass"),
             ({"markers": "a.trc", "model": "lowerlimb43", "scale_setup": "s.xml"}, "not the bundled model")]
    for extra, pattern in cases:
        with pytest.raises(DataError, match=pattern):
            trial_config({**base, **extra})
    c = trial_config({**base, "coordinates": "walk.c3d", "c3d_plates": {"2": "calcn_r", "1": None}})
    assert c.c3d.endswith("walk.c3d") and c.coordinates is None and c.motion_source == "c3d"
    assert c.settings()["c3d_plates"] == {"1": "none", "2": "calcn_r"}


def test_session_with_plates_round_trips(tmp_path):
    from biomech.pipeline.config import trial_config
    from biomech.pipeline.session import load_session, make_session, write_session

    c = trial_config({"name": "t", "model": str(MODEL), "c3d": str(tmp_path / "x.c3d"), "c3d_plates": {"3": "calcn_l"},
                      "ik_setup": str(IK_SETUP)})
    back = load_session(write_session(make_session("s", [c]), tmp_path / "s.toml"))
    assert back.trials[0] == c
    assert re.search(r'c3d_plates = \{"3" = "calcn_l"\}', (tmp_path / "s.toml").read_text())
