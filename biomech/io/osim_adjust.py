"""Writing an .osim model with changed mass properties (what OpenSim's RRATool writes as its
``output_model_file``): the source file with each named ``<Body>``'s ``<mass>`` and
``<mass_center>`` replaced; everything else is kept as it is, byte for byte where the source
text allows it (the values are substituted in the text; an element the text does not show
unambiguously, e.g. a body without a ``<mass_center>``, takes the parsed tree's serialization).
When the text alone locates every value (each body's start tag once and outside comments, the
element once, a direct child) the source is only checked to be well-formed XML (expat, no
tree: ~5 of the ~22 ms a tree of gait2392's model takes). The file is written atomically (a reader sees the old file or the whole new one)."""
from __future__ import annotations

import os
import re
import xml.etree.ElementTree as ET
import xml.parsers.expat
from pathlib import Path

from biomech.errors import DataError
from biomech.io.atomic import atomic_write


def _values_text(values) -> str:
    return " ".join(repr(float(x)) for x in values)


_BODY_START = re.compile(r'<Body\s[^>]*\bname\s*=\s*"([^"]*)"[^>]*>')
_OPEN_TAG = re.compile(r"<[^/!?][^>]*(?<!/)>")  # an element's start tag, not an empty element's


def _body_starts(text: str) -> dict:
    """{body name: [end of each ``<Body name=...>`` start tag in the text, comments included]}."""
    starts: dict = {}
    for m in _BODY_START.finditer(text):
        starts.setdefault(m.group(1), []).append(m.end())
    return starts


def _in_comment(text: str, pos: int) -> bool:
    return text.rfind("<!--", 0, pos) > text.rfind("-->", 0, pos)


def _text_values(text: str, starts: dict, wanted) -> dict | None:
    """{(body, tag): the element's text} read from the source text alone, for ``wanted`` (body,
    tag) pairs, when each body's start tag is in the text once, outside a comment, and its
    ``<tag>`` once, outside a comment, as a direct child; None otherwise (the tree decides)."""
    if "<![CDATA[" in text:
        return None
    found = {}
    for body, tag in wanted:
        at = starts.get(body, [])
        if len(at) != 1 or _in_comment(text, at[0]):
            return None
        end = text.find("</Body>", at[0])
        if end < 0:
            return None
        hits = list(re.finditer(r"<" + tag + r">([^<]*)</" + tag + r">", text[at[0]:end]))
        if len(hits) != 1 or _in_comment(text, at[0] + hits[0].start()):
            return None
        between = re.sub(r"<!--.*?-->", "", text[at[0]:at[0] + hits[0].start()], flags=re.S)
        if len(_OPEN_TAG.findall(between)) != between.count("</"):  # nested deeper than a child
            return None
        found[(body, tag)] = hits[0].group(1).strip()
    return found


def _substitute(text: str, edits: dict, name: str | None, starts_by_body: dict | None = None) -> str | None:
    """``text`` with each body's ``<tag>`` contents replaced, ``edits`` {(body, tag): (old text,
    new text)}, or None when a body's start tag or element is not found exactly once in it (a
    comment or an unusual layout: the caller serializes the tree instead). ``starts_by_body``:
    :func:`_body_starts` of the text, when at hand."""
    if name:
        return None
    if starts_by_body is None:
        starts_by_body = _body_starts(text)
    spans = []
    for (body, tag), (old, new) in edits.items():
        starts = starts_by_body.get(body, [])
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
    target = Path(target)
    fast = None if name else _text_route(raw, source, masses or {}, mass_centers or {})
    if fast is not None:  # the source text alone located every value: no tree built (~4x the cost)
        target.parent.mkdir(parents=True, exist_ok=True)
        return atomic_write(target, fast)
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


def _text_route(raw: bytes, source, masses: dict, mass_centers: dict) -> str | None:
    """The adjusted text when the source text alone locates every value (checked well-formed
    XML first; a parse error is the tree route's DataError), else None."""
    try:
        xml.parsers.expat.ParserCreate().Parse(raw, True)
    except xml.parsers.expat.ExpatError as e:
        raise DataError(f"{source}: not a readable XML model file ({e})") from None
    try:
        text = raw.decode("utf-8")
    except UnicodeDecodeError:
        return None
    wanted = {(body, "mass"): [value] for body, value in masses.items()}
    wanted.update({(body, "mass_center"): value for body, value in mass_centers.items()})
    starts = _body_starts(text)
    old = _text_values(text, starts, wanted)
    if old is None:
        return None
    edits = {key: (old[key], _values_text(value)) for key, value in wanted.items()}
    return _substitute(text, edits, None, starts)
