"""Convert a C3D trial into OpenSim's files: markers (.trc), ground reactions (.mot) and
the ExternalLoads (.xml) that applies each plate's load to a foot.

Output, for ``TRIAL.c3d`` in ``out_dir``:

* ``TRIAL.trc``: every marker, in mm, in the chosen frame; gaps as empty cells.
* ``TRIAL_grf.mot``: per plate k (the C3D's numbering) ``ground_force_k_vx/vy/vz``
  (force, N), ``ground_force_k_px/py/pz`` (point, m) and ``ground_force_k_mx/my/mz``
  (torque, N m), at the analog rate (or the marker rate). Where the normal force
  exceeds the centre-of-pressure threshold the point is the centre of pressure and the
  torque the free moment; elsewhere the point is the plate centre and the torque the
  full moment about it (so the wrench is exact; see :mod:`biomech.io.c3d`). A plate
  stepped on by different feet at different times gets, in addition, columns
  ``ground_force_k_<body>_v*/p*/m*`` that hold its load while that foot is on it and
  zero otherwise.
* ``TRIAL_external_loads.xml``: one ExternalForce per (plate, foot) in use, force and
  point expressed in ground.

Which foot is on a plate is decided, for every contact (a run of samples whose normal
force exceeds the threshold), by the horizontal distance from the centre of pressure
to the nearest marker of each foot (median over the contact): the nearer foot wins when
it is within ``max_distance`` and at least ``margin`` nearer than the other. Or the user
gives an explicit ``mapping`` plate -> body. Anything else (no foot markers, an
ambiguous contact, a loaded plate the mapping leaves out) raises a DataError that says
what to pass: a plate is never assigned silently.
"""
from __future__ import annotations

import re
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biomech.errors import DataError
from biomech.io.c3d import ROTATIONS, C3DTrial, ForcePlate, read_c3d
from biomech.io.external_loads import write_external_loads
from biomech.io.storage import PathLike, write_storage
from biomech.io.trc import write_trc

__all__ = ["PlateContact", "default_foot_markers", "assign_contacts", "convert_c3d",
           "DEFAULT_FOOT_BODIES"]

# Bodies of OpenSim's gait models that carry the feet.
DEFAULT_FOOT_BODIES = {"right": "calcn_r", "left": "calcn_l"}

_SIDE_RE = re.compile(r"^(?P<side>right|left|r|l)[_.\- ]?(?P<rest>.+)$", re.IGNORECASE)
# HEE(L), TOE, MT / MT1 / P5MT, MH (metatarsal head), CAL (calcaneus, not CALF)
_FOOT_TOKEN_RE = re.compile(r"HEE|TOE|MT|MH|CAL(?!F)")


@dataclass
class PlateContact:
    """One contact of a foot with a plate.

    Attributes:
        plate: 1-based plate number.
        start, stop: analog sample range [start, stop) of the contact (loaded samples).
        t_start, t_stop: times of the first and last loaded sample, s.
        body: the body the load is applied to.
        method: "markers" (by centre of pressure) or "mapping" (given by the user).
        distances: body -> median horizontal distance (m) from the centre of pressure
            to that foot's nearest marker (empty for "mapping").
        peak_force: largest normal force during the contact, N.
    """

    plate: int
    start: int
    stop: int
    t_start: float
    t_stop: float
    body: str
    method: str
    distances: dict[str, float] = field(default_factory=dict)
    peak_force: float = 0.0


def default_foot_markers(names: list[str],
                         bodies: dict[str, str] | None = None) -> dict[str, list[str]]:
    """Foot markers recognised by name.

    A foot marker has a side prefix (R, L, Right, Left, optionally followed by ``_``,
    ``.``, ``-`` or a space; a Vicon ``subject:`` prefix is ignored) and a foot token
    (HEE, TOE, MT, MH, CAL but not CALF) in the rest: RHEE, LHEEL, RTOE, L_MT5, RP1MT.

    Args:
        names: marker names.
        bodies: side -> body, default :data:`DEFAULT_FOOT_BODIES`.

    Returns:
        body -> marker names, for the sides that have any.
    """
    bodies = DEFAULT_FOOT_BODIES if bodies is None else bodies
    out: dict[str, list[str]] = {}
    for name in names:
        m = _SIDE_RE.match(name.rsplit(":", 1)[-1])
        if m and _FOOT_TOKEN_RE.search(m.group("rest").upper()):
            side = "right" if m.group("side").lower().startswith("r") else "left"
            out.setdefault(bodies[side], []).append(name)
    return out


