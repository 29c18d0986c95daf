"""What to analyse for one trial: :class:`TrialConfig`, read from a small TOML file, a session's
trial entry, or command-line flags.

A trial file (paths relative to the file)::

    name = "walk"
    task = "walk"                    # walk | run | jump | other: which events and cycles
    model = "lowerlimb43"            # an .osim path or a bundled model name
    variant = "subject01"            # a bundled model's variant (load_model's variant=)
    mass = 72.6                      # kg, optional: normalizes moments (default: the model's mass)
    coordinates = "walk_ik.mot"      # or markers = "walk.trc" (IK first), or c3d = "walk.c3d"
    external_loads = "walk_grf.xml"
    time_window = [0.5, 2.0]         # s
    lowpass = 6.0                    # Hz; false: no filter
    tendon = ["rigid", "fully-activated", "compliant"]
    actuators = "residuals.xml"      # OpenSim force set of residual/reserve actuators, optional
    reserves = 1.0                   # a reserve of this optimal force on every free coordinate; 0: none
    reference_id = "opensim_id.sto"  # optional results to compare with (OpenSim's ID, SO .sto files)
    reference_so_activation = "opensim_so_activation.sto"

The motion comes from exactly one of ``coordinates`` (an IK result, .mot/.sto), ``markers``
(a .trc: marker inverse kinematics runs first, weighted by ``ik_setup`` when given) or ``c3d``
(converted to .trc, GRF .mot and ExternalLoads .xml first; plates assigned to the feet by
:func:`biomech.io.c3d_convert.assign_contacts`, or by ``c3d_plates``). A ``coordinates`` value
ending in .trc or .c3d is taken as ``markers`` or ``c3d``. With ``static_markers`` (or a
``scale_setup`` that names its static trial) the model is scaled first
(:mod:`biomech.pipeline.markers`)::

    model = "gait2392_thelen2003muscle.osim"   # the generic model
    static_markers = "static.trc"
    scale_setup = "Setup_Scale.xml"           # or marker_set = "MarkerSet.xml" with mass = ...
    markers = "walk1.trc"
    ik_setup = "Setup_IK.xml"

:data:`TRIAL_KEYS` lists every key with its meaning; an unknown key is an error naming it.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import biomech.validate as validate
from biomech.errors import DataError
from biomech.io.external_loads import external_loads_datafiles
from biomech.options import DEFAULT_STEPS, OPTIONS, check_steps
from biomech.model.named_models import BUNDLED
from biomech.io.c3d import ROTATIONS
from biomech.version import __version__
from biomech.model.named_models import bundled_model_dir

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    try:
        import tomli as tomllib
    except ModuleNotFoundError:
        tomllib = None

#: the static optimization formulations: OpenSim's rigid tendon, the thesis' fully activated
#: tendon state, the standard compliant tendon
FORMULATIONS = ("rigid", "fully-activated", "compliant")
TASKS = ("walk", "run", "jump", "other")

#: every key of a trial (file, session entry or [defaults]) and what it means
TRIAL_KEYS = {
    "name": "trial name: the results folder and the file prefix",
    "task": "walk | run | jump | other (gait cycles strike to strike; jump: landing to take-off)",
    "model": "an OpenSim .osim path or a bundled model name (biomech.load_model)",
    "variant": OPTIONS["variant"].meaning,
    "mass": "subject mass, kg (normalizes joint moments; default: the model's mass)",
    "height": "subject standing height, m: the residual moment is normalised by the centre-of-mass height "
              "0.55 x height (default: the model's standing COM height above its feet)",
    "coordinates": "inverse-kinematics result, .mot/.sto (a .trc or .c3d here is taken as markers or c3d)",
    "markers": "marker trajectories, .trc: marker inverse kinematics runs first (instead of coordinates)",
    "c3d": "C3D lab file: converted to .trc, GRF .mot and ExternalLoads .xml, then as markers",
    "ik_setup": "OpenSim IK setup .xml: its marker weights and coordinate tasks (default: weight 1 for "
                "every model marker in the file, no coordinate tasks)",
    "c3d_rotation": "lab-to-OpenSim axes of the C3D: identity, z-up-to-y-up (default), y-forward-z-up, "
                    "-x-forward-z-up, -y-forward-z-up",
    "c3d_plates": "plate-to-body assignment, a table {\"1\" = \"calcn_r\", \"3\" = \"none\"} (default: "
                  "each contact to the foot whose markers are nearest its centre of pressure)",
    "static_markers": "static trial .trc: the model is scaled to it (ScaleTool) before the analysis",
    "scale_setup": "OpenSim ScaleTool setup .xml (its generic model is 'model' when that is an .osim; "
                   "static_markers and mass override its files and mass)",
    "marker_set": "OpenSim MarkerSet .xml put on the generic model before scaling (without a scale_setup: "
                  "masses normalised to 'mass' and markers placed on the static trial, segments not resized)",
    "external_loads": "OpenSim ExternalLoads .xml (its data file is found as OpenSim does)",
    "time_window": "[t0, t1] s",
    "lowpass": OPTIONS["lowpass"].meaning + "; false: no filter",
    "tendon": "static optimization formulations (a list, or one): rigid, fully-activated, compliant",
    "actuators": "OpenSim force-set .xml of residual and reserve actuators",
    "reserves": "optimal force of a reserve actuator on every free coordinate (N m or N); 0: none",
    "passive": "rigid formulation: 'exclude' passive fiber force (OpenSim) or 'include' it",
    "solver": "QP solver (qpsolvers name)",
    "simbody_compat": OPTIONS["simbody_compat"].meaning,
    "muscle_analysis": "write MuscleAnalysis lengths, speeds and moment arms (true/false)",
    "event_threshold_n": "vertical force threshold of a contact, N",
    "cycle_side": "foot whose gait cycle the report uses: r or l",
    "allow_extra_columns": "accept coordinate columns the model does not have (default: error)",
    "reference_id": "reference inverse dynamics .sto to compare with (e.g. OpenSim's)",
    "reference_so_activation": "reference static optimization activation .sto (compared with rigid)",
    "reference_so_force": "reference static optimization force .sto (compared with rigid)",
    "emg": "EMG recording: a .c3d (its analog EMG channels) or .mot/.sto/.csv (time + one column per channel)",
    "emg_map": "EMG channel-to-muscle map, .toml (docs/EMG.md): compared with each formulation's activations",
    "emg_processing": "EMG processing overrides, a table of biomech.emg.processing.EMGProcessing fields "
                      "(band, order, envelope_cutoff, normalize, mvc, baseline, electromechanical_delay, "
                      "onset_threshold, onset_min_duration)",
    "emg_calibration_window": "[t0, t1] s: fit the EMG-driven gains there (another cycle), then drive [t0, t1]",
    "steps": OPTIONS["steps"].meaning,
    "rra_actuators": "rra: OpenSim force set .xml of residual and joint actuators (replaces the model's forces, "
                     "as RRATool's replace_force_set; required by the rra step)",
    "rra_tasks": "rra: OpenSim CMC tasks .xml (default: every free coordinate, kp 100, kv 20)",
    "rra_constraints": "rra: OpenSim control constraints .xml (ControlSet)",
    "track_actuators": "track: OpenSim force set .xml of residual and reserve actuators added to the muscles "
                       "(required by the track step)",
    "track_tasks": "track: OpenSim CMC tasks .xml (default: every free coordinate, kp 100, kv 20)",
    "track_constraints": "track: OpenSim control constraints .xml (ControlSet)",
}
#: the tracking steps' input files (manifest keys)
TRACKING_KEYS = ("rra_actuators", "rra_tasks", "rra_constraints", "track_actuators", "track_tasks",
                 "track_constraints")
_PATH_KEYS = ("coordinates", "markers", "c3d", "ik_setup", "static_markers", "scale_setup", "marker_set",
              "external_loads", "actuators", "reference_id", "reference_so_activation", "reference_so_force",
              "emg", "emg_map") + TRACKING_KEYS
#: the keys that can give a trial's motion (exactly one per trial)
MOTION_KEYS = ("coordinates", "markers", "c3d")
#: the keys that make the model be scaled before the analysis
SCALE_KEYS = ("static_markers", "scale_setup", "marker_set")
_SUFFIXES = {"coordinates": (".mot", ".sto"), "markers": (".trc",), "c3d": (".c3d",), "ik_setup": (".xml",),
             "static_markers": (".trc",), "scale_setup": (".xml",), "marker_set": (".xml",),
             "emg": (".c3d", ".mot", ".sto", ".csv"), "emg_map": (".toml",),
             **{k: (".xml",) for k in TRACKING_KEYS}}


@dataclass(frozen=True)
class TrialConfig:
    """One trial's inputs and settings (see :data:`TRIAL_KEYS`). Paths are absolute after
    :func:`trial_config`; ``model`` is an absolute .osim path or a bundled model name."""

    name: str
    model: str
    coordinates: str | None = None
    task: str = "other"
    variant: str | None = None
    mass: float | None = None
    height: float | None = None
    external_loads: str | None = None
    time_window: tuple | None = None
    lowpass: float | None = 6.0
    tendon: tuple = FORMULATIONS
    actuators: str | None = None
    reserves: float | None = 1.0
    passive: str = "exclude"
    solver: str = "daqp"
    simbody_compat: bool = False
    muscle_analysis: bool = True
    event_threshold_n: float = 20.0
    cycle_side: str = "r"
    allow_extra_columns: bool = False
    reference_id: str | None = None
    reference_so_activation: str | None = None
    reference_so_force: str | None = None
    markers: str | None = None
    c3d: str | None = None
    ik_setup: str | None = None
    c3d_rotation: str = "z-up-to-y-up"
    c3d_plates: tuple | None = None  # ((plate, body or "none"), ...)
    static_markers: str | None = None
    scale_setup: str | None = None
    marker_set: str | None = None
    emg: str | None = None
    emg_map: str | None = None
    emg_processing: tuple | None = None  # ((field, value), ...)
    emg_calibration_window: tuple | None = None
    steps: tuple = DEFAULT_STEPS
    rra_actuators: str | None = None
    rra_tasks: str | None = None
    rra_constraints: str | None = None
    track_actuators: str | None = None
    track_tasks: str | None = None
    track_constraints: str | None = None
    subject: str = field(default="", compare=False)  # the session's subject id, for reports
    #: set by the batch on a trial whose model it scaled: the scaling record (.json) of the
    #: scaled model that ``model`` now names (not a TOML key)
    scale_record: str | None = field(default=None, compare=False)

    @property
    def motion_source(self) -> str:
        """Which input gives the motion: 'coordinates', 'markers' or 'c3d'."""
        return next(k for k in MOTION_KEYS if getattr(self, k))

    @property
    def scales_model(self) -> bool:
        """True when the model is to be scaled to a static trial before the analysis."""
        return any(getattr(self, k) for k in SCALE_KEYS)

    @property
    def t0(self) -> float | None:
        return None if self.time_window is None else float(self.time_window[0])

    @property
    def t1(self) -> float | None:
        return None if self.time_window is None else float(self.time_window[1])

    def settings(self) -> dict:
        """Every setting as plain JSON values (what the fingerprint and the summary record)."""
        d = dataclasses.asdict(self)
        d["tendon"] = list(self.tendon)
        d["steps"] = list(self.steps)
        d["time_window"] = list(self.time_window) if self.time_window is not None else None
        d["c3d_plates"] = dict(self.c3d_plates) if self.c3d_plates is not None else None
        d["emg_processing"] = dict(self.emg_processing) if self.emg_processing is not None else None
        d["emg_calibration_window"] = list(self.emg_calibration_window) if self.emg_calibration_window else None
        return d

    def input_files(self) -> dict:
        """The files the results depend on, by role: the model file(s), the coordinates, the
        external loads and their data file, the actuators."""
        files = {}

        where = Path(bundled_model_dir(self.model, self.variant)) if self.model in BUNDLED else Path(self.model)
        if where.is_file() and where.suffix.lower() != ".osim":
            where = where.parent  # a converted model's .urdf or .sidecar.json: the whole folder
        files["model"] = sorted(str(p) for p in where.iterdir() if p.is_file()) if where.is_dir() else [str(where)]
        for key in MOTION_KEYS + ("ik_setup",) + SCALE_KEYS:
            if getattr(self, key):
                files[key] = [getattr(self, key)]
        if self.scale_setup:  # the files the setup names (generic model, marker set, static trial)
            files["scale_setup_files"] = _scale_setup_files(self.scale_setup)
        if self.external_loads:
            files["external_loads"] = [self.external_loads]
            data = external_loads_datafiles(self.external_loads)
            if data:
                files["external_loads_data"] = data
        if self.actuators:
            files["actuators"] = [self.actuators]
        for key in ("reference_id", "reference_so_activation", "reference_so_force", "emg", "emg_map") + TRACKING_KEYS:
            if getattr(self, key):
                files[key] = [getattr(self, key)]
        return files


def _scale_setup_files(xml_path: str) -> list[str]:
    """Existing files a ScaleTool setup names (marker set, marker files), for the fingerprint."""
    import xml.etree.ElementTree as ET
    try:
        root = ET.parse(xml_path).getroot()
    except (OSError, ET.ParseError):
        return []
    out = []
    for tag in ("marker_set_file", "marker_file"):
        for node in root.iter(tag):
            text = (node.text or "").strip()
            if text and text != "Unassigned":
                p = Path(text)
                p = p if p.is_absolute() else Path(xml_path).parent / p
                if p.is_file() and str(p) not in out:
                    out.append(str(p))
    return out


#: deprecated manifest keys -> the key that replaced them
DEPRECATED_KEYS = {alias: o.key for o in OPTIONS.values() if o.key for alias in o.key_aliases}


def renamed_keys(d: dict, where: str) -> dict:
    """``d`` with deprecated keys renamed (with a warning naming the new key); the old
    ``lowpass_hz = 0`` keeps its old meaning, no filter."""
    out = dict(d)
    for old, new in DEPRECATED_KEYS.items():
        if old in out:
            if new in out:
                raise DataError(f"{where}: give {new} only ({old} is its deprecated name)")
            warnings.warn(f"{where}: key {old!r} is deprecated, use {new!r}", DeprecationWarning, stacklevel=3)
            value = out.pop(old)
            if old == "lowpass_hz" and isinstance(value, (int, float)) and not isinstance(value, bool) and value == 0:
                value = False
            out[new] = value
    return out


def _check_keys(d: dict, where: str, extra: tuple = ()) -> None:
    unknown = sorted(set(d) - set(TRIAL_KEYS) - set(extra))
    if unknown:
        raise DataError(f"{where}: unknown key(s) {', '.join(unknown)} (valid: {', '.join(list(TRIAL_KEYS) + list(extra))})")


def trial_config(values: dict, base: str | os.PathLike | None = None, where: str = "trial") -> TrialConfig:
    """A :class:`TrialConfig` from a dict of :data:`TRIAL_KEYS` (TOML values or flags).
    Relative paths are taken relative to ``base`` (a folder); a ``model`` that is neither an
    .osim path nor a bundled name is an error."""
    values = renamed_keys(values, where)
    _check_keys(values, where, extra=("subject",))
    v = _typed({k: x for k, x in values.items() if x is not None}, where)
    for key in ("name", "model"):
        if key not in v:
            raise DataError(f"{where}: missing key '{key}' ({TRIAL_KEYS[key]})")
    coords = str(v.get("coordinates", ""))
    for key, suffix in (("markers", ".trc"), ("c3d", ".c3d")):
        if coords.lower().endswith(suffix) and key not in v:  # a marker or C3D file given as the motion
            v[key] = v.pop("coordinates")
    given = [k for k in MOTION_KEYS if k in v]
    if len(given) != 1:
        raise DataError(f"{where}: give exactly one of coordinates (an IK result .mot/.sto), markers (.trc) or "
                        f"c3d (.c3d), got {', '.join(given) if given else 'none'}")
    for key, suffixes in _SUFFIXES.items():
        if key in v and not str(v[key]).lower().endswith(suffixes):
            raise DataError(f"{where}: {key} = {str(v[key])!r} should be a {' or '.join(suffixes)} file "
                            f"({TRIAL_KEYS[key]})")
    base = Path(base) if base is not None else Path.cwd()

    def resolve(p):
        p = Path(os.path.expanduser(str(p)))
        return str(p if p.is_absolute() else (base / p).resolve())

    for key in _PATH_KEYS:
        if key in v:
            v[key] = resolve(v[key])

    model = str(v["model"])
    v["model"] = model if model in BUNDLED else resolve(model)
    task = str(v.get("task", "other"))
    if task not in TASKS:
        raise DataError(f"{where}: task {task!r} is not one of {', '.join(TASKS)}")
    v["task"] = task
    forms = v.get("tendon", FORMULATIONS)
    if isinstance(forms, str):
        forms = [forms]
    bad = [f for f in forms if f not in FORMULATIONS]
    if bad:
        raise DataError(f"{where}: tendon: unknown formulation(s) {', '.join(map(str, bad))} "
                        f"(use {', '.join(FORMULATIONS)})")
    v["tendon"] = tuple(dict.fromkeys(forms))
    if v.get("passive", "exclude") not in ("exclude", "include"):
        raise DataError(f"{where}: passive must be 'exclude' or 'include', got {v['passive']!r}")
    if v.get("cycle_side", "r") not in ("r", "l"):
        raise DataError(f"{where}: cycle_side must be 'r' or 'l', got {v['cycle_side']!r}")
    v["name"] = str(v["name"])
    if not v["name"] or any(c in v["name"] for c in "/\\") or v["name"].startswith("."):
        raise DataError(f"{where}: name {v['name']!r} cannot name a results folder")
    v["subject"] = str(v.get("subject", ""))
    _check_marker_keys(v, where)
    _check_emg_keys(v, where)
    _check_steps(v, where)
    return TrialConfig(**v)


def _check_steps(v: dict, where: str) -> None:
    """Validate (in place) ``steps`` and what the tracking steps need: rra its force set and an
    .osim model (the adjusted model is written from it), track its force set."""
    steps = check_steps(v.get("steps", DEFAULT_STEPS), where)
    v["steps"] = steps
    if "rra" in steps:
        if "rra_actuators" not in v:
            raise DataError(f"{where}: steps: rra needs rra_actuators ({TRIAL_KEYS['rra_actuators']})")
        if not str(v["model"]).lower().endswith(".osim"):
            raise DataError(f"{where}: steps: rra needs an OpenSim .osim model (it writes the adjusted model "
                            f"from it), not the bundled model {v['model']!r}")
    if "track" in steps and "track_actuators" not in v:
        raise DataError(f"{where}: steps: track needs track_actuators ({TRIAL_KEYS['track_actuators']})")


def _check_emg_keys(v: dict, where: str) -> None:
    """Validate (in place) the EMG keys of a trial's values: emg and emg_map go together."""
    if ("emg" in v) != ("emg_map" in v):
        raise DataError(f"{where}: emg and emg_map go together (the recording and its channel-to-muscle map)")
    proc = v.get("emg_processing")
    if proc is not None:
        if not isinstance(proc, dict):
            raise DataError(f"{where}: emg_processing must be a table of EMG processing settings, got {proc!r}")
        from biomech.emg.processing import EMGProcessing  # deferred: only manifests with EMG pay scipy.signal
        unknown = sorted(set(proc) - set(EMGProcessing.__dataclass_fields__))
        if unknown:
            raise DataError(f"{where}: emg_processing: unknown setting(s) {', '.join(unknown)} "
                            f"(expected {', '.join(EMGProcessing.__dataclass_fields__)})")
        v["emg_processing"] = tuple(sorted((k, tuple(x) if isinstance(x, list) else x) for k, x in proc.items()))
    win = v.get("emg_calibration_window")
    if win is not None:
        if not (isinstance(win, (list, tuple)) and len(win) == 2
                and all(isinstance(x, (int, float)) and not isinstance(x, bool) for x in win) and win[0] < win[1]):
            raise DataError(f"{where}: emg_calibration_window must be [t0, t1] s with t0 < t1, got {win!r}")
        v["emg_calibration_window"] = (float(win[0]), float(win[1]))


