"""``biomech forward``: a forward simulation from excitations, as OpenSim's ForwardTool runs one.

Writes ``<name>_states.sto`` (OpenSim
state names), ``<name>_Kinematics_q.sto`` / ``_u.sto`` (degrees), ``<name>_Actuation_force.sto``
(tendon and actuator forces) and ``<name>_controls.sto`` into ``--out``
(:class:`biomech.forward.results.SimulationResult`).
"""
from __future__ import annotations

from pathlib import Path

from biomech.options import OPTIONS, TENDON_CHOICES_BY_COMMAND


def _name(args) -> str:
    if args.name:
        return args.name
    stem = Path(args.controls).stem if args.controls else "forward"
    for suffix in ("_controls", "_Controls"):
        if stem.endswith(suffix):
            stem = stem[: -len(suffix)]
    return stem or "forward"


def run(args) -> int:
    """Run ``biomech forward`` with parsed ``args``."""
    import numpy as np  # the command's own import cost, paid when it runs

    from biomech.errors import DataError  # paid when the command runs (with the rest)
    from biomech.tools.forward import coordinates_at, correction_from_states, simulate  # paid when the command runs
    from biomech.tools.load import load_model  # paid when the command runs

    model = load_model(args.model)
    init_coords = args.initial_coordinates
    correction = None
    if args.correction is not None:
        if not args.initial_states:
            raise DataError("--correction needs --initial-states holding the desired trajectory (OpenSim's "
                            "CorrectionController reads the ForwardTool's states file)")
        kp, kv = args.correction
        correction = correction_from_states(model, args.initial_states, kp, kv)
    t_eval = None
    if args.sample_rate:
        t_eval = np.unique(np.append(np.arange(args.t0, args.t1, 1.0 / args.sample_rate), args.t1))
    if init_coords:
        q, v = coordinates_at(model, init_coords, args.t0 if args.at is None else args.at)
        initial = dict(q=q, v=v)
    else:
        initial = args.initial_states
    res = simulate(model, args.controls, initial, t0=args.t0, t1=args.t1, external_loads=args.external_loads,
                   actuators=args.actuators, tendon=args.tendon, locked=args.lock or None, method=args.method,
                   rtol=args.rtol, atol=args.atol, step=args.step, t_eval=t_eval,
                   model_forces=not args.no_model_forces, correction=correction)
    paths = res.write(args.out, _name(args))
    span = res.time[-1] - res.time[0]
    print(f"wrote {', '.join(str(p) for p in paths)}")
    print(f"simulated {span:.3f} s in {res.wall_time:.2f} s ({res.real_time_factor:.2f}x real time; "
          f"{res.n_rhs} right-hand sides, {res.n_jac} Jacobians, {res.method}); {res.message}")
    return 0


def register(subparsers) -> None:
    """Add the ``forward`` subcommand to ``biomech``'s argparse subparsers."""
    p = subparsers.add_parser("forward", help="forward simulation from excitations (OpenSim ForwardTool)")
    p.add_argument("--model", required=True, help="OpenSim .osim model")
    p.add_argument("--controls", default=None,
                   help="controls .sto (OpenSim _controls.sto: one column per muscle or actuator); none: all zero")
    start = p.add_mutually_exclusive_group()
    start.add_argument("--initial-states", default=None,
                       help="states .sto with OpenSim state names (last row at or before --t0); muscles without "
                            "a state start at static equilibrium")
    start.add_argument("--initial-coordinates", default=None,
                       help="coordinates .mot: pose and spline speeds at --at")
    p.add_argument("--at", type=float, default=None, help="time in --initial-coordinates, s (default: --t0)")
    p.add_argument("--external-loads", default=None, help="ExternalLoads .xml (prescribed loads, e.g. GRFs)")
    p.add_argument("--actuators", default=None, help="OpenSim force-set .xml of reserve/residual actuators")
    OPTIONS["tendon"].add_to(p, default="native", choices=TENDON_CHOICES_BY_COMMAND["forward"],
                             help="tendon of every muscle: native (its OpenSim class), compliant, rigid or "
                                  "fully-activated")
    p.add_argument("--lock", action="append", metavar="COORD", help="hold this coordinate fixed (repeatable)")
    p.add_argument("--method", default="BDF",
                   help="BDF (default), Radau, LSODA, or semi-implicit (fixed step --step)")
    p.add_argument("--rtol", type=float, default=1e-4)
    p.add_argument("--atol", type=float, default=1e-5)
    p.add_argument("--step", type=float, default=1e-3, help="step of the fixed-step methods, s")
    p.add_argument("--sample-rate", type=float, default=100.0, help="output samples per second")
    p.add_argument("--correction", type=float, nargs=2, metavar=("KP", "KV"), default=None,
                   help="OpenSim CorrectionController gains toward the trajectory of --initial-states")
    p.add_argument("--no-model-forces", action="store_true",
                   help="ignore the model's non-muscle forces (limit forces, contact, springs, actuators)")
    p.add_argument("--t0", type=float, required=True, help="start time, s")
    p.add_argument("--t1", type=float, required=True, help="end time, s")
    p.add_argument("--name", default=None, help="output file prefix (default: from the controls file)")
    p.add_argument("--out", required=True, help="output folder")
    p.set_defaults(func=run)
