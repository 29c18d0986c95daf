"""Wrap surfaces and the wrap entries of a muscle path, as OpenSim defines them.

A wrap surface (OpenSim ``WrapCylinder``, ``WrapSphere``, ``WrapEllipsoid``) is fixed in a
body. Its own frame W sits at ``X_body_wrap`` in the body (OpenSim: ``translation`` and the
body-fixed X-Y-Z angles ``xyz_body_rotation``, composed with the parent offset frame if any).
In W the surface is centred at the origin; a cylinder's axis is W's z axis.

``quadrant`` restricts the side of the surface the path may pass over (OpenSim's "+x", "-y",
..., "all"): ``quadrant_axis`` 0, 1, 2 (x, y, z of W) and ``quadrant_sign`` +1 / -1, or
``quadrant_sign == 0`` for "all".

A :class:`PathWrapSpec` is one entry of a path's ``PathWrapSet``: the surface, the method
(``hybrid``, ``midpoint``, ``axial``; only ellipsoids use it) and the 1-based range of path
points (``-1`` = first / last) whose segments may wrap over it.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: Surface kinds supported by the wrapping engine.
SURFACE_KINDS = ("cylinder", "sphere", "ellipsoid")


@dataclass(frozen=True, eq=False)
class WrapSurface:
    """One wrap object. Lengths in metres.

    ``radius``: cylinder and sphere radius; ``length``: cylinder length along its axis (the
    path wraps only while a tangent point lies within ``|z| <= length / 2``); ``radii`` (3,):
    ellipsoid semi-axes along W's x, y, z (a sphere or cylinder has ``radii = (r, r, r)``).
    """

    name: str
    kind: str
    body: str
    X_body_wrap: np.ndarray  # (4, 4)
    radius: float
    length: float
    radii: np.ndarray  # (3,)
    quadrant_axis: int  # 0, 1, 2 (ignored when quadrant_sign == 0)
    quadrant_sign: int  # +1, -1, or 0 for "all"
    active: bool = True
    source: str = ""  # "<file>: <element>", for messages


@dataclass(frozen=True, eq=False)
class PathWrapSpec:
    """A ``PathWrap``: ``wrap_object`` (name), ``method``, ``range`` (1-based first and last
    path point, -1 for the ends of the path) and the resolved :class:`WrapSurface`."""

    wrap_object: str
    method: str
    range: tuple
    surface: WrapSurface
