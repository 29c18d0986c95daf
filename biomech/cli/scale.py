"""``biomech scale``: OpenSim's ScaleTool from its setup file (:func:`biomech.pipeline.scale.scale_model`).

Also runs alone: ``python -m biomech.cli.scale --setup S.xml --out M.osim``.
"""
from __future__ import annotations

import argparse
import sys
import warnings

from biomech.errors import BiomechError


def _run(a) -> int:
    from biomech.pipeline.scale import scale_model  # paid when the command runs

    r = scale_model(a.setup, model_file=a.model, out=a.out, static_motion=a.static_motion,
                    scale_set=a.scale_set)
    print(f"wrote {r.path}")
    if r.scaled:
        f = r.factors
        for name, v in zip(f.measurement_names, f.measurement_factors):
            print(f"  measurement {name}: {v:.6f}")
        if f.skipped:
            print(f"  measurements not used: {', '.join(f.skipped)}")
        print(f"  total mass {r.total_mass:.4f} kg; {len(r.muscle_names)} muscles rescaled")
    if r.placed:
        ik = r.static_pose
        print(f"  static pose: marker error RMS {1e3 * float(ik.marker_error_rms[0]):.2f} mm, max "
              f"{1e3 * float(ik.marker_error_max[0]):.2f} mm ({ik.worst_marker[0]}); "
              f"{len(r.markers_moved)} markers moved, {len(r.markers_deleted)} deleted")
    for extra in (a.static_motion, a.scale_set):
        if extra is not None:
            print(f"wrote {extra}")
    return 0


def register(subparsers) -> None:
    """Add the ``scale`` subcommand to a ``biomech`` argparse subparsers object."""
    p = subparsers.add_parser("scale", help="scale a generic model to a subject (OpenSim ScaleTool setup)")
    p.add_argument("--setup", required=True, help="ScaleTool setup .xml (e.g. subject01_Setup_Scale.xml)")
    p.add_argument("--out", required=True, help="scaled model .osim to write")
    p.add_argument("--model", default=None, help="generic .osim, overriding the setup's model_file")
    p.add_argument("--static-motion", default=None, help="also write the static pose (.mot, degrees)")
    p.add_argument("--scale-set", default=None, help="also write the scale factors (OpenSim ScaleSet .xml)")
    p.set_defaults(func=_run)


def main(argv=None) -> int:
    parser = argparse.ArgumentParser(prog="biomech")
    register(parser.add_subparsers(dest="command", required=True))
    args = parser.parse_args(["scale", *(sys.argv[1:] if argv is None else argv)])
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            return int(args.func(args) or 0)
    except BiomechError as exc:
        print(f"biomech scale: error: {exc}", file=sys.stderr)
        return 2


if __name__ == "__main__":
    sys.exit(main())
