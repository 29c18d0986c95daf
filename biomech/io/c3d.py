# Over 600 lines: one file format (C3D), markers and the four force-plate types sharing the parameter helpers.
"""C3D motion-capture files: markers and force plates, in metres, newtons and seconds.

Reading is done by ``ezc3d`` (the ``c3d`` extra: ``pip install biomech[c3d]``); this
module turns what the file holds into SI quantities in a chosen frame:

* **Markers**: ``POINT:LABELS`` (continued by ``LABELS2``...), positions converted from
  ``POINT:UNITS`` (mm, cm, m) to m. A marker is missing (NaN) in a frame when the file
  marks it invalid (negative residual, which ezc3d reads as NaN) or stores it as exactly
  (0, 0, 0), the other common way of writing a gap. Points that Vicon lists as model
  outputs (``POINT:ANGLES``, ``FORCES``, ``MOMENTS``, ``POWERS``, ``SCALARS``,
  ``REACTIONS``) are not markers and are left out.
* **Force plates** (``FORCE_PLATFORM`` group) of the standard types 1 to 4, from the
  scaled analog channels ezc3d returns::

      type 1: Fx Fy Fz Px Py Tz   force, centre of pressure on the surface, free moment
      type 2: Fx Fy Fz Mx My Mz   force and moment about the sensor origin
      type 3: Fx12 Fx34 Fy14 Fy23 Fz1 Fz2 Fz3 Fz4   Kistler, four 3-component sensors
      type 4: like type 2 after the 6 x 6 FORCE_PLATFORM:CAL_MATRIX

  The plate frame comes from its ``CORNERS`` (C3D convention: corner 1 in the plate's
  +x +y quadrant, 2 in -x +y, 3 in -x -y, 4 in +x -y, so x = c1 - c2, y = c1 - c4 and
  z = x cross y points down into the plate); the surface centre is the mean of the
  corners. ``ORIGIN`` is the offset between the surface centre and the sensor origin in
  plate axes; physically the sensor lies beneath the surface (positive z in plate
  axes), so a file that stores the vector with a negative z (the opposite direction)
  has it negated. For type 3, ``ORIGIN`` holds the Kistler sensor offsets a, b and the
  depth az0: their magnitudes are used (sensor 1 at (+a, +b), 2 at (-a, +b), 3 at
  (-a, -b), 4 at (+a, -b), sensor plane |az0| below the surface). Kistler's
  ``FPCOPPOLY`` centre-of-pressure correction is not applied.

  The moment is moved to the surface centre P: M_P = M_O + (O - P) x F. On the surface
  plane the centre of pressure is (cx, cy) = (-M_P,y / Fz, M_P,x / Fz) and the free
  moment about the plate normal is Tz = M_P,z - cx Fy + cy Fx (plate axes).

  Sign: the channels are taken as the ground reaction on the subject (as Vicon writes
  them; Fz negative when loaded, since plate z points down). A plate whose loaded
  samples push *into* the plate holds the action on the plate instead; it is negated
  with a warning (the ground can only push).

  Centre-of-pressure threshold: where the normal force is below ``cop_threshold`` N the
  centre of pressure is undefined (division by a small Fz). Those samples are not
  ``loaded``: their ``point`` is the surface centre and their ``torque`` the full moment
  about it, so (force, point, torque) is still the plate's exact wrench and no NaN is
  produced. The force itself is never altered.

* **Frames**: everything is expressed in a frame chosen by ``rotation``: a name from
  :data:`ROTATIONS` or a 3 x 3 proper rotation ``R`` with ``v_out = R @ v_lab``.
  OpenSim wants Y up and X forward (the walking direction), Z to the right.

* **Time**: t = (first frame + i) / rate with the C3D's (0-based) first frame, so times
  agree with the file's EVENT times; analog sample j is at t0 + j / analog rate.
"""
from __future__ import annotations

import struct
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biomech.errors import BiomechError, DataError
from biomech.io.storage import PathLike

__all__ = ["ROTATIONS", "ForcePlate", "C3DTrial", "read_c3d", "rotation_matrix",
           "marker_gaps"]

