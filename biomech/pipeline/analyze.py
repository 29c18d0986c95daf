"""One trial, start to finish: inverse dynamics, muscle analysis, static optimization in each
formulation, events and cycles, every result in OpenSim's file formats in one folder, a
machine-readable ``summary.json`` and a self-contained ``report.html``.

The motion is an IK result (``coordinates``), or markers (``markers``: a .trc, or ``c3d``: a
C3D converted first) from which marker inverse kinematics computes it; the model may be scaled
to a static trial first (:mod:`biomech.pipeline.markers`).

Files written in ``out_dir`` (``<n>`` is the trial name, ``<f>`` a formulation):

- from markers: ``<n>_ik.mot`` (coordinates, degrees) and ``<n>_ik_marker_errors.sto`` (m); from a
  C3D also ``<c3d stem>.trc``, ``_grf.mot`` and ``_external_loads.xml``; with a static trial
  ``<label>_scaled.osim``, ``_scale_set.xml``, ``_static_pose.mot``, ``_scale.json`` (``<label>``:
  the subject id, else the trial name; a batch writes these once per subject in
  ``<session results>/scaled_models/`` instead);
- ``<n>_id.sto``, ``<n>_id_residuals.sto``: InverseDynamicsTool's generalized forces (N m, N),
  root residual force and moment;
- ``<n>_MuscleAnalysis_Length.sto``, ``_Speed.sto``, ``_MomentArm_<coord>.sto`` (m, m/s);
- ``<n>_<f>_StaticOptimization_activation.sto``, ``_force.sto``, ``_status.sto`` (OpenSim's
  StaticOptimization files, plus per-frame status), and for every formulation the fiber
  states in MuscleAnalysis' names: ``<n>_<f>_MuscleAnalysis_FiberLength.sto`` (m),
  ``_NormalizedFiberLength.sto``, ``_FiberVelocity.sto`` (m/s),
  ``_ActiveFiberForceAlongTendon.sto``, ``_PassiveFiberForceAlongTendon.sto``,
  ``_TendonForce.sto`` (N); tendon formulations also ``<n>_<f>_StaticOptimization_excitation.sto``;
- ``<n>_vertical_grf.sto``: the vertical force of each external load (N), the events' source;
- ``summary.json`` (:data:`SUMMARY_SCHEMA`): settings, fingerprint, model, events and cycles,
  residuals, reserves, infeasible frames, comparisons, reference agreement, timings, warnings;
- ``report.html``: :func:`biomech.report.trial_report` of the folder.

A formulation that fails is recorded in the summary (status ``partial``) and the others still
run; an error before any result (missing file, coordinates of another model) raises.
"""
from __future__ import annotations

import dataclasses
import json
import os
import time as _time
import traceback
import warnings
from pathlib import Path

import numpy as np

from biomech.errors import DataError
from biomech.pipeline.config import TRACKING_KEYS, TrialConfig, fingerprint
from biomech.pipeline.folder import commit, folder_lock, relocate, staged_run
from biomech.io.external_loads import read_external_loads
from biomech.io.storage import read_storage, write_storage
from biomech.muscle.tendon import rigid_tendon
from biomech.numerics.coordinates import check_columns
from biomech.path.muscle_set import muscle_geometry
from biomech.pipeline.events import gait_cycles, task_cycles
from biomech.pipeline.json_files import json_safe, write_json
from biomech.pipeline.tracking_steps import run_tracking_steps
from biomech.pipeline.markers import convert_trial_c3d, run_inverse_kinematics, scale_subject, scaled_config
from biomech.pipeline.trial_kinematics import (jump_phases, root_body, write_coordinates_and_speeds, write_grf,
                                               write_segments)
from biomech.tools.analyses import muscle_analysis
from biomech.tools.emg import emg_analysis
from biomech.tools.inverse_dynamics import inverse_dynamics
from biomech.tools.load import load_model
from biomech.tools.static_optimization import static_optimization
from biomech.version import __version__

SUMMARY_SCHEMA = "biomech.trial-summary/1"
SUMMARY_FILE = "summary.json"
ERROR_FILE = "error.json"
REPORT_FILE = "report.html"
#: centre-of-mass height per standing height (Winter, Biomechanics and Motor Control of Human
#: Movement, 4th ed. 2009, Table 4.1: the whole-body COM at about 55 % of stature)
COM_HEIGHT_PER_STATURE = 0.55

