"""Inverse dynamics reads and fits only what its time window needs: the GRF rows within the
window plus a margin (read_storage / read_external_loads ``window=``), the differentiating spline
on the filtered samples near the window (prepare_coordinates). Each is compared with the whole-data computation it replaces (the
references: full read, full fit; the shortcuts' end effects are below rounding)."""
from __future__ import annotations

import warnings

import numpy as np
import pytest

import biomech as bm
from biomech.errors import DataError
from biomech.numerics.coordinates import SPLINE_MARGIN, natural_quintic, prepare_coordinates
from biomech.io.external_loads import WINDOW_MARGIN, read_external_loads
from biomech.io.storage import read_storage
from biomech.model.loads import sample_external_loads
from conftest import DATA, load

GRF_MOT = DATA / "gait2392/subject01_walk1_grf.mot"
GRF_XML = DATA / "gait2392/subject01_walk1_grf.xml"
IK = DATA / "gait2392/subject01_walk1_ik.mot"


def test_windowed_read_is_the_full_read_cut():
    full = read_storage(GRF_MOT)
    part = read_storage(GRF_MOT, window=(0.5, 2.0), margin=7)
    inside = np.flatnonzero((full.time >= 0.5) & (full.time <= 2.0))
    rows = np.arange(inside[0] - 7, inside[-1] + 8)
    np.testing.assert_array_equal(part.time, full.time[rows])
    np.testing.assert_array_equal(part.data, full.data[rows])
    assert part.labels == full.labels and part.header == full.header and part.in_degrees == full.in_degrees


@pytest.mark.parametrize("window", [(-1.0, 2.0), (0.5, 99.0), (0.0, 2.0), (2.0, 1.0)])
def test_window_reaching_the_ends_reads_everything(window):
    full = read_storage(GRF_MOT)
    part = read_storage(GRF_MOT, window=window, margin=3)
    np.testing.assert_array_equal(part.data, full.data)


def test_irregular_files_fall_back_to_the_full_read(tmp_path):
    lines = GRF_MOT.read_text().split("\n")
    label_at = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader") + 1
    # a blank line inside the window: read as without a window (blank lines are skipped)
    blank = lines[:label_at + 600] + [""] + lines[label_at + 600:]
    p = tmp_path / "blank.mot"
    p.write_text("\n".join(blank))
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # 1501 rows as declared, with or without the window
        full = read_storage(p)
        part = read_storage(p, window=(0.5, 2.0), margin=3)
    np.testing.assert_array_equal(part.data, full.data)
    assert part.n_rows == 1501
    # a declared row count that disagrees: the same warning as the full read gives
    wrong = [ln.replace("nRows=1501", "nRows=1400") for ln in lines]
    p = tmp_path / "wrong.mot"
    p.write_text("\n".join(wrong))
    with pytest.warns(UserWarning, match="nRows=1400 but the file has 1501"):
        part = read_storage(p, window=(0.5, 2.0), margin=3)
    assert part.n_rows == 1501


def test_bad_row_inside_the_window_is_reported_with_its_line(tmp_path):
    lines = GRF_MOT.read_text().split("\n")
    label_at = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader") + 1
    cells = lines[label_at + 700].split("\t")
    cells[3] = "oops"
    lines[label_at + 700] = "\t".join(cells)
    p = tmp_path / "bad.mot"
    p.write_text("\n".join(lines))
    with pytest.raises(DataError, match=rf"bad\.mot, line {label_at + 701}: non-numeric value 'oops'"):
        read_storage(p, window=(0.5, 2.0), margin=3)


def test_decreasing_time_in_the_window_names_its_line(tmp_path):
    lines = GRF_MOT.read_text().split("\n")
    label_at = next(i for i, ln in enumerate(lines) if ln.strip().lower() == "endheader") + 1
    a, b = label_at + 700, label_at + 701  # swap two rows
    lines[a], lines[b] = lines[b], lines[a]
    p = tmp_path / "back.mot"
    p.write_text("\n".join(lines))
    with pytest.raises(DataError, match=rf"back\.mot, line {b + 1}: time .* comes after"):
        read_storage(p, window=(0.5, 2.0), margin=3)


def test_windowed_loads_sample_as_the_full_file():
    """The natural cubic spline through the rows near the window gives the loads at the frames
    as the spline through every row does (WINDOW_MARGIN rows: end effects ~0.27**margin)."""
    model = load("gait2392", muscles=False)
    times = prepare_coordinates(model, read_storage(IK), 0.5, 2.0, 6.0).time
    full = read_external_loads(GRF_XML)
    part = read_external_loads(GRF_XML, window=(times[0], times[-1]))
    assert part.time.size < full.time.size
    assert part.time[0] < times[0] and part.time[-1] > times[-1]
    assert np.count_nonzero(part.time < times[0]) == WINDOW_MARGIN
    for a, b in zip(sample_external_loads(model, full, times), sample_external_loads(model, part, times)):
        for x, y in ((a.force, b.force), (a.point, b.point), (a.torque, b.torque)):
            np.testing.assert_allclose(y, x, rtol=0, atol=1e-13 * max(1.0, float(np.abs(x).max())))


def test_windowed_spline_differentiates_as_the_full_fit():
    model = load("gait2392", muscles=False)
    kin, (ts, qs) = prepare_coordinates(model, read_storage(IK), 0.5, 2.0, 6.0, return_samples=True)
    assert ts.size > kin.time.size + 2 * SPLINE_MARGIN  # the window is a part of the samples
    s = natural_quintic(ts, qs)
    for got, nu in ((kin.q, 0), (kin.v, 1), (kin.a, 2)):
        ref = s(kin.time, nu)
        np.testing.assert_allclose(got, ref, rtol=0, atol=1e-12 * float(np.abs(ref).max()))


def test_inverse_dynamics_with_paths_equals_with_full_tables():
    """The path call (windowed GRF read) and the call with the tables read in full agree."""
    model = load("gait2392", muscles=False)
    a = bm.inverse_dynamics(model, IK, GRF_XML, t0=0.5, t1=2.0, lowpass=6.0)
    b = bm.inverse_dynamics(model, read_storage(IK), read_external_loads(GRF_XML), t0=0.5, t1=2.0, lowpass=6.0)
    np.testing.assert_allclose(a.tau, b.tau, rtol=0, atol=1e-10)
    np.testing.assert_allclose(a.residual_force, b.residual_force, rtol=0, atol=1e-10)


def test_broken_loads_xml_names_its_line(tmp_path):
    text = GRF_XML.read_text().replace("<datafile>", "<datafile", 1)
    p = tmp_path / "broken.xml"
    p.write_text(text)
    line = text[:text.index("<datafile")].count("\n") + 1
    with pytest.raises(DataError, match=rf"broken\.xml, line {line}, column \d+: not well-formed"):
        read_external_loads(p)