def _runs(mask: np.ndarray) -> list[tuple[int, int]]:
    """[start, stop) index ranges where ``mask`` is True."""
    m = np.concatenate([[0], mask.astype(np.int8), [0]])
    d = np.diff(m)
    return list(zip(np.flatnonzero(d == 1).tolist(), np.flatnonzero(d == -1).tolist()))


def _contacts(trial: C3DTrial, plate: ForcePlate, min_contact: float) -> list[tuple[int, int]]:
    """Loaded runs of a plate, runs shorter than ``min_contact`` s dropped when the
    plate has longer ones (they are then given to the nearest contact in time)."""
    runs = _runs(plate.loaded)
    if not runs:
        return []
    n_min = int(np.ceil(min_contact * (trial.analog_rate or 1.0)))
    long = [r for r in runs if r[1] - r[0] >= n_min]
    return long or runs


def _foot_distance(trial: C3DTrial, plate: ForcePlate, start: int, stop: int,
                   marker_idx: list[int]) -> float:
    """Median over a contact of the horizontal distance (m) from the centre of pressure to
    the nearest of the given markers; inf when those markers are missing throughout."""
    t = trial.analog_time[start:stop]
    f = np.clip(np.rint((t - trial.time[0]) * trial.marker_rate).astype(int), 0,
                trial.n_frames - 1)
    pos = trial.markers[f][:, marker_idx, :]  # (k, n_foot, 3)
    d = pos - plate.point[start:stop, None, :]
    n = plate.normal
    d = d - (d @ n)[..., None] * n
    dist = np.linalg.norm(d, axis=2)  # NaN where the marker is missing
    nearest = np.full(dist.shape[0], np.inf)
    seen = ~np.isnan(dist).all(axis=1)
    nearest[seen] = np.nanmin(dist[seen], axis=1)
    if not seen.any():
        return float("inf")
    return float(np.median(nearest[seen]))


def _normalise_mapping(mapping: dict | None, trial: C3DTrial) -> dict[int, str | None]:
    if not mapping:
        return {}
    out: dict[int, str | None] = {}
    numbers = {p.number for p in trial.plates} | set(trial.skipped_plates)
    for key, body in mapping.items():
        try:
            k = int(key)
        except (TypeError, ValueError):
            raise DataError(f"{trial.path}: mapping key {key!r} is not a plate number "
                            f"(plates: {', '.join(map(str, sorted(numbers)))})") from None
        if k not in numbers:
            raise DataError(f"{trial.path}: mapping names plate {k}, but the file has plates "
                            f"{', '.join(map(str, sorted(numbers))) or 'none'}")
        out[k] = None if body in (None, "", "none", "None") else str(body)
    return out


