"""The non-muscle forces of an .osim file and its contact geometry, as plain specs.

Read from the model's ``ForceSet`` (muscles excluded: :mod:`biomech.io.osim_muscles` reads
them) and ``ContactGeometrySet``. Forces that are disabled (``appliesForce`` false, or the
OpenSim 3 ``isDisabled`` true) are skipped. A force type not listed in :data:`SUPPORTED_FORCES`
is a :class:`~biomech.errors.ModelError` naming the file, the force, its type and the supported
ones, so that no force that would move the model is silently dropped.

Units are OpenSim's file units; the forward layer converts (e.g. CoordinateLimitForce limits and
stiffnesses are per degree for rotational coordinates).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from biomech.io.osim import OsimReader, rotation_body_fixed_xyz, transform
from biomech.io.osim_muscles import _is_muscle

SUPPORTED_FORCES = ("CoordinateLimitForce", "SpringGeneralizedForce", "PointToPointSpring", "HuntCrossleyForce",
                    "SmoothSphereHalfSpaceForce", "CoordinateActuator", "PointActuator", "TorqueActuator")
SUPPORTED_GEOMETRY = ("ContactSphere", "ContactHalfSpace")


@dataclass(frozen=True)
class CoordinateLimitForceSpec:
    """OpenSim CoordinateLimitForce; limits and transition in degrees (rotational) or m,
    stiffnesses per degree or per m, damping per degree/s or m/s."""

    name: str
    coordinate: str
    upper_stiffness: float
    upper_limit: float
    lower_stiffness: float
    lower_limit: float
    damping: float
    transition: float


@dataclass(frozen=True)
class SpringGeneralizedForceSpec:
    """OpenSim SpringGeneralizedForce: tau = -stiffness (q - rest_length) - viscosity qdot (SI)."""

    name: str
    coordinate: str
    stiffness: float
    rest_length: float
    viscosity: float


@dataclass(frozen=True)
class PointToPointSpringSpec:
    """OpenSim PointToPointSpring between a point of body1 and one of body2 (body frames, m)."""

    name: str
    body1: str
    body2: str
    point1: np.ndarray
    point2: np.ndarray
    stiffness: float
    rest_length: float


@dataclass(frozen=True)
class ContactGeometrySpec:
    """A ContactSphere (``radius`` m) or ContactHalfSpace (the solid occupies x > 0 of its
    frame), placed by ``X_body_geometry`` (4, 4) in ``body`` ('ground' for ground)."""

    name: str
    kind: str
    body: str
    X_body_geometry: np.ndarray
    radius: float = 0.0


@dataclass(frozen=True)
class HuntCrossleyParameters:
    geometry: tuple
    stiffness: float
    dissipation: float
    static_friction: float
    dynamic_friction: float
    viscous_friction: float


@dataclass(frozen=True)
class HuntCrossleyForceSpec:
    name: str
    parameters: tuple  # of HuntCrossleyParameters
    transition_velocity: float


@dataclass(frozen=True)
class SmoothSphereHalfSpaceForceSpec:
    name: str
    sphere: str
    half_space: str
    stiffness: float
    dissipation: float
    static_friction: float
    dynamic_friction: float
    viscous_friction: float
    transition_velocity: float
    constant_contact_force: float
    hertz_smoothing: float
    hunt_crossley_smoothing: float


@dataclass(frozen=True)
class ActuatorSpec:
    """CoordinateActuator, PointActuator or TorqueActuator of the model (force = control x
    optimal_force); fields as :class:`biomech.inverse.actuators.Actuator`, bodies by name."""

    name: str
    kind: str
    optimal_force: float
    min_control: float
    max_control: float
    coordinate: str = ""
    body: str = ""
    body_b: str = ""
    point: np.ndarray | None = None
    point_is_global: bool = False
    direction: np.ndarray | None = None
    direction_is_global: bool = True


@dataclass(frozen=True)
class ForceSpecs:
    """Everything :func:`read_forces` found."""

    limit_forces: tuple = ()
    springs: tuple = ()
    point_springs: tuple = ()
    hunt_crossley: tuple = ()
    smooth_contacts: tuple = ()
    actuators: tuple = ()
    geometry: dict = field(default_factory=dict)


def _num(r: OsimReader, e, tag, default, who):
    text = e.findtext(tag)
    if text is None or not text.strip():
        return float(default)
    t = text.strip().lower()
    if t in ("inf", "infinity", "+inf"):
        return np.inf
    if t in ("-inf", "-infinity"):
        return -np.inf
    try:
        return float(t)
    except ValueError:
        raise r.err(f"{who}: <{tag}> must be a number, got {text.strip()!r}") from None


def _enabled(e) -> bool:
    applies = (e.findtext("appliesForce") or "").strip().lower()
    disabled = (e.findtext("isDisabled") or "").strip().lower()
    return applies != "false" and disabled != "true"


def _ref(e, *tags) -> str:
    for t in tags:
        v = (e.findtext(t) or "").strip()
        if v:
            return v
    return ""


def _body_name(r: OsimReader, ref: str, owner: str, who: str) -> str:
    body, X = r.resolve_frame(ref, owner, who)
    if not np.allclose(X, np.eye(4)):
        raise r.err(f"{who}: offset frames for this force's bodies are not supported (frame {ref!r})")
    return body


def read_contact_geometry(r: OsimReader) -> dict:
    """Contact geometry by name (``ContactGeometrySet``)."""
    out = {}
    for g in r.model.findall("ContactGeometrySet/objects/*"):
        name = g.get("name", "")
        who = f"{g.tag} {name!r}"
        if g.tag not in SUPPORTED_GEOMETRY:
            raise r.err(f"{who}: contact geometry type {g.tag} is not supported "
                        f"(supported: {', '.join(SUPPORTED_GEOMETRY)})")
        ref = _ref(g, "socket_frame", "body_name")
        if not ref:
            raise r.err(f"{who}: missing <socket_frame>")
        body, X_frame = r.resolve_frame(ref, f"/contactgeometryset/{name}", who)
        loc = r._vec(g, "location", 3, default=(0, 0, 0), owner=who)
        ori = r._vec(g, "orientation", 3, default=(0, 0, 0), owner=who)
        X = X_frame @ transform(rotation_body_fixed_xyz(ori), loc)
        radius = 0.0
        if g.tag == "ContactSphere":
            radius = r._float(g, "radius", owner=who)
            if not radius > 0:
                raise r.err(f"{who}: <radius> must be positive, got {radius}")
        out[name] = ContactGeometrySpec(name, g.tag, body, X, radius)
    return out


def read_forces(r: OsimReader) -> ForceSpecs:
    """Every enabled non-muscle force of the model; ModelError for unsupported types."""
    geometry = read_contact_geometry(r)
    limit, springs, p2p, hc, smooth, acts = [], [], [], [], [], []
    coords = {c.get("name") for c in r.model.findall("JointSet/objects/*/coordinates/Coordinate")}

    def coord_of(e, who):
        c = _ref(e, "coordinate", "socket_coordinate").split("/")[-1]
        if c not in coords:
            raise r.err(f"{who}: coordinate {c!r} does not exist in the model")
        return c

    def geom(name, who, kind=None):
        if name not in geometry:
            raise r.err(f"{who}: contact geometry {name!r} is not in the ContactGeometrySet "
                        f"(has: {', '.join(geometry) or 'none'})")
        g = geometry[name]
        if kind is not None and g.kind != kind:
            raise r.err(f"{who}: {name!r} is a {g.kind}, expected a {kind}")
        return name

    for e in r.model.findall("ForceSet/objects/*"):
        if _is_muscle(e):
            continue
        name = e.get("name", "")
        who = f"{e.tag} {name!r}"
        if e.tag not in SUPPORTED_FORCES:
            raise r.err(f"{who}: force type {e.tag} is not supported by forward dynamics "
                        f"(supported: {', '.join(SUPPORTED_FORCES)}); remove it or set appliesForce false")
        if not _enabled(e):
            continue
        n = lambda tag, default: _num(r, e, tag, default, who)  # noqa: E731
        if e.tag == "CoordinateLimitForce":
            limit.append(CoordinateLimitForceSpec(name, coord_of(e, who), n("upper_stiffness", 1.0),
                                                  n("upper_limit", 0.0), n("lower_stiffness", 1.0),
                                                  n("lower_limit", 0.0), n("damping", 0.001), n("transition", 0.1)))
        elif e.tag == "SpringGeneralizedForce":
            springs.append(SpringGeneralizedForceSpec(name, coord_of(e, who), n("stiffness", 0.0),
                                                      n("rest_length", 0.0), n("viscosity", 0.0)))
        elif e.tag == "PointToPointSpring":
            owner = f"/forceset/{name}"
            b1 = _body_name(r, _ref(e, "socket_body1", "body1"), owner, who)
            b2 = _body_name(r, _ref(e, "socket_body2", "body2"), owner, who)
            p2p.append(PointToPointSpringSpec(name, b1, b2, r._vec(e, "point1", 3, default=(0, 0, 0), owner=who),
                                              r._vec(e, "point2", 3, default=(0, 0, 0), owner=who),
                                              n("stiffness", 1.0), n("rest_length", 0.0)))
        elif e.tag == "HuntCrossleyForce":
            params = []
            for cp in e.iter():
                if not cp.tag.endswith("ContactParameters") or cp.tag.endswith("ContactParametersSet"):
                    continue
                cwho = f"{who} contact parameters"
                names = tuple((cp.findtext("geometry") or "").split())
                for g in names:
                    geom(g, cwho)
                num = lambda tag: _num(r, cp, tag, 0.0, cwho)  # noqa: E731
                params.append(HuntCrossleyParameters(names, num("stiffness"), num("dissipation"),
                                                     num("static_friction"), num("dynamic_friction"),
                                                     num("viscous_friction")))
            hc.append(HuntCrossleyForceSpec(name, tuple(params), n("transition_velocity", 0.01)))
        elif e.tag == "SmoothSphereHalfSpaceForce":
            sph = _ref(e, "socket_sphere", "socket_contact_sphere").split("/")[-1]
            hs = _ref(e, "socket_half_space", "socket_contact_half_space").split("/")[-1]
            smooth.append(SmoothSphereHalfSpaceForceSpec(
                name, geom(sph, who, "ContactSphere"), geom(hs, who, "ContactHalfSpace"),
                n("stiffness", 1.0), n("dissipation", 0.0), n("static_friction", 0.0), n("dynamic_friction", 0.0),
                n("viscous_friction", 0.0), n("transition_velocity", 0.01), n("constant_contact_force", 1e-5),
                n("hertz_smoothing", 300.0), n("hunt_crossley_smoothing", 50.0)))
        else:
            acts.append(_actuator(r, e, name, who, coord_of))
    return ForceSpecs(tuple(limit), tuple(springs), tuple(p2p), tuple(hc), tuple(smooth), tuple(acts), geometry)


def _actuator(r: OsimReader, e, name, who, coord_of) -> ActuatorSpec:
    def num(tag, default):
        return _num(r, e, tag, default, who)

    def flag(tag, default):
        t = (e.findtext(tag) or "").strip().lower()
        return default if not t else t == "true"

    common = dict(name=name, kind=e.tag, optimal_force=num("optimal_force", 1.0),
                  min_control=num("min_control", -np.inf), max_control=num("max_control", np.inf))
    owner = f"/forceset/{name}"
    if e.tag == "CoordinateActuator":
        return ActuatorSpec(coordinate=coord_of(e, who), **common)
    if e.tag == "PointActuator":
        d = r._vec(e, "direction", 3, default=(1, 0, 0), owner=who)
        return ActuatorSpec(body=_body_name(r, _ref(e, "body", "socket_body"), owner, who),
                            point=r._vec(e, "point", 3, default=(0, 0, 0), owner=who),
                            point_is_global=flag("point_is_global", False), direction=d / np.linalg.norm(d),
                            direction_is_global=flag("force_is_global", False), **common)
    d = r._vec(e, "axis", 3, default=(1, 0, 0), owner=who)
    return ActuatorSpec(body=_body_name(r, _ref(e, "bodyA", "socket_bodyA"), owner, who),
                        body_b=_body_name(r, _ref(e, "bodyB", "socket_bodyB"), owner, who),
                        direction=d / np.linalg.norm(d), direction_is_global=flag("torque_is_global", True), **common)


def model_forces(model) -> ForceSpecs:
    """The forces of a model loaded from an .osim file (empty for other sources)."""
    reader = getattr(model.spec, "_reader", None)
    if reader is None:
        return ForceSpecs()
    controllers = [c for c in reader.model.findall("ControllerSet/objects/*")
                   if _enabled(c) and (c.findtext("enabled") or "").strip().lower() != "false"]
    if controllers:
        names = ", ".join(f"{c.tag} {c.get('name')!r}" for c in controllers)
        raise reader.err(f"the model's ControllerSet holds {names}; controllers inside the model are not "
                         "supported by forward dynamics: give the controls as a file instead")
    return read_forces(reader)
