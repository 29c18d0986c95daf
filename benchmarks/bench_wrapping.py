"""Muscle geometry with wrap surfaces: lengths and the full moment-arm matrix of the 80 muscles of
the OpenCap LaiArnold model (42 of them over WrapCylinders, 4 over two) on the drop-jump trial,
against OpenSim's ``getLength`` and ``computeMomentArm``."""
from __future__ import annotations

from functools import lru_cache

import numpy as np

from harness import DATA, Entry, opensim, require_file

ORDER = 21  # after bench_paths

LAIARNOLD = DATA / "opencap-dropjump" / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim"
DJ1_IK = DATA / "opencap-dropjump" / "DJ1_ik.mot"
OPENSIM_POSES = 4
OPENSIM_POSES_QUICK = 2


@lru_cache(maxsize=None)
def _model():
    import biomech as bm
    return bm.load_model(require_file(LAIARNOLD))


@lru_cache(maxsize=None)
def _trial_q() -> np.ndarray:
    from biomech.numerics.coordinates import coordinate_values
    from biomech.io.storage import read_storage
    model = _model()
    return model.apply_couplers(coordinate_values(model, read_storage(require_file(DJ1_IK))))


@lru_cache(maxsize=None)
def _opensim_side():
    osim = opensim()
    if osim is None:
        return None
    ours = _model()
    model = osim.Model(str(LAIARNOLD))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    by_name = {cs.get(i).getName(): cs.get(i) for i in range(cs.getSize())}
    coords = [by_name[n] for n in ours.coord_names]
    for c in coords:
        if c.getLocked(state):
            c.setLocked(state, False)
    ms = model.getMuscles()
    muscles = {ms.get(i).getName(): ms.get(i) for i in range(ms.getSize())}
    return model, state, coords, [muscles[n] for n in ours.muscles.names]


def _geometry_opensim(q: np.ndarray):
    model, state, coords, muscles = _opensim_side()
    n, nm, nq = q.shape[0], len(muscles), len(coords)
    lengths = np.empty((n, nm))
    arms = np.empty((n, nm, nq))
    for k in range(n):
        for c, v in zip(coords, q[k].tolist()):  # q satisfies the knee couplers already
            c.setValue(state, v, False)
        model.realizePosition(state)
        for m, mus in enumerate(muscles):
            lengths[k, m] = mus.getLength(state)
            for c, coord in enumerate(coords):
                arms[k, m, c] = mus.computeMomentArm(state, coord)
    return lengths, arms


def entries(quick: bool = False) -> list[Entry]:
    import biomech as bm
    model = _model()
    q = _trial_q()
    n = q.shape[0]
    side = _opensim_side()
    n_osim = OPENSIM_POSES_QUICK if quick else OPENSIM_POSES
    rows = np.unique(np.linspace(0, n - 1, n_osim).round().astype(int))
    single = np.array([len(s.wraps) <= 1 for s in model.muscles.specs])

    def check():
        g = bm.muscle_geometry(model, q[rows])
        lo, _ = _geometry_opensim(q[rows])
        d = np.abs(g.lengths - lo)
        return (f"largest length difference on {len(rows)} trial poses (rows {', '.join(map(str, rows))}): "
                f"{d[:, single].max():.1e} m for the {single.sum()} muscles with at most one wrap object, "
                f"{d[:, ~single].max():.1e} m for the {(~single).sum()} with two (OpenSim stops its wrap "
                f"sweeps early; see tests/test_wrapping_opensim.py). Moment arms are -dl/dq, which OpenSim's "
                f"computeMomentArm over wraps is not.")

    size = f"{model.nm} muscles × {model.nq} coordinates"
    return [Entry(
        name=f"muscle geometry with wrapping: LaiArnold {size}, drop jump {n} frames batched", unit="frame",
        ours=lambda: bm.muscle_geometry(model, q), ours_units=n,
        opensim=(lambda: _geometry_opensim(q[rows])) if side else None, opensim_units=len(rows),
        check=check if side else None,
        target_s=300e-6, target_ratio=100.0,
        notes=(f"Ours: `biomech.muscle_geometry(model, q)` on all {n} rows of DJ1_ik.mot at once → lengths "
               f"(…, {model.nm}) and moment arms (…, {model.nm}, {model.nq}); 42 muscles wrap over "
               f"WrapCylinders (4 over two). OpenSim, per pose ({len(rows)} rows): set the {model.nq} "
               f"coordinates, `realizePosition`, `getLength` and `computeMomentArm` for every muscle and "
               f"coordinate ({model.nm * model.nq} calls)."))]
