"""C3D ingestion: markers and force plates against (1) the processed files of the JA1 sprinter
trial (AddBiomechanics, an independent pipeline), (2) analytic plate loads written into
synthetic C3D files of every standard plate type, (3) ezc3d's own force-plate module, and
the writers (.trc, ExternalLoads .xml) by round trip through the readers."""
from __future__ import annotations

import importlib.util
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

from biomech.errors import BiomechError, DataError
from biomech.io.c3d import ROTATIONS, read_c3d, rotation_matrix
from biomech.io.c3d_convert import assign_contacts, convert_c3d, default_foot_markers
from biomech.io.external_loads import read_external_loads, write_external_loads
from biomech.io.storage import read_storage, write_storage
from biomech.io.trc import read_trc, write_trc

ROOT = Path(__file__).resolve().parents[1]
JA1 = ROOT / "data" / "c3d-sprinter"
HAVE_EZC3D = importlib.util.find_spec("ezc3d") is not None
needs_ezc3d = pytest.mark.skipif(not HAVE_EZC3D, reason="ezc3d not installed "
                                 "(pip install biomech[c3d])")
# The processed JA1 files start two marker frames (12 analog samples) after the C3D.
JA1_OFFSET = 2


# --------------------------------------------------------------------------- synthetic files

def _plate_axes(centre, x_axis, y_axis, half_x, half_y):
    """Corners (4, 3) in C3D order for a plate with the given axes (z = x cross y)."""
    ex, ey = np.asarray(x_axis, float), np.asarray(y_axis, float)
    c = np.asarray(centre, float)
    return np.array([c + half_x * ex + half_y * ey, c - half_x * ex + half_y * ey,
                     c - half_x * ex - half_y * ey, c + half_x * ex - half_y * ey])


def _load(n, t_total, bursts=((0.0, 1.0),), cop_start=(-0.1, -0.05), cop_end=(0.1, 0.05)):
    """Analytic plate load in plate axes: force (n, 3) N (reaction, up = -z), centre of
    pressure (n, 2) m from the surface centre, free moment (n,) N m."""
    t = np.linspace(0, t_total, n, endpoint=False)
    fz = np.zeros(n)
    for a, b in bursts:
        on = (t >= a * t_total) & (t < b * t_total)
        s = (t[on] - a * t_total) / ((b - a) * t_total)
        fz[on] = 800 * np.sin(np.pi * s)
    force = np.column_stack([0.12 * fz * np.cos(7 * t), -0.08 * fz, -fz])
    u = t / t_total
    cop = np.column_stack([cop_start[0] + (cop_end[0] - cop_start[0]) * u,
                           cop_start[1] + (cop_end[1] - cop_start[1]) * u])
    tz = 3.0 * np.sin(5 * t) * (fz > 0)
    return force, cop, tz


def _channels(ptype, force, cop, tz, origin_mm, cal=None):
    """Analog channels of a plate of ``ptype`` that measures this load (physics of the C3D
    types; moments in N mm, lengths in mm)."""
    r = np.column_stack([cop, np.zeros(len(cop))])
    m_centre = np.cross(r, force) + np.column_stack([0 * tz, 0 * tz, tz])  # N m
    if ptype == 1:
        return np.vstack([force.T, cop.T * 1e3, tz[None, :] * 1e3]), \
            ["N"] * 3 + ["mm"] * 2 + ["Nmm"]
    if ptype in (2, 4):
        o = np.asarray(origin_mm, float) / 1e3
        o = -o if o[2] < 0 else o  # the sensor is beneath the surface
        m_o = m_centre - np.cross(o, force)
        ch = np.vstack([force.T, m_o.T * 1e3])
        if ptype == 4:
            return np.linalg.solve(cal, ch), ["V"] * 6
        return ch, ["N"] * 3 + ["Nmm"] * 3
    a, b, h = np.abs(np.asarray(origin_mm, float)) / 1e3
    m_s = m_centre - np.cross(np.array([0, 0, h]), force)
    A = np.array([[1, 1, 1, 1], [b, b, -b, -b], [-a, a, a, -a]])
    fz = np.linalg.pinv(A) @ np.vstack([force[:, 2], m_s[:, 0], m_s[:, 1]])
    B = np.array([[1, 1, 0, 0], [0, 0, 1, 1], [-b, b, a, -a]])
    fxy = np.linalg.pinv(B) @ np.vstack([force[:, 0], force[:, 1], m_s[:, 2]])
    return np.vstack([fxy, fz]), ["N"] * 8


