"""The curves of the project's thesis seed (Zajac 1989-style dimensionless Hill muscle).

No per-muscle parameters beyond the normalizations (l_opt, l_s, v_max); every constant is the
seed's. Where the seed's formulas needed a decision, it is stated here.

Tendon (seed, inverse form, F~ = F_T/F0):
    l~T = 1 + ln(F~/0.10377 + 1)/91            for 0 <= F~ <= 0.3086,
    l~T = 1 + (F~ + 0.26029)/37.526            above.
    The two published branches do not meet exactly: at F~ = 0.3086 the exponential branch
    gives a strain 2.1e-6 larger than the linear one (the linear branch is the exponential's
    tangent at F~ = 37.526/91 - 0.10377 = 0.30860, so only the offset 0.26029 is off, by 8e-5,
    within the rounding of the 5-digit constants). Decision: keep the switch at 0.3086 and the
    slope 1/37.526, and take the linear branch's offset from the exponential branch's end point
    (offset 0.2603698...), so the curve is continuous with a continuous slope (to 1e-5) and the
    forward curve is its exact inverse. A slack tendon (strain <= 0) carries no force.

Passive fiber (seed): F_PE = 8 F0/l0^3 (l - l0)^3 for l0 < l <= 1.63 l0, 2 F0 beyond, 0 below.
    8 (0.63)^3 = 2.0004, so the cubic is stopped where it reaches 2 exactly,
    l~ = 1 + 4^(-1/3) = 1.629961 (1.63 is its rounding), which makes the curve continuous.

Active force-length (seed): f_L = exp(-z^4 - z^2/4), z = 9/4 (l~ - 19/20) (peak 1 at 0.95).

Force-velocity (seed, inverse form): v = -v0 (0.18 log f_V + 0.04), "Anderson 2007".
    Decision: natural logarithm, and the seed's v positive in shortening, so in OpenSim's sign
    convention (lengthening positive) v~ = v/v_max = 0.18 ln f_V + 0.04. Why: with ln, the
    fiber reaches -v_max (maximum shortening speed) at f_V = exp(-1.04/0.18) = 0.0031, i.e. at
    nearly zero force as in Hill's relation, and f_V = 0.5 at v~ = -0.085, f_V = 0.1 at -0.37;
    with log10 the fiber would reach only -0.32 v_max at f_V = 0.01 and -v_max at f_V ~ 2e-6,
    far from any measured force-velocity curve. With either logarithm v~(f_V = 1) = 0.04 v_max
    (the seed's curve is isometric at f_V = exp(-0.04/0.18) = 0.80, which is a property of the
    seed's constants, not of the logarithm chosen). Forward: f_V = exp((v~ - 0.04)/0.18).
    Guards (seed): callers evaluating f_V = F_CE/(a f_L) use f_L >= 0.1 (``FL_GUARD``); the
    inverse takes f_V >= exp(-1.04/0.18) (``FV_MIN``), i.e. it returns at most maximum
    shortening speed when the demanded force is at or below zero.
"""
from __future__ import annotations

import math

import numpy as np

# tendon
T_A = 0.10377
T_B = 91.0
T_FSWITCH = 0.3086
T_KLIN = 37.526
T_STRAIN_SWITCH = math.log(T_FSWITCH / T_A + 1.0) / T_B
T_OFFSET = T_KLIN * T_STRAIN_SWITCH - T_FSWITCH   # 0.26037 (seed: 0.26029), see module doc
# passive
PE_GAIN = 8.0
PE_MAX = 2.0
PE_END = 1.0 + (PE_MAX / PE_GAIN) ** (1.0 / 3.0)   # 1.629961
# force-velocity
FV_SCALE = 0.18
FV_OFFSET = 0.04
FV_MIN = math.exp((-1.0 - FV_OFFSET) / FV_SCALE)    # f_V at v~ = -1
FL_GUARD = 0.1


def _nm_shape(x, p):
    return np.broadcast_shapes(np.shape(x), np.shape(p.max_contraction_velocity))


def active_force_length(l, p):
    """f_L = exp(-z^4 - z^2/4), z = 9/4 (l~M - 19/20)."""
    l = np.broadcast_to(np.asarray(l, dtype=float), _nm_shape(l, p))
    z = 2.25 * (l - 0.95)
    f = np.exp(-z ** 4 - 0.25 * z ** 2)
    return f, f * (-4.0 * z ** 3 - 0.5 * z) * 2.25


def passive_force_length(l, p):
    """f_PE = 8 (l~M - 1)^3 on (1, 1.629961], 2 beyond, 0 below."""
    l = np.broadcast_to(np.asarray(l, dtype=float), _nm_shape(l, p))
    d = l - 1.0
    on = (l > 1.0) & (l <= PE_END)
    f = np.where(l > PE_END, PE_MAX, np.where(on, PE_GAIN * d ** 3, 0.0))
    df = np.where(on, 3.0 * PE_GAIN * d ** 2, 0.0)
    return f, df


def force_velocity(v, p, activation=1.0):
    """f_V = exp((v~ - 0.04)/0.18) (inverse of the seed's logarithmic curve)."""
    v = np.broadcast_to(np.asarray(v, dtype=float), _nm_shape(v, p))
    f = np.exp((v - FV_OFFSET) / FV_SCALE)
    return f, f / FV_SCALE


def force_velocity_inverse(f, p, activation=1.0):
    """v~ = 0.18 ln(max(f_V, FV_MIN)) + 0.04; derivative 0 where the floor applies."""
    f = np.broadcast_to(np.asarray(f, dtype=float), _nm_shape(f, p))
    fc = np.maximum(f, FV_MIN)
    return FV_SCALE * np.log(fc) + FV_OFFSET, np.where(f > FV_MIN, FV_SCALE / fc, 0.0)


def tendon_force_length(l, p):
    """F~ = 0.10377 (exp(91 e) - 1) up to the switch strain, linear (slope 37.526) beyond."""
    e = np.broadcast_to(np.asarray(l, dtype=float), _nm_shape(l, p)) - 1.0
    ex = np.exp(T_B * np.minimum(e, T_STRAIN_SWITCH))
    expo = T_A * (ex - 1.0)
    lin = T_FSWITCH + T_KLIN * (e - T_STRAIN_SWITCH)
    f = np.where(e > T_STRAIN_SWITCH, lin, np.where(e > 0.0, expo, 0.0))
    df = np.where(e > T_STRAIN_SWITCH, T_KLIN, np.where(e > 0.0, T_A * T_B * ex, 0.0))
    return f, df


def tendon_force_length_inverse(f, p):
    """The seed's inverse: l~T = 1 + ln(F~/0.10377 + 1)/91 up to 0.3086, linear beyond.
    Slack length for F~ <= 0 (right-hand derivative there)."""
    f = np.broadcast_to(np.asarray(f, dtype=float), _nm_shape(f, p))
    fc = np.maximum(f, 0.0)
    e_exp = np.log(fc / T_A + 1.0) / T_B
    e_lin = (f + T_OFFSET) / T_KLIN
    lin = f > T_FSWITCH
    return 1.0 + np.where(lin, e_lin, e_exp), np.where(lin, 1.0 / T_KLIN, 1.0 / (T_B * (fc + T_A)))
