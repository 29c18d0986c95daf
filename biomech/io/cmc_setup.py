"""OpenSim's CMC and RRA inputs: the tool setup (``CMCTool``, ``RRATool``), the tracking tasks
(``CMC_TaskSet`` of ``CMC_Joint`` / old ``rdCMC_Joint``) and the control constraints (a
``ControlSet`` of ``ControlLinear``).

Semantics kept from OpenSim 4.6: a task applies to its ``<coordinate>`` and uses the first
component of ``kp``, ``kv``, ``ka`` and ``weight`` (a joint task has one); a task that is not
``on`` or whose first component is not ``active`` is left out; ``<defaults>`` blocks are
templates and ignored. A control constraint is named ``<actuator>.excitation`` (or the bare
actuator name); its bounds are ``default_min`` / ``default_max`` unless ``min_nodes`` /
``max_nodes`` give values (the first node's is used: constant bounds). Paths in a setup file are
relative to the setup file's folder, as OpenSim resolves them.
"""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

from biomech.errors import DataError

_TASK_TAGS = ("CMC_Joint", "rdCMC_Joint")


@dataclass(frozen=True)
class TrackingTask:
    """One tracked coordinate (format-neutral): gains ``kp`` (1/s^2), ``kv`` (1/s), ``ka``, and
    ``weight`` (used by the slow target). OpenSim's defaults: kp 100, kv 20, ka 1, weight 1."""

    coordinate: str
    kp: float = 100.0
    kv: float = 20.0
    ka: float = 1.0
    weight: float = 1.0


def _root(path, what: str) -> ET.Element:
    if not os.path.exists(str(path)):
        raise DataError(f"{path}: {what} file not found")
    try:
        return ET.parse(str(path)).getroot()
    except ET.ParseError as e:
        raise DataError(f"{path}: not a readable XML {what} file ({e})") from None


def _numbers(elem, tag: str, where: str, default: float | None = None) -> list[float]:
    node = elem.find(tag)
    if node is None or node.text is None or not node.text.strip():
        if default is None:
            raise DataError(f"{where}: <{tag}> is missing")
        return [default]
    try:
        return [float(x) for x in node.text.split()]
    except ValueError:
        raise DataError(f"{where}: <{tag}> must hold numbers, got {node.text.strip()!r}") from None


def _flag(elem, tag: str, default: bool = True) -> bool:
    node = elem.find(tag)
    if node is None or node.text is None or not node.text.strip():
        return default
    return node.text.split()[0].lower() == "true"


def read_tracking_tasks(path) -> tuple[TrackingTask, ...]:
    """The joint tasks of a CMC/RRA tasks file, in file order."""
    root = _root(path, "CMC tasks")
    tasks = []
    for tag in _TASK_TAGS:
        for elem in root.iter(tag):
            if any(elem is d for dflt in root.iter("defaults") for d in dflt.iter(tag)):
                continue
            where = f"{path}: {tag} {elem.get('name')!r}"
            coord = (elem.findtext("coordinate") or "").strip()
            if not coord:
                raise DataError(f"{where}: <coordinate> is empty (expected a coordinate name)")
            active = (elem.findtext("active") or "true").split()
            if not _flag(elem, "on") or not active or active[0].lower() != "true":
                continue
            tasks.append(TrackingTask(coord, kp=_numbers(elem, "kp", where, 100.0)[0],
                                      kv=_numbers(elem, "kv", where, 20.0)[0], ka=_numbers(elem, "ka", where, 1.0)[0],
                                      weight=_numbers(elem, "weight", where, 1.0)[0]))
    if not tasks:
        raise DataError(f"{path}: no active CMC_Joint task (expected <CMC_Joint> elements with a <coordinate>)")
    return tuple(tasks)


def read_control_constraints(path) -> dict[str, tuple[float, float]]:
    """{actuator name: (min, max)} from a ControlSet of ControlLinear constraints."""
    root = _root(path, "control constraints")
    out = {}
    defaults = {id(e) for d in root.iter("defaults") for e in d.iter("ControlLinear")}
    for elem in root.iter("ControlLinear"):
        if id(elem) in defaults:
            continue
        name = (elem.get("name") or "").strip()
        if not name:
            raise DataError(f"{path}: a ControlLinear has no name (expected '<actuator>.excitation')")
        where = f"{path}: ControlLinear {name!r}"
        for suffix in (".excitation", ".control"):
            if name.endswith(suffix):
                name = name[: -len(suffix)]
        lo = _node_value(elem, "min_nodes") or _numbers(elem, "default_min", where, 0.0)[0]
        hi = _node_value(elem, "max_nodes") or _numbers(elem, "default_max", where, 1.0)[0]
        if lo > hi:
            raise DataError(f"{where}: minimum {lo} exceeds maximum {hi}")
        out[name] = (lo, hi)
    return out