def assign_contacts(trial: C3DTrial, foot_markers: dict[str, list[str]] | None = None,
                    mapping: dict[int, str | None] | None = None, *,
                    max_distance: float = 0.2, margin: float = 0.05,
                    min_contact: float = 0.02) -> list[PlateContact]:
    """Decide which body each plate contact is applied to (see the module docstring).

    Args:
        trial: a trial read by :func:`~biomech.io.c3d.read_c3d`.
        foot_markers: body -> marker names of that foot; by default
            :func:`default_foot_markers` (calcn_r / calcn_l).
        mapping: plate number -> body for plates assigned by hand (None: leave the
            plate out on purpose). Plates it names are not matched to markers.
        max_distance: farthest the centre of pressure may be from the chosen foot's
            nearest marker (median over the contact, horizontal), m.
        margin: how much nearer the chosen foot must be than any other, m.
        min_contact: runs of loaded samples shorter than this (s) are not assigned on
            their own when the plate has longer contacts.

    Returns:
        The contacts of every plate that carries load, in plate then time order.

    Raises:
        DataError: foot markers not in the trial, no foot markers for a loaded plate
            outside the mapping, or a contact whose nearest foot is too far or not
            clearly nearer than the other; the message names the plate, the times and
            the distances, and says to pass ``mapping=``.
    """
    fixed = _normalise_mapping(mapping, trial)
    if foot_markers is None:
        feet = default_foot_markers(trial.marker_names)
        source = "recognised by name (RHEE, LTOE, RMT5...)"
    else:
        feet = {str(b): list(m) for b, m in foot_markers.items()}
        source = "given in foot_markers"
        for body, names in feet.items():
            absent = [n for n in names if n not in trial.marker_names]
            if absent or not names:
                what = "no markers given" if not names else "no marker " + ", ".join(absent)
                raise DataError(f"{trial.path}: foot_markers for '{body}': {what} "
                                f"(has: {', '.join(trial.marker_names)})")
    foot_idx = {b: [trial.marker_names.index(n) for n in names] for b, names in feet.items()}

    contacts: list[PlateContact] = []
    for plate in trial.plates:
        runs = _contacts(trial, plate, min_contact)
        if plate.number in fixed:
            body = fixed[plate.number]
            if body is not None:
                for start, stop in runs:
                    contacts.append(_contact(trial, plate, start, stop, body, "mapping", {}))
            continue
        if not runs:
            continue
        if len(foot_idx) == 0:
            start, stop = runs[0]
            raise DataError(
                f"{trial.path}: force plate {plate.number} carries load "
                f"({_when(trial, plate, runs)}) but no foot markers were {source}; pass "
                f"foot_markers={{'calcn_r': [...], 'calcn_l': [...]}} or "
                f"mapping={{{plate.number}: 'calcn_r'}}")
        for start, stop in runs:
            dist = {b: _foot_distance(trial, plate, start, stop, idx)
                    for b, idx in foot_idx.items()}
            ranked = sorted(dist, key=dist.get)
            best = ranked[0]
            second = dist[ranked[1]] if len(ranked) > 1 else np.inf
            where = (f"{trial.path}: force plate {plate.number}, contact "
                     f"{trial.analog_time[start]:.4f}-{trial.analog_time[stop - 1]:.4f} s")
            listed = ", ".join(f"{b} {dist[b]:.3f} m" for b in ranked)
            if not np.isfinite(dist[best]) or dist[best] > max_distance:
                raise DataError(f"{where}: no foot is within {max_distance} m of the centre "
                                f"of pressure (median distance to the nearest foot marker: "
                                f"{listed}); pass mapping={{{plate.number}: '<body>'}} "
                                f"(or None to leave the plate out)")
            if second - dist[best] < margin:
                raise DataError(f"{where}: ambiguous: the feet are about equally near the "
                                f"centre of pressure ({listed}; need {margin} m between "
                                f"them); both feet may be on the plate. Pass "
                                f"mapping={{{plate.number}: '<body>'}}")
            contacts.append(_contact(trial, plate, start, stop, best, "markers", dist))
    return contacts


def _when(trial: C3DTrial, plate: ForcePlate, runs: list[tuple[int, int]]) -> str:
    start, stop = runs[0][0], runs[-1][1]
    return (f"{trial.analog_time[start]:.4f}-{trial.analog_time[stop - 1]:.4f} s, up to "
            f"{np.nanmax(plate.normal_force):.0f} N")


def _contact(trial, plate, start, stop, body, method, dist) -> PlateContact:
    return PlateContact(plate=plate.number, start=start, stop=stop,
                        t_start=float(trial.analog_time[start]),
                        t_stop=float(trial.analog_time[stop - 1]), body=body, method=method,
                        distances=dist, peak_force=float(np.nanmax(
                            plate.normal_force[start:stop])))


