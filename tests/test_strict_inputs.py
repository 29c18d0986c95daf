"""Hostile inputs (issue #19): each gets its exact verdict — the error type and a message that
names the file, element or option — or its flag, and no output file is left truncated or mixed.

Tiny synthetic files derived from the bundled gait2392 walk, short windows (see
tests/test_strict_outputs.py for writes, locks and reruns and tests/test_batch_signals.py for
SIGINT/SIGTERM)."""
from __future__ import annotations

import re
import warnings

import numpy as np
import pytest
from pathlib import Path

import biomech as bm
import biomech.validate as validate
from biomech.errors import DataError, ModelError
from biomech.io.storage import read_storage, write_storage
from conftest import DATA, load

WALK = DATA / "gait2392/subject01_walk1_ik.mot"
GRF = DATA / "gait2392/subject01_walk1_grf.xml"
GRF_MOT = DATA / "gait2392/subject01_walk1_grf.mot"
OSIM = DATA / "gait2392/subject01_simbody.osim"
DJ_IK = DATA / "opencap-dropjump/DJ1_ik.mot"
W = dict(t0=0.6, t1=0.66)


def _id(model=None, coords=WALK, loads=GRF, **kw):
    return bm.inverse_dynamics(model or load("gait2392", muscles=False), coords, loads, **{**W, **kw})


def _so(coords=WALK, **kw):
    return bm.static_optimization(load("gait2392"), coords, GRF, **{**W, "reserves": 100.0, **kw})


def _cso(coords=WALK, **kw):
    return bm.static_optimization(load("gait2392"), coords, GRF,
                                  **{**W, "reserves": 100.0, "tendon": "fully-activated", **kw})


def _ma(tmp_path, coords=WALK, **kw):
    from biomech.tools.analyses import muscle_analysis
    return muscle_analysis(load("gait2392"), coords, tmp_path / "ma", **{**W, **kw})


ENTRY = {"inverse_dynamics": lambda tmp, **kw: _id(**kw), "static_optimization": lambda tmp, **kw: _so(**kw),
         "compliant_static_optimization": lambda tmp, **kw: _cso(**kw),
         "muscle_analysis": lambda tmp, **kw: _ma(tmp, **kw)}


# ---------------------------------------------------------------- options: one verdict everywhere

@pytest.mark.parametrize("entry", list(ENTRY))
@pytest.mark.parametrize("value", [0, 0.0, -6.0, float("nan"), float("inf"), True, "six"])
def test_lowpass_refused_everywhere_with_the_same_words(entry, value, tmp_path):
    with pytest.raises(DataError) as e:
        ENTRY[entry](tmp_path, lowpass=value)
    assert str(e.value) == f"lowpass = {value!r}: {validate.EXPECT['lowpass']}"
    assert not (tmp_path / "ma").exists() or not any((tmp_path / "ma").iterdir())


def test_lowpass_at_or_above_nyquist_is_refused():
    with pytest.raises(DataError, match=r"walk1_ik.mot: lowpass = 31 Hz is not below the Nyquist frequency 30 Hz"):
        _id(lowpass=31.0)


@pytest.mark.parametrize("entry", ["static_optimization", "compliant_static_optimization"])
@pytest.mark.parametrize("value", [float("nan"), -1.0, float("inf"), "many"])
def test_reserves_refused(entry, value, tmp_path):
    with pytest.raises(DataError) as e:
        ENTRY[entry](tmp_path, reserves=value)
    assert str(e.value) == f"reserves = {value!r}: {validate.EXPECT['reserves']}"


@pytest.mark.parametrize("entry", list(ENTRY))
def test_coordinates_of_another_model_are_refused(entry, tmp_path):
    with pytest.raises(DataError, match=r"DJ1_ik.mot: column\(s\) .*knee_angle_r_beta.* are not coordinates of "
                                        r"model '.*'.*another model"):
        ENTRY[entry](tmp_path, coords=DJ_IK, t0=None, t1=None)


