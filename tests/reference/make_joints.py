"""Reference kinematics and dynamics of OpenSim 4.6's multi-coordinate joints
(ConstantCurvatureJoint, EllipsoidJoint, ScapulothoracicJoint), and InverseDynamicsTool on
the JA1 spine model.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimvenv/bin/python tests/reference/make_joints.py

Writes into tests/reference/data/:

* ``joints_test_model.osim``: a chain built here with the OpenSim API: ground -Scapulothoracic->
  b1 -ConstantCurvature-> b2 -Ellipsoid-> b3, offset frames and masses all non-trivial.
* ``joints_<case>.npz`` (case ``ja1spine``: data/c3d-sprinter/JA1_withspine_optimized.osim,
  and ``testmodel``): at random states (q within the coordinate ranges, speeds u and
  accelerations udot uniform in [-2, 2]): coordinate values, speeds and accelerations
  (OpenSim's u and udot), body origins ``p`` and rotations ``R`` in ground, body spatial
  velocities ``w``, ``v`` (angular, origin linear, ground), the accelerations from udot
  (``calcBodyAccelerationFromUDot``: ``alpha``, ``acc``), and the generalized forces of
  ``InverseDynamicsSolver.solve(s, udot)`` with every model force disabled (gravity only).
* ``id_ja1spine.sto``: InverseDynamicsTool, JA1_withspine_optimized.osim,
  JA1Gait35_ik_withspine.mot, JA1Gait35_external_forces.xml (JA1Gait35_grf.mot), 6 Hz
  coordinate low-pass, whole trial, muscles excluded.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_kinematics import DATA, OUT, append_readme

SEED = 20261223
N_STATES = 25
SPRINT = DATA / "c3d-sprinter"


def build_test_model(path: Path) -> None:
    m = osim.Model()
    m.setName("joints_test_model")
    m.setGravity(osim.Vec3(0.3, -9.81, 0.2))
    bodies = []
    for k, (mass, com, inertia) in enumerate([(2.0, (0.01, -0.05, 0.02), (0.02, 0.03, 0.025, 0.001, -0.002, 0.0015)),
                                               (3.0, (0.0, 0.12, -0.01), (0.05, 0.02, 0.04, 0.002, 0.001, -0.003)),
                                               (1.5, (0.03, 0.02, 0.05), (0.01, 0.015, 0.012, -0.001, 0.0005, 0.001))]):
        b = osim.Body(f"b{k + 1}", mass, osim.Vec3(*com), osim.Inertia(*inertia))
        m.addBody(b)
        bodies.append(b)
    st = osim.ScapulothoracicJoint("st", m.getGround(), osim.Vec3(0.05, 1.2, -0.03), osim.Vec3(0.2, -0.1, 0.3),
                                   bodies[0], osim.Vec3(-0.02, 0.04, 0.01), osim.Vec3(-0.3, 0.5, 0.1),
                                   osim.Vec3(0.08, 0.17, 0.1), osim.Vec2(0.01, -0.02), 0.4)
    cc = osim.ConstantCurvatureJoint("cc", bodies[0], osim.Vec3(0.02, 0.1, 0.01), osim.Vec3(0.1, 0.2, -0.3),
                                     bodies[1], osim.Vec3(0.0, -0.05, 0.01), osim.Vec3(0.0, 0.0, 0.2),
                                     osim.Vec3(0.1, 0.3, -0.2), 0.25)
    el = osim.EllipsoidJoint("el", bodies[1], osim.Vec3(0.03, 0.3, 0.02), osim.Vec3(-0.2, 0.1, 0.4),
                             bodies[2], osim.Vec3(0.01, 0.02, -0.03), osim.Vec3(0.3, -0.2, 0.1),
                             osim.Vec3(0.07, 0.12, 0.09))
    for j in (st, cc, el):
        m.addJoint(j)
    m.finalizeConnections()
    for i in range(m.getCoordinateSet().getSize()):
        c = m.getCoordinateSet().get(i)
        c.setRangeMin(-1.0)
        c.setRangeMax(1.0)
    m.printToXML(str(path))


def build_other_joints_model(path: Path) -> None:
    """Ground -Free-> c1 -Ball-> c2 -Gimbal-> c3 -Universal-> c4 -Planar-> c5 -Pin-> c6
    -Slider-> c7 -Weld-> c8, every joint with rotated, offset frames."""
    m = osim.Model()
    m.setName("other_joints_model")
    m.setGravity(osim.Vec3(0.1, -9.81, -0.2))
    kinds = [osim.FreeJoint, osim.BallJoint, osim.GimbalJoint, osim.UniversalJoint, osim.PlanarJoint,
             osim.PinJoint, osim.SliderJoint, osim.WeldJoint]
    parent = m.getGround()
    rng = np.random.default_rng(7)
    for k, kind in enumerate(kinds):
        b = osim.Body(f"c{k + 1}", 1.0 + 0.3 * k, osim.Vec3(*rng.uniform(-0.05, 0.05, 3)),
                      osim.Inertia(0.02 + 0.01 * k, 0.03, 0.025, 0.001, -0.002, 0.0015))
        m.addBody(b)
        j = kind(f"j{k + 1}_{kind.__name__}", parent, osim.Vec3(*rng.uniform(-0.1, 0.1, 3)),
                 osim.Vec3(*rng.uniform(-0.5, 0.5, 3)), b, osim.Vec3(*rng.uniform(-0.1, 0.1, 3)),
                 osim.Vec3(*rng.uniform(-0.5, 0.5, 3)))
        m.addJoint(j)
        parent = b
    m.finalizeConnections()
    for i in range(m.getCoordinateSet().getSize()):
        c = m.getCoordinateSet().get(i)
        c.setRangeMin(-1.0)
        c.setRangeMax(1.0)
    m.printToXML(str(path))


def load(path: Path):
    m = osim.Model(str(path))
    for i in range(m.getForceSet().getSize()):
        m.getForceSet().get(i).set_appliesForce(False)
    s = m.initSystem()
    return m, s


def u_indices(m, s, coords) -> list[int]:
    """System u index of each coordinate."""
    out = []
    for c in coords:
        s.updU().setToZero()
        c.setSpeedValue(s, 1.0)
        u = np.array([s.getU().get(i) for i in range(s.getNU())])
        out.append(int(np.argmax(u)))
    s.updU().setToZero()
    return out


def states(path: Path, rng, special=()) -> dict:
    m, s = load(path)
    cs = m.getCoordinateSet()
    coords = [cs.get(i) for i in range(cs.getSize())]
    names = [c.getName() for c in coords]
    ui = u_indices(m, s, coords)
    bs = m.getBodySet()
    bodies = [bs.get(i) for i in range(bs.getSize())]
    rngs = np.array([[max(c.getRangeMin(), -1.0), min(c.getRangeMax(), 1.0)] for c in coords])
    solver = osim.InverseDynamicsSolver(m)
    out = {k: [] for k in ("q", "u", "udot", "p", "R", "w", "v", "alpha", "acc", "tau", "mtu_length")}
    muscles = [m.getMuscles().get(i) for i in range(m.getMuscles().getSize())]
    matter = m.getMatterSubsystem()
    for k in range(N_STATES):
        q = rng.uniform(rngs[:, 0], rngs[:, 1])
        for name, val in special[k] if k < len(special) else ():
            q[names.index(name)] = val
        u = rng.uniform(-2, 2, len(coords))
        ud = rng.uniform(-2, 2, len(coords))
        for c, qi, uu in zip(coords, q, u):
            c.setValue(s, qi, False)
            c.setSpeedValue(s, uu)
        m.realizeVelocity(s)
        udot = osim.Vector(s.getNU(), 0.0)
        for i, a in zip(ui, ud):
            udot.set(i, a)
        A = osim.VectorOfSpatialVec()
        matter.calcBodyAccelerationFromUDot(s, udot, A)
        tau = solver.solve(s, udot)
        out["mtu_length"].append([mu.getLength(s) for mu in muscles])
        out["q"].append(q)
        out["u"].append(u)
        out["udot"].append(ud)
        out["tau"].append([tau.get(i) for i in ui])
        for key in ("p", "R", "w", "v", "alpha", "acc"):
            out[key].append([])
        for b in bodies:
            X = b.getTransformInGround(s)
            V = b.getVelocityInGround(s)
            Ab = A.get(int(b.getMobilizedBodyIndex()))
            out["p"][-1].append([X.p()[i] for i in range(3)])
            out["R"][-1].append([[X.R().get(i, j) for j in range(3)] for i in range(3)])
            out["w"][-1].append([V.get(0)[i] for i in range(3)])
            out["v"][-1].append([V.get(1)[i] for i in range(3)])
            out["alpha"][-1].append([Ab.get(0)[i] for i in range(3)])
            out["acc"][-1].append([Ab.get(1)[i] for i in range(3)])
    res = {k: np.array(v) for k, v in out.items()}
    res["coord_names"] = np.array(names)
    res["body_names"] = np.array([b.getName() for b in bodies])
    res["muscle_names"] = np.array([mu.getName() for mu in muscles])
    return res


def id_tool() -> Path:
    name = "id_ja1spine.sto"
    with tempfile.TemporaryDirectory() as tmp:
        tool = osim.InverseDynamicsTool()
        tool.setName("ja1spine")
        tool.setModelFileName(str(SPRINT / "JA1_withspine_optimized.osim"))
        tool.setCoordinatesFileName(str(SPRINT / "JA1Gait35_ik_withspine.mot"))
        tool.setExternalLoadsFileName(str(SPRINT / "JA1Gait35_external_forces.xml"))
        tool.setLowpassCutoffFrequency(6.0)
        sto = osim.Storage(str(SPRINT / "JA1Gait35_ik_withspine.mot"))
        tool.setStartTime(sto.getFirstTime())
        tool.setEndTime(sto.getLastTime())
        excl = osim.ArrayStr()
        excl.append("Muscles")
        tool.setExcludedForces(excl)
        tool.setResultsDir(tmp)
        tool.setOutputGenForceFileName(name)
        assert tool.run(), "InverseDynamicsTool failed"
        shutil.copy(Path(tmp) / name, OUT / name)
    return OUT / name


def main() -> None:
    rng = np.random.default_rng(SEED)
    model_path = OUT / "joints_test_model.osim"
    build_test_model(model_path)
    other_path = OUT / "joints_other_model.osim"
    build_other_joints_model(other_path)
    # states 0-1 of the test model put the ConstantCurvatureJoint on OpenSim's straight branch
    # (sin(theta) < 0.001: x + neutral_x = 0 and z + neutral_z = 0)
    special = ([("cc_coord_0", -0.1), ("cc_coord_1", -0.3)], [("cc_coord_0", -0.1), ("cc_coord_1", -0.3)])
    cases = {"ja1spine": (SPRINT / "JA1_withspine_optimized.osim", ()), "testmodel": (model_path, special),
             "othermodel": (other_path, ())}
    for case, (path, sp) in cases.items():
        res = states(path, rng, sp)
        np.savez_compressed(OUT / f"joints_{case}.npz", **res)
        print(case, res["q"].shape, "coords", len(res["coord_names"]))
    out = id_tool()
    print("wrote", out)
    append_readme("Multi-coordinate joints (make_joints.py)", f"""
