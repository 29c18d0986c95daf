"""A lab session: subjects (model, mass) and their trials, from a TOML manifest.

::

    schema_version = 1
    name = "lab-2024-05-01"
    results = "results/lab-2024-05-01"      # optional; relative to this file

    [defaults]                              # any trial key (biomech.pipeline.config.TRIAL_KEYS)
    lowpass = 6.0
    tendon = ["rigid", "fully-activated"]

    [subjects.s01]
    model = "models/s01_scaled.osim"        # or a bundled model name, with variant = "..."
    mass = 72.6

    [subjects.s02]                          # scaled to a static trial first, once for all its trials
    model = "models/gait2392_generic.osim"
    static_markers = "s02/static.trc"
    scale_setup = "s02/Setup_Scale.xml"
    mass = 80.1

    [[trial]]
    name = "s01_walk1"
    subject = "s01"
    task = "walk"
    coordinates = "s01/walk1_ik.mot"
    external_loads = "s01/walk1_grf.xml"
    time_window = [0.5, 2.0]

    [[trial]]
    name = "s02_walk1"
    subject = "s02"
    task = "walk"
    markers = "s02/walk1.trc"               # marker IK first; or c3d = "s02/walk1.c3d"
    ik_setup = "s02/Setup_IK.xml"
    external_loads = "s02/walk1_grf.xml"

A trial's settings are the defaults, then its subject's, then its own. A trial entry that is
not valid (unknown key, unknown subject, ...) does not stop the session: it is kept as an
invalid entry that the batch reports as failed.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

from biomech.errors import DataError
from biomech.pipeline.config import TRIAL_KEYS, TrialConfig, read_toml, renamed_keys, trial_config

SESSION_KEYS = ("schema_version", "name", "results", "defaults", "subjects", "trial")
SUBJECT_KEYS = tuple(k for k in TRIAL_KEYS if k != "name")


@dataclass(frozen=True)
class InvalidTrial:
    """A trial entry that could not be read: its name (or ``trial<k>``) and why."""

    name: str
    message: str


@dataclass(frozen=True)
class Session:
    """``trials``: valid trial configurations in manifest order; ``invalid``: entries that are
    not; ``results``: the default results folder (None: ``results/<name>`` in the current folder)."""

    name: str
    trials: tuple
    invalid: tuple = ()
    path: str | None = None
    results: str | None = None
    subjects: dict = field(default_factory=dict)

    @property
    def names(self) -> list[str]:
        return [t.name for t in self.trials] + [t.name for t in self.invalid]


def session_from_dict(d: dict, base=None, where: str = "session") -> Session:
    """A :class:`Session` from the manifest's dict; relative paths are relative to ``base``."""
    unknown = sorted(set(d) - set(SESSION_KEYS))
    if unknown:
        raise DataError(f"{where}: unknown key(s) {', '.join(unknown)} (valid: {', '.join(SESSION_KEYS)})")
    if d.get("schema_version", 1) != 1:
        raise DataError(f"{where}: schema_version {d['schema_version']!r} is not supported (1)")
    base = Path(base) if base is not None else Path.cwd()
    defaults = renamed_keys(dict(d.get("defaults", {})), f"{where}: [defaults]")
    if "name" in defaults:
        raise DataError(f"{where}: [defaults] cannot set a trial name")
    subjects = {sid: renamed_keys(dict(sub), f"{where}: subject {sid!r}") for sid, sub in d.get("subjects", {}).items()}
    for sid, sub in subjects.items():
        bad = sorted(set(sub) - set(SUBJECT_KEYS))
        if bad:
            raise DataError(f"{where}: subject {sid!r}: unknown key(s) {', '.join(bad)} "
                            f"(valid: {', '.join(SUBJECT_KEYS)})")
    entries = d.get("trial", [])
    if not entries:
        raise DataError(f"{where}: no [[trial]] entries")
    trials, invalid, seen = [], [], set()
    for k, entry in enumerate(entries):
        name = str(entry.get("name", f"trial{k + 1}"))
        try:
            if name in seen:
                raise DataError(f"{where}: trial name {name!r} is used twice (names are results folders)")
            seen.add(name)
            values = dict(defaults)
            sid = entry.get("subject")
            if sid is not None:
                if sid not in subjects:
                    raise DataError(f"{where}: trial {name!r}: unknown subject {sid!r} "
                                    f"(subjects: {', '.join(subjects) or 'none'})")
                values.update(subjects[sid])
            values.update(renamed_keys(dict(entry), f"{where}: trial {name!r}"))
            values["name"] = name
            trials.append(trial_config(values, base, where=f"{where}: trial {name!r}"))
        except DataError as exc:
            invalid.append(InvalidTrial(name, str(exc)))
    results = d.get("results")
    if results is not None:
        p = Path(results)
        results = str(p if p.is_absolute() else (base / p).resolve())
    return Session(name=str(d.get("name", "session")), trials=tuple(trials), invalid=tuple(invalid),
                   results=results, subjects={k: dict(v) for k, v in subjects.items()})


def load_session(path) -> Session:
    """Read a session manifest (see the module docstring)."""
    path = Path(path)
    d = read_toml(path)
    d.setdefault("name", path.stem)
    s = session_from_dict(d, path.resolve().parent, where=str(path))
    return Session(s.name, s.trials, s.invalid, str(path.resolve()), s.results, s.subjects)


def make_session(name: str, trials: list, results=None) -> Session:
    """A session from :class:`TrialConfig` objects (or dicts of trial keys, paths absolute or
    relative to the current folder), without a manifest file."""
    configs = [t if isinstance(t, TrialConfig) else trial_config(t) for t in trials]
    names = [c.name for c in configs]
    dup = sorted({n for n in names if names.count(n) > 1})
    if dup:
        raise DataError(f"session {name!r}: trial name(s) {', '.join(dup)} used twice")
    return Session(name, tuple(configs), results=str(results) if results else None)


def _toml_value(v) -> str:
    if isinstance(v, bool):
        return "true" if v else "false"
    if isinstance(v, (int, float)):
        return repr(float(v)) if isinstance(v, float) else str(v)
    if isinstance(v, (list, tuple)):
        return "[" + ", ".join(_toml_value(x) for x in v) + "]"
    if isinstance(v, dict):
        return "{" + ", ".join(f"{_toml_value(str(k))} = {_toml_value(x)}" for k, x in v.items()) + "}"
    s = str(v).replace("\\", "\\\\").replace('"', '\\"')
    return f'"{s}"'


def write_session(session: Session, path) -> Path:
    """Write ``session`` as a manifest that :func:`load_session` reads back to the same trial
    configurations (every setting that differs from the default written out per trial, paths
    absolute). Invalid entries are left out."""
    import dataclasses

    defaults = {f.name: f.default for f in dataclasses.fields(TrialConfig)}
    lines = ["schema_version = 1", f"name = {_toml_value(session.name)}"]
    if session.results:
        lines.append(f"results = {_toml_value(session.results)}")
    for t in session.trials:
        lines += ["", "[[trial]]"]
        for key, value in t.settings().items():
            if key in ("subject", "scale_record") or value is None and defaults.get(key) is None:
                continue
            if key in defaults and value == (list(defaults[key]) if isinstance(defaults[key], tuple) else defaults[key]):
                continue
            if value is None:  # a default that was switched off: TOML has no null
                value = {"lowpass": False, "reserves": 0}.get(key, value)
            lines.append(f"{key} = {_toml_value(value)}")
    path = Path(path)
    path.write_text("\n".join(lines) + "\n")
    return path
