"""Reference assembly, constrained accelerations and inverse dynamics of OpenSim 4.6's body
constraints (PointOnLineConstraint, PointConstraint, WeldConstraint, ConstantDistanceConstraint).

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimvenv/bin/python tests/reference/make_constraints.py

Models: ``BouncingBlock/bouncing_block.osim`` of opensim-models (two PointOnLineConstraints,
data/opensim-models-zoo/) and ``constraints_test_model.osim`` built here: ground -Ball-> l1
-Pin-> l2, ground -Ball-> l3, ground -Free-> f; PointConstraint l2 tip = l3 tip,
ConstantDistanceConstraint l1 - ground, WeldConstraint f - l3 (3 degrees of freedom left).

Writes ``tests/reference/data/constraints_<case>.npz``: per random state, the coordinates
drawn (``q0``; uniform in [-0.6, 0.6], setValue without enforcing constraints), the
coordinates after ``Model.assemble`` (``q``), speeds drawn then projected onto the velocity
constraints (``u``; least change with ``G u = 0``, matter.calcG), every force disabled but gravity: the constrained
accelerations of ``realizeAcceleration`` (``udot``, OpenSim's u-space) and
``InverseDynamicsSolver.solve(s, udot)`` (``tau``: OpenSim ignores constraints there); and a
forward simulation (``osim.Manager``, accuracy 1e-10) from the first state: coordinates at
``SIM_TIMES`` (``sim_t``, ``sim_q``).
"""
from __future__ import annotations

import gzip
import shutil
import sys
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_joints import u_indices
from make_kinematics import DATA, OUT, append_readme

SEED = 20261225
N_STATES = 12
SIM_TIMES = (0.1, 0.2, 0.3, 0.4, 0.5)


def build_test_model(path: Path) -> None:
    m = osim.Model()
    m.setName("constraints_test_model")
    m.setGravity(osim.Vec3(0, -9.81, 0))
    g = m.getGround()
    def mk(n, mass):
        return osim.Body(n, mass, osim.Vec3(0, -0.2, 0.01), osim.Inertia(0.02, 0.005, 0.02, 0.001, 0, 0))

    l1, l2, l3, f = mk("l1", 1.0), mk("l2", 0.8), mk("l3", 1.2), mk("f", 0.5)
    for b in (l1, l2, l3, f):
        m.addBody(b)
    V = osim.Vec3
    m.addJoint(osim.BallJoint("b1", g, V(0, 1, 0), V(0, 0, 0), l1, V(0, 0, 0), V(0, 0, 0)))
    m.addJoint(osim.PinJoint("p2", l1, V(0, -0.4, 0), V(0.2, 0, 0), l2, V(0, 0, 0), V(0, 0, 0)))
    m.addJoint(osim.BallJoint("b3", g, V(0.5, 1, 0.1), V(0, 0, 0), l3, V(0, 0, 0), V(0, 0, 0)))
    m.addJoint(osim.FreeJoint("free", g, V(0, 0, 0), V(0, 0, 0), f, V(0, 0, 0), V(0, 0, 0)))
    pc = osim.PointConstraint(l2, V(0, -0.4, 0), l3, V(0, -0.45, 0))
    pc.setName("tips")
    cd = osim.ConstantDistanceConstraint(l1, V(0.05, -0.3, 0.02), g, V(-0.2, 0.8, 0.1), 0.35)
    cd.setName("rod")
    wc = osim.WeldConstraint("weld", f, V(0.01, 0.02, 0.03), V(0.1, 0.2, 0.3), l3, V(0.0, -0.2, 0.05), V(-0.2, 0.1, 0.0))
    for c in (pc, cd, wc):
        m.addConstraint(c)
    m.finalizeConnections()
    m.printToXML(str(path))