OpenSim {osim.GetVersionAndDate()}; script tests/reference/make_joints.py, seed {SEED}.

- `joints_test_model.osim`: ScapulothoracicJoint, ConstantCurvatureJoint, EllipsoidJoint chain
  built with the OpenSim API (coordinate ranges set to [-1, 1]).
- `joints_ja1spine.npz` (data/c3d-sprinter/JA1_withspine_optimized.osim, every force disabled)
  and `joints_testmodel.npz`: {N_STATES} random states each: q in the ranges (clipped to +-1),
  u and udot uniform in [-2, 2] (OpenSim's generalized speeds, set with setSpeedValue); body
  origins/rotations, velocities (getVelocityInGround), accelerations from udot
  (calcBodyAccelerationFromUDot), InverseDynamicsSolver.solve(s, udot) (gravity only) and the
  muscles' MTU lengths (getLength).
  States 0 and 1 of the test model are on the ConstantCurvatureJoint's straight branch.
- `joints_other_model.osim` / `joints_othermodel.npz`: the same for a chain of every other
  joint type (Free, Ball, Gimbal, Universal, Planar, Pin, Slider, Weld).
- `id_ja1spine.sto`: InverseDynamicsTool on JA1_withspine_optimized.osim with
  JA1Gait35_ik_withspine.mot and JA1Gait35_external_forces.xml, 6 Hz low-pass, whole trial,
  Muscles excluded.
""")


if __name__ == "__main__":
    main()