# v_out = R @ v_lab. Each preset names the lab's axes: which lab axis is up and which
# is the walking direction (OpenSim's +X); OpenSim's +Z (right) follows.
ROTATIONS: dict[str, np.ndarray] = {
    # The lab already has OpenSim's axes (Y up).
    "identity": np.eye(3),
    # Lab Z up, X forward: x -> x, z -> y, y -> -z (a -90 degree turn about X).
    "z-up-to-y-up": np.array([[1.0, 0, 0], [0, 0, 1], [0, -1, 0]]),
    # Lab Z up, walking along -X: x -> -x, z -> y, y -> z.
    "-x-forward-z-up": np.array([[-1.0, 0, 0], [0, 0, 1], [0, 1, 0]]),
    # Lab Z up, walking along +Y (Vicon labs such as the JA1 sprinter trial):
    # y -> x, z -> y, x -> z.
    "y-forward-z-up": np.array([[0, 1.0, 0], [0, 0, 1], [1, 0, 0]]),
    # Lab Z up, walking along -Y: y -> -x, z -> y, x -> -z.
    "-y-forward-z-up": np.array([[0, -1.0, 0], [0, 0, 1], [-1, 0, 0]]),
}
ROTATIONS["x-forward-z-up"] = ROTATIONS["z-up-to-y-up"]
ROTATIONS["y-up"] = ROTATIONS["identity"]

_LENGTH_SCALE = {"mm": 1e-3, "millimeter": 1e-3, "millimeters": 1e-3, "millimetre": 1e-3,
                 "millimetres": 1e-3, "cm": 1e-2, "m": 1.0, "meter": 1.0, "meters": 1.0,
                 "metre": 1.0, "metres": 1.0}
# keys: units lower-cased, spaces removed
_MOMENT_SCALE = {"nmm": 1e-3, "n.mm": 1e-3, "n*mm": 1e-3, "n-mm": 1e-3,
                 "nm": 1.0, "n.m": 1.0, "n*m": 1.0, "n-m": 1.0, "ncm": 1e-2, "n.cm": 1e-2}
_FORCE_SCALE = {"n": 1.0, "newton": 1.0, "newtons": 1.0, "kn": 1e3}
# POINT parameters that list model outputs stored as points (not markers).
_NON_MARKER_GROUPS = ("ANGLES", "FORCES", "MOMENTS", "POWERS", "SCALARS", "REACTIONS")
_N_CHANNELS = {1: 6, 2: 6, 3: 8, 4: 6}
_INSTALL_HINT = "install the c3d extra: pip install biomech[c3d]"


def _ezc3d():
    """The ezc3d module, or a BiomechError telling how to install it."""
    try:
        import ezc3d
    except ImportError:
        raise BiomechError(f"reading C3D files needs the ezc3d package; {_INSTALL_HINT}") \
            from None
    return ezc3d


def rotation_matrix(rotation: str | np.ndarray) -> np.ndarray:
    """The 3 x 3 matrix ``R`` (``v_out = R @ v_lab``) of a preset name or a given matrix.

    Args:
        rotation: a key of :data:`ROTATIONS` or a (3, 3) array.

    Raises:
        DataError: unknown name (the message lists the presets), or a matrix that is
            not a proper rotation (orthonormal with determinant +1, to 1e-6).
    """
    if isinstance(rotation, str):
        key = rotation.strip().lower()
        if key not in ROTATIONS:
            raise DataError(f"unknown rotation {rotation!r}; expected one of "
                            f"{', '.join(sorted(ROTATIONS))} or a 3x3 rotation matrix")
        return ROTATIONS[key].copy()
    R = np.asarray(rotation, dtype=float)
    if R.shape != (3, 3) or not np.all(np.isfinite(R)) \
            or not np.allclose(R @ R.T, np.eye(3), atol=1e-6) \
            or not np.isclose(np.linalg.det(R), 1.0, atol=1e-6):
        raise DataError(f"rotation must be a preset name or a 3x3 proper rotation matrix "
                        f"(orthonormal, determinant +1); got {np.array2string(R)}")
    return R


