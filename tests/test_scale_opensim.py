"""Model scaling against OpenSim 4.6's ScaleTool (tests/reference/make_scale.py).

Cases: ``gait2392`` (the shipped subject01 setup: measurements, manual scales, subject mass,
marker placement), ``gait2392_nonuniform`` (manual X/Y/Z factors, masses by volume),
``arm26_nonuniform`` (manual factors, wrap objects, mass normalisation). Each setup is the
committed ``setup_scale_<case>.xml`` that OpenSim ran.
"""
import warnings

import numpy as np
import pytest

import biomech as bm
from biomech.model.kinematics import body_poses, marker_positions
from biomech.pipeline.scale import scale_model
from conftest import REF, reference

CASES = ["gait2392", "gait2392_nonuniform", "arm26_nonuniform"]

# tolerances (the acceptance is 0.1 % and 1 mm; the implementation reproduces OpenSim's arithmetic)
REL = 1e-9
LENGTH = 1e-9  # m
# arm26: biomech's path lengths over wrap objects differ from OpenSim's by ~1e-6 m at the default
# pose (path wrapping, not scaling), so the length ratio that rescales the muscles differs by ~1e-6
ARM26_MUSCLE_REL = 1e-5


@pytest.fixture(scope="module")
def scaled(tmp_path_factory):
    out = {}
    tmp = tmp_path_factory.mktemp("scale")
    for case in CASES:
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            res = scale_model(REF / f"setup_scale_{case}.xml", out=tmp / f"{case}.osim")
            model = bm.load_model(res.path)
            opensim_file = bm.load_model(REF / f"scale_{case}.osim")
        out[case] = dict(result=res, model=model, opensim_file=opensim_file, ref=reference(f"scale_{case}.npz"))
    return out


def _body_values(doc, names, tag, n):
    bodies = doc.bodies()
    return np.array([doc.vector(bodies[b], tag, n) for b in names])


def _rel(a, b):
    return np.abs(a - b) / np.maximum(np.abs(b), 1e-300)


@pytest.mark.parametrize("case", CASES)
def test_scale_factors(scaled, case):
    s = scaled[case]
    res, ref = s["result"], s["ref"]
    assert res.factors.body_names == tuple(ref["body_names"])
    f = np.array([res.factors.of(b) for b in ref["body_names"]])
    err = _rel(f, ref["scale_factors"]).max()
    print(f"{case}: body scale factors, max relative error {err:.1e}")
    assert err < REL
    # the 6-digit scale-set file OpenSim writes agrees too
    assert np.abs(f - ref["scale_factors_from_file"]).max() < 5e-6
    if res.factors.measurement_names:
        assert res.factors.measurement_names == tuple(ref["measurement_names"])
        assert _rel(res.factors.measurement_factors, ref["measurement_factor"]).max() < REL


@pytest.mark.parametrize("case", CASES)
def test_masses_inertias_centres_of_mass(scaled, case):
    s = scaled[case]
    doc, ref = s["result"].document, s["ref"]
    names = list(ref["body_names"])
    mass = _body_values(doc, names, "mass", 1)[:, 0]
    inertia = _body_values(doc, names, "inertia", 6)
    com = _body_values(doc, names, "mass_center", 3)
    nz = np.abs(ref["body_inertia"]) > 0
    m_err = np.abs(mass - ref["body_mass"]).max() / ref["body_mass"].max()
    i_err = _rel(inertia[nz], ref["body_inertia"][nz]).max()
    print(f"{case}: masses max rel error {m_err:.1e}, inertias {i_err:.1e}, "
          f"COM {np.abs(com - ref['body_com']).max():.1e} m")
    assert m_err < REL and i_err < REL
    assert np.all(inertia[~nz] == 0)
    assert np.abs(com - ref["body_com"]).max() < LENGTH
    assert s["result"].total_mass == pytest.approx(float(ref["total_mass"]), rel=REL)
    assert s["model"].total_mass == pytest.approx(float(ref["total_mass"]), rel=REL)


