"""Wrap objects of an .osim file: ``WrapCylinder``, ``WrapSphere``, ``WrapEllipsoid``.

They live in the ``<WrapObjectSet>`` of a frame (a Body, Ground, or a PhysicalOffsetFrame
of one). Properties as OpenSim 4 reads them (``WrapObject.cpp``, ``WrapCylinder.cpp``,
``WrapEllipsoid.cpp``, ``WrapSphere.cpp``): ``active``, ``xyz_body_rotation`` (body-fixed
X-Y-Z, rad), ``translation`` (m), ``quadrant``; ``radius`` and ``length`` (cylinder),
``radius`` (sphere), ``dimensions`` (ellipsoid semi-axes). ``WrapTorus`` and the obstacle
types (``WrapCylinderObst``, ``WrapSphereObst``, ``WrapDoubleCylinderObst``) are read but not
supported: a path that uses one is a :class:`~biomech.errors.ModelError`.
"""
from __future__ import annotations

import numpy as np

from biomech.io.osim import OsimReader
from biomech.spec.transforms import rotation_body_fixed_xyz, transform
from biomech.spec.wrap_surfaces import WrapSurface

WRAP_TAGS = {"WrapCylinder": "cylinder", "WrapSphere": "sphere", "WrapEllipsoid": "ellipsoid",
             "WrapTorus": "torus", "WrapCylinderObst": "cylinder obstacle", "WrapSphereObst": "sphere obstacle",
             "WrapDoubleCylinderObst": "double-cylinder obstacle"}

_QUADRANTS = {"-x": (0, -1), "x": (0, 1), "+x": (0, 1), "-y": (1, -1), "y": (1, 1), "+y": (1, 1),
              "-z": (2, -1), "z": (2, 1), "+z": (2, 1), "all": (0, 0), "unassigned": (0, 0), "": (0, 0)}


def read_wrap_objects(reader: OsimReader) -> dict[str, WrapSurface]:
    """Every wrap object of the model by name (names are unique in OpenSim models)."""
    out: dict[str, WrapSurface] = {}
    for path, (kind, elem, _owner) in reader.frames.items():
        if kind == "ground":
            elem = reader.model.find("Ground")
            if elem is None:
                continue
        wset = elem.find("WrapObjectSet/objects")
        if wset is None:
            continue
        for w in wset:
            surface = _wrap_object(reader, w, path)
            if surface.name in out:
                raise reader.err(f"{w.tag} {surface.name!r}: a wrap object of that name already exists "
                                 f"(on body {out[surface.name].body!r}); wrap objects are referenced by name")
            out[surface.name] = surface
    return out


def _wrap_object(reader: OsimReader, w, frame_path: str) -> WrapSurface:
    name = w.get("name", "")
    who = f"{w.tag} {name!r}"
    if w.tag not in WRAP_TAGS:
        raise reader.err(f"{who}: unknown wrap object type {w.tag} (known: {', '.join(WRAP_TAGS)})")
    body, X_body_frame = reader.resolve_frame(frame_path, "", who)
    angles = reader._vec(w, "xyz_body_rotation", 3, default=(0, 0, 0), owner=who)
    t = reader._vec(w, "translation", 3, default=(0, 0, 0), owner=who)
    X = X_body_frame @ transform(rotation_body_fixed_xyz(angles), t)
    quadrant = (w.findtext("quadrant") or "").strip()
    if quadrant.lower() not in _QUADRANTS:
        raise reader.err(f"{who}: <quadrant> {quadrant!r} is not one of all, +x, -x, +y, -y, +z, -z")
    axis, sign = _QUADRANTS[quadrant.lower()]
    active = reader._bool(w, "active", default=True)
    kind = WRAP_TAGS[w.tag]
    radius = length = np.nan
    radii = np.full(3, np.nan)
    if kind == "cylinder":
        radius = reader._float(w, "radius", default=1.0, owner=who)
        length = reader._float(w, "length", default=1.0, owner=who)
        if radius <= 0 or length < 0:
            raise reader.err(f"{who}: <radius> must be positive and <length> non-negative "
                             f"(got {radius}, {length})")
        radii = np.full(3, radius)
    elif kind == "sphere":
        radius = reader._float(w, "radius", default=1.0, owner=who)
        if radius <= 0:
            raise reader.err(f"{who}: <radius> must be positive (got {radius})")
        radii = np.full(3, radius)
    elif kind == "ellipsoid":
        radii = reader._vec(w, "dimensions", 3, owner=who)
        if np.any(radii <= 0):
            raise reader.err(f"{who}: <dimensions> must be three positive semi-axes (got {radii.tolist()})")
    return WrapSurface(name=name, kind=kind, body=body, X_body_wrap=X, radius=float(radius), length=float(length),
                       radii=np.asarray(radii, dtype=float), quadrant_axis=axis, quadrant_sign=sign,
                       active=active, source=f"{reader.fname}: {who}")
