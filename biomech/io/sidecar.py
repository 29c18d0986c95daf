"""The model sidecar: what a URDF cannot say, as a human-readable JSON file.

A converted model is a folder with ``<name>.urdf`` (the skeleton, :mod:`biomech.io.urdf`) and
``<name>.sidecar.json`` holding, with a ``schema_version``:

- ``coordinates``: the OpenSim coordinates in CoordinateSet order (name, joint, motion type,
  default value and speed, range, locked, clamped);
- ``joints``: for each OpenSim joint (depth-first order) its type, parent and child bodies,
  coordinates and its ``urdf_joints``: the URDF joints of its chain, each moving one with the
  transform ``label`` it comes from, the ``coordinate`` that drives it and the ``function``
  (``q_urdf = f(q)``; e.g. the knee's spline translations);
- ``bodies`` (BodySet order), ``couplers`` (CoordinateCouplerConstraints), ``markers``;
- ``muscles``: name, OpenSim class, every parameter of
  :class:`~biomech.spec.muscle_parameters.MuscleParameters` the muscle has (NaN ones left out), its
  path points (body-frame locations; conditional ranges; moving-point functions) and its
  PathWrap entries (with every field of the resolved wrap surface, where the importer gives one);
- ``forces``: the model's non-muscle forces, actuators and contact geometry
  (:class:`~biomech.spec.forces.ForceSpecs`, every field of every element; arrays as lists),
  with the ``errors`` the importer recorded for forces it could not describe;
- ``source``, ``credits`` and ``locked_coordinates`` (coordinates a variant removed, with the
  values they were locked at) for provenance.

Units: SI (m, kg, s, N) and radians. Non-finite numbers are written as the strings
``"inf"``, ``"-inf"``, ``"nan"``.
"""
from __future__ import annotations

import dataclasses
import functools
import hashlib
import json
import math
from dataclasses import fields
from pathlib import Path

import numpy as np

from biomech.errors import ModelError
from biomech.io.urdf import read_urdf, spec_from_urdf, write_urdf
from biomech.spec import forces as force_specs
from biomech.spec.forces import ForceSpecs
from biomech.spec.functions import function_from_dict
from biomech.spec.model import CoordinateSpec, CouplerSpec, MarkerSpec, ModelSpec
from biomech.spec.muscle_parameters import MuscleParameters
from biomech.spec.paths import MusclePathSpec, PathPointSpec, WrapRef
from biomech.spec.wrap_surfaces import PathWrapSpec, WrapSurface
from biomech.version import __version__

FORMAT = "biomech-model-sidecar"
SCHEMA_VERSION = 1
SIDECAR_SUFFIX = ".sidecar.json"


def sidecar_name(model_name: str) -> str:
    return f"{model_name}{SIDECAR_SUFFIX}"


# ------------------------------------------------------------------------ JSON helpers
def _num(x):
    x = float(x)
    if math.isfinite(x):
        return x
    return "nan" if math.isnan(x) else ("inf" if x > 0 else "-inf")


def _unnum(x, where: str) -> float:
    if isinstance(x, bool) or not isinstance(x, (int, float, str)):
        raise ModelError(f"{where}: expected a number, got {x!r}")
    try:
        return float(x)
    except ValueError:
        raise ModelError(f"{where}: expected a number, got {x!r}") from None


def _nums(v) -> list:
    return [_num(x) for x in np.asarray(v, dtype=float).ravel()]


def _unnums(v, n: int | None, where: str) -> np.ndarray:
    if not isinstance(v, list):
        raise ModelError(f"{where}: expected a list of numbers, got {v!r}")
    out = np.array([_unnum(x, where) for x in v], dtype=float)
    if n is not None and out.size != n:
        raise ModelError(f"{where}: expected {n} numbers, got {out.size}")
    return out


