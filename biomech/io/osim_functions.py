"""OpenSim function XML elements -> :mod:`biomech.spec.functions` objects."""
from __future__ import annotations

import xml.etree.ElementTree as ET

import numpy as np

from biomech.errors import ModelError
from biomech.spec.functions import (Constant, Function, Linear, Multiplier, NaturalCubicSpline, PiecewiseLinear,
                                    Polynomial, SimmSpline)

FUNCTION_TAGS = ("Constant", "LinearFunction", "PolynomialFunction", "SimmSpline",
                  "NaturalCubicSpline", "PiecewiseLinearFunction", "MultiplierFunction",
                  "GCVSpline", "PiecewiseConstantFunction", "StepFunction", "Sine",
                  "LinearFunction", "FunctionBasedPath", "MultivariatePolynomialFunction")


def _floats(text: str | None, where: str) -> np.ndarray:
    try:
        return np.array([float(t) for t in (text or "").split()])
    except ValueError as exc:
        raise ModelError(f"{where}: expected numbers, got {text!r}") from exc


def find_function_element(parent: ET.Element, prop: str = "function") -> ET.Element | None:
    """Return the function element stored under property ``prop`` of ``parent``.

    OpenSim writes a function property either as ``<SimmSpline name="function">`` or as
    ``<function><SimmSpline>...</SimmSpline></function>``; both forms are accepted.
    """
    for child in parent:
        if child.get("name") == prop and child.tag in FUNCTION_TAGS:
            return child
    wrapper = parent.find(prop)
    if wrapper is not None:
        for child in wrapper:
            if child.tag in FUNCTION_TAGS or child.tag[0].isupper():
                return child
    return None


def parse_function(elem: ET.Element, where: str) -> Function:
    """Build a :class:`Function` from an OpenSim function XML element.

    ``where`` names the file and owner for error messages.
    """
    tag = elem.tag
    label = f"{where}: {tag}"
    try:
        if tag == "Constant":
            return Constant(float((elem.findtext("value") or "0").strip()))
        if tag == "LinearFunction":
            c = _floats(elem.findtext("coefficients"), label)
            if c.size != 2:
                raise ModelError(f"{label}: expected 2 coefficients (slope intercept), got {c.size}")
            return Linear(float(c[0]), float(c[1]))
        if tag == "PolynomialFunction":
            c = _floats(elem.findtext("coefficients"), label)
            if c.size == 0:
                raise ModelError(f"{label}: no coefficients")
            return Polynomial(tuple(float(v) for v in c))
        if tag in ("SimmSpline", "NaturalCubicSpline", "PiecewiseLinearFunction"):
            x = _floats(elem.findtext("x"), label)
            y = _floats(elem.findtext("y"), label)
            if x.size != y.size or x.size < 1:
                raise ModelError(f"{label}: x has {x.size} values and y has {y.size}; expected equal, at least 1")
            if x.size == 1:  # OpenSim pads a single point to a constant two-point spline
                x, y = np.array([x[0], x[0] + 1.0]), np.array([y[0], y[0]])
            cls = {"SimmSpline": SimmSpline, "NaturalCubicSpline": NaturalCubicSpline,
                   "PiecewiseLinearFunction": PiecewiseLinear}[tag]
            return cls(x, y)
        if tag == "MultiplierFunction":
            inner = find_function_element(elem, "function")
            if inner is None:
                raise ModelError(f"{label}: no inner function")
            scale = float((elem.findtext("scale") or "1").strip())
            return Multiplier(parse_function(inner, where), scale)
    except ValueError as exc:
        raise ModelError(f"{label}: {exc}") from exc
    raise ModelError(f"{where}: function type {tag!r} is not supported "
                     "(supported: Constant, LinearFunction, PolynomialFunction, SimmSpline, "
                     "NaturalCubicSpline, PiecewiseLinearFunction, MultiplierFunction)")