def _write_c3d(path, markers, rate, plates=(), analog_rate=None, analog=None,
               analog_units=None):
    """A C3D file through ezc3d's writer. markers: name -> (n, 3) mm (NaN = gap);
    plates: dicts with type, corners (4, 3) mm, origin (3,) mm, channel (k,) 1-based,
    cal (6, 6) optional."""
    import ezc3d

    c = ezc3d.c3d()
    names = list(markers)
    n = next(iter(markers.values())).shape[0]
    c["parameters"]["POINT"]["RATE"]["value"] = [float(rate)]
    c["parameters"]["POINT"]["LABELS"]["value"] = tuple(names)
    c["parameters"]["POINT"]["UNITS"]["value"] = ["mm"]
    pts = np.ones((4, len(names), n))
    pts[:3] = np.stack([markers[m] for m in names], axis=1).transpose(2, 1, 0)
    c["data"]["points"] = pts
    if analog is not None:
        c["parameters"]["ANALOG"]["RATE"]["value"] = [float(analog_rate)]
        c["parameters"]["ANALOG"]["LABELS"]["value"] = tuple(f"ch{i + 1}"
                                                            for i in range(analog.shape[0]))
        c["parameters"]["ANALOG"]["UNITS"]["value"] = tuple(analog_units)
        c["data"]["analogs"] = analog[None, :, :]
    if plates:
        fp = c["parameters"]["FORCE_PLATFORM"]
        n_ch = max(len(p["channel"]) for p in plates)
        fp["USED"]["value"] = np.array([len(plates)])
        fp["TYPE"]["value"] = np.array([p["type"] for p in plates])
        fp["CORNERS"]["value"] = np.stack([p["corners"].T for p in plates], axis=2)
        fp["ORIGIN"]["value"] = np.stack([np.asarray(p["origin"], float) for p in plates],
                                         axis=1)
        ch = np.zeros((n_ch, len(plates)), dtype=int)
        for k, p in enumerate(plates):
            ch[:len(p["channel"]), k] = p["channel"]
        fp["CHANNEL"]["value"] = ch
        if any("cal" in p for p in plates):
            fp["CAL_MATRIX"]["value"] = np.stack([p.get("cal", np.eye(6)) for p in plates],
                                                 axis=2)
    c.write(str(path))
    return path


N_FRAMES, RATE, A_RATE = 30, 100.0, 1000.0
N_A = int(N_FRAMES * A_RATE / RATE)
# A 0.6 m x 0.4 m plate whose x axis is the lab's +Y and y axis the lab's +X (z down).
CENTRE = np.array([1.0, 2.0, 0.0])
EX, EY = np.array([0, 1.0, 0]), np.array([1.0, 0, 0])
AXES = np.column_stack([EX, EY, np.cross(EX, EY)])
CORNERS_MM = _plate_axes(CENTRE, EX, EY, 0.3, 0.2) * 1e3
ORIGINS = {1: (0.0, 0.0, 0.0), 2: (5.0, -3.0, 40.0), 3: (120.0, 200.0, -45.0),
           4: (-4.0, 6.0, 38.0)}
CAL = np.eye(6) * np.array([500, 500, 1000, 8e4, 8e4, 6e4]) \
    + np.random.default_rng(0).normal(0, 30, (6, 6)) * (1 - np.eye(6))


def _feet(n, right_at, left_at):
    """Heel and toe markers (mm) of both feet, 8 cm either side of the given points (m)."""
    out = {}
    for side, where in (("R", right_at), ("L", left_at)):
        w = np.broadcast_to(np.asarray(where, float), (n, 3))
        out[f"{side}HEE"] = (w - [0, 0.08, -0.05]) * 1e3
        out[f"{side}TOE"] = (w + [0, 0.08, 0.03]) * 1e3
    return out


def _single_plate_file(tmp_path, ptype, *, bursts=((0.0, 1.0),), sign=1.0, origin=None,
                       name=None):
    force, cop, tz = _load(N_A, N_FRAMES / RATE, bursts)
    origin = ORIGINS[ptype] if origin is None else origin
    ch, units = _channels(ptype, force, cop, tz, origin, CAL if ptype == 4 else None)
    plate = {"type": ptype, "corners": CORNERS_MM, "origin": origin,
             "channel": np.arange(1, ch.shape[0] + 1)}
    if ptype == 4:
        plate["cal"] = CAL
    markers = _feet(N_FRAMES, CENTRE, CENTRE + [0.4, 0, 0])
    path = tmp_path / (name or f"type{ptype}.c3d")
    _write_c3d(path, markers, RATE, [plate], A_RATE, sign * ch, units)
    return path, (force, cop, tz)


def _expected_lab(force, cop, tz):
    f = force @ AXES.T
    p = CENTRE + np.column_stack([cop, np.zeros(len(cop))]) @ AXES.T
    t = np.column_stack([0 * tz, 0 * tz, tz]) @ AXES.T
    return f, p, t