def _rotation_name(rotation: str | np.ndarray) -> str:
    return rotation.strip().lower() if isinstance(rotation, str) else "matrix"


@dataclass
class ForcePlate:
    """One force plate's load over time, in the trial's output frame.

    Attributes:
        number: 1-based plate number in FORCE_PLATFORM (the order of the file).
        type: the C3D plate type (1-4).
        corners: (4, 3) corner positions in m, in the C3D's corner order.
        centre: (3,) centre of the working surface in m (mean of the corners).
        axes: (3, 3) plate axes as columns (x, y, z; z points down into the plate).
        sensor_origin: (3,) position of the sensor origin in m.
        force: (n_analog, 3) ground reaction force on the subject, N.
        point: (n_analog, 3) point of application in m: the centre of pressure on the
            surface where ``loaded``, the surface centre elsewhere.
        torque: (n_analog, 3) N m: where ``loaded`` the free moment about the plate
            normal at the centre of pressure (parallel to the normal); elsewhere the
            full moment about the surface centre. (force, point, torque) is always the
            plate's exact wrench.
        loaded: (n_analog,) True where the normal force exceeds the threshold.
        cop_threshold: the normal force threshold in N.
        sign_flipped: True when the channels held the action on the plate and were
            negated.
    """

    number: int
    type: int
    corners: np.ndarray
    centre: np.ndarray
    axes: np.ndarray
    sensor_origin: np.ndarray
    force: np.ndarray
    point: np.ndarray
    torque: np.ndarray
    loaded: np.ndarray
    cop_threshold: float
    sign_flipped: bool = False

    @property
    def normal(self) -> np.ndarray:
        """(3,) unit normal of the surface, pointing up out of the plate."""
        return -self.axes[:, 2]

    @property
    def normal_force(self) -> np.ndarray:
        """(n_analog,) force component along :attr:`normal`, N (positive = pushing up)."""
        return self.force @ self.normal

    @property
    def cop(self) -> np.ndarray:
        """(n_analog, 3) centre of pressure in m, NaN where not ``loaded``."""
        return np.where(self.loaded[:, None], self.point, np.nan)

    @property
    def free_moment(self) -> np.ndarray:
        """(n_analog, 3) free moment (along the normal) in N m, NaN where not ``loaded``."""
        return np.where(self.loaded[:, None], self.torque, np.nan)


@dataclass
class C3DTrial:
    """Markers and force plates of a C3D file, in SI units and the output frame.

    Attributes:
        path: the file read.
        marker_names: the n_markers labels, in file order (model-output points left out).
        markers: (n, n_markers, 3) positions in m; NaN where a marker is missing.
        marker_rate: POINT rate in Hz.
        time: (n,) marker frame times in s.
        first_frame: the C3D's 0-based number of the first frame.
        units_in_file: POINT:UNITS as written in the file.
        analog_rate: analog rate in Hz (None without analog data).
        analog_time: (n_analog,) analog sample times in s.
        plates: the force plates that could be processed.
        skipped_plates: plate number -> reason, for plates left out (only with
            ``skip_bad_plates=True``).
        rotation: (3, 3) matrix applied, v_out = R @ v_lab.
        rotation_name: the preset name, or "matrix".
    """

    path: str
    marker_names: list[str]
    markers: np.ndarray
    marker_rate: float
    time: np.ndarray
    first_frame: int
    units_in_file: str
    analog_rate: float | None
    analog_time: np.ndarray
    plates: list[ForcePlate]
    skipped_plates: dict[int, str] = field(default_factory=dict)
    rotation: np.ndarray = field(default_factory=lambda: np.eye(3))
    rotation_name: str = "identity"

    @property
    def n_frames(self) -> int:
        """Number of marker frames."""
        return int(self.time.shape[0])

    def marker(self, name: str) -> np.ndarray:
        """Copy of one marker's trajectory, (n, 3) in m; DataError listing markers if absent."""
        try:
            k = self.marker_names.index(name)
        except ValueError:
            raise DataError(f"{self.path}: no marker '{name}' "
                            f"(has: {', '.join(self.marker_names)})") from None
        return self.markers[:, k, :].copy()

    def plate(self, number: int) -> ForcePlate:
        """The plate with 1-based ``number``; DataError if absent or skipped."""
        for p in self.plates:
            if p.number == number:
                return p
        why = f" (skipped: {self.skipped_plates[number]})" if number in self.skipped_plates \
            else ""
        raise DataError(f"{self.path}: no force plate {number}{why} "
                        f"(has: {', '.join(str(p.number) for p in self.plates) or 'none'})")

    def gaps(self) -> dict[str, list[tuple[float, float]]]:
        """Markers with missing stretches: name -> [(first missing time, last missing
        time), ...] in s. Markers without gaps are not listed."""
        return marker_gaps(self.time, self.marker_names, self.markers)


