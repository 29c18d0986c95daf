"""Surface EMG recordings in: analog channels of a C3D, or a .mot/.sto/CSV table.

An :class:`EMGRecording` holds raw (or already processed) EMG at its own sampling rate, one
column per channel, time in seconds. Nothing is filtered here (see :mod:`biomech.emg.processing`).

Sources:

* **C3D** (through ezc3d, the ``c3d`` extra): the ``ANALOG:LABELS`` channels, scaled as ezc3d
  returns them (``ANALOG:SCALE``, ``OFFSET``, ``GEN_SCALE`` applied), units from
  ``ANALOG:UNITS``. Without ``channels``, every analog channel that is not a force-plate channel
  (``FORCE_PLATFORM:CHANNEL``) and whose unit is a voltage (V, mV, uV) is taken. Sample ``j``
  is at ``first_frame / point_rate + j / analog_rate`` (the times of the C3D's EVENTs and of
  :func:`biomech.io.c3d.read_c3d`), or at ``j / analog_rate`` with ``start_at_zero=True`` (the
  convention of files exported with a zero-based time column, such as AddBiomechanics').
* **.mot / .sto**: OpenSim storage, the time column plus one column per channel.
* **.csv**: a header row (``time`` first, then channel names) and numeric rows, comma separated.

The samples must be uniform in time (EMG filters assume one rate): a table whose steps differ by
more than 1e-6 relative is refused with the offending row.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biomech.errors import BiomechError, DataError
from biomech.io.storage import PathLike, read_storage

try:  # Python >= 3.11
    import tomllib
except ImportError:  # pragma: no cover - Python 3.10 with the tomli backport
    try:
        import tomli as tomllib
    except ImportError:
        tomllib = None

__all__ = ["EMGRecording", "EMGMap", "read_emg", "read_emg_map"]

_VOLT_UNITS = {"v": 1.0, "mv": 1e-3, "uv": 1e-6, "µv": 1e-6, "microv": 1e-6}


@dataclass(frozen=True)
class EMGRecording:
    """EMG channels sampled at one rate.

    Attributes:
        source: the file read (or a description).
        time: (n,) s, uniform.
        labels: the n_channels channel names.
        data: (n, n_channels) samples, in ``units`` (volts for C3D channels, as stored otherwise).
        rate: sampling rate in Hz.
        units: one unit string per channel ("V" after conversion of mV/uV, or "" when unknown).
    """

    source: str
    time: np.ndarray
    labels: list
    data: np.ndarray
    rate: float
    units: list = field(default_factory=list)

    def channel(self, label: str) -> np.ndarray:
        """Copy of one channel (n,); DataError listing the channels if absent."""
        if label not in self.labels:
            raise DataError(f"{self.source}: no EMG channel '{label}' (has: {', '.join(self.labels)})")
        return self.data[:, self.labels.index(label)].copy()

    def select(self, labels) -> "EMGRecording":
        """The recording restricted to ``labels`` (in that order)."""
        cols = [self.labels.index(lab) if lab in self.labels else None for lab in labels]
        missing = [lab for lab, c in zip(labels, cols) if c is None]
        if missing:
            raise DataError(f"{self.source}: no EMG channel {', '.join(repr(m) for m in missing)} "
                            f"(has: {', '.join(self.labels)})")
        units = [self.units[c] for c in cols] if self.units else []
        return EMGRecording(self.source, self.time, list(labels), self.data[:, cols], self.rate, units)

    def __repr__(self) -> str:
        return (f"EMGRecording({self.source!r}, {len(self.labels)} channels at {self.rate:g} Hz, "
                f"{self.time[0]:.4g}-{self.time[-1]:.4g} s)")


def _uniform_rate(source: str, time: np.ndarray) -> float:
    if time.size < 2:
        raise DataError(f"{source}: {time.size} EMG sample(s); at least 2 are needed")
    if not np.all(np.isfinite(time)):
        raise DataError(f"{source}: the time column has non-finite values")
    dt = np.diff(time)
    step = float(np.median(dt))
    if step <= 0:
        raise DataError(f"{source}: time does not increase")
    bad = np.flatnonzero(np.abs(dt - step) > 1e-6 * step + 1e-12)
    if bad.size:
        k = int(bad[0])
        raise DataError(f"{source}: EMG samples are not uniform in time (step {dt[k]:.6g} s between "
                        f"t = {time[k]:.6g} and {time[k + 1]:.6g} s, against {step:.6g} s elsewhere); "
                        "resample the recording to one rate first")
    return 1.0 / step


def _check_finite(source: str, labels, data: np.ndarray) -> None:
    bad = ~np.isfinite(data)
    if bad.any():
        row, col = np.argwhere(bad)[0]
        raise DataError(f"{source}: EMG channel '{labels[col]}' has a non-finite sample at row {row + 1} "
                        f"({int(bad[:, col].sum())} in that channel); fill or cut the gap before processing")


def _read_c3d_emg(path: str, channels, start_at_zero: bool) -> EMGRecording:
    try:
        import ezc3d  # optional dependency (the c3d extra)
    except ImportError:
        raise BiomechError("reading EMG from a C3D needs ezc3d: pip install biomech[c3d]") from None
    try:
        c3d = ezc3d.c3d(path, extract_forceplat_data=False)
    except Exception as exc:  # ezc3d raises C++ errors as RuntimeError/IOError
        raise DataError(f"{path}: cannot be read as a C3D file ({exc})") from None
    analog = c3d["parameters"].get("ANALOG", {})
    labels = [str(s).strip() for s in analog.get("LABELS", {}).get("value", [])]
    data = np.asarray(c3d["data"]["analogs"], float)
    data = data[0] if data.ndim == 3 else np.zeros((0, 0))
    if not labels or data.size == 0:
        raise DataError(f"{path}: the C3D has no analog channels, so no EMG")
    units = [str(s).strip() for s in analog.get("UNITS", {}).get("value", [""] * len(labels))]
    units += [""] * (len(labels) - len(units))
    if channels is None:
        plate = c3d["parameters"].get("FORCE_PLATFORM", {}).get("CHANNEL", {}).get("value", [])
        plate_cols = {int(c) - 1 for c in np.asarray(plate, int).ravel()} if len(plate) else set()
        channels = [lab for k, (lab, u) in enumerate(zip(labels, units))
                    if k not in plate_cols and u.lower() in _VOLT_UNITS]
        if not channels:
            raise DataError(f"{path}: no analog channel in volts outside the force plates; "
                            f"name the EMG channels (analog channels: {', '.join(labels)})")
    missing = [c for c in channels if c not in labels]
    if missing:
        raise DataError(f"{path}: no analog channel {', '.join(repr(m) for m in missing)} "
                        f"(has: {', '.join(labels)})")
    cols = [labels.index(c) for c in channels]
    scale = np.array([_VOLT_UNITS.get(units[c].lower(), 1.0) for c in cols])
    out_units = ["V" if units[c].lower() in _VOLT_UNITS else units[c] for c in cols]
    rate = float(c3d["header"]["analogs"]["frame_rate"])
    if not np.isfinite(rate) or rate <= 0:
        raise DataError(f"{path}: analog rate {rate!r} Hz, expected a positive rate")
    point_rate = float(c3d["header"]["points"]["frame_rate"])
    first = int(c3d["header"]["points"]["first_frame"])
    t0 = 0.0 if start_at_zero or point_rate <= 0 else first / point_rate
    samples = data[cols].T * scale[None, :]
    _check_finite(path, list(channels), samples)
    time = t0 + np.arange(samples.shape[0]) / rate
    return EMGRecording(path, time, list(channels), samples, rate, out_units)


def _read_csv(path: str) -> tuple[np.ndarray, list, np.ndarray]:
    try:
        with open(path, encoding="utf-8-sig") as f:
            header = f.readline()
            rows = np.loadtxt(f, delimiter=",", ndmin=2)
    except OSError as exc:
        raise DataError(f"{path}: cannot be read ({exc.strerror or exc})") from None
    except ValueError as exc:
        raise DataError(f"{path}: a data row is not numeric ({exc})") from None
    names = [h.strip() for h in header.strip().split(",")]
    if len(names) < 2 or names[0].lower() != "time":
        raise DataError(f"{path}: the first line must be the header 'time,<channel>,...', got {header.strip()!r}")
    if rows.shape[1] != len(names):
        raise DataError(f"{path}: the header names {len(names)} columns but the rows have {rows.shape[1]}")
    return rows[:, 0], names[1:], rows[:, 1:]


def read_emg(path: PathLike, channels=None, *, start_at_zero: bool = False) -> EMGRecording:
    """Read EMG from a .c3d (analog channels), .mot/.sto or .csv file.

    Args:
        path: the file; its suffix chooses the reader.
        channels: channel names to keep, in this order (default: a C3D's voltage channels outside
            the force plates; every column of a table).
        start_at_zero: C3D only: time 0 at the first sample instead of ``first_frame / point rate``.

    Returns:
        An :class:`EMGRecording` (volts for C3D channels).

    Raises:
        DataError: missing file, unknown suffix, missing channel, non-uniform or non-finite samples;
            the message names the file and the channel or row.
    """
    p = Path(path)
    source = str(path)
    if not p.is_file():
        raise DataError(f"{source}: EMG file not found")
    suffix = p.suffix.lower()
    if suffix == ".c3d":
        rec = _read_c3d_emg(source, None if channels is None else list(channels), start_at_zero)
        _uniform_rate(source, rec.time)
        return rec
    if suffix in (".mot", ".sto"):
        table = read_storage(p)
        time, labels, data = table.time, list(table.labels), table.data
    elif suffix == ".csv":
        time, labels, data = _read_csv(source)
    else:
        raise DataError(f"{source}: unknown EMG file type {suffix!r} (expected .c3d, .mot, .sto or .csv)")
    rate = _uniform_rate(source, np.asarray(time, float))
    _check_finite(source, labels, data)
    rec = EMGRecording(source, np.asarray(time, float), labels, np.asarray(data, float), rate, [""] * len(labels))
    return rec if channels is None else rec.select(list(channels))


@dataclass(frozen=True)
class EMGMap:
    """Which model muscles each EMG channel stands for.

    Attributes:
        source: the map file (or a description).
        channels: channel name -> tuple of model muscle names (one channel may stand for several
            muscles, e.g. a medial hamstrings electrode for semimembranosus and semitendinosus).
            Muscles not named anywhere stay free of EMG.
        side: the side suffix ('r', 'l' or '') appended as ``_<side>`` to names that do not
            exist in the model as written.
        time_offset: s, added to the EMG's times to put them on the motion's clock.
        start_at_zero: C3D time convention (see :func:`read_emg`).
        processing: keyword overrides for :class:`biomech.emg.processing.EMGProcessing`.
    """

    source: str
    channels: dict
    side: str = ""
    time_offset: float = 0.0
    start_at_zero: bool = False
    processing: dict = field(default_factory=dict)

    def resolve(self, muscle_names) -> dict:
        """channel -> list of indices into ``muscle_names`` (names tried as written, then with
        ``_<side>``); DataError naming the map file, the channel and the muscle not found."""
        names = list(muscle_names)
        index = {n: i for i, n in enumerate(names)}
        out = {}
        for ch, muscles in self.channels.items():
            idx = []
            for m in muscles:
                k = index.get(m, index.get(f"{m}_{self.side}") if self.side else None)
                if k is None:
                    raise DataError(f"{self.source}: channel '{ch}' maps to muscle '{m}'"
                                    f"{f' (or {m}_{self.side})' if self.side else ''}, which the model "
                                    f"does not have")
                idx.append(k)
            out[ch] = idx
        return out


_MAP_KEYS = {"channels", "side", "time_offset", "start_at_zero", "processing"}


def read_emg_map(path: PathLike) -> EMGMap:
    """Read an EMG channel-to-muscle map (TOML)::

        side = "r"                 # optional: names without a side get _r
        time_offset = 0.0          # optional, s
        start_at_zero = false      # optional, C3D time convention
        [channels]
        TA = ["tibant"]
        MHAMS = ["semimem", "semiten"]
        [processing]               # optional: EMGProcessing fields
        band = [20, 450]
        envelope_cutoff = 6

    DataError naming the file and the key for anything else.
    """
    source = str(path)
    if tomllib is None:
        raise DataError(f"{source}: reading TOML needs Python >= 3.11 or the 'tomli' package")
    try:
        with open(path, "rb") as f:
            doc = tomllib.load(f)
    except OSError as exc:
        raise DataError(f"{source}: EMG map cannot be read ({exc.strerror or exc})") from None
    except tomllib.TOMLDecodeError as exc:
        raise DataError(f"{source}: not valid TOML ({exc})") from None
    unknown = set(doc) - _MAP_KEYS
    if unknown:
        raise DataError(f"{source}: unknown key(s) {', '.join(sorted(unknown))} (expected {', '.join(sorted(_MAP_KEYS))})")
    ch = doc.get("channels")
    if not isinstance(ch, dict) or not ch:
        raise DataError(f"{source}: a [channels] table mapping each EMG channel to a list of muscles is required")
    channels = {}
    for k, v in ch.items():
        v = [v] if isinstance(v, str) else v
        if not isinstance(v, list) or not v or not all(isinstance(m, str) and m for m in v):
            raise DataError(f"{source}: channels.{k} must be a muscle name or a list of muscle names, got {v!r}")
        channels[str(k)] = tuple(v)
    side = doc.get("side", "")
    if side not in ("", "r", "l"):
        raise DataError(f"{source}: side = {side!r}, expected 'r', 'l' or ''")
    offset = doc.get("time_offset", 0.0)
    if isinstance(offset, bool) or not isinstance(offset, (int, float)) or not np.isfinite(offset):
        raise DataError(f"{source}: time_offset = {offset!r}, expected a number of seconds")
    start = doc.get("start_at_zero", False)
    if not isinstance(start, bool):
        raise DataError(f"{source}: start_at_zero = {start!r}, expected true or false")
    proc = doc.get("processing", {})
    if not isinstance(proc, dict):
        raise DataError(f"{source}: [processing] must be a table")
    if "band" in proc and isinstance(proc["band"], list):
        proc = dict(proc, band=tuple(proc["band"]))
    return EMGMap(source, channels, side, float(offset), start, dict(proc))
