"""The non-muscle forces of an .osim file and its contact geometry, as plain specs.

Read from the model's ``ForceSet`` (muscles excluded: :mod:`biomech.io.osim_muscles` reads
them) and ``ContactGeometrySet``. Forces that are disabled (``appliesForce`` false, or the
OpenSim 3 ``isDisabled`` true) are skipped. A force type not listed in :data:`SUPPORTED_FORCES`
is recorded with a :class:`~biomech.errors.ModelError` message naming the file, the force, its type
and the supported ones; forward dynamics raises it, so that no force that would move the model is
silently dropped.

Units are OpenSim's file units; the forward layer converts (e.g. CoordinateLimitForce limits and
stiffnesses are per degree for rotational coordinates).
"""
from __future__ import annotations

import numpy as np

from biomech.errors import ModelError
from biomech.io.osim import OsimReader
from biomech.spec.transforms import rotation_body_fixed_xyz, transform
from biomech.io.osim_muscles import is_muscle
from biomech.spec.forces import (ActuatorSpec, ContactGeometrySpec, CoordinateLimitForceSpec, ForceSpecs,
                                 HuntCrossleyForceSpec, HuntCrossleyParameters, PointToPointSpringSpec,
                                 SmoothSphereHalfSpaceForceSpec, SpringGeneralizedForceSpec)

SUPPORTED_FORCES = ("CoordinateLimitForce", "SpringGeneralizedForce", "PointToPointSpring", "HuntCrossleyForce",
                    "SmoothSphereHalfSpaceForce", "CoordinateActuator", "PointActuator", "TorqueActuator")
SUPPORTED_GEOMETRY = ("ContactSphere", "ContactHalfSpace")


def _num(r: OsimReader, e, tag, default, who):
    text = e.findtext(tag)
    if text is None or not text.strip():
        return float(default)
    try:  # float() reads inf, +inf, -Infinity, ... in any case
        return float(text)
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
    """Every enabled non-muscle force of the model. A force that cannot be described (an
    unsupported type, a missing coordinate ...) is listed in ``errors`` with the
    :class:`~biomech.errors.ModelError` message it raises where it is used
    (:func:`biomech.spec.forces.checked_forces`)."""
    try:
        geometry, geometry_errors = read_contact_geometry(r), ()
    except ModelError as exc:
        geometry, geometry_errors = {}, (("ContactGeometrySet", str(exc)),)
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

    def one(e, name, who):
        if e.tag not in SUPPORTED_FORCES:
            raise r.err(f"{who}: force type {e.tag} is not supported by forward dynamics "
                        f"(supported: {', '.join(SUPPORTED_FORCES)}); remove it or set appliesForce false")
        if not _enabled(e):
            return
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

    errors = list(geometry_errors)
    for e in r.model.findall("ForceSet/objects/*"):
        if is_muscle(e):
            continue
        name = e.get("name", "")
        try:
            one(e, name, f"{e.tag} {name!r}")
        except ModelError as exc:  # kept with the spec: raised by the layer that needs this force
            errors.append((e.tag, str(exc)))
    controllers = tuple((c.tag, c.get("name", "")) for c in r.model.findall("ControllerSet/objects/*")
                        if _enabled(c) and (c.findtext("enabled") or "").strip().lower() != "false")
    return ForceSpecs(tuple(limit), tuple(springs), tuple(p2p), tuple(hc), tuple(smooth), tuple(acts), geometry,
                      tuple(errors), controllers)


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
