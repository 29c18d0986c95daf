"""OpenSim's ScaleTool: generic model + marker set -> scaled model with its markers placed.

:func:`scale_model` runs the three steps of a ScaleTool setup as OpenSim 4.6 does
(``ScaleTool::run``):

1. GenericModelMaker: load the generic .osim and add the marker-set file's markers to it
   (``Model::updateMarkerSet``: a marker of the same name is replaced).
2. ModelScaler (when present and applied): per-body factors (:func:`biomech.model.scale.scale_factors`)
   then ``Model::scale``: path lengths of the muscles in the default pose, every component's
   geometry, the inertial properties (masses scaled by the volume factor unless
   ``preserve_mass_distribution``), the masses normalised to the subject ``mass`` when it is
   positive, and the muscles' optimal fibre and tendon slack lengths times (new / old path
   length in the default pose). See :mod:`biomech.model.scale`.
3. MarkerPlacer (when present and applied), ``MarkerPlacer::processModel``:

   - the static trial's time range is clipped to the data; the IK target is the mean of the
     rows whose time lies in the range (``TimeSeriesTable::averageRow``; a marker missing in
     one of them is missing); the markers are moved to the mean over the frames of
     ``MarkerData::averageFrames`` (from the last frame at or before t0 to the first at or
     after t1, frames where a marker is missing left out); ``max_marker_movement`` (in the
     file's units) only warns, as in OpenSim;
   - model markers absent from the marker file are deleted;
   - one frame of inverse kinematics (:func:`biomech.inverse.kinematics.inverse_kinematics`)
     with the placer's IK tasks, from the default pose;
   - every marker that is not ``fixed`` and has a position is moved to where its experimental
     marker is, expressed in its parent frame, at the IK pose.

The model is renamed after the tool and written as an .osim that OpenSim opens. Everything the
steps do not touch stays as in the generic file.
"""
from __future__ import annotations

import dataclasses
import tempfile
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from biomech.errors import DataError, ModelError
from biomech.io.osim_write import OsimDocument
from biomech.io.scale_setup import ScaleSetup, read_marker_set, read_scale_setup
from biomech.model import scale as _scale
from biomech.tools.load import load_model
from biomech.inverse.kinematics import inverse_kinematics
from biomech.io.trc import MarkerTable, read_trc
from biomech.model.kinematics import body_poses
from biomech.io.osim_write import format_vector
from biomech.io.storage import write_storage
from biomech.model.kinematics import marker_positions

__all__ = ["ScaleResult", "scale_model", "place_markers", "write_scale_set"]

_UNITS_TO_M = {"mm": 1e-3, "millimeters": 1e-3, "cm": 1e-2, "centimeters": 1e-2, "m": 1.0,
               "meters": 1.0}


@dataclass(frozen=True)
class ScaleResult:
    """What :func:`scale_model` did.

    Attributes:
        setup: the setup run.
        document: the scaled model (an :class:`~biomech.io.osim_write.OsimDocument`).
        path: the file written, or None.
        factors: the per-body :class:`~biomech.model.scale.ScaleFactors` (ones when the
            ModelScaler did not run).
        scaled: whether the ModelScaler ran.
        total_mass: kg, of the final model.
        muscle_names: muscles whose lengths were rescaled.
        length_before, length_after: (nm,) path lengths in the default pose before and
            after scaling, m.
        scaled_only_markers: {marker: (3,) location in its parent frame, m} after scaling and
            before marker placement (the ModelScaler's output model).
        placed: whether the MarkerPlacer ran.
        static_pose: the :class:`~biomech.inverse.kinematics.IKResult` of the static pose
            (one frame), or None.
        markers_moved: markers relocated onto their experimental positions.
        markers_deleted: model markers removed because the static trial lacks them.
    """

    setup: ScaleSetup
    document: OsimDocument
    path: Path | None
    factors: _scale.ScaleFactors
    scaled: bool
    total_mass: float
    muscle_names: tuple = ()
    length_before: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    length_after: np.ndarray = dataclasses.field(default_factory=lambda: np.zeros(0))
    scaled_only_markers: dict = dataclasses.field(default_factory=dict)
    placed: bool = False
    static_pose: object = None
    markers_moved: tuple = ()
    markers_deleted: tuple = ()


def _load(doc: OsimDocument, muscles: bool = True, quiet: bool = True):
    """The document as a biomech Model (through a temporary file); ``quiet`` silences the
    importer's warnings (given once already, for the generic model)."""

    with tempfile.TemporaryDirectory() as tmp:
        path = doc.write(Path(tmp) / (doc.path.stem + ".osim"))
        with warnings.catch_warnings():
            if quiet:
                warnings.simplefilter("ignore")
            return load_model(path, muscles=muscles)


def _default_lengths(model) -> np.ndarray:
    if model.nm == 0:
        return np.zeros(0)
    q = model.default_q()
    return np.asarray(model.muscles.paths.evaluate(model, q[None]).lengths)[0]


