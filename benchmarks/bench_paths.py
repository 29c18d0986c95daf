"""Muscle geometry (lengths and the full moment-arm matrix of the 92 gait2392 muscles) against
OpenSim's ``getLength`` and ``computeMomentArm``."""
from __future__ import annotations

import numpy as np

from common import opensim_pose, our_model, walk_q
from harness import Entry, max_abs

ORDER = 20  # position in the results table (run.py sorts modules by ORDER)

SINGLE_FRAME = 100          # walking-trial row for the single-frame rows
OPENSIM_POSES = 8           # OpenSim needs ~0.15 s per pose: time it on a few trial poses
OPENSIM_POSES_QUICK = 3


def _geometry_opensim(pose, q: np.ndarray):
    """Lengths (n, nm) and moment arms (n, nm, nq) from OpenSim, pose by pose."""
    state = pose.state
    n, nm, nq = q.shape[0], len(pose.muscles), len(pose.coords)
    lengths = np.empty((n, nm))
    arms = np.empty((n, nm, nq))
    for k in range(n):
        pose.set_pose(q[k])
        for m, mus in enumerate(pose.muscles):
            lengths[k, m] = mus.getLength(state)
            for c, coord in enumerate(pose.coords):
                arms[k, m, c] = mus.computeMomentArm(state, coord)
    return lengths, arms


def entries(quick: bool = False) -> list[Entry]:
    import biomech as bm
    model = our_model()
    q = walk_q()
    n = q.shape[0]
    pose = opensim_pose()
    n_osim = OPENSIM_POSES_QUICK if quick else OPENSIM_POSES
    rows = np.unique(np.linspace(0, n - 1, n_osim).round().astype(int))
    q_osim = q[rows]
    k1 = SINGLE_FRAME

    def check_on(sel):
        def check():
            g = bm.muscle_geometry(model, q)
            lo, ro = _geometry_opensim(pose, q[sel])
            return (f"largest difference on {len(sel)} trial pose(s) (rows {', '.join(map(str, sel))}): length "
                    f"{max_abs(g.lengths[sel], lo):.1e} m, moment arm {max_abs(g.moment_arms[sel], ro):.1e} m")
        return check

    size = f"{model.nm} muscles × {model.nq} coordinates"
    notes = (f"Ours: `biomech.muscle_geometry(model, q)` → lengths (…, {model.nm}) and moment arms "
             f"(…, {model.nm}, {model.nq}) (analytic −dl/dq). OpenSim, per pose: set the {model.nq} coordinates, "
             f"`realizePosition`, `muscle.getLength(state)` for each muscle and `muscle.computeMomentArm(state, coord)` "
             f"for each muscle and coordinate ({model.nm * model.nq} calls).")
    batched = Entry(
        name=f"muscle geometry: {size}, walking trial {n} frames batched", unit="frame",
        ours=lambda: bm.muscle_geometry(model, q), ours_units=n,
        opensim=(lambda: _geometry_opensim(pose, q_osim)) if pose else None, opensim_units=len(rows),
        check=check_on(rows) if pose else None,
        target_s=100e-6, target_ratio=300.0,
        notes=notes + f" Ours is one call on all {n} trial frames; OpenSim is timed on {len(rows)} of them "
                      f"(rows {', '.join(map(str, rows))}), per pose.")
    single = Entry(
        name=f"muscle geometry: {size}, single frame", unit="frame",
        ours=lambda: bm.muscle_geometry(model, q[k1]),
        opensim=(lambda: _geometry_opensim(pose, q[k1:k1 + 1])) if pose else None,
        check=check_on(np.array([k1])) if pose else None,
        opensim_repeats=3 if quick else 5,
        notes=f"As above for one pose (trial row {k1}), q of shape ({model.nq},). No target of its own (the "
              "targets are stated for the batched call).")
    return [batched, single]
