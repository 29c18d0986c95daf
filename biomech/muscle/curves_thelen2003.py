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
"""
from __future__ import annotations

import numpy as np

KTOE = 3.0
FTOE = 0.33


def active_force_length(l, p):
    """f_L = exp(-(l~M - 1)^2 / KshapeActive)."""
    k = np.asarray(p.KshapeActive, dtype=float)
    d = np.asarray(l, dtype=float) - 1.0
    f = np.exp(-d * d / k)
    return f, -2.0 * d / k * f


def passive_force_length(l, p):
    """f_PE = (exp(kPE (l~M - 1)/e0) - 1)/(exp(kPE) - 1) for l~M > 1, else 0."""
    kpe = np.asarray(p.KshapePassive, dtype=float)
    e0 = np.asarray(p.FmaxMuscleStrain, dtype=float)
    l = np.asarray(l, dtype=float)
    ex = np.exp(kpe * (l - 1.0) / e0)
    den = np.exp(kpe) - 1.0
    on = l > 1.0
    return np.where(on, (ex - 1.0) / den, 0.0), np.where(on, kpe / e0 * ex / den, 0.0)


def _tendon_constants(p):
    e0 = np.asarray(p.FmaxTendonStrain, dtype=float)
    e3 = np.exp(3.0)
    etoe = 99.0 * e0 * e3 / (166.0 * e3 - 67.0)
    klin = 0.67 / (e0 - etoe)
    return etoe, klin


def tendon_force_length(l, p):
    """Exponential toe up to strain etoe = 99 e0 e^3/(166 e^3 - 67), linear beyond, 0 when slack."""
    etoe, klin = _tendon_constants(p)
    x = np.asarray(l, dtype=float) - 1.0
    a = FTOE / (np.exp(KTOE) - 1.0)
    toe = a * (np.exp(KTOE * x / etoe) - 1.0)
    dtoe = a * KTOE / etoe * np.exp(KTOE * x / etoe)
    lin = klin * (x - etoe) + FTOE
    f = np.where(x > etoe, lin, np.where(x > 0.0, toe, 0.0))
    df = np.where(x > etoe, klin + 0 * x, np.where(x > 0.0, dtoe, 0.0))
    return f, df


def tendon_force_length_inverse(f, p):
    """Tendon length for a tendon force; slack length for f_T <= 0. The derivative at f_T <= 0
    is the right-hand one (1/slope of the toe at zero strain)."""
    etoe, klin = _tendon_constants(p)
    f = np.asarray(f, dtype=float)
    a = FTOE / (np.exp(KTOE) - 1.0)
    fc = np.maximum(f, 0.0)
    x_toe = etoe / KTOE * np.log(fc / a + 1.0)
    dx_toe = etoe / (KTOE * (fc + a))
    x_lin = etoe + (f - FTOE) / klin
    x = np.where(f > FTOE, x_lin, x_toe)
    dx = np.where(f > FTOE, 1.0 / klin + 0 * f, dx_toe)
    return 1.0 + x, dx


def _fv_constants(p):
    af = np.asarray(p.Af, dtype=float)
    flen = np.asarray(p.Flen, dtype=float)
    thr = np.asarray(p.fv_linear_extrap_threshold, dtype=float)
    c = (flen - 1.0) / (2.0 + 2.0 / af)
    f0 = thr * flen                            # start of the eccentric extrapolation
    w0 = c * (f0 - 1.0) / (flen - f0)
    s_ecc = c * (flen - 1.0) / (flen - f0) ** 2  # dw/df at f0
    s_con = 1.0 + 1.0 / af                       # dw/df at f = 0
    return af, flen, c, f0, w0, s_ecc, s_con


def _k(activation):
    return 0.25 + 0.75 * np.asarray(activation, dtype=float)


def force_velocity_inverse(f, p, activation=1.0):
    """Normalized fiber velocity for a force-velocity multiplier (OpenSim calcdlceN / (a fL))."""
    af, flen, c, f0, w0, s_ecc, s_con = _fv_constants(p)
    f = np.asarray(f, dtype=float)
    k = _k(activation)
    w_ext_c = -1.0 + s_con * f
    denom_c = 1.0 + f / af
    w_con = (f - 1.0) / denom_c
    dw_con = s_con / denom_c ** 2
    with np.errstate(divide="ignore", invalid="ignore"):
        w_ecc = c * (f - 1.0) / (flen - f)
        dw_ecc = c * (flen - 1.0) / (flen - f) ** 2
    w_ext_e = w0 + s_ecc * (f - f0)
    w = np.where(f <= 0.0, w_ext_c,
                 np.where(f <= 1.0, w_con, np.where(f < f0, w_ecc, w_ext_e)))
    dw = np.where(f <= 0.0, s_con + 0 * f,
                  np.where(f <= 1.0, dw_con, np.where(f < f0, dw_ecc, s_ecc + 0 * f)))
    return k * w, k * dw


def force_velocity(v, p, activation=1.0):
    """Force-velocity multiplier for a normalized fiber velocity: the exact inverse of
    :func:`force_velocity_inverse`, clamped at 0 (OpenSim calcfvInv)."""
    af, flen, c, f0, w0, s_ecc, s_con = _fv_constants(p)
    k = _k(activation)
    w = np.asarray(v, dtype=float) / k
    with np.errstate(divide="ignore", invalid="ignore"):
        f_con = af * (1.0 + w) / (af - w)
        df_con = af * (af + 1.0) / (af - w) ** 2
        f_ecc = (w * flen + c) / (c + w)
        df_ecc = c * (flen - 1.0) / (c + w) ** 2
    f_ext_e = f0 + (w - w0) / s_ecc
    f = np.where(w <= -1.0, 0.0,
                 np.where(w <= 0.0, f_con, np.where(w < w0, f_ecc, f_ext_e)))
    df = np.where(w <= -1.0, 0.0,
                  np.where(w <= 0.0, df_con, np.where(w < w0, df_ecc, 1.0 / s_ecc + 0 * w)))
    return f, df / k