def _clip_range(time: np.ndarray, time_range, where: str) -> tuple[float, float]:
    if time_range is None:
        raise DataError(f"{where}: <time_range> is not given")
    t0 = max(float(time_range[0]), float(time[0]))
    t1 = min(float(time_range[1]), float(time[-1]))
    if t1 <= t0:
        raise DataError(f"{where}: time range {time_range[0]:g}-{time_range[1]:g} s leaves no "
                        f"interval within the marker data ({time[0]:g}-{time[-1]:g} s)")
    return t0, t1


def _static_rows(markers, t0: float, t1: float, max_movement: float):
    """(IK target (n_markers, 3), placement target (n_markers, 3)), m (module docstring)."""
    time = np.asarray(markers.time, dtype=float)
    rows = (time >= t0) & (time <= t1)
    if not rows.any():
        raise DataError(f"{markers.path}: no frame between {t0:g} and {t1:g} s to average")
    ik_row = markers.xyz[rows].mean(axis=0)
    i0, i1 = _scale.marker_frame_range(time, t0, t1)
    block = markers.xyz[i0:i1 + 1]
    present = np.isfinite(block).all(axis=2)
    counts = present.sum(axis=0)
    total = np.where(present[..., None], block, 0.0).sum(axis=0)
    move_row = np.where(counts[:, None] > 0, total / np.maximum(counts, 1)[:, None], np.nan)
    if max_movement > 0:
        unit = _UNITS_TO_M.get(markers.units_in_file.strip().lower(), 1.0)
        span = (np.where(present[..., None], block, -np.inf).max(axis=0)
                - np.where(present[..., None], block, np.inf).min(axis=0)) / unit
        for k in np.flatnonzero((counts > 0) & (span.max(axis=1) > max_movement)):
            warnings.warn(f"movement of marker {markers.marker_names[k]!r} in {markers.path} is "
                          f"{span[k].max():g} {markers.units_in_file} (max_marker_movement = "
                          f"{max_movement:g})", stacklevel=3)
    return ik_row, move_row


def place_markers(doc: OsimDocument, setup: ScaleSetup, q=None):
    """MarkerPlacer::processModel on the document, in place (module docstring, step 3).

    Args:
        doc: the scaled model.
        setup: the ScaleTool setup (its MarkerPlacer part is used).
        q: (nq,) the static pose to place the markers at (rad, m), instead of solving it.

    Returns:
        (IKResult of the static pose or None when ``q`` is given, markers moved, markers deleted).
    """

    placer = setup.placer
    where = f"{setup.path}: MarkerPlacer"
    if placer.marker_file is None:
        raise DataError(f"{where}: <marker_file> is not given")
    markers = read_trc(placer.marker_file)
    t0, t1 = _clip_range(markers.time, placer.time_range, where)
    ik_row, move_row = _static_rows(markers, t0, t1, placer.max_marker_movement)
    file_names = list(markers.marker_names)

    deleted = tuple(m.get("name") for m in doc.markers() if m.get("name") not in file_names)
    doc.remove_markers(deleted)
    model = _load(doc, muscles=False)
    table = MarkerTable(path=str(placer.marker_file), time=np.array([t0]), frame=np.array([1]),
                        marker_names=file_names, xyz=ik_row[None], rate=markers.rate,
                        units_in_file=markers.units_in_file, header=dict(markers.header))
    if q is None:
        ik = inverse_kinematics(model, table, tasks=placer.tasks)
        q = ik.q[0]
    else:
        ik = None
        q = np.asarray(q, dtype=float)
        if q.shape != (model.nq,):
            raise DataError(f"static pose: expected {model.nq} coordinates, got shape {q.shape}")
    pos, rot = body_poses(model, q)
    moved = []
    for m in doc.markers():
        name = m.get("name")
        if (m.findtext("fixed") or "").strip().lower() in ("true", "1"):
            continue
        k = file_names.index(name)
        p = move_row[k]
        if not np.all(np.isfinite(p)):
            warnings.warn(f"marker {name!r} has no valid position in {placer.marker_file} between "
                          f"{t0:g} and {t1:g} s; it is not moved", stacklevel=2)
            continue
        ref = m.findtext("socket_parent_frame") or ""
        body, X = doc.frame_body(ref, "/markerset", f"Marker {name!r}")
        if body == _scale.GROUND:
            p_body = p
        else:
            b = model.body_index(body)
            p_body = rot[b].T @ (p - pos[b])
        p_frame = X[:3, :3].T @ (p_body - X[:3, 3])
        doc.set_property(m, "location", p_frame)
        moved.append(name)
    return ik, tuple(moved), deleted


def _marker_locations(doc: OsimDocument) -> dict:
    return {m.get("name"): doc.vector(m, "location", 3, default=(0, 0, 0)) for m in doc.markers()}


