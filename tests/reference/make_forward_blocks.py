"""Reference passive forward simulation through multi-coordinate joints from OpenSim 4.6's
Manager.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimvenv/bin/python tests/reference/make_forward_blocks.py

Model tests/reference/data/joints_test_model.osim (make_joints.py: ground -Scapulothoracic->
b1 -ConstantCurvature-> b2 -Ellipsoid-> b3, gravity (0.3, -9.81, 0.2)), no forces. The
ConstantCurvatureJoint's coordinates are locked at Q_CC (OpenSim's speeds of that joint are
not the derivative of its pose, see biomech.model.joint_blocks, so only a locked one moves as
the pose says); the ScapulothoracicJoint's four and the EllipsoidJoint's three coordinates are
free, from Q0 with speeds U0 (OpenSim's u: angular velocities for the ellipsoid parts).
Manager with the RungeKuttaMerson integrator, accuracy 1e-12, 0 to 0.4 s, states every 0.02 s.

Output tests/reference/data/forward_blocks.npz: ``time`` (21,), ``q`` (21, nq) and ``qdot``
(21, nq) rad, rad/s in the CoordinateSet order of ``coord_names`` (qdot: Simbody's
``getQDot``, the time derivatives of the coordinates), ``u`` (21, nq) OpenSim's coordinate
speeds, ``locked`` (names).
"""
from __future__ import annotations

import numpy as np
import opensim as osim

from make_kinematics import OUT, append_readme, opensim_version

MODEL = OUT / "joints_test_model.osim"
Q_CC = {"cc_coord_0": 0.3, "cc_coord_1": -0.2, "cc_coord_2": 0.25}
T1, DT, ACCURACY = 0.4, 0.02, 1e-12
SEED = 20261223


def q_indices(s, coords) -> list[int]:
    """System q index of each coordinate."""
    q0 = osim.Vector(s.getQ())
    out = []
    for c in coords:
        s.updQ().setToZero()
        c.setValue(s, 0.5, False)
        q = np.array([s.getQ().get(i) for i in range(s.getNQ())])
        out.append(int(np.argmax(np.abs(q))))
    s.setQ(q0)
    return out


def main() -> None:
    m = osim.Model(str(MODEL))
    cs = m.getCoordinateSet()
    names = [cs.get(i).getName() for i in range(cs.getSize())]
    assert set(Q_CC) <= set(names), names
    qi = q_indices(m.initSystem(), [cs.get(i) for i in range(cs.getSize())])  # before the locks (setValue ignores a locked one)
    for n, v in Q_CC.items():
        cs.get(n).setDefaultValue(v)
        cs.get(n).setDefaultLocked(True)
    s = m.initSystem()
    coords = [cs.get(i) for i in range(cs.getSize())]
    rng = np.random.default_rng(SEED)
    q0 = {n: (Q_CC[n] if n in Q_CC else float(rng.uniform(-0.6, 0.6))) for n in names}
    u0 = {n: (0.0 if n in Q_CC else float(rng.uniform(-2.0, 2.0))) for n in names}
    for c in coords:
        c.setValue(s, q0[c.getName()], False)
    m.assemble(s)
    for c in coords:
        c.setSpeedValue(s, u0[c.getName()])
    m.realizeVelocity(s)
    manager = osim.Manager(m)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(ACCURACY)
    s.setTime(0.0)
    manager.initialize(s)
    times, q, qdot, u = [], [], [], []
    for t in np.arange(0.0, T1 + DT / 2, DT):
        st = manager.integrate(float(t)) if t > 0 else s
        m.realizeVelocity(st)
        times.append(st.getTime())
        q.append([c.getValue(st) for c in coords])
        qd = st.getQDot()
        qdot.append([qd.get(i) for i in qi])
        u.append([c.getSpeedValue(st) for c in coords])
    out = OUT / "forward_blocks.npz"
    np.savez_compressed(out, time=np.array(times), q=np.array(q), qdot=np.array(qdot), u=np.array(u),
                        coord_names=np.array(names),
                        locked=np.array(list(Q_CC)))
    print(f"wrote {out}: {len(times)} states, q range {np.ptp(np.array(q), axis=0).round(3)}")
    append_readme("Forward dynamics through multi-coordinate joints (make_forward_blocks.py)", f"""
`tests/reference/make_forward_blocks.py` ({opensim_version()}, `/work/osimvenv/bin/python
tests/reference/make_forward_blocks.py`), seed {SEED}. `Manager` (RungeKuttaMerson, accuracy
{ACCURACY:g}) on `joints_test_model.osim` (Scapulothoracic -> ConstantCurvature -> Ellipsoid chain,
no forces), the ConstantCurvatureJoint locked at {Q_CC}, the other seven coordinates free from
random q in [-0.6, 0.6] and u in [-2, 2] (OpenSim's speeds), 0-{T1} s. Output
`forward_blocks.npz`: time, q, qdot (Simbody's getQDot, the coordinates' time derivatives), u
(OpenSim's coordinate speeds), coord_names, locked.
""")


if __name__ == "__main__":
    main()