# --------------------------------------------------------------------------- JA1 sprinter

@pytest.fixture(scope="module")
def ja1_converted(tmp_path_factory):
    if not HAVE_EZC3D:
        pytest.skip("ezc3d not installed (pip install biomech[c3d])")
    out = tmp_path_factory.mktemp("ja1")
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # RTOE's last frame is a gap (checked below)
        paths = convert_c3d(JA1 / "JA1Gait35.c3d", out, rotation="y-forward-z-up",
                            grf_rate="marker")
    return paths


def test_ja1_plates_match_processed_grf(ja1_converted):
    """Plate forces, centres of pressure and free moments against JA1Gait35_grf.mot."""
    ours = read_storage(ja1_converted["grf"])
    ref = read_storage(JA1 / "JA1Gait35_grf.mot")
    n = ref.n_rows
    rows = slice(JA1_OFFSET, JA1_OFFSET + n)
    # same time step, shifted by the C3D's first frame (832) plus the two frames
    np.testing.assert_allclose(ours.time[rows] - ref.time, (832 + JA1_OFFSET) / 250.0,
                               atol=1e-9)
    max_err = {"v": 0.0, "p": 0.0, "m": 0.0}
    loaded_plates = []
    for k in range(1, 9):
        cols = {kind: [f"ground_force_{k}_{kind}{a}" for a in "xyz"] for kind in "vpm"}
        f_ref, f = ref.columns(cols["v"]), ours.columns(cols["v"])[rows]
        max_err["v"] = max(max_err["v"], np.abs(f - f_ref).max())
        big = f_ref[:, 1] > 50.0  # vertical force above 50 N (OpenSim Y up)
        if big.any():
            loaded_plates.append(k)
            p_err = np.abs(ours.columns(cols["p"])[rows] - ref.columns(cols["p"]))[big]
            m_err = np.abs(ours.columns(cols["m"])[rows] - ref.columns(cols["m"]))[big]
            max_err["p"] = max(max_err["p"], p_err.max())
            max_err["m"] = max(max_err["m"], m_err.max())
    assert loaded_plates == [2, 4, 7, 8]
    assert max_err["v"] < 1.0, max_err           # N (measured 0.005: the .mot's 6 digits)
    assert max_err["p"] < 2e-3, max_err          # m (measured 0.005 mm)
    assert max_err["m"] < 0.01, max_err          # N m (measured 5e-5)


def test_ja1_grf_offset_is_what_matches(ja1_converted):
    """The match above is not luck: one frame either way the forces disagree by far more."""
    ours = read_storage(ja1_converted["grf"])
    ref = read_storage(JA1 / "JA1Gait35_grf.mot")
    cols = [f"ground_force_2_v{a}" for a in "xyz"]
    n = ref.n_rows - 1
    for off in (JA1_OFFSET - 1, JA1_OFFSET + 1):
        err = np.abs(ours.columns(cols)[off:off + n] - ref.columns(cols)[:n]).max()
        assert err > 50.0


def test_ja1_markers_match_processed_trc(ja1_converted):
    """Markers against JA1Gait35.trc. That file was low-pass filtered and cleaned by
    AddBiomechanics (264 marker-frames removed, a few re-estimated), so the comparison
    is statistical: same names, frames and axes, sub-millimetre typical error."""
    ours = read_trc(ja1_converted["trc"])
    ref = read_trc(JA1 / "JA1Gait35.trc")
    assert ours.rate == ref.rate == 250.0
    assert ours.n_frames == ref.n_frames + JA1_OFFSET
    # AddBiomechanics renamed the unlabelled '*52', '*53' to 'x52', 'x53'
    ref_names = [n.replace("x5", "*5") if n.startswith("x5") else n for n in ref.marker_names]
    assert sorted(ref_names) == sorted(ours.marker_names)
    idx = [ours.marker_names.index(n) for n in ref_names]
    mine = ours.xyz[JA1_OFFSET:JA1_OFFSET + ref.n_frames][:, idx]
    err = np.linalg.norm(mine - ref.xyz, axis=2) * 1e3  # mm
    both = ~np.isnan(err)
    assert both.sum() > 0.98 * err.size
    e = err[both]
    assert np.median(e) < 0.2                     # measured 0.087 mm
    assert np.percentile(e, 99) < 2.5             # measured 1.8 mm (filtering)
    assert (e < 5.0).mean() > 0.995               # measured 0.9979 (their repairs)
    # a marker AddBiomechanics did not repair agrees within its filtering
    assert np.nanmax(err[:, ref_names.index("C7")]) < 1.5


