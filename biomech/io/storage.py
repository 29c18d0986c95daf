# Over 600 lines: one file format (OpenSim Storage), its reader, writer and checks sharing the parsing helpers.
"""OpenSim storage files (.mot, .sto): read into a :class:`Table`, write in OpenSim 4 format.

Two header dialects exist and both are read:

* OpenSim 4 / Storage style: an optional first line with the table name, then
  ``key=value`` lines (``version=1``, ``nRows=151``, ``nColumns=11``,
  ``inDegrees=yes``, ...), free-text lines, and ``endheader``.
* The old SIMM style: ``name <name>``, ``datacolumns 42``, ``datarows 901``,
  ``range 0 15``, ``endheader``.

After ``endheader`` comes one line of column labels and the numeric rows, separated
by tabs or by white space. The time column is the first label equal to ``time``
(case-insensitive); it need not be the first column.

Declared sizes (``nRows``/``datarows``, ``nColumns``/``datacolumns``, both counting
the time column for columns) are reported with :func:`warnings.warn` when they
disagree with the data; the data wins. Anything the parser cannot make sense of
raises :class:`~biomech.errors.DataError` naming the file and the line.

Angles: a file may hold degrees (``inDegrees=yes``). When the header says nothing,
OpenSim assumes degrees for an old-style file (no ``version`` key) and radians
otherwise; :func:`read_storage` does the same. Degrees exist only at this boundary:
call :func:`coordinates_to_si` before handing coordinates to the engine.
"""
from __future__ import annotations

import math
import os
import warnings
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biomech.dataframe import to_dataframe
from biomech.errors import DataError
from biomech.io.atomic import atomic_write

__all__ = ["Table", "read_storage", "write_storage", "write_table", "coordinates_to_si"]

PathLike = str | os.PathLike

# Header keys that write_storage computes itself; copies in `header` are not written twice.
_RESERVED_KEYS = {"name", "version", "nrows", "ncolumns", "indegrees", "endheader",
                  "datarows", "datacolumns"}
# Old SIMM-style header lines are "key value" rather than "key=value".
_OLD_STYLE_KEYS = {"datacolumns", "datarows", "range"}
_TRUE = {"yes", "true", "1", "y"}
_FALSE = {"no", "false", "0", "n"}


@dataclass
class Table:
    """A time-stamped table of named columns read from (or written to) a .mot/.sto file.

    Attributes:
        path: file the table came from, or None for a table built in memory.
        name: the storage name (first header line); "" when the file has none.
        time: (n,) time stamps in seconds.
        labels: the ncol data column labels, excluding time, in file order.
        data: (n, ncol) values, one row per time stamp, columns as in ``labels``.
            Rotational columns are in degrees when ``in_degrees`` is True.
        in_degrees: whether rotational columns hold degrees.
        header: every header ``key=value`` line (and old-style ``datarows``,
            ``datacolumns``, ``range``), values as strings, keys as spelled in the file.
    """

    path: str | None
    name: str
    time: np.ndarray
    labels: list[str]
    data: np.ndarray
    in_degrees: bool = False
    header: dict[str, str] = field(default_factory=dict)

    def __post_init__(self) -> None:
        self.time = np.asarray(self.time, dtype=float)
        self.data = np.asarray(self.data, dtype=float)
        self.labels = list(self.labels)
        where = self._where()
        if self.time.ndim != 1:
            raise DataError(f"{where}: time must be a 1-D array, got shape {self.time.shape}")
        if self.data.ndim != 2 or self.data.shape != (self.time.shape[0], len(self.labels)):
            raise DataError(
                f"{where}: data must have shape (n_rows, n_labels) = "
                f"({self.time.shape[0]}, {len(self.labels)}), got {self.data.shape}")

    def _where(self) -> str:
        return self.path if self.path else (f"table '{self.name}'" if self.name else "table")

    @property
    def n_rows(self) -> int:
        """Number of time stamps (rows)."""
        return int(self.time.shape[0])

    def has(self, label: str) -> bool:
        """True when a data column is called ``label`` (exact match)."""
        return label in self.labels

    def index(self, label: str) -> int:
        """Position of ``label`` in :attr:`labels`; DataError naming the file if absent."""
        try:
            return self.labels.index(label)
        except ValueError:
            raise DataError(
                f"{self._where()}: no column '{label}' "
                f"(has: {', '.join(self.labels) if self.labels else 'no data columns'})"
            ) from None

    def column(self, label: str) -> np.ndarray:
        """Copy of the column called ``label``, shape (n,); DataError listing labels if absent."""
        return self.data[:, self.index(label)].copy()

    def columns(self, labels: list[str]) -> np.ndarray:
        """Copy of several columns, shape (n, len(labels)); DataError on the first one absent."""
        return self.data[:, [self.index(label) for label in labels]]  # fancy indexing copies

    def to_pandas(self):
        """A DataFrame: time index (s), the labels as columns, ``attrs['units']`` 'deg' for the
        columns of a table in degrees that look rotational and '' otherwise (a storage file does
        not name its units), ``attrs['in_degrees']`` (needs the optional ``pandas`` extra)."""
        df = to_dataframe(self.time, self.labels, self.data, "", name=self.name)
        df.attrs["in_degrees"] = self.in_degrees
        return df

    def __repr__(self) -> str:
        span = f", {self.time[0]:g}-{self.time[-1]:g} s" if self.n_rows else ""
        return f"Table({self._where()!r}, {self.n_rows} rows x {len(self.labels)} columns{span})"


