"""biomech.io.storage: .mot/.sto reading and writing.

References: OpenSim 4.6's own reading of every data file (tests/reference/make_io_roundtrip.py ->
io_opensim_reads.npz), OpenSim's reading of a file written by write_storage, OpenSim's
degree -> radian conversion of IK files (muscle_paths_*.npz), and exact self round trips.
"""
from __future__ import annotations

import warnings
from pathlib import Path

import numpy as np
import pytest

from biomech.errors import DataError
from biomech.io.storage import (Table, coordinates_to_si, read_storage, write_storage,
                                write_table)

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
REF = REPO / "tests" / "reference" / "data"
OPENSIM_READS = REF / "io_opensim_reads.npz"

ALL_STORAGE = sorted(p for p in DATA.rglob("*") if p.suffix.lower() in (".mot", ".sto"))
# The one data file whose header disagrees with its data (datarows=901, 601 rows).
MISMATCHED = DATA / "hamner" / "subject02_running_grf.mot"


@pytest.fixture(scope="module")
def opensim_reads():
    if not OPENSIM_READS.exists():
        pytest.skip(f"{OPENSIM_READS} missing: run tests/reference/make_io_roundtrip.py")
    return np.load(OPENSIM_READS)


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# ------------------------------------------------------------------ real data


def test_data_folder_has_storage_files():
    assert len(ALL_STORAGE) >= 10


@pytest.mark.parametrize("path", ALL_STORAGE, ids=lambda p: str(p.relative_to(DATA)))
def test_every_data_file_loads(path):
    if path == MISMATCHED:
        with pytest.warns(UserWarning, match="datarows"):
            table = read_storage(path)
    else:
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # clean files load without any warning
            table = read_storage(path)
    assert table.data.shape == (table.time.size, len(table.labels))
    assert table.time.size > 10 and len(table.labels) > 5
    assert np.all(np.isfinite(table.data)) and np.all(np.diff(table.time) >= 0)
    assert table.path == str(path)


def test_reference_covers_every_data_file(opensim_reads):
    listed = set(opensim_reads["storage_files"].tolist())
    assert listed == {str(p.relative_to(REPO)) for p in ALL_STORAGE}


@pytest.mark.parametrize("k", range(len(ALL_STORAGE)))
def test_matches_opensim_storage(k, opensim_reads):
    """Labels, time, values, inDegrees and name exactly as opensim.Storage reads them."""
    rel = str(opensim_reads["storage_files"][k])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = read_storage(REPO / rel)
    ref = {key: opensim_reads[f"storage{k}_{key}"] for key in
           ("labels", "time", "rows", "values", "in_degrees", "name")}
    assert ["time"] + table.labels == ref["labels"].tolist(), rel
    np.testing.assert_array_equal(table.time, ref["time"])
    np.testing.assert_array_equal(table.data[ref["rows"]], ref["values"])
    assert table.in_degrees == bool(ref["in_degrees"]), rel
    assert table.name == str(ref["name"]), rel


def test_nrows_mismatch_in_real_file_warns_and_trusts_data():
    with pytest.warns(UserWarning, match=r"subject02_running_grf\.mot.*datarows=901.*601"):
        table = read_storage(MISMATCHED)
    assert table.time.size == 601
    assert table.time[-1] == pytest.approx(10.0)


@pytest.mark.parametrize("path", ALL_STORAGE, ids=lambda p: str(p.relative_to(DATA)))
def test_real_file_round_trip(path, tmp_path):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        table = read_storage(path)
    out = write_table(tmp_path / path.name, table)
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # the written header is consistent
        back = read_storage(out)
    assert back.labels == table.labels
    np.testing.assert_array_equal(back.time, table.time)
    np.testing.assert_array_equal(back.data, table.data)
    assert back.in_degrees == table.in_degrees
    assert back.name == (table.name or path.stem)
    for key, value in table.header.items():
        if key.lower() not in {"nrows", "ncolumns", "version", "indegrees", "datarows",
                               "datacolumns"}:
            assert back.header[key] == value


# ------------------------------------------------------------------ writing vs OpenSim


def test_committed_written_file_reads_as_opensim_read_it(opensim_reads):
    """The file write_storage produced (make_io_roundtrip.py) reads back as OpenSim read it."""
    table = read_storage(REF / "io_written_by_biomech.mot")
    assert table.labels == opensim_reads["roundtrip_labels"].tolist()
    np.testing.assert_array_equal(table.time, opensim_reads["roundtrip_time"])
    np.testing.assert_array_equal(table.data, opensim_reads["roundtrip_storage_values"])
    np.testing.assert_array_equal(table.data, opensim_reads["roundtrip_table_values"])
    assert table.in_degrees is True and bool(opensim_reads["roundtrip_in_degrees"])
    assert table.name == str(opensim_reads["roundtrip_name"]) == "biomech roundtrip"
    assert table.header["comment"] == "written by biomech.io.storage.write_storage"


