"""Activation from tendon force and the activation dynamics between frames, for the compliant
formulation: :class:`ThelenActivation` (closed form for Thelen2003 muscles), the activations
first-order dynamics reach within a frame (:func:`activation_reach`) and the excitations held
over each frame that reach every activation exactly (:func:`held_excitation`,
:class:`HeldExcitation`).
"""
from __future__ import annotations

import numpy as np

from biomech.errors import DataError
from biomech.muscle import curves_thelen2003 as th
from biomech.muscle.activation import activation_models, held_activation, held_excitation_numeric
from biomech.muscle.geometry import minimum_fiber_length, pennation_minimum_fiber_length
from biomech.muscle.tendon import STIFFNESS_FLOOR_FORCE


class ThelenActivation:
    """Activation from normalized tendon force for Thelen2003 muscles (undamped), fused.

    ``ev = ThelenActivation(p)``; ``ev.frame(l_mt, v_mt, c0, c1)`` fixes the frame (MTU length m,
    speed m/s, the discretization ``dF/dt = c0 F + c1`` of :func:`discretization`); then
    ``ev(F)`` with F of shape (..., nm) returns the activation (..., nm) at which
    :func:`biomech.muscle.tendon.compliant_tendon`'s dF/dt equals ``c0 F + c1``. The fiber
    velocity follows from the tendon velocity, and ``a f_L f_V(v, a) = F / cos - f_PE`` with
    Thelen's activation-dependent f_V(v, a) = FV(v / (0.25 + 0.75 a)) is a quadratic in a on each
    branch of FV, solved in closed form by the curve family's kernel
    (:func:`biomech.muscle.curves_thelen2003.activation_for_active_force`).
    Outside [minimum_activation, 1] the muscle layer clamps the activation inside f_V; there the
    value continues as ``target / (f_L f_V(v, clamped a))``, as
    :func:`activation_for_tendon_force`. Equal to that function where its fixed-point iteration
    converges; tested against the muscle layer's dF/dt (identity)."""

    def __init__(self, p):
        f = lambda name: np.asarray(getattr(p, name), dtype=float)  # noqa: E731

        self.nm = p.n_muscles
        self.lts, self.lopt = f("tendon_slack_length"), f("optimal_fiber_length")
        self.vmax = f("max_contraction_velocity") * self.lopt
        self.C = th.constants(p)
        self.w = f("fiber_width")
        mx = f("maximum_pennation_angle")
        self.mx = np.where(np.isfinite(mx), mx, np.pi / 2)
        self.sin_mx, self.cos_mx = np.sin(self.mx), np.cos(self.mx)
        self.lmin_pen = pennation_minimum_fiber_length(p)
        self.lmin_at = np.where(np.isfinite(mx), self.lmin_pen * np.cos(self.mx), -np.inf)
        self.lmin = minimum_fiber_length(p)
        self.pennated = f("pennation_at_optimal") > float(np.finfo(float).eps)
        self.amin = np.nan_to_num(f("minimum_activation"), nan=0.0)
        self.k_amin = 0.25 + 0.75 * self.amin
        self.fs = STIFFNESS_FLOOR_FORCE

    @staticmethod
    def supports(p, curves="native") -> bool:
        fam = np.asarray(p.family)
        return (isinstance(curves, str) and curves in ("native", "thelen2003") and p.n_muscles > 0
                and bool(np.all(fam == "thelen2003")) and not np.any(np.asarray(p.use_fiber_damping, bool)))

    def frame(self, l_mt, v_mt, c0, c1):
        self.l_mt, self.v_mt = np.asarray(l_mt, float), np.asarray(v_mt, float)
        self.c0, self.c1 = float(c0), np.asarray(c1, float)
        return self

    def fiber(self, F):
        """Fiber length (m), cos pennation, f_L, f_PE and normalized fiber velocity at force F."""
        x, _ = th.tendon_strain_of_force(self.C, F)
        _, dl_df = th.tendon_strain_of_force(self.C, np.maximum(F, self.fs))
        lat = self.l_mt - self.lts * (1.0 + x)
        l = np.where(lat >= self.lmin_at, np.sqrt(self.w * self.w + lat * lat), self.lmin_pen)
        l = np.maximum(l, self.lmin)
        with np.errstate(divide="ignore", invalid="ignore"):
            s = self.w / l
        free = (l > self.lmin_pen) & (s < self.sin_mx)
        cos = np.where(free, np.sqrt(np.maximum(1.0 - s * s, 0.0)), self.cos_mx)
        cos = np.where(self.pennated, cos, 1.0)
        fl, fpe = th.force_length_values(self.C, l / self.lopt)
        v_t = self.lts * dl_df * (self.c0 * F + self.c1)
        vn = cos * (self.v_mt - v_t) / self.vmax
        return l, cos, fl, fpe, vn

    def _fv(self, vn, k):
        """Thelen FV(v~ / k), floored at 1e-3 (as activation_for_tendon_force)."""
        return np.maximum(th.force_velocity_of_velocity(self.C, vn / k), 1e-3)

    def __call__(self, F):
        a, _ = self.activation(F)
        return a

    def activation(self, F):
        """(a, fiber) at normalized tendon force F (..., nm); fiber = (l_M, cos, f_L, f_PE, v~)."""
        fib = self.fiber(F)
        _, cos, fl, fpe, vn = fib
        T = (F / cos - fpe) / np.maximum(fl, 1e-6)        # required a f_V
        a = th.activation_for_active_force(self.C, np.maximum(T, 1e-12), vn)
        # outside [a_min, 1] f_V takes the clamped activation (the muscle layer's clamp)
        with np.errstate(divide="ignore", invalid="ignore"):
            lo = T / self._fv(vn, self.k_amin)
            hi = T / self._fv(vn, 1.0)
        a = np.where(a < self.amin, lo, np.where(a > 1.0, hi, a))
        # passive force above the tendon force (T <= 0): Thelen's linear extrapolation below
        # f_V = 0, v~ = k (s_con T / a - 1), a quadratic with two positive roots; the larger
        # one continues the concentric branch at T = 0 (its vertex where there is no root)
        sT = self.C.s_con * np.minimum(T, 0.0)
        B = vn + 0.25 - 0.75 * sT
        disc = B * B + 0.75 * sT
        neg = (-B + np.sqrt(np.maximum(disc, 0.0))) / 1.5
        a = np.where(T > 0.0, a, neg)
        return a, fib


