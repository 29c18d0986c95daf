"""``biomech analyze``, ``biomech batch`` and ``biomech report``: one trial, a session, a report
from saved results (:mod:`biomech.pipeline`, :mod:`biomech.report`)."""
from __future__ import annotations

import sys
from pathlib import Path

from biomech.errors import DataError, exit_status
from biomech.options import OPTIONS, TENDON_CHOICES


def _analyze(a) -> int:
    from biomech.pipeline.analyze import analyze_trial  # paid when the command runs
    from biomech.pipeline.config import TRACKING_KEYS, load_trial_config, read_toml, trial_config  # paid when it runs

    flags = {"name": a.name, "task": a.task, "model": a.model, "variant": a.variant, "mass": a.mass,
             "height": a.height,
             "coordinates": a.coordinates, "external_loads": a.external_loads, "lowpass": a.lowpass,
             "tendon": a.tendon, "actuators": a.actuators, "reserves": a.reserves,
             "reference_id": a.reference_id, "reference_so_activation": a.reference_so_activation,
             "reference_so_force": a.reference_so_force, "solver": a.solver, "passive": a.passive,
             "cycle_side": a.side, "event_threshold_n": a.event_threshold, "markers": a.markers, "c3d": a.c3d,
             "ik_setup": a.ik_setup, "c3d_rotation": a.rotation, "static_markers": a.static_markers,
             "scale_setup": a.scale_setup, "marker_set": a.marker_set, "emg": a.emg, "emg_map": a.emg_map,
             "steps": a.steps, **{key: getattr(a, key) for key in TRACKING_KEYS}}
    if a.emg_calibration is not None:
        flags["emg_calibration_window"] = list(a.emg_calibration)
    if a.plate:
        plates = {}
        for item in a.plate:
            plate, sep, body = item.partition("=")
            if not sep or not plate.strip():
                raise DataError(f"--plate {item!r}: expected N=BODY (or N=none)")
            plates[plate.strip()] = body.strip() or "none"
        flags["c3d_plates"] = plates
    for key, flag in (("simbody_compat", a.simbody_compat), ("allow_extra_columns", a.allow_extra_columns)):
        if flag:
            flags[key] = True
    if a.no_muscle_analysis:
        flags["muscle_analysis"] = False
    if a.t0 is not None or a.t1 is not None:
        base = (read_toml(a.trial).get("time_window") if a.trial else None) or [None, None]
        t0 = a.t0 if a.t0 is not None else base[0]
        t1 = a.t1 if a.t1 is not None else base[1]
        if t0 is None or t1 is None:
            raise DataError("give both --t0 and --t1 (or a time_window in the trial file)")
        flags["time_window"] = [t0, t1]
    if a.trial:
        config = load_trial_config(a.trial, **flags)
    else:
        motion = a.coordinates or a.markers or a.c3d
        if not motion or not a.model:
            raise DataError("give a trial file, or at least --model and one of --coordinates, --markers, --c3d")
        flags["name"] = flags["name"] or Path(motion).stem.removesuffix("_ik")
        config = trial_config({k: v for k, v in flags.items() if v is not None})
    out = Path(a.out) if a.out else Path("results") / config.name
    from biomech.pipeline.progress import StepProgress  # paid when the command runs
    progress = StepProgress(f"analyze {config.name}", enabled=not a.quiet)
    try:
        s = analyze_trial(config, out, report=not a.no_report, progress=progress)
    finally:
        progress.close()
    if "scaling" in s:
        sc = s["scaling"]
        pose = sc.get("static_pose", {})
        print(f"scaled model {sc['model']}: {sc['total_mass_kg']:.2f} kg" + (
            f"; static pose marker RMS {1e3 * pose['marker_error_rms_m']:.1f} mm" if pose else ""))
    if "c3d" in s:
        plates = ", ".join(f"{k} -> {v}" for k, v in s["c3d"]["plates"].items())
        print(f"{Path(s['c3d']['source']).name}: plates {plates or 'none loaded'}")
    if "inverse_kinematics" in s:
        ik = s["inverse_kinematics"]
        print(f"inverse kinematics: {ik['frames']} frames, {len(ik['markers'])} markers, marker RMS median "
              f"{1e3 * ik['marker_error_rms_median_m']:.1f} mm, largest error {1e3 * ik['marker_error_max_m']:.1f} mm "
              f"({ik['worst_marker']})" + (f"; {ik['unconverged_frames']} frames not converged"
                                           if ik["unconverged_frames"] else ""))
    r = s["inverse_dynamics"]["residuals"]
    print(f"{config.name}: {s['frames']} frames {s['window'][0]:.3f}-{s['window'][1]:.3f} s; residual force peak "
          f"{r['force_peak_pct_bw']:.1f}% BW, moment peak {r['moment_peak_pct_bw_h']:.2f}% BW*h")
    for form, rec in s["static_optimization"].items():
        if rec["status"] != "ok":
            print(f"  {form}: FAILED: {rec['error']}")
            continue
        print(f"  {form}: {rec['infeasible_frames']} infeasible, {rec['failed_frames']} failed frames; reserves "
              f"{'within limits' if rec['reserves_ok'] else 'ABOVE limits'}; solve {rec['solve_time_s']:.2f} s")
    for key, c in s.get("comparison", {}).items():
        worst = max(c["groups"].items(), key=lambda kv: kv[1]["force_rms_difference_pct"] or 0, default=None)
        if worst:
            print(f"  {key}: largest group force difference {worst[0]} {worst[1]['force_rms_difference_pct']:.0f}% "
                  "of its peak (RMS)")
    if "emg" in s:
        for label, f in s["emg"]["formulations"].items():
            print(f"  EMG against {label}: mean r {f['mean_correlation']:.2f}, RMS {f['mean_rms']:.2f}, "
                  f"on/off agreement {100 * f['mean_timing_agreement']:.0f}%")
    for what in ("rra", "track"):
        if what in s:
            rec = s[what]
            print(f"  {what}: FAILED: {rec['error']}" if rec["status"] != "ok" else
                  f"  {what}: {rec['intervals']} intervals, {rec['flagged_intervals']} flagged, "
                  f"{rec['wall_time_s']:.1f} s")
    for kind, e in s.get("reference", {}).items():
        print(f"  reference {kind}: " + (e["error"] if "error" in e else
                                         f"largest RMS {e['max_rms']:.3g} ({e['worst']}), median r {e['median_r']:.3f}"))
    print(f"wrote {out}/ (summary.json{', report.html' if not a.no_report else ''}) in {s['timings']['total_s']:.1f} s")
    flagged = s["status"] != "ok" or bool(s.get("inverse_kinematics", {}).get("unconverged_frames")) or any(
        rec.get("infeasible_frames") or rec.get("failed_frames") for rec in s["static_optimization"].values()) or any(
        s.get(what, {}).get("flagged_intervals") for what in ("rra", "track"))
    return exit_status(flagged, a.strict)


