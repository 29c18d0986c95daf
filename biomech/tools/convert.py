"""An OpenSim model to a URDF skeleton plus its sidecar (``biomech convert``).

``convert_model("M.osim", "DIR")`` writes ``DIR/<name>.urdf`` and ``DIR/<name>.sidecar.json``
(see :mod:`biomech.io.urdf` and :mod:`biomech.io.sidecar`); ``biomech.load_model("DIR")``
loads the result back, equal to the .osim model. ``lock`` removes coordinates, welded at the
given values (:func:`biomech.model.lock.lock_coordinates`), to make reduced variants such as a
sagittal model.
"""
from __future__ import annotations

import re
from pathlib import Path

from biomech.errors import ModelError
from biomech.io.sidecar import file_sha256, write_converted_model
from biomech.model.lock import lock_coordinates
from biomech.tools.load import load_model


def _safe_name(name: str) -> str:
    return re.sub(r"[^A-Za-z0-9_.+-]+", "_", name).strip("._") or "model"


def convert_model(source, out_dir, *, name: str | None = None, lock=None, muscles: bool = True) -> Path:
    """Convert an .osim model (any model :func:`biomech.load_model` reads) into ``out_dir``.

    Parameters
    ----------
    source : path of the .osim file.
    out_dir : folder to write (created if needed).
    name : file and model name; default the .osim model's name.
    lock : mapping coordinate -> value (rad or m; None: its default), or a list of names
        (locked at their defaults): coordinates removed from the converted model.
    muscles : write the muscles (paths and parameters) too.

    Returns the folder written.
    """
    src = Path(source)
    if src.suffix.lower() != ".osim":
        raise ModelError(f"{src}: convert reads OpenSim .osim files")
    model = load_model(src, muscles=muscles)
    spec = model.spec
    paths = list(model.muscles.specs) if model.muscles is not None else None
    params = model.muscles.params if model.muscles is not None else None
    locked = {}
    if lock:
        values = dict(lock) if hasattr(lock, "items") else {n: None for n in lock}
        spec, paths, locked = lock_coordinates(spec, values, paths)
    name = _safe_name(name or spec.name)
    source_info = {"file": src.name, "sha256": file_sha256(src), "osim_model_name": model.spec.name}
    return write_converted_model(spec, out_dir, paths, params, name=name, source=source_info,
                                 locked_coordinates=locked)