def marker_gaps(time: np.ndarray, names: list[str],
                xyz: np.ndarray) -> dict[str, list[tuple[float, float]]]:
    """Stretches where markers are missing.

    Args:
        time: (n,) s.
        names: n_markers names.
        xyz: (n, n_markers, 3), NaN where missing.

    Returns:
        name -> list of (first missing time, last missing time) in s, for markers with
        at least one missing frame.
    """
    missing = np.isnan(xyz).any(axis=2)
    out: dict[str, list[tuple[float, float]]] = {}
    for k in np.flatnonzero(missing.any(axis=0)):
        m = np.concatenate([[False], missing[:, k], [False]]).astype(np.int8)
        starts = np.flatnonzero(np.diff(m) == 1)
        ends = np.flatnonzero(np.diff(m) == -1) - 1
        out[names[k]] = [(float(time[s]), float(time[e])) for s, e in zip(starts, ends)]
    return out


# --------------------------------------------------------------------------- parameters


def _param(params: dict, group: str, name: str, default=None):
    """Value of GROUP:NAME, or ``default`` when the group or parameter is absent/empty."""
    g = params.get(group)
    if not isinstance(g, dict) or name not in g:
        return default
    value = g[name]["value"] if isinstance(g[name], dict) else g[name]
    if value is None or (hasattr(value, "__len__") and len(value) == 0):
        return default
    return value


def _labels(params: dict, group: str) -> list[str]:
    """LABELS of a group continued by LABELS2, LABELS3, ... (files with > 255 entries)."""
    out = [str(s).strip() for s in _param(params, group, "LABELS", [])]
    k = 2
    while (more := _param(params, group, f"LABELS{k}")) is not None:
        out += [str(s).strip() for s in more]
        k += 1
    return out


def _length_scale(path: str, units: str, what: str) -> float:
    u = units.strip().lower()
    if u not in _LENGTH_SCALE:
        raise DataError(f"{path}: {what} = {units!r}, expected a length unit (mm, cm, m)")
    return _LENGTH_SCALE[u]


# --------------------------------------------------------------------------- markers


def _read_markers(path: str, params: dict, points: np.ndarray):
    """(names, xyz (n, m, 3) in m, units) of the marker points."""
    n_points = points.shape[1]
    names = _labels(params, "POINT")
    if len(names) < n_points:
        warnings.warn(f"{path}: POINT:LABELS names {len(names)} of {n_points} points; the "
                      f"others are called P<number>", UserWarning, stacklevel=3)
        names += [f"P{i + 1}" for i in range(len(names), n_points)]
    names = names[:n_points]
    units = str((_param(params, "POINT", "UNITS") or ["mm"])[0]).strip() or "mm"
    scale = _length_scale(path, units, "POINT:UNITS") if n_points else 1.0

    non_markers: set[str] = set()
    for group in _NON_MARKER_GROUPS:
        non_markers.update(str(s).strip() for s in (_param(params, "POINT", group) or []))
    keep = [i for i, n in enumerate(names) if n not in non_markers]
    xyz = points[:3, keep, :].transpose(2, 1, 0).astype(float) * scale  # (n, m, 3)
    zero = np.all(xyz == 0.0, axis=2)
    xyz[zero] = np.nan
    kept = [names[i] for i in keep]
    dups = sorted({n for n in kept if kept.count(n) > 1})
    if dups:
        raise DataError(f"{path}: duplicate marker labels {dups} in POINT:LABELS")
    return kept, xyz, units