def _dumps(obj, indent: int = 0) -> str:
    """JSON with lists of scalars, and small objects of scalars, on one line; other objects one
    key a line."""
    pad = " " * indent
    if isinstance(obj, dict):
        if not obj:
            return "{}"
        flat = all(not isinstance(v, (dict, list, tuple)) or
                   (isinstance(v, (list, tuple)) and all(not isinstance(x, (dict, list, tuple)) for x in v))
                   for v in obj.values())
        if flat:
            one = "{" + ", ".join(f"{json.dumps(str(k))}: {_dumps(v)}" for k, v in obj.items()) + "}"
            if len(one) + indent <= 160:
                return one
        inner = [f'{pad}  {json.dumps(str(k))}: {_dumps(v, indent + 2)}' for k, v in obj.items()]
        return "{\n" + ",\n".join(inner) + f"\n{pad}}}"
    if isinstance(obj, (list, tuple)):
        if all(not isinstance(x, (dict, list, tuple)) for x in obj):
            return "[" + ", ".join(json.dumps(x) for x in obj) + "]"
        inner = [f"{pad}  {_dumps(v, indent + 2)}" for v in obj]
        return "[\n" + ",\n".join(inner) + f"\n{pad}]"
    return json.dumps(obj)


# ------------------------------------------------------------------------- writing
def _coordinate_dict(c: CoordinateSpec) -> dict:
    return {"name": c.name, "joint": c.joint, "motion": c.motion, "default": _num(c.default),
            "default_speed": _num(c.default_speed), "range": _nums(c.range), "locked": bool(c.locked),
            "clamped": bool(c.clamped)}


def _point_dict(p) -> dict:
    X = np.asarray(p.X_body_frame, dtype=float)
    d = {"name": p.name, "kind": p.kind, "body": p.body}
    if p.kind in ("fixed", "conditional"):
        # folded into the body frame exactly as CompiledPaths folds it
        d["location"] = _nums(X[:3, :3] @ p.location + X[:3, 3])
        if p.kind == "conditional":
            d["coordinate"] = p.coordinate
            d["range"] = _nums(p.range)
        return d
    d["location"] = _nums(p.location)
    if not np.array_equal(X, np.eye(4)):
        d["frame"] = {"rotation": [_nums(r) for r in X[:3, :3]], "translation": _nums(X[:3, 3])}
    d["functions"] = {ax: {"coordinate": cn, "function": fn.to_dict()}
                      for ax, fn, cn in zip("xyz", p.functions, p.coordinates) if fn is not None}
    return d


def _parameter_dict(params, i: int) -> dict:
    out = {}
    kinds = _parameter_kinds()
    for f in fields(params):
        if f.name in ("names", "osim_class"):
            continue
        v = getattr(params, f.name)[i]
        kind = kinds[f.name]
        if kind == "b":
            out[f.name] = bool(v)
        elif kind in "US":
            if str(v):
                out[f.name] = str(v)
        elif kind == "O":
            if v is not None:
                x, y = v
                out[f.name] = {"x": _nums(x), "y": _nums(y)}
        elif np.isfinite(v):
            out[f.name] = float(v)
        elif not np.isnan(v):
            out[f.name] = _num(v)
    return out


def _muscle_dict(path_spec, params, i: int) -> dict:
    return {"name": path_spec.name, "osim_class": path_spec.osim_class,
            "parameters": _parameter_dict(params, i),
            "path": [_point_dict(p) for p in path_spec.points],
            "wraps": [_wrap_dict(w) for w in path_spec.wraps]}


def _jsonable(v):
    if isinstance(v, np.ndarray):
        return [_jsonable(x) for x in v] if v.ndim > 1 else _nums(v)
    if isinstance(v, (bool, np.bool_)):
        return bool(v)
    if isinstance(v, (int, np.integer)):
        return int(v)
    if isinstance(v, (float, np.floating)):
        return _num(v)
    return v


def _wrap_dict(w) -> dict:
    """A PathWrap entry; with its resolved wrap surface (every field) when it has one."""
    d = {"wrap_object": w.wrap_object, "method": w.method, "range": [int(x) for x in w.range]}
    surface = getattr(w, "surface", None)
    if surface is not None:
        d["surface"] = {f.name: _jsonable(getattr(surface, f.name)) for f in fields(surface)}
    return d