def test_body_kinematics_refuses_another_models_coordinates(tmp_path):
    from biomech.tools.analyses import body_kinematics
    with pytest.raises(DataError, match=r"DJ1_ik.mot: column\(s\).*another model"):
        body_kinematics(load("gait2392", muscles=False), DJ_IK, tmp_path)
    assert not list(tmp_path.iterdir())


def test_extra_columns_with_the_explicit_opt_in(tmp_path):
    t = read_storage(WALK)
    p = tmp_path / "extra.mot"
    write_storage(p, t.time, t.labels + ["not_a_coordinate"], np.column_stack([t.data, t.data[:, :1]]),
                  in_degrees=True)
    with pytest.raises(DataError, match="not_a_coordinate are not coordinates"):
        _id(coords=p)
    a, b = _id(coords=p, allow_extra_columns=True), _id()
    np.testing.assert_array_equal(a.tau, b.tau)


# ---------------------------------------------------------------- data sanity

def _walk_copy(tmp_path, name="w.mot", header=None, in_degrees=True, change=None, version=True):
    t = read_storage(WALK)
    data = t.data.copy()
    if change:
        change(t, data)
    p = tmp_path / name
    write_storage(p, t.time, t.labels, data, in_degrees=in_degrees)
    text = p.read_text()
    if header == "none":  # version=1 and no inDegrees line: OpenSim reads radians
        text = re.sub(r"inDegrees=\w+\n", "", text)
    p.write_text(text)
    return p


def test_mot_without_indegrees_holding_degrees_is_refused_with_the_fix(tmp_path):
    p = _walk_copy(tmp_path, header="none")
    with pytest.raises(DataError, match=r"w.mot: the header has no inDegrees line and rotational column\(s\) "
                                        r"pelvis_tilt.* look like degrees; add 'inDegrees=yes'"):
        _id(coords=p)


def test_mot_saying_radians_holding_degrees_warns_loudly(tmp_path):
    p = _walk_copy(tmp_path, in_degrees=False)
    with pytest.warns(UserWarning, match=r"w.mot: rotational column\(s\) .* exceed 2 pi rad although the header "
                                         r"says inDegrees=no.*set 'inDegrees=yes'"):
        _id(coords=p)


@pytest.mark.parametrize("value", [1e300, -1e300, 1e5])
def test_implausible_coordinate_value_is_named(tmp_path, value):
    def change(t, data):
        data[20, t.labels.index("knee_angle_r")] = value
    p = _walk_copy(tmp_path, change=change)
    with pytest.raises(DataError, match=rf"w.mot: knee_angle_r = {re.escape(repr(value))} in row 21 "):
        _id(coords=p)


def test_implausible_grf_value_is_named(tmp_path):
    import shutil
    g = read_storage(GRF_MOT)
    data = g.data.copy()
    row = int(np.searchsorted(g.time, 0.63))  # inside the window the reader reads
    data[row, g.labels.index("ground_force_vy")] = 1e300
    write_storage(tmp_path / "subject01_walk1_grf.mot", g.time, g.labels, data)
    shutil.copy(GRF, tmp_path / "grf.xml")
    with pytest.raises(DataError, match=r"subject01_walk1_grf.mot \(ExternalForce 'ExternalForce_1'.*"
                                        r"ground_force_vy = 1e\+300 in row \d+"):
        _id(loads=tmp_path / "grf.xml")


def test_resampling_a_mistyped_time_stamp_is_refused_with_the_reason(tmp_path):
    t = read_storage(WALK)
    time = t.time.copy()
    time[-1] = 1e6  # one mistyped stamp: resampling at 0.01 s would need 1e8 samples per column
    p = tmp_path / "typo.mot"
    write_storage(p, time, t.labels, t.data, in_degrees=True)
    with pytest.raises(DataError, match=r"typo.mot: resampling .* needs .* MB\), more than the 512 MB allowed; "
                                        r"check the time column"):
        _id(coords=p, lowpass=6.0)


