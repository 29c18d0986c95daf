"""Static optimization: one front door over a registry of formulations (as qpsolvers registers
its backends).

``static_optimization(model, coordinates, external_loads, ..., tendon=)`` runs the formulation
registered under ``tendon``:

- ``'rigid'``: :func:`biomech.inverse.so_rigid.rigid_static_optimization` (OpenSim's
  StaticOptimization; one QP per frame),
- ``'fully-activated'``: :func:`biomech.inverse.so_fully_activated.fully_activated_static_optimization`,
- ``'compliant'``: :func:`biomech.inverse.so_compliant.compliant_static_optimization`.

Each returns a :class:`~biomech.inverse.so_result.StaticOptimizationResult` whose ``details`` is
the formulation's own dataclass. :func:`register_formulation` adds one (a name and a function
with the same first three arguments). The solvers take objects (a Table, an ExternalLoads, an
ActuatorSet); ``bm.static_optimization`` (:mod:`biomech.tools.static_optimization`) also takes
file paths. The shared pieces (frames, QPs) are in :mod:`biomech.inverse.so_frames`.
"""
from __future__ import annotations

from typing import Callable

from biomech.errors import DataError
from biomech.inverse.so_compliant import compliant_static_optimization as _compliant
from biomech.inverse.so_frames import SLACK_WEIGHT, build_frame_qp, free_coordinates, prepare_frames, solve_frame_qp
from biomech.inverse.so_fully_activated import fully_activated_static_optimization
from biomech.inverse.so_result import (CompliantDetails, FullyActivatedDetails, RigidDetails,
                                       StaticOptimizationResult)
from biomech.inverse.so_rigid import rigid_static_optimization
from biomech.options import TENDON_CHOICES

#: tendon name -> the function that solves that formulation
FORMULATIONS: dict[str, Callable] = {}


def register_formulation(tendon: str, solve: Callable) -> None:
    """Make ``static_optimization(..., tendon=tendon)`` call ``solve(model, coordinates,
    external_loads, **options)``."""
    FORMULATIONS[tendon] = solve


register_formulation("rigid", rigid_static_optimization)
register_formulation("fully-activated", fully_activated_static_optimization)
register_formulation("compliant", _compliant)
assert tuple(FORMULATIONS) == TENDON_CHOICES  # the shared option's choices (biomech.options)


def static_optimization(model, coordinates, external_loads=None, *, tendon: str = "rigid",
                        **options) -> StaticOptimizationResult:
    """Static optimization of a trial with the formulation ``tendon`` ('rigid', 'fully-activated',
    'compliant'); ``options`` are that formulation's (see its function, listed in the module
    docstring). A formulation refuses an option it does not take with a DataError."""
    solve = FORMULATIONS.get(tendon)
    if solve is None:
        raise DataError(f"tendon: expected one of {', '.join(FORMULATIONS)}, got {tendon!r}")
    try:
        return solve(model, coordinates, external_loads, **options)
    except TypeError as exc:
        if "unexpected keyword argument" in str(exc):
            raise DataError(f"static optimization with tendon={tendon!r}: {exc}".replace(solve.__name__ + "() ", "")) \
                from None
        raise


__all__ = ["static_optimization", "register_formulation", "FORMULATIONS",
           "StaticOptimizationResult", "RigidDetails", "FullyActivatedDetails", "CompliantDetails",
           "build_frame_qp", "solve_frame_qp", "free_coordinates", "prepare_frames", "SLACK_WEIGHT",
           "rigid_static_optimization", "fully_activated_static_optimization"]
