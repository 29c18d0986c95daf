"""Tendon-force controllers designed on the closed-form MTU.

Each controller is built from a :class:`~biomech.control.closed_form_mtu.ClosedFormMTU` (the
controller's internal model of the muscles), its gains and the loop period ``dt`` [s], and is
then called once per loop tick:

    command = controller(l_mt, v_mt, force, target, target_rate)

with the MTU length l_MT [m] and lengthening speed v_MT [m/s], the measured tendon force [N],
the target tendon force [N] and its rate [N/s]; floats for a scalar model (one muscle), else
(nm,) arrays. The command is the activation, or the excitation when an
:class:`ActivationStage` is given. Forces are normalized by the model's F0 inside, so the gains
are those of the normalized error e = (target - force)/F0.

:func:`feedback_linearization`
    Exact feedback linearization of the closed-form MTU in its affine input u (see
    :mod:`biomech.control.affine`): u = (nu - f)/g with the outer proportional-integral loop
    nu = dF~_ref/dt + kp e + ki int(e), so that on the closed-form plant the error obeys
    e'' + kp e' + ki e = 0 while unsaturated; u is mapped back to the activation.
:func:`pi_feedforward`
    a = a_ff + kp e + ki int(e), with the model-based feed-forward a_ff: the activation at
    which the closed-form model at the *target* force has the target's rate.

Saturation and anti-windup (both): the activation is limited to [max(0, a_min), 1] (within
[0, 1]; the MTU layer clamps to [a_min, 1] anyway) and the excitation of the activation stage
to [0, 1]. The integrator is frozen while the command is saturated in the direction the error
pushes it (conditional integration), so it cannot wind up while, e.g., the target is below the
force the muscle can relax to.
"""
from __future__ import annotations

import numpy as np

from biomech.errors import DataError
from biomech.control.affine import ActivationDynamics

__all__ = ["ForceController", "ActivationStage", "feedback_linearization", "pi_feedforward"]


class ActivationStage:
    """Excitation from an activation command through the inverse first-order activation dynamics.

    ``ActivationStage(p, dt, time_constant=0.004, activation_model='native')``. Each call
    ``stage(a_cmd)`` returns ``(excitation, side)``: the excitation e in [0, 1] for which the
    activation estimate a^ moves as da/dt = (a_cmd - a_cmd_prev)/dt + (a_cmd - a^)/tau
    (:func:`~biomech.muscle.activation.excitation_from_activation`), and side = +1 / -1 where e
    was limited at 1 / 0. The estimate a^ is an observer: the activation model integrated over
    dt (RK4) with the excitation sent. (nm,) arrays.
    """

    def __init__(self, p, dt: float, time_constant: float = 0.004, activation_model: str = "native"):
        if dt <= 0 or time_constant <= 0:
            raise DataError(f"ActivationStage: dt ({dt}) and time_constant ({time_constant}) must be > 0 s")
        self.p, self.dt, self.time_constant = p, float(dt), float(time_constant)
        self.activation_model = activation_model
        self._dynamics = ActivationDynamics(p, activation_model)
        self.reset(np.nan_to_num(np.asarray(p.minimum_activation, float), nan=0.0))

    def reset(self, activation) -> None:
        """Set the activation estimate (and the previous command) to ``activation``."""
        a = np.broadcast_to(np.asarray(activation, float), (self.p.n_muscles,)).copy()
        self.activation = a
        self._previous = a.copy()

    def _rate(self, a, e):
        return self._dynamics.rate(a, e)

    def __call__(self, activation_command):
        a_cmd = np.asarray(activation_command, float)
        a = self.activation
        rate = (a_cmd - self._previous) / self.dt + (a_cmd - a) / self.time_constant
        e_raw = self._dynamics.excitation(a, rate)
        e = np.clip(e_raw, 0.0, 1.0)
        side = np.where(e_raw > 1.0, 1.0, np.where(e_raw < 0.0, -1.0, 0.0))
        h = self.dt
        k1 = self._rate(a, e)
        k2 = self._rate(a + 0.5 * h * k1, e)
        k3 = self._rate(a + 0.5 * h * k2, e)
        k4 = self._rate(a + h * k3, e)
        self.activation = a + h / 6.0 * (k1 + 2.0 * k2 + 2.0 * k3 + k4)
        self._previous = a_cmd.copy()
        return e, side


