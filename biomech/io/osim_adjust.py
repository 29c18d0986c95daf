"""Writing an .osim model with changed mass properties (what OpenSim's RRATool writes as its
``output_model_file``): the source file with each named ``<Body>``'s ``<mass>`` and
``<mass_center>`` replaced; everything else is kept as it is."""
from __future__ import annotations

import os
import xml.etree.ElementTree as ET
from pathlib import Path

from biomech.errors import DataError


def write_adjusted_model(source, target, *, masses: dict | None = None, mass_centers: dict | None = None,
                         name: str | None = None) -> Path:
    """Copy the .osim ``source`` to ``target`` with ``masses`` {body: kg} and ``mass_centers``
    {body: (3,) m, body frame}; ``name`` renames the model. Returns the written path."""
    if not os.path.exists(str(source)):
        raise DataError(f"{source}: model file not found")
    tree = ET.parse(str(source))
    bodies = {b.get("name"): b for b in tree.getroot().iter("Body")}
    for key, values, tag in (("masses", masses or {}, "mass"), ("mass_centers", mass_centers or {}, "mass_center")):
        for body, value in values.items():
            if body not in bodies:
                raise DataError(f"{source}: no Body {body!r} to adjust ({key}); bodies: {', '.join(bodies)}")
            node = bodies[body].find(tag)
            if node is None:
                node = ET.SubElement(bodies[body], tag)
            node.text = " ".join(repr(float(x)) for x in (value if tag == "mass_center" else [value]))
    if name:
        model = tree.getroot().find("Model")
        if model is not None:
            model.set("name", name)
    target = Path(target)
    target.parent.mkdir(parents=True, exist_ok=True)
    tree.write(str(target), encoding="UTF-8", xml_declaration=True)
    return target
