"""Model load and forward kinematics (gait2392) against OpenSim."""
from __future__ import annotations

import numpy as np

from common import GAIT2392, opensim_pose, our_model, walk_q
from harness import Entry, max_abs, opensim

SINGLE_FRAME = 100  # a walking-trial row for the single-frame rows

ORDER = 10  # position in the results table (run.py sorts modules by ORDER)


def _load_entry() -> Entry:
    import biomech as bm
    osim = opensim()
    path = str(GAIT2392)

    def ours():
        return bm.load_model(path)

    theirs = check = None
    if osim is not None:
        def theirs():
            model = osim.Model(path)
            model.initSystem()
            return model

        def check():
            m, o = ours(), theirs()
            counts = (o.getBodySet().getSize(), o.getCoordinateSet().getSize(), o.getMuscles().getSize())
            state = o.initSystem()
            return (f"bodies/coordinates/muscles {len(m.body_names)}/{m.nq}/{m.nm} (ours) vs "
                    f"{counts[0]}/{counts[1]}/{counts[2]} (OpenSim); total mass {m.total_mass:.6f} vs "
                    f"{o.getTotalMass(state):.6f} kg")

    return Entry(
        name="model load: gait2392, 92 muscles", ours=ours, opensim=theirs, check=check, unit="call",
        notes="Ours: `biomech.load_model(path)` (XML parse, Pinocchio model, coordinate map, muscle paths and "
              "parameters). OpenSim: `opensim.Model(path)` + `initSystem()` (XML parse, Simbody system, default "
              "state).")


def _poses_opensim(pose, q: np.ndarray):
    n, nb = q.shape[0], len(pose.bodies)
    pos = np.empty((n, nb, 3))
    xyz = np.empty((n, nb, 3))
    state = pose.state
    for k in range(n):
        pose.set_pose(q[k])
        for b, body in enumerate(pose.bodies):
            X = body.getTransformInGround(state)
            pos[k, b] = X.p().to_numpy()
            xyz[k, b] = X.R().convertRotationToBodyFixedXYZ().to_numpy()
    return pos, xyz


def _fk_entries() -> list[Entry]:
    import biomech as bm
    from biomech.model.kinematics import body_fixed_xyz
    model = our_model()
    q = walk_q()
    n = q.shape[0]
    pose = opensim_pose()
    q1 = q[SINGLE_FRAME:SINGLE_FRAME + 1]

    def check_on(rows):
        def check():
            p, R = bm.body_poses(model, rows)
            po, xo = _poses_opensim(pose, rows)
            return (f"largest difference over {rows.shape[0]} frame(s) × {len(model.body_names)} bodies: position "
                    f"{max_abs(p, po):.1e} m, body-fixed XYZ angles {max_abs(body_fixed_xyz(R), xo):.1e} rad")
        return check

    notes = ("Ours: `biomech.body_poses(model, q)` → positions (…, 12, 3) and rotation matrices (…, 12, 3, 3) of "
             "every body in ground. OpenSim, per frame: `Coordinate.setValue(state, v, False)` for the 23 "
             "coordinates, `realizePosition`, then for each of the 12 bodies `getTransformInGround(state)` read into "
             "numpy (`p().to_numpy()`, and the rotation as `R().convertRotationToBodyFixedXYZ().to_numpy()`, the "
             "cheapest complete read-out the bindings offer).")
    batched = Entry(
        name=f"forward kinematics: walking trial, {n} frames batched", unit="frame",
        ours=lambda: bm.body_poses(model, q), ours_units=n,
        opensim=(lambda: _poses_opensim(pose, q)) if pose else None, opensim_units=n,
        check=check_on(q) if pose else None,
        notes=notes + f" Ours is one call on q ({n}, 23); OpenSim loops over the same {n} frames.")
    single = Entry(
        name="forward kinematics: single frame", unit="frame",
        ours=lambda: bm.body_poses(model, q1[0]),
        opensim=(lambda: _poses_opensim(pose, q1)) if pose else None,
        check=check_on(q1) if pose else None,
        notes=f"As above for one pose (trial row {SINGLE_FRAME}), q of shape (23,).")
    return [batched, single]


def entries(quick: bool = False) -> list[Entry]:
    return [_load_entry(), *_fk_entries()]
