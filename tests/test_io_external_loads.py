"""biomech.io.external_loads: ExternalLoads .xml + GRF data file.

Reference: what OpenSim 4.6 reads from every ExternalLoads xml of data/ (and the DJ1 file in
tests/reference/data/): per force the body, frames and identifiers, and the force, point and
torque ExternalForce returns at the data time stamps once connected to a model
(make_io_roundtrip.py -> io_opensim_reads.npz).
"""
from __future__ import annotations

import json
import os
import warnings
from pathlib import Path

import numpy as np
import pytest

from biomech.errors import DataError
from biomech.io.external_loads import read_external_loads
from biomech.io.storage import write_storage

REPO = Path(__file__).resolve().parents[1]
DATA = REPO / "data"
OPENSIM_READS = REPO / "tests" / "reference" / "data" / "io_opensim_reads.npz"
XML_IN_DATA = sorted(p for p in DATA.rglob("*.xml") if "<ExternalLoads" in p.read_text(errors="ignore")
                     and "<ExternalForce" in p.read_text(errors="ignore"))


@pytest.fixture(scope="module")
def opensim_reads():
    if not OPENSIM_READS.exists():
        pytest.skip(f"{OPENSIM_READS} missing: run tests/reference/make_io_roundtrip.py")
    return np.load(OPENSIM_READS)


def force_xml(forces: str, datafile: str | None = "grf.mot", extra: str = "") -> str:
    data = f"<datafile>{datafile}</datafile>" if datafile is not None else ""
    return (f'<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">\n'
            f'<ExternalLoads name="test"><objects>{forces}</objects><groups />{data}{extra}'
            f"</ExternalLoads></OpenSimDocument>\n")


def external_force(name="right", body="calcn_r", force="ground_force_v", point="ground_force_p",
                   torque="ground_torque_", more=""):
    parts = [f"<applied_to_body>{body}</applied_to_body>" if body is not None else "",
             "<force_expressed_in_body>ground</force_expressed_in_body>",
             "<point_expressed_in_body>ground</point_expressed_in_body>",
             f"<force_identifier>{force}</force_identifier>" if force is not None else "",
             f"<point_identifier>{point}</point_identifier>" if point is not None else "",
             f"<torque_identifier>{torque}</torque_identifier>" if torque is not None else "",
             more]
    return f'<ExternalForce name="{name}">{"".join(parts)}</ExternalForce>'


@pytest.fixture
def grf(tmp_path):
    """A small GRF file: columns ground_force_v{x,y,z}, ground_force_p{x,y,z}, ground_torque_{x,y,z}."""
    labels = [f"ground_force_v{a}" for a in "xyz"] + [f"ground_force_p{a}" for a in "xyz"] + \
             [f"ground_torque_{a}" for a in "xyz"]
    time = np.linspace(0, 0.04, 5)
    data = np.arange(45, dtype=float).reshape(5, 9) + 0.5
    write_storage(tmp_path / "grf.mot", time, labels, data)
    return tmp_path, time, labels, data


# ------------------------------------------------------------------ real data


def test_every_external_loads_xml_in_data_is_referenced(opensim_reads):
    assert {str(p.relative_to(REPO)) for p in XML_IN_DATA} <= set(opensim_reads["loads_files"].tolist())
    assert len(XML_IN_DATA) == 6


@pytest.mark.parametrize("k", range(7))
def test_matches_opensim_external_forces(k, opensim_reads):
    rel = str(opensim_reads["loads_files"][k])
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # hamner grf: datarows mismatch
        loads = read_external_loads(REPO / rel)
    meta = json.loads(str(opensim_reads[f"loads{k}_forces"]))
    assert [f.name for f in loads.forces] == [m["name"] for m in meta]
    assert os.path.relpath(loads.datafile, REPO) == str(opensim_reads[f"loads{k}_datafile"])
    np.testing.assert_array_equal(loads.time, opensim_reads[f"loads{k}_time"])
    rows = opensim_reads[f"loads{k}_rows"]
    for i, (force, m) in enumerate(zip(loads.forces, meta)):
        assert force.applied_to_body == m["applied_to_body"]
        assert force.force_expressed_in_body == m["force_expressed_in_body"]
        assert force.point_expressed_in_body == m["point_expressed_in_body"]
        assert (force.force_identifier, force.point_identifier, force.torque_identifier) == \
            (m["force_identifier"], m["point_identifier"], m["torque_identifier"])
        assert force.force_columns == tuple(m["force_identifier"] + a for a in "xyz")
        for ours, key in ((force.force, "force"), (force.point, "point"), (force.torque, "torque")):
            ref = opensim_reads[f"loads{k}_{key}"][i]
            scale = max(1.0, float(np.abs(ref).max()))
            np.testing.assert_allclose(ours[rows], ref, rtol=0, atol=1e-12 * scale,
                                       err_msg=f"{rel} {force.name} {key}")


