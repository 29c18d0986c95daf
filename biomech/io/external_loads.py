"""External loads: OpenSim's ExternalLoads .xml together with the data file it names.

An ExternalLoads file lists ExternalForce objects. Each says which body the load is
applied to, in which frames the force vector and the point are expressed, and which
columns of the data file (usually a GRF .mot) hold the force, point and torque::

    <ExternalLoads name="WalkingGRF">
      <objects>
        <ExternalForce name="right">
          <applied_to_body>calcn_r</applied_to_body>
          <force_expressed_in_body>ground</force_expressed_in_body>
          <point_expressed_in_body>ground</point_expressed_in_body>
          <force_identifier>ground_force_v</force_identifier>
          <point_identifier>ground_force_p</point_identifier>
          <torque_identifier>ground_torque_</torque_identifier>
        </ExternalForce>
      </objects>
      <datafile>subject01_walk_grf.mot</datafile>
    </ExternalLoads>

Identifier convention (OpenSim's ExternalForce): an identifier names three columns,
the identifier followed by ``x``, ``y`` and ``z`` (``ground_force_v`` ->
``ground_force_vx``, ``ground_force_vy``, ``ground_force_vz``; ``ground_torque_`` ->
``ground_torque_x``, ...). When those exact labels are absent, OpenSim's own rule is
used: the columns whose labels start with the identifier, if there are exactly three,
in file order.

Units: forces in N, points in m, torques in N m. OpenSim GRF files are in metres;
when the data file's header declares ``units=mm`` (or cm) the points are converted to
metres and the torques from N mm (N cm) to N m.
"""
from __future__ import annotations

import os
import warnings
import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np

import biomech.validate as validate
from biomech.errors import DataError
from biomech.io.atomic import atomic_path
from biomech.io.storage import PathLike, Table, read_storage

__all__ = ["ExternalForce", "ExternalLoads", "external_loads_datafiles", "read_external_loads",
           "write_external_loads"]

# Properties of old OpenSim versions that this reader does not apply.
_IGNORED_PROPERTIES = ("external_loads_model_kinematics_file",
                       "lowpass_cutoff_frequency_for_load_kinematics")
_LENGTH_SCALE = {"m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
                 "mm": 1e-3, "millimeter": 1e-3, "millimeters": 1e-3, "millimetre": 1e-3,
                 "millimetres": 1e-3, "cm": 1e-2, "centimeter": 1e-2, "centimeters": 1e-2,
                 "centimetre": 1e-2, "centimetres": 1e-2}
_UNIT_KEYS = ("units", "length_units", "point_units")


@dataclass
class ExternalForce:
    """One external load, sampled at the data file's time stamps.

    Attributes:
        name: the ExternalForce's name in the XML.
        applied_to_body: body the load acts on.
        force_expressed_in_body: body (frame) the force and torque vectors are expressed in.
        point_expressed_in_body: body (frame) the point of application is expressed in.
        force: (n, 3) force in N. Zeros when the XML gives only a torque.
        point: (n, 3) point of application in m, or None when the XML gives no point
            identifier (OpenSim then applies the force at the body's origin).
        torque: (n, 3) free torque in N m, or None when the XML gives no torque identifier.
        force_identifier, point_identifier, torque_identifier: the identifiers as in the
            XML (None when absent).
        force_columns, point_columns, torque_columns: the data-file labels used.
    """

    name: str
    applied_to_body: str
    force_expressed_in_body: str
    point_expressed_in_body: str
    force: np.ndarray
    point: np.ndarray | None
    torque: np.ndarray | None
    force_identifier: str | None = None
    point_identifier: str | None = None
    torque_identifier: str | None = None
    force_columns: tuple[str, ...] = ()
    point_columns: tuple[str, ...] = ()
    torque_columns: tuple[str, ...] = ()


@dataclass
class ExternalLoads:
    """The external loads of a trial.

    Attributes:
        path: the ExternalLoads .xml read.
        time: (n,) time stamps in s of the data file.
        forces: the enabled ExternalForce entries, in XML order.
        name: the ExternalLoads name in the XML.
        datafile: the data file the values came from.
    """

    path: str
    time: np.ndarray
    forces: list[ExternalForce]
    name: str = ""
    datafile: str = ""

    def force(self, name: str) -> ExternalForce:
        """The ExternalForce called ``name``; DataError listing the names if absent."""
        for f in self.forces:
            if f.name == name:
                return f
        raise DataError(f"{self.path}: no ExternalForce '{name}' "
                        f"(has: {', '.join(f.name for f in self.forces)})")


