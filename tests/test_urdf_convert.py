"""`biomech convert`: URDF skeleton + sidecar, checked against the .osim it came from (identity:
the same physics from two files), against yourdfpy and against Pinocchio's own URDF parser
(independent readers of the URDF)."""
from __future__ import annotations

import argparse
import functools
import json
import logging
import shutil
import warnings
import dataclasses
from dataclasses import fields
from pathlib import Path

import numpy as np
import pinocchio as pin
import pytest

import biomech as bm
from biomech.cli.convert import register
from biomech.tools.convert import convert_model
from biomech.errors import ModelError
from biomech.io.urdf import read_urdf
from conftest import MODELS, load

CASES = ["gait2392", "laiarnold", "gait10dof", "arm26"]
POSE_TOL = 1e-10  # m, and rotation-matrix entries
MTU_TOL = 1e-10  # m (lengths, moment arms)
ID_TOL = 1e-8  # N m / N


@functools.lru_cache(maxsize=None)
def converted(name: str, root: str) -> Path:
    return convert_model(MODELS[name], Path(root) / name)


@pytest.fixture(scope="module")
def outdir(tmp_path_factory):
    return str(tmp_path_factory.mktemp("converted"))


def load_converted(name, outdir):
    with warnings.catch_warnings():
        warnings.simplefilter("error")  # wrapping models (arm26, laiarnold) load with their wraps, silently
        return bm.load_model(converted(name, outdir))


def random_states(model, n=25, seed=0):
    rng = np.random.default_rng(seed)
    lo, hi = model.coord_range.T
    q = model.apply_couplers(rng.uniform(lo, hi, (n, model.nq)))
    return q, rng.normal(size=q.shape), rng.normal(size=q.shape)


@pytest.mark.parametrize("name", CASES)
def test_pinocchio_models_are_the_same(name, outdir):
    a, b = load(name).pin, load_converted(name, outdir).pin
    assert list(a.names) == list(b.names)
    assert [a.joints[i].shortname() for i in range(a.njoints)] == [b.joints[i].shortname() for i in range(b.njoints)]
    assert list(a.parents) == list(b.parents)
    for i in range(1, a.njoints):
        np.testing.assert_allclose(b.jointPlacements[i].homogeneous, a.jointPlacements[i].homogeneous, atol=1e-14)
        np.testing.assert_allclose(b.inertias[i].matrix(), a.inertias[i].matrix(), atol=1e-14)


@pytest.mark.parametrize("name", CASES)
def test_model_description_round_trips(name, outdir):
    a, b = load(name), load_converted(name, outdir)
    for attr in ("coord_names", "coord_motion", "coord_joint", "body_names", "marker_names"):
        assert getattr(a, attr) == getattr(b, attr), attr
    for attr in ("coord_range", "coord_default", "coord_default_speed", "coord_locked", "coord_clamped",
                 "body_mass", "marker_location", "gravity", "marker_frame_ids", "body_frame_ids"):
        np.testing.assert_array_equal(getattr(a, attr), getattr(b, attr), err_msg=attr)
    assert [(c.name, c.dependent, c.independent, c.scale_factor, c.function.to_dict()) for c in a.couplers] == \
           [(c.name, c.dependent, c.independent, c.scale_factor, c.function.to_dict()) for c in b.couplers]
    assert [f.to_dict() for f in a.cmap.functions] == [f.to_dict() for f in b.cmap.functions]
    np.testing.assert_array_equal(a.cmap.pin_coord, b.cmap.pin_coord)
    # every muscle parameter, NaN where the class lacks it
    pa, pb = a.muscles.params, b.muscles.params
    for f in fields(pa):
        x, y = getattr(pa, f.name), getattr(pb, f.name)
        if x.dtype.kind == "O":
            for u, v in zip(x, y):
                assert (u is None) == (v is None), f.name
                if u is not None:
                    np.testing.assert_array_equal(u[0], v[0])
                    np.testing.assert_array_equal(u[1], v[1])
        elif x.dtype.kind == "f":
            np.testing.assert_array_equal(x, y, err_msg=f.name)
        else:
            assert list(x) == list(y), f.name
    for sa, sb in zip(a.muscles.specs, b.muscles.specs):
        assert [_wrap_fields(w) for w in sa.wraps] == [_wrap_fields(w) for w in sb.wraps], sa.name