class ForceController:
    """A tendon-force controller (built by :func:`feedback_linearization` or
    :func:`pi_feedforward`); see the module docstring for the call.

    Attributes after each call: ``activation_command`` (the saturated activation),
    ``saturation`` (+1 / -1 / 0: limited from above / below / not), ``integral`` (the
    integrator state, normalized force x s). :meth:`reset` sets the integrator (default 0) and
    the activation stage's estimate.
    """

    kind = ""

    def __init__(self, model, kp: float, ki: float, dt: float, stage: ActivationStage | None = None,
                 anti_windup: bool = True):
        if dt <= 0:
            raise DataError(f"{type(self).__name__}: dt must be > 0 s, got {dt}")
        if stage is not None and model.scalar:
            raise DataError(f"{type(self).__name__}: the activation stage works on arrays; build the "
                            "model with ClosedFormMTU(p, scalar=False)")
        self.model, self.kp, self.ki, self.dt = model, float(kp), float(ki), float(dt)
        self.stage, self.anti_windup = stage, bool(anti_windup)
        self._inv_f0 = 1.0 / model.f0
        o = model.ops
        self._lowest = o.maximum(model.minimum_activation, 0.0)
        self.reset()

    def reset(self, integral=0.0, activation=None) -> None:
        zero = 0.0 if self.model.scalar else np.zeros(self.model.n_muscles)
        self.integral = zero + integral
        self.activation_command = zero + (self._lowest if activation is None else activation)
        self.saturation = zero
        if self.stage is not None:
            self.stage.reset(self.activation_command)

    @property
    def output(self) -> str:
        """'excitation' with an activation stage, else 'activation'."""
        return "activation" if self.stage is None else "excitation"

    def _activation(self, l_mt, v_mt, fn, en, rate_n, target_n):
        raise NotImplementedError

    def __call__(self, l_mt, v_mt, force, target, target_rate):
        inv = self._inv_f0
        fn = force * inv
        en = (target - force) * inv
        a, side = self._activation(l_mt, v_mt, fn, en, target_rate * inv, target * inv)
        self.activation_command = a
        command = a
        if self.stage is not None:
            command, side_e = self.stage(a)
            side = np.where(side != 0.0, side, side_e)
        self.saturation = side
        if self.anti_windup:
            # conditional integration: no integration while saturated in the error's direction
            self.integral = self.integral + self.model.ops.where(side * en > 0.0, 0.0, en * self.dt)
        else:
            self.integral = self.integral + en * self.dt
        return command


class _FeedbackLinearization(ForceController):
    kind = "feedback-linearization"

    def _activation(self, l_mt, v_mt, fn, en, rate_n, target_n):
        m = self.model
        t = m.terms(l_mt, v_mt, fn)
        nu = rate_n + self.kp * en + self.ki * self.integral
        u = (nu - t.drift) / t.gain
        return m.activation_from_input(t, u, self._lowest)


class _PIFeedforward(ForceController):
    kind = "pi-feedforward"

    def _activation(self, l_mt, v_mt, fn, en, rate_n, target_n):
        m, o = self.model, self.model.ops
        t = m.terms(l_mt, v_mt, target_n)
        a_ff, _ = m.activation_from_input(t, (rate_n - t.drift) / t.gain, self._lowest)
        a = a_ff + self.kp * en + self.ki * self.integral
        side = o.where(a > 1.0, 1.0, o.where(a < self._lowest, -1.0, 0.0))
        return o.clip(a, self._lowest, 1.0), side


def feedback_linearization(model, kp: float = 200.0, ki: float = 10000.0, dt: float = 1e-3,
                           stage: ActivationStage | None = None, anti_windup: bool = True) -> ForceController:
    """Feedback linearization of the closed-form MTU with a PI outer loop on tendon force.

    ``model`` a :class:`~biomech.control.closed_form_mtu.ClosedFormMTU`; ``kp`` [1/s] and
    ``ki`` [1/s^2] set the error dynamics e'' + kp e' + ki e = 0 (defaults: a double pole at
    100 rad/s); ``dt`` the loop period [s]; ``stage`` an optional :class:`ActivationStage`
    (then the command is the excitation). Returns a :class:`ForceController`.
    """
    return _FeedbackLinearization(model, kp, ki, dt, stage, anti_windup)


def pi_feedforward(model, kp: float = 4.0, ki: float = 200.0, dt: float = 1e-3,
                   stage: ActivationStage | None = None, anti_windup: bool = True) -> ForceController:
    """PI on tendon force around the closed-form model's feed-forward activation.

    a = a_ff + kp e + ki int(e) with e = (target - force)/F0: ``kp`` [activation per unit
    normalized force], ``ki`` [1/s per unit normalized force]; a_ff solves f + g u(a_ff) =
    dF~_ref/dt at the target force (exact for the closed-form model). Other arguments as
    :func:`feedback_linearization`.
    """
    return _PIFeedforward(model, kp, ki, dt, stage, anti_windup)