_BOOL_KEYS = ("simbody_compat", "muscle_analysis", "allow_extra_columns")
_STRING_KEYS = ("name", "model", "task", "variant", "passive", "solver", "cycle_side", "c3d_rotation", "subject")


def _typed(v: dict, where: str) -> dict:
    """The values with their types checked (:mod:`biomech.validate`): booleans are booleans
    (``simbody_compat = "no"`` is refused, not true), numbers finite and in range, strings
    strings, ``time_window`` two numbers in order; ``lowpass`` false: no filter."""
    v = dict(v)
    for key in _BOOL_KEYS:
        if key in v:
            v[key] = validate.boolean(v[key], f"{where}: {key}")
    for key in _STRING_KEYS + _PATH_KEYS:
        if key in v and not (key == "name" and isinstance(v[key], int) and not isinstance(v[key], bool)):
            validate.string(v[key], f"{where}: {key}")
    if "mass" in v:
        v["mass"] = validate.positive(v["mass"], f"{where}: mass", "mass")
    if "height" in v:
        h = validate.positive(v["height"], f"{where}: height", "m")
        if not 0.5 <= h <= 2.5:
            raise DataError(f"{where}: height = {h!r} m is not a standing height (expected 0.5-2.5 m; in metres, "
                            "not centimetres)")
        v["height"] = h
    if "event_threshold_n" in v:
        v["event_threshold_n"] = validate.nonnegative(v["event_threshold_n"], f"{where}: event_threshold_n")
    if "reserves" in v:
        v["reserves"] = validate.reserves(v["reserves"], f"{where}: reserves")
    if "time_window" in v:
        v["time_window"] = validate.time_window(v["time_window"], f"{where}: time_window")
    if "lowpass" in v:  # TOML has no null: false means no filter (the old lowpass_hz = 0 too)
        v["lowpass"] = None if v["lowpass"] is False else validate.lowpass(v["lowpass"], f"{where}: lowpass")
    forms = v.get("tendon")
    if forms is not None and not (isinstance(forms, str) or (isinstance(forms, (list, tuple))
                                                            and all(isinstance(f, str) for f in forms))):
        raise DataError(f"{where}: tendon = {forms!r}: expected a list of names "
                        f"({', '.join(FORMULATIONS)})")
    return v