def sidecar_dict(spec: ModelSpec, chains, muscle_paths=None, params=None, *, urdf_file: str,
                 source: dict | None = None, locked_coordinates: dict | None = None) -> dict:
    """The sidecar content for ``spec`` whose URDF (``urdf_file``) was written with ``chains``
    (:func:`biomech.io.urdf.joint_chains`); ``muscle_paths`` (MusclePathSpec list) and
    ``params`` (MuscleParameters, same order) are optional (default: the spec's own)."""
    if muscle_paths is None and spec.muscle_paths:
        muscle_paths, params = spec.muscle_paths, spec.muscle_parameters
    joints = []
    for j, chain in chains:
        joints.append({"name": j.name, "osim_type": j.osim_type, "parent": j.parent, "child": j.child,
                       "coordinates": list(j.coordinates),
                       "urdf_joints": [({"name": u.name} if u.type == "fixed" else
                                        {"name": u.name, "label": u.label, "coordinate": u.coordinate,
                                         "function": u.function.to_dict()}) for u in chain]})
    muscles = []
    if muscle_paths:
        if params is None or list(params.names) != [p.name for p in muscle_paths]:
            raise ModelError(f"{spec.source}: muscle parameters and paths do not list the same muscles")
        muscles = [_muscle_dict(p, params, i) for i, p in enumerate(muscle_paths)]
    return {
        "format": FORMAT,
        "schema_version": SCHEMA_VERSION,
        "name": spec.name,
        "urdf": urdf_file,
        "generated_by": f"biomech {__version__}",
        "source": source or {"file": Path(str(spec.source)).name},
        "credits": spec.credits,
        "units": {"length": "m", "mass": "kg", "time": "s", "force": "N", "angle": "rad"},
        "gravity": _nums(spec.gravity),
        "locked_coordinates": {k: _num(v) for k, v in (locked_coordinates or {}).items()},
        "bodies": [b.name for b in spec.bodies],
        "coordinates": [_coordinate_dict(c) for c in spec.coordinates],
        "joints": joints,
        "couplers": [{"name": c.name, "dependent": c.dependent, "independent": c.independent,
                      "function": c.function.to_dict(), "scale_factor": _num(c.scale_factor)} for c in spec.couplers],
        "markers": [{"name": m.name, "body": m.body, "location": _nums(m.location), "fixed": bool(m.fixed)}
                    for m in spec.markers],
        "muscles": muscles,
        "forces": _forces_dict(spec.forces),
    }


# Force spec classes by the ForceSpecs field that lists them, and the fields that hold arrays.
_FORCE_CLASSES = {"limit_forces": "CoordinateLimitForceSpec", "springs": "SpringGeneralizedForceSpec",
                  "point_springs": "PointToPointSpringSpec", "hunt_crossley": "HuntCrossleyForceSpec",
                  "smooth_contacts": "SmoothSphereHalfSpaceForceSpec", "actuators": "ActuatorSpec"}
_ARRAY_FIELDS = ("point1", "point2", "X_body_geometry", "point", "direction")


def _element_dict(e) -> dict:
    d = {}
    for f in fields(e):
        v = getattr(e, f.name)
        if f.name == "parameters":  # HuntCrossleyForceSpec: a tuple of HuntCrossleyParameters
            v = [_element_dict(x) for x in v]
        elif isinstance(v, tuple):
            v = list(v)
        d[f.name] = _jsonable(v)
    return d


def _forces_dict(f: ForceSpecs) -> dict:
    d = {key: [_element_dict(e) for e in getattr(f, key)] for key in _FORCE_CLASSES}
    d["geometry"] = [_element_dict(g) for g in f.geometry.values()]
    d["errors"] = [list(x) for x in f.errors]
    d["controllers"] = [list(x) for x in f.controllers]
    return d


def file_sha256(path) -> str:
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()