def _text(element: ET.Element, tag: str) -> str | None:
    """Stripped text of the direct child ``tag``; None when absent or empty."""
    child = element.find(tag)
    if child is None or child.text is None or not child.text.strip():
        return None
    return child.text.strip()


def _parse_xml(xml_path: Path) -> ET.Element:
    if not xml_path.exists():
        raise DataError(f"{xml_path}: file not found")
    if xml_path.is_dir():
        raise DataError(f"{xml_path}: is a directory, expected an ExternalLoads .xml")
    try:
        return ET.parse(xml_path).getroot()
    except ET.ParseError as exc:
        line, column = getattr(exc, "position", (None, None))
        raise DataError(f"{xml_path}, line {line}, column {column}: not well-formed XML "
                        f"({str(exc).split(':')[0]})") from None
    except OSError as exc:
        raise DataError(f"{xml_path}: cannot be read ({exc.strerror or exc})") from None


def _length_scale(table: Table) -> float:
    """Metres per length unit declared in the data file's header (1 when undeclared)."""
    for key, value in table.header.items():
        if key.lower() in _UNIT_KEYS:
            unit = value.strip().lower()
            if unit not in _LENGTH_SCALE:
                raise DataError(f"{table.path}: header {key}={value!r}, expected a length "
                                f"unit (m, mm, cm)")
            return _LENGTH_SCALE[unit]
    return 1.0


def _vector_columns(table: Table, identifier: str, xml_path: Path, force_name: str,
                    kind: str) -> tuple[str, str, str]:
    """Labels of the three columns an identifier names (see the module docstring)."""
    exact = tuple(identifier + axis for axis in "xyz")
    if all(table.has(label) for label in exact):
        return exact
    prefixed = tuple(label for label in table.labels if label.startswith(identifier))
    if len(prefixed) == 3:
        return prefixed
    found = f"; columns starting with it: {', '.join(prefixed)}" if prefixed else ""
    raise DataError(
        f"{xml_path}: ExternalForce '{force_name}': {kind}_identifier '{identifier}' "
        f"expects columns {', '.join(exact)} in {table.path}, not found{found} "
        f"(has: {', '.join(table.labels)})")


def _resolve_datafile(loads: ET.Element, xml_path: Path,
                      force_elements: list[ET.Element], datafile: PathLike | None) -> Path:
    if datafile is not None:
        return Path(datafile)
    name = _text(loads, "datafile")
    if name is None:
        # Fall back to a data_source_name shared by every force (old files).
        sources = {_text(f, "data_source_name") for f in force_elements}
        sources.discard(None)
        sources.discard("Unassigned")
        if len(sources) == 1:
            name = sources.pop()
        else:
            raise DataError(f"{xml_path}: <datafile> is missing or empty and no single "
                            f"data_source_name is given; pass datafile= explicitly")
    candidate = Path(name)
    if candidate.is_absolute():
        return candidate
    return Path(os.path.normpath(xml_path.parent / candidate))


def external_loads_datafiles(xml_path: PathLike) -> list[str]:
    """Every data file an ExternalLoads .xml makes the reader depend on, resolved as
    :func:`read_external_loads` resolves them: ``<datafile>``, else the forces' shared
    ``<data_source_name>``, plus any other ``data_source_name`` that names an existing file
    (for a fingerprint: a change in any of them must rerun the trial). [] when the XML
    cannot be read (the reader says why)."""
    xml_path = Path(xml_path)
    try:
        root = _parse_xml(xml_path)
    except DataError:
        return []
    loads = root if root.tag == "ExternalLoads" else root.find(".//ExternalLoads")
    if loads is None:
        return []
    forces = list(loads.iter("ExternalForce"))
    out = []
    try:
        out.append(str(_resolve_datafile(loads, xml_path, forces, None)))
    except DataError:
        pass
    for f in forces:
        name = _text(f, "data_source_name")
        if name and name != "Unassigned":
            p = Path(name) if Path(name).is_absolute() else Path(os.path.normpath(xml_path.parent / name))
            if p.is_file() and str(p) not in out:
                out.append(str(p))
    return out


#: Data rows read beyond each end of a ``window``: the natural cubic spline's end conditions
#: reach into the data by a factor 2 - sqrt(3) ~ 0.27 per sample, so 32 samples away they
#: move the values by ~5e-19 relative, far below rounding.
WINDOW_MARGIN = 32


