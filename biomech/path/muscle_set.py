"""The model's muscles: parameters (one array per property) plus their compiled paths."""
from __future__ import annotations

from dataclasses import dataclass

from biomech.path.geometry import CompiledPaths


@dataclass(frozen=True, eq=False)
class MuscleSet:
    """``names`` (nm,), ``params`` (a :class:`biomech.muscle.parameters.MuscleParameters`),
    ``paths`` (the compiled path geometry) and ``specs`` (the per-muscle path description)."""

    names: tuple
    params: object
    paths: CompiledPaths
    specs: tuple

    @property
    def nm(self) -> int:
        return len(self.names)

    def index(self, name: str) -> int:
        from biomech.errors import DataError
        try:
            return self.names.index(name)
        except ValueError:
            raise DataError(f"no muscle {name!r} in the model (has: {', '.join(self.names)})") from None
