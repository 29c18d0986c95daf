"""Reference body origins and MTU lengths of every model under ``Models/`` of the
opensim-models repository (copied, gzipped, into data/opensim-models-zoo/), at random poses.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimvenv/bin/python tests/reference/make_opensim_models.py

Writes ``tests/reference/data/opensim_models_zoo.npz``: for model ``<dir>/<file>`` the keys
``<dir>/<file>:coords``, ``:q`` (N_POSES, nq; drawn uniform within each coordinate's range, clipped
to +-pi and +-1 m, set with setValue(enforceConstraints=False), stored as getValue returns them:
a locked coordinate keeps its default), ``:bodies``,
``:p`` (N_POSES, nbodies, 3) body origins in ground, ``:muscles``, ``:length`` (N_POSES, nm)
Muscle.getLength, ``:multiwrap`` (indices of muscles over two or more wrap objects) and
``:multiwrap_chords`` (N_POSES, n_multi) the polyline length through OpenSim's current path
points (a lower bound of its path's length), and for models with body constraints ``:q_assembled`` (the default state
OpenSim assembles in initSystem).
"""
from __future__ import annotations

import gzip
import sys
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

sys.path.insert(0, str(Path(__file__).resolve().parent))
from make_kinematics import DATA, OUT, append_readme

ZOO = DATA / "opensim-models-zoo"
SEED = 20261224
N_POSES = 10


def chord_length(muscle, state) -> float:
    """Length of the polyline through the points of OpenSim's current path (path points and
    wrap tangent points): a lower bound of that path's length (each arc is at least its chord)."""
    cp = muscle.getGeometryPath().getCurrentPath(state)
    pts = []
    for i in range(cp.getSize()):
        loc = cp.get(i).getLocationInGround(state)
        pts.append([loc.get(0), loc.get(1), loc.get(2)])
    pts = np.array(pts)
    return float(np.linalg.norm(np.diff(pts, axis=0), axis=1).sum())


def main() -> None:
    rng = np.random.default_rng(SEED)
    out = {}
    files = sorted(ZOO.rglob("*.osim.gz"))
    with tempfile.TemporaryDirectory() as tmp:
        for f in files:
            key = str(f.relative_to(ZOO))[:-3]
            path = Path(tmp) / f.name[:-3]
            path.write_bytes(gzip.decompress(f.read_bytes()))
            m = osim.Model(str(path))
            s = m.initSystem()
            cs = m.getCoordinateSet()
            coords = [cs.get(i) for i in range(cs.getSize())]
            if m.getConstraintSet().getSize():
                out[f"{key}:q_assembled"] = np.array([c.getValue(s) for c in coords])
            lim = np.array([[c.getRangeMin(), c.getRangeMax()] for c in coords]).reshape(-1, 2)
            trans = np.array([str(c.getMotionType()) in ("2", "Translational") or
                              c.getMotionType() == osim.Coordinate.Translational for c in coords], dtype=bool)
            lim[trans] = np.clip(lim[trans], -1.0, 1.0)
            lim = np.clip(lim, -np.pi, np.pi)
            bs = m.getBodySet()
            bodies = [bs.get(i) for i in range(bs.getSize())]
            ms = m.getMuscles()
            muscles = [ms.get(i) for i in range(ms.getSize())]
            multi = [i for i, mu in enumerate(muscles) if mu.getGeometryPath().getWrapSet().getSize() >= 2]
            Q, P, L, B = [], [], [], []
            for _ in range(N_POSES):
                q = rng.uniform(lim[:, 0], lim[:, 1]) if coords else np.zeros(0)
                for c, v in zip(coords, q):
                    c.setValue(s, float(v), False)
                m.realizePosition(s)
                Q.append([c.getValue(s) for c in coords])  # a locked coordinate keeps its value
                P.append([[b.getPositionInGround(s)[i] for i in range(3)] for b in bodies])
                L.append([mu.getLength(s) for mu in muscles])
                B.append([chord_length(muscles[i], s) for i in multi])
            out[f"{key}:coords"] = np.array([c.getName() for c in coords])
            out[f"{key}:q"] = np.array(Q).reshape(N_POSES, len(coords))
            out[f"{key}:bodies"] = np.array([b.getName() for b in bodies])
            out[f"{key}:p"] = np.array(P).reshape(N_POSES, len(bodies), 3)
            out[f"{key}:muscles"] = np.array([mu.getName() for mu in muscles])
            out[f"{key}:length"] = np.array(L).reshape(N_POSES, len(muscles))
            out[f"{key}:multiwrap"] = np.array(multi, dtype=int)
            out[f"{key}:multiwrap_chords"] = np.array(B).reshape(N_POSES, len(multi))
            print(key, len(coords), len(bodies), len(muscles))
    np.savez_compressed(OUT / "opensim_models_zoo.npz", **out)
    append_readme("opensim-models zoo (make_opensim_models.py)", f"""
OpenSim {osim.GetVersionAndDate()}; script tests/reference/make_opensim_models.py, seed {SEED}.
`opensim_models_zoo.npz`: the {len(files)} models of data/opensim-models-zoo/ (opensim-models
`Models/`), {N_POSES} random poses each (uniform in each coordinate's range, translations
clipped to +-1 m, setValue without enforcing constraints): body origins in ground
(getPositionInGround) and Muscle.getLength; the assembled default coordinates of models with
constraints; for muscles over two or more wrap objects, the polyline length through the points
of OpenSim's own current path (getCurrentPath: path and wrap tangent points), a lower bound of
the length of that path.
""")


if __name__ == "__main__":
    main()