# --------------------------------------------------------------------------- reading


def _read_lines(path: PathLike) -> list[str]:
    """Lines of a text file (newlines removed, any line ending); DataError if unreadable."""
    try:
        with open(path, "rb") as fh:
            raw = fh.read()
    except OSError as exc:
        p = Path(path)
        if not p.exists():
            raise DataError(f"{p}: file not found") from None
        if p.is_dir():
            raise DataError(f"{p}: is a directory, expected a file") from None
        raise DataError(f"{p}: cannot be read ({exc.strerror or exc})") from None
    if b"\x00" in raw:
        raise DataError(f"{Path(path)}: contains binary data, expected a text file")
    # bytes + decode + newline translation: what open(..., newline=None) gives, faster
    text = raw.decode("utf-8", errors="replace")
    if "\r" in text:
        text = text.replace("\r\n", "\n").replace("\r", "\n")
    lines = text.split("\n")
    if lines and lines[-1] == "":
        lines.pop()
    return lines


def _split_cells(line: str) -> list[str]:
    """Cells of one line: tab-separated if it has a tab (cells stripped, trailing empty
    cells dropped), otherwise white-space separated."""
    if "\t" in line:
        cells = [c.strip() for c in line.split("\t")]
        while cells and cells[-1] == "":
            cells.pop()
        return cells
    return line.split()


def _parse_bool(path: PathLike, lineno: int, key: str, value: str) -> bool:
    v = value.strip().lower()
    if v in _TRUE:
        return True
    if v in _FALSE:
        return False
    raise DataError(f"{path}, line {lineno}: {key}={value!r}, expected yes or no")


def _parse_count(path: PathLike, lineno: int | None, key: str, value: str) -> int:
    try:
        number = float(value.split()[0])
    except (ValueError, IndexError):
        number = math.nan
    if not math.isfinite(number) or number != int(number) or number < 0:
        where = f"{path}, line {lineno}" if lineno else str(path)
        raise DataError(f"{where}: {key}={value!r}, expected a non-negative integer")
    return int(number)