# Over 100 lines: each ExternalForce element's fields checked against its data file with a precise error.
def read_external_loads(xml_path: PathLike, datafile: PathLike | None = None, *,
                        window: tuple[float, float] | None = None) -> ExternalLoads:
    """Read an OpenSim ExternalLoads .xml and the data file it refers to.

    Args:
        xml_path: the ExternalLoads file (``<ExternalLoads>`` at the root or inside
            ``<OpenSimDocument>``).
        datafile: data file to use instead of the XML's ``<datafile>`` (which is resolved
            relative to the XML's folder).
        window: (lo, hi) s: only the data rows needed to interpolate the loads within it
            are read (those inside and :data:`WINDOW_MARGIN` more on each side, see
            :func:`~biomech.io.storage.read_storage`); the whole file when the window
            reaches its ends.

    Returns:
        An :class:`ExternalLoads` with one :class:`ExternalForce` per enabled
        ``<ExternalForce>``: force (n, 3) N, point (n, 3) m or None, torque (n, 3) N m
        or None, at the data file's ``time`` (n,).

    Raises:
        DataError: the XML is missing or not well-formed, has no ``<ExternalLoads>``, a
            force has no ``applied_to_body`` or neither force nor torque identifier, an
            identifier's columns are missing from the data file (the message names the
            XML, the force and the expected columns), or the data file cannot be read.

    Warns:
        UserWarning: for the obsolete properties ``external_loads_model_kinematics_file``
            and ``lowpass_cutoff_frequency_for_load_kinematics`` (ignored), for disabled
            forces (skipped), for objects other than ExternalForce (skipped), and for a
            file with no force at all.
    """
    xml_path = Path(xml_path)
    root = _parse_xml(xml_path)
    loads = root if root.tag == "ExternalLoads" else root.find(".//ExternalLoads")
    if loads is None:
        raise DataError(f"{xml_path}: no <ExternalLoads> element (root is <{root.tag}>); "
                        f"expected an OpenSim ExternalLoads file")

    for prop in _IGNORED_PROPERTIES:
        value = _text(loads, prop)
        if value is not None and not (prop.startswith("lowpass") and value.startswith("-")):
            warnings.warn(f"{xml_path}: <{prop}> = {value!r} is an obsolete OpenSim property "
                          f"and is ignored (filter and align the data before loading)",
                          UserWarning, stacklevel=2)

    objects = loads.find("objects")
    elements = [] if objects is None else list(objects)
    force_elements = []
    for element in elements:
        if element.tag != "ExternalForce":
            warnings.warn(f"{xml_path}: <{element.tag} name={element.get('name')!r}> in "
                          f"ExternalLoads is not an ExternalForce; skipped",
                          UserWarning, stacklevel=2)
            continue
        force_elements.append(element)

    data_path = _resolve_datafile(loads, xml_path, force_elements, datafile)
    if not data_path.exists():
        raise DataError(f"{xml_path}: data file {data_path} not found")
    try:
        table = read_storage(data_path, window=window, margin=WINDOW_MARGIN)
    except DataError as exc:
        raise DataError(f"{xml_path}: its data file cannot be read: {exc}") from None
    scale = _length_scale(table)

    forces: list[ExternalForce] = []
    for index, element in enumerate(force_elements):
        name = element.get("name") or f"ExternalForce[{index}]"
        disabled = (_text(element, "isDisabled") or "false").lower() in ("true", "1", "yes")
        applies = (_text(element, "appliesForce") or "true").lower() in ("true", "1", "yes")
        if disabled or not applies:
            warnings.warn(f"{xml_path}: ExternalForce '{name}' is disabled; skipped",
                          UserWarning, stacklevel=2)
            continue
        body = _text(element, "applied_to_body")
        if body is None:
            raise DataError(f"{xml_path}: ExternalForce '{name}' has no <applied_to_body>; "
                            f"expected the name of the body the load acts on")
        force_id = _text(element, "force_identifier")
        point_id = _text(element, "point_identifier")
        torque_id = _text(element, "torque_identifier")
        if force_id is None and torque_id is None:
            raise DataError(f"{xml_path}: ExternalForce '{name}' has neither "
                            f"<force_identifier> nor <torque_identifier>")
        force_cols = point_cols = torque_cols = ()
        if force_id is not None:
            force_cols = _vector_columns(table, force_id, xml_path, name, "force")
            force = table.columns(list(force_cols))
        else:
            force = np.zeros((table.n_rows, 3))
        point = torque = None
        if point_id is not None:
            point_cols = _vector_columns(table, point_id, xml_path, name, "point")
            point = table.columns(list(point_cols))
            if scale != 1.0:
                point = point * scale
        if torque_id is not None:
            torque_cols = _vector_columns(table, torque_id, xml_path, name, "torque")
            torque = table.columns(list(torque_cols))
            if scale != 1.0:
                torque = torque * scale
        for kind, values, cols in (("force", force, force_cols), ("point", point, point_cols),
                                   ("torque", torque, torque_cols)):
            if values is not None and len(cols):
                validate.plausible(values, cols, f"{data_path} (ExternalForce '{name}' of {xml_path})", kind,
                                   allow_nan=True)
        forces.append(ExternalForce(
            name=name, applied_to_body=body,
            force_expressed_in_body=_text(element, "force_expressed_in_body") or "ground",
            point_expressed_in_body=_text(element, "point_expressed_in_body") or "ground",
            force=force, point=point, torque=torque, force_identifier=force_id,
            point_identifier=point_id, torque_identifier=torque_id,
            force_columns=force_cols, point_columns=point_cols, torque_columns=torque_cols))
    if not forces:
        warnings.warn(f"{xml_path}: no enabled ExternalForce; the trial has no external loads",
                      UserWarning, stacklevel=2)
    return ExternalLoads(path=str(xml_path), time=table.time.copy(), forces=forces,
                         name=loads.get("name") or "", datafile=str(data_path))