def _wrap_fields(w):
    out = [w.wrap_object, w.method, tuple(w.range)]
    surface = getattr(w, "surface", None)
    if surface is not None:
        out += [(f.name, json.dumps(np.asarray(getattr(surface, f.name)).tolist())) for f in fields(surface)]
    return out


@pytest.mark.parametrize("name", CASES)
def test_same_kinematics_muscles_and_dynamics_on_random_states(name, outdir):
    a, b = load(name), load_converted(name, outdir)
    q, v, acc = random_states(a)
    pa, ra = bm.body_poses(a, q)
    pb, rb = bm.body_poses(b, q)
    ga, gb = bm.muscle_geometry(a, q, v), bm.muscle_geometry(b, q, v)
    errs = {"body positions": np.abs(pa - pb).max(), "body rotations": np.abs(ra - rb).max(),
            "mtu lengths": np.abs(ga.lengths - gb.lengths).max(), "mtu speeds": np.abs(ga.speeds - gb.speeds).max(),
            "moment arms": np.abs(ga.moment_arms - gb.moment_arms).max()}
    if a.marker_names:
        errs["markers"] = np.abs(bm.marker_positions(a, q) - bm.marker_positions(b, q)).max()
    ida = bm.generalized_forces(a, q, v, acc)
    idb = bm.generalized_forces(b, q, v, acc)
    errs["inverse dynamics"] = np.abs(ida - idb).max()
    compat = np.abs(bm.generalized_forces(a, q, v, acc, simbody_compat=True)
                    - bm.generalized_forces(b, q, v, acc, simbody_compat=True)).max()
    print(name, {k: f"{e:.1e}" for k, e in errs.items()}, f"simbody_compat ID {compat:.1e}")
    assert max(errs["body positions"], errs["body rotations"], errs.get("markers", 0.0)) < POSE_TOL
    assert max(errs["mtu lengths"], errs["moment arms"], errs["mtu speeds"]) < MTU_TOL
    assert errs["inverse dynamics"] < ID_TOL and compat < ID_TOL


def _no_warnings_load(path):
    import yourdfpy

    records = []
    handler = logging.Handler(level=logging.WARNING)
    handler.emit = records.append
    logger = logging.getLogger("yourdfpy")
    logger.addHandler(handler)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("error")
            robot = yourdfpy.URDF.load(str(path), load_meshes=False, build_collision_scene_graph=False)
            valid = robot.validate()
    finally:
        logger.removeHandler(handler)
    return robot, valid, records


@pytest.mark.parametrize("name", CASES)
def test_urdf_loads_in_yourdfpy_without_warnings_and_moves_the_same(name, outdir):
    model = load_converted(name, outdir)
    path = next(converted(name, outdir).glob("*.urdf"))
    robot, valid, records = _no_warnings_load(path)
    assert valid, robot._errors
    assert not records, [r.getMessage() for r in records]
    # yourdfpy's own forward kinematics, its configuration set from q through the coordinate map
    q, _, _ = random_states(model, n=4, seed=3)
    qp = model.cmap.q_pin(q)
    pm = model.pin
    order = list(robot.actuated_joint_names)
    assert sorted(order) == sorted(pm.names[1:])
    P, R = bm.body_poses(model, q)
    worst = 0.0
    for k in range(q.shape[0]):
        robot.update_cfg(np.array([qp[k, pm.joints[pm.getJointId(n)].idx_q] for n in order]))
        for b, body in enumerate(model.body_names):
            T = robot.get_transform(frame_to=body, frame_from="ground")
            worst = max(worst, np.abs(T[:3, 3] - P[k, b]).max(), np.abs(T[:3, :3] - R[k, b]).max())
    print(f"{name}: yourdfpy vs biomech body poses {worst:.1e}")
    assert worst < POSE_TOL


