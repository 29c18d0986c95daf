"""``biomech convert``: an OpenSim model to a URDF skeleton plus its sidecar.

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
    from biomech.io.sidecar import file_sha256, write_converted_model  # deferred: a command imports only what it runs (CLI start-up time)
    from biomech.tools.load import load_model  # deferred: a command imports only what it runs (CLI start-up time)
    from biomech.model.lock import lock_coordinates  # deferred: a command imports only what it runs (CLI start-up time)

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


def _parse_lock(items) -> dict:
    out = {}
    for item in items or []:
        name, _, value = item.partition("=")
        try:
            out[name.strip()] = float(value) if value.strip() else None
        except ValueError:
            raise ModelError(f"--lock {item!r}: the value after '=' must be a number (rad or m)") from None
    return out


def _run(a) -> int:
    out = convert_model(a.model, a.out, name=a.name, lock=_parse_lock(a.lock), muscles=not a.no_muscles)
    from biomech.tools.load import load_model  # deferred: a command imports only what it runs (CLI start-up time)
    m = load_model(out)
    urdf = next(out.glob("*.urdf"))
    print(f"wrote {urdf} and {urdf.with_name(urdf.name[:-5] + '.sidecar.json')}")
    print(m.summary())
    return 0


def register(subparsers) -> None:
    """Add the ``convert`` subcommand to ``biomech``'s argument parser."""
    c = subparsers.add_parser(
        "convert", help="an OpenSim .osim model to a URDF skeleton + sidecar (loadable by biomech.load_model)",
        description="Write DIR/<name>.urdf (links with mass, centre of mass and inertia; multi-dof joints as "
                    "chains of one-dof joints through massless links) and DIR/<name>.sidecar.json (coordinates, "
                    "the coordinate map and couplings, muscles, markers).")
    c.add_argument("model", help="the .osim file")
    c.add_argument("--out", required=True, help="output folder")
    c.add_argument("--name", default=None, help="model and file name (default: the .osim model's name)")
    c.add_argument("--lock", action="append", metavar="COORD[=VALUE]",
                   help="remove a coordinate, welded at VALUE (rad or m; default: its default value); repeatable")
    c.add_argument("--no-muscles", action="store_true", help="convert the skeleton, markers and coordinates only")
    c.set_defaults(func=_run)
