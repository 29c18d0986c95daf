"""OpenSim ScaleTool setup files and marker-set files.

A ScaleTool setup has three parts, run in this order by OpenSim::

    <ScaleTool name="subject01">
      <mass>72.6</mass>                               subject mass, kg (-1: keep the model's)
      <GenericModelMaker>                             1. the generic model and its markers
        <model_file>gait2392_simbody.osim</model_file>
        <marker_set_file>gait2392_Scale_MarkerSet.xml</marker_set_file>
      </GenericModelMaker>
      <ModelScaler>                                   2. scale factors, then Model::scale
        <scaling_order> measurements manualScale </scaling_order>
        <MeasurementSet> <Measurement name="thigh">  marker pairs -> factor -> bodies/axes
        <ScaleSet> <Scale> <scales>1.1 1.1 1.1</scales> <segment>femur_r</segment>
        <marker_file>static.trc</marker_file> <time_range>1 2</time_range>
        <preserve_mass_distribution>true</preserve_mass_distribution>
      </ModelScaler>
      <MarkerPlacer>                                  3. static IK, then move the markers
        <IKTaskSet> ... </IKTaskSet> <marker_file>static.trc</marker_file>
        <time_range>1 2</time_range> <max_marker_movement>-1</max_marker_movement>
      </MarkerPlacer>
    </ScaleTool>

Semantics kept from OpenSim 4.6 (``ScaleTool``, ``GenericModelMaker``, ``ModelScaler``,
``Measurement``, ``MarkerPlacer``):

- relative file names resolve against the setup's folder; an empty name or ``Unassigned``
  means "none";
- ``apply`` defaults to true for the ModelScaler, MarkerPlacer, each Measurement and Scale;
  ``preserve_mass_distribution`` defaults to false, ``mass`` to -1 (no normalisation),
  ``max_marker_movement`` to -1 (no check);
- ``scaling_order`` tokens are ``measurements`` and ``manualScale`` (anything else is an
  error, as in OpenSim); a BodyScale's ``axes`` are any of X Y Z (case-insensitive);
- a marker-set file (``<MarkerSet>``) may be in the OpenSim 3 form (``<body>torso</body>``)
  or the 4 form (``<socket_parent_frame>/bodyset/torso</socket_parent_frame>``).
"""
from __future__ import annotations

import math
import xml.etree.ElementTree as ET
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biomech.errors import DataError
from biomech.io.ik_setup import IKTaskSet, _bool, _file, _float, _parse_tasks, _parse_xml, _task_set_element, _text
from biomech.io.storage import PathLike

__all__ = ["Measurement", "ManualScale", "ModelScalerSetup", "MarkerPlacerSetup", "ScaleSetup",
           "SetupMarker", "read_scale_setup", "read_marker_set"]

SCALING_STEPS = ("measurements", "manualScale")


@dataclass(frozen=True)
class Measurement:
    """One measurement: the mean ratio (experimental / model distance) of its marker pairs
    becomes the scale factor of the listed bodies along the listed axes.

    Attributes:
        name: the Measurement's name.
        apply: whether it is used.
        marker_pairs: ((marker_a, marker_b), ...).
        body_scales: ((body, axes), ...), axes a string of X, Y, Z (e.g. "XYZ").
    """

    name: str
    apply: bool
    marker_pairs: tuple
    body_scales: tuple


@dataclass(frozen=True)
class ManualScale:
    """A manual scale: ``factors`` (3,) along X, Y, Z of frame ``segment``."""

    segment: str
    factors: np.ndarray
    apply: bool = True


@dataclass(frozen=True)
class ModelScalerSetup:
    """The ModelScaler part of a ScaleTool setup (see the module docstring)."""

    apply: bool = True
    scaling_order: tuple = ()
    measurements: tuple = ()
    manual_scales: tuple = ()
    marker_file: Path | None = None
    time_range: tuple | None = None
    preserve_mass_distribution: bool = False
    output_model_file: Path | None = None
    output_scale_file: Path | None = None


@dataclass(frozen=True)
class MarkerPlacerSetup:
    """The MarkerPlacer part: IK tasks of the static pose and where to find it.

    ``max_marker_movement`` is in the units of the marker file (OpenSim compares it before
    converting units); negative means no check.
    """

    apply: bool = True
    tasks: IKTaskSet = field(default_factory=IKTaskSet)
    marker_file: Path | None = None
    coordinate_file: Path | None = None
    time_range: tuple | None = None
    max_marker_movement: float = -1.0
    output_motion_file: Path | None = None
    output_model_file: Path | None = None
    output_marker_file: Path | None = None