def test_ja1_feet_assigned_like_the_processed_loads(ja1_converted):
    """Plates go to the same side as in JA1Gait35_external_forces.xml (which uses calcn or
    talus of that side); unloaded plates get no ExternalForce."""
    ours = read_external_loads(ja1_converted["external_loads"])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        ref = read_external_loads(JA1 / "JA1Gait35_external_forces.xml")
    ref_side = {int(f.name.replace("ForcePlate", "")): f.applied_to_body[-1]
                for f in ref.forces}
    got = {int(f.name.replace("ForcePlate", "")): f.applied_to_body for f in ours.forces}
    assert sorted(got) == [2, 4, 7, 8]
    for k, body in got.items():
        assert body == f"calcn_{ref_side[k]}"
    # the loads read back through the XML are the plate's loads
    f2 = ours.force("ForcePlate2")
    assert np.abs(f2.force[:, 1]).max() > 2000
    assert f2.point is not None and f2.torque is not None


@needs_ezc3d
def test_ja1_trial_reading():
    trial = read_c3d(JA1 / "JA1Gait35.c3d", rotation="y-forward-z-up")
    assert trial.marker_rate == 250.0 and trial.analog_rate == 1500.0
    assert trial.n_frames == 324 and len(trial.marker_names) == 53
    assert trial.units_in_file == "mm"
    assert trial.first_frame == 832 and trial.time[0] == pytest.approx(3.328)
    # plates face OpenSim's +Y after the rotation, the surface at lab height 0
    for plate in trial.plates:
        np.testing.assert_allclose(plate.normal, [0, 1, 0], atol=1e-12)
        assert plate.centre[1] == pytest.approx(0.0)
    # RTOE is stored as (0, 0, 0) in the last frame: a gap, not a position
    assert trial.gaps() == {"RTOE": [(pytest.approx(4.62), pytest.approx(4.62))]}
    # default foot markers found by name
    feet = default_foot_markers(trial.marker_names)
    assert sorted(feet["calcn_r"]) == ["RHEEL", "RP1MT", "RP5MT", "RTOE"]
    assert sorted(feet["calcn_l"]) == ["LHEEL", "LP1MT", "LP5MT", "LTOE"]
    assert default_foot_markers(["RCALF", "L_CAL", "Right.Heel", "LASI", "x:RMT5"]) == \
        {"calcn_l": ["L_CAL"], "calcn_r": ["Right.Heel", "x:RMT5"]}


@needs_ezc3d
@pytest.mark.filterwarnings("ignore:.*markers have gaps")
def test_ja1_wrong_rotation_is_reported(tmp_path):
    with pytest.warns(UserWarning, match="y-forward-z-up"):
        convert_c3d(JA1 / "JA1Gait35.c3d", tmp_path, rotation="z-up-to-y-up")


# --------------------------------------------------------------------------- plate physics

@needs_ezc3d
@pytest.mark.parametrize("ptype", [1, 2, 3, 4])
def test_plate_types_recover_analytic_load(tmp_path, ptype):
    """A known force, centre of pressure and free moment, written as the channels of a
    type-1..4 plate turned 90 degrees in the lab and offset, is recovered."""
    path, load = _single_plate_file(tmp_path, ptype)
    trial = read_c3d(path, cop_threshold=20.0)
    plate = trial.plate(1)
    f, p, t = _expected_lab(*load)
    np.testing.assert_allclose(plate.force, f, atol=1e-3)
    np.testing.assert_allclose(plate.corners, CORNERS_MM / 1e3, atol=1e-9)
    on = -load[0][:, 2] > 20.0
    assert np.array_equal(plate.loaded, on) and on.sum() > 100 and (~on).sum() > 0
    np.testing.assert_allclose(plate.cop[on], p[on], atol=2e-6)
    np.testing.assert_allclose(plate.free_moment[on], t[on], atol=1e-3)
    assert np.isnan(plate.cop[~on]).all()
    # below the threshold the point is the centre and the wrench is still exact:
    # moment about the lab origin r x F + T is the same as the true one everywhere
    true = np.cross(p, f) + t
    got = np.cross(plate.point, plate.force) + plate.torque
    np.testing.assert_allclose(got, true, atol=2e-3)
    np.testing.assert_allclose(plate.point[~on], np.broadcast_to(CENTRE, p[~on].shape),
                               atol=1e-12)