# --------------------------------------------------------------------------- force plates


def _plate_frame(corners: np.ndarray) -> np.ndarray:
    """(3, 3) plate axes as columns from its corners (4, 3), C3D corner convention."""
    x = corners[0] - corners[1]
    y = corners[0] - corners[3]
    z = np.cross(x, y)
    y = np.cross(z, x)
    return np.column_stack([x / np.linalg.norm(x), y / np.linalg.norm(y),
                            z / np.linalg.norm(z)])


def _channel_scale(path: str, params: dict, channel: int, kind: str, default: float,
                   number: int) -> float:
    """SI factor of one analog channel (0-based) from ANALOG:UNITS; ``default`` when the
    unit is blank or volts (type 4: calibrated by CAL_MATRIX)."""
    units = list(_param(params, "ANALOG", "UNITS") or [])
    unit = str(units[channel]).strip() if channel < len(units) else ""
    key = unit.lower().replace(" ", "")
    if key in ("", "v", "volt", "volts", "mv"):
        return default
    table = {"force": _FORCE_SCALE, "moment": _MOMENT_SCALE, "length": _LENGTH_SCALE}[kind]
    if key in table:
        return table[key]
    raise DataError(f"{path}: force plate {number}: analog channel {channel + 1} has units "
                    f"{unit!r}; expected a {kind} unit ({', '.join(sorted(table))})")


def _plate_wrench(path: str, params: dict, number: int, ptype: int, channels: np.ndarray,
                  analogs: np.ndarray, origin: np.ndarray, cal: np.ndarray | None,
                  length: float):
    """Force (n, 3) N and moment about the surface centre (n, 3) N m, in plate axes."""
    ch = analogs[channels - 1, :]  # (n_channels, n)
    if ptype == 3:
        s_f = [_channel_scale(path, params, c - 1, "force", 1.0, number) for c in channels]
        fx12, fx34, fy14, fy23, fz1, fz2, fz3, fz4 = (ch[i] * s_f[i] for i in range(8))
        a, b, h = np.abs(origin) * length
        force = np.stack([fx12 + fx34, fy14 + fy23, fz1 + fz2 + fz3 + fz4], axis=1)
        m_sensor = np.stack([b * (fz1 + fz2 - fz3 - fz4),
                             a * (-fz1 + fz2 + fz3 - fz4),
                             b * (fx34 - fx12) + a * (fy14 - fy23)], axis=1)
        # sensor plane h below the surface: M_P = M_S + (0, 0, h) x F
        moment = m_sensor + np.cross(np.array([0.0, 0.0, h]), force)
        return force, moment
    if ptype == 1:
        s_f = [_channel_scale(path, params, c - 1, "force", 1.0, number) for c in channels[:3]]
        s_p = [_channel_scale(path, params, c - 1, "length", length, number)
               for c in channels[3:5]]
        s_t = _channel_scale(path, params, channels[5] - 1, "moment", length, number)
        force = ch[:3].T * np.array(s_f)
        cop = np.zeros_like(force)
        cop[:, :2] = ch[3:5].T * np.array(s_p)
        tz = np.zeros_like(force)
        tz[:, 2] = ch[5] * s_t
        return force, np.cross(cop, force) + tz
    if ptype == 4:
        wrench = (cal @ ch).T  # (n, 6): N and N x (POINT units)
        force, moment_o = wrench[:, :3], wrench[:, 3:] * length
    else:  # type 2
        s_f = [_channel_scale(path, params, c - 1, "force", 1.0, number) for c in channels[:3]]
        s_m = [_channel_scale(path, params, c - 1, "moment", length, number)
               for c in channels[3:6]]
        force = ch[:3].T * np.array(s_f)
        moment_o = ch[3:6].T * np.array(s_m)
    o = origin * length
    if o[2] < 0:  # the sensor lies beneath the surface: +z in plate axes
        o = -o
    # M_P = M_O + (O - P) x F, with O - P = o
    return force, moment_o + np.cross(o, force)


