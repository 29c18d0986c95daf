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

__all__ = ["activation_derivative", "excitation_from_activation", "excitations_tracking_activations",
           "integrate_activation", "held_first_order_activation", "ACTIVATION_MODELS"]

ACTIVATION_MODELS = ("first_order", "degroote2016", "thelen2003_deprecated", "native")

_NATIVE = {"degroote2016": "degroote2016", "thelen2003_deprecated": "thelen2003_deprecated"}


def activation_models(p, model):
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
    which = activation_models(p, model)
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
    which = activation_models(p, model)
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


def excitations_tracking_activations(p, time, activation, *, model: str = "native", substeps: int = 8,
                                     iterations: int = 30):
    """Excitations ``u`` (n, nm) at ``time`` (n,) s, linear in time between samples (as a
    controls file is replayed), whose activation dynamics, integrated from ``activation[0]``,
    reach ``activation[k]`` (n, nm) at every later sample -- or come as close as the
    excitation bounds [min_control, max_control] allow, the next interval starting from the
    activation actually reached. Returns ``(u, reached)``, both (n, nm).

    Unlike inverting the dynamics pointwise from finite-difference rates
    (:func:`excitation_from_activation`), this accounts for how the excitation varies between
    samples, so a forward simulation driven by ``u`` reproduces the activations at the samples
    (to the integrator's accuracy). Each interval: bisection on ``u[k]`` (the activation at the
    interval's end increases with it), the dynamics integrated by classical Runge-Kutta in
    ``substeps`` steps.
    """
    t = np.asarray(time, dtype=float)
    target = np.asarray(activation, dtype=float)
    if target.ndim != 2 or target.shape[0] != t.size:
        raise ValueError(f"activation must be (n, nm) with n = {t.size} samples, got {target.shape}")
    lo_b = np.nan_to_num(np.asarray(p.min_control, float), nan=0.0) + np.zeros(target.shape[1])
    hi_b = np.nan_to_num(np.asarray(p.max_control, float), nan=1.0) + np.zeros(target.shape[1])
    n = t.size
    u = np.zeros_like(target)
    reached = np.zeros_like(target)
    reached[0] = target[0]
    if n == 1:
        u[0] = np.clip(target[0], lo_b, hi_b)
        return u, reached
    rate0 = (target[1] - target[0]) / (t[1] - t[0])
    u[0] = np.clip(excitation_from_activation(p, target[0], rate0, model=model), lo_b, hi_b)

    rate = _grouped_rate(p, model)

    def end_activation(a0, u0, u1, h):
        return _rk4_interval(rate, a0, u0, u1, h, substeps)

    for k in range(1, n):
        h = t[k] - t[k - 1]
        lo, hi = lo_b.copy(), hi_b.copy()
        a_lo = end_activation(reached[k - 1], u[k - 1], lo, h)
        a_hi = end_activation(reached[k - 1], u[k - 1], hi, h)
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            above = end_activation(reached[k - 1], u[k - 1], mid, h) > target[k]
            hi = np.where(above, mid, hi)
            lo = np.where(above, lo, mid)
        uk = 0.5 * (lo + hi)
        uk = np.where(a_lo >= target[k], lo_b, np.where(a_hi <= target[k], hi_b, uk))
        u[k] = uk
        reached[k] = end_activation(reached[k - 1], u[k - 1], uk, h)
    return u, reached


def _first_order_kernel(q):
    """:func:`_first_order` with the muscles' constants read once (the same arithmetic)."""
    amin = np.nan_to_num(np.asarray(q.minimum_activation, float), nan=0.0)
    ta = np.asarray(q.activation_time_constant, float)
    td = np.asarray(q.deactivation_time_constant, float)

    def rate(a, u):
        ac = np.clip(a, amin, 1.0)
        z = 0.5 + 1.5 * ac
        return (u - ac) / np.where(u > ac, ta * z, td / z)
    return rate


