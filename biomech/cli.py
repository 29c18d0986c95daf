"""``biomech`` command line: the OpenSim tools, faster. Each subcommand is a thin layer over
a function of :mod:`biomech.pipeline.tools` (or the module named in its help)."""
from __future__ import annotations

import argparse
import sys
import warnings

from biomech.errors import BiomechError


def _kinematics(a):
    from biomech.pipeline.tools import body_kinematics  # deferred: a command imports only what it runs (CLI start-up time)
    p = body_kinematics(a.model, a.coordinates, a.out, point=a.point)
    print(f"wrote {p}")


def _inverse_dynamics(a):
    from biomech.pipeline.tools import inverse_dynamics_tool  # deferred: a command imports only what it runs (CLI start-up time)
    r = inverse_dynamics_tool(a.model, a.coordinates, a.external_loads, a.out, t0=a.t0, t1=a.t1,
                              lowpass=a.lowpass, simbody_compat=a.opensim_compat)
    s = r["summary"]
    print(f"wrote {r['id']} and {r['residuals']}")
    print(f"residual force peak {s['force_peak_N']:.1f} N ({s['force_peak_pct_bw']:.1f}% BW, "
          f"{'ok' if s['force_ok'] else 'above'} the 5% guideline); residual moment peak "
          f"{s['moment_peak_Nm']:.1f} N m ({s['moment_peak_pct_bw_h']:.2f}% BW x COM height, "
          f"{'ok' if s['moment_ok'] else 'above'} the 1% guideline)")


def _muscle_analysis(a):
    from biomech.pipeline.tools import muscle_analysis  # deferred: a command imports only what it runs (CLI start-up time)
    w = muscle_analysis(a.model, a.coordinates, a.out, speeds=a.speeds, t0=a.t0, t1=a.t1, lowpass=a.lowpass)
    print(f"wrote {len(w)} files to {a.out}")


def _check_paths(a):
    from biomech.tools.load import load_model  # deferred: a command imports only what it runs (CLI start-up time)
    from biomech.path.continuity import check_paths, format_jumps  # deferred: a command imports only what it runs (CLI start-up time)
    model = load_model(a.model)
    jumps = check_paths(model, n_samples=a.samples, coordinates=a.coordinate or None)
    print(format_jumps(jumps))
    print(f"{len(jumps)} discontinuities in {model.nm} muscles")


def _static_optimization(a):
    from biomech.pipeline.tools import static_optimization_tool  # deferred: a command imports only what it runs (CLI start-up time)
    r = static_optimization_tool(a.model, a.coordinates, a.external_loads, a.out, actuators=a.actuators,
                                 t0=a.t0, t1=a.t1, lowpass=a.lowpass, tendon=a.tendon, passive=a.passive,
                                 solver=a.solver, reserves=a.reserves, substeps=a.substeps)
    res = r["result"]
    print(f"wrote {', '.join(str(p) for p in r['paths'].values())}")
    print(f"{res.time.size} frames, {int(res.flagged.sum())} flagged, max equality violation "
          f"{res.violation.max():.2e}, solve time {1e3 * res.solve_time.sum():.1f} ms ({res.solver})")
    return 1 if res.flagged.any() and a.strict else 0