#: MuscleAnalysis output names of the fiber states written per formulation
FIBER_FILES = {"fiber_length": "FiberLength", "normalized_fiber_length": "NormalizedFiberLength",
               "fiber_velocity": "FiberVelocity", "active_fiber_force": "ActiveFiberForceAlongTendon",
               "passive_fiber_force": "PassiveFiberForceAlongTendon", "tendon_force": "TendonForce"}
#: OpenSim's guidance: peak reserve torque below 10 % of the peak joint moment
#: (OpenSim documentation, "Reserves and Residuals", CMC best practices) ...
RESERVE_LIMIT = 0.10
#: ... with a floor (N m or N) for coordinates that carry almost no moment (mtp: ~0.2 N m),
#: where 10 % of the peak would call any reserve a failure
RESERVE_FLOOR = 1.0


def _load_model(config: TrialConfig):
    if config.model.lower().endswith(".osim"):
        return load_model(config.model)
    return load_model(config.model, variant=config.variant)


def check_inputs(config: TrialConfig) -> None:
    """Every input file exists; DataError naming the trial, the role and the path otherwise.
    (Reference files are not inputs: one that is missing is reported in the summary.)"""
    roles = ["coordinates", "markers", "c3d", "ik_setup", "static_markers", "scale_setup", "marker_set",
             "external_loads", "actuators", *TRACKING_KEYS]
    if config.model.lower().endswith(".osim"):
        roles.insert(0, "model")
    for role in roles:
        path = getattr(config, role)
        if path and not os.path.isfile(path):
            raise DataError(f"trial {config.name!r}: {role} file {path} does not exist")


def check_coordinate_columns(model, table, allow_extra: bool = False) -> None:
    """The coordinates file must be the model's: a column that is no coordinate of the model
    (speeds ``.../speed`` aside) is an error unless ``allow_extra`` — a file from another model
    would otherwise run silently with part of its motion ignored."""
    check_columns(model, table, allow_extra)


def _root_coordinates(model) -> set:
    roots = {j.name for j in model.spec.joints if j.parent == "ground"}
    return {n for n, j in zip(model.coord_names, model.coord_joint) if j in roots}


def _fiber_states(model, res, form: str) -> dict:
    """Per-frame fiber states (n, nm) of a static optimization result, along the tendon."""
    p = model.muscles.params
    lopt = np.asarray(p.optimal_fiber_length, float)
    if form == "rigid":
        kin = res.details.kinematics
        geo = muscle_geometry(model, kin.q, kin.v)
        a = np.nan_to_num(res.activation, nan=0.0)
        r = rigid_tendon(p, geo.lengths, geo.speeds, np.clip(a, 0.0, 1.0))
        active = res.activation * res.details.max_force
        passive = r.passive_fiber_force * r.cos_pennation
        out = {"fiber_length": r.fiber_length, "fiber_velocity": r.fiber_velocity,
               "active_fiber_force": active, "passive_fiber_force": passive, "tendon_force": res.muscle_force}
    else:
        d = res.details
        out = {"fiber_length": d.fiber_length, "fiber_velocity": d.fiber_velocity,
               "active_fiber_force": d.active_fiber_force, "passive_fiber_force": d.passive_fiber_force,
               "tendon_force": d.tendon_force}
    out["normalized_fiber_length"] = out["fiber_length"] / lopt[None, :]
    return out


def _reserves(model, res, tau_id, coord_names) -> dict:
    """Peak and RMS of every actuator; for reserves on non-root coordinates also the peak as a
    fraction of the peak inverse-dynamics moment of that coordinate, the limit
    (max(:data:`RESERVE_LIMIT` x peak moment, :data:`RESERVE_FLOOR`)) and the verdict."""
    roots = _root_coordinates(model)
    out = {}
    for k, name in enumerate(res.actuator_names):
        f = res.actuator_force[:, k]
        good = np.isfinite(f)
        peak = float(np.abs(f[good]).max()) if good.any() else float("nan")
        rec = {"peak": peak, "rms": float(np.sqrt(np.mean(f[good] ** 2))) if good.any() else float("nan")}
        coord = name[len("reserve_"):] if name.startswith("reserve_") else None
        if coord in coord_names and coord not in roots:
            c = coord_names.index(coord)
            ref = float(np.abs(tau_id[:, c]).max())
            rec["coordinate"] = coord
            rec["peak_moment"] = ref
            rec["fraction_of_peak_moment"] = peak / ref if ref > 0 else float("inf")
            rec["limit"] = max(RESERVE_LIMIT * ref, RESERVE_FLOOR)
            rec["ok"] = bool(peak <= rec["limit"])
            rec["kind"] = "reserve"
        else:
            rec["kind"] = "residual"
            if coord:
                rec["coordinate"] = coord
        out[name] = rec
    return out


