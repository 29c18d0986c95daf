"""Checks of options and data at the boundary, one place for every entry point.

The Python facade, every command-line command and the session manifests pass their option
values and their inputs through these functions, so the same input gets the same verdict
(and the same words) everywhere. Each check raises :class:`~biomech.errors.DataError` (or
:class:`~biomech.errors.ModelError` for a model) whose message names the option or the
file, the element, the value found and what was expected; it returns the value in its
canonical form (a float, a bool, ``None`` for "off").

The command line passes the flag (``"--lowpass"``) as ``name``, Python the keyword
(``"lowpass"``) and a manifest ``"<file>: trial 'x': lowpass_hz"``: the rest of the message
(:data:`EXPECT`) is the same.

This module is a leaf: it imports only :mod:`biomech.errors` and (in the array checks) numpy,
imported there: the command line's parser imports this module through :mod:`biomech.options`
and ``biomech --help`` must not pay for numpy.
"""
from __future__ import annotations

import math
from numbers import Real
from typing import TYPE_CHECKING

from biomech.errors import DataError, ModelError

if TYPE_CHECKING:
    import numpy as np

#: What each option must be, word for word the same in every entry point's message.
EXPECT = {
    "lowpass": "expected a cut-off frequency in Hz, finite and > 0 (none or left out: no filter)",
    "reserves": "expected an optimal force (N m or N), finite and >= 0 (0 or leave it out: no reserves)",
    "mass": "expected a body mass in kg, finite and > 0",
    "height": "expected a subject height in m, finite and > 0",
    "positive": "expected a finite number > 0",
    "nonnegative": "expected a finite number >= 0",
    "finite": "expected a finite number",
    "integer": "expected a whole number",
    "boolean": "expected true or false (a boolean, not a string or a number)",
    "time_window": "expected [t0, t1] in s, two finite numbers with t0 < t1",
    "string": "expected a string",
}

#: Magnitudes no lab data reaches: coordinates (rad or m), forces (N), points (m) and
#: torques (N m). A value beyond is a corrupt or mistyped file (1e300 passes a finite check
#: but turns every result into NaN or inf).
PLAUSIBLE = {"coordinate": 1e4, "force": 1e6, "point": 1e4, "torque": 1e6, "marker": 1e5, "time": 1e7}

#: Memory (bytes) that resampling a time column on its smallest step may take: a single
#: mistyped time stamp (1e6 s among 0.01 s steps) would otherwise need gigabytes per array.
RESAMPLE_BUDGET = 512 * 2 ** 20

#: |angle| beyond which a rotational column in radians almost surely holds degrees (2 pi).
DEGREES_LOOK = 2.0 * math.pi


def _numpy():
    import numpy  # deferred: see the module docstring (biomech --help without numpy)
    return numpy


def _refuse(name: str, value, what: str, cls=DataError):
    raise cls(f"{name} = {value!r}: {EXPECT.get(what, what)}")


def number(value, name: str, what: str = "finite") -> float:
    """``value`` as a finite float; strings, booleans and non-numbers refused."""
    if isinstance(value, bool) or not isinstance(value, Real):  # numpy's scalars are Reals
        _refuse(name, value, what)  # a string too: the command line converts its text first
    x = float(value)
    if not math.isfinite(x):
        _refuse(name, value, what)
    return x


def positive(value, name: str, what: str = "positive") -> float:
    """A finite float > 0."""
    x = number(value, name, what)
    if x <= 0:
        _refuse(name, value, what)
    return x


def nonnegative(value, name: str, what: str = "nonnegative") -> float:
    """A finite float >= 0."""
    x = number(value, name, what)
    if x < 0:
        _refuse(name, value, what)
    return x


def integer(value, name: str, minimum: int | None = None) -> int:
    """A whole number (>= ``minimum``)."""
    if isinstance(value, (bool, str)):
        _refuse(name, value, "integer")
    try:
        x = float(value)
    except (TypeError, ValueError):
        _refuse(name, value, "integer")
    if not math.isfinite(x) or x != int(x):
        _refuse(name, value, "integer")
    if minimum is not None and x < minimum:
        _refuse(name, value, f"expected a whole number >= {minimum}")
    return int(x)


