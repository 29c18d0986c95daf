"""Trials that start from markers: scaling to a static trial, C3D conversion, marker inverse
kinematics, as the first steps of :func:`biomech.pipeline.analyze.analyze_trial` and
:func:`biomech.pipeline.batch.run_batch`.

- **Scaling** (:func:`scale_subject`): with ``static_markers`` and a ``scale_setup`` the setup's
  ScaleTool runs (:func:`biomech.pipeline.scale.scale_model`) on the trial's generic ``model``
  (an .osim), the static trial and ``mass`` replacing the setup's marker files and mass
  (a setup without a time range gets the static trial's whole duration). With a ``marker_set``
  and no setup, the marker set is put on the model, the masses are normalised to ``mass``
  (mass distribution preserved) and every marker is placed on the static trial (its whole
  duration, weight 1): the segments are not resized, as no measurement is defined. Written:
  ``<label>_scaled.osim``, ``<label>_scale_set.xml`` (OpenSim ScaleSet), ``<label>_static_pose.mot``
  and ``<label>_scale.json`` (:data:`SCALE_SCHEMA`: the factors, masses, static-pose marker errors and
  a fingerprint of the inputs; a folder whose record matches the inputs is reused).
- **C3D** (:func:`convert_trial_c3d`): :func:`biomech.io.c3d_convert.convert_c3d` writes
  ``<c3d stem>.trc``, ``_grf.mot`` and ``_external_loads.xml`` into the trial folder; each plate
  contact goes to the foot whose markers are nearest its centre of pressure, or as
  ``c3d_plates`` says; anything ambiguous is an error naming the plate and the times (never a
  silent assignment). The trial then runs as a marker trial, with these loads unless the trial
  names its own ``external_loads``.
- **Inverse kinematics** (:func:`run_inverse_kinematics`): the marker tasks of ``ik_setup``
  (its weights and coordinate tasks; its model and marker file are not used: the trial's are),
  or weight 1 for every model marker in the file. The frames solved are those of the marker
  file that enclose the time window widened by ``IK_MARGIN`` (0.1 s) on each side (clipped to
  the file), so that the filter and splines of inverse dynamics have data beyond the window's
  edges, as they do when OpenSim's IK result covers the whole trial. Written: ``<trial>_ik.mot`` (degrees) and
  ``<trial>_ik_marker_errors.sto``; the analysis then reads ``<trial>_ik.mot`` exactly as a
  given coordinates file.
"""
from __future__ import annotations

import dataclasses
import hashlib
import json
import math
import os
import warnings
from pathlib import Path

import numpy as np

from biomech.errors import DataError
from biomech.pipeline.config import SCALE_KEYS, TrialConfig, file_digest
from biomech.version import __version__
from biomech.io.trc import read_trc
from biomech.io.ik_setup import IKTaskSet
from biomech.io.scale_setup import MarkerPlacerSetup, ModelScalerSetup, ScaleSetup, read_scale_setup
from biomech.pipeline.json_files import write_json
from biomech.pipeline.scale import scale_model
from biomech.io.c3d_convert import convert_c3d
from biomech.io.external_loads import read_external_loads
from biomech.tools.inverse_kinematics import inverse_kinematics  # the tools front door: reads from_file coordinate files
from biomech.io.ik_setup import read_ik_setup

SCALE_SCHEMA = "biomech.scaling/1"
#: fewest markers inverse kinematics accepts: 3, and at least one per 3 free coordinates
MIN_MARKERS = 3


# ----------------------------------------------------------------------------- scaling


def _scale_inputs(config: TrialConfig) -> dict:
    """What a scaled model depends on: settings and the digests of every file."""

    files = {"model": config.model}
    for key in SCALE_KEYS:
        if getattr(config, key):
            files[key] = getattr(config, key)
    extra = config.input_files().get("scale_setup_files", [])
    digests = {k: file_digest(p) if os.path.isfile(p) else "missing" for k, p in files.items()}
    digests["scale_setup_files"] = [file_digest(p) for p in extra]
    return {"files": files, "digests": digests, "mass": config.mass, "biomech": __version__}


