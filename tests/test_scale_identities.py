"""Scaling: analytic cases and identities (no OpenSim).

- inertia rules: equal factors scale by s^2 (and the volume factor); unequal ones treat the
  body as a solid cylinder, exactly right for a real cylinder scaled along and across its axis;
- MarkerData's frame range and the measurement ratio on synthetic markers;
- the order of the scaling steps and the axes of a BodyScale;
- a uniform factor k on every body: body origins relative to the pelvis and every muscle path
  length scale by k, so optimal fibre and tendon slack lengths scale by k exactly;
- unit factors leave every pose, mass and muscle property unchanged.
"""
import warnings

import numpy as np
import pytest

import biomech as bm
from biomech.io.osim_write import OsimDocument
from biomech.io.scale_setup import Measurement, ManualScale, ModelScalerSetup
from biomech.io.trc import MarkerTable
from biomech.model import scale as sc
from biomech.model.kinematics import body_poses
from conftest import DATA

GENERIC = DATA / "gait2392" / "gait2392_thelen2003muscle.osim"


def _cylinder(m, r, L, axis):
    """Solid cylinder about its centre: (6,) xx yy zz xy xz yz."""
    d = np.full(3, m * (L * L / 12 + r * r / 4))
    d[axis] = 0.5 * m * r * r
    return np.r_[d, 0.0, 0.0, 0.0]


def test_uniform_factors_scale_inertia_by_s_squared_and_volume():
    I = np.array([0.13, 0.035, 0.14, 0.01, -0.002, 0.003])
    m, got = sc.scaled_inertia(9.3, I, [1.2, 1.2, 1.2], scale_mass=False)
    assert m == 9.3 and np.allclose(got, I * 1.44, rtol=1e-15)
    m, got = sc.scaled_inertia(9.3, I, [1.2, 1.2, 1.2], scale_mass=True)
    assert m == pytest.approx(9.3 * 1.2 ** 3, rel=1e-15)
    assert np.allclose(got, I * 1.2 ** 5, rtol=1e-14)


@pytest.mark.parametrize("axis", [0, 1, 2])
def test_unequal_factors_scale_a_cylinder_exactly(axis):
    m, r, L = 3.7, 0.04, 0.4
    s = np.full(3, 0.9)
    s[axis] = 1.25  # along the axis; the cross-section scales by 0.9 in both directions
    for scale_mass in (False, True):
        new_m, got = sc.scaled_inertia(m, _cylinder(m, r, L, axis), s, scale_mass)
        expect_m = m * np.prod(s) if scale_mass else m
        assert new_m == pytest.approx(expect_m, rel=1e-15)
        np.testing.assert_allclose(got, _cylinder(expect_m, r * 0.9, L * 1.25, axis), rtol=1e-13, atol=0)


def test_unequal_factors_scale_products_by_their_two_axes():
    I = _cylinder(2.0, 0.05, 0.3, 1) + np.array([0, 0, 0, 1e-4, -2e-4, 3e-4])
    s = np.array([1.1, 0.8, 1.3])
    _, got = sc.scaled_inertia(2.0, I, s, scale_mass=True)
    v = np.prod(s)
    np.testing.assert_allclose(got[3:], I[3:] * np.array([s[0] * s[1], s[0] * s[2], s[1] * s[2]]) * v, rtol=1e-15)


def test_massless_body_gets_zero_inertia():
    m, got = sc.scaled_inertia(0.0, [0.1, 0.1, 0.1, 0, 0, 0], [1.1, 0.9, 1.0], scale_mass=True)
    assert m == 0.0 and np.all(got == 0)


def test_marker_frame_range_is_opensims():
    t = np.round(np.arange(0, 1.01, 0.1), 10)
    assert sc.marker_frame_range(t, 0.25, 0.55) == (2, 6)  # last <= t0, first >= t1
    assert sc.marker_frame_range(t, 0.3, 0.6) == (3, 6)
    assert sc.marker_frame_range(t, -1.0, 5.0) == (0, 10)
    with pytest.raises(bm.DataError):
        sc.marker_frame_range(t, 0.6, 0.3)


