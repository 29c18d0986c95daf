"""Measured EMG against the model's activations: correlation, RMS difference, on/off timing.

Per mapped (channel, muscle) pair, over the frames compared (e.g. one gait cycle):

* ``correlation``: Pearson's r between the normalised envelope and the activation;
* ``rms``: RMS of (activation - normalised envelope), both dimensionless in [0, 1];
* ``timing_agreement``: the fraction of frames where both are on or both are off, each signal on
  where it exceeds ``threshold`` times its own peak over the compared frames (the same rule for
  both, so a muscle that the optimizer switches on at 0.05 and the EMG at 0.5 are compared by
  their timing, not their amplitude), after dropping on-periods and filling off-gaps shorter than
  ``min_duration`` s.
"""
from __future__ import annotations

from dataclasses import dataclass
import numpy as np

from biomech.emg.processing import onsets
from biomech.errors import DataError

__all__ = ["EMGAgreement", "EMGComparison", "compare_emg", "excitation_targets"]


@dataclass(frozen=True)
class EMGAgreement:
    """One (channel, muscle) pair: ``correlation`` (Pearson r, NaN when either signal is constant),
    ``rms`` (RMS difference, dimensionless), ``timing_agreement`` (fraction of frames, 0-1),
    ``emg_on`` and ``activation_on`` (fraction of frames on), ``n_frames`` compared."""

    channel: str
    muscle: str
    correlation: float
    rms: float
    timing_agreement: float
    emg_on: float
    activation_on: float
    n_frames: int


@dataclass(frozen=True)
class EMGComparison:
    """The agreements of one formulation (``label``) over ``time`` (n,) s."""

    label: str
    time: np.ndarray
    rows: tuple

    def mean(self, field: str) -> float:
        """Mean of one agreement field over the pairs (NaN ignored)."""
        vals = np.array([getattr(r, field) for r in self.rows], float)
        return float(np.nanmean(vals)) if vals.size and np.isfinite(vals).any() else float("nan")

    def csv_lines(self, header: bool = True) -> list:
        """One line per pair: formulation, channel, muscle, correlation, rms, timing_agreement, emg_on,
        activation_on (after a header line when ``header``)."""
        lines = [CSV_HEADER] if header else []
        for r in self.rows:
            lines.append(f"{self.label},{r.channel},{r.muscle},{r.correlation:.6g},{r.rms:.6g},"
                         f"{r.timing_agreement:.6g},{r.emg_on:.6g},{r.activation_on:.6g},{r.n_frames}")
        return lines


CSV_HEADER = "formulation,channel,muscle,correlation,rms,timing_agreement,emg_on,activation_on,n_frames"


def _pearson(x: np.ndarray, y: np.ndarray) -> float:
    x = x - x.mean()
    y = y - y.mean()
    den = np.sqrt((x @ x) * (y @ y))
    return float(x @ y / den) if den > 0 else float("nan")


def compare_emg(label: str, time, envelopes, channels, resolved: dict, activation, muscle_names, *,
                threshold: float = 0.1, min_duration: float = 0.03, valid=None) -> EMGComparison:
    """Agreement of normalised EMG envelopes with activations at the same frames.

    Args:
        label: the formulation's name (e.g. 'rigid').
        time: (n,) frame times in s.
        envelopes: (n, n_channels) normalised envelopes at the frames (see
            :meth:`biomech.emg.processing.ProcessedEMG.at`).
        channels: the n_channels channel names (columns of ``envelopes``).
        resolved: channel -> muscle indices (:meth:`biomech.io.emg.EMGMap.resolve`).
        activation: (n, nm) activations at the frames.
        muscle_names: the nm muscle names.
        threshold, min_duration: the on/off rule (module docstring).
        valid: (n,) bool, the frames to compare (e.g. the frames a solver did not flag); the on/off
            rule is applied over all frames first, so a gap does not create on/off transitions.
    """
    time = np.asarray(time, float)
    env = np.asarray(envelopes, float)
    act = np.asarray(activation, float)
    if env.shape[0] != time.size or act.shape[0] != time.size:
        raise DataError(f"compare_emg: {time.size} frames, but envelopes have {env.shape[0]} rows and "
                        f"activations {act.shape[0]}")
    keep = np.ones(time.size, bool) if valid is None else np.asarray(valid, bool)
    if not np.all(np.isfinite(act[keep])):
        raise DataError(f"compare_emg ({label}): the activations have non-finite values (failed frames); "
                        "compare only frames that were solved (valid=)")
    if keep.sum() < 2:
        raise DataError(f"compare_emg ({label}): fewer than 2 frames to compare")
    act = np.where(keep[:, None], act, 0.0)
    rows = []
    for ch, idx in resolved.items():
        if ch not in channels:
            raise DataError(f"compare_emg: channel {ch!r} is mapped but not in the EMG ({', '.join(channels)})")
        e = env[:, list(channels).index(ch)]
        on_e = onsets(e, time, threshold, min_duration, reference=e[keep].max())[:, 0][keep]
        for i in idx:
            a = act[:, i]
            peak = a[keep].max()
            on_a = onsets(a, time, threshold, min_duration, reference=peak)[:, 0][keep] if peak > 0 \
                else np.zeros(int(keep.sum()), bool)
            ek, ak = e[keep], a[keep]
            rows.append(EMGAgreement(ch, muscle_names[i], _pearson(ek, ak), float(np.sqrt(np.mean((ak - ek) ** 2))),
                                     float(np.mean(on_e == on_a)), float(on_e.mean()), float(on_a.mean()),
                                     int(keep.sum())))
    return EMGComparison(label, time, tuple(rows))


def excitation_targets(envelopes, channels, resolved: dict, n_muscles: int) -> np.ndarray:
    """(n, nm) target excitations for the mapped muscles (a channel's envelope for each of its
    muscles, clipped to [0, 1]), NaN for muscles without EMG."""
    env = np.asarray(envelopes, float)
    out = np.full((env.shape[0], n_muscles), np.nan)
    for ch, idx in resolved.items():
        out[:, idx] = np.clip(env[:, list(channels).index(ch)], 0.0, 1.0)[:, None]
    return out