def scale_model(setup, *, model_file=None, out=None, static_motion=None, scale_set=None,
                static_pose_q=None) -> ScaleResult:
    """Run a ScaleTool setup (module docstring) and write the scaled model.

    Args:
        setup: a ScaleTool setup file or a :class:`~biomech.io.scale_setup.ScaleSetup`.
        model_file: the generic .osim, overriding the setup's ``model_file``.
        out: the .osim to write (None: nothing is written).
        static_motion: optional .mot to write the static pose to (coordinates, rotational ones
            in degrees, as an IK motion file).
        scale_set: optional .xml to write the scale factors to (an OpenSim ScaleSet).
        static_pose_q: (nq,) place the markers at this pose (rad, m) instead of solving the
            static inverse kinematics (e.g. OpenSim's own static pose).

    Returns:
        :class:`ScaleResult`.

    Raises:
        DataError: a setup or marker file is missing or malformed, measurements without a
            marker file or time range, a time range outside the data.
        ModelError: the generic model is missing, malformed or uses something unsupported.
    """
    if not isinstance(setup, ScaleSetup):
        setup = read_scale_setup(setup)
    generic = Path(model_file) if model_file is not None else setup.model_file
    if generic is None:
        raise ModelError(f"{setup.path}: GenericModelMaker has no <model_file> (give one with model_file=)")
    if not generic.exists():
        raise ModelError(f"{generic}: generic model not found (named by {setup.path})")
    doc = OsimDocument.read(generic)

    # 1. GenericModelMaker
    if setup.marker_set_file is not None:
        for mk in read_marker_set(setup.marker_set_file):
            doc.put_marker(mk.name, mk.frame, mk.location, mk.fixed)

    # 2. ModelScaler
    model0 = _load(doc, quiet=False)
    factors = _scale.ScaleFactors(tuple(model0.body_names), np.ones((len(model0.body_names), 3)))
    scaler = setup.scaler
    scaled = scaler is not None and scaler.apply
    names, before, after = (), np.zeros(0), np.zeros(0)
    if scaled:
        positions, markers = None, None
        if "measurements" in scaler.scaling_order and any(m.apply for m in scaler.measurements):

            if scaler.marker_file is None:
                raise DataError(f"{setup.path}: ModelScaler uses measurements but <marker_file> is empty")
            markers = read_trc(scaler.marker_file)
            p = marker_positions(model0, model0.default_q()) if model0.marker_names else np.zeros((0, 3))
            positions = dict(zip(model0.marker_names, p))
        factors = _scale.scale_factors(model0.body_names, scaler, positions, markers)
        names = tuple(model0.muscles.names) if model0.nm else ()
        before = _default_lengths(model0)
        _scale.scale_geometry(doc, factors)
        _scale.scale_inertial_properties(doc, factors, scale_mass=not scaler.preserve_mass_distribution)
        if setup.mass > 0:
            mass = _scale.total_mass(doc)
            if mass > 0:
                _scale.scale_masses(doc, setup.mass / mass)
        model1 = _load(doc)
        if tuple(model1.muscles.names if model1.nm else ()) != names:
            raise ModelError(f"{generic}: the muscles changed while scaling")
        after = _default_lengths(model1)
        ratio = np.divide(after, before, out=np.full(before.shape, np.nan), where=before > 0)
        _scale.rescale_muscles(doc, names, ratio)
    scaled_only = _marker_locations(doc)

    # 3. MarkerPlacer
    placer = setup.placer
    placed = placer is not None and placer.apply
    ik, moved, deleted = None, (), ()
    if placed:
        ik, moved, deleted = place_markers(doc, setup, q=static_pose_q)

    doc.set_name(setup.name)
    path = doc.write(out) if out is not None else None
    if static_motion is not None and ik is not None:

        Path(static_motion).parent.mkdir(parents=True, exist_ok=True)
        write_storage(static_motion, ik.time, list(ik.coord_names), ik.q_opensim_units(),
                      name="static pose", in_degrees=True)
    if scale_set is not None:
        write_scale_set(scale_set, factors, name=f"{setup.name}_scaleSet_applied")
    return ScaleResult(setup=setup, document=doc, path=path, factors=factors, scaled=scaled,
                       total_mass=_scale.total_mass(doc), muscle_names=names, length_before=before,
                       length_after=after, scaled_only_markers=scaled_only, placed=placed,
                       static_pose=ik, markers_moved=moved, markers_deleted=deleted)


def write_scale_set(path, factors: _scale.ScaleFactors, name: str = "scaleSet") -> Path:
    """Write the per-body factors as an OpenSim ScaleSet file (as ModelScaler's
    ``output_scale_file``; ground included with ones)."""

    lines = ['<?xml version="1.0" encoding="UTF-8" ?>', '<OpenSimDocument Version="40000">',
             f'\t<ScaleSet name="{name}">', "\t\t<objects>"]
    for body, f in [("ground", np.ones(3))] + list(zip(factors.body_names, factors.factors)):
        lines += ["\t\t\t<Scale>", f"\t\t\t\t<scales> {format_vector(f)}</scales>",
                  f"\t\t\t\t<segment>{body}</segment>", "\t\t\t\t<apply>true</apply>", "\t\t\t</Scale>"]
    lines += ["\t\t</objects>", "\t\t<groups />", "\t</ScaleSet>", "</OpenSimDocument>", ""]
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    path.write_text("\n".join(lines), encoding="utf-8")
    return path
