"""Thelen (2003) curves as implemented by OpenSim's Thelen2003Muscle (OpenSim 4.x).

Source: OpenSim ``OpenSim/Actuators/Thelen2003Muscle.cpp`` (calcfal, calcfpe, calcfse,
calcdlceN, calcfvInv). Paper: Thelen DG (2003) J Biomech Eng 125:70-77.

Parameters used: ``KshapeActive, KshapePassive, FmaxMuscleStrain, FmaxTendonStrain, Af, Flen,
fv_linear_extrap_threshold``.

Force-velocity. OpenSim defines Thelen's curve through the fiber velocity as a function of the
active fiber force, ``calcdlceN(a, fal, a fal fV)``: with k = 0.25 + 0.75 a (Thelen's
activation-dependent v_max) and w = v~/k,

- concentric (0 < fV <= 1): w = (fV - 1)/(1 + fV/Af);
- eccentric (1 < fV < thr Flen): w = c (fV - 1)/(Flen - fV), c = (Flen - 1)/(2 + 2/Af);
- linear extrapolation with the slope at fV = 0 below and at fV = thr Flen above.

a f_L cancels out of these expressions, so the curve depends only on activation.
:func:`force_velocity_inverse` is this function (exactly OpenSim's calcdlceN).
:func:`force_velocity` is its exact inverse, written in closed form, clamped below at 0 as
OpenSim's calcfvInv (which finds the same root by Newton's method to 1e-6 in velocity and then
takes one more Newton step) returns ``max(0, fV)``. ``activation`` must already be clamped to
[minimum_activation, 1] by the caller, as OpenSim does.

Kernels. The fast paths (forward right-hand sides, the fused compliant derivative, the
closed-form MTU, the compliant static optimization) evaluate these curves many thousand times
per muscle set. :func:`constants` computes every per-muscle constant once
(:class:`ThelenConstants`); the value-only kernels below take those constants and are the
curves' single definition: the reference functions of this module (values and derivatives)
call them, and so does every fast path. :func:`activation_for_active_force` is the family's
closed-form inverse in activation (Thelen's f_V depends on activation through v_max).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

KTOE = 3.0
FTOE = 0.33


@dataclass(frozen=True)
class ThelenConstants:
    """Per-muscle constants of Thelen's curves, each an (nm,) array (or broadcastable).

    ``ka`` KshapeActive; ``kpe_e0`` KshapePassive / FmaxMuscleStrain; ``den_pe`` exp(KshapePassive)
    - 1; ``etoe`` the toe-region strain limit, ``klin`` the linear-region normalized stiffness;
    ``toe_scale`` = FTOE / (exp(KTOE) - 1) (the toe's force scale); force-velocity: ``af``,
    ``flen``, ``c`` = (Flen - 1)/(2 + 2/Af), ``f0`` = threshold * Flen (start of the eccentric
    extrapolation), ``w0`` its velocity, ``s_ecc`` = dw/df there, ``s_con`` = dw/df at f = 0."""
    ka: np.ndarray
    kpe_e0: np.ndarray
    den_pe: np.ndarray
    etoe: np.ndarray
    klin: np.ndarray
    toe_scale: float
    af: np.ndarray
    flen: np.ndarray
    c: np.ndarray
    f0: np.ndarray
    w0: np.ndarray
    s_ecc: np.ndarray
    s_con: np.ndarray


def constants(p) -> ThelenConstants:
    """The per-muscle constants of parameters ``p`` (MuscleParameters or any object with the
    Thelen attributes), computed once."""
    f = lambda name: np.asarray(getattr(p, name), dtype=float)  # noqa: E731
    e0 = f("FmaxTendonStrain")
    e3 = np.exp(3.0)
    etoe = 99.0 * e0 * e3 / (166.0 * e3 - 67.0)
    af, flen, thr = f("Af"), f("Flen"), f("fv_linear_extrap_threshold")
    c = (flen - 1.0) / (2.0 + 2.0 / af)
    f0 = thr * flen
    return ThelenConstants(
        ka=f("KshapeActive"), kpe_e0=f("KshapePassive") / f("FmaxMuscleStrain"),
        den_pe=np.expm1(f("KshapePassive")), etoe=etoe, klin=0.67 / (e0 - etoe),
        toe_scale=FTOE / (np.exp(KTOE) - 1.0), af=af, flen=flen, c=c, f0=f0,
        w0=c * (f0 - 1.0) / (flen - f0), s_ecc=c * (flen - 1.0) / (flen - f0) ** 2,
        s_con=1.0 + 1.0 / af)


def force_length_values(C: ThelenConstants, l):
    """(f_L, f_PE) at normalized fiber length ``l``: exp(-(l - 1)^2 / KshapeActive) and
    (exp(kPE (l - 1)/e0) - 1)/(exp(kPE) - 1) for l > 1, else 0."""
    d = np.asarray(l, dtype=float) - 1.0
    fl = np.exp(-d * d / C.ka)
    fpe = np.expm1(C.kpe_e0 * np.maximum(d, 0.0)) / C.den_pe
    return fl, fpe


def tendon_strain_of_force(C: ThelenConstants, f):
    """(strain l~T - 1, d strain / d f~T) at normalized tendon force ``f``: the toe's
    etoe/KTOE log(f/toe_scale + 1) up to FTOE, linear beyond; for f <= 0 the slack length and
    the right-hand derivative (the toe's slope at zero force)."""
    f = np.asarray(f, dtype=float)
    lin = f > FTOE
    fc = np.maximum(f, 0.0)
    x = np.where(lin, C.etoe + (f - FTOE) / C.klin, C.etoe / KTOE * np.log1p(fc / C.toe_scale))
    dx = np.where(lin, 1.0 / C.klin, C.etoe / (KTOE * (fc + C.toe_scale)))
    return x, dx


def velocity_of_force_velocity(C: ThelenConstants, f):
    """w = v~ / (0.25 + 0.75 a) for force-velocity multiplier ``f`` (OpenSim's calcdlceN without
    its activation factor): concentric, eccentric, linear extrapolation beyond [0, f0]."""
    f = np.asarray(f, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(f <= 0.0, -1.0 + C.s_con * f,
                        np.where(f <= 1.0, (f - 1.0) / (1.0 + f / C.af),
                                 np.where(f < C.f0, C.c * (f - 1.0) / (C.flen - f),
                                          C.w0 + C.s_ecc * (f - C.f0))))


def force_velocity_of_velocity(C: ThelenConstants, w):
    """The force-velocity multiplier at w = v~ / (0.25 + 0.75 a): the exact inverse of
    :func:`velocity_of_force_velocity`, 0 at and below w = -1."""
    w = np.asarray(w, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.where(w <= -1.0, 0.0,
                        np.where(w <= 0.0, C.af * (1.0 + w) / (C.af - w),
                                 np.where(w < C.w0, (w * C.flen + C.c) / (C.c + w),
                                          C.f0 + (w - C.w0) / C.s_ecc)))


def _positive_root(A2, B, Cq):
    """The positive root of A2 a^2 + B a + Cq (A2 > 0, Cq < 0), without cancellation."""
    q = -0.5 * (B + np.copysign(np.sqrt(np.maximum(B * B - 4.0 * A2 * Cq, 0.0)), B))
    with np.errstate(divide="ignore", invalid="ignore"):
        return np.maximum(q / A2, Cq / q)


def activation_for_active_force(C: ThelenConstants, T, vn):
    """The activation a at which a f_V(vn, a) = T (T > 0 the required active force over f_L,
    ``vn`` the normalized fiber velocity): f_V(v~, a) = FV(v~ / (0.25 + 0.75 a)) is a quadratic
    in a on each branch of FV (concentric, eccentric, linear eccentric extrapolation), solved in
    closed form. No clamp: the caller applies [minimum_activation, 1]."""
    T = np.asarray(T, dtype=float)
    vn = np.asarray(vn, dtype=float)
    af, c = C.af, C.c
    g = C.f0 - C.w0 / C.s_ecc
    con = _positive_root(0.75 * af, af * (0.25 + vn - 0.75 * T), T * (vn - 0.25 * af))
    ecc = _positive_root(0.75 * c, vn * C.flen + 0.25 * c - 0.75 * c * T, -T * (0.25 * c + vn))
    ext = _positive_root(0.75 * g, 0.25 * g + vn / C.s_ecc - 0.75 * T, -0.25 * T)
    ecc = np.where(vn < C.w0 * (0.25 + 0.75 * ecc), ecc, ext)
    return np.where(vn <= 0.0, con, ecc)


# ------------------------------------------------------------------ reference functions
def active_force_length(l, p):
    """f_L = exp(-(l~M - 1)^2 / KshapeActive), and its derivative."""
    C = constants(p)
    fl, _ = force_length_values(C, l)
    return fl, -2.0 * (np.asarray(l, dtype=float) - 1.0) / C.ka * fl


def passive_force_length(l, p):
    """f_PE = (exp(kPE (l~M - 1)/e0) - 1)/(exp(kPE) - 1) for l~M > 1, else 0, and its derivative."""
    C = constants(p)
    _, fpe = force_length_values(C, l)
    d = np.asarray(l, dtype=float) - 1.0
    return fpe, np.where(d > 0.0, C.kpe_e0 * (fpe + 1.0 / C.den_pe), 0.0)


def tendon_force_length(l, p):
    """Exponential toe up to strain etoe = 99 e0 e^3/(166 e^3 - 67), linear beyond, 0 when slack."""
    C = constants(p)
    x = np.asarray(l, dtype=float) - 1.0
    a = C.toe_scale
    toe = a * np.expm1(KTOE * x / C.etoe)
    dtoe = a * KTOE / C.etoe * np.exp(KTOE * x / C.etoe)
    lin = C.klin * (x - C.etoe) + FTOE
    f = np.where(x > C.etoe, lin, np.where(x > 0.0, toe, 0.0))
    df = np.where(x > C.etoe, C.klin + 0 * x, np.where(x > 0.0, dtoe, 0.0))
    return f, df


def tendon_force_length_inverse(f, p):
    """Tendon length for a tendon force; slack length for f_T <= 0. The derivative at f_T <= 0
    is the right-hand one (1/slope of the toe at zero strain)."""
    x, dx = tendon_strain_of_force(constants(p), f)
    return 1.0 + x, dx


def force_velocity_inverse(f, p, activation=1.0):
    """Normalized fiber velocity for a force-velocity multiplier (OpenSim calcdlceN / (a fL))."""
    C = constants(p)
    f = np.asarray(f, dtype=float)
    k = 0.25 + 0.75 * np.asarray(activation, dtype=float)
    with np.errstate(divide="ignore", invalid="ignore"):
        dw = np.where(f <= 0.0, C.s_con + 0 * f,
                      np.where(f <= 1.0, C.s_con / (1.0 + f / C.af) ** 2,
                               np.where(f < C.f0, C.c * (C.flen - 1.0) / (C.flen - f) ** 2, C.s_ecc + 0 * f)))
    return k * velocity_of_force_velocity(C, f), k * dw


def force_velocity(v, p, activation=1.0):
    """Force-velocity multiplier for a normalized fiber velocity: the exact inverse of
    :func:`force_velocity_inverse`, clamped at 0 (OpenSim calcfvInv)."""
    C = constants(p)
    k = 0.25 + 0.75 * np.asarray(activation, dtype=float)
    w = np.asarray(v, dtype=float) / k
    with np.errstate(divide="ignore", invalid="ignore"):
        df = np.where(w <= -1.0, 0.0,
                      np.where(w <= 0.0, C.af * (C.af + 1.0) / (C.af - w) ** 2,
                               np.where(w < C.w0, C.c * (C.flen - 1.0) / (C.c + w) ** 2, 1.0 / C.s_ecc + 0 * w)))
    return force_velocity_of_velocity(C, w), df / k
