"""``biomech kinematics | inverse-dynamics | muscle-analysis | static-optimization``: OpenSim's
BodyKinematics, InverseDynamicsTool, MuscleAnalysis and StaticOptimization on one trial, over
the functions of :mod:`biomech.tools`."""
from __future__ import annotations

from biomech.options import OPTIONS


def _kinematics(a):
    from biomech.tools.analyses import body_kinematics  # the command's own import cost, paid when it runs
    p = body_kinematics(a.model, a.coordinates, a.out, point=a.point)
    print(f"wrote {p}")


def _inverse_dynamics(a):
    from biomech.tools.analyses import inverse_dynamics_tool  # paid when the command runs
    r = inverse_dynamics_tool(a.model, a.coordinates, a.external_loads, a.out, t0=a.t0, t1=a.t1,
                              lowpass=a.lowpass, simbody_compat=a.simbody_compat)
    s = r["summary"]
    print(f"wrote {r['id']} and {r['residuals']}")
    print(f"residual force peak {s['force_peak_N']:.1f} N ({s['force_peak_pct_bw']:.1f}% BW, "
          f"{'ok' if s['force_ok'] else 'above'} the 5% guideline); residual moment peak "
          f"{s['moment_peak_Nm']:.1f} N m ({s['moment_peak_pct_bw_h']:.2f}% BW x COM height, "
          f"{'ok' if s['moment_ok'] else 'above'} the 1% guideline)")


def _muscle_analysis(a):
    from biomech.tools.analyses import muscle_analysis  # paid when the command runs
    w = muscle_analysis(a.model, a.coordinates, a.out, speeds=a.speeds, t0=a.t0, t1=a.t1, lowpass=a.lowpass)
    print(f"wrote {len(w)} files to {a.out}")


def _static_optimization(a):
    from biomech.tools.analyses import static_optimization_tool  # paid when the command runs
    r = static_optimization_tool(a.model, a.coordinates, a.external_loads, a.out, actuators=a.actuators,
                                 t0=a.t0, t1=a.t1, lowpass=a.lowpass, tendon=a.tendon, passive=a.passive,
                                 solver=a.solver, reserves=a.reserves, substeps=a.substeps,
                                 simbody_compat=a.simbody_compat)
    res = r["result"]
    print(f"wrote {', '.join(str(p) for p in r['paths'])}")
    print(f"{res.time.size} frames, {int(res.flagged.sum())} flagged, max equality violation "
          f"{res.violation.max():.2e}, solve time {1e3 * res.solve_time.sum():.1f} ms ({res.solver})")
    return 1 if res.flagged.any() and a.strict else 0


def add_window(sp, lowpass: bool = True) -> None:
    """--t0, --t1 (s) and, with ``lowpass``, the shared --lowpass option."""
    sp.add_argument("--t0", type=float, default=None, help="start time, s")
    sp.add_argument("--t1", type=float, default=None, help="end time, s")
    if lowpass:
        OPTIONS["lowpass"].add_to(sp)


def register(sub) -> None:
    """Add kinematics, inverse-dynamics, muscle-analysis and static-optimization to ``sub``."""
    k = sub.add_parser("kinematics", help="body positions and orientations in ground (OpenSim BodyKinematics)")
    k.add_argument("--model", required=True)
    OPTIONS["coordinates"].add_to(k, required=True)
    k.add_argument("--out", required=True)
    k.add_argument("--point", choices=["com", "origin"], default="com",
                   help="report centres of mass (OpenSim's BodyKinematics) or body frame origins")
    k.set_defaults(func=_kinematics)

    i = sub.add_parser("inverse-dynamics", help="joint moments (OpenSim InverseDynamicsTool)")
    i.add_argument("--model", required=True)
    OPTIONS["coordinates"].add_to(i, required=True)
    OPTIONS["external_loads"].add_to(i)
    i.add_argument("--out", required=True)
    OPTIONS["simbody_compat"].add_to(i)
    add_window(i)
    i.set_defaults(func=_inverse_dynamics)

    m = sub.add_parser("muscle-analysis", help="MTU lengths, speeds and moment arms (OpenSim MuscleAnalysis)")
    m.add_argument("--model", required=True)
    OPTIONS["coordinates"].add_to(m, required=True)
    m.add_argument("--speeds", default=None)
    m.add_argument("--out", required=True)
    add_window(m)
    m.set_defaults(func=_muscle_analysis)

    so = sub.add_parser("static-optimization", help="muscle activations and forces, one QP per frame")
    so.add_argument("--model", required=True)
    OPTIONS["coordinates"].add_to(so, required=True)
    OPTIONS["external_loads"].add_to(so)
    OPTIONS["actuators"].add_to(so)
    OPTIONS["reserves"].add_to(so)
    OPTIONS["tendon"].add_to(so, default="rigid")
    OPTIONS["passive"].add_to(so, default="exclude")
    OPTIONS["solver"].add_to(so, default="daqp")
    OPTIONS["substeps"].add_to(so, default=1)
    OPTIONS["simbody_compat"].add_to(so)
    so.add_argument("--strict", action="store_true", help="exit 1 when any frame is flagged")
    so.add_argument("--out", required=True)
    add_window(so)
    so.set_defaults(func=_static_optimization)