def test_current_writer_reproduces_what_opensim_read(opensim_reads, tmp_path):
    time = opensim_reads["roundtrip_time"]
    labels = opensim_reads["roundtrip_labels"].tolist()
    data = opensim_reads["roundtrip_storage_values"]
    out = write_storage(tmp_path / "again.mot", time, labels, data, name="biomech roundtrip",
                        in_degrees=True, header={"DataType": "double",
                                                 "comment": "written by biomech.io.storage.write_storage"})
    assert out.read_text() == (REF / "io_written_by_biomech.mot").read_text()


def test_write_format(tmp_path):
    path = write_storage(tmp_path / "w.sto", [0.0, 0.5], ["a", "b"], [[1.0, 2.5], [3.0, -0.1]],
                         header={"nRows": "99", "units": "m"})
    lines = path.read_text().split("\n")
    assert lines[:7] == ["w", "version=1", "nRows=2", "nColumns=3", "inDegrees=no", "units=m",
                         "endheader"]
    assert lines[7] == "time\ta\tb"
    assert lines[8].split("\t") == ["0.0", "1.0", "2.5"]


def test_write_exact_round_trip_of_awkward_values(tmp_path):
    rng = np.random.default_rng(3)
    time = np.cumsum(rng.uniform(1e-4, 1e-2, 50))
    data = rng.normal(size=(50, 4)) * np.array([1e-300, 1e-9, 1.0, 1e300])
    data[0, 0], data[1, 1], data[2, 2] = -0.0, np.pi, 1 / 3
    write_storage(tmp_path / "x.sto", time, ["a", "b", "c", "d"], data)
    back = read_storage(tmp_path / "x.sto")
    np.testing.assert_array_equal(back.data, data)
    np.testing.assert_array_equal(back.time, time)
    assert np.signbit(back.data[0, 0])


def test_write_nan_warns_and_reads_back(tmp_path):
    data = np.array([[1.0], [np.nan]])
    with pytest.warns(UserWarning, match="NaN"):
        write_storage(tmp_path / "n.sto", [0, 1], ["a"], data)
    with pytest.warns(UserWarning, match=r"n\.sto.*1 NaN"):
        back = read_storage(tmp_path / "n.sto")
    assert np.isnan(back.data[1, 0]) and back.data[0, 0] == 1.0


@pytest.mark.parametrize("labels, data, time, what", [
    (["a"], np.zeros((3, 2)), np.arange(3.0), "do not fit"),
    (["time"], np.zeros((3, 1)), np.arange(3.0), "called 'time'"),
    (["a\tb"], np.zeros((3, 1)), np.arange(3.0), "label"),
    (["a"], np.zeros((3, 1)), np.array([0.0, 2.0, 1.0]), "decreasing"),
    (["a"], np.zeros((0, 1)), np.zeros(0), "empty"),
])
def test_write_rejects_bad_input(tmp_path, labels, data, time, what):
    with pytest.raises(DataError, match=what) as err:
        write_storage(tmp_path / "bad.sto", time, labels, data)
    assert "bad.sto" in str(err.value)


# ------------------------------------------------------------------ header parsing


def test_opensim4_header_keys_free_text_crlf(tmp_path):
    text = ("Coordinates\r\nversion=1\r\nnRows=3\r\nnColumns=3\r\ninDegrees=yes\r\n\r\n"
            "Units are S.I. units (second, meters, Newtons, ...)\r\nDataType = double\r\n"
            "endheader\r\ntime\tknee\tpelvis_tx\r\n0\t10\t0.5\r\n0.01\t20\t0.6\r\n0.02\t30\t0.7\r\n")
    t = read_storage(write(tmp_path / "h.mot", text))
    assert t.name == "Coordinates" and t.in_degrees is True
    assert t.header == {"version": "1", "nRows": "3", "nColumns": "3", "inDegrees": "yes",
                        "DataType": "double"}
    assert t.labels == ["knee", "pelvis_tx"]
    np.testing.assert_array_equal(t.column("knee"), [10, 20, 30])
    np.testing.assert_array_equal(t.time, [0, 0.01, 0.02])


