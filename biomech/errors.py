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


class Interrupted(KeyboardInterrupt):
    """The run was stopped by SIGINT (Ctrl-C) or SIGTERM; ``signal`` is the signal number.
    Long runs (``biomech batch``) stop their workers before raising it."""

    def __init__(self, signal: int, message: str = ""):
        super().__init__(message or f"interrupted by signal {signal}")
        self.signal = signal


#: Exit codes of every ``biomech`` command (README "Exit codes"):
EXIT_OK = 0          #: every frame and every trial fine
EXIT_ERROR = 2       #: an error: bad input or option, a failed trial, a write that failed (argparse's code too)
EXIT_FLAGGED = 3     #: completed, but frames or trials are flagged (infeasible SO frames, IK not converged, ...)
#: interrupted: 128 + the signal (130 for SIGINT, 143 for SIGTERM), as shells report it
EXIT_INTERRUPTED_BASE = 128


def exit_status(flagged: bool, strict: bool = False) -> int:
    """A command's exit code once it completed: :data:`EXIT_FLAGGED` when frames or trials are
    flagged (:data:`EXIT_ERROR` with ``--strict``), else :data:`EXIT_OK`."""
    if flagged:
        return EXIT_ERROR if strict else EXIT_FLAGGED
    return EXIT_OK