def states(path: Path, rng) -> dict:
    m = osim.Model(str(path))
    for i in range(m.getForceSet().getSize()):
        m.getForceSet().get(i).set_appliesForce(False)
    s = m.initSystem()
    cs = m.getCoordinateSet()
    coords = [cs.get(i) for i in range(cs.getSize())]
    ui = u_indices(m, s, coords)
    solver = osim.InverseDynamicsSolver(m)
    q_ref = np.array([c.getValue(s) for c in coords])
    out = {k: [] for k in ("q0", "q", "u", "udot", "tau")}
    for _ in range(N_STATES):
        q0 = q_ref + rng.uniform(-0.6, 0.6, len(coords))
        for c, v in zip(coords, q0):
            c.setValue(s, float(v), False)
        m.assemble(s)
        u = rng.uniform(-1, 1, len(coords))
        for c, v in zip(coords, u):
            c.setSpeedValue(s, float(v))
        m.realizeVelocity(s)
        G = osim.Matrix()
        m.getMatterSubsystem().calcG(s, G)
        Gn = np.array([[G.get(i, j) for j in range(G.ncol())] for i in range(G.nrow())])
        U = np.array([s.getU().get(i) for i in range(s.getNU())])
        U = U - np.linalg.pinv(Gn) @ (Gn @ U)  # the nearest speeds with G u = 0
        s.setU(osim.Vector(U.tolist()))
        m.realizeAcceleration(s)
        udot = s.getUDot()
        tau = solver.solve(s, udot)
        out["q0"].append(q0)
        out["q"].append([c.getValue(s) for c in coords])
        out["u"].append([c.getSpeedValue(s) for c in coords])
        out["udot"].append([udot.get(i) for i in ui])
        out["tau"].append([tau.get(i) for i in ui])
    res = {k: np.array(v) for k, v in out.items()}
    res["coord_names"] = np.array([c.getName() for c in coords])
    # forward simulation from the first state (gravity only), Manager with accuracy 1e-10
    for c, qv, uv in zip(coords, res["q"][0], res["u"][0]):
        c.setValue(s, float(qv), False)
        c.setSpeedValue(s, float(uv))
    s.setTime(0.0)
    manager = osim.Manager(m)
    manager.setIntegratorAccuracy(1e-10)
    manager.initialize(s)
    sim_t, sim_q = [], []
    for t in SIM_TIMES:
        s = manager.integrate(t)
        sim_t.append(s.getTime())
        sim_q.append([c.getValue(s) for c in coords])
    res["sim_t"], res["sim_q"] = np.array(sim_t), np.array(sim_q)
    return res


def write_mot(path: Path, t, names, q) -> None:
    lines = ["Coordinates", "version=1", f"nRows={len(t)}", f"nColumns={len(names) + 1}", "inDegrees=no",
             "endheader", "\t".join(["time"] + list(names))]
    lines += ["\t".join(f"{v:.17g}" for v in [tk] + list(qk)) for tk, qk in zip(t, q)]
    path.write_text("\n".join(lines) + "\n")