def scale_fingerprint(config: TrialConfig) -> str:
    """sha256 of the scaling inputs of ``config`` (equal: the same scaled model)."""
    payload = json.dumps(_scale_inputs(config), sort_keys=True)
    return hashlib.sha256(payload.encode()).hexdigest()


def scale_label(config: TrialConfig) -> str:
    """The name of a trial's scaled model: its subject id, else the trial's name."""
    return config.subject or config.name


def _whole_range(path) -> tuple:

    t = read_trc(path).time
    return (float(t[0]), float(t[-1]))


def _scale_setup(config: TrialConfig, label: str):
    """The ScaleSetup to run for ``config`` (module docstring)."""

    static = Path(config.static_markers) if config.static_markers else None
    if config.scale_setup:
        setup = read_scale_setup(config.scale_setup)
        changes = {}
        if config.mass is not None:
            changes["mass"] = float(config.mass)
        if config.marker_set:
            changes["marker_set_file"] = Path(config.marker_set)
        for part in ("scaler", "placer"):
            sub = getattr(setup, part)
            if sub is None or static is None:
                continue
            sub_changes = {"marker_file": static}
            if sub.time_range is None:
                sub_changes["time_range"] = _whole_range(static)
            changes[part] = dataclasses.replace(sub, **sub_changes)
        return dataclasses.replace(setup, **changes) if changes else setup
    rng = _whole_range(static)
    return ScaleSetup(path=Path(config.marker_set), name=label, mass=float(config.mass),
                      model_file=Path(config.model), marker_set_file=Path(config.marker_set),
                      scaler=ModelScalerSetup(apply=True, scaling_order=(), marker_file=static, time_range=rng,
                                              preserve_mass_distribution=True),
                      placer=MarkerPlacerSetup(apply=True, tasks=IKTaskSet(), marker_file=static, time_range=rng))


def scale_subject(config: TrialConfig, out_dir, label: str | None = None) -> dict:
    """Scale ``config``'s generic model to its static trial (module docstring) into ``out_dir``
    and return the scaling record (also ``<label>_scale.json``): ``model`` (the scaled .osim),
    ``factors`` {body: [x, y, z]}, ``total_mass`` kg, static-pose marker errors (m), the files
    and the inputs' fingerprint. A record in ``out_dir`` with the same fingerprint whose files
    exist is returned as it is (``reused`` true).

    Raises:
        DataError, ModelError: what :func:`~biomech.pipeline.scale.scale_model` raises, or an
            input file that does not exist (named with its role).
    """

    label = label or scale_label(config)
    where = f"trial {config.name!r}: scaling"
    for key in ("model",) + SCALE_KEYS:
        path = getattr(config, key)
        if path and not os.path.isfile(path):
            raise DataError(f"{where}: {key} file {path} does not exist")
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    record_path = out / f"{label}_scale.json"
    fp = scale_fingerprint(config)
    try:
        old = json.loads(record_path.read_text())
        if old.get("fingerprint") == fp and all((out / f).is_file() for f in old["files"].values()):
            old["reused"] = True
            old["record"] = str(record_path)
            return old
    except (OSError, ValueError, KeyError, AttributeError):
        pass
    setup = _scale_setup(config, label)
    files = {"model": f"{label}_scaled.osim", "scale_set": f"{label}_scale_set.xml",
             "static_pose": f"{label}_static_pose.mot"}
    with warnings.catch_warnings():
        warnings.filterwarnings("ignore", message=".*NaN.*legacy Storage")
        res = scale_model(setup, model_file=config.model, out=out / files["model"],
                          static_motion=out / files["static_pose"], scale_set=out / files["scale_set"])
    if res.static_pose is None:
        files.pop("static_pose")
    f = res.factors
    rec = {"schema": SCALE_SCHEMA, "label": label, "fingerprint": fp, "inputs": _scale_inputs(config)["files"],
           "setup": str(setup.path), "model": str(out / files["model"]), "files": files,
           "scaled": res.scaled, "placed": res.placed, "total_mass_kg": res.total_mass,
           "factors": {b: [float(x) for x in row] for b, row in zip(f.body_names, f.factors)},
           "measurements": dict(zip(f.measurement_names, (float(x) for x in f.measurement_factors))),
           "markers_moved": len(res.markers_moved), "markers_deleted": list(res.markers_deleted)}
    if res.static_pose is not None:
        ik = res.static_pose
        rec["static_pose"] = {"marker_error_rms_m": float(ik.marker_error_rms[0]),
                              "marker_error_max_m": float(ik.marker_error_max[0]),
                              "worst_marker": str(ik.worst_marker[0]), "markers": len(ik.marker_names)}
    write_json(record_path, rec)
    rec["reused"] = False
    rec["record"] = str(record_path)
    return rec


