"""An .osim file as an editable XML document, written back in OpenSim 4 form.

:class:`OsimDocument` keeps the whole file (comments included) as an ElementTree, finds the
components that tools edit (bodies, frames, joints, markers, path points, wrap objects,
muscles), edits their properties and writes the file back, so everything biomech does not
touch stays exactly as OpenSim wrote it. Frame references are resolved with the same rules
as the importer (:class:`biomech.io.osim.OsimReader`).

Numbers are written with Python's shortest round-trip repr (17 significant digits at most,
as OpenSim prints them).
"""
from __future__ import annotations

import copy
import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np

from biomech.errors import ModelError
from biomech.io.osim import OsimReader
from biomech.io.osim_functions import FUNCTION_TAGS

__all__ = ["OsimDocument", "format_number", "format_vector"]

# OpenSim writes nested class names such as <HuntCrossleyForce::ContactParametersSet>, which
# are not XML names: they are renamed on reading (as OsimReader does) and back on writing.
_SCOPED_TAG = re.compile(rb"<(/?)([A-Za-z_][\w.]*)::([\w.:]+)")
_RENAMED = re.compile(r"<(/?)([A-Za-z_][\w.]*?)__([\w.]+)")


def format_number(x: float) -> str:
    """Shortest text that reads back as exactly ``x``."""
    x = float(x)
    if x == 0.0:
        return "0"
    if x.is_integer() and abs(x) < 1e16:
        return str(int(x))
    return repr(x)


def format_vector(v) -> str:
    return " ".join(format_number(x) for x in np.ravel(v))