def write_converted_model(spec: ModelSpec, out_dir, muscle_paths=None, params=None, *, name: str | None = None,
                          source: dict | None = None, locked_coordinates: dict | None = None) -> Path:
    """Write ``<out_dir>/<name>.urdf`` and ``<out_dir>/<name>.sidecar.json``; returns the folder."""
    name = name or spec.name
    if not name or any(ch in name for ch in '/\\:*?"<>|'):
        raise ModelError(f"{name!r} cannot be a model file name")
    out = Path(out_dir)
    try:
        out.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise ModelError(f"{out}: cannot create the folder ({exc.strerror or exc})") from None
    urdf_file, side_file = f"{name}.urdf", sidecar_name(name)
    spec = dataclasses.replace(spec, name=name)
    chains = write_urdf(spec, out / urdf_file, sidecar_name=side_file)
    d = sidecar_dict(spec, chains, muscle_paths, params, urdf_file=urdf_file, source=source,
                     locked_coordinates=locked_coordinates)
    try:
        (out / side_file).write_text(_dumps(d) + "\n", encoding="utf-8")
    except OSError as exc:
        raise ModelError(f"{out / side_file}: cannot be written ({exc.strerror or exc})") from None
    return out


# ------------------------------------------------------------------------- reading
class _Reader:
    def __init__(self, path: Path, d: dict):
        self.path = path
        self.d = d

    def err(self, msg: str) -> ModelError:
        return ModelError(f"{self.path}: {msg}")

    def get(self, obj: dict, key: str, where: str, kind=None):
        if not isinstance(obj, dict) or key not in obj:
            raise self.err(f"{where}: missing {key!r}")
        v = obj[key]
        if kind is not None and not isinstance(v, kind):
            raise self.err(f"{where}: {key!r} should be {getattr(kind, '__name__', kind)}, got {v!r}")
        return v

    def function(self, d, where):
        try:
            return function_from_dict(d)
        except ModelError as exc:
            raise self.err(f"{where}: {exc}") from None
        except (KeyError, TypeError, ValueError, IndexError) as exc:
            raise self.err(f"{where}: malformed function {d!r} ({exc})") from None


def _find_sidecar(path: Path) -> Path:
    if path.is_dir():
        hits = sorted(path.glob(f"*{SIDECAR_SUFFIX}"))
        if len(hits) != 1:
            raise ModelError(f"{path}: expected one *{SIDECAR_SUFFIX} file in the folder, found "
                             f"{len(hits)}{' (' + ', '.join(h.name for h in hits) + ')' if hits else ''}")
        return hits[0]
    if path.name.endswith(SIDECAR_SUFFIX):
        return path
    if path.suffix.lower() == ".urdf":
        side = path.with_name(path.name[:-5] + SIDECAR_SUFFIX)
        if not side.exists():
            raise ModelError(f"{path}: a URDF alone is not a biomech model; expected its sidecar {side.name} beside it")
        return side
    raise ModelError(f"{path}: expected a converted model folder, its .urdf or its {SIDECAR_SUFFIX} file")


