"""EMG-driven muscle forces and joint moments (CEINMS's "open loop" mode), and its calibration.

From measured EMG to joint moments, with nothing optimized per frame:

    u_i(t) = clip(g_c e_c(t), 0, 1)       excitation of muscle i from its channel c's normalised
                                          envelope e_c and the channel's gain g_c
    da_i/dt                               the muscle's own activation dynamics
    F_i(t)                                the MTU along the trial's lengths l_MT(t), with the chosen
                                          tendon ('rigid', 'compliant' or 'fully-activated', integrated
                                          along the trial by :func:`biomech.muscle.simulate.simulate_mtu`)
    tau_j(t) = sum_i r_ij(t) F_i(t)       generalized forces on the free coordinates (coupler-dependent
                                          coordinates folded into their independent one, as in static
                                          optimization), r = -dl/dq

and compared with the inverse-dynamics moments of the same frames. Muscles without EMG produce no
force (they are not in the model of this mode). :func:`calibrate_gains` fits the per-channel gains
(bounded, default [0.2, 5]) to the inverse-dynamics moments of one window by least squares
(``scipy.optimize.least_squares``); the gains are then applied to another window, as CEINMS
calibrates on some trials and runs on others. MTU parameters are not calibrated.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.optimize import least_squares

from biomech.errors import DataError
from biomech.inverse.so_frames import coordinate_reduction, free_coordinates
from biomech.muscle.activation import integrate_activation
from biomech.muscle.rigid_tendon_forces import (rigid_tendon_active_force_at_full_activation,
                                                rigid_tendon_passive_force)
from biomech.muscle.simulate import simulate_mtu
from biomech.muscle.tendon import clamp_activation

#: longest Runge-Kutta step (s) of the rigid-tendon pass's activation dynamics: the fastest
#: activation time constant is 10 ms x (0.5 + 1.5 a), 5 ms at rest
ACTIVATION_STEP = 1e-3

__all__ = ["EMGDrivenResult", "MomentAgreement", "emg_driven", "calibrate_gains", "moment_agreement"]


@dataclass(frozen=True)
class MomentAgreement:
    """Per coordinate: ``rms`` (N m) of (EMG-driven - inverse dynamics), ``explained`` the share of
    the inverse-dynamics moment explained, 1 - sum (tau_emg - tau_id)^2 / sum tau_id^2 (1: exact,
    0: no better than zero moment, negative: worse), ``peak_id`` (N m) the largest |tau_id|."""

    coordinate: str
    rms: float
    explained: float
    peak_id: float


@dataclass(frozen=True)
class EMGDrivenResult:
    """EMG-driven run over ``time`` (n,) s: ``muscle_names`` (k mapped muscles), ``excitation``,
    ``activation`` (n, k), ``muscle_force`` (n, k) N, ``coord_names`` (the free coordinates),
    ``moments`` (n, nfree) N m and ``id_moments`` (n, nfree) N m on them, ``gains`` (channel -> gain),
    ``tendon``, ``spanned`` (the free coordinates some mapped muscle spans)."""

    time: np.ndarray
    muscle_names: list
    excitation: np.ndarray
    activation: np.ndarray
    muscle_force: np.ndarray
    coord_names: list
    moments: np.ndarray
    id_moments: np.ndarray
    gains: dict
    tendon: str
    spanned: list

    def agreement(self, coordinates=None) -> list:
        """:class:`MomentAgreement` per coordinate (default: every coordinate a mapped muscle spans)."""
        return moment_agreement(self.coord_names, self.moments, self.id_moments,
                                self.spanned if coordinates is None else coordinates)


def moment_agreement(coord_names, moments, id_moments, coordinates=None) -> list:
    """:class:`MomentAgreement` of ``moments`` against ``id_moments`` (n, ncoord) per coordinate."""
    names = list(coord_names)
    chosen = names if coordinates is None else list(coordinates)
    out = []
    for c in chosen:
        if c not in names:
            raise DataError(f"no coordinate {c!r} among {', '.join(names)}")
        j = names.index(c)
        d = moments[:, j] - id_moments[:, j]
        ss = float(id_moments[:, j] @ id_moments[:, j])
        out.append(MomentAgreement(c, float(np.sqrt(np.mean(d ** 2))),
                                   1.0 - float(d @ d) / ss if ss > 0 else float("nan"),
                                   float(np.abs(id_moments[:, j]).max())))
    return out


@dataclass(frozen=True)
class _Driven:
    """What the EMG-driven forward pass needs, prepared once (frames, geometry, mapping)."""

    time: np.ndarray
    params: object          # MuscleParameters of the mapped muscles
    muscles: np.ndarray     # their indices in the model
    channel_of: np.ndarray  # (k,) index into `channels` for each mapped muscle
    channels: list
    envelopes: np.ndarray   # (n, n_channels) normalised envelopes at the frames
    lengths: np.ndarray     # (n, k) m
    active: np.ndarray      # (n, k) N, rigid-tendon active force at full activation
    passive: np.ndarray     # (n, k) N, rigid-tendon passive force
    arms: np.ndarray        # (n, k, nfree) moment arms on the free coordinates
    id_free: np.ndarray     # (n, nfree) inverse-dynamics moments on the free coordinates
    coord_names: list
    spanned: list           # free coordinates some mapped muscle spans


def prepare_driven(model, frames, envelopes, channels, resolved: dict) -> _Driven:
    """Collect the mapped muscles' lengths and moment arms and the ID moments of ``frames``
    (a :class:`biomech.inverse.so_frames.Frames`) on the free coordinates."""
    kin, geo, tau = frames.kinematics, frames.geometry, frames.tau
    pairs = [(i, list(channels).index(ch)) for ch, idx in resolved.items() for i in idx]
    if not pairs:
        raise DataError("the EMG map resolves to no muscle")
    muscles = np.array([i for i, _ in pairs])
    if np.unique(muscles).size != muscles.size:
        raise DataError("a muscle is mapped to two EMG channels; map each muscle once")
    free = free_coordinates(model)
    if model.couplers:
        phi = coordinate_reduction(model, kin.q, free)
        arms = np.einsum("nmq,nqf->nmf", geo.moment_arms[:, muscles, :], phi)
        id_free = np.einsum("nq,nqf->nf", tau, phi)
    else:
        arms = geo.moment_arms[:, muscles][:, :, free]
        id_free = tau[:, free]
    names = [model.coord_names[j] for j in free]
    spanned = [c for j, c in enumerate(names) if np.abs(arms[:, :, j]).max() > 1e-4]
    p = model.muscles.params.select(list(muscles))
    lengths, speeds = geo.lengths[:, muscles], geo.speeds[:, muscles]
    return _Driven(kin.time, p, muscles, np.array([c for _, c in pairs]), list(channels),
                   np.asarray(envelopes, float), lengths,
                   rigid_tendon_active_force_at_full_activation(p, lengths, speeds),
                   rigid_tendon_passive_force(p, lengths, speeds), arms, id_free, names, spanned)


def _run(d: _Driven, gains: np.ndarray, tendon: str):
    """(activation, muscle force (n, k) N, excitation, generalized forces (n, nfree) N m)."""
    u = np.clip(d.envelopes[:, d.channel_of] * gains[d.channel_of][None, :], 0.0, 1.0)
    if tendon == "rigid":  # force linear in activation: no tendon state to integrate
        sub = max(int(np.ceil(np.diff(d.time).max() / ACTIVATION_STEP - 1e-9)), 1)
        a = clamp_activation(d.params, integrate_activation(d.params, d.time, u, substeps=sub))
        force = a * d.active + d.passive
    else:
        sim = simulate_mtu(d.params, d.lengths, u, d.time, tendon=tendon,
                           max_step=float(np.median(np.diff(d.time))))
        a, force = sim.activation, sim.tendon_force
    return a, force, u, np.einsum("nkf,nk->nf", d.arms, force)


def emg_driven(model, frames, envelopes, channels, resolved: dict, *, gains=None, tendon: str = "rigid",
               names_of_muscles=None) -> EMGDrivenResult:
    """The EMG-driven forward pass over ``frames`` (module docstring).

    Args:
        model: the Model.
        frames: :class:`~biomech.inverse.so_frames.Frames` of the trial (kinematics,
            ID moments, geometry), e.g. from ``prepare_frames``.
        envelopes: (n, n_channels) normalised envelopes at the frames' times.
        channels: their channel names.
        resolved: channel -> muscle indices (:meth:`biomech.io.emg.EMGMap.resolve`).
        gains: channel -> gain (default 1 for every channel).
        tendon: 'rigid', 'compliant' or 'fully-activated'.
    """
    d = prepare_driven(model, frames, envelopes, channels, resolved)
    g = _gain_vector(d, gains)
    if tendon not in ("rigid", "compliant", "fully-activated"):
        raise DataError(f"tendon={tendon!r}: expected 'rigid', 'compliant' or 'fully-activated'")
    a, force, u, tau = _run(d, g, tendon)
    names = list(names_of_muscles or model.muscles.names)
    return EMGDrivenResult(d.time, [names[i] for i in d.muscles], u, a, force,
                           d.coord_names, tau, d.id_free, {c: float(x) for c, x in zip(d.channels, g)}, tendon,
                           list(d.spanned))


def _gain_vector(d: _Driven, gains) -> np.ndarray:
    g = np.ones(len(d.channels))
    for c, x in (gains or {}).items():
        if c not in d.channels:
            raise DataError(f"gain for unknown EMG channel {c!r} (channels: {', '.join(d.channels)})")
        if not (np.isfinite(x) and x > 0):
            raise DataError(f"gain of channel {c!r} is {x!r}, expected a positive number")
        g[d.channels.index(c)] = float(x)
    return g


def calibrate_gains(model, frames, envelopes, channels, resolved: dict, *, tendon: str = "rigid",
                    bounds=(0.2, 5.0), coordinates=None) -> dict:
    """Per-channel gains that bring the EMG-driven moments closest (least squares) to the ID
    moments of ``frames`` on ``coordinates`` (default: the free coordinates the mapped muscles
    span), each coordinate's residual scaled by its peak |ID moment| so that every joint counts.
    Returns channel -> gain within ``bounds``."""
    d = prepare_driven(model, frames, envelopes, channels, resolved)
    used = [c for c in d.channels if c in resolved]
    cols = [d.coord_names.index(c) for c in (coordinates or d.spanned)]
    if not cols:
        raise DataError("calibration: the mapped muscles span no free coordinate")
    scale = np.maximum(np.abs(d.id_free[:, cols]).max(axis=0), 1.0)
    lo, hi = bounds
    if not (0 < lo < hi and np.isfinite(hi)):
        raise DataError(f"calibration bounds {bounds!r}: expected 0 < low < high")
    pos = [d.channels.index(c) for c in used]

    def residuals(x):
        g = np.ones(len(d.channels))
        g[pos] = x
        tau = _run(d, g, tendon)[3]
        return ((tau[:, cols] - d.id_free[:, cols]) / scale).ravel()

    fit = least_squares(residuals, np.ones(len(pos)), bounds=(lo, hi), diff_step=1e-3, xtol=1e-4, ftol=1e-6,
                        max_nfev=60 * (len(pos) + 1))
    return {c: float(x) for c, x in zip(used, fit.x)}
