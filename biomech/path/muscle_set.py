"""The model's muscles: parameters (one array per property) plus their compiled paths."""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

from biomech.errors import DataError, ModelError
from biomech.path.geometry import CompiledPaths, MuscleGeometry


@dataclass(frozen=True, eq=False)
class MuscleSet:
    """``names`` (nm,), ``params`` (a :class:`biomech.spec.muscle_parameters.MuscleParameters`),
    ``paths`` (the compiled path geometry) and ``specs`` (the per-muscle path description)."""

    names: tuple
    params: object
    paths: CompiledPaths
    specs: tuple

    @property
    def nm(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        try:
            return self.names.index(name)
        except ValueError:
            raise DataError(f"no muscle {name!r} in the model (has: {', '.join(self.names)})") from None


def muscle_geometry(model, q, v=None, data=None) -> MuscleGeometry:
    """MTU lengths (…, nm) m, lengthening speeds (…, nm) m/s (with ``v``) and moment arms
    (…, nm, nq) m of every muscle, for q (nq,) or (n_frames, nq) and optional v of the same
    shape, with the muscle and coordinate names on its axes. Moment arms are ``-dl/dq``
    (OpenSim's sign), computed analytically."""
    if model.muscles is None:
        raise ModelError(f"model {model.name!r} has no muscles")
    geo = model.muscles.paths.evaluate(model, q, v, data)
    return dataclasses.replace(geo, muscle_names=tuple(model.muscles.names), coord_names=tuple(model.coord_names))
