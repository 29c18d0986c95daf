"""Control-oriented forms of the musculotendon (MTU) tendon-force dynamics.

State: the normalized tendon force F~ = F_T / F0; inputs l_MT [m], v_MT [m/s] (lengthening
positive) and the activation a. Arrays have shape (..., nm), muscles last, and broadcast.

Closed-form MTU (:func:`~biomech.muscle.tendon.damped_tendon`): exact control-affine form
------------------------------------------------------------------------------------------
The damped fiber balance with the linearized force-velocity curve f_V = c1 v~ + c0 is

    a f_L (c1 v~ + c0) + f_PE + beta v~ = F~ / cos(alpha).

Solved for v~ it gives v~ = (N - a f_L c0) / (a f_L c1 + beta), N = F~/cos(alpha) - f_PE,
which is a Moebius (not affine) function of a, so dF~/dt is *not* affine in the activation
itself. It is exactly affine in the active fiber force of the linearized curve,

    u = a f_L (c1 v~ + c0)          (normalized by F0, along the fiber),

because the balance then reads u + f_PE + beta v~ = F~/cos(alpha), i.e. v~ = (N - u)/beta:

    dF~/dt = f(F~, l_MT, v_MT) + g(F~, l_MT) u,
    f = (k~T / l_s) (v_MT - v_max N / (beta cos(alpha))),   g = k~T v_max / (l_s beta cos(alpha)),

with k~T = df_T/dl~T (at the same force floor as the MTU layer) and v_max = v~max l_opt.
g > 0 everywhere (beta > 0), so the input never loses authority. The input and the activation
are one to one for a given state: u(a) = a f_L K / (a f_L c1 + beta), K = c1 N + beta c0, and
a(u) = beta u / (f_L (K - c1 u)) (monotone in a, increasing where K > 0); so a controller is
designed on u and maps back to a. (Where K <= 0 the line c1 v~ + c0 is negative at every
activation, i.e. the fiber shortens faster than where the line crosses zero; more activation
would only push, an artifact of the line, and the controllers' map
:meth:`~biomech.control.closed_form_mtu.ClosedFormMTU.activation_from_input` then returns the
lowest activation.) Substituting u(a) reproduces the MTU layer's derivative
(to round-off; the tests hold it to 1e-12). One exception, as in the MTU layer: a fiber at its
minimum length that would shorten is held (v~ = 0) and dF~/dt = k~T v_MT / l_s there, whatever
the input (:attr:`ClosedFormAffine.at_minimum_length` flags where this can happen).

Full compliant model (:func:`~biomech.muscle.tendon.compliant_tendon`): local linearization
---------------------------------------------------------------------------------------
dF~/dt = phi(F~, a; l_MT, v_MT) is linearized about (F~0, a0):
dF~/dt ~ phi0 + d_force (F~ - F~0) + d_activation (a - a0), i.e. the local affine form
f + g a with g = d_activation and f = phi0 - g a0 (:class:`CompliantLinearization`). The partial
derivatives follow the MTU layer's computation by the chain rule (tendon length, fixed-width
pennation, f_L, f_PE, inverse force-velocity or Millard's damped balance); the one term the curve
interface has no derivative for, the slope of the tendon stiffness dk~T/dF~, is a central
difference of the curve's analytic first derivative.

Activation dynamics in front (optional first-order stage): da/dt = r(a, e) for excitation e
(:func:`~biomech.muscle.activation.activation_derivative`); :func:`activation_linearization`
gives dr/da and dr/de, so the cascade (a, F~) with input e has the lower-triangular Jacobian
[[dr/da, 0], [dphi/da, dphi/dF~]] and input matrix [dr/de, 0] (:func:`linearize_mtu`).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from biomech.errors import DataError, SolverError
from biomech.muscle.activation import activation_models as _activation_models
from biomech.muscle.activation import activation_derivative, excitation_from_activation
from biomech.muscle.curves import get_curves
from biomech.muscle.geometry import (fiber_length_from_along_tendon, pennation_angle,
                                     pennation_minimum_fiber_length)
from biomech.muscle.tendon import (STIFFNESS_FLOOR_FORCE, broadcast_to_muscles, damped_beta, fiber_damping_or_zero,
                                   active_force_length_floor, slack_extension, tendon_from_state,
                                   clamp_activation, compliant_tendon, linear_force_velocity_fit)

__all__ = ["ClosedFormAffine", "closed_form_affine", "CompliantLinearization",
           "compliant_linearization", "activation_linearization", "ActivationDynamics", "MTULinearization",
           "linearize_mtu"]

#: Relative step of the central difference of the tendon curve's first derivative.
_STIFFNESS_SLOPE_STEP = 1e-6


def _amin(p):
    return np.nan_to_num(np.asarray(p.minimum_activation, dtype=float), nan=0.0)


@dataclass(frozen=True)
class _StateGeometry:
    """What the tendon-force state and l_MT fix, independently of the activation."""

    tendon_force: np.ndarray      # F~ carried (0 where the state stands for a slack tendon)
    slack: np.ndarray             # state < 0 of a family whose slack tendon carries no force
    tendon_length: np.ndarray     # [m]
    stiffness: np.ndarray         # k~T at max(F~, floor)
    along_tendon: np.ndarray      # l_MT - l_T [m]
    fiber_length: np.ndarray      # [m]
    at_minimum_length: np.ndarray
    cos_pennation: np.ndarray
    fl: np.ndarray                # f_L (unfloored)
    fl_velocity: np.ndarray       # f_L as the velocity law uses it (floored for zajac1989)
    fpe: np.ndarray


def _state_geometry(c, p, l_mt, ft_norm) -> _StateGeometry:
    """The first half of the MTU layer's ``_fiber_state`` (biomech.muscle.tendon), verbatim."""
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    slack = (ft_norm < 0.0) & slack_extension(c, p)
    state = ft_norm
    ft = np.where(slack, 0.0, ft_norm)
    l_t, k_t = tendon_from_state(c, p, ft)
    l_t = np.where(slack, l_t + lts * state / k_t, l_t)
    lat = l_mt - l_t
    l_m, clamped = fiber_length_from_along_tendon(p, lat)
    cos = np.cos(pennation_angle(p, l_m))
    fl, _ = c.active_force_length(l_m / lopt, p)
    fpe, _ = c.passive_force_length(l_m / lopt, p)
    fl_v = np.maximum(fl, active_force_length_floor(c, p))
    return _StateGeometry(ft, slack, l_t, k_t, lat, l_m, clamped, cos, fl, fl_v, fpe)