def warning_records(caught) -> list[dict]:
    """Warnings caught during an analysis, grouped: ``category``, ``message``, ``where`` (the
    module that raised it, from its file), ``count``."""
    groups: dict = {}
    for w in caught:
        parts = Path(str(w.filename)).with_suffix("").parts
        where = ".".join(parts[parts.index("biomech"):]) if "biomech" in parts else Path(str(w.filename)).stem
        key = (w.category.__name__, str(w.message), where)
        groups[key] = groups.get(key, 0) + 1
    return [{"category": c, "message": m, "where": wh, "count": n} for (c, m, wh), n in sorted(groups.items())]


def _write_table(path: Path, time, labels, data, name: str) -> str:
    write_storage(path, time, list(labels), np.asarray(data, float), name=name)
    return path.name


def _static_optimization(model, table, loads, config: TrialConfig, form: str):
    kw = dict(actuators=config.actuators, t0=config.t0, t1=config.t1, lowpass=config.lowpass,
              solver=config.solver, reserves=config.reserves, simbody_compat=config.simbody_compat,
              allow_extra_columns=config.allow_extra_columns)
    if form == "rigid":
        kw["passive"] = config.passive
    return static_optimization(model, table, loads, tendon=form, **kw)


def analyze_trial(config: TrialConfig, out_dir, *, report: bool = True, progress=None) -> dict:
    """Analyse one trial into ``out_dir`` (created) and return its summary (also written to
    ``out_dir/summary.json``). See the module docstring for the files. ``progress``: called with
    the name of each step as it starts (:class:`biomech.pipeline.progress.StepProgress`).

    The folder is locked for the run (a second writer gets a DataError) and the run is staged
    (:mod:`biomech.pipeline.folder`): its files replace the previous run's only when it
    completes, the previous run's files it did not write again are removed, and a run that
    fails or is interrupted leaves the previous results (``summary.json`` included) intact.

    Raises :class:`~biomech.errors.BiomechError` when the trial cannot be analysed at all
    (missing or malformed input, coordinates from another model, inverse dynamics failing);
    a static optimization formulation or the report failing is recorded instead."""
    final = Path(out_dir)
    with folder_lock(final), staged_run(final) as stage:
        summary = _analyze_into(config, stage, report=report, progress=progress)
        summary = relocate(summary, str(stage), str(final))
        write_json(stage / SUMMARY_FILE, summary)
        commit(stage, final, last=(SUMMARY_FILE,),
               manifest={"name": config.name, "fingerprint": summary.get("fingerprint")})
        (final / ERROR_FILE).unlink(missing_ok=True)
    return summary


