"""Lock coordinates of a model description at fixed values, removing them from the model.

A locked coordinate is a weld at its value: the transform axes it drives become constants
(folded into fixed placements by the builder), path points that depend on it are evaluated
at that value (a conditional point is kept as a fixed point or dropped; a moving point's
location along that axis becomes a constant), and it disappears from the coordinate list.
This is how the sagittal ``lowerlimb43-2d`` is made from the 3D model: every tool (inverse
dynamics, static optimization, forward simulation) then works on the remaining coordinates
with no special case, and a motion file with extra columns is read unchanged.

OpenSim's own ``locked`` flag (kept in :class:`~biomech.spec.model.CoordinateSpec.locked`)
keeps the coordinate in the model instead.
"""
from __future__ import annotations

import dataclasses
from typing import Mapping

import numpy as np

from biomech.errors import ModelError
from biomech.spec.functions import Constant
from biomech.spec.model import AxisSpec, ModelSpec
from biomech.spec.paths import CONDITIONAL_TOLERANCE, MusclePathSpec, PathPointSpec


def lock_coordinates(spec: ModelSpec, values: Mapping[str, float | None], muscle_paths=None):
    """Remove the coordinates named in ``values``, each locked at its value (rad or m; None:
    the coordinate's default).

    A coupler's dependent coordinate is locked together with its independent one (at the
    coupled value); locking a dependent coordinate alone is an error.

    Returns ``(spec, muscle_paths, locked)``: a new spec, the muscle paths evaluated at the
    locked values (None if none were given), and ``locked`` (name -> value) with every
    coordinate that was removed.
    """
    coords = {c.name: c for c in spec.coordinates}
    unknown = [n for n in values if n not in coords]
    if unknown:
        raise ModelError(f"{spec.source}: cannot lock {', '.join(unknown)}: no such coordinate "
                         f"(has: {', '.join(coords)})")
    locked = {n: float(coords[n].default if v is None else v) for n, v in values.items()}
    couplers = []
    for c in spec.couplers:
        if c.independent in locked:
            v = float(c.scale_factor * c.function.value(locked[c.independent]))
            if c.dependent in values and values[c.dependent] is not None and abs(locked[c.dependent] - v) > 1e-12:
                raise ModelError(f"{spec.source}: {c.dependent} is coupled to {c.independent} by {c.name!r}; "
                                 f"locking {c.independent} at {locked[c.independent]} puts it at {v}, "
                                 f"not at the requested {locked[c.dependent]}")
            locked[c.dependent] = v
        elif c.dependent in locked:
            raise ModelError(f"{spec.source}: {c.dependent} follows {c.independent} through the coupler {c.name!r}; "
                             f"lock {c.independent} instead")
        else:
            couplers.append(c)

    joints = []
    for j in spec.joints:
        if j.block is not None and set(j.block.coordinates) & set(locked):
            raise ModelError(f"{spec.source}: joint {j.name!r} moves as a function of its coordinates "
                             f"{', '.join(j.block.coordinates)} together (a {j.osim_type}), so they cannot be "
                             "removed one by one; keep them in the model with OpenSim's <locked> flag instead")
        axes = tuple(AxisSpec(a.label, a.kind, a.axis, Constant(float(a.function.value(locked[a.coordinate]))), None)
                     if a.coordinate in locked else a for a in j.axes)
        joints.append(dataclasses.replace(j, axes=axes, coordinates=tuple(c for c in j.coordinates if c not in locked)))
    # forces on a removed coordinate (its actuators, limit forces, springs) do no work any more
    f = spec.forces
    forces = dataclasses.replace(
        f, limit_forces=tuple(x for x in f.limit_forces if x.coordinate not in locked),
        springs=tuple(x for x in f.springs if x.coordinate not in locked),
        actuators=tuple(x for x in f.actuators if x.kind != "CoordinateActuator" or x.coordinate not in locked))
    new = dataclasses.replace(spec, joints=joints, couplers=couplers, forces=forces,
                              coordinates=[c for c in spec.coordinates if c.name not in locked])
    paths = None
    if muscle_paths is not None:
        paths = [_lock_path(p, locked, coords, spec.source) for p in muscle_paths]
        new = dataclasses.replace(new, muscle_paths=tuple(paths))
    return new, paths, locked


def _lock_path(path: MusclePathSpec, locked: dict, coords: dict, source: str) -> MusclePathSpec:
    points = []
    for pt in path.points:
        if pt.kind == "conditional" and pt.coordinate in locked:
            v = locked[pt.coordinate]
            if pt.range[0] - CONDITIONAL_TOLERANCE <= v <= pt.range[1] + CONDITIONAL_TOLERANCE:
                points.append(PathPointSpec(pt.name, "fixed", pt.body, pt.X_body_frame, pt.location))
            continue
        if pt.kind == "moving" and any(c in locked for c in pt.coordinates if c is not None):
            fns, crds = [], []
            for fn, cn in zip(pt.functions, pt.coordinates):
                if fn is not None and cn in locked:
                    lo, hi = coords[cn].range
                    fn, cn = Constant(float(fn.value(np.clip(locked[cn], lo, hi)))), None
                fns.append(fn)
                crds.append(cn)
            if all(c is None for c in crds):
                loc = np.array([f.value(0.0) if f is not None else x for f, x in zip(fns, pt.location)], dtype=float)
                points.append(PathPointSpec(pt.name, "fixed", pt.body, pt.X_body_frame, loc))
            else:
                points.append(dataclasses.replace(pt, functions=tuple(fns), coordinates=tuple(crds)))
            continue
        points.append(pt)
    if len(points) < 2:
        raise ModelError(f"{source}: muscle {path.name!r} keeps fewer than two path points once "
                         f"{', '.join(locked)} are locked")
    return dataclasses.replace(path, points=tuple(points))