# =========================================================================================
# closed-form MTU: exact control-affine form
# =========================================================================================
@dataclass(frozen=True)
class ClosedFormAffine:
    """Exact control-affine form of the closed-form MTU at one state, arrays (..., nm).

    ``drift`` f and ``gain`` g [1/s]: dF~/dt = f + g u for the input u (normalized active fiber
    force a f_L (c1 v~ + c0)); ``hold_derivative`` k~T v_MT / l_s [1/s], the derivative of a fiber
    held at its minimum length (where ``at_minimum_length`` and u >= N); ``fl`` (f_L as the
    velocity law uses it), ``net`` N = F~/cos(alpha) - f_PE, ``beta``, ``c1``, ``c0`` and
    ``minimum_activation``: what the maps between u and a need. Methods are vectorized.
    """

    drift: np.ndarray
    gain: np.ndarray
    hold_derivative: np.ndarray
    at_minimum_length: np.ndarray
    fl: np.ndarray
    net: np.ndarray
    beta: np.ndarray
    c1: np.ndarray
    c0: np.ndarray
    minimum_activation: np.ndarray

    @property
    def authority(self) -> np.ndarray:
        """K = c1 N + beta c0: u(a) = a f_L K/(a f_L c1 + beta) has the sign of K."""
        return self.c1 * self.net + self.beta * self.c0

    def input_from_activation(self, activation) -> np.ndarray:
        """u(a) for the activation clamped as the MTU layer clamps it ([a_min, 1])."""
        a = np.clip(np.asarray(activation, float), self.minimum_activation, 1.0)
        afl = a * self.fl
        return afl * self.authority / (afl * self.c1 + self.beta)

    def activation_from_input(self, u) -> np.ndarray:
        """a(u) = beta u / (f_L (K - c1 u)), unclipped; NaN where u is not reachable by any
        a >= 0 of this state (K - c1 u of the wrong sign, or f_L = 0)."""
        u = np.asarray(u, float)
        den = self.fl * (self.authority - self.c1 * u)
        with np.errstate(divide="ignore", invalid="ignore"):
            a = self.beta * u / den
        return np.where(a >= 0, a, np.nan)

    def input_range(self, lowest_activation=None):
        """(u_lo, u_hi): the inputs reachable with a in [max(a_min, lowest), 1], ordered."""
        lo = self.minimum_activation if lowest_activation is None else np.maximum(
            self.minimum_activation, lowest_activation)
        u0, u1 = self.input_from_activation(lo), self.input_from_activation(1.0)
        return np.minimum(u0, u1), np.maximum(u0, u1)

    def derivative(self, u) -> np.ndarray:
        """dF~/dt [1/s] for input u: f + g u, or the held-fiber derivative."""
        u = np.asarray(u, float)
        held = self.at_minimum_length & (self.net - u <= 0.0)
        # f + g u written as k~T v_MT / l_s + g (u - N): the same number with less cancellation
        return np.where(held, self.hold_derivative,
                        self.hold_derivative + self.gain * (u - self.net))

    def derivative_at_activation(self, activation) -> np.ndarray:
        """dF~/dt [1/s] at activation a (equal to the MTU layer's ``damped_tendon``)."""
        return self.derivative(self.input_from_activation(activation))