def _numeric_rows(path: PathLike, rows: list[list[str]], linenos: list[int],
                  labels: list[str]) -> np.ndarray:
    """Convert equally long rows of cell strings to a float array in one call.

    On failure the first offending cell is located and reported with its line number
    and column label (the slow path runs only when the file is bad).
    """
    n_cols = len(labels)
    flat = [cell for row in rows for cell in row]
    try:
        return np.array(flat, dtype=float).reshape(len(rows), n_cols)
    except ValueError:
        pass
    for row, lineno in zip(rows, linenos):
        for j, cell in enumerate(row):
            try:
                float(cell)
            except ValueError:
                what = "empty cell" if cell == "" else f"non-numeric value {cell!r}"
                raise DataError(
                    f"{path}, line {lineno}: {what} in column {j + 1} ('{labels[j]}'), "
                    f"expected a number") from None
    raise DataError(f"{path}: data block could not be converted to numbers")  # pragma: no cover


def _fast_block(data_lines: list[str], n_all: int) -> np.ndarray | None:
    """The data block as floats in one C-level call (numpy's loadtxt on the lines, which
    skips blank lines and rejects ragged rows), when every non-blank row holds n_all
    whitespace-separated numbers; None otherwise, so the careful parser can say what is
    wrong and where."""
    first = next((ln for ln in data_lines if ln.strip()), None)
    if first is None:
        return None
    # tab-separated cells parse a little faster with the tab as the delimiter; anything it
    # rejects (a trailing tab, say) is tried again as white space
    for delimiter in (("\t", None) if "\t" in first else (None,)):
        try:
            out = np.loadtxt(data_lines, dtype=float, ndmin=2, comments=None, delimiter=delimiter)
        except ValueError:
            continue
        if out.shape[1] == n_all and out.shape[0] > 0:
            return out
    return None


def _careful_block(path_str: str, lines: list[str], label_at: int, all_labels: list[str]) -> np.ndarray:
    rows: list[list[str]] = []
    linenos: list[int] = []
    n_all = len(all_labels)
    for i in range(label_at + 1, len(lines)):
        if not lines[i].strip():
            continue
        cells = _split_cells(lines[i])
        if len(cells) != n_all:
            raise DataError(
                f"{path_str}, line {i + 1}: {len(cells)} values, expected {n_all} "
                f"(one per column label on line {label_at + 1}); ragged or truncated row")
        rows.append(cells)
        linenos.append(i + 1)
    if not rows:
        raise DataError(f"{path_str}: no data rows after the column labels "
                        f"(line {label_at + 1})")
    return _numeric_rows(path_str, rows, linenos, all_labels)


def _window_rows(data_lines: list[str], time_col: int, window, margin: int) -> tuple[int, int] | None:
    """(first, stop) data-line indices covering the times ``window`` = (lo, hi) s plus
    ``margin`` rows on each side, found by bisection on the time column; None (read every
    row) when the window is not strictly inside the data's time range, or a probed line is
    blank or not a number (the full parser then reports what is wrong)."""
    lo, hi = float(window[0]), float(window[1])
    n = len(data_lines)
    if n < 2 or not (lo <= hi) or 2 * margin + 2 > n:
        return None

    def time_at(i: int) -> float:
        line = data_lines[i]
        if time_col == 0:  # the first cell, without splitting the whole line
            tab = line.find("\t")
            cell = line[:tab].strip() if tab >= 0 else (line.split(None, 1) or [""])[0]
        else:
            cell = _split_cells(line)[time_col]
        return float(cell)  # ValueError/IndexError -> caller falls back

    try:
        if not (time_at(0) < lo and hi < time_at(n - 1)):
            return None
        a, b = 0, n - 1  # time_at(a) < lo <= time_at(b): b = first row at or after lo
        while b - a > 1:
            m = (a + b) // 2
            if time_at(m) < lo:
                a = m
            else:
                b = m
        first = b
        a, b = first, n - 1  # time_at(a) <= hi < time_at(b): a = last row at or before hi
        while b - a > 1:
            m = (a + b) // 2
            if time_at(m) <= hi:
                a = m
            else:
                b = m
        last = a
    except (ValueError, IndexError):
        return None
    return max(first - margin, 0), min(last + margin + 1, n)