@pytest.mark.parametrize("name", CASES)
def test_pinocchio_urdf_parser_gives_the_same_model(name, outdir):
    ref = load(name)
    model = load_converted(name, outdir)
    path = next(converted(name, outdir).glob("*.urdf"))
    pu = pin.buildModelFromUrdf(str(path))
    pb = model.pin
    names = list(pb.names)[1:]
    assert sorted(names) == sorted(list(pu.names)[1:])
    # total mass and each segment's mass, centre of mass and inertia, as the .osim has them
    assert abs(sum(I.mass for I in pu.inertias) - ref.total_mass) < 1e-12
    links = {lk.name: lk.inertial for lk in read_urdf(path).links}
    for body in ref.spec.bodies:
        mass, com, inertia = links[body.name]
        assert mass == body.mass
        np.testing.assert_array_equal(com, body.com)
        np.testing.assert_array_equal(inertia, body.inertia)
    for n in names:
        np.testing.assert_allclose(pu.inertias[pu.getJointId(n)].matrix(), pb.inertias[pb.getJointId(n)].matrix(),
                                   atol=1e-12, err_msg=n)
    # kinematics and dynamics at random Pinocchio states, mapped by joint name
    rng = np.random.default_rng(7)
    pu.gravity = pb.gravity
    du, db = pu.createData(), pb.createData()
    worst_x, worst_tau = 0.0, 0.0
    for _ in range(5):
        qb, vb, ab = rng.uniform(-1, 1, pb.nq), rng.normal(size=pb.nv), rng.normal(size=pb.nv)
        qu, vu, au = np.zeros(pu.nq), np.zeros(pu.nv), np.zeros(pu.nv)
        for n in names:
            ju, jb = pu.joints[pu.getJointId(n)], pb.joints[pb.getJointId(n)]
            qu[ju.idx_q], vu[ju.idx_v], au[ju.idx_v] = qb[jb.idx_q], vb[jb.idx_v], ab[jb.idx_v]
        pin.framesForwardKinematics(pb, db, qb)
        pin.framesForwardKinematics(pu, du, qu)
        for n in names:
            worst_x = max(worst_x, np.abs(du.oMi[pu.getJointId(n)].homogeneous - db.oMi[pb.getJointId(n)].homogeneous).max())
        for body in model.body_names:
            worst_x = max(worst_x, np.abs(du.oMf[pu.getFrameId(body)].homogeneous
                                          - db.oMf[pb.getFrameId(body)].homogeneous).max())
        tu, tb = pin.rnea(pu, du, qu, vu, au), pin.rnea(pb, db, qb, vb, ab)
        for n in names:
            worst_tau = max(worst_tau, abs(tu[pu.joints[pu.getJointId(n)].idx_v] - tb[pb.joints[pb.getJointId(n)].idx_v]))
    print(f"{name}: Pinocchio URDF parser vs biomech: placements {worst_x:.1e}, rnea {worst_tau:.1e}")
    assert worst_x < POSE_TOL and worst_tau < ID_TOL


def test_limits_are_the_coordinate_ranges_through_the_functions(outdir):
    model = load_converted("gait2392", outdir)
    joints = {j.name: j for j in read_urdf(next(converted("gait2392", outdir).glob("*.urdf"))).joints}
    lo, hi = model.coord_range[model.coord_index("knee_angle_r")]
    assert joints["knee_r_rotation1"].limit == (lo, hi)
    k = list(model.pin.names).index("knee_r_translation2") - 1
    y = model.cmap.functions[k].value(np.linspace(lo, hi, 5001))
    assert joints["knee_r_translation2"].limit[0] == pytest.approx(y.min(), abs=1e-9)
    assert joints["knee_r_translation2"].limit[1] == pytest.approx(y.max(), abs=1e-9)


def test_sidecar_is_versioned_json_with_the_coordinate_map(outdir):
    d = json.loads(next(converted("gait2392", outdir).glob("*.sidecar.json")).read_text())
    assert d["format"] == "biomech-model-sidecar" and d["schema_version"] == 1
    knee = next(j for j in d["joints"] if j["name"] == "knee_r")
    t1 = next(u for u in knee["urdf_joints"] if u["name"] == "knee_r_translation1")
    assert t1["coordinate"] == "knee_angle_r" and t1["function"]["type"] == "MultiplierFunction"
    assert d["source"]["file"] == "subject01_simbody.osim" and len(d["source"]["sha256"]) == 64
    assert len(d["muscles"]) == 92 and len(d["markers"]) == 39


def _copy(name, outdir, tmp_path):
    dst = tmp_path / name
    shutil.copytree(converted(name, outdir), dst)
    return dst, next(dst.glob("*.sidecar.json")), next(dst.glob("*.urdf"))


def _edit_json(path, fn):
    d = json.loads(path.read_text())
    fn(d)
    path.write_text(json.dumps(d))