def boolean(value, name: str) -> bool:
    """A real boolean: ``"no"``, ``"false"``, 0 and 1 are refused (a manifest string
    ``"no"`` would otherwise count as true)."""
    if isinstance(value, bool) or (type(value).__module__ == "numpy" and type(value).__name__ in ("bool", "bool_")):
        return bool(value)
    _refuse(name, value, "boolean")


def string(value, name: str) -> str:
    if not isinstance(value, str):
        _refuse(name, value, "string")
    return value


def lowpass(value, name: str = "lowpass", rate: float | None = None, where: str = "") -> float | None:
    """A low-pass cut-off in Hz, or None (no filter). 0, negative, NaN and inf are refused
    (0 Hz would filter everything away); with the data's sampling ``rate`` (Hz) a cut-off at
    or above the Nyquist frequency ``rate / 2`` is refused too."""
    if value is None:
        return None
    x = positive(value, name, "lowpass")
    if rate is not None and x >= 0.5 * rate:
        raise DataError(f"{where + ': ' if where else ''}{name} = {x:g} Hz is not below the Nyquist frequency "
                        f"{0.5 * rate:g} Hz of data sampled every {1.0 / rate:.6g} s; "
                        f"{EXPECT['lowpass']} and below {0.5 * rate:g} Hz")
    return x


def reserves(value, name: str = "reserves") -> float | None:
    """A reserve actuators' optimal force, or None (0 means none). Negative, NaN, inf refused."""
    if value is None:
        return None
    x = nonnegative(value, name, "reserves")
    return x or None


def time_window(value, name: str = "time_window") -> tuple[float, float]:
    """``[t0, t1]`` as two floats with t0 < t1."""
    if isinstance(value, (str, bytes)) or not hasattr(value, "__len__") or len(value) != 2:
        _refuse(name, value, "time_window")
    try:
        t0, t1 = (number(v, name, "time_window") for v in value)
    except DataError:
        _refuse(name, list(value), "time_window")
    if not t0 < t1:
        raise DataError(f"{name} = {list(value)!r}: t0 = {t0:g} s is not before t1 = {t1:g} s; "
                        f"{EXPECT['time_window']}")
    return t0, t1


def window_order(t0, t1, name: str = "t0, t1") -> None:
    """t0 before t1 when both are given (the message says which is which)."""
    if t0 is not None and t1 is not None and not float(t0) < float(t1):
        raise DataError(f"{name}: t0 = {float(t0):g} s is not before t1 = {float(t1):g} s; {EXPECT['time_window']}")


def time_column(t, where: str, minimum_rows: int = 2) -> np.ndarray:
    """A time column: finite, plausible, strictly increasing, at least ``minimum_rows`` rows."""
    np = _numpy()
    t = np.asarray(t, dtype=float).reshape(-1)
    if t.size < minimum_rows:
        raise DataError(f"{where}: {t.size} row(s) of data; at least {minimum_rows} time samples are needed")
    bad = np.flatnonzero(~np.isfinite(t) | (np.abs(t) > PLAUSIBLE["time"]))
    if bad.size:
        raise DataError(f"{where}: time value {t[bad[0]]!r} in row {bad[0] + 1} is not a finite time "
                        f"below {PLAUSIBLE['time']:g} s")
    steps = np.diff(t)
    if np.any(steps <= 0):
        k = int(np.flatnonzero(steps <= 0)[0])
        raise DataError(f"{where}: time must increase strictly; row {k + 2} has t = {t[k + 1]:.9g} s after "
                        f"t = {t[k]:.9g} s in row {k + 1}")
    return t


