"""OpenSim force-set XML files of actuators (e.g. ``gait2392_SO_Residual_Actuators.xml``) ->
:class:`~biomech.spec.forces.ActuatorSpec` (names, not model indices).

The ``<defaults>`` block of old force-set files holds templates and is ignored; disabled
actuators (``isDisabled`` true, ``appliesForce`` false) are skipped.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET

import numpy as np

from biomech.errors import DataError
from biomech.spec.forces import ACTUATOR_KINDS, ActuatorSpec


def _num(text, default, where):
    if text is None or not text.strip():
        return default
    try:  # float() reads inf, +inf, -Infinity, ... in any case
        return float(text)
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


def read_force_set(path) -> tuple:
    """The enabled actuators of an OpenSim force-set XML file, as ActuatorSpecs (in file order);
    DataError for a missing or malformed file, an unsupported type or no enabled actuator."""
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
        if e.tag not in ACTUATOR_KINDS:
            raise DataError(f"{where}: actuator type {e.tag} is not supported (supported: {', '.join(ACTUATOR_KINDS)})")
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
            return name

        if e.tag == "CoordinateActuator":
            out.append(ActuatorSpec(coordinate=(e.findtext("coordinate") or "").strip(), **common))
        elif e.tag == "PointActuator":
            d = _vec(e.findtext("direction"), where)
            out.append(ActuatorSpec(body=body("body"), point=_vec(e.findtext("point") or "0 0 0", where),
                                    point_is_global=_flag(e, "point_is_global", False),
                                    direction=d / np.linalg.norm(d),
                                    direction_is_global=_flag(e, "force_is_global", False), **common))
        else:
            d = _vec(e.findtext("axis"), where)
            out.append(ActuatorSpec(body=body("bodyA"), body_b=body("bodyB"), direction=d / np.linalg.norm(d),
                                    direction_is_global=_flag(e, "torque_is_global", True), **common))
    if not out:
        raise DataError(f"{fname}: no enabled actuators")
    return tuple(out)
