"""One exception tree for the whole engine.

Every error raised on purpose by biomech derives from :class:`BiomechError`, and its
message names the file, the element and what was expected, so a user can fix the input
without reading a traceback.
"""
from __future__ import annotations


class BiomechError(Exception):
    """Base class of every error biomech raises on purpose."""


class ModelError(BiomechError):
    """A model file (.osim, URDF, sidecar) is malformed or uses something unsupported."""


class DataError(BiomechError):
    """A data file (.mot, .sto, .trc, ExternalLoads .xml, .c3d) is malformed or does not fit the model."""


class SolverError(BiomechError):
    """A numerical solve failed; carries the frame index and time where known."""

    def __init__(self, message: str, frame: int | None = None, time: float | None = None):
        where = []
        if frame is not None:
            where.append(f"frame {frame}")
        if time is not None:
            where.append(f"t = {time:.6g} s")
        super().__init__(f"{message} ({', '.join(where)})" if where else message)
        self.frame = frame
        self.time = time