def _batch(a) -> int:
    from biomech.pipeline.batch import run_batch  # paid when the command runs

    res = run_batch(a.session, a.out, workers=a.workers, scheduler=a.scheduler, force=a.force,
                    report=not a.no_report, progress=not a.quiet)
    print(res.table())
    n = len(res.records)
    print(f"session {res.session}: {n - len(res.failed) - len(res.partial)} of {n} trials ok "
          f"({sum(r['status'] == 'skipped' for r in res.records)} skipped as up to date), {len(res.failed)} failed, "
          f"{len(res.partial)} partial, {res.wall_s:.1f} s on {res.backend} ({res.workers} workers); "
          f"results in {res.out_dir}")
    if "report_error" in res.files:
        print(f"session report not written: {res.files['report_error']}", file=sys.stderr)
    code = res.exit_status(a.strict)
    if res.failed:
        print(f"{len(res.failed)} trial(s) failed (exit code {code})", file=sys.stderr)
    elif res.flagged:
        print(f"{len(res.flagged)} trial(s) completed with flagged frames or failed parts (exit code {code})",
              file=sys.stderr)
    return code


def _report(a) -> int:
    from biomech.report import build_report  # paid when the command runs

    refs = {"reference_id": a.reference_id, "reference_so_activation": a.reference_so_activation,
            "reference_so_force": a.reference_so_force}
    refs = {k: str(Path(v).resolve()) for k, v in refs.items() if v}
    from biomech.pipeline.progress import StepProgress  # paid when the command runs
    progress = StepProgress("report", enabled=not a.quiet)
    try:
        path = build_report(a.results, a.out, references=refs or None, normative=a.normative, progress=progress)
    finally:
        progress.close()
    print(f"wrote {path}")
    return 0