def _check_marker_keys(v: dict, where: str) -> None:
    """Validate (in place) the C3D and scaling keys of a trial's values."""

    rot = v.get("c3d_rotation", "z-up-to-y-up")
    if rot not in ROTATIONS:
        raise DataError(f"{where}: c3d_rotation {rot!r} is not one of {', '.join(ROTATIONS)}")
    plates = v.get("c3d_plates")
    if plates is not None:
        items = plates.items() if isinstance(plates, dict) else plates
        try:
            pairs = tuple((str(int(k)), str(b) if b not in (None, "") else "none") for k, b in items)
        except (TypeError, ValueError):
            raise DataError(f"{where}: c3d_plates must map plate numbers to bodies, e.g. "
                            f"{{\"1\" = \"calcn_r\", \"2\" = \"none\"}}, got {plates!r}") from None
        v["c3d_plates"] = tuple(sorted(pairs, key=lambda kb: int(kb[0])))
    if any(k in v for k in SCALE_KEYS):
        if v["model"] in BUNDLED:
            raise DataError(f"{where}: scaling ({', '.join(k for k in SCALE_KEYS if k in v)}) needs a generic "
                            f"OpenSim .osim as model, not the bundled model {v['model']!r}")
        if "scale_setup" not in v:
            if "marker_set" not in v or "static_markers" not in v:
                raise DataError(f"{where}: scaling needs a scale_setup, or a marker_set with static_markers and "
                                f"mass (got {', '.join(k for k in SCALE_KEYS if k in v)})")
            if v.get("mass") is None:
                raise DataError(f"{where}: scaling with a marker_set and no scale_setup needs the subject's mass "
                                "(mass = ... kg)")