def test_gait2392_loads_physically_plausible():
    loads = read_external_loads(DATA / "gait2392" / "subject01_walk1_grf.xml")
    right, left = loads.forces
    assert (right.applied_to_body, left.applied_to_body) == ("calcn_r", "calcn_l")
    # peak vertical GRF of walking ~ 1.0-1.3 body weight (subject01 ~ 72 kg)
    assert 700 < right.force[:, 1].max() < 1000 and 700 < left.force[:, 1].max() < 1000
    assert np.all(np.abs(right.point) < 3.0)  # metres, not mm
    assert loads.force(left.name) is left
    with pytest.raises(DataError, match=r"subject01_walk1_grf\.xml.*no ExternalForce 'nope'"):
        loads.force("nope")


# ------------------------------------------------------------------ features


def test_datafile_relative_to_xml_folder_and_override(grf, tmp_path):
    folder, time, labels, data = grf
    sub = folder / "setup"
    sub.mkdir()
    xml = sub / "loads.xml"
    xml.write_text(force_xml(external_force(), datafile="../grf.mot"))
    cwd = os.getcwd()
    try:
        os.chdir(REPO)  # resolution must not depend on the working directory
        loads = read_external_loads(xml)
    finally:
        os.chdir(cwd)
    assert Path(loads.datafile) == folder / "grf.mot"
    np.testing.assert_array_equal(loads.time, time)
    f = loads.forces[0]
    np.testing.assert_array_equal(f.force, data[:, 0:3])
    np.testing.assert_array_equal(f.point, data[:, 3:6])
    np.testing.assert_array_equal(f.torque, data[:, 6:9])
    # datafile= overrides the xml's <datafile>
    other = write_storage(tmp_path / "other.mot", time, labels, 2 * data)
    loads2 = read_external_loads(xml, datafile=other)
    np.testing.assert_array_equal(loads2.forces[0].force, 2 * data[:, 0:3])


def test_prefix_rule_and_optional_point_and_torque(grf):
    folder, time, labels, data = grf
    xml = folder / "opt.xml"
    forces = (external_force("a", force="ground_force_v", point=None, torque=None)
              + external_force("b", force=None, point=None, torque="ground_torque")  # prefix rule
              + external_force("c", body="toes_r", force="ground_force_v", point="ground_force_p",
                               torque=None, more="<point_expressed_in_body></point_expressed_in_body>"))
    xml.write_text(force_xml(forces))
    loads = read_external_loads(xml)
    a, b, c = loads.forces
    assert a.point is None and a.torque is None
    np.testing.assert_array_equal(b.force, np.zeros((5, 3)))  # torque only: zero force
    np.testing.assert_array_equal(b.torque, data[:, 6:9])
    assert b.torque_columns == ("ground_torque_x", "ground_torque_y", "ground_torque_z")
    assert c.applied_to_body == "toes_r" and c.point_expressed_in_body == "ground"


def test_point_and_torque_in_mm_converted(tmp_path):
    labels = ["Fx", "Fy", "Fz", "Px", "Py", "Pz", "Mx", "My", "Mz"]
    data = np.tile([10.0, 700.0, -5.0, 250.0, 0.0, 1500.0, 0.0, 2000.0, 0.0], (3, 1))
    write_storage(tmp_path / "mm.mot", np.arange(3) * 0.001, labels, data, header={"units": "mm"})
    (tmp_path / "mm.xml").write_text(force_xml(
        external_force(force="F", point="P", torque="M"), datafile="mm.mot"))
    f = read_external_loads(tmp_path / "mm.xml").forces[0]
    np.testing.assert_array_equal(f.force[0], [10.0, 700.0, -5.0])  # N untouched
    np.testing.assert_allclose(f.point[0], [0.25, 0.0, 1.5], rtol=1e-15)  # mm -> m
    np.testing.assert_allclose(f.torque[0], [0.0, 2.0, 0.0], rtol=1e-15)  # N mm -> N m