@needs_ezc3d
@pytest.mark.parametrize("ptype", [1, 2, 3, 4])
def test_plate_types_agree_with_ezc3d_module(tmp_path, ptype):
    """Our plate processing against ezc3d's own force-plate module (an independent
    implementation; it reads the type-4 calibration matrix and the ORIGIN signs)."""
    import ezc3d

    path, _ = _single_plate_file(tmp_path, ptype)
    ours = read_c3d(path).plate(1)
    ez = ezc3d.c3d(str(path), extract_forceplat_data=True)["data"]["platform"][0]
    np.testing.assert_allclose(ours.force, ez["force"].T, atol=1e-3)
    on = ours.loaded
    np.testing.assert_allclose(ours.cop[on], ez["center_of_pressure"].T[on] / 1e3, atol=1e-6)
    np.testing.assert_allclose(ours.free_moment[on], ez["Tz"].T[on] / 1e3, atol=1e-3)


@needs_ezc3d
def test_origin_sign_convention(tmp_path):
    """ORIGIN stored either way round (sensor below the surface) gives the same result."""
    a, _ = _single_plate_file(tmp_path, 2, origin=(5.0, -3.0, 40.0), name="a.c3d")
    b, _ = _single_plate_file(tmp_path, 2, origin=(-5.0, 3.0, -40.0), name="b.c3d")
    pa, pb = read_c3d(a).plate(1), read_c3d(b).plate(1)
    np.testing.assert_allclose(pa.point, pb.point, atol=1e-9)
    np.testing.assert_allclose(pa.sensor_origin, CENTRE + AXES @ [0.005, -0.003, 0.04],
                               atol=1e-12)


@needs_ezc3d
def test_action_convention_is_negated_with_warning(tmp_path):
    path, load = _single_plate_file(tmp_path, 2, sign=-1.0)
    with pytest.warns(UserWarning, match="action on the plate"):
        plate = read_c3d(path).plate(1)
    assert plate.sign_flipped
    f, p, _ = _expected_lab(*load)
    np.testing.assert_allclose(plate.force, f, atol=1e-3)
    np.testing.assert_allclose(plate.cop[plate.loaded], p[plate.loaded], atol=2e-6)


@needs_ezc3d
def test_rotation_applies_to_markers_and_plates(tmp_path):
    path, load = _single_plate_file(tmp_path, 2)
    lab = read_c3d(path)
    rot = read_c3d(path, rotation="z-up-to-y-up")
    R = ROTATIONS["z-up-to-y-up"]
    np.testing.assert_allclose(rot.markers, lab.markers @ R.T, atol=1e-12)
    for field in ("force", "point", "torque"):
        np.testing.assert_allclose(getattr(rot.plate(1), field),
                                   getattr(lab.plate(1), field) @ R.T, atol=1e-9)
    np.testing.assert_allclose(rot.plate(1).normal, [0, 1, 0], atol=1e-12)


def test_rotation_presets():
    for name, R in ROTATIONS.items():
        np.testing.assert_allclose(R @ R.T, np.eye(3), atol=1e-15)
        assert np.linalg.det(R) == pytest.approx(1.0), name
        assert (R @ [0, 0, 1])[1] == 1.0 or name in ("identity", "y-up")  # lab Z goes up
    np.testing.assert_array_equal(rotation_matrix("z-up-to-y-up") @ [1, 2, 3], [1, 3, -2])
    np.testing.assert_array_equal(rotation_matrix("y-forward-z-up") @ [1, 2, 3], [2, 3, 1])
    with pytest.raises(DataError, match="unknown rotation 'sideways'.*z-up-to-y-up"):
        rotation_matrix("sideways")
    with pytest.raises(DataError, match="proper rotation"):
        rotation_matrix(np.diag([1.0, 1.0, -1.0]))


# --------------------------------------------------------------------------- bad files

@needs_ezc3d
def test_unknown_plate_type(tmp_path):
    bad = tmp_path / "type5.c3d"
    force, cop, tz = _load(N_A, N_FRAMES / RATE)
    ch, units = _channels(2, force, cop, tz, ORIGINS[2])
    ch = np.vstack([ch, ch[:2]])
    plates = [{"type": 5, "corners": CORNERS_MM, "origin": ORIGINS[2],
               "channel": np.arange(1, 9)},
              {"type": 2, "corners": CORNERS_MM, "origin": ORIGINS[2],
               "channel": np.arange(1, 7)}]
    _write_c3d(bad, _feet(N_FRAMES, CENTRE, CENTRE + [0.4, 0, 0]), RATE, plates, A_RATE, ch,
               units + ["N", "N"])
    with pytest.raises(DataError, match=r"type5\.c3d: force plate 1: type 5 is not "
                                        r"supported.*skip_bad_plates=True"):
        read_c3d(bad)
    with pytest.warns(UserWarning, match="force plate 1: type 5.*skipped"):
        trial = read_c3d(bad, skip_bad_plates=True)
    assert list(trial.skipped_plates) == [1] and [p.number for p in trial.plates] == [2]
    assert len(trial.marker_names) == 4
    with pytest.raises(DataError, match="skipped: type 5"):
        trial.plate(1)
    # the conversion still writes the markers and the good plate
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = convert_c3d(bad, tmp_path / "out", rotation="z-up-to-y-up", skip_bad_plates=True)
    loads = read_external_loads(out["external_loads"])
    assert [f.name for f in loads.forces] == ["ForcePlate2"]