class HeldExcitation:
    """The excitations of a compliant static-optimization result as a function of time: the
    value of frame k held over (t_{k-1}, t_k] (a zero-order hold ending at each frame, the
    input under which :func:`activation_reach` and :func:`held_excitation` are exact); before
    the first frame its value. ``HeldExcitation(time (n,), excitation (n, nm))(t)`` -> (nm,),
    to pass to :func:`biomech.muscle.simulate.simulate_mtu` as ``excitation``."""

    def __init__(self, time, excitation):
        self.time = np.asarray(time, dtype=float)
        self.values = np.asarray(excitation, dtype=float)
        if self.time.ndim != 1 or self.values.shape[:1] != self.time.shape:
            raise DataError(f"HeldExcitation: time {self.time.shape} and excitation {self.values.shape} "
                            "must have the same number of frames")

    def __call__(self, t):
        k = int(np.searchsorted(self.time, float(t), side="left"))
        return self.values[min(k, self.time.size - 1)]


def _first_order_mask(p):
    """Muscles with OpenSim's first-order activation dynamics (nm,) bool. (Not cached: a
    module-level cache of parameter sets would keep every model of a batch alive.)"""
    return activation_models(p, "native") == "first_order"


def activation_reach(p, a_prev, dt):
    """The activations (nm,) first-order activation dynamics reach after ``dt`` s from
    ``a_prev`` under a constant excitation of 0 and of 1 (OpenSim's first-order model,
    tau = tau_a (0.5 + 1.5 a) rising, tau_d / (0.5 + 1.5 a) falling; exact solutions: closed
    form falling, Newton on the implicit solution rising). Muscles of other activation models
    (DeGroote's) integrate their own ODE at u = 0 and 1 (Runge-Kutta,
    :func:`biomech.muscle.activation.held_activation`)."""
    a0 = np.clip(np.asarray(a_prev, float), 1e-9, 1.0 - 1e-12)
    ta = np.asarray(p.activation_time_constant, float)
    td = np.asarray(p.deactivation_time_constant, float)
    # falling at u = 0: ln(a0 / a1) + ln((0.5 + 1.5 a1)/(0.5 + 1.5 a0)) = 0.5 dt / td
    M = np.exp(0.5 * dt / td) * (0.5 + 1.5 * a0) / a0
    low = 0.5 / (M - 1.5)
    # rising at u = 1: 2 ln((1 - a0)/(1 - a1)) - 1.5 (a1 - a0) = dt / ta (increasing, convex in a1)
    target = dt / ta
    a1 = a0.copy()
    for _ in range(30):
        r = 2.0 * np.log((1.0 - a0) / (1.0 - a1)) - 1.5 * (a1 - a0) - target
        step = r / (2.0 / (1.0 - a1) - 1.5)
        a1 = np.minimum(a1 - step, 1.0 - 0.5 * (1.0 - a1))
        if np.abs(step).max() < 1e-13:
            break
    fo = _first_order_mask(p)
    if not np.all(fo):  # other activation models (DeGroote's): their ODE at u = 0 and 1, numerically
        other = np.clip(np.asarray(a_prev, float), 0.0, 1.0)
        low = np.where(fo, low, held_activation(p, other, np.zeros_like(other), dt))
        a1 = np.where(fo, a1, held_activation(p, other, np.ones_like(other), dt))
        return low, a1
    return np.where(fo, low, -np.inf), np.where(fo, a1, np.inf)