@pytest.mark.parametrize("edit, message", [
    (lambda d: d.update(schema_version=99), "schema_version 99"),
    (lambda d: d.update(format="other"), "not a biomech model sidecar"),
    (lambda d: d["joints"][1]["urdf_joints"].pop(0), "needs it to hang from 'pelvis'"),
    (lambda d: d["joints"][0]["urdf_joints"][0].update(coordinate="nope"), "'nope', which is not a coordinate"),
    (lambda d: d["muscles"][0]["parameters"].update(bogus=1.0), "unknown parameter(s) bogus"),
    (lambda d: d["muscles"][0]["path"][0].update(kind="wobbly"), "kind 'wobbly'"),
    (lambda d: d["joints"][0]["urdf_joints"][0].update(function={"type": "Sine"}), "unknown function type"),
])
def test_broken_sidecar_is_a_model_error_naming_the_file(edit, message, outdir, tmp_path):
    folder, side, _ = _copy("gait2392", outdir, tmp_path)
    _edit_json(side, edit)
    with pytest.raises(ModelError) as exc:
        bm.load_model(folder)
    assert message in str(exc.value)
    assert str(folder) in str(exc.value)  # names the file (the sidecar, or the URDF it contradicts)


def test_broken_urdf_is_a_model_error(outdir, tmp_path):
    folder, _, urdf = _copy("gait2392", outdir, tmp_path)
    text = urdf.read_text()
    urdf.write_text(text.replace('<joint name="knee_r_rotation1"', '<joint name="renamed"'))
    with pytest.raises(ModelError, match="knee_r_rotation1"):
        bm.load_model(folder)
    extra = ('<link name="sensor" /><joint name="sensor_mount" type="fixed"><parent link="torso" />'
             '<child link="sensor" /></joint></robot>')
    urdf.write_text(text.replace("</robot>", extra))
    with pytest.raises(ModelError, match="sensor_mount are not in the sidecar's joint map"):
        bm.load_model(folder)
    urdf.write_text("<robot")
    with pytest.raises(ModelError, match="not a valid XML"):
        bm.load_model(folder)
    (folder / "extra.sidecar.json").write_text("{}")
    with pytest.raises(ModelError, match="expected one"):
        bm.load_model(folder)


def test_a_urdf_or_sidecar_path_loads_too_and_a_lone_urdf_is_refused(outdir, tmp_path):
    folder = converted("arm26", outdir)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        m1 = bm.load_model(next(folder.glob("*.urdf")))
        m2 = bm.load_model(next(folder.glob("*.sidecar.json")))
    assert m1.nq == m2.nq == 2
    lone = tmp_path / "lone.urdf"
    shutil.copy(next(folder.glob("*.urdf")), lone)
    with pytest.raises(ModelError, match="sidecar"):
        bm.load_model(lone)


def test_cli_convert(tmp_path, capsys):
    parser = argparse.ArgumentParser(prog="biomech")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["convert", str(MODELS["gait10dof"]), "--out", str(tmp_path / "g10"), "--name", "g10",
                              "--lock", "lumbar_extension=0.1"])
    assert args.func(args) == 0
    out = capsys.readouterr().out
    assert "g10.urdf" in out and "9 coordinates" in out
    model = bm.load_model(tmp_path / "g10")
    assert "lumbar_extension" not in model.coord_names
    side = json.loads((tmp_path / "g10" / "g10.sidecar.json").read_text())
    assert side["locked_coordinates"] == {"lumbar_extension": 0.1}


def test_locked_coordinate_equals_the_full_model_at_that_value(tmp_path):
    """Locking knee_angle_r (conditional and moving path points depend on it) at -0.7 rad."""
    full = load("gait2392")
    out = convert_model(MODELS["gait2392"], tmp_path / "k", lock={"knee_angle_r": -0.7})
    red = bm.load_model(out)
    assert red.nq == full.nq - 1
    keep = [full.coord_index(c) for c in red.coord_names]
    q, v, acc = random_states(red, seed=5)
    qf = np.tile(full.coord_default, (q.shape[0], 1))
    vf, af = np.zeros_like(qf), np.zeros_like(qf)
    qf[:, keep], vf[:, keep], af[:, keep] = q, v, acc
    qf[:, full.coord_index("knee_angle_r")] = -0.7
    gf, gr = bm.muscle_geometry(full, qf, vf), bm.muscle_geometry(red, q, v)
    assert np.abs(gf.lengths - gr.lengths).max() < MTU_TOL
    assert np.abs(gf.moment_arms[:, :, keep] - gr.moment_arms).max() < MTU_TOL
    assert np.abs(bm.generalized_forces(full, qf, vf, af)[:, keep] - bm.generalized_forces(red, q, v, acc)).max() < ID_TOL
    pf, _ = bm.body_poses(full, qf)
    pr, _ = bm.body_poses(red, q)
    assert np.abs(pf - pr).max() < POSE_TOL


