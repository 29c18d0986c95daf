"""The tendon-force-state dynamics that the fully-activated and compliant formulations solve
frame by frame: the fiber state implied by a tendon force, the tendon-force rate, its per-frame
discretization ``dF/dt = c0 F + c1`` (:func:`discretization`), the tendon force an activation
reaches (:func:`tendon_force_for_activation`, :class:`ForceBox`) and the activation a tendon
force needs (:func:`activation_for_tendon_force`).
"""
from __future__ import annotations

import numpy as np

from biomech.muscle.curves import get_curves
from biomech.muscle.fast_compliant import CompliantDerivative
from biomech.muscle.geometry import fiber_length_from_along_tendon, pennation_angle
from biomech.muscle.tendon import STIFFNESS_FLOOR_FORCE, clamp_activation, compliant_tendon, fully_activated_tendon
from biomech.muscle.tendon import active_force_length_floor


def curve_family(p, curves):
    """The curve family object; 'native' resolves to the muscles' own family when they share one
    (skipping the per-family dispatch, which dominates the cost of small evaluations)."""
    if isinstance(curves, str) and curves == "native":
        fams = set(np.asarray(p.family).tolist())
        if len(fams) == 1:
            return get_curves(fams.pop())
    return get_curves(curves)


def fiber_from_tendon_force(c, p, l_mt, force):
    """Fiber state implied by a normalized tendon force: tendon compliance dl~T/dF (at the
    stiffness floor below it), fiber length (m), whether it is clamped at its minimum, cos of
    pennation, f_L and f_PE. Shared by every tendon-force-state right-hand side here."""
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    l_tn, _ = c.tendon_force_length_inverse(force, p)
    _, dl_df = c.tendon_force_length_inverse(np.maximum(force, STIFFNESS_FLOOR_FORCE), p)
    l_m, clamped = fiber_length_from_along_tendon(p, l_mt - lts * l_tn)
    cos = np.cos(pennation_angle(p, l_m))
    fl, _ = c.active_force_length(l_m / lopt, p)
    fpe, _ = c.passive_force_length(l_m / lopt, p)
    return dl_df, l_m, clamped, cos, fl, fpe


def _undamped_rate(p, l_mt, v_mt, activation, force, curves):
    """dF/dt (…, nm) of undamped muscles at an activation already clamped to the muscle's range:
    the fiber from the tendon force, the force-velocity inverse at the required f_V."""
    c = curve_family(p, curves)
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    dl_df, l_m, clamped, cos, fl, fpe = fiber_from_tendon_force(c, p, l_mt, force)
    fl = np.maximum(fl, active_force_length_floor(c, p))
    with np.errstate(divide="ignore", invalid="ignore"):
        fv_req = (force / cos - fpe) / (activation * fl)
    vn, _ = c.force_velocity_inverse(fv_req, p, activation)
    vn = np.where(clamped & (vn <= 0.0), 0.0, vn)
    return (v_mt - vn * vmax / cos) / (dl_df * lts)


def fully_activated_rate(p, l_mt, v_mt, fmax, curves="native"):
    """dFmax/dt (…, nm): the fully activated tendon-force derivative of
    :func:`biomech.muscle.tendon.fully_activated_tendon`, without building its result object
    (this is the integrator's right-hand side; tested equal to the full function): the
    compliant rate at full activation, zero for muscles whose tendon is not longer than their
    optimal fiber. Muscles with fiber damping go through that function (their damped velocity
    balance)."""
    if np.any(np.asarray(p.use_fiber_damping, dtype=bool)):
        return fully_activated_tendon(p, l_mt, v_mt, None, fmax, curves=curves)[0]
    rate = _undamped_rate(p, l_mt, v_mt, np.ones_like(fmax), fmax, curves)
    short = np.asarray(p.tendon_slack_length, float) / np.asarray(p.optimal_fiber_length, float) <= 1.0
    return np.where(short, 0.0, rate)


def compliant_rate(p, l_mt, v_mt, activation, force, curves="native"):
    """dF/dt (…, nm) of the compliant tendon (normalized tendon force state) at the given
    activation: :func:`biomech.muscle.tendon.compliant_tendon`'s derivative without its result
    object (muscles with fiber damping go through that function)."""
    if np.any(np.asarray(p.use_fiber_damping, dtype=bool)):
        return compliant_tendon(p, l_mt, v_mt, activation, force, curves=curves)[0]
    return _undamped_rate(p, l_mt, v_mt, clamp_activation(p, activation), force, curves)


