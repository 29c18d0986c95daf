"""Marker trajectories from .trc files (Motion Analysis track-row-column format).

The layout OpenSim reads and writes::

    PathFileType  4  (X/Y/Z)  walk.trc
    DataRate  CameraRate  NumFrames  NumMarkers  Units  OrigDataRate  ...
    60.00     60.00       151        41          mm     60.00         ...
    Frame#  Time  R.ASIS        L.ASIS        ...
                  X1  Y1  Z1    X2  Y2  Z2    ...
    <blank line>
    1       0.000 617.2 1055.3 170.8 ...

Cells are tab separated (white space is accepted when a line has no tab). A marker
missing in a frame is written as empty cells; it becomes NaN. Positions are converted
from the file's ``Units`` (mm, cm, m) to metres: inside the engine everything is SI.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biomech.dataframe import to_dataframe
from biomech.errors import DataError
from biomech.io.storage import PathLike, _read_lines
from biomech.io.storage import _format_number

__all__ = ["MarkerTable", "read_trc", "write_trc"]

# metres per file unit
_UNIT_SCALE = {
    "mm": 1e-3, "millimeter": 1e-3, "millimeters": 1e-3, "millimetre": 1e-3, "millimetres": 1e-3,
    "cm": 1e-2, "centimeter": 1e-2, "centimeters": 1e-2, "centimetre": 1e-2, "centimetres": 1e-2,
    "m": 1.0, "meter": 1.0, "meters": 1.0, "metre": 1.0, "metres": 1.0,
}


@dataclass
class MarkerTable:
    """Marker positions over time, in metres.

    Attributes:
        path: the .trc file read.
        time: (n,) time stamps in s (the file's Time column).
        frame: (n,) integer frame numbers (the file's Frame# column).
        marker_names: the n_markers marker names, in file order.
        xyz: (n, n_markers, 3) positions in m, in the lab frame of the file; NaN where
            a marker is missing in a frame.
        rate: DataRate from the header, in Hz.
        units_in_file: the Units value as written in the file (e.g. "mm").
        header: every key of the header's key/value lines, as strings.
    """

    path: str | None
    time: np.ndarray
    frame: np.ndarray
    marker_names: list[str]
    xyz: np.ndarray
    rate: float
    units_in_file: str
    header: dict[str, str] = field(default_factory=dict)

    @property
    def n_frames(self) -> int:
        """Number of frames (rows)."""
        return int(self.time.shape[0])

    @property
    def missing(self) -> np.ndarray:
        """(n, n_markers) bool: True where a marker has no position in a frame."""
        return np.isnan(self.xyz).any(axis=2)

    def has(self, name: str) -> bool:
        """True when a marker is called ``name``."""
        return name in self.marker_names

    def to_pandas(self):
        """A DataFrame: time index (s), columns ``<marker>_X/_Y/_Z`` in m (NaN where missing),
        ``attrs['units']`` (needs the optional ``pandas`` extra)."""
        cols = [f"{m}_{a}" for m in self.marker_names for a in "XYZ"]
        return to_dataframe(self.time, cols, self.xyz.reshape(self.n_frames, -1), "m", name="markers")

    def __repr__(self) -> str:
        return f"MarkerTable({self.path!r}, {self.n_frames} frames x {len(self.marker_names)} markers, {self.rate:g} Hz)"

    def marker(self, name: str) -> np.ndarray:
        """Copy of one marker's trajectory, shape (n, 3) in m; DataError listing markers
        if absent."""
        try:
            k = self.marker_names.index(name)
        except ValueError:
            raise DataError(f"{self.path or 'marker table'}: no marker '{name}' "
                            f"(has: {', '.join(self.marker_names)})") from None
        return self.xyz[:, k, :].copy()


def _cells(line: str) -> list[str]:
    """Non-empty cells of a header line (tabs, else white space)."""
    parts = line.split("\t") if "\t" in line else line.split()
    return [c.strip() for c in parts if c.strip()]


# Over 100 lines: one pass over the TRC header and rows, with a precise error for each malformed field.
def read_trc(path: PathLike) -> MarkerTable:
    """Read a .trc marker file.

    Args:
        path: the file.

    Returns:
        A :class:`MarkerTable` with ``xyz`` (n, n_markers, 3) in metres (converted from
        the header's Units), NaN for missing markers.

    Raises:
        DataError: the file is missing, its header is truncated or malformed (no
            PathFileType line, key and value lines of different lengths, no DataRate,
            Units or marker names, unknown units), a data row has fewer values than
            ``2 + 3 * n_markers`` (truncated) or extra non-empty values (ragged), a
            non-numeric value, a missing or non-integer frame number, a missing time or
            time that decreases. The message names the file and the line.

    Warns:
        UserWarning: NumMarkers or NumFrames in the header disagree with the marker-name
            line or the number of data rows (the file's content is trusted); a marker
            has only some of X, Y, Z in a frame (the whole position becomes NaN).
    """
    path_str = str(path)
    lines = _read_lines(path)
    if not lines or not lines[0].strip().lower().startswith("pathfiletype"):
        raise DataError(f"{path_str}, line 1: expected a TRC header starting with "
                        f"'PathFileType', got {lines[0][:40]!r}" if lines else
                        f"{path_str}: file is empty, expected a TRC header")
    if len(lines) < 5:
        raise DataError(f"{path_str}: truncated TRC header: {len(lines)} lines, need 5 "
                        f"(PathFileType, header keys, header values, marker names, X1 Y1 Z1)")

    keys, values = _cells(lines[1]), _cells(lines[2])
    if len(keys) != len(values):
        raise DataError(f"{path_str}, lines 2-3: {len(keys)} header keys ({', '.join(keys)}) "
                        f"but {len(values)} values")
    header = dict(zip(keys, values))
    lower = {k.lower(): v for k, v in header.items()}
    for required in ("datarate", "units"):
        if required not in lower:
            raise DataError(f"{path_str}, line 2: header has no {required!r} key "
                            f"(has: {', '.join(keys)})")
    try:
        rate = float(lower["datarate"])
    except ValueError:
        raise DataError(f"{path_str}, line 3: DataRate={lower['datarate']!r}, expected a "
                        f"number in Hz") from None
    if not np.isfinite(rate) or rate <= 0:
        raise DataError(f"{path_str}, line 3: DataRate={lower['datarate']!r}, expected a "
                        f"positive rate in Hz")
    units = lower["units"]
    if units.lower() not in _UNIT_SCALE:
        raise DataError(f"{path_str}, line 3: Units={units!r}, expected one of mm, cm, m")
    scale = _UNIT_SCALE[units.lower()]

    name_cells = _cells(lines[3])
    if len(name_cells) < 2 or not name_cells[0].lower().startswith("frame") \
            or name_cells[1].lower() != "time":
        raise DataError(f"{path_str}, line 4: expected the marker-name line "
                        f"'Frame#  Time  <marker>...', got {lines[3][:60]!r}")
    marker_names = name_cells[2:]
    n_markers = len(marker_names)
    if n_markers == 0:
        raise DataError(f"{path_str}, line 4: no marker names after 'Frame#  Time'")
    if len(set(marker_names)) != n_markers:
        dups = sorted({m for m in marker_names if marker_names.count(m) > 1})
        raise DataError(f"{path_str}, line 4: duplicate marker names {dups}")
    n_xyz = len(_cells(lines[4]))
    if n_xyz != 3 * n_markers:
        raise DataError(f"{path_str}, line 5: {n_xyz} coordinate labels (X1 Y1 Z1 ...) for "
                        f"{n_markers} markers on line 4, expected {3 * n_markers}")
    if "nummarkers" in lower and lower["nummarkers"].strip() != str(n_markers):
        warnings.warn(f"{path_str}: header says NumMarkers={lower['nummarkers']} but line 4 "
                      f"names {n_markers} markers; using the {n_markers} names",
                      UserWarning, stacklevel=2)

    n_cols = 2 + 3 * n_markers
    rows: list[list[str]] = []
    linenos: list[int] = []
    for i in range(5, len(lines)):
        line = lines[i].rstrip("\r\n ")
        if not line.strip():
            continue
        if "\t" in line:
            cells = [c.strip() for c in line.split("\t")]
            if len(cells) > n_cols and not any(cells[n_cols:]):
                cells = cells[:n_cols]  # trailing tabs after the last marker
        else:
            cells = line.split()
        if len(cells) != n_cols:
            kind = "truncated" if len(cells) < n_cols else "ragged"
            raise DataError(f"{path_str}, line {i + 1}: {len(cells)} values, expected "
                            f"{n_cols} (Frame#, Time and X Y Z for {n_markers} markers); "
                            f"{kind} row")
        rows.append(cells)
        linenos.append(i + 1)
    if not rows:
        raise DataError(f"{path_str}: no data rows after the header (truncated file?)")

    flat = [c if c else "nan" for row in rows for c in row]
    try:
        values = np.array(flat, dtype=float).reshape(len(rows), n_cols)
    except ValueError:
        for row, lineno in zip(rows, linenos):
            for j, cell in enumerate(row):
                try:
                    float(cell or "nan")
                except ValueError:
                    column = ("Frame#", "Time")[j] if j < 2 else \
                        f"{'XYZ'[(j - 2) % 3]} of marker '{marker_names[(j - 2) // 3]}'"
                    raise DataError(f"{path_str}, line {lineno}: non-numeric value {cell!r} "
                                    f"in column {j + 1} ({column})") from None
        raise DataError(f"{path_str}: data block could not be read as numbers")  # pragma: no cover

    frame_f, time = values[:, 0], values[:, 1].copy()
    bad = ~np.isfinite(frame_f) | (frame_f != np.round(frame_f))
    if bad.any():
        k = int(np.flatnonzero(bad)[0])
        raise DataError(f"{path_str}, line {linenos[k]}: frame number {rows[k][0]!r}, "
                        f"expected an integer")
    if not np.all(np.isfinite(time)):
        k = int(np.flatnonzero(~np.isfinite(time))[0])
        raise DataError(f"{path_str}, line {linenos[k]}: time {rows[k][1]!r}, expected a "
                        f"finite number")
    back = np.flatnonzero(np.diff(time) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise DataError(f"{path_str}, line {linenos[k]}: time {time[k]:.10g} s comes after "
                        f"{time[k - 1]:.10g} s; time must not decrease")
    if "numframes" in lower and lower["numframes"].strip() != str(len(rows)):
        warnings.warn(f"{path_str}: header says NumFrames={lower['numframes']} but the file "
                      f"has {len(rows)} data rows; using the data ({len(rows)})",
                      UserWarning, stacklevel=2)

    xyz = values[:, 2:].reshape(len(rows), n_markers, 3) * scale
    # A marker is missing as a whole: a frame with only some of X, Y, Z is unusable.
    nan = np.isnan(xyz)
    partial = nan.any(axis=2) & ~nan.all(axis=2)
    if partial.any():
        k, m = (int(v[0]) for v in np.nonzero(partial))
        warnings.warn(f"{path_str}, line {linenos[k]}: marker '{marker_names[m]}' has only "
                      f"some of X, Y, Z ({int(partial.sum())} such marker-frames in the "
                      f"file); treated as missing (NaN)", UserWarning, stacklevel=2)
        xyz[partial] = np.nan
    return MarkerTable(path=path_str, time=time, frame=frame_f.astype(np.int64),
                       marker_names=marker_names, xyz=xyz, rate=rate, units_in_file=units,
                       header=header)


# --------------------------------------------------------------------------- writing

_WRITE_UNITS = {"mm": 1e3, "cm": 1e2, "m": 1.0}


def write_trc(path: PathLike, time: np.ndarray, marker_names: list[str], xyz_m: np.ndarray,
              *, units: str = "mm", rate: float | None = None) -> Path:
    """Write a .trc marker file in the layout OpenSim reads (see the module docstring).

    Args:
        path: destination file (parent folder must exist).
        time: (n,) time stamps in s, increasing.
        marker_names: the n_markers names (unique, non-empty, no tabs or newlines).
        xyz_m: (n, n_markers, 3) positions in m; NaN (any of X, Y, Z) writes the marker
            as missing (empty cells) in that frame.
        units: units of the file, "mm", "cm" or "m"; positions are converted from m.
        rate: DataRate and CameraRate in Hz; by default 1 / the median time step.

    Returns:
        The path written. Frame numbers are 1..n; numbers are written as the shortest
        decimal that reads back as the same float64 (after the unit conversion).

    Raises:
        DataError: shapes that disagree, no frames, bad names, unknown units, time that
            is not finite or not increasing, or no rate for a single frame.
    """
    from pathlib import Path


    p = Path(path)
    time = np.asarray(time, dtype=float)
    xyz = np.asarray(xyz_m, dtype=float)
    names = [str(n) for n in marker_names]
    if units not in _WRITE_UNITS:
        raise DataError(f"{p}: cannot write units {units!r}; expected one of mm, cm, m")
    if time.ndim != 1 or xyz.ndim != 3 or xyz.shape != (time.shape[0], len(names), 3):
        raise DataError(f"{p}: cannot write: time {time.shape}, xyz {xyz.shape} and "
                        f"{len(names)} marker names do not fit (need (n,), (n, n_markers, 3))")
    n = time.shape[0]
    if n == 0 or not names:
        raise DataError(f"{p}: cannot write a TRC without frames or markers "
                        f"({n} frames, {len(names)} markers)")
    for name in names:
        if not name or name != name.strip() or any(ch in name for ch in "\t\n\r"):
            raise DataError(f"{p}: cannot write marker name {name!r}: names must be "
                            f"non-empty, without tabs, newlines or surrounding spaces")
    if len(set(names)) != len(names):
        dups = sorted({m for m in names if names.count(m) > 1})
        raise DataError(f"{p}: cannot write duplicate marker names {dups}")
    if not np.all(np.isfinite(time)):
        raise DataError(f"{p}: cannot write non-finite time values")
    if np.any(np.diff(time) <= 0):
        raise DataError(f"{p}: cannot write time values that do not increase")
    if rate is None:
        if n < 2:
            raise DataError(f"{p}: one frame: pass rate= (Hz), it cannot be inferred")
        rate = 1.0 / float(np.median(np.diff(time)))
    if not np.isfinite(rate) or rate <= 0:
        raise DataError(f"{p}: cannot write DataRate {rate!r}; expected a positive rate in Hz")

    values = xyz * _WRITE_UNITS[units]
    missing = np.isnan(values).any(axis=2)
    m = len(names)
    rate_text = _format_number(float(rate))
    lines = [
        f"PathFileType\t4\t(X/Y/Z)\t{p.name}",
        "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\t"
        "OrigDataStartFrame\tOrigNumFrames",
        f"{rate_text}\t{rate_text}\t{n}\t{m}\t{units}\t{rate_text}\t1\t{n}",
        "Frame#\tTime\t" + "\t".join(f"{name}\t\t" for name in names).rstrip("\t"),
        "\t\t" + "\t".join(f"X{k + 1}\tY{k + 1}\tZ{k + 1}" for k in range(m)),
        "",
    ]
    for i in range(n):
        cells = [str(i + 1), _format_number(float(time[i]))]
        for k in range(m):
            if missing[i, k]:
                cells += ["", "", ""]
            else:
                cells += [_format_number(float(v)) for v in values[i, k]]
        lines.append("\t".join(cells))
    try:
        p.write_text("\n".join(lines) + "\n", encoding="utf-8")
    except OSError as exc:
        raise DataError(f"{p}: cannot be written ({exc.strerror or exc})") from None
    return p
