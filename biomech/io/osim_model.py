"""An OpenSim 4.x ``.osim`` file -> a complete :class:`~biomech.spec.model.ModelSpec`:
skeleton (:mod:`biomech.io.osim`), muscles (:mod:`biomech.io.osim_muscles`) and the other
forces and actuators (:mod:`biomech.io.osim_forces`)."""
from __future__ import annotations

import dataclasses

from biomech.io.osim import OsimReader, skeleton_spec
from biomech.io.osim_forces import read_forces
from biomech.io.osim_muscles import read_muscles
from biomech.spec.model import ModelSpec


def read_osim_model(path, *, muscles: bool = True) -> ModelSpec:
    """Everything biomech uses of an .osim model, as a spec; ``muscles=False`` leaves the
    muscles out (skeleton, forces and actuators only)."""
    r = OsimReader(path)
    spec = skeleton_spec(r)
    spec = dataclasses.replace(spec, forces=read_forces(r))
    if muscles:
        paths, params = read_muscles(r, {c.name for c in spec.coordinates})
        spec = dataclasses.replace(spec, muscle_paths=paths, muscle_parameters=params)
    return spec