# Over 100 lines: one pass over FORCE_PLATFORM, each plate type's channels and corners checked with a precise error.
def _read_plates(path: str, params: dict, analogs: np.ndarray, point_units: str,
                 cop_threshold: float, skip_bad_plates: bool):
    n_used = int(np.asarray(_param(params, "FORCE_PLATFORM", "USED", [0])).ravel()[0])
    if n_used <= 0:
        return [], {}
    length = _length_scale(path, point_units, "POINT:UNITS (used for the force plates)")
    types = np.asarray(_param(params, "FORCE_PLATFORM", "TYPE", []), dtype=int).ravel()
    corners_all = np.asarray(_param(params, "FORCE_PLATFORM", "CORNERS", np.zeros((3, 4, 0))),
                             dtype=float)
    origins = np.asarray(_param(params, "FORCE_PLATFORM", "ORIGIN", np.zeros((3, 0))),
                         dtype=float)
    channels_all = np.asarray(_param(params, "FORCE_PLATFORM", "CHANNEL", np.zeros((0, 0))),
                              dtype=int)
    cal_all = np.asarray(_param(params, "FORCE_PLATFORM", "CAL_MATRIX", np.zeros((6, 6, 0))),
                         dtype=float)
    if corners_all.ndim == 2:
        corners_all = corners_all[:, :, None]
    if origins.ndim == 1:
        origins = origins[:, None]
    if channels_all.ndim == 1:
        channels_all = channels_all[:, None]
    if cal_all.ndim == 2:
        cal_all = cal_all[:, :, None]
    n_analog = analogs.shape[0]

    plates: list[ForcePlate] = []
    skipped: dict[int, str] = {}
    for k in range(n_used):
        number = k + 1
        try:
            if k >= types.size:
                raise DataError(f"FORCE_PLATFORM:TYPE has {types.size} entries for "
                                f"{n_used} plates")
            ptype = int(types[k])
            if ptype not in _N_CHANNELS:
                raise DataError(f"type {ptype} is not supported (supported: 1, 2, 3, 4 "
                                f"(the standard C3D types); types 5-7, 11, 12 and 21 are "
                                f"vendor-specific)")
            need = _N_CHANNELS[ptype]
            if corners_all.ndim != 3 or corners_all.shape[:2] != (3, 4) \
                    or corners_all.shape[2] <= k:
                raise DataError(f"FORCE_PLATFORM:CORNERS has no entry for this plate "
                                f"(shape {corners_all.shape})")
            if origins.shape[0] != 3 or origins.shape[1] <= k:
                raise DataError(f"FORCE_PLATFORM:ORIGIN has no entry for this plate "
                                f"(shape {origins.shape})")
            if channels_all.shape[0] < need or channels_all.shape[1] <= k:
                raise DataError(f"FORCE_PLATFORM:CHANNEL lists {channels_all.shape[0]} "
                                f"channels per plate for {channels_all.shape[1]} plates; "
                                f"a type-{ptype} plate needs {need}")
            channels = channels_all[:need, k]
            bad = channels[(channels < 1) | (channels > n_analog)]
            if bad.size:
                raise DataError(f"analog channel(s) {', '.join(map(str, bad))} named in "
                                f"FORCE_PLATFORM:CHANNEL are missing (the file has "
                                f"{n_analog} analog channels)")
            cal = None
            if ptype == 4:
                if cal_all.ndim != 3 or cal_all.shape[:2] != (6, 6) or cal_all.shape[2] <= k:
                    raise DataError(f"a type-4 plate needs a 6x6 FORCE_PLATFORM:CAL_MATRIX "
                                    f"entry (found shape {cal_all.shape})")
                cal = cal_all[:, :, k]
            corners = corners_all[:, :, k].T * length  # (4, 3) lab
            if not np.all(np.isfinite(corners)) \
                    or np.linalg.norm(np.cross(corners[0] - corners[1],
                                               corners[0] - corners[3])) < 1e-9:
                raise DataError(f"FORCE_PLATFORM:CORNERS do not span a plate "
                                f"({corners.tolist()} m)")
            force_p, moment_p = _plate_wrench(path, params, number, ptype, channels, analogs,
                                              origins[:, k], cal, length)
        except DataError as exc:
            msg = f"{path}: force plate {number}: {exc}"
            if not skip_bad_plates:
                raise DataError(msg + "; pass skip_bad_plates=True to read the markers "
                                      "and the other plates") from None
            warnings.warn(msg + "; plate skipped", UserWarning, stacklevel=3)
            skipped[number] = str(exc)
            continue

        # Reaction convention: loaded samples push up, i.e. Fz < 0 in plate axes.
        fz = force_p[:, 2]
        big = np.abs(fz) > cop_threshold
        flipped = False
        if big.any() and np.nanmedian(fz[big]) > 0:
            force_p, moment_p = -force_p, -moment_p
            fz = -fz
            flipped = True
            warnings.warn(f"{path}: force plate {number}: the loaded samples push into the "
                          f"plate, so the channels hold the action on the plate; negated "
                          f"to the ground reaction on the subject", UserWarning, stacklevel=3)
        if np.isnan(force_p).any() or np.isnan(moment_p).any():
            n_bad = int(np.isnan(force_p).any(axis=1).sum())
            warnings.warn(f"{path}: force plate {number}: {n_bad} analog samples are NaN "
                          f"(gaps in the analog data); left as NaN", UserWarning, stacklevel=3)

        loaded = -fz > cop_threshold
        safe_fz = np.where(loaded, fz, 1.0)
        cx = np.where(loaded, -moment_p[:, 1] / safe_fz, 0.0)
        cy = np.where(loaded, moment_p[:, 0] / safe_fz, 0.0)
        tz = moment_p[:, 2] - cx * force_p[:, 1] + cy * force_p[:, 0]
        cop_p = np.stack([cx, cy, np.zeros_like(cx)], axis=1)
        torque_p = np.where(loaded[:, None], np.stack([np.zeros_like(tz), np.zeros_like(tz), tz],
                                                      axis=1), moment_p)
        axes = _plate_frame(corners)
        centre = corners.mean(axis=0)
        o = origins[:, k] * length
        if ptype == 3:
            o = np.array([0.0, 0.0, abs(o[2])])
        elif o[2] < 0:
            o = -o
        plates.append(ForcePlate(
            number=number, type=ptype, corners=corners, centre=centre, axes=axes,
            sensor_origin=centre + axes @ o, force=force_p @ axes.T,
            point=centre + cop_p @ axes.T, torque=torque_p @ axes.T, loaded=loaded,
            cop_threshold=float(cop_threshold), sign_flipped=flipped))
    return plates, skipped