# Over 100 lines: one pass over a .mot/.sto header and rows, with a precise error for each malformed field.
def read_storage(path: PathLike, *, window: tuple[float, float] | None = None, margin: int = 0) -> Table:
    """Read an OpenSim .mot or .sto file.

    Args:
        path: the file.
        window: (lo, hi) s: read only the data rows with times in [lo, hi] and ``margin``
            rows more on each side (rows found by bisection on the time column, which must
            not decrease: only the rows read are checked). When the window is not strictly
            inside the file's time range, or the file has blank data lines or a declared
            row count that disagrees with its lines, every row is read, as without a window.
        margin: rows read beyond each end of ``window``.

    Returns:
        A :class:`Table` with ``time`` (n,) in s and ``data`` (n, ncol) as stored in
        the file (degrees where ``in_degrees`` is True; see :func:`coordinates_to_si`).

    Raises:
        DataError: the file is missing or unreadable, has no ``endheader``, no column
            labels, no data rows, no ``time`` column, a row whose number of values
            differs from the number of labels, a non-numeric or empty cell, a malformed
            ``inDegrees``/``nRows``/``nColumns`` value, or time that decreases. The
            message names the file and, where there is one, the line.

    Warns:
        UserWarning: declared nRows/nColumns (or datarows/datacolumns) disagree with the
            data (the data is trusted); duplicate column labels; NaN values in the data.
    """
    path_str = str(path)
    lines = _read_lines(path)
    if not lines:
        raise DataError(f"{path_str}: file is empty, expected an OpenSim storage header")

    header: dict[str, str] = {}
    header_lineno: dict[str, int] = {}
    name = ""
    end = None
    first_line = True
    for i, raw in enumerate(lines):
        text = raw.strip()
        if text.lower() == "endheader":
            end = i
            break
        if not text:
            continue
        is_first, first_line = first_line, False
        if "=" in text:
            key, value = (s.strip() for s in text.split("=", 1))
            if key:
                header[key] = value
                header_lineno[key.lower()] = i + 1
            continue
        first, _, rest = text.partition(" ")
        if first.lower() in _OLD_STYLE_KEYS:
            header[first] = rest.strip()
            header_lineno[first.lower()] = i + 1
        elif is_first:
            # The first line names the table: "Coordinates", or old style "name walk.mot".
            name = rest.strip() if first.lower() == "name" else text
        # any other line is free text (e.g. "Units are S.I. units ..."): not a key
    if end is None:
        raise DataError(
            f"{path_str}: no 'endheader' line found in {len(lines)} lines "
            f"(truncated or not an OpenSim .mot/.sto file)")

    lower = {k.lower(): v for k, v in header.items()}
    spelled = {k.lower(): k for k in header}
    if "indegrees" in lower:
        in_degrees = _parse_bool(path_str, header_lineno["indegrees"], spelled["indegrees"],
                                 lower["indegrees"])
    else:
        # OpenSim's Storage assumes degrees for old files (no version key), radians otherwise.
        in_degrees = "version" not in lower

    # Column labels: the first non-blank line after endheader.
    label_at = end + 1
    while label_at < len(lines) and not lines[label_at].strip():
        label_at += 1
    if label_at >= len(lines):
        raise DataError(f"{path_str}: no column-label line after 'endheader' "
                        f"(line {end + 1}); the file ends there")
    all_labels = _split_cells(lines[label_at])
    lower_labels = [lab.lower() for lab in all_labels]
    if "time" not in lower_labels:
        raise DataError(
            f"{path_str}, line {label_at + 1}: no 'time' column among the labels "
            f"({', '.join(all_labels)})")
    if "" in all_labels:
        raise DataError(f"{path_str}, line {label_at + 1}: empty column label at "
                        f"position {all_labels.index('') + 1}")
    time_col = lower_labels.index("time")

    n_all = len(all_labels)
    rows = None
    if window is not None:
        data_lines = lines[label_at + 1:]
        declared = next((lower[k] for k in ("nrows", "datarows") if k in lower), None)
        if declared is None or declared.strip() == str(len(data_lines)):
            rows = _window_rows(data_lines, time_col, window, margin)
    values = None
    if rows is not None:
        values = _fast_block(lines[label_at + 1 + rows[0]:label_at + 1 + rows[1]], n_all)
        if values is None or values.shape[0] != rows[1] - rows[0]:  # blank or bad lines: read all
            rows, values = None, None
    if values is None:
        values = _fast_block(lines[label_at + 1:], n_all)
    if values is None:  # irregular or bad block: the careful path reports where
        values = _careful_block(path_str, lines, label_at, all_labels)
    skipped = 0 if rows is None else rows[0]

    def lineno(row: int) -> int:
        """File line (1-based) of data row ``row``; only needed for error messages."""
        if rows is not None:  # the windowed read holds no blank lines
            return label_at + 2 + skipped + row
        return [i + 1 for i in range(label_at + 1, len(lines)) if lines[i].strip()][row]

    time = values[:, time_col].copy()
    if not np.all(np.isfinite(time)):
        bad = int(np.flatnonzero(~np.isfinite(time))[0])
        raise DataError(f"{path_str}, line {lineno(bad)}: time is {time[bad]}, "
                        f"expected a finite number")
    back = np.flatnonzero(np.diff(time) < 0)
    if back.size:
        k = int(back[0]) + 1
        raise DataError(f"{path_str}, line {lineno(k)}: time {time[k]:.10g} s comes after "
                        f"{time[k - 1]:.10g} s; time must not decrease")
    labels = all_labels[:time_col] + all_labels[time_col + 1:]
    # time first (the usual layout): the rest of the block as it is, without a copy
    data = values[:, 1:] if time_col == 0 else np.delete(values, time_col, axis=1)

    # Declared sizes: reported, not trusted.
    n_rows_file = values.shape[0] if rows is None else len(lines) - label_at - 1
    for keys, actual, what in ((("nrows", "datarows"), n_rows_file, "rows"),
                               (("ncolumns", "datacolumns"), n_all, "columns (with time)")):
        for key in keys:
            if key in lower:
                declared = _parse_count(path_str, header_lineno.get(key), spelled[key],
                                        lower[key])
                if declared != actual:
                    warnings.warn(
                        f"{path_str}: header says {spelled[key]}={declared} but the file has "
                        f"{actual} data {what}; using the data ({actual})",
                        UserWarning, stacklevel=2)
    if len(set(labels)) != len(labels):
        dups = sorted({lab for lab in labels if labels.count(lab) > 1})
        warnings.warn(f"{path_str}: duplicate column labels {dups}; lookups by label "
                      f"return the first", UserWarning, stacklevel=2)
    nan_cols = np.flatnonzero(np.isnan(data).any(axis=0))
    if nan_cols.size:
        warnings.warn(
            f"{path_str}: {int(np.isnan(data).sum())} NaN values in columns "
            f"{[labels[j] for j in nan_cols[:10]]}{' ...' if nan_cols.size > 10 else ''}",
            UserWarning, stacklevel=2)

    return Table(path=path_str, name=name, time=time, labels=labels, data=data,
                 in_degrees=in_degrees, header=header)


