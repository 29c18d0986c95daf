"""De Groote et al. (2016) curves as implemented by OpenSim's DeGrooteFregly2016Muscle.

Source: OpenSim 4.6 ``OpenSim/Actuators/DeGrooteFregly2016Muscle.h``; paper: De Groote F,
Kinney AL, Rao AV, Fregly BJ (2016) Ann Biomed Eng 44(10):2922-2936.
Constants are OpenSim's (b11 and d1, d4 re-solved so that f_L(1) = 1, f_V(-1) = 0, f_V(0) = 1).

Parameters used (arrays of shape (nm,)): ``active_force_width_scale``,
``passive_fiber_strain_at_one_norm_force``, ``tendon_strain_at_one_norm_force``,
``ignore_passive_fiber_force``. See :mod:`biomech.muscle.curves` for the signatures.
"""
from __future__ import annotations

import numpy as np

# active force-length: three Gaussian-like terms (b1, b2, b3, b4)
B = np.array([
    [0.8150671134243542, 1.055033428970575, 0.162384573599574, 0.063303448465465],
    [0.433004984392647, 0.716775413397760, -0.029947116970696, 0.200356847296188],
    [0.1, 1.0, 0.353553390593274, 0.0],
])
# force-velocity
D1, D2, D3, D4 = -0.3211346127989808, -8.149, -0.374, 0.8825327733249912
# tendon
C1, C2, C3 = 0.2, 1.0, 0.2
# passive
KPE = 4.0
MIN_NORM_FIBER_LENGTH = 0.2  # passive curve offset point (OpenSim m_minNormFiberLength)


def active_force_length(l, p):
    """f_L(l~M) = sum_i b1 exp(-(x - b2)^2 / (2 (b3 + b4 x)^2)), x = (l~M - 1)/s + 1."""
    s = np.asarray(p.active_force_width_scale, dtype=float)
    l = np.asarray(l, dtype=float)
    x = (l - 1.0) / s + 1.0
    f = np.zeros(np.broadcast(x, s).shape)
    df = np.zeros_like(f)
    for b1, b2, b3, b4 in B:
        den = b3 + b4 * x
        g = b1 * np.exp(-0.5 * (x - b2) ** 2 / den ** 2)
        f = f + g
        df = df + g * (b2 - x) * (b3 + b2 * b4) / den ** 3
    return f, df / s


def _kt(p):
    e0 = np.asarray(p.tendon_strain_at_one_norm_force, dtype=float)
    return np.log((1.0 + C3) / C1) / (1.0 + e0 - C2)


def passive_force_length(l, p):
    """f_PE = (exp(kPE (l~M - 1)/e0) - off) / (exp(kPE) - off), off = exp(kPE (0.2 - 1)/e0);
    zero where ``ignore_passive_fiber_force``."""
    e0 = np.asarray(p.passive_fiber_strain_at_one_norm_force, dtype=float)
    l = np.asarray(l, dtype=float)
    off = np.exp(KPE * (MIN_NORM_FIBER_LENGTH - 1.0) / e0)
    den = np.exp(KPE) - off
    ex = np.exp(KPE * (l - 1.0) / e0)
    f = (ex - off) / den
    df = KPE / e0 * ex / den
    ignore = np.asarray(p.ignore_passive_fiber_force, dtype=bool)
    return np.where(ignore, 0.0, f), np.where(ignore, 0.0, df)


def force_velocity(v, p, activation=1.0):
    """f_V = d1 asinh(d2 v~ + d3) + d4 (independent of activation)."""
    z = D2 * np.asarray(v, dtype=float) + D3
    f = D1 * np.arcsinh(z) + D4
    df = D1 * D2 / np.sqrt(z * z + 1.0)
    shape = np.broadcast_shapes(f.shape, np.shape(p.max_contraction_velocity))
    return np.broadcast_to(f, shape).copy(), np.broadcast_to(df, shape).copy()


def force_velocity_inverse(f, p, activation=1.0):
    """v~ = (sinh((f_V - d4)/d1) - d3)/d2, the exact inverse of :func:`force_velocity`."""
    z = (np.asarray(f, dtype=float) - D4) / D1
    v = (np.sinh(z) - D3) / D2
    dv = np.cosh(z) / (D1 * D2)
    shape = np.broadcast_shapes(v.shape, np.shape(p.max_contraction_velocity))
    return np.broadcast_to(v, shape).copy(), np.broadcast_to(dv, shape).copy()


def tendon_force_length(l, p):
    """f_T = c1 exp(kT (l~T - c2)) - c3, kT = ln((1 + c3)/c1)/(1 + e0 - c2) = ln 6 / e0."""
    kt = _kt(p)
    ex = C1 * np.exp(kt * (np.asarray(l, dtype=float) - C2))
    return ex - C3, kt * ex


def tendon_force_length_inverse(f, p):
    """l~T = ln((f_T + c3)/c1)/kT + c2, defined for f_T > -c3."""
    kt = _kt(p)
    f = np.asarray(f, dtype=float)
    l = np.log((f + C3) / C1) / kt + C2  # NaN (with a numpy warning) for f_T <= -c3
    dl = 1.0 / (kt * (f + C3))
    return l, dl