def test_one_row_file_says_so(tmp_path):
    t = read_storage(WALK)
    p = tmp_path / "one.mot"
    write_storage(p, t.time[:1], t.labels, t.data[:1], in_degrees=True)
    with pytest.raises(DataError, match=r"one.mot: 1 row\(s\) of data; at least 2 time samples are needed"):
        _id(coords=p, t0=None, t1=None)


def test_decreasing_time_names_the_row(tmp_path):
    t = read_storage(WALK)
    time = t.time.copy()
    time[30] = time[28]
    p = tmp_path / "back.mot"
    p.write_text(WALK.read_text())  # keep the reader's own check out of the way: build the table in memory
    from biomech.io.storage import Table
    table = Table(path=str(p), name="x", time=time, labels=t.labels, data=t.data, in_degrees=True,
                  header=t.header)
    with pytest.raises(DataError, match=r"back.mot: time must increase strictly; row 31 has t"):
        _id(coords=table)


@pytest.mark.parametrize("t0, t1, says", [(0.9, 0.7, "t0 = 0.9 s is after t1 = 0.7 s"),
                                          (5.0, 6.0, "outside the data")])
def test_window_messages(t0, t1, says):
    with pytest.raises(DataError, match=says):
        _id(t0=t0, t1=t1)


def test_compliant_window_t0_after_t1_is_named():
    with pytest.raises(DataError, match=r"t0 = 0.7 s is not before t1 = 0.65 s"):
        _cso(t0=0.7, t1=0.65)


# ---------------------------------------------------------------- models

def _osim_with(tmp_path, body: str, tag: str, value: str):
    text = OSIM.read_text()
    start = text.index(f'<Body name="{body}">')
    i = text.index(f"<{tag}>", start)
    j = text.index(f"</{tag}>", i)
    p = tmp_path / "bad.osim"
    p.write_text(text[:i] + f"<{tag}>{value}" + text[j:])
    return p


@pytest.mark.parametrize("tag, value, says", [
    ("mass", "nan", r"mass = nan: expected a body mass in kg, finite and > 0"),
    ("mass", "inf", r"mass = inf: expected a body mass in kg"),
    ("mass", "-3", r"<mass> is negative \(-3.0\)"),
    ("inertia", "nan 0.04 0.17 0 0 0", r"inertia .*nan.*: expected a finite 3x3 matrix"),
    ("inertia", "-0.17 0.04 0.17 0 0 0", r"inertia .* has a negative principal moment"),
    ("mass_center", "0 nan 0", r"mass_center = .*nan.*: expected finite values"),
])
def test_bad_inertial_properties_name_the_body(tmp_path, tag, value, says):
    p = _osim_with(tmp_path, "femur_r", tag, value)
    with pytest.raises(ModelError, match=r"(?i)bad.osim.*body 'femur_r': " + says):
        bm.load_model(p, muscles=False)


def test_convert_does_not_write_mass_nan(tmp_path):
    from biomech.tools.convert import convert_model
    p = _osim_with(tmp_path, "femur_r", "mass", "nan")
    with pytest.raises(ModelError, match="body 'femur_r': mass = nan"):
        convert_model(p, tmp_path / "out")
    assert not list((tmp_path / "out").glob("*.urdf")) if (tmp_path / "out").exists() else True


def test_duplicate_body_is_named(tmp_path):
    text = OSIM.read_text()
    p = tmp_path / "dup.osim"
    p.write_text(text.replace('<Body name="toes_l">', '<Body name="toes_r">', 1))
    with pytest.raises(ModelError, match=r"dup.osim: two bodies are called 'toes_r' in the BodySet"):
        bm.load_model(p, muscles=False)


def test_nan_in_a_spline_is_blamed_on_the_spline(tmp_path):
    text = OSIM.read_text()
    i = text.index("<SimmSpline")
    j = text.index("<x>", i)
    k = text.index("</x>", j)
    knots = text[j + 3:k].split()
    knots[1] = "nan"
    p = tmp_path / "spline.osim"
    p.write_text(text[:j + 3] + " ".join(knots) + text[k:])
    with pytest.raises(ModelError, match=r"spline.osim.*SimmSpline: x value 2 is nan; expected finite numbers"):
        bm.load_model(p)


