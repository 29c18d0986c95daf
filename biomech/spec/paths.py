"""Path points of a muscle's GeometryPath, as OpenSim defines them.

- ``fixed``: a PathPoint at ``location`` in its body.
- ``conditional``: a ConditionalPathPoint, present only while its coordinate lies in
  ``[range_min - 1e-5, range_max + 1e-5]`` (OpenSim's tolerance); not clamped.
- ``moving``: a MovingPathPoint whose x, y, z locations are functions of coordinates,
  evaluated at the coordinate clamped to its range; the derivative is taken at the
  unclamped value, as OpenSim's ``getdPointdQ`` does.

Locations are in the body frame (metres); where a point's parent frame is an offset frame
the fixed transform ``X_body_frame`` is kept with it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: OpenSim ConditionalPathPoint::isActive tolerance (rad or m).
CONDITIONAL_TOLERANCE = 1e-5


@dataclass(frozen=True)
class PathPointSpec:
    name: str
    kind: str  # 'fixed' | 'conditional' | 'moving'
    body: str
    X_body_frame: np.ndarray  # (4, 4) parent frame of the point in its body
    location: np.ndarray  # (3,) in the parent frame (fixed, conditional)
    coordinate: str | None = None  # conditional
    range: tuple | None = None  # conditional (min, max)
    functions: tuple | None = None  # moving: (fx, fy, fz), each Function or None (then f(0) = location)
    coordinates: tuple | None = None  # moving: coordinate name per axis or None


@dataclass(frozen=True)
class WrapRef:
    """A PathWrap entry: which wrap object, its method and point range (wrapping comes later)."""

    wrap_object: str
    method: str
    range: tuple


@dataclass(frozen=True)
class MusclePathSpec:
    """A muscle's name, OpenSim class, path points and wrap entries."""

    name: str
    osim_class: str
    points: tuple
    wraps: tuple