class OsimDocument:
    """An OpenSim model file held for editing.

    Attributes:
        path: the file read.
        tree: the ElementTree (root ``<OpenSimDocument>``).
        model: the ``<Model>`` element.
    """

    def __init__(self, path, tree: ET.ElementTree, renamed: set[str]):
        self.path = Path(path)
        self.tree = tree
        self.model = tree.getroot().find("Model")
        self._renamed = set(renamed)
        self.reader = self._make_reader()

    # ------------------------------------------------------------------ in and out
    @classmethod
    def read(cls, path) -> "OsimDocument":
        """Parse an OpenSim 4.x .osim file (ModelError if missing, malformed or not 4.x)."""
        path = Path(path)
        OsimReader(str(path))  # the importer's checks: exists, XML, OpenSimDocument, 4.x
        raw = path.read_bytes()
        renamed = {f"{m.group(2).decode()}__{m.group(3).decode()}" for m in _SCOPED_TAG.finditer(raw)}
        raw = _SCOPED_TAG.sub(rb"<\1\2__\3", raw)
        parser = ET.XMLParser(target=ET.TreeBuilder(insert_comments=True))
        root = ET.fromstring(raw, parser=parser)
        return cls(path, ET.ElementTree(root), renamed)

    def copy(self) -> "OsimDocument":
        """An independent copy (edits of one do not touch the other)."""
        return OsimDocument(self.path, ET.ElementTree(copy.deepcopy(self.tree.getroot())), self._renamed)

    def to_string(self) -> str:
        root = copy.deepcopy(self.tree.getroot())
        ET.indent(root, space="\t")
        text = ET.tostring(root, encoding="unicode")
        if self._renamed:
            def back(m):
                name = f"{m.group(2)}__{m.group(3)}"
                if name in self._renamed:
                    return f"<{m.group(1)}{m.group(2)}::{m.group(3)}"
                return m.group(0)
            text = _RENAMED.sub(back, text)
        return '<?xml version="1.0" encoding="UTF-8" ?>\n' + text + "\n"

    def write(self, path) -> Path:
        """Write the document to ``path`` (folders created); returns the path."""
        path = Path(path)
        path.parent.mkdir(parents=True, exist_ok=True)
        path.write_text(self.to_string(), encoding="utf-8")
        return path

    def _make_reader(self) -> OsimReader:
        """An OsimReader over this tree (the importer's frame index and resolution rules)."""
        r = OsimReader.__new__(OsimReader)
        r.path = str(self.path)
        r.fname = os.path.basename(r.path)
        r.version = int(self.tree.getroot().get("Version", "0") or 0)
        r.model = self.model
        r.name = self.model.get("name", os.path.splitext(r.fname)[0])
        r._index_components()
        return r

    def reindex(self) -> None:
        """Rebuild the frame index after components were added or removed."""
        self.reader = self._make_reader()

    def err(self, msg: str) -> ModelError:
        return ModelError(f"{self.path.name}: {msg}")

    # ------------------------------------------------------------------ lookups
    @property
    def name(self) -> str:
        return self.model.get("name", "")

    def set_name(self, name: str) -> None:
        self.model.set("name", name)

    def bodies(self) -> dict[str, ET.Element]:
        """{body name: <Body>} in BodySet order."""
        return dict(self.reader.body_elems)

    def frame_body(self, ref: str, owner: str, who: str) -> tuple[str, np.ndarray]:
        """(base body name or "ground", X_body_frame 4x4) of the frame ``ref`` found at
        component path ``owner``."""
        return self.reader.resolve_frame(ref, owner, who)

    def frames(self):
        """Every physical frame: yields (component path, kind, element) with kind "ground",
        "body" or "offset" (ground's element is the <Ground> element)."""
        for path, (kind, elem, _owner) in self.reader.frames.items():
            if kind == "ground":
                elem = self.model.find("Ground")
                if elem is None:
                    continue
            yield path, kind, elem

    def frame_base_body(self, path: str) -> str:
        """Base body ("ground" for ground) of the frame at component path ``path``."""
        return self.reader.resolve_frame(path, "", f"frame {path!r}")[0]

    def joints(self) -> list[ET.Element]:
        return [j for j in self.model.findall("JointSet/objects/*") if isinstance(j.tag, str)]

    def forces(self) -> list[ET.Element]:
        return [f for f in self.model.findall("ForceSet/objects/*") if isinstance(f.tag, str)]

    def markers(self) -> list[ET.Element]:
        return list(self.model.findall("MarkerSet/objects/Marker"))

    def marker(self, name: str) -> ET.Element | None:
        for m in self.markers():
            if m.get("name") == name:
                return m
        return None

    # ------------------------------------------------------------------ properties
    def vector(self, elem: ET.Element, tag: str, n: int, default=None, who: str = "") -> np.ndarray:
        """Property ``tag`` of ``elem`` as n floats (``default`` when absent)."""
        text = elem.findtext(tag)
        if text is None or not text.strip():
            if default is None:
                raise self.err(f"{who or elem.tag}: missing <{tag}>")
            return np.array(default, dtype=float)
        try:
            v = np.array([float(t) for t in text.split()])
        except ValueError:
            raise self.err(f"{who or elem.tag}: <{tag}> must hold {n} numbers, got {text.strip()!r}") from None
        if v.size != n:
            raise self.err(f"{who or elem.tag}: <{tag}> must hold {n} numbers, got {v.size}")
        return v

    def number(self, elem: ET.Element, tag: str, default=None, who: str = "") -> float:
        return float(self.vector(elem, tag, 1, None if default is None else [default], who)[0])

    @staticmethod
    def set_property(elem: ET.Element, tag: str, value) -> ET.Element:
        """Set property ``tag`` of ``elem`` (created at the end when absent) to a number or
        vector (or a string); returns the property element."""
        child = elem.find(tag)
        if child is None:
            child = ET.SubElement(elem, tag)
        if isinstance(value, str):
            child.text = value
        elif np.ndim(value) == 0:
            child.text = format_number(value)
        else:
            child.text = format_vector(value)
        return child

    # ------------------------------------------------------------------ functions
    @staticmethod
    def function_slot(holder: ET.Element, prop: str) -> tuple[ET.Element, ET.Element] | None:
        """(container, function element) of function property ``prop`` of ``holder``: either
        ``<SimmSpline name="prop">`` directly under holder, or ``<prop><SimmSpline>`` (the
        container is then the ``<prop>`` element)."""
        for child in holder:
            if isinstance(child.tag, str) and child.get("name") == prop and child.tag in FUNCTION_TAGS:
                return holder, child
        wrapper = holder.find(prop)
        if wrapper is not None:
            for child in wrapper:
                if isinstance(child.tag, str) and (child.tag in FUNCTION_TAGS or child.tag[0].isupper()):
                    return wrapper, child
        return None

    @staticmethod
    def multiply_function(container: ET.Element, function: ET.Element, scale: float) -> ET.Element:
        """Replace ``function`` (a child of ``container``) by scale * function, as OpenSim's
        scaling does: a MultiplierFunction's own scale is multiplied, any other function is
        wrapped in a new MultiplierFunction. Returns the MultiplierFunction element."""
        if function.tag == "MultiplierFunction":
            s = float((function.findtext("scale") or "1").strip())
            OsimDocument.set_property(function, "scale", s * scale)
            return function
        index = list(container).index(function)
        mf = ET.Element("MultiplierFunction")
        if function.get("name") is not None:
            mf.set("name", function.get("name"))
        inner = ET.SubElement(mf, "function")
        inner.append(function)
        ET.SubElement(mf, "scale").text = format_number(scale)
        mf.tail = function.tail
        container.remove(function)
        container.insert(index, mf)
        return mf

    # ------------------------------------------------------------------ markers
    def marker_set(self) -> ET.Element:
        """The model's MarkerSet/objects element (created when absent)."""
        mset = self.model.find("MarkerSet")
        if mset is None:
            mset = ET.SubElement(self.model, "MarkerSet", name="markerset")
        objects = mset.find("objects")
        if objects is None:
            objects = ET.SubElement(mset, "objects")
        return objects

    def put_marker(self, name: str, frame: str, location, fixed: bool) -> ET.Element:
        """Add marker ``name`` (OpenSim's Model::updateMarkerSet: an existing marker of that
        name is removed and the new one appended). ``frame`` is a frame reference; a bare
        body name (OpenSim 3 marker files) becomes ``/bodyset/<name>``."""
        if not frame.startswith("/") and "/" not in frame:
            frame = "/ground" if frame == "ground" else f"/bodyset/{frame}"
        self.frame_body(frame, "/markerset", f"Marker {name!r}")  # raises if the frame is unknown
        self.remove_markers([name])
        m = ET.SubElement(self.marker_set(), "Marker", name=name)
        ET.SubElement(m, "socket_parent_frame").text = frame
        ET.SubElement(m, "location").text = format_vector(location)
        ET.SubElement(m, "fixed").text = "true" if fixed else "false"
        return m

    def remove_markers(self, names) -> int:
        """Remove the markers named; returns how many were removed."""
        names = set(names)
        objects = self.model.find("MarkerSet/objects")
        if objects is None:
            return 0
        gone = [m for m in objects.findall("Marker") if m.get("name") in names]
        for m in gone:
            objects.remove(m)
        return len(gone)