@pytest.mark.parametrize("case", CASES)
def test_muscle_fiber_and_tendon_lengths(scaled, case):
    s = scaled[case]
    doc, ref = s["result"].document, s["ref"]
    forces = {f.get("name"): f for f in doc.forces()}
    lopt = np.array([doc.number(forces[n], "optimal_fiber_length") for n in ref["muscle_names"]])
    lts = np.array([doc.number(forces[n], "tendon_slack_length") for n in ref["muscle_names"]])
    e1 = _rel(lopt, ref["optimal_fiber_length"]).max()
    e2 = _rel(lts, ref["tendon_slack_length"]).max()
    print(f"{case}: optimal fiber lengths max rel error {e1:.1e}, tendon slack lengths {e2:.1e}")
    tol = ARM26_MUSCLE_REL if case.startswith("arm26") else REL
    assert e1 < tol and e2 < tol
    # what the ratio is made of: the default-pose path lengths before and after scaling
    tol_l = 1e-5 if case.startswith("arm26") else LENGTH
    assert np.abs(s["result"].length_before - ref["generic_muscle_length_default"]).max() < tol_l
    assert np.abs(s["result"].length_after - ref["scaled_only_muscle_length_default"]).max() < tol_l


@pytest.mark.parametrize("case", CASES)
def test_body_origins_and_paths_at_random_poses(scaled, case):
    s = scaled[case]
    model, ref = s["model"], s["ref"]
    assert model.coord_names == tuple(ref["coord_names"])
    pos, rot = body_poses(model, ref["q"])
    e = np.abs(pos - ref["body_pos"]).max()
    print(f"{case}: body origins at {ref['q'].shape[0]} random poses, max error {1e3 * e:.1e} mm")
    assert e < LENGTH
    assert np.abs(rot - ref["body_rot"]).max() < 1e-9
    # same geometry as OpenSim's file, read by biomech (independent of biomech's path wrapping)
    other = s["opensim_file"]
    lengths = model.muscles.paths.evaluate(model, ref["q"]).lengths
    assert np.abs(lengths - other.muscles.paths.evaluate(other, ref["q"]).lengths).max() < 1e-12
    if not s["result"].placed:  # placed markers: see the marker-placement tests
        assert np.abs(marker_positions(model, ref["q"]) - ref["marker_pos"]).max() < LENGTH
    if not case.startswith("arm26"):  # no wrapping: biomech's lengths are OpenSim's
        assert np.abs(lengths - ref["muscle_length"]).max() < LENGTH


@pytest.mark.parametrize("case", CASES)
def test_markers_before_placement(scaled, case):
    s = scaled[case]
    res, ref = s["result"], s["ref"]
    assert set(res.scaled_only_markers) == set(ref["scaled_only_marker_names"])
    err = max(np.abs(res.scaled_only_markers[n] - ref["scaled_only_marker_location"][i]).max()
              for i, n in enumerate(ref["scaled_only_marker_names"]))
    assert err < LENGTH


def _marker_locations(doc, names):
    return np.array([doc.vector(doc.marker(n), "location", 3) for n in names])


def test_marker_placement_matches_converged_opensim(scaled):
    """The static pose solved to convergence (OpenSim's solver at accuracy 1e-10, same
    MarkerPlacer steps): placed markers and pose agree."""
    s = scaled["gait2392"]
    res, ref = s["result"], s["ref"]
    assert res.placed and res.markers_deleted == ()
    loc = _marker_locations(res.document, ref["marker_names"])
    e = np.abs(loc - ref["converged_marker_location"]).max()
    print(f"markers vs OpenSim's converged placement: max {1e3 * e:.1e} mm")
    assert e < 1e-6
    assert np.abs(res.static_pose.q[0] - ref["converged_static_q"]).max() < 1e-6