def _check_frame(trial: C3DTrial) -> None:
    """Warn when, after the rotation, the plates are not facing +Y or the subject does
    not progress along +X (OpenSim's conventions), naming the presets that would fit."""
    name = trial.rotation_name
    R_lab = trial.rotation.T  # back to lab axes
    for plate in trial.plates:
        n = plate.normal
        if n[1] < np.cos(np.radians(10)):
            n_lab = R_lab @ n
            fits = [k for k, R in ROTATIONS.items() if (R @ n_lab)[1] > np.cos(np.radians(10))]
            warnings.warn(f"{trial.path}: after rotation '{name}' force plate {plate.number}'s "
                          f"normal is {np.round(n, 3).tolist()}, not +Y (OpenSim's up); "
                          f"rotations that make it +Y: {', '.join(sorted(fits)) or 'none'}",
                          UserWarning, stacklevel=3)
            return
    centroid = np.nanmean(trial.markers, axis=1)  # (n, 3)
    ok = ~np.isnan(centroid).any(axis=1)
    if ok.sum() < 2:
        return
    travel = centroid[ok][-1] - centroid[ok][0]
    travel[1] = 0.0
    dist = float(np.linalg.norm(travel))
    if dist > 0.5 and travel[0] / dist < np.cos(np.radians(45)):
        t_lab = R_lab @ travel
        fits = [k for k, R in ROTATIONS.items()
                if (R @ t_lab)[0] / dist > np.cos(np.radians(45)) and abs(R[1] @ t_lab) < 0.5 * dist
                and np.allclose(R[1], trial.rotation[1])]
        warnings.warn(f"{trial.path}: after rotation '{name}' the markers travel "
                      f"{np.round(travel, 2).tolist()} m, not along +X (OpenSim's forward); "
                      f"rotations with +X forward and the same up axis: "
                      f"{', '.join(sorted(fits)) or 'none'}", UserWarning, stacklevel=3)


