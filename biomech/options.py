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

import warnings
from dataclasses import dataclass, field
from typing import Callable

import biomech.validate as validate
from biomech.errors import DataError


def check_lowpass(value, sample_rate: float | None = None, where: str = "lowpass") -> float | None:
    """The low-pass cut-off in Hz, checked by :func:`biomech.validate.lowpass`: None means no
    filter; a number must be finite, > 0 and, when the data's ``sample_rate`` (Hz) is known,
    below its Nyquist frequency. Anything else (0, a negative value, NaN, inf, a string, a
    boolean) is refused with a DataError, in the same words everywhere."""
    return validate.lowpass(value, where, rate=sample_rate)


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
    return validate.boolean(value, where)


def check_nonnegative(value, where: str) -> float | None:
    if value is None:
        return None
    return validate.nonnegative(value, where)


def check_reserves(value, where: str) -> float | None:
    return validate.reserves(value, where)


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
    "track": ("native", "compliant", "rigid", "fully-activated"),  # its plant is the forward model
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


def _parse(check, text: str, flag: str):
    """A command-line value through ``check`` (the same words as Python's DataError), as
    argparse wants its errors."""
    import argparse  # the command line's module (this runs only when it parses)

    try:
        value = float(text)
    except ValueError:
        value = text
    try:
        return check(value, flag)
    except DataError as exc:
        raise argparse.ArgumentTypeError(str(exc)) from None


def parse_lowpass(text: str) -> float | None:
    """--lowpass on the command line: a number of Hz, checked, or 'none' (no filter)."""
    if text.strip().lower() in ("none", "off"):
        return None
    return _parse(validate.lowpass, text, "--lowpass")


def parse_nonnegative(text: str) -> float:
    return _parse(validate.nonnegative, text, "value")


def parse_reserves(text: str) -> float | None:
    return _parse(validate.reserves, text, "--reserves")


#: the steps a trial can run beyond inverse dynamics and events (which always run), in the order
#: they run: static optimization in each formulation, residual reduction (RRA), tracking (CMC)
STEP_CHOICES = ("static_optimization", "rra", "track")
#: the steps of a trial that does not say (the analysis before tracking existed)
DEFAULT_STEPS = ("static_optimization",)


def check_steps(value, where: str = "steps") -> tuple:
    """The trial's steps, checked: a list of names from :data:`STEP_CHOICES` (or one name);
    returned in the order they run, duplicates dropped. Anything else is a DataError naming
    ``where`` and the valid steps."""
    if isinstance(value, str):
        value = [value]
    if not isinstance(value, (list, tuple)) or not value or not all(isinstance(v, str) for v in value):
        raise DataError(f"{where}: steps must be a non-empty list of step names ({', '.join(STEP_CHOICES)}), "
                        f"got {value!r}")
    bad = [v for v in value if v not in STEP_CHOICES]
    if bad:
        raise DataError(f"{where}: steps: unknown step(s) {', '.join(map(repr, bad))} "
                        f"(valid: {', '.join(STEP_CHOICES)})")
    return tuple(s for s in STEP_CHOICES if s in value)


#: every shared option, by its Python name
OPTIONS: dict[str, Option] = {o.name: o for o in (
    Option("lowpass", "--lowpass", "lowpass", float,
           "low-pass cut-off of the coordinates, Hz (3rd-order Butterworth forward and backward, as OpenSim; "
           "none: no filter; must be > 0 and below the data's Nyquist frequency)",
           key_aliases=("lowpass_hz",), check=_lowpass, parse=parse_lowpass),
    Option("simbody_compat", "--simbody-compat", "simbody_compat", bool,
           "reproduce OpenSim's velocity terms for OpenSim parity: Simbody's approximation for coupled "
           "CustomJoints (walker knee), OpenSim's mobilizer speeds of Ball, Free, Ellipsoid, "
           "Scapulothoracic and ConstantCurvature joints", flag_aliases=("--opensim-compat",), check=check_bool),
    Option("variant", "--variant", "variant", str,
           "a bundled model's variant, e.g. 'subject01' (default: the generic model)"),
    Option("tendon", "--tendon", "tendon", str,
           "static optimization's tendon: rigid (OpenSim), fully-activated or compliant",
           choices=TENDON_CHOICES, flag_aliases=("--formulation",), key_aliases=("formulations",)),
    Option("reserves", "--reserves", "reserves", float,
           "add a reserve actuator of this optimal force on every free coordinate (N m or N)",
           check=check_reserves, parse=parse_reserves),
    Option("passive", "--passive", "passive", str,
           "rigid tendon: passive fiber forces excluded (OpenSim) or included as known terms",
           choices=PASSIVE_CHOICES),
    Option("solver", "--solver", "solver", str, "QP solver (a qpsolvers backend: daqp, clarabel, ...)"),
    Option("substeps", "--substeps", None, int,
           "compliant tendon: tendon-dynamics sub-intervals per frame (2 for running)", check=check_positive_int),
    Option("actuators", "--actuators", "actuators", str, "OpenSim force-set .xml of reserve/residual actuators"),
    Option("external_loads", "--external-loads", "external_loads", str, "OpenSim ExternalLoads .xml (GRFs)"),
    Option("coordinates", "--coordinates", "coordinates", str, "coordinates .mot/.sto (an IK result)"),
    Option("steps", "--steps", "steps", str,
           "the trial's steps after inverse dynamics: static_optimization, rra (residual reduction), track "
           "(computed muscle control; from RRA's adjusted model and kinematics when rra runs too) "
           "(default: static_optimization)", check=check_steps),
)}


def option(name: str) -> Option:
    return OPTIONS[name]