def _grouped_rate(p, model: str):
    """da/dt as a function of (a, u) (..., nm), with the per-model muscle selections made once."""
    which = activation_models(p, model)
    groups = []
    for name in np.unique(which):
        mask = which == name
        q = p.select(mask)
        f = _first_order_kernel(q) if name == "first_order" else (lambda a, u, q=q, g=_RATE[str(name)]: g(q, a, u))
        groups.append((mask, q, lambda a, u, f=f: f(a, u)))
    if len(groups) == 1:
        return lambda a, uu: groups[0][2](a, uu)

    def rate(a, uu):
        out = np.empty(np.broadcast(a, uu).shape)
        for mask, _, f in groups:
            out[..., mask] = f(a[..., mask], uu[..., mask])
        return out
    return rate


def _rk4_interval(rate, a0, u0, u1, h, substeps: int):
    """Activation at the end of an interval of length h s over which the excitation goes linearly
    from u0 to u1, by classical Runge-Kutta in ``substeps`` steps (a0, u0, u1 (..., nm))."""
    a = np.array(a0, dtype=float, copy=True)
    dt = h / substeps
    for j in range(substeps):
        s0, s1 = j / substeps, (j + 0.5) / substeps
        ua, ub, uc = u0 + s0 * (u1 - u0), u0 + s1 * (u1 - u0), u0 + (s0 + 1.0 / substeps) * (u1 - u0)
        k1 = rate(a, ua)
        k2 = rate(a + 0.5 * dt * k1, ub)
        k3 = rate(a + 0.5 * dt * k2, ub)
        k4 = rate(a + dt * k3, uc)
        a = a + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
    return a


def integrate_activation(p, time, excitation, initial_activation=None, *, model: str = "native",
                         substeps: int = 8):
    """Activations (n, nm) at ``time`` (n,) s under excitations (n, nm) linear between samples (as
    a controls file is replayed), from ``initial_activation`` (default the first excitation),
    integrated by classical Runge-Kutta in ``substeps`` steps per interval. The activation the
    muscle uses is the returned value clamped to [minimum_activation, 1] (first-order model)."""
    t = np.asarray(time, dtype=float)
    u = np.asarray(excitation, dtype=float)
    if u.ndim != 2 or u.shape[0] != t.size:
        raise ValueError(f"excitation must be (n, nm) with n = {t.size} samples, got {u.shape}")
    rate = _grouped_rate(p, model)
    a = np.empty_like(u)
    a[0] = u[0] if initial_activation is None else initial_activation
    for k in range(1, t.size):
        a[k] = _rk4_interval(rate, a[k - 1], u[k - 1], u[k], t[k] - t[k - 1], substeps)
    return a


def held_activation(p, activation, excitation, dt, model: str = "native", steps: int = 16):
    """Activation (..., nm) after ``dt`` s (scalar or (...,)) from ``activation`` under a constant
    ``excitation`` (..., nm), by classical Runge-Kutta on :func:`activation_derivative` (``steps``
    steps; the activation ODEs are smooth and non-stiff on a frame: 16 steps are within 1e-6 of a
    tight adaptive solution over a 100 Hz frame, tested). For activation models without a closed-form solution (degroote2016)."""
    u = np.asarray(excitation, float)
    h = np.asarray(dt, float)
    if h.ndim and h.shape[-1] != 1:  # (...,) per row; (..., 1) is taken as it is
        h = h[..., None]
    # a constant excitation is the linear one with equal ends: the same Runge-Kutta stepper
    return _rk4_interval(_grouped_rate(p, model), activation, u, u, h, steps)


#: Newton iterations of :func:`_lambert_w_gap` (from its start, 4 leave < 2e-13, 5 < 1e-15, tested)
LAMBERT_NEWTON = 5


