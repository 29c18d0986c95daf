"""Inputs shared by the benchmark modules: the gait2392 model and walking trial, loaded once
for our side and for OpenSim's, with the OpenSim components listed in our order."""
from __future__ import annotations

from dataclasses import dataclass
from functools import lru_cache

import numpy as np

from harness import DATA, opensim, require_file

GAIT2392 = DATA / "gait2392" / "subject01_simbody.osim"
WALK_IK = DATA / "gait2392" / "subject01_walk1_ik.mot"
WALK_GRF = DATA / "gait2392" / "subject01_walk1_grf.xml"


@lru_cache(maxsize=None)
def our_model():
    import biomech as bm
    return bm.load_model(require_file(GAIT2392))


@lru_cache(maxsize=None)
def walk_q() -> np.ndarray:
    """(n_frames, nq) walking-trial coordinates in SI (degrees -> radians for rotational
    coordinates), in our model's coordinate order."""
    from biomech.numerics.coordinates import coordinate_values
    from biomech.io.storage import read_storage
    return coordinate_values(our_model(), read_storage(require_file(WALK_IK)))


@dataclass
class OpenSimPose:
    """An initialized OpenSim model and its state, with coordinates, bodies and muscles in
    our model's order (matched by name)."""

    model: object
    state: object
    coords: list
    bodies: list
    muscles: list

    def set_pose(self, q_row) -> None:
        """Set every coordinate (no constraint projection; gait2392 has no constraints) and
        realize Position."""
        state = self.state
        for c, v in zip(self.coords, q_row.tolist()):
            c.setValue(state, v, False)
        self.model.realizePosition(state)


@lru_cache(maxsize=None)
def opensim_pose() -> OpenSimPose | None:
    osim = opensim()
    if osim is None:
        return None
    ours = our_model()
    model = osim.Model(str(require_file(GAIT2392)))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    by_name = {cs.get(i).getName(): cs.get(i) for i in range(cs.getSize())}
    coords = [by_name[n] for n in ours.coord_names]
    for c in coords:  # Coordinate.setValue silently ignores a locked coordinate
        if c.getLocked(state):
            c.setLocked(state, False)
    bs = model.getBodySet()
    bodies = {bs.get(i).getName(): bs.get(i) for i in range(bs.getSize())}
    ms = model.getMuscles()
    muscles = {ms.get(i).getName(): ms.get(i) for i in range(ms.getSize())}
    return OpenSimPose(model, state, coords, [bodies[n] for n in ours.body_names],
                       [muscles[n] for n in ours.muscles.names])