def _rotate_plate(p: ForcePlate, R: np.ndarray) -> ForcePlate:
    return ForcePlate(number=p.number, type=p.type, corners=p.corners @ R.T,
                      centre=R @ p.centre, axes=R @ p.axes, sensor_origin=R @ p.sensor_origin,
                      force=p.force @ R.T, point=p.point @ R.T, torque=p.torque @ R.T,
                      loaded=p.loaded, cop_threshold=p.cop_threshold,
                      sign_flipped=p.sign_flipped)


# --------------------------------------------------------------------------- reading


def _declared_frames(path: str, params: dict) -> int | None:
    """The number of frames a C3D declares, from the raw file header (ezc3d reports the frames
    it could read), or TRIAL:ACTUAL_START/END_FIELD for long files; None when unknown."""
    trial = params.get("TRIAL", {})
    try:
        s = [int(x) for x in trial["ACTUAL_START_FIELD"]["value"]]
        e = [int(x) for x in trial["ACTUAL_END_FIELD"]["value"]]
        start = s[0] + 65536 * (s[1] if len(s) > 1 else 0)
        end = e[0] + 65536 * (e[1] if len(e) > 1 else 0)
        if end >= start > 0:
            return end - start + 1
    except (KeyError, IndexError, TypeError, ValueError):
        pass
    try:
        with open(path, "rb") as fh:
            head = fh.read(512)
            fh.seek(512 * (head[0] - 1))
            processor = fh.read(4)[3] - 83  # 1 Intel, 2 DEC (little endian), 3 MIPS (big endian)
    except (OSError, IndexError):
        return None
    order = ">" if processor == 3 else "<"
    first, last = struct.unpack(order + "HH", head[6:10])
    return last - first + 1 if last >= first > 0 else None


