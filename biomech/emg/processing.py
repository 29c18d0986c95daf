"""EMG processing the textbook way: offset, band-pass, rectification, envelope, normalisation.

Each step is a field of :class:`EMGProcessing` (all documented, all defaults stated):

1. **offset**: the mean of each channel (over the whole record, or over ``baseline`` = (t0, t1) s)
   is removed.
2. **band-pass** ``band = (20, 450)`` Hz: a Butterworth filter of design order ``order`` (4), applied
   forward and backward (``scipy.signal.sosfiltfilt``: zero lag, the magnitude response squared).
   A band edge at or above the Nyquist frequency is refused. ``band=None`` skips it (for a recording
   that is already filtered).
3. **full-wave rectification**: ``abs``.
4. **envelope**: a low-pass Butterworth of order ``order`` at ``envelope_cutoff`` (6 Hz), forward
   and backward; values below zero (the filter's undershoot) are set to zero.
5. **normalisation** ``normalize``: ``"peak"`` (each channel divided by its envelope's peak over the
   trial), ``"mvc"`` (divided by ``mvc[channel]``, the peak envelope of a maximum voluntary
   contraction, in the envelope's unit: see :func:`mvc_peaks`) or ``"none"``.
6. **delay** ``electromechanical_delay`` (s, default 0): the envelope at ``t - delay`` is the
   excitation at ``t`` (EMG precedes force).

:func:`resample` samples an envelope at the analysis frames; :func:`onsets` finds on/off periods by a
threshold on the envelope with a minimum duration.
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
from scipy import signal

from biomech.errors import DataError

__all__ = ["EMGProcessing", "ProcessedEMG", "process_emg", "mvc_peaks", "resample", "onsets",
           "on_periods"]


@dataclass(frozen=True)
class EMGProcessing:
    """Parameters of :func:`process_emg` (see the module docstring for each step)."""

    band: tuple | None = (20.0, 450.0)
    order: int = 4
    envelope_cutoff: float = 6.0
    normalize: str = "peak"
    mvc: dict = field(default_factory=dict)
    baseline: tuple | None = None
    electromechanical_delay: float = 0.0
    onset_threshold: float = 0.1
    onset_min_duration: float = 0.03

    def checked(self, rate: float, source: str = "EMG") -> "EMGProcessing":
        """Self, after checking every value against the sampling ``rate`` (Hz); DataError otherwise."""
        nyq = 0.5 * rate
        if self.band is not None:
            lo, hi = (float(x) for x in self.band)
            if not (np.isfinite(lo) and np.isfinite(hi) and 0 < lo < hi):
                raise DataError(f"{source}: band-pass {self.band!r} Hz, expected 0 < low < high")
            if hi >= nyq:
                raise DataError(f"{source}: band-pass upper edge {hi:g} Hz is at or above the Nyquist "
                                f"frequency {nyq:g} Hz of the {rate:g} Hz recording")
        fc = float(self.envelope_cutoff)
        if not np.isfinite(fc) or fc <= 0 or fc >= nyq:
            raise DataError(f"{source}: envelope cut-off {self.envelope_cutoff!r} Hz, expected 0 < f < {nyq:g} Hz")
        if not isinstance(self.order, (int, np.integer)) or isinstance(self.order, bool) or not 1 <= self.order <= 8:
            raise DataError(f"{source}: filter order {self.order!r}, expected an integer from 1 to 8")
        if self.normalize not in ("peak", "mvc", "none"):
            raise DataError(f"{source}: normalize={self.normalize!r}, expected 'peak', 'mvc' or 'none'")
        d = float(self.electromechanical_delay)
        if not np.isfinite(d) or not 0 <= d <= 0.2:
            raise DataError(f"{source}: electromechanical delay {self.electromechanical_delay!r} s, "
                            "expected 0 to 0.2 s")
        if not 0 < float(self.onset_threshold) < 1:
            raise DataError(f"{source}: onset threshold {self.onset_threshold!r}, expected a fraction in (0, 1)")
        if not float(self.onset_min_duration) >= 0:
            raise DataError(f"{source}: onset minimum duration {self.onset_min_duration!r} s, expected >= 0")
        return self


@dataclass(frozen=True)
class ProcessedEMG:
    """Processed EMG at the recording's rate.

    Attributes:
        source: where the raw EMG came from.
        time: (n,) s.
        labels: channel names.
        envelope: (n, n_channels) normalised envelopes (dimensionless for 'peak'/'mvc').
        peak: (n_channels,) the envelope peak (or MVC value) each channel was divided by, in the
            raw unit (1 for 'none').
        settings: the :class:`EMGProcessing` used.
    """

    source: str
    time: np.ndarray
    labels: list
    envelope: np.ndarray
    peak: np.ndarray
    settings: EMGProcessing

    def at(self, times) -> np.ndarray:
        """(len(times), n_channels) envelopes at ``times`` s, shifted by the electromechanical delay."""
        return resample(self.time, self.envelope, times, delay=self.settings.electromechanical_delay,
                        source=self.source)


def _envelope(time: np.ndarray, data: np.ndarray, rate: float, s: EMGProcessing) -> np.ndarray:
    x = np.asarray(data, float)
    if s.baseline is not None:
        lo, hi = s.baseline
        rows = (time >= lo) & (time <= hi)
        if rows.sum() < 2:
            raise DataError(f"baseline window {s.baseline!r} s holds fewer than 2 samples "
                            f"(record {time[0]:.4g}-{time[-1]:.4g} s)")
        x = x - x[rows].mean(axis=0)
    else:
        x = x - x.mean(axis=0)
    # sosfiltfilt pads 3 x (2 x sections) samples; refuse records too short for that.
    need = 3 * (2 * s.order + 1) + 1
    if x.shape[0] <= need:
        raise DataError(f"{x.shape[0]} EMG samples are too few to filter (need more than {need})")
    if s.band is not None:
        sos = signal.butter(s.order, [float(s.band[0]), float(s.band[1])], btype="bandpass", fs=rate, output="sos")
        x = signal.sosfiltfilt(sos, x, axis=0)
    x = np.abs(x)
    sos = signal.butter(s.order, float(s.envelope_cutoff), btype="lowpass", fs=rate, output="sos")
    return np.maximum(signal.sosfiltfilt(sos, x, axis=0), 0.0)


def process_emg(recording, settings: EMGProcessing | None = None) -> ProcessedEMG:
    """Offset, band-pass, rectification, envelope and normalisation of every channel of an
    :class:`~biomech.io.emg.EMGRecording` (anything with ``source, time, labels, data, rate``).

    Returns a :class:`ProcessedEMG`; DataError for settings that do not fit the rate, a channel
    that is flat (peak normalisation of a zero envelope) or a missing MVC value.
    """
    s = (settings or EMGProcessing()).checked(recording.rate, recording.source)
    env = _envelope(recording.time, recording.data, recording.rate, s)
    labels = list(recording.labels)
    if s.normalize == "peak":
        peak = env.max(axis=0)
    elif s.normalize == "mvc":
        missing = [lab for lab in labels if lab not in s.mvc]
        if missing:
            raise DataError(f"{recording.source}: no MVC value for channel(s) {', '.join(missing)}")
        peak = np.array([float(s.mvc[lab]) for lab in labels])
    else:
        peak = np.ones(len(labels))
    flat = [lab for lab, p in zip(labels, peak) if not (np.isfinite(p) and p > 0)]
    if flat:
        raise DataError(f"{recording.source}: EMG channel(s) {', '.join(flat)} have a zero or invalid "
                        "normalisation value (a flat signal, or a bad MVC)")
    return ProcessedEMG(recording.source, np.asarray(recording.time, float), labels, env / peak[None, :], peak, s)


def mvc_peaks(recording, settings: EMGProcessing | None = None) -> dict:
    """Peak envelope per channel of a maximum-voluntary-contraction recording, processed with the
    same band-pass and envelope as the trial (normalisation off): the ``mvc`` values for
    ``EMGProcessing(normalize='mvc', mvc=...)``."""
    s = settings or EMGProcessing()
    s = EMGProcessing(band=s.band, order=s.order, envelope_cutoff=s.envelope_cutoff, normalize="none",
                      baseline=s.baseline)
    env = process_emg(recording, s).envelope
    return {lab: float(p) for lab, p in zip(recording.labels, env.max(axis=0))}


def resample(time: np.ndarray, values: np.ndarray, at, *, delay: float = 0.0, source: str = "EMG") -> np.ndarray:
    """Values (n, k) given at ``time`` (n,) sampled at ``at`` (m,) s by linear interpolation of the
    (smooth, low-passed) envelope, read at ``at - delay``. Times outside the record are refused."""
    at = np.asarray(at, float)
    query = at - float(delay)
    lo, hi = float(time[0]), float(time[-1])
    tol = 1e-9 * max(1.0, abs(hi))
    if query.size and (query.min() < lo - tol or query.max() > hi + tol):
        raise DataError(f"{source}: EMG covers {lo:.4g}-{hi:.4g} s but is needed at "
                        f"{query.min():.4g}-{query.max():.4g} s (frames minus the {delay:g} s delay)")
    v = np.asarray(values, float)
    v = v[:, None] if v.ndim == 1 else v
    out = np.empty((at.size, v.shape[1]))
    for j in range(v.shape[1]):
        out[:, j] = np.interp(query, time, v[:, j])
    return out


def onsets(envelope: np.ndarray, time: np.ndarray, threshold: float = 0.1, min_duration: float = 0.03,
           reference=None) -> np.ndarray:
    """On (True) / off (False) per sample and channel, (n, k) bool.

    A channel is on where its envelope exceeds ``threshold`` times its ``reference`` (default: the
    channel's peak over the record). On-periods shorter than ``min_duration`` s are dropped, then
    off-gaps shorter than ``min_duration`` between two on-periods are filled.
    """
    env = np.asarray(envelope, float)
    env = env[:, None] if env.ndim == 1 else env
    ref = env.max(axis=0) if reference is None else np.broadcast_to(np.asarray(reference, float), env.shape[1:])
    on = env > threshold * ref[None, :]
    dt = float(np.median(np.diff(time))) if len(time) > 1 else 1.0
    n_min = int(np.ceil(min_duration / dt - 1e-9)) if min_duration > 0 else 0
    if n_min > 1:
        for j in range(on.shape[1]):
            on[:, j] = _fill_short(_drop_short(on[:, j], n_min, True), n_min)
    return on


def _runs(x: np.ndarray, value: bool):
    """(start, stop) index pairs of the runs of ``value`` in the bool array x."""
    d = np.diff(np.concatenate([[0], (x == value).astype(np.int8), [0]]))
    return zip(np.flatnonzero(d == 1), np.flatnonzero(d == -1))


def _drop_short(x: np.ndarray, n_min: int, value: bool) -> np.ndarray:
    x = x.copy()
    for a, b in _runs(x, value):
        if b - a < n_min:
            x[a:b] = not value
    return x


def _fill_short(x: np.ndarray, n_min: int) -> np.ndarray:
    x = x.copy()
    for a, b in _runs(x, False):
        if 0 < a and b < x.size and b - a < n_min:
            x[a:b] = True
    return x


def on_periods(on: np.ndarray, time: np.ndarray) -> list:
    """The on-periods of one channel's on/off array (n,) as [(t_on, t_off), ...] in s."""
    return [(float(time[a]), float(time[b - 1])) for a, b in _runs(np.asarray(on, bool), True)]
