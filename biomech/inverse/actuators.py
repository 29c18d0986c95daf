"""Non-muscle actuators (reserves, residuals): read from OpenSim force-set XML files, and
their generalized forces per unit control at each frame.

Semantics of OpenSim's classes (``OpenSim/Actuators``): every actuator's force is
``control * optimal_force``; a CoordinateActuator acts on its coordinate; a PointActuator
pushes ``direction`` (in ground if ``force_is_global``, else in the body) at ``point`` of
``body`` (in ground if ``point_is_global``, else in the body); a TorqueActuator applies
``axis`` (in ground if ``torque_is_global``, else in bodyA) as a torque on bodyA and its
opposite on bodyB. The ``<defaults>`` block of old force-set files holds templates and is
ignored; disabled actuators (``isDisabled`` true, ``appliesForce`` false) are skipped.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from biomech.errors import DataError

_KINDS = ("CoordinateActuator", "PointActuator", "TorqueActuator")


@dataclass(frozen=True)
class Actuator:
    name: str
    kind: str
    optimal_force: float
    min_control: float
    max_control: float
    coordinate: int = -1  # CoordinateActuator
    body: int = -1  # PointActuator body / TorqueActuator bodyA (model body index, -1 ground)
    body_b: int = -1  # TorqueActuator bodyB
    point: np.ndarray | None = None
    point_is_global: bool = False
    direction: np.ndarray | None = None  # PointActuator direction / TorqueActuator axis (unit)
    direction_is_global: bool = True


@dataclass(frozen=True)
class ActuatorSet:
    actuators: tuple

    @property
    def names(self) -> list[str]:
        return [a.name for a in self.actuators]

    @property
    def n(self) -> int:
        return len(self.actuators)

    @property
    def optimal_force(self) -> np.ndarray:
        return np.array([a.optimal_force for a in self.actuators], dtype=float)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([a.min_control for a in self.actuators], dtype=float),
                np.array([a.max_control for a in self.actuators], dtype=float))

    def __add__(self, other: "ActuatorSet") -> "ActuatorSet":
        return ActuatorSet(self.actuators + other.actuators)


def _num(text, default, where):
    if text is None or not text.strip():
        return default
    t = text.strip().lower()
    if t in ("inf", "infinity", "+infinity", "+inf"):
        return np.inf
    if t in ("-inf", "-infinity"):
        return -np.inf
    try:
        return float(t)
    except ValueError:
        raise DataError(f"{where}: expected a number, got {text.strip()!r}") from None


def _vec(text, where):
    try:
        v = np.array([float(x) for x in (text or "").split()])
    except ValueError:
        raise DataError(f"{where}: expected 3 numbers, got {text!r}") from None
    if v.size != 3:
        raise DataError(f"{where}: expected 3 numbers, got {v.size}")
    return v


def _flag(elem, tag, default):
    t = elem.findtext(tag)
    return default if t is None or not t.strip() else t.strip().lower() == "true"


def read_actuators(path, model) -> ActuatorSet:
    """Actuators of an OpenSim force-set XML file (e.g. ``gait2392_SO_Residual_Actuators.xml``),
    checked against ``model`` (coordinates and bodies must exist)."""
    fname = os.path.basename(str(path))
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise DataError(f"{path}: file not found") from None
    except ET.ParseError as exc:
        raise DataError(f"{path}: not a valid XML file ({exc})") from None
    fs = root.find(".//ForceSet")
    if fs is None:
        fs = root if root.tag == "ForceSet" else None
    if fs is None:
        raise DataError(f"{fname}: no <ForceSet> element")
    out = []
    objects = fs.find("objects")
    for e in (objects if objects is not None else []):
        where = f"{fname}: {e.tag} {e.get('name')!r}"
        if e.tag not in _KINDS:
            raise DataError(f"{where}: actuator type {e.tag} is not supported (supported: {', '.join(_KINDS)})")
        if _flag(e, "isDisabled", False) or not _flag(e, "appliesForce", True):
            continue
        common = dict(name=e.get("name", ""), kind=e.tag,
                      optimal_force=_num(e.findtext("optimal_force"), 1.0, where),
                      min_control=_num(e.findtext("min_control"), -np.inf, where),
                      max_control=_num(e.findtext("max_control"), np.inf, where))

        def body(tag):
            name = (e.findtext(tag) or e.findtext(f"socket_{tag}") or "").strip().split("/")[-1]
            if not name:
                raise DataError(f"{where}: missing <{tag}>")
            try:
                return model.body_index(name)
            except DataError:
                raise DataError(f"{where}: body {name!r} is not in model {model.name!r}") from None

        if e.tag == "CoordinateActuator":
            c = (e.findtext("coordinate") or "").strip()
            if c not in model.coord_names:
                raise DataError(f"{where}: coordinate {c!r} is not in model {model.name!r}")
            out.append(Actuator(coordinate=model.coord_index(c), **common))
        elif e.tag == "PointActuator":
            d = _vec(e.findtext("direction"), where)
            out.append(Actuator(body=body("body"), point=_vec(e.findtext("point") or "0 0 0", where),
                                point_is_global=_flag(e, "point_is_global", False),
                                direction=d / np.linalg.norm(d), direction_is_global=_flag(e, "force_is_global", False),
                                **common))
        else:
            d = _vec(e.findtext("axis"), where)
            out.append(Actuator(body=body("bodyA"), body_b=body("bodyB"), direction=d / np.linalg.norm(d),
                                direction_is_global=_flag(e, "torque_is_global", True), **common))
    if not out:
        raise DataError(f"{fname}: no enabled actuators")
    return ActuatorSet(tuple(out))


def reserve_actuators(model, optimal_force: float = 1.0, coordinates=None, bound: float = np.inf) -> ActuatorSet:
    """A CoordinateActuator ``reserve_<coord>`` on every (or each named) coordinate."""
    names = coordinates or [n for n, locked in zip(model.coord_names, model.coord_locked) if not locked]
    dependents = {c.dependent for c in model.couplers}
    return ActuatorSet(tuple(Actuator(f"reserve_{n}", "CoordinateActuator", float(optimal_force), -bound, bound,
                                      coordinate=model.coord_index(n)) for n in names if n not in dependents))


def actuator_generalized_forces(model, actuators: ActuatorSet, q: np.ndarray, data=None) -> np.ndarray:
    """(n, nq, na): generalized force of each actuator at unit control (times its optimal force)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n = q.shape[0]
    out = np.zeros((n, model.nq, actuators.n))
    d = data if data is not None else model.data()
    spatial = [k for k, a in enumerate(actuators.actuators) if a.kind != "CoordinateActuator"]
    for k, a in enumerate(actuators.actuators):
        if a.kind == "CoordinateActuator":
            out[:, a.coordinate, k] = a.optimal_force
    if not spatial:
        return out
    qp = model.cmap.q_pin(q)
    Jmap = model.cmap.jacobian(q)
    for i in range(n):
        pin.computeJointJacobians(model.pin, d, qp[i])
        pin.updateFramePlacements(model.pin, d)
        for k in spatial:
            a = actuators.actuators[k]
            tau = np.zeros(model.cmap.npin)
            for body, sign in ((a.body, 1.0), (a.body_b, -1.0)) if a.kind == "TorqueActuator" else ((a.body, 1.0),):
                if body < 0:
                    continue
                fid = int(model.body_frame_ids[body])
                X = d.oMf[fid]
                J = pin.getFrameJacobian(model.pin, d, fid, pin.LOCAL_WORLD_ALIGNED)  # at the body origin
                if a.kind == "PointActuator":
                    p = a.point if a.point_is_global else X.act(a.point)
                    f = a.direction if a.direction_is_global else X.rotation @ a.direction
                    Jp = J[:3] - pin.skew(p - X.translation) @ J[3:]
                    tau += Jp.T @ f
                else:
                    axis = a.direction if a.direction_is_global else d.oMf[int(model.body_frame_ids[a.body])].rotation @ a.direction
                    tau += sign * (J[3:].T @ axis)
            out[i, :, k] = a.optimal_force * (tau @ Jmap[i])
    return out


