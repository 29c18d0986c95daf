"""Muscles of an .osim file: each Muscle's GeometryPath (path points, its PathWrapSet with
the wrap objects resolved) and its properties (:mod:`biomech.io.osim_muscle_properties`)."""
from __future__ import annotations

import numpy as np

from biomech.errors import ModelError
from biomech.io.osim import OsimReader
from biomech.io.osim_wrap import read_wrap_objects
from biomech.io.osim_functions import find_function_element, parse_function
from biomech.io.osim_muscle_properties import parse_muscle_properties
from biomech.spec.muscle_parameters import MuscleParameters
from biomech.spec.paths import MusclePathSpec, PathPointSpec
from biomech.spec.wrap_surfaces import SURFACE_KINDS, PathWrapSpec

#: Force classes that are muscles (have a GeometryPath and muscle properties).
MUSCLE_CLASSES = ("Thelen2003Muscle", "Thelen2003Muscle_Deprecated", "Millard2012EquilibriumMuscle",
                  "Millard2012AccelerationMuscle", "DeGrooteFregly2016Muscle", "Schutte1993Muscle_Deprecated",
                  "Delp1990Muscle_Deprecated", "RigidTendonMuscle", "McKibbenActuator")


def is_muscle(elem) -> bool:
    """True for a ForceSet element that is a muscle (has a GeometryPath and muscle properties)."""
    return elem.tag in MUSCLE_CLASSES or (elem.tag.endswith("Muscle") and elem.find("GeometryPath") is not None)


def read_muscle_paths(reader: OsimReader, coord_names: set[str]) -> list[MusclePathSpec]:
    """Every muscle of the model's ForceSet, in file order."""
    out = []
    surfaces = None  # read on first use
    for f in reader.model.findall("ForceSet/objects/*"):
        if not is_muscle(f):
            continue
        name = f.get("name", "")
        who = f"{f.tag} {name!r}"
        gp = f.find("GeometryPath")
        if gp is None:
            raise reader.err(f"{who}: no <GeometryPath> (function-based paths are not supported)")
        owner = f"/forceset/{name}/{gp.get('name', 'geometrypath')}"
        points = []
        for p in gp.findall("PathPointSet/objects/*"):
            points.append(_path_point(reader, p, owner, who, coord_names))
        if len(points) < 2:
            raise reader.err(f"{who}: its path has {len(points)} point(s); at least 2 are needed")
        wraps = []
        for w in gp.findall("PathWrapSet/objects/PathWrap"):
            if surfaces is None:
                surfaces = read_wrap_objects(reader)
            wraps.append(_path_wrap(reader, w, who, surfaces))
        out.append(MusclePathSpec(name, f.tag, tuple(points), tuple(wraps)))
    return out


def read_muscles(reader: OsimReader, coord_names: set[str]) -> tuple[tuple, MuscleParameters | None]:
    """Every muscle's path and parameters, in file order: ``(paths, parameters)``, or
    ``((), None)`` when the model has no muscles."""
    paths = read_muscle_paths(reader, coord_names)
    if not paths:
        return (), None
    elements = [f for f in reader.model.findall("ForceSet/objects/*") if is_muscle(f)]
    return tuple(paths), parse_muscle_properties(elements, reader.fname)


_WRAP_METHODS = ("hybrid", "midpoint", "axial")


def _path_wrap(reader: OsimReader, w, who: str, surfaces) -> PathWrapSpec:
    wwho = f"{who}, PathWrap {w.get('name', '')!r}"
    ref = (w.findtext("wrap_object") or "").strip()
    if ref not in surfaces:
        known = ", ".join(sorted(surfaces)) or "none"
        raise reader.err(f"{wwho}: <wrap_object> {ref!r} is not a wrap object of the model (has: {known})")
    surface = surfaces[ref]
    if surface.kind not in SURFACE_KINDS:
        raise reader.err(f"{wwho}: wraps over {surface.source.split(': ', 1)[-1]}, a {surface.kind}; "
                         f"supported wrap objects: WrapCylinder, WrapSphere, WrapEllipsoid")
    method = (w.findtext("method") or "hybrid").strip().lower()
    if method not in _WRAP_METHODS:
        raise reader.err(f"{wwho}: <method> {method!r} is not one of {', '.join(_WRAP_METHODS)}")
    text = (w.findtext("range") or "-1 -1").split()
    try:
        rng = tuple(int(float(t)) for t in text)
    except ValueError:
        rng = ()
    if len(rng) != 2:
        raise reader.err(f"{wwho}: <range> must hold two point indices, got {' '.join(text)!r}")
    return PathWrapSpec(ref, method, rng, surface)


def _coord_ref(reader, ref: str | None, who: str, coord_names) -> str | None:
    if ref is None or not ref.strip():
        return None
    name = ref.strip().rstrip("/").split("/")[-1]
    if name not in coord_names:
        raise reader.err(f"{who}: coordinate {ref.strip()!r} does not exist in the model")
    return name


def _path_point(reader: OsimReader, p, owner: str, who: str, coord_names) -> PathPointSpec:
    pname = p.get("name", "")
    pwho = f"{who}, {p.tag} {pname!r}"
    if p.tag not in ("PathPoint", "ConditionalPathPoint", "MovingPathPoint"):
        raise reader.err(f"{pwho}: path point type {p.tag} is not supported "
                         "(supported: PathPoint, ConditionalPathPoint, MovingPathPoint)")
    ref = p.findtext("socket_parent_frame") or p.findtext("body")
    if not ref:
        raise reader.err(f"{pwho}: missing <socket_parent_frame>")
    try:
        body, X = reader.resolve_frame(ref, owner, pwho)
    except ModelError:
        raise reader.err(f"{pwho}: its parent frame {ref.strip()!r} is not a body or frame of the model") from None
    if p.tag == "MovingPathPoint":
        fns, crds = [], []
        for ax in "xyz":
            fe = find_function_element(p, f"{ax}_location")
            fns.append(parse_function(fe, f"{reader.fname}: {pwho}") if fe is not None else None)
            crds.append(_coord_ref(reader, p.findtext(f"socket_{ax}_coordinate"), pwho, coord_names))
        loc = reader._vec(p, "location", 3, default=(0, 0, 0), owner=pwho)
        return PathPointSpec(pname, "moving", body, X, loc, functions=tuple(fns), coordinates=tuple(crds))
    loc = reader._vec(p, "location", 3, owner=pwho)
    if p.tag == "ConditionalPathPoint":
        coord = _coord_ref(reader, p.findtext("socket_coordinate") or p.findtext("coordinate"), pwho, coord_names)
        rng = reader._vec(p, "range", 2, default=(-np.inf, np.inf), owner=pwho)
        return PathPointSpec(pname, "conditional", body, X, loc, coordinate=coord,
                             range=(float(rng[0]), float(rng[1])))
    return PathPointSpec(pname, "fixed", body, X, loc)
