"""Tendon formulations: rigid, compliant, fully activated and damped musculotendon units.

Every function is vectorized: ``l_mt`` [m], ``v_mt`` [m/s] (lengthening positive),
``activation`` and the states have shape ``(..., nm)`` (muscles last) and broadcast together;
``p`` is a :class:`~biomech.spec.muscle_parameters.MuscleParameters`; ``curves`` a curve family or
its name (default 'native': each muscle's own OpenSim family).

Formulations
------------
``rigid_tendon``
    Tendon at slack length; fiber kinematics from the MTU length and speed
    (v_M = v_MT cos alpha).
``compliant_tendon``
    State F~ = tendon force / F0. dF~/dt = k~T(F~) (v_MT - v_M / cos alpha) / l_s, with
    k~T = df_T/dl~T, and the fiber velocity from the force balance at the actual activation:
    f_V = (F~/cos alpha - f_PE)/(a f_L), v~M = f_V^-1(f_V) (DeGroote explicit mode, Thelen's
    calcdlceN with its linear extrapolation, Millard's undamped fvInvCurve); muscles with
    ``use_fiber_damping`` (Millard with damping >= 0.001) solve the damped balance
    a f_L f_V(v~) + f_PE + beta v~ = F~/cos alpha by Newton's method as Millard's
    calcDampedNormFiberVelocity. DeGroote's damping is left out of the velocity solve, as in
    OpenSim's explicit mode.
``fully_activated_tendon``
    The thesis seed: the state F~max is the tendon force the MTU would carry at full
    activation, integrated with a = 1. The actual tendon force is
    (a F_CE,max + F_PE) cos alpha = a A + P with A = F0 f_L f_V cos alpha and
    P = F0 f_PE cos alpha at the state's geometry: linear in activation. Muscles with a stiff
    tendon (l_s / l_opt <= 1) are treated as inextensible (rigid kinematics; state unused).
``damped_tendon``
    Closed-form MTU: f_V linearized as c1 v~ + c0 (least squares on |v~| <= 0.5 of the
    family's curve at a = 1) plus a parallel damper beta, so the fiber velocity solves a
    linear equation, v~ = (F~/cos alpha - f_PE - a f_L c0)/(a f_L c1 + beta), finite at a = 0.

Common details: a curve family other than 'native' needs that family's curve properties for
every muscle (see :func:`~biomech.io.osim_muscle_properties.with_curve_family`). The formulation applies
to every muscle passed, whatever its file's ``ignore_tendon_compliance``. Activation is clamped
to [minimum_activation, 1] as OpenSim's
clampActivation does; a fiber at its minimum length that would shorten is held (v_M = 0,
f_V = 1), as OpenSim's isFiberStateClamped; the tendon stiffness at F~ below
``STIFFNESS_FLOOR_FORCE`` is taken at that force, so that a slack tendon whose curve leaves
zero force with zero slope (Millard) can pick up force again; a negative state of a family
whose tendon is force-free when slack (all but degroote2016) is a slack tendon shorter than
l_s by l_s |F~|/k~T at that floor stiffness, carrying no force (as OpenSim's fiber-length-state
muscles with a slack tendon). Non-finite results raise
:class:`~biomech.errors.SolverError` naming the muscles.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from biomech.errors import SolverError
from biomech.muscle.curves import get_curves
from biomech.muscle.geometry import fiber_length_from_along_tendon, pennation_angle

__all__ = [
    "MuscleTendonResult", "FullyActivatedResult", "rigid_tendon", "compliant_tendon",
    "fully_activated_tendon", "damped_tendon", "linear_force_velocity_fit",
    "static_equilibrium_tendon_force", "clamp_activation", "STIFFNESS_FLOOR_FORCE",
]

#: Normalized tendon force below which the tendon stiffness is evaluated at this force.
STIFFNESS_FLOOR_FORCE = 1e-3
#: Guard on f_L in the velocity solve per family (the thesis seed: f_L > 0.1 for zajac1989).
_FL_FLOOR = {"zajac1989": 0.1}
#: Default parallel damping of the damped formulation when a muscle has none. 0.05, not
#: Millard's 0.1: the damper adds beta v~ F0 to the fiber force, and at 0.1 the closed-form MTU
#: departs from the compliant one by 4-5% F0 at half the maximum speed (at 0.05: 2-2.6%).
DEFAULT_DAMPING = 0.05


@dataclass(frozen=True)
class MuscleTendonResult:
    """Fiber and tendon quantities, arrays of shape (..., nm).

    Lengths [m], velocities [m/s] (lengthening positive), angle [rad], forces [N]:
    ``active_fiber_force`` = F0 a f_L f_V and ``passive_fiber_force`` = F0 (f_PE + beta v~)
    along the fiber; ``tendon_force`` along the tendon. ``fiber_clamped`` marks fibers held at
    their minimum length.
    """

    fiber_length: np.ndarray
    normalized_fiber_length: np.ndarray
    fiber_velocity: np.ndarray
    normalized_fiber_velocity: np.ndarray
    pennation_angle: np.ndarray
    cos_pennation: np.ndarray
    tendon_length: np.ndarray
    normalized_tendon_length: np.ndarray
    tendon_velocity: np.ndarray
    active_force_length_multiplier: np.ndarray
    passive_force_length_multiplier: np.ndarray
    force_velocity_multiplier: np.ndarray
    activation: np.ndarray
    active_fiber_force: np.ndarray
    passive_fiber_force: np.ndarray
    tendon_force: np.ndarray
    normalized_tendon_force: np.ndarray
    fiber_clamped: np.ndarray

    @property
    def fiber_force_along_tendon(self) -> np.ndarray:
        """(active + passive fiber force) cos alpha [N]."""
        return (self.active_fiber_force + self.passive_fiber_force) * self.cos_pennation


@dataclass(frozen=True)
class FullyActivatedResult:
    """Result of :func:`fully_activated_tendon`.

    ``at_full_activation``: the MTU at a = 1 (a :class:`MuscleTendonResult`);
    ``active_force_at_full_activation`` A = F0 f_L f_V cos alpha [N] and ``passive_force``
    P = F0 f_PE cos alpha [N], along the tendon; ``tendon_force`` = a A + P [N] (NaN if no
    activation was given); ``rigid`` marks muscles treated as inextensible.
    """

    at_full_activation: MuscleTendonResult
    active_force_at_full_activation: np.ndarray
    passive_force: np.ndarray
    tendon_force: np.ndarray
    rigid: np.ndarray


def clamp_activation(p, activation):
    """Activation clamped to [minimum_activation, 1] (OpenSim clampActivation; NaN minimum = 0)."""
    amin = np.nan_to_num(np.asarray(p.minimum_activation, dtype=float), nan=0.0)
    return np.clip(np.asarray(activation, dtype=float), amin, 1.0)


def fiber_damping_or_zero(p):
    return np.nan_to_num(np.asarray(p.fiber_damping, dtype=float), nan=0.0)


def _check_finite(what: str, p, **arrays) -> None:
    for key, a in arrays.items():
        bad = ~np.isfinite(a)
        if np.any(bad):
            cols = np.flatnonzero(np.any(bad.reshape(-1, bad.shape[-1]), axis=0))
            names = [str(p.names[c]) for c in cols[:8]]
            raise SolverError(f"{what}: non-finite {key} for muscle(s) {names}"
                              f"{' ...' if len(cols) > 8 else ''} (check activation, fiber length "
                              "and tendon force; f_V^-1 is singular where a f_L = 0)")


def active_force_length_floor(curves, p):
    name = getattr(curves, "name", "")
    if name == "native":
        fam = np.asarray(p.family)
        return np.where(fam == "zajac1989", _FL_FLOOR["zajac1989"], 0.0)
    return _FL_FLOOR.get(name, 0.0)


def _result(p, l_m, clamped, l_t, v_m, v_t, fl, fpe, fv, a, active, passive, f_t):
    cos = np.cos(pennation_angle(p, l_m))
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    return MuscleTendonResult(
        fiber_length=l_m, normalized_fiber_length=l_m / lopt,
        fiber_velocity=v_m, normalized_fiber_velocity=v_m / vmax,
        pennation_angle=pennation_angle(p, l_m), cos_pennation=cos,
        tendon_length=l_t, normalized_tendon_length=l_t / np.asarray(p.tendon_slack_length, float),
        tendon_velocity=v_t,
        active_force_length_multiplier=fl, passive_force_length_multiplier=fpe,
        force_velocity_multiplier=fv, activation=a,
        active_fiber_force=active, passive_fiber_force=passive,
        tendon_force=f_t, normalized_tendon_force=f_t / np.asarray(p.max_isometric_force, float),
        fiber_clamped=clamped,
    )


def broadcast_to_muscles(p, *arrays):
    shape = np.broadcast_shapes(*(np.shape(a) for a in arrays), (p.n_muscles,))
    return [np.broadcast_to(np.asarray(a, dtype=float), shape) for a in arrays]


# =========================================================================================
# rigid
# =========================================================================================
def rigid_tendon(p, l_mt, v_mt, activation, curves="native") -> MuscleTendonResult:
    """Inextensible tendon: l_T = l_s, v_M = v_MT cos alpha (0 for a fiber held at its
    minimum length, with f_V = 1). Fiber force includes parallel damping beta v~ where the
    muscle has ``fiber_damping``."""
    c = get_curves(curves)
    l_mt, v_mt, activation = broadcast_to_muscles(p, l_mt, v_mt, activation)
    a = clamp_activation(p, activation)
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    l_m, clamped = fiber_length_from_along_tendon(p, l_mt - lts)
    cos = np.cos(pennation_angle(p, l_m))
    v_m = np.where(clamped, 0.0, v_mt * cos)
    fl, _ = c.active_force_length(l_m / lopt, p)
    fpe, _ = c.passive_force_length(l_m / lopt, p)
    fv, _ = c.force_velocity(v_m / vmax, p, a)
    fv = np.where(clamped, 1.0, fv)
    f0 = np.asarray(p.max_isometric_force, float)
    active = f0 * a * fl * fv
    passive = f0 * (fpe + fiber_damping_or_zero(p) * v_m / vmax)
    f_t = (active + passive) * cos
    res = _result(p, l_m, clamped, lts + 0 * l_m, v_m, 0 * v_m, fl, fpe, fv, a, active, passive, f_t)
    _check_finite("rigid_tendon", p, tendon_force=f_t)
    return res


# =========================================================================================
# compliant
# =========================================================================================
def tendon_from_state(c, p, ft_norm):
    """Tendon length [m] and normalized stiffness df_T/dl~T for normalized tendon force."""
    lts = np.asarray(p.tendon_slack_length, float)
    l_tn, _ = c.tendon_force_length_inverse(ft_norm, p)
    _, dl_df = c.tendon_force_length_inverse(np.maximum(ft_norm, STIFFNESS_FLOOR_FORCE), p)
    return lts * l_tn, 1.0 / dl_df


def _damped_velocity(c, p, a, fl, fpe, target, beta, fv_guess_inv):
    """Solve a f_L f_V(v) + f_PE + beta v = target for v (monotone; bracketed Newton)."""
    def err(v):
        fv, dfv = c.force_velocity(v, p, a)
        return a * fl * fv + fpe + beta * v - target, a * fl * dfv + beta, fv
    lo = np.full(np.shape(target), -np.inf)
    hi = np.full(np.shape(target), np.inf)
    v = np.clip(fv_guess_inv, -1.0, 1.0)
    tol = 1e-13 * np.maximum(1.0, np.abs(target))
    for _ in range(100):
        r, dr, _ = err(v)
        done = np.abs(r) <= tol
        if np.all(done):
            break
        lo = np.where(r < 0, v, lo)
        hi = np.where(r > 0, v, hi)
        with np.errstate(divide="ignore", invalid="ignore"):
            vn = v - r / dr
        bad = ~np.isfinite(vn) | (vn <= lo) | (vn >= hi)
        bracketed = np.isfinite(lo) & np.isfinite(hi)
        with np.errstate(invalid="ignore"):
            fallback = np.where(bracketed, 0.5 * (lo + hi),
                                v - np.sign(r) * np.maximum(1.0, 2.0 * np.abs(v)))
        vn = np.where(bad, fallback, vn)
        v = np.where(done, v, vn)
        if np.all(done | (hi - lo <= 1e-15 * np.maximum(1.0, np.abs(v)))):
            break
    return v


def slack_extension(c, p):
    """Where the tendon-force state continues below zero as a slack tendon: every family but
    degroote2016, whose tendon curve itself goes negative below the slack length."""
    name = getattr(c, "name", "")
    if name == "native":
        return np.asarray(p.family) != "degroote2016"
    return name != "degroote2016"


def _fiber_state(c, p, l_mt, v_mt, a, ft_norm, velocity_law, fl_floor, hold=None, stop=None):
    """Shared core of the tendon-force-state formulations.

    ``hold``: None (OpenSim: a fiber at its minimum length does not shorten) or a boolean mask
    (nm,) of the muscles to which that rule applies; the others shorten past the clamp with
    their fiber quantities taken at the minimum length. ``stop``: None or a boolean mask,
    broadcastable to (..., nm), of fibers held (v_M = 0, f_V = 1) whatever their state. Both
    are used by :func:`biomech.muscle.simulate.simulate_mtu`, which treats the clamp as a mode
    switch.

    A state F~ < 0 of a family whose tendon carries no force when slack stands for a slack
    tendon of length l_s (1 + F~/k~0), k~0 the stiffness at ``STIFFNESS_FLOOR_FORCE`` (the one
    dF~/dt uses): the tendon force is 0, the fiber balances 0 and takes up the slack, and
    dF~/dt = k~0 v_T / l_s. That is what OpenSim's fiber-length-state muscles (Thelen,
    Millard) do with a slack tendon, and the state stays one to one with the tendon length.
    """
    f0 = np.asarray(p.max_isometric_force, float)
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    slack = (ft_norm < 0.0) & slack_extension(c, p)
    if np.any(slack):
        state = ft_norm
        ft_norm = np.where(slack, 0.0, ft_norm)
        l_t, k_t = tendon_from_state(c, p, ft_norm)
        l_t = np.where(slack, l_t + lts * state / k_t, l_t)
    else:
        l_t, k_t = tendon_from_state(c, p, ft_norm)
    l_m, clamped_len = fiber_length_from_along_tendon(p, l_mt - l_t)
    cos = np.cos(pennation_angle(p, l_m))
    l_mn = l_m / lopt
    fl, _ = c.active_force_length(l_mn, p)
    fpe, _ = c.passive_force_length(l_mn, p)
    fl_v = np.maximum(fl, fl_floor)
    vn, fv, passive_n = velocity_law(fl_v, fpe, ft_norm / cos)
    held = clamped_len & (vn <= 0.0)
    if hold is not None:
        held = held & np.asarray(hold, dtype=bool)
    if stop is not None:
        held = held | np.asarray(stop, dtype=bool)
    vn = np.where(held, 0.0, vn)
    fv = np.where(held, 1.0, fv)
    v_m = vn * vmax
    v_t = v_mt - v_m / cos
    dft = k_t * v_t / lts
    active = f0 * a * fl * fv
    passive = f0 * np.where(held, fpe, passive_n)
    res = _result(p, l_m, held, l_t, v_m, v_t, fl, fpe, fv, a, active, passive, f0 * ft_norm)
    return dft, res


def compliant_tendon(p, l_mt, v_mt, activation, normalized_tendon_force, curves="native", *,
                     hold=None, stop=None):
    """Compliant tendon with the normalized tendon force as state.

    ``hold``: None, or a boolean mask (nm,) of the muscles to which the minimum-length rule
    (a clamped fiber does not shorten) applies; ``stop``: None or a mask of fibers held
    whatever their state; see :func:`_fiber_state`.

    Returns ``(dF/dt, result)``: the state derivative [1/s], shape (..., nm), and a
    :class:`MuscleTendonResult`.
    """
    c = get_curves(curves)
    l_mt, v_mt, activation, ft = broadcast_to_muscles(p, l_mt, v_mt, activation, normalized_tendon_force)
    a = clamp_activation(p, activation)
    beta = fiber_damping_or_zero(p)
    damped = np.asarray(p.use_fiber_damping, dtype=bool) & (beta > 0)

    def law(fl, fpe, fiber_force_n):
        with np.errstate(divide="ignore", invalid="ignore"):
            fv_req = (fiber_force_n - fpe) / (a * fl)
        fv = np.where(damped, 1.0, fv_req)
        vn, _ = c.force_velocity_inverse(fv, p, a)
        if np.any(damped):
            # Millard calcDampedNormFiberVelocity, on the damped muscles only
            q = p.select(damped)
            ad, fld, fped, fd = (x[..., damped] for x in (a, fl, fpe, fiber_force_n))
            guess_fv = (fd - fped) / (np.maximum(ad, 0.01) * np.maximum(fld, 0.01))
            guess, _ = c.force_velocity_inverse(guess_fv, q, ad)
            vd = _damped_velocity(c, q, ad, fld, fped, fd, beta[damped],
                                  np.where(np.isfinite(guess), guess, 0.0))
            fvd, _ = c.force_velocity(vd, q, ad)
            vn = vn.copy()
            fv = fv.copy()
            vn[..., damped] = vd
            fv[..., damped] = fvd
        # DeGroote keeps beta out of the velocity solve but in the fiber force (OpenSim)
        return vn, fv, fpe + beta * vn

    dft, res = _fiber_state(c, p, l_mt, v_mt, a, ft, law, active_force_length_floor(c, p), hold, stop)
    _check_finite("compliant_tendon", p, fiber_velocity=res.fiber_velocity, state_derivative=dft)
    return dft, res


# =========================================================================================
# fully activated (thesis)
# =========================================================================================
def fully_activated_tendon(p, l_mt, v_mt, activation, max_normalized_tendon_force,
                           curves="native", *, hold=None, stop=None):
    """The thesis' fully-activated tendon-force state.

    ``activation`` only scales the reported tendon force (a A + P); pass None to get A and P
    alone. Returns ``(dFmax/dt, FullyActivatedResult)``. The state derivative is the compliant
    one at a = 1 without damping (0 for muscles with l_s/l_opt <= 1, which are rigid and ignore
    the state). ``hold`` and ``stop`` as in :func:`compliant_tendon`.
    """
    c = get_curves(curves)
    if activation is None:
        l_mt, v_mt, fmax = broadcast_to_muscles(p, l_mt, v_mt, max_normalized_tendon_force)
        act = None
    else:
        l_mt, v_mt, fmax, act = broadcast_to_muscles(p, l_mt, v_mt, max_normalized_tendon_force, activation)
    one = np.ones_like(fmax)

    def law(fl, fpe, fiber_force_n):
        with np.errstate(divide="ignore", invalid="ignore"):
            fv_req = (fiber_force_n - fpe) / fl
        vn, _ = c.force_velocity_inverse(fv_req, p, one)
        return vn, fv_req, fpe

    dft, full = _fiber_state(c, p, l_mt, v_mt, one, fmax, law, active_force_length_floor(c, p), hold, stop)
    rigid = (np.asarray(p.tendon_slack_length, float) / np.asarray(p.optimal_fiber_length, float)
             <= 1.0) & np.ones(np.shape(fmax), dtype=bool)
    if np.any(rigid):
        r = rigid_tendon(p.replace(fiber_damping=np.nan), l_mt, v_mt, one, curves=c)
        full = MuscleTendonResult(**{
            k: np.where(rigid, getattr(r, k), getattr(full, k))
            for k in MuscleTendonResult.__dataclass_fields__})
        dft = np.where(rigid, 0.0, dft)
    cos = full.cos_pennation
    f0 = np.asarray(p.max_isometric_force, float)
    a_force = f0 * full.active_force_length_multiplier * full.force_velocity_multiplier * cos
    p_force = f0 * full.passive_force_length_multiplier * cos
    ft = np.full(np.shape(a_force), np.nan) if act is None else clamp_activation(p, act) * a_force + p_force
    _check_finite("fully_activated_tendon", p, fiber_velocity=full.fiber_velocity,
                  state_derivative=dft)
    return dft, FullyActivatedResult(full, a_force, p_force, ft, rigid)


# =========================================================================================
# damped (closed-form MTU)
# =========================================================================================
def linear_force_velocity_fit(p, curves="native", v_limit: float = 0.5, n: int = 201):
    """Least-squares line c1 v~ + c0 through the family's f_V(v~) at a = 1 on |v~| <= v_limit.
    Returns ``(c1, c0)``, shape (nm,)."""
    c = get_curves(curves)
    v = np.linspace(-v_limit, v_limit, n)[:, None]
    fv, _ = c.force_velocity(v + np.zeros(p.n_muscles), p, np.ones(p.n_muscles))
    vm = v.mean()
    c1 = ((v - vm) * (fv - fv.mean(axis=0))).sum(axis=0) / ((v - vm) ** 2).sum()
    c0 = fv.mean(axis=0) - c1 * vm
    return c1, c0


def damped_beta(p, damping):
    if damping is not None:
        return np.broadcast_to(np.asarray(damping, dtype=float), (p.n_muscles,))
    beta = fiber_damping_or_zero(p)
    return np.where(beta > 0, beta, DEFAULT_DAMPING)


def damped_tendon(p, l_mt, v_mt, activation, normalized_tendon_force, curves="native",
                  damping=None, fit=None, *, hold=None, stop=None):
    """Closed-form MTU (linearized f_V plus parallel damper); returns ``(dF/dt, result)``.

    ``damping`` is beta (normalized by F0 and v_max l_opt), default the muscle's
    ``fiber_damping`` where positive, else 0.1. ``fit`` = (c1, c0) from
    :func:`linear_force_velocity_fit` (computed if omitted). ``hold`` and ``stop`` as in
    :func:`compliant_tendon`.
    """
    c = get_curves(curves)
    l_mt, v_mt, activation, ft = broadcast_to_muscles(p, l_mt, v_mt, activation, normalized_tendon_force)
    a = clamp_activation(p, activation)
    c1, c0 = linear_force_velocity_fit(p, c) if fit is None else fit
    beta = damped_beta(p, damping)

    def law(fl, fpe, fiber_force_n):
        vn = (fiber_force_n - fpe - a * fl * c0) / (a * fl * c1 + beta)
        return vn, c1 * vn + c0, fpe + beta * vn

    dft, res = _fiber_state(c, p, l_mt, v_mt, a, ft, law, active_force_length_floor(c, p), hold, stop)
    _check_finite("damped_tendon", p, fiber_velocity=res.fiber_velocity, state_derivative=dft)
    return dft, res


# =========================================================================================
# static equilibrium
# =========================================================================================
def static_equilibrium_tendon_force(p, l_mt, activation=1.0, formulation="compliant",
                                    curves="native", damping=None, lower=0.0, upper=5.0,
                                    tol=1e-12, max_iter=200):
    """Normalized tendon force at which tendon and fiber balance with zero fiber velocity.

    Solves F~ = (a f_L f_V(0) + f_PE) cos alpha (compliant; fully-activated: a = 1; damped:
    f_V(0) = c0) by bisection on [lower, upper] (OpenSim DeGroote: [0, 5]). Returns ``lower``
    where even the slack tendon over-balances the fiber, ``upper`` where the fiber force exceeds
    it. Shape (..., nm).
    """
    c = get_curves(curves)
    l_mt, activation = broadcast_to_muscles(p, l_mt, activation)
    if formulation == "fully-activated":
        a = np.ones_like(activation)
    elif formulation in ("compliant", "damped"):
        a = clamp_activation(p, activation)
    else:
        raise ValueError(f"formulation {formulation!r}: expected 'compliant', 'fully-activated' "
                         "or 'damped'")
    lopt = np.asarray(p.optimal_fiber_length, float)
    lts = np.asarray(p.tendon_slack_length, float)
    if formulation == "damped":
        fv0 = linear_force_velocity_fit(p, c)[1] + 0 * a
    else:
        fv0, _ = c.force_velocity(np.zeros_like(a), p, a)

    def residual(ft):
        l_tn, _ = c.tendon_force_length_inverse(ft, p)
        l_m, _ = fiber_length_from_along_tendon(p, l_mt - lts * l_tn)
        cos = np.cos(pennation_angle(p, l_m))
        fl, _ = c.active_force_length(l_m / lopt, p)
        fpe, _ = c.passive_force_length(l_m / lopt, p)
        return ft - (a * fl * fv0 + fpe) * cos

    lo = np.full(np.shape(a), float(lower))
    hi = np.full(np.shape(a), float(upper))
    r_lo = residual(lo)
    r_hi = residual(hi)
    for _ in range(max_iter):
        mid = 0.5 * (lo + hi)
        r = residual(mid)
        left = r > 0
        hi = np.where(left, mid, hi)
        lo = np.where(left, lo, mid)
        if np.all(hi - lo <= tol):
            break
    sol = 0.5 * (lo + hi)
    sol = np.where(r_lo >= 0, lower, np.where(r_hi <= 0, upper, sol))
    _check_finite("static_equilibrium_tendon_force", p, tendon_force=sol)
    return sol
