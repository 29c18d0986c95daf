"""The options shared by the Python facade, the command line and the session manifests, defined
once: name, type, meaning and check.

Each :class:`Option` has its Python keyword (``name``), its command-line flag (``flag``, plus
deprecated aliases that still work and warn) and its manifest key (``key``, plus deprecated
aliases). :mod:`biomech.cli` builds its flags from these, :mod:`biomech.pipeline.config` its
keys and checks, and the solvers call the same checks, so one input gets one verdict
everywhere (tests/test_option_names.py walks all three and fails if one diverges).

This is a leaf module: it imports nothing of biomech but :mod:`biomech.errors`.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field
from typing import Callable

from biomech.errors import DataError


def check_lowpass(value, sample_rate: float | None = None, where: str = "lowpass") -> float | None:
    """The low-pass cut-off in Hz, checked: None means no filter; a number must be finite, > 0
    and, when the data's ``sample_rate`` (Hz) is known, below its Nyquist frequency. Anything
    else (0, a negative value, NaN, inf, a string, a boolean) is refused with a DataError."""
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise DataError(f"{where}: expected a cut-off frequency in Hz (a number > 0) or none, got {value!r}")
    value = float(value)
    if not math.isfinite(value) or value <= 0:
        raise DataError(f"{where}: the cut-off frequency must be a finite number of Hz > 0 (none: no filter), "
                        f"got {value!r}")
    if sample_rate is not None and math.isfinite(sample_rate) and value >= 0.5 * sample_rate:
        raise DataError(f"{where}: the cut-off {value:g} Hz is at or above the Nyquist frequency "
                        f"{0.5 * sample_rate:g} Hz of the data (sampled at {sample_rate:g} Hz)")
    return value


def require_object(value, what: str, tool: str):
    """Refuse a path where a solver takes an object (a Table, ExternalLoads, ...), naming the
    front door that reads files: the solvers in inverse/ and forward/ never read files."""
    import os
    if isinstance(value, (str, os.PathLike)):
        raise DataError(f"{what}: got the path {str(value)!r}; this solver takes the object it names "
                        f"(use {tool}, which reads files)")
    return value


def check_choice(value, choices, where: str):
    if value not in choices:
        raise DataError(f"{where}: expected one of {', '.join(map(str, choices))}, got {value!r}")
    return value


def check_bool(value, where: str) -> bool:
    if not isinstance(value, bool):
        raise DataError(f"{where}: expected true or false, got {value!r}")
    return value


def check_nonnegative(value, where: str) -> float | None:
    if value is None:
        return None
    if isinstance(value, bool) or not isinstance(value, (int, float)) or not math.isfinite(value) or value < 0:
        raise DataError(f"{where}: expected a finite number >= 0, got {value!r}")
    return float(value)


def check_positive_int(value, where: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int) or value < 1:
        raise DataError(f"{where}: expected a positive integer, got {value!r}")
    return value


#: static optimization's tendon formulations (the registry in biomech.inverse.muscle_redundancy)
TENDON_CHOICES = ("rigid", "fully-activated", "compliant")
PASSIVE_CHOICES = ("exclude", "include")
#: the same concept (the muscles' tendon model) where a tool offers other models than static
#: optimization's three: forward simulation ('native': each muscle's OpenSim class) and the
#: isolated MTU (biomech.muscle.simulate.TENDON_FORMULATIONS, checked by tests/test_option_names.py)
TENDON_CHOICES_BY_COMMAND = {
    "forward": ("native", "compliant", "rigid", "fully-activated"),
    "mtu-simulate": ("compliant", "fully-activated", "rigid", "damped"),
}


@dataclass(frozen=True)
class Option:
    """One option: ``name`` (Python keyword), ``flag`` (command line), ``key`` (manifest, None
    when manifests do not take it), ``type`` (float, int, bool, str), ``meaning`` (help text),
    ``choices``, deprecated ``flag_aliases`` / ``key_aliases``, ``check(value, where)`` and
    ``parse(text)`` (the command line's conversion, default ``type``)."""

    name: str
    flag: str
    key: str | None
    type: type
    meaning: str
    choices: tuple | None = None
    flag_aliases: tuple = ()
    key_aliases: tuple = ()
    check: Callable | None = field(default=None, compare=False)
    parse: Callable | None = field(default=None, compare=False)

    def validate(self, value, where: str | None = None):
        """The checked value (None passes when the option has no value)."""
        where = where or self.name
        if self.check is not None:
            return self.check(value, where)
        if value is not None and self.choices is not None:
            return check_choice(value, self.choices, where)
        return value

    def add_to(self, parser, *, default=None, help: str | None = None, choices=None, **kwargs):
        """Add this option's flag (and its deprecated aliases) to an argparse parser; ``choices``
        narrows or replaces the option's for one tool (see :data:`TENDON_CHOICES_BY_COMMAND`)."""
        text = help or self.meaning
        choices = self.choices if choices is None else tuple(choices)
        if self.type is bool:
            parser.add_argument(self.flag, dest=self.name, action="store_true", help=text, **kwargs)
            for alias in self.flag_aliases:
                parser.add_argument(alias, dest=self.name, action=_deprecated_action(self.flag, True), nargs=0,
                                    help=f"deprecated alias of {self.flag}")
            return
        parse = self.parse or self.type
        parser.add_argument(self.flag, dest=self.name, type=parse, default=default, choices=choices,
                            help=text, **kwargs)
        append = kwargs.get("action") == "append"
        alias_kwargs = {k: v for k, v in kwargs.items() if k not in ("action", "required")}
        for alias in self.flag_aliases:
            parser.add_argument(alias, dest=self.name, type=parse, choices=choices,
                                action=_deprecated_action(self.flag, append=append),
                                help=f"deprecated alias of {self.flag}", **alias_kwargs)


def _deprecated_action(preferred: str, store_true: bool = False, append: bool = False):
    """An argparse action class for a deprecated flag: it stores its value (appends, when the
    option collects a list) under the new option's name and warns, naming the new flag."""
    import argparse  # imported by the command line only; kept out of the leaf's import cost

    class Deprecated(argparse.Action):
        def __call__(self, parser, namespace, values, option_string=None):
            warnings.warn(f"{option_string} is deprecated: use {preferred}", DeprecationWarning, stacklevel=2)
            if store_true:
                values = True
            current = getattr(namespace, self.dest, None)
            if append:
                values = [*(current or []), values]
            setattr(namespace, self.dest, values)

    return Deprecated


def _lowpass(value, where):
    return check_lowpass(value, None, where)


def parse_lowpass(text: str) -> float | None:
    """--lowpass on the command line: a number of Hz, checked, or 'none' (no filter)."""
    import argparse  # the command line's module (this runs only when it parses)

    if text.strip().lower() in ("none", "off"):
        return None
    try:
        return check_lowpass(float(text), None, "--lowpass")
    except (ValueError, DataError) as exc:
        raise argparse.ArgumentTypeError(str(exc) if isinstance(exc, DataError) else
                                         f"expected a cut-off in Hz or 'none', got {text!r}") from None


def parse_nonnegative(text: str) -> float:
    import argparse  # see parse_lowpass

    try:
        return check_nonnegative(float(text), "value")
    except (ValueError, DataError):
        raise argparse.ArgumentTypeError(f"expected a finite number >= 0, got {text!r}") from None


#: every shared option, by its Python name
OPTIONS: dict[str, Option] = {o.name: o for o in (
    Option("lowpass", "--lowpass", "lowpass", float,
           "low-pass cut-off of the coordinates, Hz (3rd-order Butterworth forward and backward, as OpenSim; "
           "none: no filter; must be > 0 and below the data's Nyquist frequency)",
           key_aliases=("lowpass_hz",), check=_lowpass, parse=parse_lowpass),
    Option("simbody_compat", "--simbody-compat", "simbody_compat", bool,
           "reproduce Simbody's approximate velocity terms of coupled CustomJoints (walker knee), "
           "for OpenSim parity", flag_aliases=("--opensim-compat",), check=check_bool),
    Option("variant", "--variant", "variant", str,
           "a bundled model's variant, e.g. 'subject01' (default: the generic model)"),
    Option("tendon", "--tendon", "tendon", str,
           "static optimization's tendon: rigid (OpenSim), fully-activated or compliant",
           choices=TENDON_CHOICES, flag_aliases=("--formulation",), key_aliases=("formulations",)),
    Option("reserves", "--reserves", "reserves", float,
           "add a reserve actuator of this optimal force on every free coordinate (N m or N)",
           check=check_nonnegative, parse=parse_nonnegative),
    Option("passive", "--passive", "passive", str,
           "rigid tendon: passive fiber forces excluded (OpenSim) or included as known terms",
           choices=PASSIVE_CHOICES),
    Option("solver", "--solver", "solver", str, "QP solver (a qpsolvers backend: daqp, clarabel, ...)"),
    Option("substeps", "--substeps", None, int,
           "compliant tendon: tendon-dynamics sub-intervals per frame (2 for running)", check=check_positive_int),
    Option("actuators", "--actuators", "actuators", str, "OpenSim force-set .xml of reserve/residual actuators"),
    Option("external_loads", "--external-loads", "external_loads", str, "OpenSim ExternalLoads .xml (GRFs)"),
    Option("coordinates", "--coordinates", "coordinates", str, "coordinates .mot/.sto (an IK result)"),
)}


def option(name: str) -> Option:
    return OPTIONS[name]