#: help of the tracking steps' files (the manifest keys' meanings, biomech.pipeline.config.TRIAL_KEYS)
_TRACKING_HELP = {
    "rra_actuators": "rra: force set .xml of residual and joint actuators (required by --steps rra)",
    "rra_tasks": "rra: CMC tasks .xml (default: every free coordinate, kp 100, kv 20)",
    "rra_constraints": "rra: control constraints .xml",
    "track_actuators": "track: force set .xml of residuals and reserves added to the muscles (required by --steps "
                       "track)",
    "track_tasks": "track: CMC tasks .xml (default: every free coordinate, kp 100, kv 20)",
    "track_constraints": "track: control constraints .xml",
}


def register(sub) -> None:
    """Add the analyze, batch and report subcommands to ``sub`` (argparse subparsers)."""
    an = sub.add_parser("analyze", help="one trial: ID, muscle analysis, SO (rigid, fully-activated, compliant), "
                                        "OpenSim files, summary.json and report.html; from an IK result, markers "
                                        "(.trc) or a C3D, optionally scaling the model to a static trial first",
                        description="Analyse one trial. The motion is an IK result (--coordinates .mot/.sto), "
                                    "markers (--markers .trc: inverse kinematics runs first, writing <name>_ik.mot "
                                    "and <name>_ik_marker_errors.sto) or a C3D (--c3d: converted to .trc, GRF .mot "
                                    "and ExternalLoads .xml first, plates assigned to the feet by their markers or "
                                    "--plate). A --coordinates value ending in .trc or .c3d is taken as --markers "
                                    "or --c3d. With --static-markers and --scale-setup (or --marker-set and --mass) "
                                    "the generic --model is scaled first (<name>_scaled.osim).")
    an.add_argument("trial", nargs="?", help="trial TOML file (flags override its values)")
    an.add_argument("--out", help="results folder (default results/<name>)")
    an.add_argument("--name")
    an.add_argument("--task", choices=["walk", "run", "jump", "other"])
    an.add_argument("--model", help=".osim path or bundled model name")
    OPTIONS["variant"].add_to(an)
    an.add_argument("--mass", type=float, help="subject mass, kg")
    an.add_argument("--height", type=float, help="subject standing height, m (normalises the residual moment by "
                                                 "0.55 x height; default: the model's standing COM height)")
    OPTIONS["coordinates"].add_to(an, help="IK result .mot/.sto (a .trc or .c3d is taken as --markers or --c3d)")
    an.add_argument("--markers", help="marker trajectories .trc: inverse kinematics first")
    an.add_argument("--c3d", help="C3D file: converted (markers, force plates, ExternalLoads), then as --markers")
    an.add_argument("--ik-setup", help="OpenSim IK setup .xml: marker weights and coordinate tasks "
                                       "(default: weight 1 for every model marker in the file)")
    an.add_argument("--rotation", help="C3D lab-to-OpenSim axes: identity, z-up-to-y-up (default), y-forward-z-up, "
                                       "-x-forward-z-up, -y-forward-z-up")
    an.add_argument("--plate", action="append", metavar="N=BODY",
                    help="C3D: apply plate N to BODY (N=none: leave it out); repeatable; default: by foot markers")
    an.add_argument("--static-markers", help="static trial .trc: scale --model to it first")
    an.add_argument("--scale-setup", help="OpenSim ScaleTool setup .xml for the scaling (generic model: --model)")
    an.add_argument("--marker-set", help="OpenSim MarkerSet .xml put on the generic model before scaling")
    OPTIONS["external_loads"].add_to(an, help="ExternalLoads .xml (with --c3d: instead of the converted one)")
    an.add_argument("--t0", type=float)
    an.add_argument("--t1", type=float)
    OPTIONS["lowpass"].add_to(an, help=OPTIONS["lowpass"].meaning + " (default: the trial's, else 6 Hz)")
    OPTIONS["tendon"].add_to(an, action="append",
                             help=f"static optimization formulation, repeatable ({', '.join(TENDON_CHOICES)}); "
                                  "default all three")
    OPTIONS["actuators"].add_to(an)
    OPTIONS["reserves"].add_to(an, help=OPTIONS["reserves"].meaning + " (0: none)")
    OPTIONS["passive"].add_to(an)
    OPTIONS["solver"].add_to(an)
    an.add_argument("--side", choices=["r", "l"], help="foot whose gait cycle the report uses")
    an.add_argument("--event-threshold", type=float, help="vertical GRF threshold of a contact, N")
    OPTIONS["simbody_compat"].add_to(an)
    an.add_argument("--allow-extra-columns", action="store_true", help="accept coordinates the model does not have")
    an.add_argument("--no-muscle-analysis", action="store_true")
    an.add_argument("--reference-id", help="reference ID .sto (e.g. OpenSim's) to compare with")
    an.add_argument("--reference-so-activation", help="reference SO activation .sto")
    an.add_argument("--reference-so-force", help="reference SO force .sto")
    an.add_argument("--emg", help="EMG recording (.c3d analog channels, or .mot/.sto/.csv): compared with each "
                                  "formulation's activations and driving the EMG-driven moments (needs --emg-map)")
    an.add_argument("--emg-map", help="EMG channel-to-muscle map .toml (docs/EMG.md)")
    an.add_argument("--emg-calibration", type=float, nargs=2, metavar=("T0", "T1"),
                    help="fit the EMG-driven gains on this window (another cycle) before driving the analysed one")
    OPTIONS["steps"].add_to(an, nargs="+", metavar="STEP")
    for key in ("rra_actuators", "rra_tasks", "rra_constraints", "track_actuators", "track_tasks",
                "track_constraints"):
        an.add_argument("--" + key.replace("_", "-"), help=_TRACKING_HELP[key])
    an.add_argument("--no-report", action="store_true")
    an.add_argument("--strict", action="store_true", help="exit 2 (error) instead of 3 when frames are flagged")
    an.add_argument("--quiet", action="store_true", help="no progress display")
    an.set_defaults(func=_analyze)

    b = sub.add_parser("batch", help="a session manifest's trials in parallel (local pool or Dask), resumable",
                       description="Analyse a session manifest's trials in parallel. A trial's motion is "
                                   "'coordinates' (IK result), 'markers' (.trc: IK first, weighted by 'ik_setup') "
                                   "or 'c3d' (converted first; 'c3d_rotation', 'c3d_plates'); a subject with "
                                   "'static_markers' and 'scale_setup' (or 'marker_set' and 'mass') has its "
                                   "generic 'model' scaled once, into <out>/scaled_models/. A trial that fails "
                                   "(scaling, conversion, IK, ...) gets <trial>/error.json; the others run on.")
    b.add_argument("session", help="session TOML manifest")
    b.add_argument("--workers", type=int, help="local processes (default: CPU count; 0: in this process)")
    b.add_argument("--scheduler", help="Dask scheduler address (tcp://host:port) to run on")
    b.add_argument("--out", help="results folder (default: the manifest's 'results', else results/<name>)")
    b.add_argument("--force", action="store_true", help="rerun trials that are up to date")
    b.add_argument("--no-report", action="store_true")
    b.add_argument("--quiet", action="store_true", help="no progress display")
    b.add_argument("--strict", action="store_true", help="exit 2 (error) instead of 3 when trials are flagged")
    b.set_defaults(func=_batch)

    r = sub.add_parser("report", help="HTML report from saved results (a trial folder, several, or a session folder)")
    r.add_argument("results", nargs="+")
    r.add_argument("--out", required=True, help="the .html file to write")
    r.add_argument("--reference-id")
    r.add_argument("--reference-so-activation")
    r.add_argument("--reference-so-force")
    r.add_argument("--normative", help="normative data CSV (variable,percent,mean,sd) for the grey bands; 'none': "
                   "the trial's own band (default for walking: Schwartz et al. 2008, data/normative/)")
    r.add_argument("--quiet", action="store_true", help="no progress display")
    r.set_defaults(func=_report)