def scaled_config(config: TrialConfig, record: dict) -> TrialConfig:
    """``config`` with the scaled model of ``record`` as its model (no more scaling keys)."""
    return dataclasses.replace(config, model=record["model"], variant=None, static_markers=None,
                               scale_setup=None, marker_set=None, scale_record=record["record"])


# ----------------------------------------------------------------------------- C3D


def convert_trial_c3d(config: TrialConfig, out_dir) -> dict:
    """Convert the trial's C3D into ``out_dir`` (module docstring). Returns {"trc", "grf",
    "external_loads"} paths (as strings; the last two absent without force plates) and
    "plates": {ExternalForce name: body} of the loads written.

    Raises:
        DataError: a C3D without markers, or what :func:`~biomech.io.c3d_convert.convert_c3d`
            refuses (unreadable file, ambiguous or unassignable plate contacts, ...);
        BiomechError: ezc3d is not installed.
    """

    mapping = dict(config.c3d_plates) if config.c3d_plates else None
    written = convert_c3d(config.c3d, out_dir, rotation=config.c3d_rotation, mapping=mapping)
    if "trc" not in written:
        raise DataError(f"trial {config.name!r}: {config.c3d} holds no markers; inverse kinematics needs them")
    info = {k: str(v) for k, v in written.items()}
    info["plates"] = {}
    if "external_loads" in written:
        loads = read_external_loads(written["external_loads"])
        info["plates"] = {F.name: F.applied_to_body for F in loads.forces}
    return info


# ----------------------------------------------------------------------------- inverse kinematics


#: seconds of marker data solved beyond each end of the analysis window (module docstring)
IK_MARGIN = 0.1


def _enclosing_window(time: np.ndarray, t0, t1) -> tuple:
    """Times of the marker frames enclosing [t0, t1]: the last at or before t0, the first at
    or after t1 (clipped to the file)."""
    i0 = 0 if t0 is None else int(max(np.searchsorted(time, float(t0), side="right") - 1, 0))
    i1 = time.size - 1 if t1 is None else int(min(np.searchsorted(time, float(t1), side="left"), time.size - 1))
    return float(time[i0]), float(time[i1]), i0, i1


def check_marker_coverage(model, table, weights: dict, frames: slice, where: str) -> dict:
    """The markers inverse kinematics will track: in the model and the file, weighted > 0
    (by ``weights``, or all when empty), with data in ``frames``. Raises DataError when they
    are fewer than ``max(MIN_MARKERS, ceil(free coordinates / 3))``; returns lists of the markers
    used, the model markers the file lacks, the file markers the model lacks and those without
    data."""
    in_model = set(model.marker_names)
    names = list(table.marker_names)
    tracked = [n for n in names if n in in_model and (not weights or weights.get(n, 0.0) > 0)]
    xyz = np.asarray(table.xyz, dtype=float)[frames]
    has_data = {n for k, n in enumerate(names) if np.isfinite(xyz[:, k, :]).all(axis=1).any()}
    used = [n for n in tracked if n in has_data]
    free = int(np.sum(~np.asarray(model.coord_locked, dtype=bool))) - len(model.couplers)
    need = max(MIN_MARKERS, math.ceil(free / 3))
    missing = [n for n in model.marker_names if n not in set(names)]
    no_data = [n for n in tracked if n not in has_data]
    if len(used) < need:
        raise DataError(
            f"{where}: only {len(used)} marker(s) of {table.path} are in model {model.name!r}, tracked"
            f"{' (weight > 0 in the IK setup)' if weights else ''} and have data in the time window; inverse "
            f"kinematics of {free} free coordinates needs at least {need}. In use: {', '.join(used) or 'none'}; "
            f"model markers not in the file: {', '.join(missing[:20]) or 'none'}"
            f"{' ...' if len(missing) > 20 else ''}; file markers not in the model: "
            f"{', '.join(n for n in names if n not in in_model)[:400] or 'none'}"
            f"{'; no data in the window: ' + ', '.join(no_data) if no_data else ''}")
    return {"used": used, "model_markers_not_in_file": missing,
            "file_markers_not_in_model": [n for n in names if n not in in_model], "without_data": no_data}