def discretization(history, dt):
    """Coefficients (c0, c1) of the tendon-force rate of the new frame, ``dF/dt = c0 F + c1``:
    quasi-static without history, implicit Euler with one previous state, BDF2 with two
    (second order and L-stable, for stiff tendons)."""
    if not history:
        return 0.0, 0.0
    if len(history) == 1:
        return 1.0 / dt, -history[-1] / dt
    return 1.5 / dt, (-4.0 * history[-1] + history[-2]) / (2.0 * dt)


def rate_function(p, curves="native"):
    """A callable ``(l_mt, v_mt, a, F) -> dF/dt`` for (nm,) arrays, built once: the fused
    :class:`biomech.muscle.fast_compliant.CompliantDerivative` where it supports the muscle set
    (equal to the muscle layer to 1e-12), else :func:`compliant_rate`."""
    
    if CompliantDerivative.supports(p, curves):
        return CompliantDerivative(p, curves)
    return lambda l_mt, v_mt, a, f: compliant_rate(p, l_mt, v_mt, a, f, curves)


def tendon_force_for_activation(p, l_mt, v_mt, activation, c0, c1, guess, curves="native", rate=None):
    """The normalized tendon force F (nm,) that satisfies the discretized tendon dynamics
    ``c0 F + c1 = dF/dt(F, a)`` (see :func:`discretization`), per muscle by safeguarded Newton
    on [0, 3] (widened where the root lies above 3); ``rate`` is a :func:`rate_function` (built
    here if omitted). Returns (F, dr/dF) with r the residual."""
    rate = rate_function(p, curves) if rate is None else rate
    activation = np.broadcast_to(np.asarray(activation, dtype=float), np.shape(guess))

    def resid(f):
        return c0 * f + c1 - rate(l_mt, v_mt, activation, f)

    return _bracketed_newton(lambda f, h: (resid(f), resid(f + h)), np.asarray(guess, dtype=float))


#: upper end of the first tendon-force bracket of :func:`_bracketed_newton` (normalized), and the
#: end its doublings stop at
BRACKET_UPPER = 3.0
BRACKET_LIMIT = 48.0