def window_inside(t, t0, t1, where: str) -> tuple[float, float]:
    """The window [t0, t1] (None: the data's ends), inside the data's time span."""
    np = _numpy()
    t = np.asarray(t, dtype=float)
    lo = float(t[0]) if t0 is None else number(t0, "t0")
    hi = float(t[-1]) if t1 is None else number(t1, "t1")
    if lo > hi:
        raise DataError(f"{where}: time window t0 = {lo:g} s is after t1 = {hi:g} s; {EXPECT['time_window']}")
    tol = 1e-9 * max(1.0, abs(float(t[-1])))
    if lo < t[0] - tol or hi > t[-1] + tol:
        raise DataError(f"{where}: time window [{lo:g}, {hi:g}] s lies outside the data [{t[0]:g}, {t[-1]:g}] s")
    return lo, hi


def plausible(data, labels, where: str, kind: str = "coordinate", allow_nan: bool = False) -> None:
    """Every value finite and below :data:`PLAUSIBLE` ``[kind]`` in magnitude; the message
    names the column and the row. ``data`` (n, m), ``labels`` m names. ``allow_nan``: NaN
    (a gap) passes, inf and huge values do not."""
    np = _numpy()
    a = np.asarray(data, dtype=float)
    if a.size == 0:
        return
    a2 = a.reshape(a.shape[0], -1)
    limit = PLAUSIBLE[kind]
    with np.errstate(invalid="ignore"):
        bad = (np.isinf(a2) if allow_nan else ~np.isfinite(a2)) | (np.abs(a2) > limit)
    if bad.any():
        row, col = (int(i) for i in np.argwhere(bad)[0])
        labels = list(labels)
        label = labels[col] if col < len(labels) else f"column {col + 1}"
        raise DataError(f"{where}: {label} = {float(a2[row, col])!r} in row {row + 1} ({int(bad.sum())} such value(s)): "
                        f"a {kind} value must be finite (no NaN or inf) and below {limit:g} in magnitude")


def degrees_looking(data, labels, where: str, stated: bool | None) -> list[str]:
    """Rotational columns (given, in radians) whose magnitude exceeds 2 pi: they hold degrees.

    ``stated``: the header's inDegrees (False: says radians) or None (says nothing). When the
    header says nothing this is an error with the fix; when it says radians the columns are
    returned for a loud warning (a subject may turn around more than once)."""
    np = _numpy()
    a = np.asarray(data, dtype=float)
    if a.size == 0:
        return []
    with np.errstate(invalid="ignore"):
        peak = np.nanmax(np.abs(a), axis=0, initial=0.0)
    cols = [lab for lab, p in zip(labels, peak) if p > DEGREES_LOOK]
    if cols and stated is None:
        raise DataError(f"{where}: the header has no inDegrees line and rotational column(s) "
                        f"{', '.join(cols[:8])}{' ...' if len(cols) > 8 else ''} exceed 2 pi, so they look like "
                        "degrees; add 'inDegrees=yes' above 'endheader' (or 'inDegrees=no' if they are radians)")
    return cols


def coordinate_columns(labels, coord_names, where: str, model: str, allow_extra: bool = False) -> None:
    """Columns of a coordinates file against a model's coordinates: a column that is no
    coordinate of the model is an error unless ``allow_extra`` (a file of another model
    would otherwise run with part of its motion ignored). ``labels`` already reduced to
    coordinate names (speeds left out)."""
    names = set(coord_names)
    extra = [lab for lab in labels if lab not in names]
    if extra and not allow_extra:
        raise DataError(f"{where}: column(s) {', '.join(extra[:12])}{' ...' if len(extra) > 12 else ''} are not "
                        f"coordinates of model {model}; is the file from another model? (allow_extra_columns = "
                        "true / --allow-extra-columns ignores them)")