def read_control_steps(path) -> dict[str, bool]:
    """{actuator name: use_steps} of a ControlSet: True holds the control over each interval,
    False interpolates it linearly between the intervals' ends (ControlLinear's default)."""
    root = _root(path, "control constraints")
    defaults = {id(e) for d in root.iter("defaults") for e in d.iter("ControlLinear")}
    out = {}
    for elem in root.iter("ControlLinear"):
        if id(elem) in defaults or not elem.get("name"):
            continue
        name = elem.get("name").strip()
        for suffix in (".excitation", ".control"):
            if name.endswith(suffix):
                name = name[: -len(suffix)]
        out[name] = _flag(elem, "use_steps", False)
    return out


def _node_value(elem, tag):
    nodes = elem.find(tag)
    if nodes is None:
        return None
    for node in nodes.iter("ControlLinearNode"):
        value = node.findtext("value")
        if value is not None and value.strip():
            return float(value)
    return None


@dataclass(frozen=True)
class TrackingSetup:
    """A CMCTool or RRATool setup: ``tool`` ('CMCTool' | 'RRATool'), ``name``, and resolved paths
    (None where the file leaves them empty); times in s; ``interval`` the control window (CMC's
    ``cmc_time_window``; RRA's fixed 0.001 s); ``lowpass`` Hz (negative: none); RRA's
    ``adjust_com``, ``adjusted_com_body``, ``output_model_file``."""

    tool: str
    name: str
    model_file: Path | None
    force_set_files: tuple
    replace_force_set: bool
    results_directory: Path
    initial_time: float
    final_time: float
    external_loads_file: Path | None
    desired_kinematics_file: Path | None
    task_set_file: Path | None
    constraints_file: Path | None
    lowpass: float
    interval: float
    use_fast_target: bool
    adjust_com: bool = False
    adjusted_com_body: str = ""
    output_model_file: Path | None = None


#: RRATool's control interval (``controller->setTargetDT(.001)``; the setup file cannot change it).
RRA_INTERVAL = 0.001


def read_tracking_setup(path) -> TrackingSetup:
    """A ``subject01_Setup_CMC.xml`` or ``_Setup_RRA.xml`` file."""
    root = _root(path, "CMC/RRA setup")
    tool = next((e for e in root.iter() if e.tag in ("CMCTool", "RRATool")), None)
    if tool is None:
        raise DataError(f"{path}: no <CMCTool> or <RRATool> element")
    base = Path(path).resolve().parent
    where = f"{path}: {tool.tag}"

    def file_of(tag):
        text = (tool.findtext(tag) or "").strip()
        return (base / text) if text and text.lower() != "unassigned" else None

    def num(tag, default):
        return _numbers(tool, tag, where, default)[0]

    forces = tuple(base / f for f in (tool.findtext("force_set_files") or "").split())
    rra = tool.tag == "RRATool"
    return TrackingSetup(
        tool=tool.tag, name=tool.get("name") or Path(path).stem, model_file=file_of("model_file"),
        force_set_files=forces, replace_force_set=_flag(tool, "replace_force_set", False),
        results_directory=file_of("results_directory") or base, initial_time=num("initial_time", 0.0),
        final_time=num("final_time", 1.0), external_loads_file=file_of("external_loads_file"),
        desired_kinematics_file=file_of("desired_kinematics_file"), task_set_file=file_of("task_set_file"),
        constraints_file=file_of("constraints_file"), lowpass=num("lowpass_cutoff_frequency", -1.0),
        interval=RRA_INTERVAL if rra else num("cmc_time_window", 0.01),
        use_fast_target=(not rra) and _flag(tool, "use_fast_optimization_target", True),
        adjust_com=rra and _flag(tool, "adjust_com_to_reduce_residuals", False),
        adjusted_com_body=(tool.findtext("adjusted_com_body") or "").strip(),
        output_model_file=file_of("output_model_file"))