def test_old_style_header_space_separated_padded_labels(tmp_path):
    text = ("name walk.mot\ndatacolumns 3\ndatarows 2\nrange 0 1\nendheader\n"
            "      time    hip_flexion_r   ground_force_vx\n 0 1.5 2.5\n 1 3.5 4.5\n\n\n")
    t = read_storage(write(tmp_path / "old.mot", text))
    assert t.name == "walk.mot"
    assert t.in_degrees is True  # old style without version: OpenSim assumes degrees
    assert t.header == {"datacolumns": "3", "datarows": "2", "range": "0 1"}
    assert t.labels == ["hip_flexion_r", "ground_force_vx"]
    np.testing.assert_array_equal(t.data, [[1.5, 2.5], [3.5, 4.5]])


def test_time_column_found_anywhere_case_insensitive(tmp_path):
    text = "version=1\nendheader\na\tTime\tb\n1\t0\t2\n3\t0.1\t4\n"
    t = read_storage(write(tmp_path / "t.sto", text))
    assert t.name == "" and t.in_degrees is False  # new style without inDegrees: radians
    assert t.labels == ["a", "b"]
    np.testing.assert_array_equal(t.time, [0, 0.1])
    np.testing.assert_array_equal(t.data, [[1, 2], [3, 4]])


def test_trailing_tabs_ignored(tmp_path):
    text = "x\t\t\nversion=1\t\t\nendheader\t\t\ntime\ta\t\n0\t1\t\n1\t2\t\n"
    t = read_storage(write(tmp_path / "tabs.mot", text))
    assert t.name == "x" and t.labels == ["a"]
    np.testing.assert_array_equal(t.data[:, 0], [1, 2])


def test_nrows_and_ncolumns_mismatch_warn(tmp_path):
    text = "x\nversion=1\nnRows=5\nnColumns=7\nendheader\ntime\ta\n0\t1\n1\t2\n2\t3\n"
    path = write(tmp_path / "counts.sto", text)
    with pytest.warns(UserWarning) as record:
        t = read_storage(path)
    messages = [str(w.message) for w in record]
    assert any("counts.sto" in m and "nRows=5" in m and "3" in m for m in messages)
    assert any("counts.sto" in m and "nColumns=7" in m and "2" in m for m in messages)
    assert t.time.size == 3


def test_missing_label_lists_available(tmp_path):
    t = read_storage(write(tmp_path / "m.sto", "version=1\nendheader\ntime\ta\tb\n0\t1\t2\n"))
    assert t.has("a") and not t.has("c")
    with pytest.raises(DataError, match=r"m\.sto.*'c'.*has: a, b"):
        t.column("c")
    np.testing.assert_array_equal(t.columns(["b", "a"]), [[2, 1]])


def test_table_shape_check():
    with pytest.raises(DataError, match="shape"):
        Table(path=None, name="x", time=np.zeros(3), labels=["a"], data=np.zeros((2, 1)))


# ------------------------------------------------------------------ malformed files

HEADER = "Coordinates\nversion=1\nnRows=2\nnColumns=3\ninDegrees=no\n"
MALFORMED = {
    "truncated_header.mot": ("Coordinates\nversion=1\nnRo", "endheader"),
    "no_endheader.mot": (HEADER + "time\ta\tb\n0\t1\t2\n", "endheader"),
    "non_numeric.mot": (HEADER + "endheader\ntime\ta\tb\n0\t1\t2\n0.1\tabc\t2\n",
                        r"line 9.*'abc'.*column 2 \('a'\)"),
    "ragged_row.mot": (HEADER + "endheader\ntime\ta\tb\n0\t1\t2\n0.1\t1\n",
                       r"line 9: 2 values, expected 3"),
    "empty_cell.mot": (HEADER + "endheader\ntime\ta\tb\n0\t1\t2\n0.1\t\t2\n",
                       r"line 9: empty cell in column 2"),
    "missing_time.mot": (HEADER + "endheader\nt\ta\tb\n0\t1\t2\n", r"no 'time' column"),
    "no_labels.mot": (HEADER + "endheader\n", "no column-label line"),
    "no_data.mot": (HEADER + "endheader\ntime\ta\tb\n\n", "no data rows"),
    "bad_indegrees.mot": (HEADER.replace("inDegrees=no", "inDegrees=maybe")
                          + "endheader\ntime\ta\tb\n0\t1\t2\n", r"line 5: inDegrees='maybe'"),
    "bad_nrows.mot": (HEADER.replace("nRows=2", "nRows=two")
                      + "endheader\ntime\ta\tb\n0\t1\t2\n", r"line 3: nRows='two'"),
    "time_backwards.mot": (HEADER + "endheader\ntime\ta\tb\n1\t1\t2\n0\t1\t2\n",
                           r"line 9: time 0 s comes after 1 s"),
    "empty.mot": ("", "empty"),
}