def _lambert_w_gap(y0, tau):
    """y = -W0(-y0 exp(-y0 - tau)) for y0 in [0, 0.75] (1.5 (u - a0) / (0.5 + 1.5 u) for
    excitations and activations in [0, 1]) and tau >= 0: the root in (0, y0] of
    ``ln y - y = ln y0 - y0 - tau``, by Newton's method on eta = ln y (``g = e^eta - eta - K`` is
    convex and decreasing there: from the start ln y0 - tau, right of the root, the first step
    lands left of it and the rest converge monotonically); 0 where y0 = 0. (Elements outside
    these ranges, from excitations the caller replaces, may come out NaN, silently.)"""
    pos = y0 > 0.0
    y0 = np.where(pos, y0, 0.5)  # (a root of y0 = 0 would start at ln 0)
    ly0 = np.log(y0)
    K = y0 - ly0 + tau
    eta = ly0 - tau
    with np.errstate(over="ignore", invalid="ignore", divide="ignore"):
        for _ in range(LAMBERT_NEWTON):
            e = np.exp(eta)
            eta = eta - (e - eta - K) / (e - 1.0)
        return np.where(pos, np.exp(eta), 0.0)


def held_first_order_activation(p, activation, excitation, dt):
    """Activation (..., nm) after ``dt`` s (scalar or broadcastable) from ``activation`` under a
    constant ``excitation`` (..., nm), the 'first_order' model solved exactly.

    With z(a) = 0.5 + 1.5 a and c = z(u): deactivation (u <= a0) is separable,
    ``a - u = c (a0 - u) / (z(a0) e^(c t / tau_d) - 1.5 (a0 - u))``; activation (u > a0)
    integrates to ``1.5 w - c ln w = 1.5 w0 - c ln w0 + t / tau_a`` in w = u - a, whose
    solution is ``w = -W0(-b w0 e^(-b w0) e^(-t / (tau_a c))) / b`` with b = 1.5 / c (W0 the
    principal branch of Lambert's W; its argument lies in (-1/e, 0); :func:`_lambert_w_gap` solves
    it by Newton's method to round-off, 4x faster than scipy's complex lambertw). Valid for excitations in
    [minimum_activation, 1]; an activation below the minimum first rises at the constant rate
    its clamped value gives until it reaches the minimum. Elsewhere :func:`held_activation` is
    used."""
    amin = np.nan_to_num(np.asarray(p.minimum_activation, float), nan=0.0)
    ta = np.asarray(p.activation_time_constant, float)
    td = np.asarray(p.deactivation_time_constant, float)
    u = np.asarray(excitation, float)
    a_in = np.asarray(activation, float)
    a0 = np.clip(a_in, amin, 1.0)
    t = np.asarray(dt, float)
    c = 0.5 + 1.5 * u
    # below the minimum: d a / dt = (u - amin) / (tau_a z(amin)) until a = amin
    rise = np.maximum(u - amin, 1e-300) / (ta * (0.5 + 1.5 * amin))
    t_min = np.maximum(amin - a_in, 0.0) / rise
    below = t_min > t
    t = np.maximum(t - t_min, 0.0)
    d0 = a0 - u
    a_down = u + c * d0 / ((0.5 + 1.5 * a0) * np.exp(c * t / td) - 1.5 * d0)
    b = 1.5 / c
    w0 = np.maximum(-d0, 0.0)
    w = _lambert_w_gap(b * w0, t / (ta * c)) / b
    a = np.where(below, a_in + rise * np.asarray(dt, float), np.where(d0 < 0.0, u - w, a_down))
    valid = (u >= amin) & (u <= 1.0)
    if np.all(valid):
        return a
    return np.where(valid, a, held_activation(p, activation, excitation, dt, "first_order"))


def held_excitation_numeric(p, a_prev, a, dt, model: str = "native", lo: float = -0.5, hi: float = 1.5):
    """Excitations u (..., nm) that, held over ``dt``, take the activation from ``a_prev`` to
    ``a`` (bisection on u in [lo, hi] with :func:`held_activation`, increasing in u)."""
    a0 = np.asarray(a_prev, float)
    a1 = np.asarray(a, float)
    lo_u = np.full(np.broadcast_shapes(a0.shape, a1.shape), lo)
    hi_u = np.full(lo_u.shape, hi)
    for _ in range(48):
        mid = 0.5 * (lo_u + hi_u)
        up = held_activation(p, a0, mid, dt, model) < a1
        lo_u = np.where(up, mid, lo_u)
        hi_u = np.where(up, hi_u, mid)
    return 0.5 * (lo_u + hi_u)