def read_toml(path) -> dict:
    """A TOML file as a dict; DataError naming the file and the line on a syntax error."""
    if tomllib is None:
        raise DataError(f"{path}: reading TOML needs Python >= 3.11 or the 'tomli' package")
    try:
        with open(path, "rb") as fh:
            return tomllib.load(fh)
    except FileNotFoundError:
        raise DataError(f"{path}: no such file") from None
    except tomllib.TOMLDecodeError as exc:
        raise DataError(f"{path}: not valid TOML: {exc}") from None


def load_trial_config(path, **overrides) -> TrialConfig:
    """A trial file (see the module docstring); ``overrides`` (not None) replace its values
    (command-line flags). Without ``name`` the file's stem names the trial."""
    d = read_toml(path)
    d.setdefault("name", Path(path).stem)
    for k, x in overrides.items():
        if x is not None:
            d[k] = x
    return trial_config(d, Path(path).resolve().parent, where=str(path))


_HASHES: dict = {}


def file_digest(path: str) -> str:
    """sha256 of a file's bytes (cached on path, size and modification time)."""
    st = os.stat(path)
    key = (path, st.st_size, st.st_mtime_ns)
    if key not in _HASHES:
        h = hashlib.sha256()
        with open(path, "rb") as fh:
            for chunk in iter(lambda: fh.read(1 << 20), b""):
                h.update(chunk)
        _HASHES[key] = h.hexdigest()
    return _HASHES[key]


def fingerprint(config: TrialConfig) -> str:
    """sha256 of the settings, the bytes of every input file and the biomech version: equal
    fingerprints mean the results would be the same. A missing file hashes as 'missing'."""

    files = {}
    for role, paths in config.input_files().items():
        files[role] = [file_digest(p) if os.path.isfile(p) else "missing" for p in paths]
    settings = config.settings()
    if tuple(settings["steps"]) == DEFAULT_STEPS:  # a trial without tracking keeps its fingerprint
        for key in ("steps",) + TRACKING_KEYS:
            settings.pop(key, None)
    settings.pop("subject", None)
    settings.pop("scale_record", None)
    payload = json.dumps({"settings": settings, "files": files, "biomech": __version__}, sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()