def _c3d_convert(a):
    from biomech.io.c3d_convert import convert_c3d  # deferred: a command imports only what it runs (CLI start-up time)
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


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="biomech", description="Muscle-driven movement analysis on OpenSim models.")
    sub = p.add_subparsers(dest="command", required=True)

    def window(sp):
        sp.add_argument("--t0", type=float, default=None, help="start time, s")
        sp.add_argument("--t1", type=float, default=None, help="end time, s")
        sp.add_argument("--lowpass", type=float, default=None, help="low-pass cut-off for the coordinates, Hz")

    k = sub.add_parser("kinematics", help="body positions and orientations in ground (OpenSim BodyKinematics)")
    k.add_argument("--model", required=True)
    k.add_argument("--coordinates", required=True)
    k.add_argument("--out", required=True)
    k.add_argument("--point", choices=["com", "origin"], default="com",
                   help="report centres of mass (OpenSim's BodyKinematics) or body frame origins")
    k.set_defaults(func=_kinematics)

    i = sub.add_parser("inverse-dynamics", help="joint moments (OpenSim InverseDynamicsTool)")
    i.add_argument("--model", required=True)
    i.add_argument("--coordinates", required=True)
    i.add_argument("--external-loads", default=None)
    i.add_argument("--out", required=True)
    i.add_argument("--opensim-compat", action="store_true",
                   help="reproduce Simbody's approximate velocity terms of coupled CustomJoints")
    window(i)
    i.set_defaults(func=_inverse_dynamics)

    m = sub.add_parser("muscle-analysis", help="MTU lengths, speeds and moment arms (OpenSim MuscleAnalysis)")
    m.add_argument("--model", required=True)
    m.add_argument("--coordinates", required=True)
    m.add_argument("--speeds", default=None)
    m.add_argument("--out", required=True)
    window(m)
    m.set_defaults(func=_muscle_analysis)

    so = sub.add_parser("static-optimization", help="muscle activations and forces, one QP per frame")
    so.add_argument("--model", required=True)
    so.add_argument("--coordinates", required=True)
    so.add_argument("--external-loads", default=None)
    so.add_argument("--actuators", default=None, help="OpenSim force-set XML of reserve/residual actuators")
    so.add_argument("--reserves", type=float, default=None, help="add a reserve of this optimal force on every coordinate")
    so.add_argument("--tendon", choices=["rigid", "fully-activated", "compliant"], default="rigid")
    so.add_argument("--passive", choices=["exclude", "include"], default="exclude")
    so.add_argument("--solver", default="daqp")
    so.add_argument("--substeps", type=int, default=1,
                    help="compliant: tendon-dynamics sub-intervals per frame (2 for running)")
    so.add_argument("--strict", action="store_true", help="exit 1 when any frame is flagged")
    so.add_argument("--out", required=True)
    window(so)
    so.set_defaults(func=_static_optimization)

    c = sub.add_parser("check-paths", help="find jumps of muscle lengths and moment arms over coordinate ranges")
    c.add_argument("--model", required=True)
    c.add_argument("--coordinate", action="append", help="only these coordinates (repeatable)")
    c.add_argument("--samples", type=int, default=361)
    c.set_defaults(func=_check_paths)

    cc = sub.add_parser("c3d-convert", help="C3D markers and force plates to .trc, GRF .mot and ExternalLoads .xml")
    cc.add_argument("c3d")
    cc.add_argument("--out", required=True)
    cc.add_argument("--rotation", default="z-up-to-y-up",
                    help="lab-to-OpenSim axes: identity, z-up-to-y-up, y-forward-z-up, -x-forward-z-up, -y-forward-z-up")
    cc.add_argument("--plate", action="append", metavar="N=BODY",
                    help="assign plate N to BODY (or N=none to leave it out); default: by centre of pressure")
    cc.add_argument("--grf-rate", choices=["analog", "marker"], default="analog")
    cc.set_defaults(func=_c3d_convert)

    for register in _extra_commands():
        register(sub)
    return p


def _extra_commands() -> list:
    """Subcommands contributed by other modules (each a ``register(subparsers)``)."""
    import importlib
    import importlib.util

    out = []
    for module in ("biomech.cli_convert", "biomech.muscle.cli_mtu", "biomech.forward.cli", "biomech.inverse.cli_ik",
                   "biomech.pipeline.cli", "biomech.pipeline.cli_scale"):
        if importlib.util.find_spec(module) is not None:
            out.append(importlib.import_module(module).register)
    return out


def main(argv=None) -> int:
    args = build_parser().parse_args(argv)
    try:
        with warnings.catch_warnings():
            warnings.simplefilter("default")
            rc = args.func(args)
    except BiomechError as exc:
        print(f"biomech {args.command}: error: {exc}", file=sys.stderr)
        return 2
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