def model_actuators(model) -> ActuatorSet:
    """The enabled CoordinateActuators, PointActuators and TorqueActuators in the model's own
    ForceSet (an .osim model; empty for other sources). OpenSim's StaticOptimization with
    ``use_model_force_set = true`` optimizes their controls together with the muscles'."""
    from biomech.io.osim_forces import _actuator, _enabled, _ref

    r = getattr(model.spec, "_reader", None)
    if r is None:
        return ActuatorSet(())

    def coord_of(e, who):
        c = _ref(e, "coordinate", "socket_coordinate").split("/")[-1]
        if c not in model.coord_names:
            raise r.err(f"{who}: coordinate {c!r} is not in model {model.name!r}")
        return c

    out = []
    for e in r.model.findall("ForceSet/objects/*"):
        if e.tag not in _KINDS or not _enabled(e):
            continue
        name = e.get("name", "")
        out.append(actuator_from_spec(model, _actuator(r, e, name, f"{e.tag} {name!r}", coord_of)))
    return ActuatorSet(tuple(out))


def actuator_from_spec(model, s) -> Actuator:
    """An :class:`Actuator` of ``model`` from a parsed actuator spec (names resolved to the
    model's coordinate and body indices)."""
    kw = dict(name=s.name, kind=s.kind, optimal_force=s.optimal_force, min_control=s.min_control,
              max_control=s.max_control)
    if s.kind == "CoordinateActuator":
        return Actuator(coordinate=model.coord_index(s.coordinate), **kw)
    return Actuator(body=model.body_index(s.body) if s.body else -1,
                    body_b=model.body_index(s.body_b) if s.body_b else -1, point=s.point,
                    point_is_global=s.point_is_global, direction=s.direction,
                    direction_is_global=s.direction_is_global, **kw)
