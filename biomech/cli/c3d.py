"""``biomech c3d-convert``: C3D markers and force plates to .trc, GRF .mot and ExternalLoads .xml."""
from __future__ import annotations


def _c3d_convert(a):
    from biomech.io.c3d_convert import convert_c3d  # paid when the command runs (ezc3d)
    mapping = None
    if a.plate:
        mapping = {}
        for item in a.plate:
            plate, _, body = item.partition("=")
            mapping[plate] = body or None
    written = convert_c3d(a.c3d, a.out, rotation=a.rotation, mapping=mapping,
                          foot_markers=None, grf_rate=a.grf_rate)
    for what, path in written.items():
        print(f"wrote {what}: {path}")


def register(sub) -> None:
    cc = sub.add_parser("c3d-convert", help="C3D markers and force plates to .trc, GRF .mot and ExternalLoads .xml")
    cc.add_argument("c3d")
    cc.add_argument("--out", required=True)
    cc.add_argument("--rotation", default="z-up-to-y-up",
                    help="lab-to-OpenSim axes: identity, z-up-to-y-up, y-forward-z-up, -x-forward-z-up, -y-forward-z-up")
    cc.add_argument("--plate", action="append", metavar="N=BODY",
                    help="assign plate N to BODY (or N=none to leave it out); default: by centre of pressure")
    cc.add_argument("--grf-rate", choices=["analog", "marker"], default="analog")
    cc.set_defaults(func=_c3d_convert)
