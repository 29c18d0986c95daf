"""``biomech convert``: an OpenSim model to a URDF skeleton plus its sidecar
(:func:`biomech.tools.convert.convert_model`)."""
from __future__ import annotations

from biomech.errors import ModelError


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
    from biomech.tools.convert import convert_model  # paid when the command runs
    from biomech.tools.load import load_model  # paid when the command runs

    out = convert_model(a.model, a.out, name=a.name, lock=_parse_lock(a.lock), muscles=not a.no_muscles)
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