def _bracketed_newton(resid_pair, guess):
    """Per-muscle roots F >= 0 of an increasing residual, by Newton steps with a
    finite-difference slope, kept inside the bracket the iterates establish (bisection where a
    step leaves it). The bracket is [0, 3], doubled at its upper end (to at most
    ``BRACKET_LIMIT``) for a muscle whose residual is still negative at 3: a fiber stretched so
    far that its passive force alone holds more than 3 F0 (DeGroote's tfl on the gait2392 walk:
    F~ = 3.03 at the lowest activation, at 3 the root had been cut off). ``resid_pair(f, h)``
    -> (r(f), r(f + h)); a muscle whose residual at 0 is already >= 0 has no root above zero
    and goes slack: F = 0 (a tendon that cannot shed its force fast enough). Returns (F, dr/dF),
    both shaped like ``guess``."""
    zeros = np.zeros_like(guess)
    r_zero, r_upper = resid_pair(zeros, np.full_like(guess, BRACKET_UPPER))
    slack = r_zero >= 0
    lo, hi = zeros.copy(), np.full_like(guess, BRACKET_UPPER)
    beyond = ~slack & (r_upper < 0)
    while np.any(beyond) and hi[beyond].max() < BRACKET_LIMIT:
        lo, hi = np.where(beyond, hi, lo), np.where(beyond, 2.0 * hi, hi)
        beyond = beyond & (resid_pair(hi, zeros)[0] < 0)
    f = np.where(slack, 0.0, np.clip(guess, np.maximum(lo, 1e-6), hi))
    dr = np.ones_like(f)
    active = ~slack
    for _ in range(40):
        if not np.any(active):
            break
        h = 1e-7 * np.maximum(1.0, f)
        r, rh = resid_pair(f, h)
        dr = np.where(active, (rh - r) / h, dr)
        lo = np.where(r < 0, f, lo)
        hi = np.where(r > 0, f, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            fn = f - r / dr
        # (a bracket end is the current point once its residual has the sign: strict tests)
        bad = ~np.isfinite(fn) | (fn < lo) | (fn > hi)
        fn = np.where(bad, 0.5 * (lo + hi), fn)
        fn = np.where(active, fn, f)
        active = active & (np.abs(fn - f) > 1e-10 * np.maximum(1.0, f))
        f = fn
    return f, dr


class ForceBox:
    """The box ``[F(a_lo), F(a_hi)]`` of one frame: the tendon forces that satisfy the
    discretized dynamics ``c0 F + c1 = dF/dt(F, a)`` at the lowest and the highest activation,
    by the safeguarded Newton of :func:`tendon_force_for_activation`, both ends and their
    finite-difference points in one call of the fused derivative (built on the muscle set
    repeated four times); other muscle sets go through that function."""

    def __init__(self, p, curves="native", activation=None):
        self.p, self.curves, self.nm = p, curves, p.n_muscles
        self.fast = None
        # a fused a(F) (FiberActivation): the same roots without solving the fiber velocity, as
        # a(F) - a and the residual have the same sign (dF/dt rises with activation)
        self.activation = activation
        self.amin = np.nan_to_num(np.asarray(p.minimum_activation, float), nan=0.0)
        if activation is not None:
            self.rate = None
        elif CompliantDerivative.supports(p, curves):
            self.fast = CompliantDerivative(p.select(np.tile(np.arange(p.n_muscles), 4)), curves)
            self.rate = None
        else:
            self.rate = rate_function(p, curves)

    def __call__(self, l_mt, v_mt, a_lo, a_hi, c0, c1, guess_lo, guess_hi):
        nm = self.nm
        if self.activation is not None:
            act = self.activation.frame(l_mt, v_mt, c0, c1)
            target = np.clip(np.stack([np.broadcast_to(a_lo, (nm,)), np.broadcast_to(a_hi, (nm,))]), self.amin, 1.0)

            def resid_a(f, h):
                a = act(np.concatenate([f, f + h]).reshape(4, nm))
                return (a[:2] - target).ravel(), (a[2:] - target).ravel()

            f, _ = _bracketed_newton(resid_a, np.concatenate([guess_lo, guess_hi]))
            return f[:nm], f[nm:]
        if self.fast is None:
            lo, _ = tendon_force_for_activation(self.p, l_mt, v_mt, a_lo, c0, c1, guess_lo, self.curves, self.rate)
            hi, _ = tendon_force_for_activation(self.p, l_mt, v_mt, a_hi, c0, c1, guess_hi, self.curves, self.rate)
            return lo, hi
        L, V = np.tile(l_mt, 4), np.tile(v_mt, 4)
        A = np.concatenate([np.broadcast_to(a_lo, (nm,)), np.broadcast_to(a_hi, (nm,))] * 2)
        C1 = np.tile(np.broadcast_to(c1, (nm,)), 2)

        def resid(f, h):  # residuals at f (2 nm) and f + h
            r = self.fast(L, V, A, np.concatenate([f, f + h]))
            return c0 * f + C1 - r[:2 * nm], c0 * (f + h) + C1 - r[2 * nm:]

        f, _ = _bracketed_newton(resid, np.concatenate([guess_lo, guess_hi]))
        return f[:nm], f[nm:]


def activation_for_tendon_force(p, l_mt, v_mt, force, c0, c1, curves="native"):
    """Activation (nm,) at which normalized tendon force ``force`` satisfies the discretized
    tendon dynamics ``dF/dt = c0 F + c1`` (see :func:`discretization`), and the fiber kinematics
    it implies (dict of arrays: fiber length m, fiber velocity m/s, cos pennation, f_L, f_PE,
    f_V). Thelen's activation-dependent force-velocity curve is handled by fixed-point iteration."""
    c = curve_family(p, curves)
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    # damping enters the velocity balance only for muscles that use it (Millard), as in
    # compliant_rate / the muscle layer
    beta = np.where(np.asarray(p.use_fiber_damping, dtype=bool),
                    np.nan_to_num(np.asarray(p.fiber_damping, float), nan=0.0), 0.0)
    dl_df, l_m, _, cos, fl, fpe = fiber_from_tendon_force(c, p, l_mt, force)
    v_t = lts * dl_df * (c0 * force + c1)
    vn = cos * (v_mt - v_t) / vmax
    target = force / cos - fpe - beta * vn
    fl = np.maximum(fl, 1e-6)
    fv, dfv = c.force_velocity(vn, p, np.ones_like(force))
    fv = np.maximum(fv, 1e-3)  # at the maximum shortening speed no activation suffices
    a = target / (fl * fv)
    if np.any(np.asarray(p.family) == "thelen2003"):
        # Thelen's f_V(v, a) = FV(v / (0.25 + 0.75 a)): Newton on a f_L f_V(v, a) = target
        for _ in range(6):
            ac = np.clip(a, 0.01, 1.0)
            fv, dfv = c.force_velocity(vn, p, ac)
            fv = np.maximum(fv, 1e-3)
            k = 0.25 + 0.75 * ac
            dfv_da = np.where((a > 0.01) & (a < 1.0), -0.75 * vn * dfv / k, 0.0)
            g = a * fl * fv - target
            dg = fl * (fv + a * dfv_da)
            step = g / np.where(np.abs(dg) > 1e-12, dg, 1e-12)
            a = a - step
            if np.abs(step).max() < 1e-12:
                break
    return a, {"fiber_length": l_m, "fiber_velocity": vn * vmax, "cos_pennation": cos, "fl": fl, "fpe": fpe,
               "fv": fv}