# --------------------------------------------------------------------------- writing


def _format_number(x: float) -> str:
    """Shortest text that reads back as exactly ``x`` (Python's float repr); NaN and
    infinities spelled as OpenSim writes them."""
    if math.isfinite(x):
        return repr(x)
    return "NaN" if math.isnan(x) else ("Inf" if x > 0 else "-Inf")


def write_storage(path: PathLike, time: np.ndarray, labels: list[str], data: np.ndarray, *,
                  name: str | None = None, in_degrees: bool = False,
                  header: dict[str, str] | None = None) -> Path:
    """Write an OpenSim 4 storage file (.sto or .mot) that OpenSim's Storage and
    TimeSeriesTable open.

    Layout: ``name``, ``version=1``, ``nRows=n``, ``nColumns=ncol+1``, ``inDegrees=yes|no``,
    the extra ``header`` lines as ``key=value``, ``endheader``, then the tab-separated
    labels (``time`` first) and rows. Numbers are written as the shortest decimal
    that reads back as the same float64 (exact round trip, never fewer digits than
    ``%.17g`` needs); NaN is written as ``NaN``.

    Args:
        path: destination file (parent folder must exist).
        time: (n,) time stamps in s, non-decreasing.
        labels: ncol data column labels (no tabs or newlines, none called ``time``).
        data: (n, ncol) values.
        name: the storage name (first line); defaults to the file's stem.
        in_degrees: value of the ``inDegrees`` key (True when rotational columns hold degrees).
        header: extra ``key=value`` lines; keys that this function writes itself
            (name, version, nRows, nColumns, inDegrees) are skipped, so the ``header``
            of a read :class:`Table` can be passed back unchanged.

    Returns:
        The path written.

    Raises:
        DataError: shapes that disagree, labels or header entries that would break the
            format, or non-finite time.

    Warns:
        UserWarning: when ``data`` holds NaN (checked against OpenSim 4.6:
            ``TimeSeriesTable`` reads NaN, the legacy ``Storage`` reader does not).
    """
    p = Path(path)
    time = np.asarray(time, dtype=float)
    data = np.asarray(data, dtype=float)
    labels = [str(lab) for lab in labels]
    if data.ndim == 1 and len(labels) == 1:
        data = data[:, None]
    if time.ndim != 1 or data.ndim != 2 or data.shape != (time.shape[0], len(labels)):
        raise DataError(f"{p}: cannot write: time {time.shape}, data {data.shape} and "
                        f"{len(labels)} labels do not fit (need (n,), (n, n_labels))")
    if time.shape[0] == 0:
        raise DataError(f"{p}: cannot write an empty table (no rows)")
    for lab in labels:
        if not lab or "\t" in lab or "\n" in lab or "\r" in lab or lab != lab.strip():
            raise DataError(f"{p}: cannot write column label {lab!r}: labels must be "
                            f"non-empty, without tabs, newlines or surrounding spaces")
        if lab.lower() == "time":
            raise DataError(f"{p}: cannot write a data column called {lab!r}; "
                            f"time is written from the `time` argument")
    if not np.all(np.isfinite(time)):
        raise DataError(f"{p}: cannot write non-finite time values")
    if np.any(np.diff(time) < 0):
        raise DataError(f"{p}: cannot write decreasing time values")
    name = p.stem if name is None else str(name)
    if "\n" in name or "\r" in name or "=" in name or name.strip().lower() == "endheader":
        raise DataError(f"{p}: cannot write storage name {name!r} (no '=', newline or "
                        f"'endheader')")

    out = [name, "version=1", f"nRows={time.shape[0]}", f"nColumns={len(labels) + 1}",
           f"inDegrees={'yes' if in_degrees else 'no'}"]
    for key, value in (header or {}).items():
        key, value = str(key).strip(), str(value).strip()
        if key.lower() in _RESERVED_KEYS:
            continue
        if not key or any(ch in key + value for ch in "\n\r") or "=" in key:
            raise DataError(f"{p}: cannot write header entry {key!r}={value!r}")
        out.append(f"{key}={value}")
    out.append("endheader")
    out.append("\t".join(["time"] + labels))

    block = np.column_stack([time, data])
    finite = bool(np.isfinite(data).all())
    if not finite and np.isnan(data).any():
        warnings.warn(
            f"{p}: writing {int(np.isnan(data).sum())} NaN values; OpenSim's TimeSeriesTable "
            f"reads them, but its legacy Storage class (used by the ID/SO tools) stops "
            f"parsing at the first NaN", UserWarning, stacklevel=2)
    fmt = repr if finite else _format_number  # repr is _format_number for finite values
    n_rows = block.shape[0]
    same = np.zeros(n_rows, dtype=bool)  # a row whose data repeat the row before (held controls)
    if n_rows > 1 and data.shape[1]:
        same[1:] = np.all(data[1:] == data[:-1], axis=1)
    if 4 * int(same.sum()) > n_rows:  # format each repeated data row once
        times = list(map(fmt, time.tolist()))
        rows = ["\t".join(map(fmt, r)) for r in data[~same].tolist()]
        which = (np.cumsum(~same) - 1).tolist()
        out.extend([f"{times[i]}\t{rows[j]}" for i, j in enumerate(which)])
    else:  # every number through one map, then rows
        cells = list(map(fmt, block.ravel().tolist()))
        m = block.shape[1]
        out.extend(["\t".join(cells[i:i + m]) for i in range(0, len(cells), m)])
    _write_text(p, "\n".join(out) + "\n")
    return p