# --------------------------------------------------------------------------- writing

_FORCE_KEYS_REQUIRED = ("name", "applied_to_body")
_FORCE_KEYS_OPTIONAL = ("force_expressed_in_body", "point_expressed_in_body",
                        "force_identifier", "point_identifier", "torque_identifier")


def write_external_loads(path: PathLike, forces: list[dict], datafile: PathLike, *,
                         name: str | None = None) -> Path:
    """Write an OpenSim ExternalLoads .xml (OpenSim 4 document, see the module docstring).

    Args:
        path: destination .xml.
        forces: one dict per ExternalForce with keys ``name``, ``applied_to_body`` and
            any of ``force_identifier``, ``point_identifier``, ``torque_identifier``
            (at least one of force/torque), ``force_expressed_in_body`` and
            ``point_expressed_in_body`` (both default to "ground").
        datafile: the data file the identifiers refer to, written as given (a bare
            file name is resolved by OpenSim relative to the .xml's folder).
        name: the ExternalLoads name; defaults to the file's stem.

    Returns:
        The path written.

    Raises:
        DataError: a force without name or body, with neither force nor torque
            identifier, with unknown keys, or two forces with the same name.
    """
    p = Path(path)
    seen: set[str] = set()
    root = ET.Element("OpenSimDocument", Version="40000")
    loads = ET.SubElement(root, "ExternalLoads", name=p.stem if name is None else str(name))
    objects = ET.SubElement(loads, "objects")
    for index, spec in enumerate(forces):
        unknown = set(spec) - set(_FORCE_KEYS_REQUIRED) - set(_FORCE_KEYS_OPTIONAL)
        if unknown:
            raise DataError(f"{p}: ExternalForce #{index + 1}: unknown keys {sorted(unknown)} "
                            f"(expected {', '.join(_FORCE_KEYS_REQUIRED + _FORCE_KEYS_OPTIONAL)})")
        for key in _FORCE_KEYS_REQUIRED:
            if not str(spec.get(key) or "").strip():
                raise DataError(f"{p}: ExternalForce #{index + 1}: no {key!r}")
        if not spec.get("force_identifier") and not spec.get("torque_identifier"):
            raise DataError(f"{p}: ExternalForce '{spec['name']}': needs a force_identifier "
                            f"or a torque_identifier")
        if spec["name"] in seen:
            raise DataError(f"{p}: two ExternalForces called '{spec['name']}'")
        seen.add(spec["name"])
        element = ET.SubElement(objects, "ExternalForce", name=str(spec["name"]))
        ET.SubElement(element, "applied_to_body").text = str(spec["applied_to_body"])
        for key in ("force_expressed_in_body", "point_expressed_in_body"):
            ET.SubElement(element, key).text = str(spec.get(key) or "ground")
        for key in ("force_identifier", "point_identifier", "torque_identifier"):
            if spec.get(key):
                ET.SubElement(element, key).text = str(spec[key])
    ET.SubElement(loads, "groups")
    ET.SubElement(loads, "datafile").text = str(datafile)
    ET.indent(root, space="    ")
    with atomic_path(p) as tmp:
        ET.ElementTree(root).write(tmp, encoding="UTF-8", xml_declaration=True)
    return p