def arm26_rod(tmp: Path):
    """arm26 (opensim-models) with a ConstantDistanceConstraint from a hand point to a ground
    point, 0.35 m away at shoulder 0.6, elbow 1.2 rad; a motion that keeps it (shoulder
    0.7 + 0.1 sin(2 pi t), elbow by assembly with the shoulder locked); and OpenSim's
    StaticOptimization of that motion."""
    src = tmp / "arm26.osim"
    src.write_bytes(gzip.decompress((DATA / "opensim-models-zoo/Arm26/arm26.osim.gz").read_bytes()))
    m = osim.Model(str(src))
    s = m.initSystem()
    cs = m.getCoordinateSet()
    sh, el = cs.get("r_shoulder_elev"), cs.get("r_elbow_flex")
    sh.setValue(s, 0.6, False)
    el.setValue(s, 1.2, False)
    m.realizePosition(s)
    hand = m.getBodySet().get("r_ulna_radius_hand")
    x = hand.findStationLocationInGround(s, osim.Vec3(0.0, -0.25, 0.05))
    d = np.array([1.0, 0.2, 0.4]) / np.linalg.norm([1.0, 0.2, 0.4])
    ground = [x.get(i) + 0.35 * d[i] for i in range(3)]
    rod = osim.ConstantDistanceConstraint(hand, osim.Vec3(0.0, -0.25, 0.05), m.getGround(), osim.Vec3(*ground), 0.35)
    rod.setName("hand_rod")
    m.addConstraint(rod)
    m.finalizeConnections()
    model_path = OUT / "constraints_arm26_rod.osim"
    m.printToXML(str(model_path))
    m = osim.Model(str(model_path))
    s = m.initSystem()
    cs = m.getCoordinateSet()
    names = [cs.get(i).getName() for i in range(cs.getSize())]
    t = np.linspace(0.0, 1.0, 201)
    q = np.zeros((t.size, len(names)))
    sh, el = cs.get("r_shoulder_elev"), cs.get("r_elbow_flex")
    guess = 1.4
    for k, tk in enumerate(t):
        sh.setLocked(s, False)
        sh.setValue(s, 0.7 + 0.1 * np.sin(2 * np.pi * tk), False)
        el.setValue(s, guess, False)
        sh.setLocked(s, True)
        m.assemble(s)
        guess = el.getValue(s)
        q[k] = [cs.get(i).getValue(s) for i in range(cs.getSize())]
    motion = OUT / "constraints_arm26_rod_motion.mot"
    write_mot(motion, t, names, q)
    tool = osim.AnalyzeTool()
    tool.setName("arm26_rod")
    tool.setModelFilename(str(model_path))
    tool.setCoordinatesFileName(str(motion))
    tool.setLowpassCutoffFrequency(-1)
    tool.setInitialTime(0.2)
    tool.setFinalTime(0.8)
    tool.setSolveForEquilibrium(False)
    tool.setResultsDir(str(tmp))
    so = osim.StaticOptimization()
    so.setName("StaticOptimization")
    so.setStartTime(0.2)
    so.setEndTime(0.8)
    so.setStepInterval(1)
    so.setUseModelForceSet(True)
    so.setActivationExponent(2.0)
    so.setUseMusclePhysiology(True)
    so.setConvergenceCriterion(1e-8)
    so.setMaxIterations(200)
    tool.getAnalysisSet().cloneAndAppend(so)
    setup = tmp / "setup.xml"
    tool.printToXML(str(setup))
    assert osim.AnalyzeTool(str(setup)).run()
    shutil.copy(tmp / "arm26_rod_StaticOptimization_activation.sto", OUT / "so_arm26_rod_activation.sto")
    print("arm26 rod: motion", q.shape, "SO written")


def main() -> None:
    rng = np.random.default_rng(SEED)
    model_path = OUT / "constraints_test_model.osim"
    build_test_model(model_path)
    with tempfile.TemporaryDirectory() as tmp:
        bb = Path(tmp) / "bouncing_block.osim"
        bb.write_bytes(gzip.decompress((DATA / "opensim-models-zoo/BouncingBlock/bouncing_block.osim.gz").read_bytes()))
        for case, path in (("bouncingblock", bb), ("testmodel", model_path)):
            res = states(path, rng)
            np.savez_compressed(OUT / f"constraints_{case}.npz", **res)
            print(case, res["q"].shape, np.abs(res["q"] - res["q0"]).max())
        arm26_rod(Path(tmp))
    append_readme("Body constraints (make_constraints.py)", f"""
OpenSim {osim.GetVersionAndDate()}; script tests/reference/make_constraints.py, seed {SEED}.
`constraints_bouncingblock.npz` (opensim-models BouncingBlock, two PointOnLineConstraints) and
`constraints_testmodel.npz` (`constraints_test_model.osim`: Point, ConstantDistance and Weld
constraints on Ball/Pin/Free joints): {N_STATES} states each: drawn coordinates, Model.assemble
result, speeds projected onto G u = 0 (matter.calcG, least change), constrained udot of realizeAcceleration
(gravity only), InverseDynamicsSolver.solve(s, udot); `sim_t`, `sim_q`: Manager (accuracy 1e-10)
from the first state, coordinates at 0.1-0.5 s (gravity only).
`constraints_arm26_rod.osim`: arm26 with a ConstantDistanceConstraint (hand point - ground
point, 0.35 m); `constraints_arm26_rod_motion.mot`: shoulder 0.7 + 0.1 sin(2 pi t), elbow from
Model.assemble (201 rows, 0-1 s); `so_arm26_rod_activation.sto`: AnalyzeTool StaticOptimization
of it, 0.2-0.8 s, no low-pass, model force set, activation exponent 2, muscle physiology,
convergence 1e-8.
""")


if __name__ == "__main__":
    main()
