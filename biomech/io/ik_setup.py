"""OpenSim inverse-kinematics setup files: the InverseKinematicsTool .xml and its IKTaskSet.

The setup names the model, the marker (.trc) file, an optional coordinate file, the time
range, the solver accuracy and the task set: one weight per tracked marker and, optionally,
coordinate tasks that pull a coordinate towards a target value::

    <InverseKinematicsTool name="subject01">
      <model_file>subject01_simbody.osim</model_file>
      <constraint_weight>20</constraint_weight>
      <accuracy>1e-005</accuracy>
      <IKTaskSet name="gait2392_IK">
        <objects>
          <IKMarkerTask name="R.ASIS"> <apply>true</apply> <weight>10</weight> </IKMarkerTask>
          <IKCoordinateTask name="subtalar_angle_r">
            <apply>true</apply> <weight>1000</weight>
            <value_type>default_value</value_type> <value>0</value>
          </IKCoordinateTask>
        </objects>
      </IKTaskSet>
      <marker_file>subject01_walk1.trc</marker_file>
      <coordinate_file></coordinate_file>
      <time_range> 0.5 2.5</time_range>
      <output_motion_file>subject01_walk1_ik.mot</output_motion_file>
    </InverseKinematicsTool>

OpenSim semantics kept here (InverseKinematicsTool::populateReferences, OpenSim 4.6):

- only tasks with ``apply`` true are used; a marker is tracked only when it has an applied
  IKMarkerTask (and is both in the model and in the marker file). An empty task set means
  every marker in both, with weight 1 (MarkersReference's default weight);
- IKCoordinateTask ``value_type``: ``default_value`` (the model's default value),
  ``manual_value`` (``value``, in the model's internal units: rad or m, as OpenSim uses it
  without conversion) or ``from_file`` (the column of ``coordinate_file``; rotational columns
  converted from degrees when the file says ``inDegrees=yes``);
- relative file names are resolved against the folder of the setup file (OpenSim changes
  its working directory to that folder). ``input_directory`` is not used by OpenSim 4.
- an IKTaskSet may live in its own file: ``<IKTaskSet file="tasks.xml"/>`` (resolved
  against the setup's folder), or be read alone with :func:`read_ik_task_set`.
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

from biomech.errors import DataError
from biomech.io.storage import PathLike

__all__ = ["MarkerTask", "CoordinateTask", "IKTaskSet", "IKSetup", "read_ik_setup",
           "read_ik_task_set"]

VALUE_TYPES = ("default_value", "manual_value", "from_file")


@dataclass(frozen=True)
class MarkerTask:
    """Track marker ``name`` with ``weight`` (dimensionless) when ``apply`` is true."""

    name: str
    weight: float
    apply: bool = True


@dataclass(frozen=True)
class CoordinateTask:
    """Pull coordinate ``name`` towards a target with ``weight`` (per rad^2 or m^2).

    ``value_type`` is one of ``default_value``, ``manual_value`` (target ``value`` in rad or m)
    or ``from_file`` (target from the setup's coordinate file).
    """

    name: str
    weight: float
    value_type: str = "default_value"
    value: float = 0.0
    apply: bool = True


@dataclass(frozen=True)
class IKTaskSet:
    """The marker and coordinate tasks of an inverse-kinematics problem.

    Attributes:
        marker_tasks: every IKMarkerTask, in file order (applied or not).
        coordinate_tasks: every IKCoordinateTask, in file order.
        coordinate_file: coordinate data for ``from_file`` tasks (.mot/.sto), or None.
        name: the IKTaskSet's name.
        path: the file the tasks were read from (None when built in code).
    """

    marker_tasks: tuple = ()
    coordinate_tasks: tuple = ()
    coordinate_file: Path | None = None
    name: str = ""
    path: Path | None = None

    @property
    def marker_weights(self) -> dict[str, float]:
        """{marker name: weight} of the applied marker tasks (empty: track every marker
        with weight 1, OpenSim's rule)."""
        return {t.name: t.weight for t in self.marker_tasks if t.apply}

    @property
    def applied_coordinate_tasks(self) -> tuple:
        return tuple(t for t in self.coordinate_tasks if t.apply)


@dataclass(frozen=True)
class IKSetup:
    """An InverseKinematicsTool setup. File paths are absolute (resolved against the folder
    of the setup file); a property absent or empty in the file is None.

    Attributes:
        path: the setup file.
        name: the tool's name (OpenSim names the marker-error file ``<name>_ik_marker_errors.sto``).
        tasks: the IKTaskSet (with ``coordinate_file`` set from the setup).
        model_file, marker_file, coordinate_file: the files named by the setup.
        time_range: (t0, t1) in s, or None (the whole marker file).
        accuracy: OpenSim's assembler accuracy (default 1e-5).
        constraint_weight: weight of model constraints (inf: strictly enforced).
        output_motion_file: as written in the setup (resolved), or None.
        results_directory: resolved folder, or None.
        report_errors, report_marker_locations: the flags of the setup.
    """

    path: Path
    name: str
    tasks: IKTaskSet
    model_file: Path | None = None
    marker_file: Path | None = None
    coordinate_file: Path | None = None
    time_range: tuple | None = None
    accuracy: float = 1e-5
    constraint_weight: float = math.inf
    output_motion_file: Path | None = None
    results_directory: Path | None = None
    report_errors: bool = True
    report_marker_locations: bool = False
    ignored: tuple = field(default=(), repr=False)


# --------------------------------------------------------------------------- parsing helpers


def _parse_xml(path: Path, what: str) -> ET.Element:
    if not path.exists():
        raise DataError(f"{path}: file not found (expected {what})")
    if path.is_dir():
        raise DataError(f"{path}: is a directory, expected {what}")
    try:
        return ET.parse(path).getroot()
    except ET.ParseError as exc:
        line, column = getattr(exc, "position", (None, None))
        raise DataError(f"{path}, line {line}, column {column}: not well-formed XML "
                        f"({str(exc).split(':')[0]})") from None
    except OSError as exc:
        raise DataError(f"{path}: cannot be read ({exc.strerror or exc})") from None


def _text(element: ET.Element, tag: str) -> str | None:
    child = element.find(tag)
    if child is None or child.text is None or not child.text.strip():
        return None
    return child.text.strip()


def _float(text: str, where: str, what: str) -> float:
    t = text.strip().lower()
    if t in ("inf", "infinity", "+inf", "+infinity"):
        return math.inf
    if t in ("-inf", "-infinity"):
        return -math.inf
    try:
        value = float(t)
    except ValueError:
        raise DataError(f"{where}: {what} must be a number, got {text.strip()!r}") from None
    if math.isnan(value):
        raise DataError(f"{where}: {what} is NaN")
    return value


def _bool(text: str | None, where: str, what: str, default: bool) -> bool:
    if text is None:
        return default
    t = text.strip().lower()
    if t in ("true", "1", "yes"):
        return True
    if t in ("false", "0", "no"):
        return False
    raise DataError(f"{where}: {what} must be true or false, got {text.strip()!r}")


def _file(base: Path, text: str | None) -> Path | None:
    if text is None or text.strip() in ("", "Unassigned"):
        return None
    p = Path(text.strip())
    return p if p.is_absolute() else (base / p).resolve()


def _parse_tasks(node: ET.Element, path: Path) -> tuple[tuple, tuple]:
    """Marker and coordinate tasks of an IKTaskSet element."""
    objects = node.find("objects")
    if objects is None:
        return (), ()
    markers, coords, seen = [], [], {}
    for el in objects:
        if not isinstance(el.tag, str):
            continue
        name = (el.get("name") or "").strip()
        where = f"{path}: {el.tag} '{name}'"
        if el.tag not in ("IKMarkerTask", "IKCoordinateTask"):
            raise DataError(f"{path}: IKTaskSet holds a <{el.tag}>; expected IKMarkerTask or "
                            f"IKCoordinateTask")
        if not name:
            raise DataError(f"{path}: an {el.tag} has no name attribute")
        key = (el.tag, name)
        if key in seen:
            raise DataError(f"{where}: appears twice in the IKTaskSet")
        seen[key] = True
        apply = _bool(_text(el, "apply"), where, "<apply>", True)
        wtext = _text(el, "weight")
        weight = 1.0 if wtext is None else _float(wtext, where, "<weight>")
        if not weight >= 0.0:
            raise DataError(f"{where}: <weight> must be >= 0, got {weight:g}")
        if math.isinf(weight):
            raise DataError(f"{where}: an infinite <weight> (a prescribed task) is not supported; "
                            f"lock the coordinate in the model instead")
        if el.tag == "IKMarkerTask":
            markers.append(MarkerTask(name, weight, apply))
            continue
        vtype = (_text(el, "value_type") or "default_value").lower()
        if vtype not in VALUE_TYPES:
            raise DataError(f"{where}: <value_type> {vtype!r} unknown (expected one of "
                            f"{', '.join(VALUE_TYPES)})")
        vtext = _text(el, "value")
        value = 0.0 if vtext is None else _float(vtext, where, "<value>")
        coords.append(CoordinateTask(name, weight, vtype, value, apply))
    return tuple(markers), tuple(coords)


def _task_set_element(node: ET.Element, base: Path, path: Path) -> tuple[ET.Element, Path]:
    """An IKTaskSet element, following a ``file`` attribute to its own document."""
    ref = node.get("file")
    if ref and ref.strip() and ref.strip() != "Unassigned":
        tpath = _file(base, ref)
        root = _parse_xml(tpath, "an IKTaskSet .xml")
        el = root if root.tag == "IKTaskSet" else root.find("IKTaskSet")
        if el is None:
            raise DataError(f"{tpath}: no <IKTaskSet> (referenced by {path})")
        return el, tpath
    return node, path


def read_ik_task_set(path: PathLike) -> IKTaskSet:
    """Read a stand-alone IKTaskSet file (root ``<IKTaskSet>`` or ``<OpenSimDocument>``
    holding one).

    Raises:
        DataError: missing or malformed file, no IKTaskSet, a bad weight, apply flag or
            value_type.
    """
    path = Path(path)
    root = _parse_xml(path, "an IKTaskSet .xml")
    el = root if root.tag == "IKTaskSet" else root.find("IKTaskSet")
    if el is None:
        raise DataError(f"{path}: no <IKTaskSet> element (root is <{root.tag}>)")
    el, tpath = _task_set_element(el, path.parent, path)
    markers, coords = _parse_tasks(el, tpath)
    return IKTaskSet(markers, coords, None, el.get("name", ""), tpath)


def read_ik_setup(path: PathLike) -> IKSetup:
    """Read an OpenSim InverseKinematicsTool setup file.

    Args:
        path: the setup .xml (root ``<OpenSimDocument>`` with an ``<InverseKinematicsTool>``,
            or the tool element itself).

    Returns:
        The :class:`IKSetup`, with file names resolved against the setup's folder.

    Raises:
        DataError: missing or malformed file, no InverseKinematicsTool, a time range that is
            not two increasing numbers, a non-numeric accuracy / weight, a bad flag or
            value_type, a coordinate task ``from_file`` without a coordinate file.
    """
    path = Path(path).resolve()
    root = _parse_xml(path, "an InverseKinematicsTool setup .xml")
    tool = root if root.tag == "InverseKinematicsTool" else root.find("InverseKinematicsTool")
    if tool is None:
        raise DataError(f"{path}: no <InverseKinematicsTool> element (root is <{root.tag}>; "
                        f"is this an IK setup file?)")
    base = path.parent
    where = f"{path}: InverseKinematicsTool '{tool.get('name', '')}'"

    tnode = tool.find("IKTaskSet")
    if tnode is not None:
        tnode, tpath = _task_set_element(tnode, base, path)
        markers, coords = _parse_tasks(tnode, tpath)
        tname = tnode.get("name", "")
    else:
        markers, coords, tname, tpath = (), (), "", path

    time_range = None
    ttext = _text(tool, "time_range")
    if ttext is not None:
        parts = ttext.split()
        if len(parts) != 2:
            raise DataError(f"{where}: <time_range> must hold two numbers (start end), got {ttext!r}")
        t0, t1 = (_float(p, where, "<time_range>") for p in parts)
        if t1 < t0:
            raise DataError(f"{where}: <time_range> end {t1:g} s is before start {t0:g} s")
        time_range = (t0, t1)

    atext = _text(tool, "accuracy")
    accuracy = 1e-5 if atext is None else _float(atext, where, "<accuracy>")
    if not accuracy > 0:
        raise DataError(f"{where}: <accuracy> must be > 0, got {accuracy:g}")
    ctext = _text(tool, "constraint_weight")
    constraint_weight = math.inf if ctext is None else _float(ctext, where, "<constraint_weight>")

    coordinate_file = _file(base, _text(tool, "coordinate_file"))
    if coordinate_file is None and any(c.apply and c.value_type == "from_file" for c in coords):
        names = [c.name for c in coords if c.apply and c.value_type == "from_file"]
        raise DataError(f"{where}: coordinate tasks {', '.join(names)} take their value "
                        f"from_file but <coordinate_file> is empty")
    results = _text(tool, "results_directory")
    ignored = tuple(t for t in ("input_directory",) if _text(tool, t) is not None)
    tasks = IKTaskSet(markers, coords, coordinate_file, tname, tpath)
    return IKSetup(
        path=path,
        name=tool.get("name", "") or path.stem,
        tasks=tasks,
        model_file=_file(base, _text(tool, "model_file")),
        marker_file=_file(base, _text(tool, "marker_file")),
        coordinate_file=coordinate_file,
        time_range=time_range,
        accuracy=accuracy,
        constraint_weight=constraint_weight,
        output_motion_file=_file(base, _text(tool, "output_motion_file")),
        results_directory=_file(base, results) if results else None,
        report_errors=_bool(_text(tool, "report_errors"), where, "<report_errors>", True),
        report_marker_locations=_bool(_text(tool, "report_marker_locations"), where,
                                      "<report_marker_locations>", False),
        ignored=ignored,
    )