@pytest.mark.parametrize("name", sorted(MALFORMED))
def test_malformed_file_raises_data_error_naming_file(tmp_path, name):
    text, what = MALFORMED[name]
    path = write(tmp_path / name, text)
    with pytest.raises(DataError, match=what) as err:
        read_storage(path)
    assert name in str(err.value)


def test_missing_file_and_directory_and_binary(tmp_path):
    with pytest.raises(DataError, match=r"nope\.sto: file not found"):
        read_storage(tmp_path / "nope.sto")
    with pytest.raises(DataError, match="directory"):
        read_storage(tmp_path)
    (tmp_path / "bin.sto").write_bytes(b"\x00\x01\x02endheader")
    with pytest.raises(DataError, match=r"bin\.sto.*binary"):
        read_storage(tmp_path / "bin.sto")


# ------------------------------------------------------------------ degrees -> radians


@pytest.mark.parametrize("model, ik", [
    ("gait2392", DATA / "gait2392" / "subject01_walk1_ik.mot"),
    ("gait10dof", DATA / "gait10dof18musc" / "reference" / "IK" / "subject01_walk_IK.mot"),
])
def test_coordinates_to_si_matches_opensim_conversion(model, ik):
    """OpenSim converted the same IK rows to radians (make_muscle_paths.py trial frames)."""
    ref_path = REF / f"muscle_paths_{model}.npz"
    if not ref_path.exists():
        pytest.skip(f"{ref_path} missing")
    ref = np.load(ref_path)
    names = ref["coord_names"].tolist()
    rotational = {n for n, tr in zip(names, ref["is_translational"]) if not tr}
    table = read_storage(ik)
    assert table.in_degrees
    si = coordinates_to_si(table, rotational)
    assert si.in_degrees is False and si.header["inDegrees"] == "no"
    assert table.in_degrees is True  # the input is not modified
    trial = ref["is_trial_frame"]
    rows = np.searchsorted(si.time, ref["trial_time"][trial])
    np.testing.assert_allclose(si.time[rows], ref["trial_time"][trial], atol=1e-12)
    ours = si.columns(names)[rows]
    np.testing.assert_allclose(ours, ref["q"][trial], rtol=0, atol=1e-12)
    translations = [n for n in names if n not in rotational]
    np.testing.assert_array_equal(si.columns(translations), table.columns(translations))


def test_coordinates_to_si_state_paths_and_radian_tables():
    t = Table(path=None, name="s", time=np.array([0.0]),
              labels=["/jointset/knee_r/knee_angle_r/value", "/jointset/knee_r/knee_angle_r/speed",
                      "/jointset/ground_pelvis/pelvis_tx/value", "knee_angle_r"],
              data=np.array([[90.0, 180.0, 1.0, 45.0]]), in_degrees=True)
    si = coordinates_to_si(t, {"knee_angle_r"})
    np.testing.assert_allclose(si.data, [[np.pi / 2, np.pi, 1.0, np.pi / 4]], rtol=1e-15)
    again = coordinates_to_si(si, {"knee_angle_r"})  # already radians: unchanged copy
    np.testing.assert_array_equal(again.data, si.data)
    assert again.data is not si.data


def test_coordinates_to_si_flags_degrees_stored_as_radians():
    """subject01_walk1_RRA_Kinematics_q.sto says inDegrees=no but holds degrees."""
    table = read_storage(DATA / "gait2392" / "subject01_walk1_RRA_Kinematics_q.sto")
    rotational = {lab for lab in table.labels if not lab.startswith("pelvis_t")}
    with pytest.warns(UserWarning, match=r"RRA_Kinematics_q\.sto.*knee_angle_r.*inDegrees=no"):
        coordinates_to_si(table, rotational)


@pytest.mark.parametrize("repeated", [False, True], ids=["distinct rows", "held rows"])
def test_written_numbers_are_the_repr_of_each_value(tmp_path, repeated):
    """The writer's fast path (the json encoder's float loop) writes exactly ``repr`` of every
    number, on awkward values and on the held-rows path (a row repeating the row before is
    formatted once)."""
    rng = np.random.default_rng(7)
    time = np.cumsum(rng.uniform(1e-4, 1e-2, 40))
    data = rng.normal(size=(40, 3)) * np.array([1e-300, 1.0, 1e300])
    data[0, 0], data[1, 1], data[2, 2], data[3, 1] = -0.0, np.pi, 1 / 3, 5e-324
    if repeated:
        data[1::2] = data[0::2]
    path = write_storage(tmp_path / "x.sto", time, ["a", "b", "c"], data)
    rows = path.read_text().split("endheader\n")[1].splitlines()[1:]
    expected = ["\t".join(map(repr, [t] + list(r))) for t, r in zip(time.tolist(), data.tolist())]
    assert rows == expected