def read_converted_model(path, *, muscles: bool = True):
    """Read a converted model (folder, .urdf or sidecar path).

    Returns a :class:`ModelSpec` for :func:`biomech.model.build.build_model`, with its muscle
    paths and parameters (none without muscles or with ``muscles=False``) and its forces.
    """
    side = _find_sidecar(Path(path))
    try:
        d = json.loads(side.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ModelError(f"{side}: file not found") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ModelError(f"{side}: cannot be read ({exc})") from None
    except json.JSONDecodeError as exc:
        raise ModelError(f"{side}: not valid JSON ({exc})") from None
    r = _Reader(side, d)
    if not isinstance(d, dict) or d.get("format") != FORMAT:
        raise r.err(f"not a biomech model sidecar (expected \"format\": \"{FORMAT}\")")
    version = d.get("schema_version")
    if version != SCHEMA_VERSION:
        raise r.err(f"schema_version {version!r} is not supported (this biomech reads {SCHEMA_VERSION}); "
                    "convert the model again with `biomech convert`")
    urdf_path = side.parent / r.get(d, "urdf", "sidecar", str)
    skeleton = read_urdf(urdf_path)

    coords = []
    for k, c in enumerate(r.get(d, "coordinates", "sidecar", list)):
        w = f"coordinates[{k}]"
        rng = _unnums(r.get(c, "range", w, list), 2, f"{side}: {w} range")
        coords.append(CoordinateSpec(name=r.get(c, "name", w, str), joint=r.get(c, "joint", w, str),
                                     motion=r.get(c, "motion", w, str),
                                     default=_unnum(r.get(c, "default", w), f"{side}: {w} default"),
                                     default_speed=_unnum(c.get("default_speed", 0.0), f"{side}: {w} default_speed"),
                                     range=(float(rng[0]), float(rng[1])), locked=bool(c.get("locked", False)),
                                     clamped=bool(c.get("clamped", False))))
    cnames = {c.name for c in coords}
    if len(cnames) != len(coords):
        raise r.err("coordinate names repeat")

    joints = []
    for k, j in enumerate(r.get(d, "joints", "sidecar", list)):
        w = f"joints[{k}] ({j.get('name') if isinstance(j, dict) else '?'})"
        chain = []
        for e in r.get(j, "urdf_joints", w, list):
            entry = {"name": r.get(e, "name", w, str)}
            if "label" in e:
                cn = r.get(e, "coordinate", w + f" {entry['name']}", str)
                if cn not in cnames:
                    raise r.err(f"{w}: URDF joint {entry['name']!r} is driven by {cn!r}, which is not a coordinate")
                entry.update(label=r.get(e, "label", w, str), coordinate=cn,
                             function=r.function(r.get(e, "function", w, dict), f"{w} {entry['name']}"))
            chain.append(entry)
        joints.append({"name": r.get(j, "name", w, str), "osim_type": r.get(j, "osim_type", w, str),
                       "parent": r.get(j, "parent", w, str), "child": r.get(j, "child", w, str),
                       "coordinates": list(r.get(j, "coordinates", w, list)), "urdf_joints": chain})

    couplers = []
    for k, c in enumerate(d.get("couplers", [])):
        w = f"couplers[{k}]"
        for key in ("dependent", "independent"):
            if r.get(c, key, w, str) not in cnames:
                raise r.err(f"{w}: {key} coordinate {c[key]!r} does not exist")
        couplers.append(CouplerSpec(r.get(c, "name", w, str), c["dependent"], c["independent"],
                                    r.function(r.get(c, "function", w, dict), w),
                                    _unnum(c.get("scale_factor", 1.0), f"{side}: {w} scale_factor")))
    markers = [MarkerSpec(r.get(m, "name", f"markers[{k}]", str), r.get(m, "body", f"markers[{k}]", str),
                          _unnums(r.get(m, "location", f"markers[{k}]", list), 3, f"{side}: markers[{k}] location"),
                          bool(m.get("fixed", False)))
               for k, m in enumerate(d.get("markers", []))]

    src = d.get("source", {})
    spec = spec_from_urdf(skeleton, name=r.get(d, "name", "sidecar", str), source=str(side),
                          gravity=_unnums(r.get(d, "gravity", "sidecar", list), 3, f"{side}: gravity"),
                          body_order=r.get(d, "bodies", "sidecar", list), joints=joints, coordinates=coords,
                          couplers=couplers, markers=markers, credits=str(d.get("credits", "")))
    spec.forces = _read_forces(r, d.get("forces") or {})
    spec.provenance = {"source": src, "locked_coordinates": d.get("locked_coordinates", {}),
                       "generated_by": d.get("generated_by", "")}
    if not muscles or not d.get("muscles"):
        return spec
    paths, params = _read_muscles(r, d["muscles"], cnames)
    spec.muscle_paths, spec.muscle_parameters = tuple(paths), params
    return spec


def _read_element(r: "_Reader", cls, item, where: str):
    if not isinstance(item, dict):
        raise r.err(f"{where}: expected an object, got {item!r}")
    kw = {}
    for f in fields(cls):
        if f.name not in item:
            if f.default is dataclasses.MISSING:
                raise r.err(f"{where}: missing {f.name!r}")
            continue
        v = item[f.name]
        w = f"{where} {f.name}"
        if f.name == "parameters":
            v = tuple(_read_element(r, force_specs.HuntCrossleyParameters, x, w) for x in v)
        elif f.name in _ARRAY_FIELDS:
            v = None if v is None else np.asarray(_nested(v, f"{r.path}: {w}"), dtype=float)
        elif f.name == "geometry" and isinstance(v, list):
            v = tuple(str(x) for x in v)
        elif isinstance(f.default, bool) or f.type == "bool":
            v = bool(v)
        elif f.type == "float":
            v = _unnum(v, f"{r.path}: {w}")
        kw[f.name] = v
    try:
        return cls(**kw)
    except TypeError as exc:
        raise r.err(f"{where}: {exc}") from None


def _read_forces(r: "_Reader", d: dict) -> ForceSpecs:
    """The ``forces`` object of a sidecar (absent in older sidecars: no forces)."""
    out = {key: tuple(_read_element(r, getattr(force_specs, cls), x, f"forces.{key}[{k}]")
                      for k, x in enumerate(d.get(key, [])))
           for key, cls in _FORCE_CLASSES.items()}
    geometry = [_read_element(r, force_specs.ContactGeometrySpec, x, f"forces.geometry[{k}]")
                for k, x in enumerate(d.get("geometry", []))]
    return ForceSpecs(**out, geometry={g.name: g for g in geometry},
                      errors=tuple(tuple(x) for x in d.get("errors", [])),
                      controllers=tuple(tuple(x) for x in d.get("controllers", [])))


def _read_point(r: _Reader, p: dict, where: str, cnames):

    name = r.get(p, "name", where, str)
    kind = r.get(p, "kind", where, str)
    body = r.get(p, "body", where, str)
    w = f"{where} point {name!r}"
    loc = _unnums(r.get(p, "location", w, list), 3, f"{r.path}: {w} location")
    if kind == "fixed":
        return PathPointSpec(name, "fixed", body, np.eye(4), loc)
    if kind == "conditional":
        cn = p.get("coordinate")
        if cn is not None and cn not in cnames:
            raise r.err(f"{w}: coordinate {cn!r} does not exist")
        rng = _unnums(r.get(p, "range", w, list), 2, f"{r.path}: {w} range")
        return PathPointSpec(name, "conditional", body, np.eye(4), loc, coordinate=cn,
                             range=(float(rng[0]), float(rng[1])))
    if kind == "moving":
        X = np.eye(4)
        if "frame" in p:
            fr = p["frame"]
            X[:3, :3] = np.array([_unnums(row, 3, f"{r.path}: {w} frame") for row in r.get(fr, "rotation", w, list)])
            X[:3, 3] = _unnums(r.get(fr, "translation", w, list), 3, f"{r.path}: {w} frame")
        fns, crds = [], []
        table = r.get(p, "functions", w, dict)
        for ax in "xyz":
            e = table.get(ax)
            if e is None:
                fns.append(None)
                crds.append(None)
                continue
            cn = e.get("coordinate")
            if cn is not None and cn not in cnames:
                raise r.err(f"{w}: {ax} coordinate {cn!r} does not exist")
            fns.append(r.function(r.get(e, "function", f"{w} {ax}", dict), f"{w} {ax}"))
            crds.append(cn)
        return PathPointSpec(name, "moving", body, X, loc, functions=tuple(fns), coordinates=tuple(crds))
    raise r.err(f"{w}: kind {kind!r} is not one of fixed, conditional, moving")


def _read_wrap(r: _Reader, x: dict, where: str):
    name = r.get(x, "wrap_object", where, str)
    method = str(x.get("method", "hybrid"))
    rng = tuple(int(v) for v in x.get("range", (-1, -1)))
    if "surface" not in x:
        return WrapRef(name, method, rng)

    w = f"{where} wrap {name!r}"
    given = r.get(x, "surface", w, dict)
    kwargs = {}
    for f in fields(WrapSurface):
        if f.name not in given:
            continue
        v, t = given[f.name], str(f.type)
        if "ndarray" in t:
            kwargs[f.name] = np.array(_nested(v, f"{r.path}: {w} {f.name}"), dtype=float)
        elif t == "float":
            kwargs[f.name] = _unnum(v, f"{r.path}: {w} {f.name}")
        elif t == "int":
            kwargs[f.name] = int(v)
        elif t == "bool":
            kwargs[f.name] = bool(v)
        else:
            kwargs[f.name] = v
    unknown = sorted(set(given) - {f.name for f in fields(WrapSurface)})
    if unknown:
        raise r.err(f"{w}: unknown surface field(s) {', '.join(unknown)}")
    try:
        surface = WrapSurface(**kwargs)
    except TypeError as exc:
        raise r.err(f"{w}: {exc}") from None
    return PathWrapSpec(name, method, rng, surface)


def _nested(v, where: str):
    if isinstance(v, list) and v and isinstance(v[0], list):
        return [_nested(x, where) for x in v]
    return _unnums(v, None, where)


@functools.lru_cache(maxsize=1)
def _parameter_kinds() -> dict:
    """numpy dtype kind of every MuscleParameters field ('f', 'b', 'U', 'O')."""
    from dataclasses import MISSING

    empty = MuscleParameters(**{f.name: [] for f in fields(MuscleParameters) if f.default is MISSING})
    return {f.name: getattr(empty, f.name).dtype.kind for f in fields(MuscleParameters)}


def _read_muscles(r: _Reader, items: list, cnames):
    known = {f.name for f in fields(MuscleParameters)} - {"names", "osim_class"}
    paths, names, classes, records = [], [], [], []
    for k, m in enumerate(items):
        name = r.get(m, "name", f"muscles[{k}]", str)
        w = f"muscle {name!r}"
        cls = r.get(m, "osim_class", w, str)
        params = r.get(m, "parameters", w, dict)
        unknown = sorted(set(params) - known)
        if unknown:
            raise r.err(f"{w}: unknown parameter(s) {', '.join(unknown)}")
        points = tuple(_read_point(r, p, w, cnames) for p in r.get(m, "path", w, list))
        if len(points) < 2:
            raise r.err(f"{w}: its path has {len(points)} point(s); at least 2 are needed")
        wraps = tuple(_read_wrap(r, x, w) for x in m.get("wraps", []))
        paths.append(MusclePathSpec(name, cls, points, wraps))
        names.append(name)
        classes.append(cls)
        records.append(params)
    if len(set(names)) != len(names):
        raise r.err("muscle names repeat")
    columns: dict = {"names": names, "osim_class": classes}
    kinds = _parameter_kinds()
    for fld in sorted(known):
        values = [rec.get(fld) for rec in records]
        if all(v is None for v in values):
            continue
        where = f"{r.path}: muscle parameter {fld!r}"
        kind = kinds[fld]
        if kind == "b":
            bad = [v for v in values if v is not None and not isinstance(v, bool)]
            if bad:
                raise ModelError(f"{where}: expected true or false, got {bad[0]!r}")
            columns[fld] = [bool(v) for v in values]
        elif kind == "O":
            columns[fld] = [None if v is None else (_unnums(r.get(v, "x", where, list), None, where),
                                                    _unnums(r.get(v, "y", where, list), None, where))
                            for v in values]
        elif kind in "US":
            columns[fld] = ["" if v is None else str(v) for v in values]
        else:
            columns[fld] = [np.nan if v is None else _unnum(v, where) for v in values]
    try:
        params = MuscleParameters(**columns)
    except (TypeError, ValueError) as exc:
        raise r.err(f"muscle parameters: {exc}") from None
    return paths, params
