"""Muscle parameters from .osim muscle elements, and each OpenSim muscle class's defaults.

:class:`~biomech.spec.muscle_parameters.MuscleParameters` (the format-neutral description) holds
one numpy array of shape ``(nm,)`` per property. :func:`parse_muscle_properties` reads the XML elements of an OpenSim model's
muscles, applying each class's OpenSim 4.6 defaults where the file omits a property, and the
adjustments OpenSim itself makes when it finalizes a Millard2012EquilibriumMuscle (see
:func:`_millard_effective`), so the arrays describe the muscle OpenSim actually simulates.

Units: forces in N, lengths in m, angles in rad, ``max_contraction_velocity`` in optimal fiber
lengths per second, time constants in s.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import fields
from typing import Iterable, Sequence

import numpy as np

from biomech.errors import ModelError
from biomech.spec.muscle_parameters import (BOOL_FIELDS, FAMILY_OF_CLASS, OBJECT_FIELDS, PROPERTY_OF_FIELD,
                                            SPLINE_CURVES, STR_FIELDS, MuscleParameters)

__all__ = [
    "MuscleParameters",
    "parse_muscle_properties",
    "default_parameters",
    "with_curve_family",
    "FAMILY_OF_CLASS",
    "CLASS_DEFAULTS",
]

_ACOS_01 = math.acos(0.1)

# Muscle base class (OpenSim/Simulation/Model/Muscle.cpp + Actuator): defaults in OpenSim 4.6.
_BASE_DEFAULTS: dict[str, float | bool] = {
    "max_isometric_force": 1000.0,
    "optimal_fiber_length": 0.1,
    "tendon_slack_length": 0.2,
    "pennation_angle_at_optimal": 0.0,
    "max_contraction_velocity": 10.0,
    "min_control": 0.0,
    "max_control": 1.0,
    "optimal_force": 1.0,
    "ignore_tendon_compliance": False,
    "ignore_activation_dynamics": False,
}

# Class-specific defaults, checked against OpenSim 4.6 (``Object.newInstanceOfType(cls)`` and
# its property values). Keys are OpenSim property names.
CLASS_DEFAULTS: dict[str, dict[str, float | bool | str]] = {
    "Thelen2003Muscle": {
        "min_control": 0.01,  # constructProperties: setMinControl(minimum_activation default)
        "default_activation": 0.05,
        "FmaxTendonStrain": 0.04,
        "FmaxMuscleStrain": 0.6,
        "KshapeActive": 0.45,
        "KshapePassive": 5.0,
        "Af": 0.25,
        "Flen": 1.4,
        "fv_linear_extrap_threshold": 0.95,
        "maximum_pennation_angle": _ACOS_01,
        "activation_time_constant": 0.015,
        "deactivation_time_constant": 0.050,
        "minimum_activation": 0.01,
    },
    "Thelen2003Muscle_Deprecated": {
        "activation_time_constant": 0.01,
        "deactivation_time_constant": 0.04,
        "Vmax": 10.0,
        "Vmax0": 5.0,
        "FmaxTendonStrain": 0.033,
        "FmaxMuscleStrain": 0.6,
        "KshapeActive": 0.5,
        "KshapePassive": 4.0,
        "damping": 0.05,
        "Af": 0.3,
        "Flen": 1.8,
        "minimum_activation": 0.0,
    },
    "Millard2012EquilibriumMuscle": {
        "min_control": 0.01,
        "fiber_damping": 0.1,
        "default_activation": 0.05,
        "activation_time_constant": 0.010,
        "deactivation_time_constant": 0.040,
        "minimum_activation": 0.01,
        "maximum_pennation_angle": _ACOS_01,
    },
    "DeGrooteFregly2016Muscle": {
        "activation_time_constant": 0.015,
        "deactivation_time_constant": 0.060,
        "default_activation": 0.5,
        "default_normalized_tendon_force": 0.5,
        "active_force_width_scale": 1.0,
        "fiber_damping": 0.0,
        "passive_fiber_strain_at_one_norm_force": 0.6,
        "tendon_strain_at_one_norm_force": 0.049,
        "ignore_passive_fiber_force": False,
        "tendon_compliance_dynamics_mode": "explicit",
        "activation_dynamics_smoothing": 0.1,
        "minimum_activation": 0.0,
    },
    "Schutte1993Muscle_Deprecated": {
        "time_scale": 0.1, "activation1": 7.667, "activation2": 1.45985, "damping": 0.1,
    },
    "Delp1990Muscle_Deprecated": {
        "time_scale": 0.1, "activation1": 7.667, "activation2": 1.45985, "mass": 0.00287,
    },
}
CLASS_DEFAULTS["Schutte1993Muscle"] = dict(CLASS_DEFAULTS["Schutte1993Muscle_Deprecated"])
CLASS_DEFAULTS["Delp1990Muscle"] = dict(CLASS_DEFAULTS["Delp1990Muscle_Deprecated"])

# Millard's nested curve objects: (child element tag, property, MuscleParameters field, default).
# A default of None means an optional property whose value OpenSim computes (see below).
_MILLARD_CURVES: dict[str, list[tuple[str, str, float | None]]] = {
    "ActiveForceLengthCurve": [
        ("min_norm_active_fiber_length", "afl_min_norm_active_fiber_length", 0.4441),
        ("transition_norm_fiber_length", "afl_transition_norm_fiber_length", 0.73),
        ("max_norm_active_fiber_length", "afl_max_norm_active_fiber_length", 1.8123),
        ("shallow_ascending_slope", "afl_shallow_ascending_slope", 0.8616),
        ("minimum_value", "afl_minimum_value", 0.1),
    ],
    "ForceVelocityCurve": [
        ("concentric_slope_at_vmax", "fv_concentric_slope_at_vmax", 0.0),
        ("concentric_slope_near_vmax", "fv_concentric_slope_near_vmax", 0.25),
        ("isometric_slope", "fv_isometric_slope", 5.0),
        ("eccentric_slope_at_vmax", "fv_eccentric_slope_at_vmax", 0.0),
        ("eccentric_slope_near_vmax", "fv_eccentric_slope_near_vmax", 0.15),
        ("max_eccentric_velocity_force_multiplier", "fv_max_eccentric_velocity_force_multiplier", 1.4),
        ("concentric_curviness", "fv_concentric_curviness", 0.6),
        ("eccentric_curviness", "fv_eccentric_curviness", 0.9),
    ],
    "FiberForceLengthCurve": [
        ("strain_at_zero_force", "fpe_strain_at_zero_force", 0.0),
        ("strain_at_one_norm_force", "fpe_strain_at_one_norm_force", 0.7),
        ("stiffness_at_low_force", "fpe_stiffness_at_low_force", None),
        ("stiffness_at_one_norm_force", "fpe_stiffness_at_one_norm_force", None),
        ("curviness", "fpe_curviness", None),
    ],
    "TendonForceLengthCurve": [
        ("strain_at_one_norm_force", "fse_strain_at_one_norm_force", 0.049),
        ("stiffness_at_one_norm_force", "fse_stiffness_at_one_norm_force", None),
        ("norm_force_at_toe_end", "fse_norm_force_at_toe_end", None),
        ("curviness", "fse_curviness", None),
    ],
}

def _fail(source: str, muscle: str, what: str) -> ModelError:
    return ModelError(f"{source}: muscle {muscle!r}: {what}")


def _child(elem: ET.Element, tag: str) -> ET.Element | None:
    for c in elem:
        if c.tag == tag:
            return c
    return None


def _text(elem: ET.Element | None) -> str | None:
    if elem is None or elem.text is None:
        return None
    t = elem.text.strip()
    return t if t else None


def _as_float(text: str, source: str, muscle: str, prop: str) -> float:
    try:
        value = float(text)
    except ValueError:
        raise _fail(source, muscle, f"property <{prop}> is {text!r}, expected a number") from None
    if not math.isfinite(value):
        raise _fail(source, muscle, f"property <{prop}> is {text!r}, expected a finite number")
    return value


def _as_bool(text: str, source: str, muscle: str, prop: str) -> bool:
    t = text.lower()
    if t in ("true", "1"):
        return True
    if t in ("false", "0"):
        return False
    raise _fail(source, muscle, f"property <{prop}> is {text!r}, expected true or false")


def _read_function(elem: ET.Element, source: str, muscle: str, prop: str):
    """(x, y) arrays of a nested OpenSim Function (SimmSpline, NaturalCubicSpline, ...)."""
    funcs = [c for c in elem]
    if not funcs:
        return None
    fn = funcs[0]
    xs, ys = _text(_child(fn, "x")), _text(_child(fn, "y"))
    if xs is None or ys is None:
        raise _fail(source, muscle, f"<{prop}> holds a <{fn.tag}> without <x> and <y> values")
    try:
        x = np.array([float(v) for v in xs.split()])
        y = np.array([float(v) for v in ys.split()])
    except ValueError:
        raise _fail(source, muscle, f"<{prop}>/<{fn.tag}> has non-numeric x or y") from None
    if len(x) != len(y) or len(x) < 2:
        raise _fail(source, muscle, f"<{prop}>/<{fn.tag}> needs as many x as y values (>= 2)")
    return (x, y)


def _millard_effective(rec: dict, source: str, name: str) -> None:
    """Apply what Millard2012EquilibriumMuscle::extendFinalizeFromProperties does (OpenSim 4.x).

    - ``fiber_damping`` below 0.001 is set to 0 and the classic (undamped) model is used.
    - Compliant tendon without damping: ActiveForceLengthCurve minimum_value raised to >= 0.1;
      ForceVelocityCurve slopes at vmax raised to >= half the slopes near vmax.
    - Otherwise (damped, or rigid tendon): minimum_value set to 0 if positive and the slopes at
      vmax set to 0 if positive.
    - Empty optional curve properties take the values OpenSim computes:
      FiberForceLengthCurve stiffness_at_one_norm_force = 2/(e1 - e0), stiffness_at_low_force =
      0.2, curviness = 0.75; TendonForceLengthCurve stiffness_at_one_norm_force = 1.375/e0,
      norm_force_at_toe_end = 2/3, curviness = 0.5 (FiberForceLengthCurve.cpp,
      TendonForceLengthCurve.cpp, ensureCurveUpToDate).
    """
    use_damping = rec["fiber_damping"] >= 0.001
    if not use_damping:
        rec["fiber_damping"] = 0.0
    rec["use_fiber_damping"] = use_damping
    if not rec["ignore_tendon_compliance"] and not use_damping:
        rec["afl_minimum_value"] = max(rec["afl_minimum_value"], 0.1)
        rec["fv_concentric_slope_at_vmax"] = max(rec["fv_concentric_slope_at_vmax"],
                                                 0.5 * rec["fv_concentric_slope_near_vmax"])
        rec["fv_eccentric_slope_at_vmax"] = max(rec["fv_eccentric_slope_at_vmax"],
                                                0.5 * rec["fv_eccentric_slope_near_vmax"])
        if rec["minimum_activation"] < 0.01:
            raise _fail(source, name, "minimum_activation below 0.01 is not allowed with an "
                        "undamped compliant Millard muscle (OpenSim throws here too)")
    else:
        for key in ("afl_minimum_value", "fv_concentric_slope_at_vmax", "fv_eccentric_slope_at_vmax"):
            if rec[key] > 0:
                rec[key] = 0.0
        rec["minimum_activation"] = min(max(rec["minimum_activation"], 0.0), 1.0)

    for group, opt, compute in (
        ("FiberForceLengthCurve",
         ("fpe_stiffness_at_low_force", "fpe_stiffness_at_one_norm_force", "fpe_curviness"),
         lambda r: (0.2, 2.0 / (r["fpe_strain_at_one_norm_force"] - r["fpe_strain_at_zero_force"]),
                    0.75)),
        ("TendonForceLengthCurve",
         ("fse_stiffness_at_one_norm_force", "fse_norm_force_at_toe_end", "fse_curviness"),
         lambda r: (1.375 / r["fse_strain_at_one_norm_force"], 2.0 / 3.0, 0.5)),
    ):
        given = [rec[k] is not None for k in opt]
        if all(given):
            continue
        if any(given):
            raise _fail(source, name, f"<{group}>: the optional properties "
                        f"{', '.join(k.split('_', 1)[1] for k in opt)} must be all set or all empty")
        for k, v in zip(opt, compute(rec)):
            rec[k] = v


def _parse_one(elem: ET.Element, source: str) -> dict:
    cls = elem.tag
    name = elem.get("name")
    if not name:
        raise ModelError(f"{source}: a <{cls}> muscle has no name attribute")
    family = FAMILY_OF_CLASS.get(cls, "unknown")
    defaults: dict = dict(_BASE_DEFAULTS)
    defaults.update(CLASS_DEFAULTS.get(cls, {}))

    children = {c.tag: c for c in elem}
    # OpenSim 3.x Millard files keep the time constants in a nested activation model.
    act_model = children.get("MuscleFirstOrderActivationDynamicModel")

    def read(prop: str, kind: type = float):
        text = _text(children.get(prop))
        if text is None and act_model is not None and prop in (
                "activation_time_constant", "deactivation_time_constant", "minimum_activation"):
            text = _text(_child(act_model, prop))
        if text is None:
            return defaults.get(prop)
        if kind is bool:
            return _as_bool(text, source, name, prop)
        if kind is str:
            return text
        return _as_float(text, source, name, prop)

    rec: dict = {"names": name, "osim_class": cls, "family": family}
    for fld, prop in (("max_isometric_force", None), ("optimal_fiber_length", None),
                      ("tendon_slack_length", None), ("pennation_at_optimal", None),
                      ("max_contraction_velocity", None), ("min_control", None),
                      ("max_control", None), ("optimal_force", None)):
        rec[fld] = read(PROPERTY_OF_FIELD.get(fld, fld))
    for fld in ("ignore_tendon_compliance", "ignore_activation_dynamics"):
        rec[fld] = read(fld, bool)
    applies = _text(children.get("appliesForce"))
    disabled = _text(children.get("isDisabled"))
    if applies is not None:
        rec["applies_force"] = _as_bool(applies, source, name, "appliesForce")
    elif disabled is not None:
        rec["applies_force"] = not _as_bool(disabled, source, name, "isDisabled")
    else:
        rec["applies_force"] = True

    float_props = ["default_activation", "activation_time_constant", "deactivation_time_constant",
                   "minimum_activation", "activation_dynamics_smoothing", "maximum_pennation_angle",
                   "FmaxTendonStrain", "FmaxMuscleStrain", "KshapeActive", "KshapePassive", "Af",
                   "Flen", "fv_linear_extrap_threshold", "Vmax", "Vmax0", "damping",
                   "active_force_width_scale", "passive_fiber_strain_at_one_norm_force",
                   "tendon_strain_at_one_norm_force", "default_normalized_tendon_force",
                   "fiber_damping", "time_scale", "activation1", "activation2", "mass"]
    for prop in float_props:
        if prop in defaults or prop in children:
            value = read(prop)
            rec[prop] = np.nan if value is None else value
    if family == "degroote2016":
        rec["ignore_passive_fiber_force"] = read("ignore_passive_fiber_force", bool)
        mode = read("tendon_compliance_dynamics_mode", str)
        if mode not in ("explicit", "implicit"):
            raise _fail(source, name, f"<tendon_compliance_dynamics_mode> is {mode!r}, expected "
                        "'explicit' or 'implicit'")
        rec["tendon_compliance_dynamics_mode"] = mode
    if family in ("schutte1993", "delp1990"):
        for prop in SPLINE_CURVES:
            c = children.get(prop)
            rec[prop] = None if c is None else _read_function(c, source, name, prop)

    if cls == "Millard2012EquilibriumMuscle":
        for group, props in _MILLARD_CURVES.items():
            sub = children.get(group)
            for prop, fld, default in props:
                text = _text(_child(sub, prop)) if sub is not None else None
                rec[fld] = default if text is None else _as_float(text, source, name, f"{group}/{prop}")
        _millard_effective(rec, source, name)

    _check(rec, source, name)
    return rec


def _check(rec: dict, source: str, name: str) -> None:
    for prop in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                 "max_contraction_velocity"):
        if not rec[prop] > 0:
            raise _fail(source, name, f"{prop} = {rec[prop]!r}, expected > 0")
    if not 0 <= rec["pennation_at_optimal"] < math.pi / 2:
        raise _fail(source, name, f"pennation_angle_at_optimal = {rec['pennation_at_optimal']!r} "
                    "rad, expected in [0, pi/2)")
    fam = rec["family"]
    if fam == "thelen2003":
        if not rec["Flen"] > 1:
            raise _fail(source, name, f"Flen = {rec['Flen']}, expected > 1")
        if not rec["fv_linear_extrap_threshold"] > 1 / rec["Flen"]:
            raise _fail(source, name, "fv_linear_extrap_threshold must exceed 1/Flen")
        for p in ("FmaxTendonStrain", "FmaxMuscleStrain", "KshapeActive", "KshapePassive", "Af"):
            if not rec[p] > 0:
                raise _fail(source, name, f"{p} = {rec[p]}, expected > 0")
        if rec["minimum_activation"] < 0.01:
            raise _fail(source, name, "minimum_activation below 0.01 (OpenSim rejects it)")
    if fam == "degroote2016":
        if rec["active_force_width_scale"] < 1:
            raise _fail(source, name, "active_force_width_scale must be >= 1")
        for p in ("passive_fiber_strain_at_one_norm_force", "tendon_strain_at_one_norm_force"):
            if not rec[p] > 0:
                raise _fail(source, name, f"{p} = {rec[p]}, expected > 0")
        if rec["fiber_damping"] < 0:
            raise _fail(source, name, "fiber_damping must be >= 0")


def _records_to_parameters(records: list[dict]) -> MuscleParameters:
    columns: dict[str, list] = {f.name: [] for f in fields(MuscleParameters)}
    for rec in records:
        for key in columns:
            value = rec.get(key)
            if value is None:
                if key in BOOL_FIELDS:
                    value = False
                elif key in STR_FIELDS:
                    value = ""
                elif key not in OBJECT_FIELDS:
                    value = np.nan
            columns[key].append(value)
    return MuscleParameters(**columns)


def parse_muscle_properties(elements: Iterable[ET.Element], source: str) -> MuscleParameters:
    """Read the properties of OpenSim muscle elements into a :class:`MuscleParameters`.

    Parameters
    ----------
    elements
        The whole XML elements of the muscles (e.g. ``<Thelen2003Muscle name="...">``), in model
        order. Non-muscle actuators must not be passed.
    source
        File name used in error messages.

    Every property the file omits takes the default of the element's OpenSim 4.6 class (e.g.
    Thelen2003Muscle: KshapeActive 0.45, Flen 1.4; Thelen2003Muscle_Deprecated: 0.5, 1.8).
    Unknown classes get the Muscle base-class properties and family 'unknown'.

    Raises
    ------
    ModelError
        A property is not a number, is out of its valid range, or a muscle has no name; the
        message names the file, the muscle and the property.
    """
    records = [_parse_one(e, source) for e in elements]
    names = [r["names"] for r in records]
    if len(set(names)) != len(names):
        dup = sorted({n for n in names if names.count(n) > 1})
        raise ModelError(f"{source}: duplicate muscle names {dup}")
    return _records_to_parameters(records)


def _field_of(key: str) -> str:
    """MuscleParameters field for an OpenSim property name (``pennation_angle_at_optimal``,
    ``ActiveForceLengthCurve_minimum_value`` ...) or a field name."""
    inverse = {v: k for k, v in PROPERTY_OF_FIELD.items()}
    if key in inverse:
        return inverse[key]
    for group, props in _MILLARD_CURVES.items():
        if key.startswith(group + "_"):
            prop = key[len(group) + 1:]
            for name, fld, _ in props:
                if name == prop:
                    return fld
            raise TypeError(f"{group} has no property {prop!r}")
    return key


def default_parameters(osim_class: str, names: Sequence[str] | int = 1,
                       **overrides) -> MuscleParameters:
    """Muscles of one OpenSim class with that class's defaults (handy for tests and scripts).

    ``names`` is a list of names or a count; ``overrides`` are property values (scalars or
    arrays of length nm) given with MuscleParameters field names or OpenSim property names
    (``pennation_angle_at_optimal``; Millard curve properties as ``afl_minimum_value`` or
    ``ActiveForceLengthCurve_minimum_value``). The Millard finalize adjustments are applied
    after the overrides.
    """
    if isinstance(names, int):
        names = [f"muscle{i}" for i in range(names)]
    overrides = {_field_of(k): v for k, v in overrides.items()}
    records = []
    for i, nm in enumerate(names):
        e = ET.Element(osim_class, name=nm)
        rec = _parse_one(e, "<default_parameters>")
        for key, value in overrides.items():
            v = value[i] if np.ndim(value) > 0 else value
            rec[key] = v
        if osim_class == "Millard2012EquilibriumMuscle":
            # recompute the dependent optional curve values unless given explicitly
            for k in ("fpe_stiffness_at_low_force", "fpe_stiffness_at_one_norm_force", "fpe_curviness",
                      "fse_stiffness_at_one_norm_force", "fse_norm_force_at_toe_end", "fse_curviness"):
                if k not in overrides:
                    rec[k] = None
            if "fv_concentric_slope_at_vmax" not in overrides:
                rec["fv_concentric_slope_at_vmax"] = 0.0
            if "fv_eccentric_slope_at_vmax" not in overrides:
                rec["fv_eccentric_slope_at_vmax"] = 0.0
            if "afl_minimum_value" not in overrides:
                rec["afl_minimum_value"] = 0.1
            _millard_effective(rec, "<default_parameters>", nm)
        _check(rec, "<default_parameters>", nm)
        records.append(rec)
    return _records_to_parameters(records)


_CURVE_FIELDS = {
    "thelen2003": ("FmaxTendonStrain", "FmaxMuscleStrain", "KshapeActive", "KshapePassive", "Af",
                   "Flen", "fv_linear_extrap_threshold"),
    "degroote2016": ("active_force_width_scale", "passive_fiber_strain_at_one_norm_force",
                     "tendon_strain_at_one_norm_force"),
    "millard2012": tuple(fld for props in _MILLARD_CURVES.values() for _, fld, _ in props),
}
_CLASS_OF_FAMILY = {"degroote2016": "DeGrooteFregly2016Muscle", "thelen2003": "Thelen2003Muscle",
                    "millard2012": "Millard2012EquilibriumMuscle"}


def with_curve_family(p: MuscleParameters, family: str) -> MuscleParameters:
    """Fill the curve properties a family needs where a muscle lacks them (NaN), so that any
    muscle can be evaluated with any curve family (the curve family is a free choice).

    Only curve properties are filled (geometry, activation and damping are left alone).
    Mappings follow OpenSim's ``DeGrooteFregly2016Muscle::replaceMuscles`` where it has one:
    passive fiber strain at one normalized force <- Thelen FmaxMuscleStrain or Millard
    FiberForceLengthCurve strain_at_one_norm_force; tendon strain at one normalized force <-
    Thelen FmaxTendonStrain or Millard TendonForceLengthCurve strain_at_one_norm_force. The
    same correspondences are used for the Thelen and Millard targets. Every other missing curve
    property takes the target class's default (Millard: with OpenSim's adjustments for the
    muscle's damping and tendon compliance). Existing values are kept. zajac1989 and 'native'
    need nothing.
    """
    if family in ("zajac1989", "native"):
        return p
    cls = _CLASS_OF_FAMILY.get(family)
    if cls is None:
        raise ModelError(f"with_curve_family: unknown curve family {family!r}")
    passive = np.where(np.isfinite(p.FmaxMuscleStrain), p.FmaxMuscleStrain,
                       np.where(np.isfinite(p.fpe_strain_at_one_norm_force),
                                p.fpe_strain_at_one_norm_force,
                                p.passive_fiber_strain_at_one_norm_force))
    tendon = np.where(np.isfinite(p.FmaxTendonStrain), p.FmaxTendonStrain,
                      np.where(np.isfinite(p.fse_strain_at_one_norm_force),
                               p.fse_strain_at_one_norm_force, p.tendon_strain_at_one_norm_force))
    mapped = {"degroote2016": {"passive_fiber_strain_at_one_norm_force": passive,
                               "tendon_strain_at_one_norm_force": tendon},
              "thelen2003": {"FmaxMuscleStrain": passive, "FmaxTendonStrain": tendon},
              "millard2012": {"fpe_strain_at_one_norm_force": passive,
                              "fse_strain_at_one_norm_force": tendon}}[family]
    records = []
    for i in range(p.n_muscles):
        over = {k: float(v[i]) for k, v in mapped.items() if np.isfinite(v[i])}
        if family == "millard2012":
            over["fiber_damping"] = float(np.nan_to_num(p.fiber_damping[i]))
            over["ignore_tendon_compliance"] = bool(p.ignore_tendon_compliance[i])
        records.append(default_parameters(cls, [str(p.names[i])], **over))
    target = MuscleParameters.concatenate(records)
    changes = {f: np.where(np.isfinite(getattr(p, f)), getattr(p, f), getattr(target, f))
               for f in _CURVE_FIELDS[family]}
    return p.replace(**changes)