@dataclass(frozen=True)
class ScaleSetup:
    """A ScaleTool setup; file names are absolute (resolved against the setup's folder).

    Attributes:
        path: the setup file.
        name: the tool's name (OpenSim names the scaled model after it).
        mass: subject mass, kg; <= 0 keeps the scaled model's mass.
        height, age: informational (OpenSim does not use them).
        model_file, marker_set_file: the GenericModelMaker's files (None when not given).
        scaler, placer: the ModelScaler and MarkerPlacer parts (None when absent).
    """

    path: Path
    name: str
    mass: float = -1.0
    height: float = -1.0
    age: float = -1.0
    model_file: Path | None = None
    marker_set_file: Path | None = None
    scaler: ModelScalerSetup | None = None
    placer: MarkerPlacerSetup | None = None


@dataclass(frozen=True)
class SetupMarker:
    """A marker of a marker-set file: ``frame`` is the frame reference as written (a body
    name in the OpenSim 3 form, a component path in the 4 form), ``location`` (3,) in m in
    that frame."""

    name: str
    frame: str
    location: np.ndarray
    fixed: bool = False


# --------------------------------------------------------------------------- helpers


def _time_range(node: ET.Element, where: str) -> tuple | None:
    text = _text(node, "time_range")
    if text is None:
        return None
    parts = text.split()
    if len(parts) != 2:
        raise DataError(f"{where}: <time_range> must hold two numbers (start end), got {text!r}")
    t0, t1 = (_float(p, where, "<time_range>") for p in parts)
    if t1 < t0:
        raise DataError(f"{where}: <time_range> end {t1:g} s is before start {t0:g} s")
    return (t0, t1)


def _objects(node: ET.Element | None, tag: str) -> list[ET.Element]:
    if node is None:
        return []
    objects = node.find("objects")
    return [] if objects is None else [e for e in objects if isinstance(e.tag, str) and e.tag == tag]


def _measurement(el: ET.Element, where: str) -> Measurement:
    name = (el.get("name") or "").strip()
    who = f"{where}: Measurement '{name}'"
    pairs = []
    for mp in _objects(el.find("MarkerPairSet"), "MarkerPair"):
        names = (_text(mp, "markers") or "").split()
        if len(names) != 2:
            raise DataError(f"{who}: a MarkerPair must name two markers, got {names!r}")
        pairs.append((names[0], names[1]))
    bodies = []
    for bs in _objects(el.find("BodyScaleSet"), "BodyScale"):
        body = (bs.get("name") or "").strip()
        axes = "".join((_text(bs, "axes") or "").split()).upper()
        if not body:
            raise DataError(f"{who}: a BodyScale has no name (the body to scale)")
        if not axes or set(axes) - set("XYZ"):
            raise DataError(f"{who}: BodyScale '{body}' <axes> must be some of X Y Z, got "
                            f"{_text(bs, 'axes')!r}")
        bodies.append((body, axes))
    return Measurement(name, _bool(_text(el, "apply"), who, "<apply>", True), tuple(pairs), tuple(bodies))


def _manual_scale(el: ET.Element, where: str) -> ManualScale:
    segment = _text(el, "segment")
    who = f"{where}: Scale '{segment or el.get('name', '')}'"
    if segment is None:
        raise DataError(f"{who}: missing <segment> (the frame to scale)")
    text = _text(el, "scales") or ""
    factors = np.array([_float(v, who, "<scales>") for v in text.split()])
    if factors.size != 3:
        raise DataError(f"{who}: <scales> must hold three factors (X Y Z), got {text!r}")
    return ManualScale(segment, factors, _bool(_text(el, "apply"), who, "<apply>", True))


def _scaler(node: ET.Element, base: Path, path: Path) -> ModelScalerSetup:
    where = f"{path}: ModelScaler"
    order = tuple((_text(node, "scaling_order") or "").split())
    for step in order:
        if step not in SCALING_STEPS:
            raise DataError(f"{where}: <scaling_order> token {step!r} unknown (expected "
                            f"'measurements' or 'manualScale')")
    measurements = tuple(_measurement(m, where) for m in _objects(node.find("MeasurementSet"), "Measurement"))
    manual = tuple(_manual_scale(s, where) for s in _objects(node.find("ScaleSet"), "Scale"))
    return ModelScalerSetup(
        apply=_bool(_text(node, "apply"), where, "<apply>", True),
        scaling_order=order, measurements=measurements, manual_scales=manual,
        marker_file=_file(base, _text(node, "marker_file")),
        time_range=_time_range(node, where),
        preserve_mass_distribution=_bool(_text(node, "preserve_mass_distribution"), where,
                                         "<preserve_mass_distribution>", False),
        output_model_file=_file(base, _text(node, "output_model_file")),
        output_scale_file=_file(base, _text(node, "output_scale_file")))


