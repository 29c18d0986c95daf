"""biomech.io.trc: marker files.

Reference: what OpenSim 4.6's TRCFileAdapter reads from every .trc under data/ and from the
committed fixture tests/fixtures/io/missing_markers.trc (make_io_roundtrip.py ->
io_opensim_reads.npz). OpenSim keeps the file's units; ours are metres.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from biomech.errors import DataError
from biomech.io.trc import read_trc

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
FIXTURES = REPO / "tests" / "fixtures" / "io"
OPENSIM_READS = REPO / "tests" / "reference" / "data" / "io_opensim_reads.npz"
ALL_TRC = sorted(DATA.rglob("*.trc"))
METRES_PER = {"mm": 1e-3, "cm": 1e-2, "m": 1.0}


@pytest.fixture(scope="module")
def opensim_reads():
    if not OPENSIM_READS.exists():
        pytest.skip(f"{OPENSIM_READS} missing: run tests/reference/make_io_roundtrip.py")
    return np.load(OPENSIM_READS)


def trc_text(names, rows, units="mm", rate="100", num_frames=None, num_markers=None,
             sep="\t"):
    """A TRC file in the standard layout; rows are lists of cell strings after Frame#, Time."""
    num_frames = len(rows) if num_frames is None else num_frames
    num_markers = len(names) if num_markers is None else num_markers
    lines = [sep.join(["PathFileType", "4", "(X/Y/Z)", "x.trc"]),
             sep.join(["DataRate", "CameraRate", "NumFrames", "NumMarkers", "Units",
                       "OrigDataRate", "OrigDataStartFrame", "OrigNumFrames"]),
             sep.join([rate, rate, str(num_frames), str(num_markers), units, rate, "1",
                       str(num_frames)]),
             sep.join(["Frame#", "Time"] + [c for n in names for c in (n, "", "")]).rstrip(),
             sep.join(["", ""] + [f"{a}{k + 1}" for k in range(len(names)) for a in "XYZ"]),
             ""]
    lines += [sep.join(r) for r in rows]
    return "\n".join(lines) + "\n"


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# ------------------------------------------------------------------ real data


def test_data_folder_has_trc_files():
    assert len(ALL_TRC) >= 8


@pytest.mark.parametrize("path", ALL_TRC, ids=lambda p: str(p.relative_to(DATA)))
def test_every_data_file_loads_clean(path):
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        m = read_trc(path)
    n = m.time.size
    assert m.xyz.shape == (n, len(m.marker_names), 3) and m.frame.shape == (n,)
    assert m.frame.dtype.kind == "i"
    np.testing.assert_array_equal(m.frame, np.arange(1, n + 1))  # all data files count from 1
    np.testing.assert_allclose(np.diff(m.time), 1 / m.rate, rtol=0.05)
    # Lab-scale positions in metres whatever the file's units (no mm leaks through).
    assert 0.3 < np.nanmax(np.abs(m.xyz)) < 20.0


def test_reference_covers_every_data_file(opensim_reads):
    listed = set(opensim_reads["trc_files"].tolist())
    expected = {str(p.relative_to(REPO)) for p in ALL_TRC}
    assert listed == expected | {"tests/fixtures/io/missing_markers.trc"}


@pytest.mark.parametrize("k", range(len(ALL_TRC) + 1))
def test_matches_opensim_trc_adapter(k, opensim_reads):
    rel = str(opensim_reads["trc_files"][k])
    m = read_trc(REPO / rel)
    ref = {key: opensim_reads[f"trc{k}_{key}"] for key in
           ("labels", "time", "rows", "values", "units", "rate")}
    assert m.marker_names == ref["labels"].tolist(), rel
    np.testing.assert_array_equal(m.time, ref["time"])
    assert m.units_in_file == str(ref["units"]) and m.rate == float(ref["rate"])
    expected = ref["values"].reshape(len(ref["rows"]), -1, 3) * METRES_PER[m.units_in_file]
    np.testing.assert_allclose(m.xyz[ref["rows"]], expected, rtol=1e-15, atol=0)
    np.testing.assert_array_equal(np.isnan(m.xyz[ref["rows"]]), np.isnan(expected))


def test_missing_marker_fixture():
    """Empty cells -> NaN for exactly the marker-frames left empty; cm -> m; a name with a space."""
    m = read_trc(FIXTURES / "missing_markers.trc")
    assert m.marker_names == ["RASI", "LASI", "R.Knee Lat", "RTOE"]
    assert m.units_in_file == "cm" and m.rate == 50.0
    expected = np.zeros((6, 4), bool)
    expected[[1, 3, 4, 4], [1, 0, 1, 2]] = True
    np.testing.assert_array_equal(m.missing, expected)
    np.testing.assert_array_equal(np.isnan(m.xyz).all(axis=2), expected)
    assert m.xyz[0, 0, 0] == pytest.approx(0.375286, rel=1e-15)
    np.testing.assert_allclose(m.marker("RASI")[0], [0.375286, 1.191641, 0.827057], rtol=1e-15)


def test_c3d_sprinter_literal_nan_cells():
    m = read_trc(DATA / "c3d-sprinter" / "JA1Gait35.trc")
    assert m.units_in_file == "m" and m.rate == 250.0
    # 792 'nan' cells in the file = 264 missing marker-frames
    assert int(m.missing.sum()) == 264 and int(np.isnan(m.xyz).sum()) == 792


# ------------------------------------------------------------------ synthetic variants


@pytest.mark.parametrize("units, scale", [("mm", 1e-3), ("cm", 1e-2), ("m", 1.0),
                                          ("meters", 1.0), ("MM", 1e-3)])