def _table(xyz, names, dt=0.1):
    n = xyz.shape[0]
    return MarkerTable(path="synthetic.trc", time=np.arange(n) * dt, frame=np.arange(1, n + 1),
                       marker_names=list(names), xyz=xyz, rate=1 / dt, units_in_file="m")


def test_measurement_factor_is_the_mean_ratio_over_pairs_and_frames():
    rng = np.random.default_rng(3)
    n = 11
    xyz = rng.normal(size=(n, 4, 3))
    names = ["a", "b", "c", "d"]
    model = {k: rng.normal(size=3) for k in names}
    meas = Measurement("m", True, (("a", "b"), ("c", "d")), (("femur_r", "XYZ"),))
    f, why = sc.measurement_factor(model, _table(xyz, names), meas, (0.2, 0.7))
    frames = slice(2, 8)
    expect = np.mean([np.linalg.norm(xyz[frames, 1] - xyz[frames, 0], axis=1).mean()
                      / np.linalg.norm(model["a"] - model["b"]),
                      np.linalg.norm(xyz[frames, 3] - xyz[frames, 2], axis=1).mean()
                      / np.linalg.norm(model["c"] - model["d"])])
    assert why == "" and f == pytest.approx(expect, rel=1e-14)

    xyz[4, 2] = np.nan  # missing in one frame of the range: not usable (OpenSim skips it)
    f, why = sc.measurement_factor(model, _table(xyz, names), meas, (0.2, 0.7))
    assert np.isnan(f) and "missing" in why
    f, why = sc.measurement_factor({k: model[k] for k in "abc"}, _table(xyz, names), meas, (0.2, 0.7))
    assert np.isnan(f) and "'d' is not in the model" in why


def test_scaling_order_axes_and_skips():
    bodies = ("pelvis", "femur_r", "tibia_r")
    xyz = np.zeros((3, 2, 3))
    xyz[:, 1, 0] = 2.0  # experimental distance 2, model distance 1 -> factor 2
    markers = _table(xyz, ["a", "b"])
    pos = {"a": np.zeros(3), "b": np.array([0.0, 1.0, 0.0])}
    meas = (Measurement("m", True, (("a", "b"),), (("femur_r", "Y"), ("patella_r", "XYZ"))),
            Measurement("off", False, (("a", "b"),), (("pelvis", "XYZ"),)),
            Measurement("bad", True, (("a", "zz"),), (("pelvis", "XYZ"),)))
    manual = (ManualScale("femur_r", np.array([1.1, 1.2, 1.3])), ManualScale("tibia_r", np.array([3.0, 3.0, 3.0]), False))
    for order, femur in ((("measurements", "manualScale"), [1.1, 1.2, 1.3]),
                         (("manualScale", "measurements"), [1.1, 2.0, 1.3])):
        setup = ModelScalerSetup(scaling_order=order, measurements=meas, manual_scales=manual, time_range=(0, 1))
        with warnings.catch_warnings(record=True) as w:
            warnings.simplefilter("always")
            f = sc.scale_factors(bodies, setup, pos, markers)
        assert any("'bad' not used" in str(x.message) for x in w)
        np.testing.assert_array_equal(f.of("femur_r"), femur)
        np.testing.assert_array_equal(f.of("pelvis"), [1, 1, 1])
        np.testing.assert_array_equal(f.of("tibia_r"), [1, 1, 1])  # its Scale is not applied
        assert f.measurement_names == ("m",) and f.skipped == ("bad",) and f.ignored_segments == ("patella_r",)


def _scale_doc(factor_of, preserve=True, mass=None):
    doc = OsimDocument.read(GENERIC)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model0 = bm.load_model(GENERIC)
    names = model0.body_names
    f = sc.ScaleFactors(names, np.array([factor_of(b) for b in names], dtype=float))
    sc.scale_geometry(doc, f)
    sc.scale_inertial_properties(doc, f, scale_mass=not preserve)
    if mass is not None:
        sc.scale_masses(doc, mass / sc.total_mass(doc))
    return model0, doc