def test_obsolete_properties_and_disabled_force_warn(grf):
    folder, *_ = grf
    extra = ("<external_loads_model_kinematics_file>ik.mot</external_loads_model_kinematics_file>"
             "<lowpass_cutoff_frequency_for_load_kinematics>6</lowpass_cutoff_frequency_for_load_kinematics>")
    forces = external_force("on") + external_force("off", more="<isDisabled>true</isDisabled>") \
        + external_force("off4", more="<appliesForce>false</appliesForce>")
    xml = folder / "old.xml"
    xml.write_text(force_xml(forces, extra=extra))
    with pytest.warns(UserWarning) as record:
        loads = read_external_loads(xml)
    messages = " | ".join(str(w.message) for w in record)
    assert "external_loads_model_kinematics_file" in messages
    assert "lowpass_cutoff_frequency_for_load_kinematics" in messages
    assert "'off' is disabled" in messages and "'off4' is disabled" in messages
    assert [f.name for f in loads.forces] == ["on"]


def test_default_lowpass_minus_one_is_silent(grf):
    folder, *_ = grf
    xml = folder / "quiet.xml"
    xml.write_text(force_xml(external_force(), extra="<lowpass_cutoff_frequency_for_load_kinematics>"
                             "-1</lowpass_cutoff_frequency_for_load_kinematics>"))
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        read_external_loads(xml)


def test_data_source_name_fallback(grf):
    folder, *_ = grf
    xml = folder / "src.xml"
    xml.write_text(force_xml(external_force(more="<data_source_name>grf.mot</data_source_name>"),
                             datafile=None))
    assert Path(read_external_loads(xml).datafile) == folder / "grf.mot"


# ------------------------------------------------------------------ malformed files


def _malformed():
    return {
        "not_xml.xml": ("this is not < xml at all", r"not well-formed XML"),
        "truncated.xml": (force_xml(external_force())[:120], r"line \d+, column \d+: not well-formed"),
        "no_body.xml": (force_xml(external_force("right", body=None)),
                        r"ExternalForce 'right' has no <applied_to_body>"),
        "no_external_loads.xml": ("<OpenSimDocument><Model name='m'/></OpenSimDocument>",
                                  r"no <ExternalLoads> element"),
        "missing_columns.xml": (force_xml(external_force("left", force="1_ground_force_v")),
                                r"ExternalForce 'left': force_identifier '1_ground_force_v' expects "
                                r"columns 1_ground_force_vx, 1_ground_force_vy, 1_ground_force_vz"),
        "no_identifiers.xml": (force_xml(external_force("x", force=None, torque=None)),
                               r"'x' has neither <force_identifier> nor <torque_identifier>"),
        "no_datafile.xml": (force_xml(external_force(), datafile=None), r"<datafile> is missing"),
        "datafile_gone.xml": (force_xml(external_force(), datafile="gone.mot"),
                              r"data file .*gone\.mot not found"),
        "bad_datafile.xml": (force_xml(external_force(), datafile="bad.mot"),
                             r"its data file cannot be read: .*bad\.mot: no 'endheader'"),
    }


@pytest.mark.parametrize("name", sorted(_malformed()))
def test_malformed_external_loads_raise_data_error_naming_file(grf, name):
    folder, *_ = grf
    (folder / "bad.mot").write_text("just text\n")
    text, what = _malformed()[name]
    xml = folder / name
    xml.write_text(text)
    with pytest.raises(DataError, match=what) as err:
        read_external_loads(xml)
    assert name in str(err.value)


def test_missing_xml(tmp_path):
    with pytest.raises(DataError, match=r"none\.xml: file not found"):
        read_external_loads(tmp_path / "none.xml")