def body_inertia(body: str, mass, com, inertia, where: str) -> None:
    """A body's inertial properties: finite mass > 0 (kg; 0 only with zero inertia), finite
    centre of mass, inertia (3, 3) finite, symmetric, positive semidefinite (kg m^2);
    ModelError naming the body."""
    np = _numpy()
    m = float(mass) if isinstance(mass, Real) and not isinstance(mass, bool) else float("nan")
    massless = m == 0 and np.all(np.asarray(inertia, dtype=float) == 0)  # a massless frame (allowed)
    if not math.isfinite(m) or m < 0 or (m == 0 and not massless):
        raise ModelError(f"{where}: body {body!r}: mass = {mass!r}: {EXPECT['mass']} (or 0 with zero inertia "
                         "for a massless frame)")
    c = np.asarray(com, dtype=float)
    if not np.all(np.isfinite(c)):
        raise ModelError(f"{where}: body {body!r}: mass_center = {c.tolist()!r}: expected finite values in m")
    if not massless:
        inertia_matrix(body, inertia, where)


def inertia_matrix(body: str, inertia, where: str) -> None:
    """A (3, 3) inertia: finite, symmetric, no negative principal moment (OpenSim models have
    bodies with zero moments, e.g. a toe about two axes, which Simbody accepts); ModelError
    naming the body."""
    np = _numpy()
    inertia_ = np.asarray(inertia, dtype=float)
    if inertia_.shape != (3, 3) or not np.all(np.isfinite(inertia_)):
        raise ModelError(f"{where}: body {body!r}: inertia {inertia_.tolist()!r}: expected a finite 3x3 matrix "
                         "in kg m^2")
    if not np.allclose(inertia_, inertia_.T, rtol=1e-9, atol=1e-12):
        raise ModelError(f"{where}: body {body!r}: inertia {inertia_.tolist()!r} is not symmetric")
    eig = np.linalg.eigvalsh(inertia_)
    if eig[0] < -1e-12 * max(1.0, float(np.abs(eig).max())):
        raise ModelError(f"{where}: body {body!r}: inertia (Ixx Iyy Izz = {np.diag(inertia_).tolist()!r}) has a "
                         f"negative principal moment ({eig[0]:.3g} kg m^2); expected a positive (semi)definite "
                         "inertia in kg m^2")


def unique_names(names, what: str, where: str, cls=ModelError) -> None:
    """No name twice (``what``: 'body', 'trial', ...)."""
    seen, dup = set(), []
    for n in names:
        if n in seen and n not in dup:
            dup.append(n)
        seen.add(n)
    if dup:
        raise cls(f"{where}: {what} name(s) {', '.join(map(repr, dup))} used more than once; "
                  f"each {what} needs its own name")


def resample_size(t0: float, t1: float, step: float, n_columns: int, where: str,
                  budget: int = RESAMPLE_BUDGET) -> int:
    """Samples of a uniform resampling of [t0, t1] at ``step``; DataError with the reason
    when the arrays would take more than ``budget`` bytes (8 bytes a value)."""
    n = (t1 - t0) / step + 1 if step > 0 else math.inf
    need = n * max(int(n_columns), 1) * 8
    if not math.isfinite(n) or need > budget:
        raise DataError(f"{where}: resampling [{t0:.9g}, {t1:.9g}] s at the smallest time step {step:.3g} s "
                        f"needs {n:.3g} samples per column ({need / 2 ** 20:.3g} MB), more than the "
                        f"{budget / 2 ** 20:.0f} MB allowed; check the time column for a mistyped or repeated "
                        "time stamp")
    return int(n)


def safe_name(value, name: str, where: str) -> str:
    """A name that becomes a folder or a file prefix inside a results folder: non-empty,
    no path separator, not absolute, no '..', not hidden."""
    if not isinstance(value, str):
        raise DataError(f"{where}: {name} = {value!r}: expected a string")
    if (not value.strip() or any(c in value for c in "/\\\0") or value.startswith(".")
            or value in ("..", ".") or (len(value) > 1 and value[1] == ":")):
        raise DataError(f"{where}: {name} = {value!r} cannot name a folder inside the results folder "
                        "(no '/', '\\', '..', leading '.' or drive)")
    return value
