"""``biomech track`` (computed muscle control) and ``biomech rra`` (residual reduction), from an
OpenSim CMCTool / RRATool setup file or from the files themselves.

Both write OpenSim's outputs into ``--out`` (default: the setup's ``results_directory``):
``<name>_states.sto``, ``_controls.sto``, ``_Actuation_force.sto``, ``_Kinematics_q.sto``,
``_Kinematics_u.sto``, ``_pErr.sto``, ``_status.sto`` (flagged intervals and their violation); RRA
also ``<name>_avgResiduals.txt`` and the adjusted model. Exit status 1 when an interval was
flagged (the desired accelerations could not be met).
"""
from __future__ import annotations

from pathlib import Path

from biomech.options import OPTIONS, TENDON_CHOICES_BY_COMMAND


def _common(p) -> None:
    p.add_argument("--setup", default=None, help="OpenSim setup .xml (CMCTool or RRATool); the flags below override it")
    p.add_argument("--model", default=None, help="OpenSim .osim model (without --setup)")
    p.add_argument("--coordinates", default=None, help="desired kinematics .mot/.sto (without --setup)")
    p.add_argument("--external-loads", default=None, help="ExternalLoads .xml")
    p.add_argument("--actuators", action="append", default=None, help="force-set .xml (repeatable)")
    p.add_argument("--tasks", default=None, help="CMC tasks .xml (default: every free coordinate, kp 100, kv 20)")
    p.add_argument("--constraints", default=None, help="control constraints .xml (ControlSet)")
    p.add_argument("--t0", type=float, default=None,
                   help="start, s (track: muscle states over the first 0.03 s, tracking from t0 + 0.03, as OpenSim)")
    p.add_argument("--t1", type=float, default=None, help="end, s")
    p.add_argument("--out", default=None, help="results folder (default: the setup's results_directory, or .)")
    p.add_argument("--name", default=None, help="output name prefix (default: the setup's tool name)")


def _report(res, paths, what: str) -> int:
    tr = res.tracking if hasattr(res, "tracking") else res
    print(f"wrote {', '.join(str(p) for p in paths.values())}")
    n = tr.interval_start.size
    print(f"{what}: {n} intervals in {tr.wall_time:.2f} s; {int(tr.flagged.sum())} flagged "
          f"(largest acceleration violation {tr.violation.max():.3g})")
    return 1 if tr.flagged.any() else 0


def run_track(args) -> int:
    from biomech.errors import DataError  # the command's imports are paid when it runs
    from biomech.tools.tracking import run_setup, track  # paid when the command runs

    opts = dict(tendon=args.tendon, method=args.method, rtol=args.rtol)
    if args.interval is not None:
        opts["interval"] = args.interval
    if args.setup:
        res, paths = run_setup(args.setup, out_dir=args.out, t0=args.t0, t1=args.t1, **opts)
        return _report(res, paths, "track")
    if not (args.model and args.coordinates):
        raise DataError("biomech track needs --setup, or --model and --coordinates")
    res = track(args.model, args.coordinates, args.external_loads, actuators=args.actuators, tasks=args.tasks,
                control_constraints=args.constraints, t0=args.t0, t1=args.t1, **opts)
    paths = res.write(Path(args.out or "."), args.name or Path(args.coordinates).stem)
    return _report(res, paths, "track")


def run_rra(args) -> int:
    from biomech.errors import DataError  # the command's imports are paid when it runs
    from biomech.io.osim_adjust import write_adjusted_model  # paid when the command runs
    from biomech.tools.tracking import rra, run_setup  # paid when the command runs

    if args.setup:
        res, paths = run_setup(args.setup, out_dir=args.out, t0=args.t0, t1=args.t1, adjust_mass=args.adjust_mass)
        return _report(res, paths, "rra")
    if not (args.model and args.coordinates and args.actuators):
        raise DataError("biomech rra needs --setup, or --model, --coordinates and --actuators")
    if args.t0 is None or args.t1 is None:
        raise DataError("biomech rra without --setup needs --t0 and --t1")
    res = rra(args.model, args.coordinates, args.external_loads, actuators=args.actuators, tasks=args.tasks,
              control_constraints=args.constraints, t0=args.t0, t1=args.t1, lowpass=args.lowpass,
              adjust_body=args.adjust_body or None, adjust_mass=args.adjust_mass)
    out = Path(args.out or ".")
    name = args.name or f"{Path(args.coordinates).stem}_RRA"
    paths = res.write(out, name)
    if res.adjustment is not None:
        adj = res.adjustment
        paths["model"] = write_adjusted_model(args.model, out / f"{name}_adjusted.osim", masses=adj.masses,
                                              mass_centers={adj.body: adj.com_after})
    return _report(res, paths, "rra")


def register(subparsers) -> None:
    """Add ``track`` and ``rra`` to ``biomech``'s subparsers."""
    p = subparsers.add_parser("track", help="muscle-driven tracking of a motion (OpenSim CMC)")
    _common(p)
    OPTIONS["tendon"].add_to(p, default="native", choices=TENDON_CHOICES_BY_COMMAND["track"],
                             help="tendon of every muscle: native (its OpenSim class), compliant, rigid or "
                                  "fully-activated")
    p.add_argument("--interval", type=float, default=None, help="control interval, s (default: the setup's, 0.01)")
    p.add_argument("--method", default="BDF", choices=("BDF", "semi-implicit"), help="plant integrator")
    p.add_argument("--rtol", type=float, default=3e-4, help="BDF relative tolerance of the plant")
    p.set_defaults(func=run_track)
    r = subparsers.add_parser("rra", help="residual reduction: adjust the torso COM, track with joint torques "
                                          "(OpenSim RRA)")
    _common(r)
    OPTIONS["lowpass"].add_to(r, default=6.0, help="FIR cut-off of the desired kinematics, Hz, or 'none' "
                                                   "(without --setup; the shipped setup's 6 Hz)")
    r.add_argument("--adjust-body", default="torso", help="body whose mass centre is adjusted ('' for none)")
    r.add_argument("--adjust-mass", action="store_true", help="also apply the recommended mass changes")
    r.set_defaults(func=run_rra)
