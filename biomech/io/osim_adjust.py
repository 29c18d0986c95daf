"""Writing an .osim model with changed mass properties (what OpenSim's RRATool writes as its
``output_model_file``): the source file with each named ``<Body>``'s ``<mass>`` and
``<mass_center>`` replaced; everything else is kept as it is, byte for byte where the source
text allows it (the values are substituted in the text; an element the text does not show
unambiguously, e.g. a body without a ``<mass_center>``, takes the parsed tree's serialization).
The file is written atomically (a reader sees the old file or the whole new one)."""
from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
from pathlib import Path

from biomech.errors import DataError
from biomech.io.atomic import atomic_write


def _values_text(values) -> str:
    return " ".join(repr(float(x)) for x in values)


def _substitute(text: str, edits: dict, name: str | None) -> str | None:
    """``text`` with each body's ``<tag>`` contents replaced, ``edits`` {(body, tag): (old text,
    new text)}, or None when a body's start tag or element is not found exactly once in it (a
    comment or an unusual layout: the caller serializes the tree instead)."""
    if name:
        return None
    spans = []
    for (body, tag), (old, new) in edits.items():
        starts = [m.end() for m in re.finditer(r'<Body\s[^>]*\bname\s*=\s*"' + re.escape(body) + r'"[^>]*>', text)]
        if len(starts) != 1:
            return None
        end = text.find("</Body>", starts[0])
        if end < 0:
            return None
        found = list(re.finditer(r"<" + tag + r">([^<]*)</" + tag + r">", text[starts[0]:end]))
        if len(found) != 1 or found[0].group(1).strip() != old:
            return None
        m = found[0]
        spans.append((starts[0] + m.start(1), starts[0] + m.end(1), new))
    spans.sort()
    out, pos = [], 0
    for a, b, new in spans:
        if a < pos:
            return None
        out += [text[pos:a], new]
        pos = b
    out.append(text[pos:])
    return "".join(out)


def write_adjusted_model(source, target, *, masses: dict | None = None, mass_centers: dict | None = None,
                         name: str | None = None) -> Path:
    """Copy the .osim ``source`` to ``target`` with ``masses`` {body: kg} and ``mass_centers``
    {body: (3,) m, body frame}; ``name`` renames the model. Returns the written path."""
    if not os.path.exists(str(source)):
        raise DataError(f"{source}: model file not found")
    raw = Path(source).read_bytes()
    try:
        root = ET.fromstring(raw)
    except ET.ParseError as e:
        raise DataError(f"{source}: not a readable XML model file ({e})") from None
    bodies = {b.get("name"): b for b in root.iter("Body")}
    edits = {}
    for key, values, tag in (("masses", masses or {}, "mass"), ("mass_centers", mass_centers or {}, "mass_center")):
        for body, value in values.items():
            if body not in bodies:
                raise DataError(f"{source}: no Body {body!r} to adjust ({key}); bodies: {', '.join(bodies)}")
            node = bodies[body].find(tag)
            if node is None:
                node = ET.SubElement(bodies[body], tag)
                old = None
            else:
                old = (node.text or "").strip()
            node.text = _values_text(value if tag == "mass_center" else [value])
            edits[(body, tag)] = (old, node.text)
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    text = None
    if all(old is not None for old, _ in edits.values()):
        try:
            text = _substitute(raw.decode("utf-8"), edits, name)
        except UnicodeDecodeError:
            text = None
    if text is None:  # the parsed tree, serialized
        if name:
            model = root.find("Model")
            if model is not None:
                model.set("name", name)
        content = ET.tostring(root, encoding="UTF-8", xml_declaration=True)
        return atomic_write(target, content)
    return atomic_write(target, text)