@needs_ezc3d
def test_missing_analog_channels(tmp_path):
    force, cop, tz = _load(N_A, N_FRAMES / RATE)
    ch, units = _channels(2, force, cop, tz, ORIGINS[2])
    path = tmp_path / "short.c3d"
    plate = {"type": 2, "corners": CORNERS_MM, "origin": ORIGINS[2],
             "channel": np.arange(1, 7)}
    _write_c3d(path, _feet(N_FRAMES, CENTRE, CENTRE + [0.4, 0, 0]), RATE, [plate], A_RATE,
               ch[:4], units[:4])
    with pytest.raises(DataError, match=r"force plate 1: analog channel\(s\) 5, 6 named in "
                                        r"FORCE_PLATFORM:CHANNEL are missing \(the file has 4"):
        read_c3d(path)
    with pytest.warns(UserWarning, match="skipped"):
        trial = read_c3d(path, skip_bad_plates=True)
    assert trial.plates == [] and 1 in trial.skipped_plates
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        out = convert_c3d(path, tmp_path / "out", rotation="z-up-to-y-up", skip_bad_plates=True)
    assert set(out) == {"trc"}
    assert any("no GRF .mot" in str(w.message) for w in caught)


@needs_ezc3d
@pytest.mark.filterwarnings("ignore:.*no force plates processed")
def test_marker_gaps_are_nan_and_written_as_gaps(tmp_path):
    markers = _feet(N_FRAMES, CENTRE, CENTRE + [0.4, 0, 0])
    markers["PELVIS"] = np.column_stack([np.linspace(0, 300, N_FRAMES), np.zeros(N_FRAMES),
                                         np.full(N_FRAMES, 950.0)])
    markers["PELVIS"][5:9] = np.nan       # invalid points (negative residual)
    markers["LTOE"][10:13] = 0.0          # gaps written as zeros
    path = _write_c3d(tmp_path / "gaps.c3d", markers, RATE)
    trial = read_c3d(path)
    gaps = trial.gaps()
    assert set(gaps) == {"PELVIS", "LTOE"}
    assert gaps["PELVIS"] == [(pytest.approx(0.05), pytest.approx(0.08))]
    assert gaps["LTOE"] == [(pytest.approx(0.10), pytest.approx(0.12))]
    with pytest.warns(UserWarning, match=r"2 markers have gaps.*PELVIS: 1 gap\(s\), "
                                         r"0\.050-0\.080 s"):
        out = convert_c3d(path, tmp_path / "out", rotation="z-up-to-y-up")
    assert set(out) == {"trc"}  # no force plates in this file
    back = read_trc(out["trc"])
    k = back.marker_names.index("PELVIS")
    assert np.isnan(back.xyz[5:9, k]).all() and not np.isnan(back.xyz[:5, k]).any()
    np.testing.assert_allclose(back.xyz, trial.markers @ ROTATIONS["z-up-to-y-up"].T,
                               atol=1e-12)


@needs_ezc3d
def test_not_a_c3d(tmp_path):
    bad = tmp_path / "junk.c3d"
    bad.write_bytes(b"this is not a c3d file" * 40)
    with pytest.raises(DataError, match=r"junk\.c3d: cannot be read as a C3D file"):
        read_c3d(bad)
    with pytest.raises(DataError, match="file not found"):
        read_c3d(tmp_path / "absent.c3d")


def test_missing_ezc3d_gives_install_hint(monkeypatch):
    monkeypatch.setitem(sys.modules, "ezc3d", None)  # import ezc3d -> ImportError
    with pytest.raises(BiomechError, match=r"pip install biomech\[c3d\]"):
        read_c3d(JA1 / "JA1Gait35.c3d")


# --------------------------------------------------------------------------- feet

def _two_plate_trial(tmp_path, right_on, left_on, name="two.c3d", bursts=((0.0, 1.0),)):
    """Plate 1 loaded (COP path around CENTRE); feet placed at the given points."""
    force, cop, tz = _load(N_A, N_FRAMES / RATE, bursts)
    ch, units = _channels(2, force, cop, tz, ORIGINS[2])
    plate = {"type": 2, "corners": CORNERS_MM, "origin": ORIGINS[2],
             "channel": np.arange(1, 7)}
    path = tmp_path / name
    _write_c3d(path, _feet(N_FRAMES, right_on, left_on), RATE, [plate], A_RATE, ch, units)
    return path