def test_marker_placement_at_opensims_pose(scaled):
    """At the ScaleTool's own static pose, the markers land where OpenSim put them (the pose
    is read from its states file, 8 decimals)."""
    ref = scaled["gait2392"]["ref"]
    res = scale_model(REF / "setup_scale_gait2392.xml", static_pose_q=ref["static_q"])
    assert res.static_pose is None
    loc = _marker_locations(res.document, ref["marker_names"])
    assert np.abs(loc - ref["marker_location"]).max() < 1e-6
    fixed = ref["marker_fixed"]
    moved = set(res.markers_moved)
    assert moved == {n for n, f in zip(ref["marker_names"], fixed) if not f}


def test_markers_against_the_scaletool_output(scaled):
    """OpenSim's MarkerPlacer stops its IK at the solver's default accuracy: biomech's static
    pose has a lower IK cost, and the torso markers (weight 1, weakly determined lumbar joint)
    differ by up to 8 mm; every other marker is within 1 mm of the ScaleTool's."""
    s = scaled["gait2392"]
    res, ref = s["result"], s["ref"]
    loc = _marker_locations(res.document, ref["marker_names"])
    err = np.abs(loc - ref["marker_location"]).max(axis=1)
    torso = ref["marker_frame"] == "torso"
    print(f"markers vs the ScaleTool: max {1e3 * err.max():.2f} mm (torso), "
          f"{1e3 * err[~torso].max():.2f} mm (other bodies)")
    assert err[~torso].max() < 1e-3 and err.max() < 1e-2

    # IK cost of both poses, on the scaled model before placement (the model the IK used)
    ik = res.static_pose
    tasks = res.setup.placer.tasks
    w = np.array(ik.marker_weights)
    doc = res.document.copy()
    for n, p in res.scaled_only_markers.items():
        doc.set_property(doc.marker(n), "location", p)
    from biomech.pipeline.scale import _load
    m0 = _load(doc, muscles=False)
    from biomech.io.trc import read_trc
    trc = read_trc(res.setup.placer.marker_file)
    rows = (trc.time >= 1.0) & (trc.time <= 2.0)
    target = trc.xyz[rows].mean(axis=0)[[trc.marker_names.index(n) for n in ik.marker_names]]
    idx = [m0.marker_names.index(n) for n in ik.marker_names]

    def cost(q):
        d = marker_positions(m0, q)[idx] - target
        c = 0.5 * np.sum(w * np.sum(d * d, axis=1)) / w.sum()
        for t in tasks.applied_coordinate_tasks:
            j = m0.coord_index(t.name)
            goal = m0.coord_default[j] if t.value_type == "default_value" else t.value
            c += 0.5 * t.weight * (q[j] - goal) ** 2
        return c

    ours, theirs = cost(ik.q[0]), cost(ref["static_q"])
    print(f"static IK cost: biomech {ours:.9e}, OpenSim's ScaleTool {theirs:.9e}")
    assert ours == pytest.approx(float(ik.cost[0]), rel=1e-9)
    assert ours < theirs


def test_wrap_objects(scaled):
    s = scaled["arm26_nonuniform"]
    doc, ref = s["result"].document, s["ref"]
    assert ref["wrap_name"].size == 4
    for i, name in enumerate(ref["wrap_name"]):
        w = next(e for e in doc.model.iter(str(ref["wrap_type"][i])) if e.get("name") == name)
        assert np.abs(doc.vector(w, "translation", 3) - ref["wrap_translation"][i]).max() < 1e-15
        if ref["wrap_type"][i] == "WrapCylinder":
            dims = [doc.number(w, "radius"), doc.number(w, "length")]
        else:
            dims = list(doc.vector(w, "dimensions", 3))
        assert np.abs(np.array(dims) - ref["wrap_dimensions"][i][:len(dims)]).max() < 1e-15


def test_written_model_is_named_after_the_tool(scaled):
    for case, s in scaled.items():
        setup_name = s["result"].setup.name
        assert s["model"].name == setup_name == s["opensim_file"].name