def _load(doc, tmp_path, name):
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.load_model(doc.write(tmp_path / f"{name}.osim"))


def test_uniform_factor_scales_geometry_and_paths_by_k(tmp_path):
    k = 1.17
    model0, doc = _scale_doc(lambda b: [k, k, k], preserve=False)
    model = _load(doc, tmp_path, "k")
    rng = np.random.default_rng(11)
    lo, hi = model0.coord_range.T
    q = rng.uniform(lo, hi, size=(8, model0.nq))
    q[:, [model0.coord_index(c) for c in ("pelvis_tx", "pelvis_ty", "pelvis_tz")]] = 0.0  # dofs: not scaled
    p0, _ = body_poses(model0, q)
    p1, _ = body_poses(model, q)
    np.testing.assert_allclose(p1, k * p0, rtol=0, atol=1e-14)
    l0 = model0.muscles.paths.evaluate(model0, q).lengths
    l1 = model.muscles.paths.evaluate(model, q).lengths
    np.testing.assert_allclose(l1, k * l0, rtol=1e-13)
    np.testing.assert_allclose(model.body_mass, model0.body_mass * k ** 3, rtol=1e-14)


def test_unit_factors_change_nothing(tmp_path):
    model0, doc = _scale_doc(lambda b: [1.0, 1.0, 1.0], preserve=True, mass=None)
    model = _load(doc, tmp_path, "one")
    rng = np.random.default_rng(5)
    lo, hi = model0.coord_range.T
    q = rng.uniform(lo, hi, size=(6, model0.nq))
    np.testing.assert_array_equal(body_poses(model, q)[0], body_poses(model0, q)[0])
    np.testing.assert_array_equal(model.body_mass, model0.body_mass)
    np.testing.assert_array_equal(model.muscles.paths.evaluate(model, q).lengths,
                                  model0.muscles.paths.evaluate(model0, q).lengths)


def test_subject_mass_keeps_the_distribution():
    model0, doc = _scale_doc(lambda b: [1.1, 0.9, 1.05] if b == "torso" else [1.0, 1.0, 1.0], preserve=True, mass=60.0)
    mass = np.array([doc.number(doc.bodies()[b], "mass") for b in model0.body_names])
    assert mass.sum() == pytest.approx(60.0, rel=1e-14)
    np.testing.assert_allclose(mass / mass.sum(), model0.body_mass / model0.body_mass.sum(), rtol=1e-14)


def test_multiplier_functions_wrap_once_and_then_multiply():
    import xml.etree.ElementTree as ET
    holder = ET.fromstring('<TransformAxis name="translation1"><axis>1 0 0</axis>'
                           '<SimmSpline name="function"><x>0 1</x><y>0 2</y></SimmSpline></TransformAxis>')
    container, fn = OsimDocument.function_slot(holder, "function")
    mf = OsimDocument.multiply_function(container, fn, 1.5)
    assert mf.tag == "MultiplierFunction" and mf.get("name") == "function"
    assert mf.find("function/SimmSpline") is not None and float(mf.findtext("scale")) == 1.5
    container, fn = OsimDocument.function_slot(holder, "function")
    assert fn is mf
    OsimDocument.multiply_function(container, fn, 2.0)
    assert float(mf.findtext("scale")) == 3.0 and len(holder.findall("MultiplierFunction")) == 1
    f = bm.io.osim_functions.parse_function(mf, "test")
    assert f.value(np.array([0.5]))[0] == pytest.approx(3.0 * 1.0)


def test_document_round_trip_keeps_scoped_tags(tmp_path):
    src = DATA / "jumper" / "DynamicJumperModel.osim"
    doc = OsimDocument.read(src)
    text = doc.to_string()
    assert "::" in text and "__" not in text.replace("__init__", "")
    import re
    original = sorted(set(re.findall(r"<([A-Za-z_][\w.]*::[\w.:]+)", src.read_text())))
    assert sorted(set(re.findall(r"<([A-Za-z_][\w.]*::[\w.:]+)", text))) == original
