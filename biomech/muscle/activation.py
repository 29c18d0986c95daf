"""First-order activation dynamics, and their inversion (excitation from activation).

Models (chosen per muscle by ``model``; 'native' picks the muscle's OpenSim class):

'first_order' -- OpenSim MuscleFirstOrderActivationDynamicModel (Thelen2003, Millard2012):
    a is clamped to [minimum_activation, 1] (excitation is not clamped, as in OpenSim 4.6);
    tau = tau_a (0.5 + 1.5 a) if u > a, else tau_d / (0.5 + 1.5 a); da/dt = (u - a)/tau.
'degroote2016' -- DeGrooteFregly2016Muscle (smooth switch):
    f = 0.5 tanh(b (u - a)), z = 0.5 + 1.5 a,
    da/dt = [(f + 0.5)/(tau_a z) + (0.5 - f) z / tau_d] (u - a), b = activation_dynamics_smoothing.
    (Each muscle uses its own constants; OpenSim's implementation caches the first muscle's
    constants in function-local statics, which is not reproduced.)
'thelen2003_deprecated' -- Thelen2003Muscle_Deprecated: da/dt = (u - a)/tau_a if u >= a,
    else (u - a)/tau_d.

Arrays: activation, excitation, rates of shape (..., nm); time constants from ``p`` [s].
"""
from __future__ import annotations

import numpy as np

__all__ = ["activation_derivative", "excitation_from_activation", "ACTIVATION_MODELS"]

ACTIVATION_MODELS = ("first_order", "degroote2016", "thelen2003_deprecated", "native")

_NATIVE = {"degroote2016": "degroote2016", "thelen2003_deprecated": "thelen2003_deprecated"}


def _models(p, model):
    nm = p.n_muscles
    if model == "native":
        return np.array([_NATIVE.get(str(f), "first_order") for f in p.family])
    if model not in ACTIVATION_MODELS:
        raise ValueError(f"activation model {model!r}: expected one of {ACTIVATION_MODELS}")
    return np.full(nm, model)


def _first_order(p, a, u):
    amin = np.nan_to_num(np.asarray(p.minimum_activation, float), nan=0.0)
    ac = np.clip(a, amin, 1.0)
    z = 0.5 + 1.5 * ac
    tau = np.where(u > ac, np.asarray(p.activation_time_constant, float) * z,
                   np.asarray(p.deactivation_time_constant, float) / z)
    return (u - ac) / tau


def _degroote(p, a, u):
    b = np.nan_to_num(np.asarray(p.activation_dynamics_smoothing, float), nan=0.1)
    z = 0.5 + 1.5 * a
    f = 0.5 * np.tanh(b * (u - a))
    ta = np.asarray(p.activation_time_constant, float)
    td = np.asarray(p.deactivation_time_constant, float)
    return ((f + 0.5) / (ta * z) + (0.5 - f) * z / td) * (u - a)


def _deprecated(p, a, u):
    tau = np.where(u >= a, np.asarray(p.activation_time_constant, float),
                   np.asarray(p.deactivation_time_constant, float))
    return (u - a) / tau


_RATE = {"first_order": _first_order, "degroote2016": _degroote,
         "thelen2003_deprecated": _deprecated}


def activation_derivative(p, activation, excitation, model: str = "native"):
    """da/dt [1/s] for activation ``a`` and excitation ``u`` (shape (..., nm))."""
    a, u = np.broadcast_arrays(np.asarray(activation, float), np.asarray(excitation, float),
                               np.zeros(p.n_muscles))[:2]
    which = _models(p, model)
    out = np.empty(a.shape)
    for name in np.unique(which):
        mask = which == name
        out[..., mask] = _RATE[str(name)](p.select(mask), a[..., mask], u[..., mask])
    return out


def excitation_from_activation(p, activation, activation_rate, model: str = "native",
                               tol: float = 1e-12):
    """Excitation u that gives da/dt = ``activation_rate`` at ``activation``.

    first_order and thelen2003_deprecated invert in closed form (for first_order the
    activation is clamped first, as in the forward model). degroote2016 is solved by bisection
    on u in [a - 10, a + 10] (da/dt increases with u for the default smoothing b = 0.1).
    """
    a, rate = np.broadcast_arrays(np.asarray(activation, float), np.asarray(activation_rate, float),
                                  np.zeros(p.n_muscles))[:2]
    which = _models(p, model)
    out = np.empty(a.shape)
    for name in np.unique(which):
        mask = which == name
        q = p.select(mask)
        am, rm = a[..., mask], rate[..., mask]
        ta = np.asarray(q.activation_time_constant, float)
        td = np.asarray(q.deactivation_time_constant, float)
        if name == "first_order":
            amin = np.nan_to_num(np.asarray(q.minimum_activation, float), nan=0.0)
            ac = np.clip(am, amin, 1.0)
            z = 0.5 + 1.5 * ac
            out[..., mask] = ac + rm * np.where(rm > 0, ta * z, td / z)
        elif name == "thelen2003_deprecated":
            out[..., mask] = am + rm * np.where(rm >= 0, ta, td)
        else:
            lo, hi = am - 10.0, am + 10.0
            for _ in range(200):
                mid = 0.5 * (lo + hi)
                above = _degroote(q, am, mid) > rm
                hi = np.where(above, mid, hi)
                lo = np.where(above, lo, mid)
                if np.all(hi - lo <= tol):
                    break
            out[..., mask] = 0.5 * (lo + hi)
    return out