def _write_text(p: Path, text: str) -> None:
    """Write ``text`` (UTF-8, newlines as given) to ``p`` atomically, replacing its content."""
    atomic_write(p, text)


def write_table(path: PathLike, table: Table) -> Path:
    """Write a :class:`Table` with :func:`write_storage`, keeping its name, units flag
    and extra header entries."""
    return write_storage(path, table.time, table.labels, table.data, name=table.name or None,
                         in_degrees=table.in_degrees, header=table.header)


# --------------------------------------------------------------------------- units


def _coordinate_of(label: str) -> tuple[str, bool]:
    """Coordinate named by a column label: ``hip_flexion_r`` itself, or an OpenSim 4 state
    path ``/jointset/hip_r/hip_flexion_r/value`` (or ``/speed``). Returns (name, is_path)."""
    if label.startswith("/"):
        parts = label.rstrip("/").split("/")
        if len(parts) >= 3 and parts[-1] in ("value", "speed"):
            return parts[-2], True
    return label, False


def coordinates_to_si(table: Table, rotational: set[str]) -> Table:
    """Copy of ``table`` with rotational columns in radians.

    Args:
        table: a coordinate table (e.g. an IK .mot).
        rotational: names of the rotational coordinates (e.g. from the model). A column
            is rotational when its label is in the set, or when it is an OpenSim 4 state
            path ``/.../<coordinate>/value`` or ``/speed`` whose coordinate is in the set.
            Names not in the table are ignored.

    Returns:
        A new Table with ``in_degrees=False`` (and header ``inDegrees=no``). When
        ``table.in_degrees`` is True the rotational columns are multiplied by pi/180;
        translational columns are untouched. A table already in radians is copied as is.

    Warns:
        UserWarning: a rotational column exceeds 2 pi rad in magnitude after conversion
            (typically degrees stored under ``inDegrees=no``).
    """
    data = table.data.copy()
    header = dict(table.header)
    mask = np.array([_coordinate_of(lab)[0] in rotational for lab in table.labels], dtype=bool)
    if table.in_degrees:
        data[:, mask] = np.deg2rad(data[:, mask])
        for key in list(header):
            if key.lower() == "indegrees":
                header[key] = "no"
    if mask.any():
        # |angle| > 2 pi rad (360 deg) in a coordinate column almost always means degrees
        # stored under inDegrees=no.
        peak = np.nanmax(np.abs(data[:, mask]), axis=0, initial=0.0)
        suspicious = [lab for lab, p in zip(np.array(table.labels)[mask], peak) if p > 2 * np.pi]
        if suspicious:
            warnings.warn(
                f"{table._where()}: rotational columns exceed 2 pi rad after conversion "
                f"({', '.join(suspicious[:8])}{' ...' if len(suspicious) > 8 else ''}); "
                f"the file may hold degrees despite inDegrees="
                f"{'yes' if table.in_degrees else 'no'}", UserWarning, stacklevel=2)
    return Table(path=table.path, name=table.name, time=table.time.copy(),
                 labels=list(table.labels), data=data, in_degrees=False, header=header)