def read_c3d(path: PathLike, *, rotation: str | np.ndarray = "identity",
             cop_threshold: float = 20.0, skip_bad_plates: bool = False) -> C3DTrial:
    """Read a C3D file's markers and force plates (see the module docstring).

    Args:
        path: the .c3d file.
        rotation: preset name from :data:`ROTATIONS` or a (3, 3) rotation, v_out = R @ v_lab.
        cop_threshold: normal force in N below which the centre of pressure is undefined.
        skip_bad_plates: leave out (with a warning) plates that cannot be processed
            (unknown type, missing analog channels or parameters) instead of raising.

    Returns:
        A :class:`C3DTrial`: markers (n, n_markers, 3) in m with NaN gaps, plates with
        force, point and torque (n_analog, 3) in N, m, N m.

    Raises:
        BiomechError: ezc3d is not installed (the message gives the pip command).
        DataError: file missing or not a C3D, unknown point units, duplicate labels, a
            rotation that is not a rotation, and (unless ``skip_bad_plates``) a plate
            of unsupported type or with missing channels/parameters. The message names
            the file and the plate.

    Warns:
        UserWarning: plates skipped, plates whose sign was flipped, NaN analog samples.
    """
    path_str = str(path)
    R = rotation_matrix(rotation)
    if not np.isfinite(cop_threshold) or cop_threshold < 0:
        raise DataError(f"cop_threshold = {cop_threshold!r}, expected a force >= 0 in N")
    p = Path(path)
    if not p.exists():
        raise DataError(f"{path_str}: file not found")
    if p.is_dir():
        raise DataError(f"{path_str}: is a directory, expected a .c3d file")
    ezc3d = _ezc3d()
    try:
        c3d = ezc3d.c3d(path_str, extract_forceplat_data=False)
    except Exception as exc:  # ezc3d raises RuntimeError/IOError with C++ messages
        raise DataError(f"{path_str}: cannot be read as a C3D file ({exc})") from None
    params = c3d["parameters"]
    header = c3d["header"]
    points = np.asarray(c3d["data"]["points"], dtype=float)
    analogs = np.asarray(c3d["data"]["analogs"], dtype=float)
    analogs = analogs[0] if analogs.ndim == 3 else analogs.reshape(0, 0)

    rate = float(header["points"]["frame_rate"])
    if not np.isfinite(rate) or rate <= 0:
        raise DataError(f"{path_str}: point rate {rate!r} Hz, expected a positive rate")
    first = int(header["points"]["first_frame"])
    n = points.shape[2]
    declared = _declared_frames(path_str, params)
    if declared is not None and n < declared:
        raise DataError(f"{path_str}: truncated: the header declares {declared} frames but the file holds only "
                        f"{n} ({100 * n / declared:.0f} %); the file was cut short (copy or export it again)")
    t0 = first / rate
    time = t0 + np.arange(n) / rate

    names, xyz, units = _read_markers(path_str, params, points)
    analog_rate = float(header["analogs"]["frame_rate"]) if analogs.size else None
    n_a = analogs.shape[1] if analogs.size else 0
    analog_time = t0 + np.arange(n_a) / analog_rate if analog_rate else np.zeros(0)

    plates, skipped = _read_plates(path_str, params, analogs, units, cop_threshold,
                                   skip_bad_plates)
    return C3DTrial(path=path_str, marker_names=names, markers=xyz @ R.T, marker_rate=rate,
                    time=time, first_frame=first, units_in_file=units,
                    analog_rate=analog_rate, analog_time=analog_time,
                    plates=[_rotate_plate(pl, R) for pl in plates], skipped_plates=skipped,
                    rotation=R, rotation_name=_rotation_name(rotation))