def _placer(node: ET.Element, base: Path, path: Path) -> MarkerPlacerSetup:
    where = f"{path}: MarkerPlacer"
    tnode = node.find("IKTaskSet")
    coordinate_file = _file(base, _text(node, "coordinate_file"))
    if tnode is not None:
        tnode, tpath = _task_set_element(tnode, base, path)
        markers, coords = _parse_tasks(tnode, tpath)
        tasks = IKTaskSet(markers, coords, coordinate_file, tnode.get("name", ""), tpath)
    else:
        tasks = IKTaskSet((), (), coordinate_file, "", path)
    if coordinate_file is None and any(c.apply and c.value_type == "from_file" for c in tasks.coordinate_tasks):
        names = [c.name for c in tasks.coordinate_tasks if c.apply and c.value_type == "from_file"]
        raise DataError(f"{where}: coordinate tasks {', '.join(names)} take their value from_file "
                        f"but <coordinate_file> is empty")
    mtext = _text(node, "max_marker_movement")
    return MarkerPlacerSetup(
        apply=_bool(_text(node, "apply"), where, "<apply>", True),
        tasks=tasks, marker_file=_file(base, _text(node, "marker_file")),
        coordinate_file=coordinate_file, time_range=_time_range(node, where),
        max_marker_movement=-1.0 if mtext is None else _float(mtext, where, "<max_marker_movement>"),
        output_motion_file=_file(base, _text(node, "output_motion_file")),
        output_model_file=_file(base, _text(node, "output_model_file")),
        output_marker_file=_file(base, _text(node, "output_marker_file")))


# --------------------------------------------------------------------------- readers


def read_scale_setup(path: PathLike) -> ScaleSetup:
    """Read an OpenSim ScaleTool setup file.

    Args:
        path: the setup .xml (``<OpenSimDocument>`` holding a ``<ScaleTool>``, or the tool
            element itself).

    Returns:
        The :class:`ScaleSetup`, with file names resolved against the setup's folder.

    Raises:
        DataError: missing or malformed file, no ScaleTool, an unknown scaling_order token, a
            Scale without three factors or a segment, a MarkerPair without two markers, a
            BodyScale with bad axes, a non-numeric mass or time range, a bad flag.
    """
    path = Path(path).resolve()
    root = _parse_xml(path, "a ScaleTool setup .xml")
    tool = root if root.tag == "ScaleTool" else root.find("ScaleTool")
    if tool is None:
        raise DataError(f"{path}: no <ScaleTool> element (root is <{root.tag}>; is this a scale setup file?)")
    base = path.parent
    where = f"{path}: ScaleTool '{tool.get('name', '')}'"

    def number(tag: str) -> float:
        text = _text(tool, tag)
        return -1.0 if text is None else _float(text, where, f"<{tag}>")

    mass = number("mass")
    if not math.isfinite(mass):
        raise DataError(f"{where}: <mass> must be finite, got {mass}")
    gmm = tool.find("GenericModelMaker")
    scaler = tool.find("ModelScaler")
    placer = tool.find("MarkerPlacer")
    return ScaleSetup(
        path=path, name=tool.get("name", "") or path.stem, mass=mass, height=number("height"),
        age=number("age"),
        model_file=None if gmm is None else _file(base, _text(gmm, "model_file")),
        marker_set_file=None if gmm is None else _file(base, _text(gmm, "marker_set_file")),
        scaler=None if scaler is None else _scaler(scaler, base, path),
        placer=None if placer is None else _placer(placer, base, path))


def read_marker_set(path: PathLike) -> tuple:
    """The markers of an OpenSim MarkerSet file, in file order (tuple of :class:`SetupMarker`).

    Raises:
        DataError: missing or malformed file, no MarkerSet, a marker without a name or a
            frame, a location that is not three numbers, a duplicated name.
    """
    path = Path(path).resolve()
    root = _parse_xml(path, "a MarkerSet .xml")
    mset = root if root.tag == "MarkerSet" else root.find("MarkerSet")
    if mset is None:
        raise DataError(f"{path}: no <MarkerSet> element (root is <{root.tag}>)")
    out, seen = [], set()
    for el in _objects(mset, "Marker"):
        name = (el.get("name") or "").strip()
        who = f"{path}: Marker '{name}'"
        if not name:
            raise DataError(f"{path}: a <Marker> has no name attribute")
        if name in seen:
            raise DataError(f"{who}: appears twice in the MarkerSet")
        seen.add(name)
        frame = _text(el, "socket_parent_frame") or _text(el, "body")
        if frame is None:
            raise DataError(f"{who}: missing <socket_parent_frame> (or <body>)")
        text = _text(el, "location") or "0 0 0"
        loc = np.array([_float(v, who, "<location>") for v in text.split()])
        if loc.size != 3:
            raise DataError(f"{who}: <location> must hold three numbers, got {text!r}")
        out.append(SetupMarker(name, frame, loc, _bool(_text(el, "fixed"), who, "<fixed>", False)))
    return tuple(out)