# Over 100 lines: the C3D -> .trc / .mot / ExternalLoads steps in order, each written atomically.
def convert_c3d(c3d_path: PathLike, out_dir: PathLike, rotation: str | np.ndarray = "z-up-to-y-up",
                foot_markers: dict[str, list[str]] | None = None,
                mapping: dict[int, str | None] | None = None, *, cop_threshold: float = 20.0,
                grf_rate: str = "analog", skip_bad_plates: bool = False,
                max_distance: float = 0.2, margin: float = 0.05) -> dict[str, Path]:
    """Write ``.trc``, GRF ``.mot`` and ExternalLoads ``.xml`` from a C3D file.

    Args:
        c3d_path: the .c3d file.
        out_dir: folder for the outputs (created if missing).
        rotation: lab-to-OpenSim rotation, a :data:`~biomech.io.c3d.ROTATIONS` name or a
            3 x 3 matrix (default: lab Z up, X forward).
        foot_markers: body -> marker names of that foot (default: recognised by name,
            applied to calcn_r / calcn_l).
        mapping: plate number -> body for plates assigned by hand (None leaves a plate out).
        cop_threshold: normal force (N) below which the centre of pressure is undefined.
        grf_rate: "analog" (every analog sample) or "marker" (the analog sample at each
            marker frame's time).
        skip_bad_plates: leave out, with a warning, plates that cannot be processed.
        max_distance, margin: foot assignment criteria, m (see :func:`assign_contacts`).

    Returns:
        {"trc": path, "grf": path, "external_loads": path}; "trc" is absent without
        markers and the other two without force plates (a warning says so).

    Raises:
        DataError: anything :func:`~biomech.io.c3d.read_c3d` or
            :func:`assign_contacts` refuses, a bad ``grf_rate``, or plate values that
            are NaN during a contact.
        BiomechError: ezc3d is not installed.

    Warns:
        UserWarning: markers with gaps (listed), plates not facing +Y or a subject not
            walking along +X after the rotation, no force plates or no markers.
    """
    if grf_rate not in ("analog", "marker"):
        raise DataError(f"grf_rate = {grf_rate!r}, expected 'analog' or 'marker'")
    trial = read_c3d(c3d_path, rotation=rotation, cop_threshold=cop_threshold,
                     skip_bad_plates=skip_bad_plates)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    stem = Path(c3d_path).stem
    written: dict[str, Path] = {}
    _check_frame(trial)

    if trial.marker_names and trial.n_frames:
        gaps = trial.gaps()
        if gaps:
            listed = "; ".join(f"{m}: {len(g)} gap(s), {g[0][0]:.3f}-{g[0][1]:.3f} s"
                               + ("..." if len(g) > 1 else "") for m, g in gaps.items())
            warnings.warn(f"{trial.path}: {len(gaps)} markers have gaps, written as empty "
                          f"cells in the .trc: {listed}", UserWarning, stacklevel=2)
        written["trc"] = write_trc(out / f"{stem}.trc", trial.time, trial.marker_names,
                                   trial.markers, units="mm", rate=trial.marker_rate)
    else:
        warnings.warn(f"{trial.path}: no markers; no .trc written", UserWarning, stacklevel=2)

    if not trial.plates:
        warnings.warn(f"{trial.path}: no force plates processed; no GRF .mot or ExternalLoads "
                      f".xml written", UserWarning, stacklevel=2)
        return written

    contacts = assign_contacts(trial, foot_markers, mapping, max_distance=max_distance,
                               margin=margin)
    fixed = _normalise_mapping(mapping, trial)
    for c in contacts:
        plate = trial.plate(c.plate)
        sl = slice(c.start, c.stop)
        if np.isnan(plate.force[sl]).any() or np.isnan(plate.torque[sl]).any():
            raise DataError(f"{trial.path}: force plate {c.plate}: NaN analog samples during "
                            f"the contact {c.t_start:.4f}-{c.t_stop:.4f} s; the GRF cannot "
                            f"be written")

    if grf_rate == "analog":
        rows = np.arange(trial.analog_time.shape[0])
        time = trial.analog_time
    else:
        rows = np.clip(np.rint((trial.time - trial.time[0]) * trial.analog_rate).astype(int),
                       0, trial.analog_time.shape[0] - 1)
        time = trial.time

    labels: list[str] = []
    columns: list[np.ndarray] = []
    forces: list[dict] = []
    for plate in trial.plates:
        k = plate.number
        prefix = f"ground_force_{k}_"
        _add_columns(labels, columns, prefix, plate.force[rows], plate.point[rows],
                     plate.torque[rows])
        mine = [c for c in contacts if c.plate == k]
        bodies = sorted({c.body for c in mine})
        if k in fixed:  # a plate mapped by hand is applied even when it carries no load
            bodies = [] if fixed[k] is None else [fixed[k]]
        if len(bodies) == 1:
            forces.append(_force_spec(f"ForcePlate{k}", bodies[0], prefix))
        elif len(bodies) > 1:
            owner = _owner(mine, plate.force.shape[0])
            for body in bodies:
                on = (owner == body)[rows]
                force = np.where(on[:, None], plate.force[rows], 0.0)
                point = np.where(on[:, None], plate.point[rows], plate.centre)
                torque = np.where(on[:, None], plate.torque[rows], 0.0)
                sub = f"ground_force_{k}_{body}_"
                _add_columns(labels, columns, sub, force, point, torque)
                forces.append(_force_spec(f"ForcePlate{k}_{body}", body, sub))

    data = np.column_stack(columns)
    header = {"source": Path(c3d_path).name, "rotation": trial.rotation_name,
              "cop_threshold_N": repr(float(cop_threshold))}
    grf = write_storage(out / f"{stem}_grf.mot", time, labels, data, name=f"{stem}_grf",
                        header=header)
    written["grf"] = grf
    if not forces:
        warnings.warn(f"{trial.path}: no plate carries load above {cop_threshold} N; the "
                      f"ExternalLoads file has no force", UserWarning, stacklevel=2)
    written["external_loads"] = write_external_loads(
        out / f"{stem}_external_loads.xml", forces, grf.name, name=stem)
    return written


def _owner(contacts: list[PlateContact], n: int) -> np.ndarray:
    """(n,) body of every analog sample of a plate: that of the contact nearest in time
    (samples between two contacts go to the nearer one)."""
    j = np.arange(n)[:, None]
    starts = np.array([c.start for c in contacts])[None, :]
    lasts = np.array([c.stop - 1 for c in contacts])[None, :]
    gap = np.maximum(starts - j, 0) + np.maximum(j - lasts, 0)  # (n, n_contacts) samples
    return np.array([c.body for c in contacts], dtype=object)[np.argmin(gap, axis=1)]


def _add_columns(labels, columns, prefix, force, point, torque) -> None:
    for kind, values in (("v", force), ("p", point), ("m", torque)):
        for axis in range(3):
            labels.append(f"{prefix}{kind}{'xyz'[axis]}")
            columns.append(values[:, axis])


def _force_spec(name: str, body: str, prefix: str) -> dict:
    return {"name": name, "applied_to_body": body, "force_expressed_in_body": "ground",
            "point_expressed_in_body": "ground", "force_identifier": f"{prefix}v",
            "point_identifier": f"{prefix}p", "torque_identifier": f"{prefix}m"}