# Over 100 lines: the trial's steps in order (scale, IK, ID, SO per formulation, comparisons, report), each with its error record.
def _analyze_into(config: TrialConfig, out_dir, *, report: bool = True, progress=None) -> dict:
    """The analysis of :func:`analyze_trial`, every file written into ``out_dir`` (the staging
    folder); returns the summary (plain JSON values), not yet written."""

    step = progress or (lambda name: None)
    tic0 = _time.perf_counter()
    out = Path(out_dir)
    name = config.name
    timings = {}
    summary = {"schema": SUMMARY_SCHEMA, "name": name, "task": config.task, "subject": config.subject,
               "status": "running", "fingerprint": fingerprint(config), "settings": config.settings(),
               "errors": {}, "files": {}, "timings": timings}
    summary["biomech_version"] = __version__
    files = summary["files"]
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        check_inputs(config)
        if config.scales_model:  # a single trial scales its own model (a batch does it per subject)
            tic = _time.perf_counter()
            rec = scale_subject(config, out)
            config = scaled_config(config, rec)
            files["scaling"] = dict(rec["files"], record=Path(rec["record"]).name)
            timings["scale_s"] = _time.perf_counter() - tic
        if config.scale_record:
            summary["scaling"] = json.loads(Path(config.scale_record).read_text())
        step("loading the model")
        tic = _time.perf_counter()
        model = _load_model(config)
        timings["load_model_s"] = _time.perf_counter() - tic
        if model.muscles is None:
            raise DataError(f"trial {name!r}: model {model.name!r} ({model.source}) has no muscles")
        mass = config.mass if config.mass is not None else model.total_mass
        if config.mass is not None and abs(config.mass - model.total_mass) > 0.05 * config.mass:
            warnings.warn(f"trial {name!r}: stated mass {config.mass:.1f} kg differs from the model's "
                          f"{model.total_mass:.1f} kg by more than 5 %")
        p = model.muscles.params
        summary["model"] = {"name": model.name, "source": model.source, "nq": model.nq, "nm": model.nm,
                            "model_mass_kg": model.total_mass, "mass_kg": mass,
                            "coord_names": list(model.coord_names),
                            "coord_motion": list(model.coord_motion),
                            "coord_range": np.asarray(model.coord_range, float),
                            "root_body": root_body(model),
                            "root_coordinates": sorted(_root_coordinates(model))}
        summary["muscles"] = {"names": list(p.names),
                              "max_isometric_force": np.asarray(p.max_isometric_force, float),
                              "optimal_fiber_length": np.asarray(p.optimal_fiber_length, float),
                              "tendon_slack_length": np.asarray(p.tendon_slack_length, float),
                              "max_contraction_velocity": np.asarray(p.max_contraction_velocity, float)}

        coordinates, loads_file = config.coordinates, config.external_loads
        if config.c3d:
            step("converting the C3D file")
            tic = _time.perf_counter()
            c3d = convert_trial_c3d(config, out)
            files["c3d"] = {k: Path(v).name for k, v in c3d.items() if k != "plates"}
            summary["c3d"] = {"source": config.c3d, "rotation": config.c3d_rotation,
                              "plates": c3d["plates"], "plate_mapping": config.settings()["c3d_plates"],
                              "external_loads_used": "trial's external_loads" if loads_file else "converted"}
            loads_file = loads_file or c3d.get("external_loads")
            timings["c3d_s"] = _time.perf_counter() - tic
        if config.markers or config.c3d:
            step("inverse kinematics")
            tic = _time.perf_counter()
            ik = run_inverse_kinematics(config, model, config.markers or c3d["trc"], out)
            files.update(ik["files"])
            summary["inverse_kinematics"] = ik["record"]
            coordinates = ik["path"]
            timings["inverse_kinematics_s"] = _time.perf_counter() - tic
        summary["inputs"] = {"coordinates": coordinates, "external_loads": loads_file}

        tic = _time.perf_counter()
        table = read_storage(coordinates)
        check_coordinate_columns(model, table, config.allow_extra_columns)
        loads = read_external_loads(loads_file) if loads_file else None
        timings["read_inputs_s"] = _time.perf_counter() - tic

        # inverse dynamics
        step("inverse dynamics")
        tic = _time.perf_counter()
        ids = inverse_dynamics(model, table, loads, t0=config.t0, t1=config.t1, lowpass=config.lowpass,
                               allow_extra_columns=config.allow_extra_columns,
                               simbody_compat=config.simbody_compat)
        if config.height is not None:  # the subject's COM height from the stated stature (Winter 2009)
            ids = dataclasses.replace(ids, com_height=COM_HEIGHT_PER_STATURE * config.height)
        id_file, residuals_file = ids.write(out, name)
        files["id"], files["id_residuals"] = id_file.name, residuals_file.name
        timings["inverse_dynamics_s"] = _time.perf_counter() - tic
        t0, t1 = float(ids.time[0]), float(ids.time[-1])
        summary["window"] = [t0, t1]
        summary["frames"] = int(ids.time.size)
        summary["inverse_dynamics"] = {
            "residuals": ids.residual_summary(),
            "peak_abs": {lab: float(np.abs(ids.tau[:, i]).max()) for i, lab in enumerate(ids.labels)}}

        # events and cycles
        step("events, cycles and segment kinematics")
        tic = _time.perf_counter()
        up = -model.gravity / np.linalg.norm(model.gravity)
        events, cycles = task_cycles(config.task, loads, t0, t1, side=config.cycle_side,
                                     threshold=config.event_threshold_n, up=up)
        summary["events"] = {e.name: e.as_dict() for e in events}
        summary["cycles"] = [c.as_dict() for c in cycles]
        if config.task in ("walk", "run"):  # the report shows every cycle of both feet
            summary["cycles_by_side"] = {s: [c.as_dict() for c in gait_cycles(events, t0, t1, s)] for s in ("r", "l")}
        summary["event_threshold_n"] = config.event_threshold_n
        if loads is not None:
            ground = [F for F in loads.forces if F.force_expressed_in_body == "ground"]
            if ground:
                keep = (loads.time >= t0 - 0.05) & (loads.time <= t1 + 0.05)
                files["vertical_grf"] = _write_table(out / f"{name}_vertical_grf.sto", loads.time[keep],
                                                     [F.name for F in ground],
                                                     np.column_stack([F.force[keep] @ up for F in ground]),
                                                     "Vertical GRF")
                files["grf"] = write_grf(loads, t0, t1, out, name)
        files.update(write_coordinates_and_speeds(model, table, ids.kinematics, out, name))
        files["segments"] = write_segments(model, ids.kinematics, out, name)
        if config.task == "jump":
            seg = read_storage(out / files["segments"])  # the file just written
            summary["phases"] = jump_phases(summary["cycles"], seg.time, seg.column(f"{root_body(model)}_y")
                                            if abs(up[1]) > 0.5 else seg.columns([f"{root_body(model)}_{a}"
                                                                                for a in "xyz"]) @ up)
        timings["events_s"] = _time.perf_counter() - tic

        # muscle analysis (geometry)
        if config.muscle_analysis:
            step("muscle analysis")
            tic = _time.perf_counter()
            ma = muscle_analysis(model, table, out, t0=config.t0, t1=config.t1, lowpass=config.lowpass, name=name,
                                 allow_extra_columns=config.allow_extra_columns)
            files["muscle_analysis"] = {k: Path(v).name for k, v in ma.items() if not k.startswith("moment_arm_")}
            files["muscle_analysis"]["moment_arms"] = sorted(Path(v).name for k, v in ma.items()
                                                             if k.startswith("moment_arm_"))
            timings["muscle_analysis_s"] = _time.perf_counter() - tic

        # static optimization, one formulation at a time
        summary["static_optimization"] = {}
        files["static_optimization"] = {}
        solved = {}
        for form in config.tendon if "static_optimization" in config.steps else ():
            step(f"static optimization ({form})")
            tic = _time.perf_counter()
            try:
                res = _static_optimization(model, table, loads, config, form)
                prefix = f"{name}_{form}"
                res.write(out, prefix)
                so_files = {k: Path(v).name for k, v in res.output_files(out, prefix).items()}
                states = _fiber_states(model, res, form)
                for key, label in FIBER_FILES.items():
                    so_files[key] = _write_table(out / f"{prefix}_MuscleAnalysis_{label}.sto", res.time,
                                                 res.muscle_names, states[key], label)
                if getattr(res.details, "excitation", None) is not None:
                    so_files["excitation"] = _write_table(out / f"{prefix}_StaticOptimization_excitation.sto",
                                                          res.time, res.muscle_names, res.details.excitation,
                                                          "Excitation")
            except Exception as exc:  # recorded: the other formulations still run
                summary["errors"][f"static_optimization:{form}"] = {
                    "type": type(exc).__name__, "message": str(exc), "traceback": traceback.format_exc()}
                summary["static_optimization"][form] = {"status": "failed", "error": f"{type(exc).__name__}: {exc}"}
                timings[f"so_{form}_s"] = _time.perf_counter() - tic
                continue
            files["static_optimization"][form] = so_files
            if config.emg:  # kept for the EMG comparison below
                solved[form] = res
            tau_id = ids.tau  # the peak joint moments the ID file reports
            st = res.status
            ls = st == "least-squares"
            rec = {"status": "ok", "frames": int(res.time.size), "optimal_frames": int(np.sum(st == "optimal")),
                   "infeasible_frames": int(np.sum(ls)), "failed_frames": int(np.sum(st == "failed")),
                   "infeasible_times": [float(x) for x in res.time[ls][:200]],
                   "max_violation": float(np.nanmax(res.violation)) if res.violation.size else 0.0,
                   "solve_time_s": float(np.nansum(res.solve_time)), "solver": res.solver,
                   "passive": res.passive,
                   "activation_peak": float(np.nanmax(res.activation)) if res.activation.size else 0.0,
                   "reserves": _reserves(model, res, tau_id, list(model.coord_names))}
            rec["reserves_ok"] = all(r.get("ok", True) for r in rec["reserves"].values())
            if getattr(res.details, "excitation_out_of_range", None) is not None:
                rec["excitation_out_of_range_frames"] = int(np.any(res.details.excitation_out_of_range, axis=1).sum())
            summary["static_optimization"][form] = rec
            timings[f"so_{form}_s"] = _time.perf_counter() - tic
            del res, states

        # EMG against each formulation's activations, and the EMG-driven moments against ID
        if config.emg:
            step("EMG against the formulations")
            tic = _time.perf_counter()
            try:
                emg = emg_analysis(model, table, loads, config.emg, config.emg_map, out, name, t0=config.t0,
                                   t1=config.t1, lowpass=config.lowpass,
                                   processing=dict(config.emg_processing or ()), solutions=solved,
                                   calibration_window=config.emg_calibration_window)
                files["emg"] = sorted(p.name for p in emg.paths)
                summary["emg"] = emg.summary()
            except Exception as exc:  # recorded: the trial's other results stand
                summary["errors"]["emg"] = {"type": type(exc).__name__, "message": str(exc),
                                            "traceback": traceback.format_exc()}
            timings["emg_s"] = _time.perf_counter() - tic
            del solved

        # residual reduction and tracking (OpenSim's RRA, then CMC from its outputs)
        if "rra" in config.steps or "track" in config.steps:  # over the frames, within the coordinates' span
            window = (max(t0, float(table.time[0])), min(t1, float(table.time[-1])))
            summary["tracking_window"] = list(window)
            run_tracking_steps(config, model, coordinates, loads_file, window, out, summary, progress=step)
    summary["warnings"] = sorted({f"{w.category.__name__}: {w.message}" for w in caught})
    summary["warning_records"] = warning_records(caught)

    # comparisons from the saved files (the report reads the same numbers)
    # deferred: biomech.report loads matplotlib (1.5-1.9 s measured here), which `import biomech` must not pay
    from biomech.report import trial_report  # deferred: see above
    from biomech.report.compare import formulation_comparison, reference_agreement  # deferred: see above
    from biomech.report.results import TrialResults  # deferred: see above

    step("comparisons")
    tic = _time.perf_counter()
    summary["status"] = "partial" if summary["errors"] else "ok"
    results = TrialResults(out, _plain(summary))
    summary["comparison"] = {}
    for other in ("compliant", "fully-activated"):
        if "rigid" in results.formulations and other in results.formulations:
            summary["comparison"][f"rigid_vs_{other}"] = formulation_comparison(results, "rigid", other)
    summary["reference"] = reference_agreement(results)
    timings["comparison_s"] = _time.perf_counter() - tic
    if report:
        tic = _time.perf_counter()
        try:
            timings["total_s"] = _time.perf_counter() - tic0
            trial_report(TrialResults(out, _plain(summary)), out / REPORT_FILE,
                         progress=(lambda name: progress(f"report: {name}")) if progress else None)
            files["report"] = REPORT_FILE
        except Exception as exc:
            summary["errors"]["report"] = {"type": type(exc).__name__, "message": str(exc),
                                           "traceback": traceback.format_exc()}
            summary["status"] = "partial"
        timings["report_s"] = _time.perf_counter() - tic
    timings["total_s"] = _time.perf_counter() - tic0
    return _plain(summary)


def _plain(summary: dict) -> dict:
    """The summary as it reads back from summary.json (plain JSON values)."""
    return json.loads(json.dumps(json_safe(summary), allow_nan=False))


def up_to_date(config: TrialConfig, out_dir, report: bool = False) -> dict | None:
    """The saved summary when ``out_dir`` holds a successful analysis of exactly these inputs
    and settings (same fingerprint, every listed file present, and the report when ``report``),
    else None."""
    path = Path(out_dir) / SUMMARY_FILE
    try:
        summary = json.loads(path.read_text())
    except (OSError, ValueError):
        return None
    if summary.get("status") != "ok" or summary.get("fingerprint") != fingerprint(config):
        return None
    if report and "report" not in summary.get("files", {}):
        return None

    def names(x):
        if isinstance(x, dict):
            for v in x.values():
                yield from names(v)
        elif isinstance(x, list):
            for v in x:
                yield from names(v)
        elif isinstance(x, str):
            yield x

    if not all((Path(out_dir) / f).is_file() for f in names(summary.get("files", {}))):
        return None
    return summary