def test_locking_a_coupled_coordinate(tmp_path):
    spec = load("laiarnold", muscles=False).spec
    dep = spec.couplers[0]
    with pytest.raises(ModelError, match=f"lock {dep.independent} instead"):
        convert_model(MODELS["laiarnold"], tmp_path / "x", lock=[dep.dependent], muscles=False)
    out = convert_model(MODELS["laiarnold"], tmp_path / "y", lock=[dep.independent], muscles=False)
    side = json.loads(next(out.glob("*.sidecar.json")).read_text())
    assert set(side["locked_coordinates"]) == {dep.independent, dep.dependent}
    assert bm.load_model(out).nq == load("laiarnold", muscles=False).nq - 2


def _same_spec(a, b, where=""):
    """Field-by-field equality of (nested) spec dataclasses holding arrays."""
    if dataclasses.is_dataclass(a):
        assert type(a) is type(b), where
        for f in fields(a):
            _same_spec(getattr(a, f.name), getattr(b, f.name), f"{where}.{f.name}")
    elif isinstance(a, dict):
        assert a.keys() == b.keys(), where
        for k in a:
            _same_spec(a[k], b[k], f"{where}[{k}]")
    elif isinstance(a, (tuple, list)):
        assert len(a) == len(b), where
        for k, (x, y) in enumerate(zip(a, b)):
            _same_spec(x, y, f"{where}[{k}]")
    elif isinstance(a, np.ndarray) or isinstance(b, np.ndarray):
        np.testing.assert_array_equal(a, b, err_msg=where)
    else:
        assert a == b, f"{where}: {a!r} != {b!r}"


def test_model_actuators_and_static_optimization_are_the_same_from_the_sidecar(outdir):
    """LaiArnold's 13 model CoordinateActuators come through the sidecar: the same actuators and
    the same static optimization (with the residual file's 20 more) from the .osim and from its
    converted URDF + sidecar."""
    from biomech.tools.static_optimization import static_optimization
    from biomech.model.actuators import model_actuators
    from conftest import DATA, REF

    osim, urdf = load("laiarnold"), load_converted("laiarnold", outdir)
    _same_spec(osim.spec.forces, urdf.spec.forces, "forces")
    a, b = model_actuators(osim), model_actuators(urdf)
    assert a.n == 13 and a.names[:3] == ["lumbar_ext", "lumbar_bend", "lumbar_rot"]
    _same_spec(a, b, "actuators")
    kw = dict(actuators=REF / "so_laiarnold_dropjump_actuators.xml", t0=1.5, t1=1.55, lowpass=6.0,
              simbody_compat=True)
    ik, loads = DATA / "opencap-dropjump/DJ1_ik.mot", REF / "DJ1_external_loads.xml"
    ra, rb = static_optimization(osim, ik, loads, **kw), static_optimization(urdf, ik, loads, **kw)
    assert ra.actuator_names == rb.actuator_names and len(ra.actuator_names) == 33
    assert ra.time.size > 5
    np.testing.assert_allclose(rb.activation, ra.activation, atol=1e-8)
    np.testing.assert_allclose(rb.controls, ra.controls, atol=1e-8)


def test_forces_and_contact_come_through_the_sidecar(tmp_path):
    """The jumper's limit forces, contact geometry and Hunt-Crossley forces are stored in the
    sidecar: the same force specs, and the same forward-dynamics right-hand side."""
    from biomech.forward.dynamics import ForwardModel

    src = MODELS.get("jumper") or Path(__file__).parent.parent / "data/jumper/DynamicJumperModel.osim"
    osim = bm.load_model(src)
    urdf = bm.load_model(convert_model(src, tmp_path / "jumper"))
    f = osim.spec.forces
    assert f.limit_forces and (f.hunt_crossley or f.smooth_contacts) and f.geometry
    _same_spec(f, urdf.spec.forces, "forces")
    fa, fb = ForwardModel(osim), ForwardModel(urdf)
    x = fa.initial_state()
    np.testing.assert_allclose(fb.evaluate(0.0, x).xdot, fa.evaluate(0.0, x).xdot, rtol=1e-9, atol=1e-9)