@needs_ezc3d
def test_foot_by_centre_of_pressure(tmp_path):
    path = _two_plate_trial(tmp_path, CENTRE + [0.4, 0, 0], CENTRE)
    trial = read_c3d(path, rotation="z-up-to-y-up")
    (contact,) = assign_contacts(trial)
    assert contact.body == "calcn_l" and contact.method == "markers"
    assert contact.distances["calcn_l"] < 0.2 < contact.distances["calcn_r"]
    out = convert_c3d(path, tmp_path / "out", rotation="z-up-to-y-up")
    loads = read_external_loads(out["external_loads"])
    (f,) = loads.forces
    assert f.applied_to_body == "calcn_l"
    np.testing.assert_allclose(f.force, trial.plate(1).force, atol=1e-9)
    np.testing.assert_allclose(f.point, trial.plate(1).point, atol=1e-9)
    np.testing.assert_allclose(f.torque, trial.plate(1).torque, atol=1e-9)
    np.testing.assert_allclose(loads.time, trial.analog_time, atol=1e-12)


@needs_ezc3d
def test_foot_assignment_refuses_when_unclear(tmp_path):
    ambiguous = _two_plate_trial(tmp_path, CENTRE + [0.05, 0, 0], CENTRE - [0.05, 0, 0],
                                 name="amb.c3d")
    with pytest.raises(DataError, match=r"force plate 1, contact .*ambiguous.*mapping="):
        convert_c3d(ambiguous, tmp_path / "o1", rotation="z-up-to-y-up")
    far = _two_plate_trial(tmp_path, CENTRE + [1.0, 0, 0], CENTRE - [1.0, 0, 0],
                           name="far.c3d")
    with pytest.raises(DataError, match=r"no foot is within 0.2 m"):
        convert_c3d(far, tmp_path / "o2", rotation="z-up-to-y-up")
    # explicit mapping resolves it; a loaded plate the mapping leaves out is an error
    out = convert_c3d(ambiguous, tmp_path / "o3", rotation="z-up-to-y-up",
                      mapping={1: "calcn_r"})
    assert read_external_loads(out["external_loads"]).forces[0].applied_to_body == "calcn_r"
    with pytest.raises(DataError, match="mapping names plate 3"):
        convert_c3d(ambiguous, tmp_path / "o4", rotation="z-up-to-y-up", mapping={3: "calcn_r"})
    # foot markers given by the user must exist; without any foot markers: refuse
    with pytest.raises(DataError, match="foot_markers for 'calcn_r': no marker RMT5"):
        convert_c3d(ambiguous, tmp_path / "o5", rotation="z-up-to-y-up",
                    foot_markers={"calcn_r": ["RHEE", "RMT5"]})
    trial = read_c3d(ambiguous)
    trial.marker_names = ["A", "B", "C", "D"]
    with pytest.raises(DataError, match=r"plate 1 carries load .* no foot markers.*mapping="):
        assign_contacts(trial)
    # a plate mapped by hand is applied even without load above the threshold
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        out = convert_c3d(ambiguous, tmp_path / "o7", rotation="z-up-to-y-up",
                          mapping={1: "calcn_r"}, cop_threshold=5000.0)
    assert [f.applied_to_body for f in read_external_loads(out["external_loads"]).forces] \
        == ["calcn_r"]
    # mapping a plate to None leaves it out on purpose
    with pytest.warns(UserWarning, match="has no force"):
        out = convert_c3d(ambiguous, tmp_path / "o6", rotation="z-up-to-y-up", mapping={1: None})