def held_excitation(p, a_prev, a, dt):
    """Excitations u (..., nm) that, held constant over ``dt`` (s, scalar or (...,)), take
    first-order activation dynamics from ``a_prev`` to ``a`` exactly (bisection on the exact
    solutions; see :func:`activation_reach`). Muscles of other activation models: bisection on
    their own ODE (:func:`biomech.muscle.activation.held_excitation_numeric`)."""
    a0 = np.asarray(a_prev, float)
    a1 = np.asarray(a, float)
    dt = np.asarray(dt, float)
    if dt.ndim:
        dt = dt[..., None]
    ta = np.asarray(p.activation_time_constant, float)
    td = np.asarray(p.deactivation_time_constant, float)
    rising = a1 > a0
    # rising (u > a1): (0.5 + 1.5 u) ln((u - a0)/(u - a1)) - 1.5 (a1 - a0) = dt / ta, decreasing in u
    # falling (u < a1): [ln((a0 - u)/(a1 - u)) + ln((0.5 + 1.5 a1)/(0.5 + 1.5 a0))]/(0.5 + 1.5 u) = dt / td
    span = np.abs(a1 - a0)
    lo = np.where(rising, a1, a1 - 50.0 - span)
    hi = np.where(rising, a1 + 50.0 + span, a1)
    with np.errstate(divide="ignore", invalid="ignore"):
        for _ in range(64):
            u = 0.5 * (lo + hi)
            up = (0.5 + 1.5 * u) * np.log((u - a0) / (u - a1)) - 1.5 * (a1 - a0) - dt / ta
            down = (np.log((a0 - u) / (a1 - u)) + np.log((0.5 + 1.5 * a1) / (0.5 + 1.5 * a0))) \
                / (0.5 + 1.5 * u) - dt / td
            # both residuals fall as u moves away from a1: too close to a1 -> move away
            away = np.where(rising, up > 0, down > 0)
            lo = np.where(rising & away, u, np.where(~rising & ~away, u, lo))
            hi = np.where(rising & ~away, u, np.where(~rising & away, u, hi))
    u = np.where(span < 1e-13, a1, 0.5 * (lo + hi))
    fo = _first_order_mask(p)
    if not np.all(fo):  # other activation models (DeGroote's): the held excitation, numerically
        u = np.where(fo, u, held_excitation_numeric(p, a0, a1, dt))
    return u