def test_units_converted_to_metres(tmp_path, units, scale):
    rows = [["1", "0", "1000", "-250", "12.5"], ["2", "0.01", "1", "2", "3"]]
    m = read_trc(write(tmp_path / "u.trc", trc_text(["A"], rows, units=units)))
    np.testing.assert_allclose(m.xyz[:, 0], np.array([[1000, -250, 12.5], [1, 2, 3]]) * scale,
                               rtol=1e-15)
    assert m.units_in_file == units


def test_missing_last_marker_with_tabs_is_nan(tmp_path):
    """OpenSim rejects this row (it drops trailing empty tokens); we keep its position."""
    rows = [["1", "0", "1", "2", "3", "4", "5", "6"], ["2", "0.01", "1", "2", "3", "", "", ""],
            ["3", "0.02", "1", "2", "3", "4", "5", "6", "", ""]]  # extra trailing tabs
    m = read_trc(write(tmp_path / "last.trc", trc_text(["A", "B"], rows)))
    np.testing.assert_array_equal(m.missing, [[False, False], [False, True], [False, False]])
    np.testing.assert_allclose(m.marker("B")[2], [4e-3, 5e-3, 6e-3])


def test_whitespace_separated(tmp_path):
    rows = [["1", "0", "1", "2", "3"], ["2", "0.5", "4", "5", "6"]]
    m = read_trc(write(tmp_path / "ws.trc", trc_text(["A"], rows, sep="  ", units="m")))
    np.testing.assert_array_equal(m.xyz[:, 0], [[1, 2, 3], [4, 5, 6]])
    np.testing.assert_array_equal(m.time, [0, 0.5])


def test_header_count_mismatch_warns(tmp_path):
    rows = [["1", "0", "1", "2", "3"], ["2", "0.01", "4", "5", "6"]]
    path = write(tmp_path / "counts.trc", trc_text(["A"], rows, num_frames=5, num_markers=2))
    with pytest.warns(UserWarning) as record:
        m = read_trc(path)
    messages = [str(w.message) for w in record]
    assert any("counts.trc" in s and "NumFrames=5" in s and "2" in s for s in messages)
    assert any("counts.trc" in s and "NumMarkers=2" in s and "1" in s for s in messages)
    assert m.n_frames == 2


def test_partial_position_becomes_missing_with_warning(tmp_path):
    rows = [["1", "0", "1", "", "3"], ["2", "0.01", "4", "5", "6"]]
    with pytest.warns(UserWarning, match=r"partial\.trc, line 7: marker 'A' has only some"):
        m = read_trc(write(tmp_path / "partial.trc", trc_text(["A"], rows)))
    assert m.missing.tolist() == [[True], [False]]


def test_unknown_marker_lists_names():
    m = read_trc(FIXTURES / "missing_markers.trc")
    with pytest.raises(DataError, match=r"missing_markers\.trc.*'XYZ'.*RASI, LASI"):
        m.marker("XYZ")
    assert m.has("RTOE") and not m.has("XYZ")


# ------------------------------------------------------------------ malformed files

GOOD_ROWS = [["1", "0", "1", "2", "3", "4", "5", "6"], ["2", "0.01", "1", "2", "3", "4", "5", "6"]]
_good = trc_text(["A", "B"], GOOD_ROWS)


def _malformed():
    lines = _good.split("\n")
    return {
        "truncated_header.trc": ("\n".join(lines[:3]) + "\n", "truncated TRC header"),
        "truncated_row.trc": (_good.rstrip("\n")[:-6] + "\n", r"line 8: 5 values, expected 8.*truncated"),
        "no_data.trc": ("\n".join(lines[:6]) + "\n", "no data rows"),
        "non_numeric.trc": (_good.replace("0.01\t1\t2\t3\t4", "0.01\t1\t2\tx3\t4"),
                            r"line 8: non-numeric value 'x3' in column 5 \(Z of marker 'A'\)"),
        "ragged_long.trc": (_good.rstrip("\n") + "\t7\t8\n", r"line 8: 10 values.*ragged"),
        "not_trc.trc": ("hello\nworld\n", "PathFileType"),
        "bad_units.trc": (_good.replace("\tmm\t", "\tinch\t"), r"Units='inch'"),
        "bad_rate.trc": (_good.replace("100\t100", "fast\t100", 1), r"DataRate='fast'"),
        "no_units_key.trc": (_good.replace("\tUnits\t", "\tUnitz\t"), "no 'units' key"),
        "keys_values_mismatch.trc": (_good.replace("\t1\t2\n", "\n", 1),
                                     r"lines 2-3: 8 header keys.*but 6 values"),
        "xyz_count.trc": (_good.replace("\tX2\tY2\tZ2", "\tX2"), r"line 5: 4 coordinate labels"),
        "no_marker_line.trc": (_good.replace("Frame#\tTime", "Foo\tBar"), "line 4: expected"),
        "bad_frame.trc": (_good.replace("\n2\t0.01", "\n2.5\t0.01"), r"line 8: frame number '2.5'"),
        "time_back.trc": (_good.replace("\n2\t0.01", "\n2\t-0.01"), r"line 8: time -0.01 s"),
        "dup_marker.trc": (trc_text(["A", "A"], GOOD_ROWS), r"duplicate marker names \['A'\]"),
        "empty.trc": ("", "empty"),
    }


@pytest.mark.parametrize("name", sorted(_malformed()))
def test_malformed_trc_raises_data_error_naming_file(tmp_path, name):
    text, what = _malformed()[name]
    path = write(tmp_path / name, text)
    with pytest.raises(DataError, match=what) as err:
        read_trc(path)
    assert name in str(err.value)


def test_missing_trc_file(tmp_path):
    with pytest.raises(DataError, match=r"gone\.trc: file not found"):
        read_trc(tmp_path / "gone.trc")