def closed_form_affine(p, l_mt, v_mt, normalized_tendon_force, curves="native", damping=None,
                       fit=None) -> ClosedFormAffine:
    """Exact control-affine form dF~/dt = f + g u of the closed-form MTU (module docstring).

    Same arguments and conventions as :func:`~biomech.muscle.tendon.damped_tendon` (without
    the activation): ``damping`` beta (default the muscle's ``fiber_damping`` where positive,
    else 0.1), ``fit`` = (c1, c0) of :func:`~biomech.muscle.tendon.linear_force_velocity_fit`.
    Raises :class:`~biomech.errors.SolverError` naming the muscles where f or g is not finite.
    """
    c = get_curves(curves)
    l_mt, v_mt, ft = broadcast_to_muscles(p, l_mt, v_mt, normalized_tendon_force)
    c1, c0 = linear_force_velocity_fit(p, c) if fit is None else fit
    beta = damped_beta(p, damping)
    s = _state_geometry(c, p, l_mt, ft)
    lts = np.asarray(p.tendon_slack_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * np.asarray(p.optimal_fiber_length, float)
    ks = s.stiffness / lts
    net = s.tendon_force / s.cos_pennation - s.fpe
    gain = ks * vmax / (beta * s.cos_pennation)
    drift = ks * v_mt - gain * net
    shape = np.shape(ft)
    out = ClosedFormAffine(
        drift=drift, gain=gain, hold_derivative=ks * v_mt, at_minimum_length=s.at_minimum_length,
        fl=s.fl_velocity, net=net, beta=np.broadcast_to(beta, shape),
        c1=np.broadcast_to(np.asarray(c1, float), shape), c0=np.broadcast_to(np.asarray(c0, float), shape),
        minimum_activation=np.broadcast_to(_amin(p), shape))
    _check("closed_form_affine", p, drift=drift, gain=gain)
    return out


def _check(what, p, **arrays):
    for key, a in arrays.items():
        bad = ~np.isfinite(a)
        if np.any(bad):
            cols = np.flatnonzero(np.any(bad.reshape(-1, bad.shape[-1]), axis=0))
            names = [str(p.names[k]) for k in cols[:8]]
            raise SolverError(f"{what}: non-finite {key} for muscle(s) {names}"
                              f"{' ...' if len(cols) > 8 else ''} (check the tendon force state "
                              "and the MTU length)")


# =========================================================================================
# compliant MTU: local linearization
# =========================================================================================
@dataclass(frozen=True)
class CompliantLinearization:
    """Local linearization of the compliant MTU at (F~0, a0), arrays (..., nm).

    ``derivative`` dF~/dt at the point [1/s]; ``d_activation`` d(dF~/dt)/da [1/s];
    ``d_force`` d(dF~/dt)/dF~ [1/s]; ``activation`` a0 and ``normalized_tendon_force`` F~0.
    Derivatives are one-sided (the right-hand ones) at the curves' kinks and zero where the
    activation is clamped (a0 outside (a_min, 1)) or the fiber is held at its minimum length.
    """

    derivative: np.ndarray
    d_activation: np.ndarray
    d_force: np.ndarray
    activation: np.ndarray
    normalized_tendon_force: np.ndarray

    @property
    def gain(self) -> np.ndarray:
        """g of the local affine form dF~/dt ~ f + g a (= ``d_activation``) [1/s]."""
        return self.d_activation

    @property
    def drift(self) -> np.ndarray:
        """f of the local affine form dF~/dt ~ f + g a at F~0 [1/s]."""
        return self.derivative - self.d_activation * self.activation

    def predict(self, activation, normalized_tendon_force=None) -> np.ndarray:
        """The linear model's dF~/dt [1/s] at (F~, a) near the linearization point."""
        ft = self.normalized_tendon_force if normalized_tendon_force is None else normalized_tendon_force
        return (self.derivative + self.d_activation * (np.asarray(activation, float) - self.activation)
                + self.d_force * (np.asarray(ft, float) - self.normalized_tendon_force))


def _thelen_mask(c, p):
    name = getattr(c, "name", "")
    if name == "native":
        return np.asarray(p.family) == "thelen2003"
    return np.full(p.n_muscles, name == "thelen2003")


def compliant_linearization(p, l_mt, v_mt, activation, normalized_tendon_force,
                            curves="native") -> CompliantLinearization:
    """Linearize :func:`~biomech.muscle.tendon.compliant_tendon` in the state and the activation.

    Arguments as ``compliant_tendon``. Analytic chain rule through the MTU layer's computation
    (see the module docstring); Thelen's activation-dependent v_max (v~ = (0.25 + 0.75 a) w(f_V))
    and Millard's damped balance a f_L f_V(v~) + f_PE + beta v~ = F~/cos(alpha) are included.
    """
    c = get_curves(curves)
    l_mt, v_mt, activation, ft = broadcast_to_muscles(p, l_mt, v_mt, activation, normalized_tendon_force)
    deriv, res = compliant_tendon(p, l_mt, v_mt, activation, ft, curves=c)
    a = clamp_activation(p, activation)
    s = _state_geometry(c, p, l_mt, ft)
    lts = np.asarray(p.tendon_slack_length, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    beta = fiber_damping_or_zero(p)
    damped = np.asarray(p.use_fiber_damping, dtype=bool) & (beta > 0)
    cos, l_m, ks = s.cos_pennation, s.fiber_length, s.stiffness / lts
    vn = res.normalized_fiber_velocity
    held = res.fiber_clamped
    active_a = (activation > _amin(p)) & (activation < 1.0)

    # --- d/dF~ of the geometry ------------------------------------------------------------
    _, dx = c.tendon_force_length_inverse(s.tendon_force, p)             # dl~T/dF~ at F~
    _, dx0 = c.tendon_force_length_inverse(np.full(np.shape(ft), STIFFNESS_FLOOR_FORCE), p)
    dlt = lts * np.where(s.slack, dx0, dx)                                # dl_T/dF~
    mx = np.asarray(p.maximum_pennation_angle, float)
    with np.errstate(invalid="ignore"):
        lmin_at = np.where(np.isfinite(mx), pennation_minimum_fiber_length(p) * np.cos(mx), -np.inf)
    free_len = (s.along_tendon >= lmin_at) & ~s.at_minimum_length  # l_M = sqrt(w^2 + l_AT^2)
    dlm = np.where(free_len, -(s.along_tendon / l_m) * dlt, 0.0)         # dl_M/dF~
    alpha = res.pennation_angle
    alpha_free = (alpha > 0) & ~(np.isfinite(mx) & (alpha >= mx))
    sin = np.sin(alpha)
    dcos = np.where(alpha_free, sin * sin / (l_m * cos) * dlm, 0.0)      # d cos(alpha)/dF~
    _, dfl = c.active_force_length(l_m / lopt, p)
    _, dfpe = c.passive_force_length(l_m / lopt, p)
    dfl = dfl * dlm / lopt
    dfpe = dfpe * dlm / lopt
    dfl_v = np.where(s.fl >= s.fl_velocity, dfl, 0.0)
    # d(F~/cos)/dF~ (0 where the state is a slack tendon carrying no force)
    dload = np.where(s.slack, 0.0, 1.0 / cos - s.tendon_force * dcos / cos ** 2)
    # stiffness slope: central difference of the curve's first derivative (F~ > floor only)
    fk = np.maximum(s.tendon_force, STIFFNESS_FLOOR_FORCE)
    h = _STIFFNESS_SLOPE_STEP * np.maximum(1.0, np.abs(fk))
    _, dxp = c.tendon_force_length_inverse(fk + h, p)
    _, dxm = c.tendon_force_length_inverse(np.maximum(fk - h, STIFFNESS_FLOOR_FORCE), p)
    hm = fk - np.maximum(fk - h, STIFFNESS_FLOOR_FORCE)
    dk = np.where((s.tendon_force > STIFFNESS_FLOOR_FORCE) & ~s.slack,
                  (1.0 / dxp - 1.0 / dxm) / (h + hm), 0.0)

    # --- fiber velocity partials ------------------------------------------------------------
    fv = res.force_velocity_multiplier
    load_n = s.tendon_force / cos - s.fpe
    afl = a * s.fl_velocity
    with np.errstate(divide="ignore", invalid="ignore"):
        fr = load_n / afl
    _, dv_df = c.force_velocity_inverse(fr, p, a)
    thelen = _thelen_mask(c, p)
    kfac = 0.25 + 0.75 * a
    dvn_da_undamped = dv_df * (-fr / a) + np.where(thelen, 0.75 * vn / kfac, 0.0)
    dvn_dF_undamped = dv_df * ((dload - dfpe) / afl - fr * dfl_v / s.fl_velocity)
    # damped (Millard): d/dv of the residual a fl fV'(v) + beta
    _, dfv_dv = c.force_velocity(vn, p, a)
    dres = afl * dfv_dv + beta
    with np.errstate(divide="ignore", invalid="ignore"):
        dvn_da_damped = -s.fl_velocity * fv / dres
        dvn_dF_damped = (dload - dfpe - a * fv * dfl_v) / dres
    dvn_da = np.where(damped, dvn_da_damped, dvn_da_undamped)
    dvn_dF = np.where(damped, dvn_dF_damped, dvn_dF_undamped)
    dvn_da = np.where(held | ~active_a, 0.0, dvn_da)
    dvn_dF = np.where(held, 0.0, dvn_dF)

    # dF~/dt = ks (v_MT - vmax vn / cos)
    d_act = -ks * vmax * dvn_da / cos
    v_t = v_mt - vmax * vn / cos
    d_force = dk / lts * v_t - ks * vmax * (dvn_dF / cos - vn * dcos / cos ** 2)
    _check("compliant_linearization", p, d_activation=d_act, d_force=d_force)
    return CompliantLinearization(deriv, d_act, d_force, np.asarray(activation, float), ft)


# =========================================================================================
# activation stage
# =========================================================================================
def activation_linearization(p, activation, excitation, model: str = "native"):
    """(dr/da, dr/de) [1/s] of the activation dynamics r = da/dt
    (:func:`~biomech.muscle.activation.activation_derivative`), analytic, shape (..., nm).

    first_order: right-hand derivatives at e = a (where the time constant switches) and dr/da
    without the clamp's contribution outside (a_min, 1) (the clamped activation does not move).
    """
    a, e = np.broadcast_arrays(np.asarray(activation, float), np.asarray(excitation, float),
                               np.zeros(p.n_muscles))[:2]
    which = _activation_models(p, model)
    dr_da, dr_de = np.empty(a.shape), np.empty(a.shape)
    for name in np.unique(which):
        m = which == name
        q = p.select(m)
        am, em = a[..., m], e[..., m]
        ta = np.asarray(q.activation_time_constant, float)
        td = np.asarray(q.deactivation_time_constant, float)
        if name == "first_order":
            amin = _amin(q)
            inside = (am > amin) & (am < 1.0)
            ac = np.clip(am, amin, 1.0)
            z = 0.5 + 1.5 * ac
            up = em > ac
            tau = np.where(up, ta * z, td / z)
            dtau_da = np.where(up, 1.5 * ta, -1.5 * td / z ** 2)
            dr_de[..., m] = 1.0 / tau
            dr_da[..., m] = np.where(inside, -1.0 / tau - (em - ac) * dtau_da / tau ** 2, 0.0)
        elif name == "thelen2003_deprecated":
            tau = np.where(em >= am, ta, td)
            dr_de[..., m] = 1.0 / tau
            dr_da[..., m] = -1.0 / tau
        else:
            b = np.nan_to_num(np.asarray(q.activation_dynamics_smoothing, float), nan=0.1)
            z = 0.5 + 1.5 * am
            th = np.tanh(b * (em - am))
            f = 0.5 * th
            df = 0.5 * b * (1.0 - th * th)          # df/de = -df/da
            hz = (f + 0.5) / (ta * z) + (0.5 - f) * z / td
            dh_de = df * (1.0 / (ta * z) - z / td)
            dh_da = -dh_de - 1.5 * (f + 0.5) / (ta * z * z) + 1.5 * (0.5 - f) / td
            dr_de[..., m] = dh_de * (em - am) + hz
            dr_da[..., m] = dh_da * (em - am) - hz
    return dr_da, dr_de


class ActivationDynamics:
    """The activation stage of nm muscles, compiled once: rate, inverse and linearization.

    ``ActivationDynamics(p, model='native')``. :meth:`rate` equals
    :func:`~biomech.muscle.activation.activation_derivative`, :meth:`excitation` equals
    :func:`~biomech.muscle.activation.excitation_from_activation` and :meth:`linearization`
    :func:`activation_linearization`; when every muscle uses the 'first_order' model
    (Thelen2003, Millard2012) they run as a few numpy operations on precomputed constants,
    otherwise they call the generic functions. (nm,) arrays.
    """

    def __init__(self, p, model: str = "native"):
        self.p, self.model = p, model
        which = _activation_models(p, model)
        self.fused = bool(np.all(which == "first_order"))
        self._amin = _amin(p)
        self._ta = np.asarray(p.activation_time_constant, float).copy()
        self._td = np.asarray(p.deactivation_time_constant, float).copy()

    def rate(self, activation, excitation):
        """da/dt [1/s]."""
        if not self.fused:
            return activation_derivative(self.p, activation, excitation, self.model)
        ac = np.minimum(np.maximum(activation, self._amin), 1.0)
        z = 0.5 + 1.5 * ac
        tau = np.where(excitation > ac, self._ta * z, self._td / z)
        return (excitation - ac) / tau

    def excitation(self, activation, rate):
        """The excitation giving da/dt = ``rate`` at ``activation``."""
        if not self.fused:
            return excitation_from_activation(self.p, activation, rate, self.model)
        ac = np.minimum(np.maximum(activation, self._amin), 1.0)
        z = 0.5 + 1.5 * ac
        return ac + rate * np.where(rate > 0, self._ta * z, self._td / z)

    def linearization(self, activation, excitation):
        """(dr/da, dr/de) [1/s] (:func:`activation_linearization`)."""
        return activation_linearization(self.p, activation, excitation, self.model)


@dataclass(frozen=True)
class MTULinearization:
    """Linearization of the cascade (activation stage, tendon) with state x = (a, F~) and input
    the excitation e, arrays (..., nm): dx/dt ~ rates + A (x - x0) + B (e - e0) with
    A = [[da_da, 0], [dF_da, dF_dF]] and B = [da_de, 0] [1/s]; ``rates`` = (da/dt, dF~/dt)."""

    activation_rate: np.ndarray
    force_rate: np.ndarray
    da_da: np.ndarray
    da_de: np.ndarray
    dF_da: np.ndarray
    dF_dF: np.ndarray

    def state_matrix(self) -> np.ndarray:
        """A as (..., nm, 2, 2)."""
        z = np.zeros_like(self.da_da)
        return np.stack([np.stack([self.da_da, z], -1), np.stack([self.dF_da, self.dF_dF], -1)], -2)

    def input_matrix(self) -> np.ndarray:
        """B as (..., nm, 2, 1)."""
        return np.stack([self.da_de, np.zeros_like(self.da_de)], -1)[..., None]


def linearize_mtu(p, l_mt, v_mt, activation, normalized_tendon_force, excitation,
                  curves="native", activation_model: str = "native") -> MTULinearization:
    """Linearize the compliant MTU with its first-order activation stage in front
    (:func:`compliant_linearization` and :func:`activation_linearization`)."""
    if excitation is None:
        raise DataError("linearize_mtu: the excitation is needed (the activation stage's input)")
    lin = compliant_linearization(p, l_mt, v_mt, activation, normalized_tendon_force, curves)
    rate = activation_derivative(p, activation, excitation, activation_model)
    da_da, da_de = activation_linearization(p, activation, excitation, activation_model)
    return MTULinearization(rate, lin.derivative, da_da, da_de, lin.d_activation, lin.d_force)