# ---------------------------------------------------------------- markers and C3D

def test_truncated_c3d_is_refused(tmp_path):
    pytest.importorskip("ezc3d")
    from biomech.io.c3d import read_c3d
    src = (DATA / "c3d-sprinter/JA1Gait35.c3d").read_bytes()
    p = tmp_path / "cut.c3d"
    p.write_bytes(src[: len(src) // 2])
    with pytest.raises(DataError, match=r"cut.c3d: truncated: the header declares 324 frames but the file holds "
                                        r"only 158"):
        read_c3d(p)


def _trc_with_gap(tmp_path, t_from, t_to):
    from biomech.io.trc import read_trc
    trc = read_trc(DATA / "gait2392/subject01_walk1.trc")
    gap = (trc.time >= t_from) & (trc.time <= t_to)
    trc.xyz[gap] = np.nan
    return trc


def test_ik_window_without_marker_data_is_refused(tmp_path):
    trc = _trc_with_gap(tmp_path, 0.6, 0.7)
    model = load("gait2392", muscles=False)
    with pytest.raises(DataError, match=r"no tracked marker has data in the window \[0.6, 0.7\] s"):
        bm.inverse_kinematics(model, trc, None, t0=0.6, t1=0.7)


def test_ik_frames_without_markers_are_flagged(tmp_path):
    trc = _trc_with_gap(tmp_path, 0.615, 0.64)
    model = load("gait2392", muscles=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        res = bm.inverse_kinematics(model, trc, None, t0=0.6, t1=0.65)
    empty = res.markers_present == 0
    assert empty.any() and not res.converged[empty].any() and res.converged[~empty].all()


# ---------------------------------------------------------------- residual normalisation

def test_residual_moment_check_does_not_depend_on_the_lab_origin(tmp_path):
    """Moving the lab origin 1.5 m down (pelvis and centres of pressure 1.5 m higher) changes
    no residual and no verdict."""
    import shutil
    def up(t, data):
        data[:, t.labels.index("pelvis_ty")] += 1.5
    coords = _walk_copy(tmp_path, change=up)
    g = read_storage(GRF_MOT)
    data = g.data.copy()
    for j, lab in enumerate(g.labels):
        if lab.endswith("_py"):
            data[:, j] += 1.5
    write_storage(tmp_path / "subject01_walk1_grf.mot", g.time, g.labels, data)
    shutil.copy(GRF, tmp_path / "grf.xml")
    a = _id(lowpass=6.0).residual_summary()
    b = _id(coords=coords, loads=tmp_path / "grf.xml", lowpass=6.0).residual_summary()
    assert b["moment_peak_Nm"] == pytest.approx(a["moment_peak_Nm"], rel=1e-6)
    assert b["moment_peak_pct_bw_h"] == pytest.approx(a["moment_peak_pct_bw_h"], rel=1e-6)
    assert a["moment_peak_pct_bw_h"] > 0 and a["moment_ok"] == b["moment_ok"]


# ---------------------------------------------------------------- the validation layer itself

@pytest.mark.parametrize("check, value", [
    (validate.boolean, "no"), (validate.boolean, "false"), (validate.boolean, 0), (validate.boolean, 1),
    (validate.boolean, None), (validate.number, True), (validate.number, "x"), (validate.number, float("nan")),
    (validate.number, [1.0]), (validate.positive, 0.0), (validate.positive, -1), (validate.nonnegative, -1e-9),
    (validate.time_window, ["a", 0.5]), (validate.time_window, [0.5]), (validate.time_window, "0.5, 1"),
    (validate.time_window, [1.0, 0.5]), (validate.time_window, [0.0, float("inf")]),
    (validate.integer, 1.5), (validate.integer, True), (validate.number, "2.5"), (validate.integer, "3"),
])
def test_validators_refuse(check, value):
    with pytest.raises(DataError, match=r"^opt = "):
        check(value, "opt")


@pytest.mark.parametrize("check, value, expected", [
    (validate.boolean, True, True), (validate.boolean, np.bool_(False), False), (validate.number, np.float32(2.5), 2.5),
    (validate.lowpass, None, None), (validate.lowpass, 6, 6.0), (validate.reserves, 0, None),
    (validate.reserves, None, None), (validate.time_window, (0, 1), (0.0, 1.0)), (validate.integer, 3.0, 3),
])
def test_validators_accept(check, value, expected):
    assert check(value, "opt") == expected


@pytest.mark.parametrize("name", ["/abs", "../up", "a/b", ".hidden", "", "C:x", 3])
def test_unsafe_names_are_refused(name):
    with pytest.raises(DataError, match="name"):
        validate.safe_name(name, "name", "session.toml")



@pytest.mark.parametrize("entry", ["inverse_dynamics", "static_optimization"])
@pytest.mark.parametrize("key", ["simbody_compat", "allow_extra_columns"])
def test_facade_booleans_are_booleans(entry, key, tmp_path):
    with pytest.raises(DataError, match=rf"^{key} = 'no': expected true or false"):
        ENTRY[entry](tmp_path, **{key: "no"})


def test_implausible_marker_value_is_named(tmp_path):
    from biomech.io.trc import read_trc
    trc = read_trc(DATA / "gait2392/subject01_walk1.trc")
    trc.xyz[40, 3, 1] = 1e300
    with pytest.raises(DataError, match=rf"subject01_walk1.trc: {re.escape(trc.marker_names[3])}_Y = 1e\+300 in row"):
        bm.inverse_kinematics(load("gait2392", muscles=False), trc, None, t0=0.6, t1=0.7)


@pytest.mark.parametrize("value", [0, 1.5, True, -2])
def test_substeps_must_be_a_positive_integer(value, tmp_path):
    with pytest.raises(DataError, match="substeps must be a positive integer"):
        _cso(tendon="compliant", substeps=value)


def test_infinite_grf_torque_is_named(tmp_path):
    import shutil
    g = read_storage(GRF_MOT)
    data = g.data.copy()
    torque = [j for j, lab in enumerate(g.labels) if "torque" in lab][0]
    data[int(np.searchsorted(g.time, 0.63)), torque] = np.inf
    write_storage(tmp_path / "subject01_walk1_grf.mot", g.time, g.labels, data)
    shutil.copy(GRF, tmp_path / "grf.xml")
    with pytest.raises(DataError, match=rf"{g.labels[torque]} = inf in row \d+ .*torque value must be finite"):
        _id(loads=tmp_path / "grf.xml")


def test_manifest_height_normalises_the_residual_moment(tmp_path):
    """A stated standing height replaces the model's COM height in the residual-moment check
    (0.55 x height), in the summary; a height in centimetres is refused."""
    import json

    from biomech.pipeline.analyze import analyze_trial
    from biomech.pipeline.config import trial_config
    g = Path(__file__).resolve().parents[1] / "data" / "gait2392"
    base = dict(name="walk", model=str(g / "subject01_simbody.osim"), coordinates=str(g / "subject01_walk1_ik.mot"),
                external_loads=str(g / "subject01_walk1_grf.xml"), time_window=[0.6, 0.8], tendon=["rigid"],
                muscle_analysis=False)
    with pytest.raises(DataError, match=r"height = 180\.0 m is not a standing height"):
        trial_config(dict(base, height=180))
    plain = analyze_trial(trial_config(base), tmp_path / "plain", report=False)
    tall = analyze_trial(trial_config(dict(base, height=1.80)), tmp_path / "tall", report=False)
    r0, r1 = plain["inverse_dynamics"]["residuals"], tall["inverse_dynamics"]["residuals"]
    assert r1["moment_peak_Nm"] == pytest.approx(r0["moment_peak_Nm"])
    bw = r1["force_peak_N"] / r1["force_peak_pct_bw"] * 100
    assert r1["moment_peak_pct_bw_h"] == pytest.approx(100 * r1["moment_peak_Nm"] / (bw * 0.55 * 1.80), rel=1e-9)
    assert json.loads((tmp_path / "tall" / "summary.json").read_text())["settings"]["height"] == 1.8