@needs_ezc3d
def test_plate_shared_by_both_feet_is_split(tmp_path):
    """Two contacts on one plate, right foot then left: two ExternalForces whose sum is the
    plate's load."""
    force, cop, tz = _load(N_A, N_FRAMES / RATE, bursts=((0.05, 0.45), (0.55, 0.95)))
    ch, units = _channels(2, force, cop, tz, ORIGINS[2])
    plate = {"type": 2, "corners": CORNERS_MM, "origin": ORIGINS[2],
             "channel": np.arange(1, 7)}
    half = N_FRAMES // 2
    right = np.where(np.arange(N_FRAMES)[:, None] < half, CENTRE, CENTRE + [0.5, 0, 0])
    left = np.where(np.arange(N_FRAMES)[:, None] < half, CENTRE - [0.5, 0, 0], CENTRE)
    markers = {}
    for side, w in (("R", right), ("L", left)):
        markers[f"{side}HEE"] = (w - [0, 0.08, -0.05]) * 1e3
        markers[f"{side}TOE"] = (w + [0, 0.08, 0.03]) * 1e3
    path = _write_c3d(tmp_path / "split.c3d", markers, RATE, [plate], A_RATE, ch, units)
    out = convert_c3d(path, tmp_path / "out", rotation="z-up-to-y-up")
    loads = read_external_loads(out["external_loads"])
    names = {f.name: f for f in loads.forces}
    assert set(names) == {"ForcePlate1_calcn_l", "ForcePlate1_calcn_r"}
    r, l = names["ForcePlate1_calcn_r"], names["ForcePlate1_calcn_l"]
    assert r.applied_to_body == "calcn_r" and l.applied_to_body == "calcn_l"
    plate_f = read_c3d(path, rotation="z-up-to-y-up").plate(1).force
    np.testing.assert_allclose(r.force + l.force, plate_f, atol=1e-9)
    t_mid = loads.time[0] + 0.5 * N_FRAMES / RATE
    assert np.abs(r.force[loads.time > t_mid]).max() == 0.0
    assert np.abs(l.force[loads.time < t_mid]).max() == 0.0
    assert np.abs(r.force).max() > 500 and np.abs(l.force).max() > 500


# --------------------------------------------------------------------------- writers

def test_write_trc_round_trip(tmp_path):
    rng = np.random.default_rng(1)
    time = 0.5 + np.arange(12) / 60.0
    xyz = rng.normal(0, 1, (12, 3, 3))
    xyz[4:6, 1] = np.nan
    for units in ("mm", "m", "cm"):
        path = write_trc(tmp_path / f"r_{units}.trc", time, ["A", "B.2", "C"], xyz,
                         units=units)
        back = read_trc(path)
        assert back.units_in_file == units and back.marker_names == ["A", "B.2", "C"]
        assert back.rate == pytest.approx(60.0)
        np.testing.assert_array_equal(back.frame, np.arange(1, 13))
        np.testing.assert_allclose(back.time, time, rtol=0, atol=1e-15)
        np.testing.assert_allclose(back.xyz, xyz, rtol=1e-15, atol=1e-15)
        assert np.array_equal(np.isnan(back.xyz), np.isnan(xyz))
    with pytest.raises(DataError, match="duplicate marker names"):
        write_trc(tmp_path / "d.trc", time, ["A", "A", "C"], xyz)
    with pytest.raises(DataError, match="units 'in'"):
        write_trc(tmp_path / "u.trc", time, ["A", "B", "C"], xyz, units="in")
    with pytest.raises(DataError, match="do not fit"):
        write_trc(tmp_path / "s.trc", time, ["A", "B"], xyz)


def test_write_external_loads_round_trip(tmp_path):
    time = np.linspace(0, 1, 11)
    labels = [f"ground_force_{k}_{kind}{a}" for k in (1, 2) for kind in "vpm" for a in "xyz"]
    data = np.random.default_rng(2).normal(0, 1, (11, len(labels)))
    write_storage(tmp_path / "grf.mot", time, labels, data)
    specs = [{"name": f"ForcePlate{k}", "applied_to_body": body,
              "force_identifier": f"ground_force_{k}_v", "point_identifier":
              f"ground_force_{k}_p", "torque_identifier": f"ground_force_{k}_m"}
             for k, body in ((1, "calcn_r"), (2, "calcn_l"))]
    write_external_loads(tmp_path / "loads.xml", specs, "grf.mot", name="trial")
    loads = read_external_loads(tmp_path / "loads.xml")
    assert loads.name == "trial" and [f.name for f in loads.forces] == ["ForcePlate1",
                                                                         "ForcePlate2"]
    for k, f in enumerate(loads.forces):
        assert f.force_expressed_in_body == "ground" == f.point_expressed_in_body
        np.testing.assert_array_equal(f.force, data[:, 9 * k:9 * k + 3])
        np.testing.assert_array_equal(f.point, data[:, 9 * k + 3:9 * k + 6])
        np.testing.assert_array_equal(f.torque, data[:, 9 * k + 6:9 * k + 9])
    with pytest.raises(DataError, match="needs a force_identifier"):
        write_external_loads(tmp_path / "bad.xml", [{"name": "a", "applied_to_body": "b"}],
                             "grf.mot")
    with pytest.raises(DataError, match="unknown keys"):
        write_external_loads(tmp_path / "bad.xml", [{**specs[0], "colour": "red"}], "grf.mot")
    with pytest.raises(DataError, match="two ExternalForces called"):
        write_external_loads(tmp_path / "bad.xml", [specs[0], specs[0]], "grf.mot")