def run_inverse_kinematics(config: TrialConfig, model, markers_path, out_dir) -> dict:
    """Marker IK of the trial (module docstring): writes ``<trial>_ik.mot`` and
    ``<trial>_ik_marker_errors.sto`` into ``out_dir`` and returns the summary record
    (files, frames, markers, marker errors in m, convergence).

    Raises:
        DataError: an unreadable .trc or IK setup, too few markers (:func:`check_marker_coverage`),
            a window outside the marker data.
    """

    where = f"trial {config.name!r}: inverse kinematics"
    table = read_trc(markers_path)
    if table.n_frames == 0:
        raise DataError(f"{where}: {markers_path} has no frames")
    setup = read_ik_setup(config.ik_setup) if config.ik_setup else None
    t0, t1 = config.t0, config.t1
    if setup is not None and setup.time_range is not None:
        t0 = setup.time_range[0] if t0 is None else t0
        t1 = setup.time_range[1] if t1 is None else t1
    time = np.asarray(table.time, dtype=float)
    if t0 is not None and t1 is not None and (t1 < time[0] or t0 > time[-1]):
        raise DataError(f"{where}: time window {t0:g}-{t1:g} s is outside the marker data of {markers_path} "
                        f"({time[0]:g}-{time[-1]:g} s)")
    a, b, i0, i1 = _enclosing_window(time, None if t0 is None else t0 - IK_MARGIN,
                                     None if t1 is None else t1 + IK_MARGIN)
    weights = setup.tasks.marker_weights if setup is not None else {}
    coverage = check_marker_coverage(model, table, weights, slice(i0, i1 + 1), where)
    if setup is None and coverage["model_markers_not_in_file"]:
        warnings.warn(f"{where}: model markers not in {Path(markers_path).name} (not tracked): "
                      f"{', '.join(coverage['model_markers_not_in_file'])}", stacklevel=2)
    res = inverse_kinematics(model, table, setup, t0=a, t1=b)
    mot, err = res.write(out_dir, config.name)
    return {"files": {"ik": Path(mot).name, "ik_marker_errors": Path(err).name},
            "record": {"markers_file": str(markers_path), "setup": config.ik_setup,
                       "weights": "ik_setup" if setup is not None else "1 for every model marker in the file",
                       "window": [float(res.time[0]), float(res.time[-1])], "frames": res.n_frames,
                       "markers": list(res.marker_names),
                       "model_markers_not_in_file": coverage["model_markers_not_in_file"],
                       "file_markers_not_in_model": coverage["file_markers_not_in_model"],
                       "marker_error_rms_median_m": float(np.nanmedian(res.marker_error_rms)),
                       "marker_error_rms_max_m": float(np.nanmax(res.marker_error_rms)),
                       "marker_error_max_m": float(np.nanmax(res.marker_error_max)),
                       "worst_marker": str(res.worst_marker[int(np.nanargmax(res.marker_error_max))]),
                       "unconverged_frames": int(np.sum(~res.converged)),
                       "solve_s": float(res.timings.get("solve", 0.0))},
            "path": str(mot)}
