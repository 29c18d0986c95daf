"""Closed-loop simulation of tendon-force control: a fixed-rate controller on an MTU plant.

:func:`simulate_closed_loop` runs a controller (:mod:`biomech.control.controllers`) at a fixed
period ``dt`` (default 1 ms, a 1 kHz loop) against an :class:`MTUPlant` whose MTU length follows
an :class:`MTUTrajectory`. The command is held over each period (zero-order hold); the plant is
integrated over the period in ``substeps`` steps of the two-stage Rosenbrock method ROS2
(Verwer et al. 1999, SIAM J Sci Comput 20:1456; gamma = 1 + 1/sqrt(2), L-stable, second order
for any Jacobian approximation). The Jacobian is the diagonal of the state derivative (each
muscle's states depend on themselves only; the activation does not depend on the force),
by one-sided differences, its positive entries set to 0; the stiff compliant tendon at low
activation (d(dF~/dt)/dF~ down to -3e4 1/s for the soleus) is integrated without the step
restriction of an explicit method.

Plants: 'damped', the closed-form MTU (:class:`~biomech.control.closed_form_mtu.ClosedFormMTU`;
activation as input by default), and 'compliant', the full compliant MTU
(:func:`~biomech.muscle.tendon.compliant_tendon`, through the fused
:class:`~biomech.muscle.fast_compliant.CompliantDerivative` where it applies) with first-order
activation dynamics in front by default (excitation as input).

Units: SI; forces in N outside, normalized by F0 in the plant state. Per-column arrays are
(nt, nc), time first; a column is a muscle or, with repeated parameters, a test case.
"""
from __future__ import annotations

import math
import time as _time
from dataclasses import dataclass

import numpy as np
from scipy.interpolate import CubicHermiteSpline, CubicSpline, PchipInterpolator

from biomech.control.affine import ActivationDynamics
from biomech.control.closed_form_mtu import ClosedFormMTU
from biomech.errors import DataError, SolverError
from biomech.muscle.tendon import compliant_tendon
from biomech.muscle.fast_compliant import CompliantDerivative

__all__ = ["MTUTrajectory", "MTUPlant", "ClosedLoopResult", "simulate_closed_loop", "PLANTS"]

#: Plant tendon formulations.
PLANTS = ("damped", "compliant")
_GAMMA = 1.0 + 1.0 / math.sqrt(2.0)


def _columns(x, nt, what):
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] != nt:
        raise DataError(f"MTUTrajectory: {what} must have shape ({nt},) or ({nt}, nc), got {np.shape(x)}")
    if not np.all(np.isfinite(a)):
        raise DataError(f"MTUTrajectory: {what} holds NaN or inf")
    return a


class MTUTrajectory:
    """Prescribed MTU length and target tendon force over time, for nc columns.

    ``MTUTrajectory(time, mtu_length, target_force, mtu_speed=None, target_rate=None)``:
    ``time`` (nt,) strictly increasing [s]; ``mtu_length`` [m] and ``target_force`` [N] of shape
    (nt,) or (nt, nc) (columns broadcast). With ``mtu_speed`` [m/s] the length is the cubic
    Hermite interpolant of (length, speed), else a not-a-knot cubic spline whose derivative is
    the speed. With ``target_rate`` [N/s] the target is the Hermite interpolant of (force,
    rate), else the shape-preserving PCHIP interpolant (no overshoot, so a non-negative target
    stays non-negative) and its derivative. The methods take times (n,) and return (n, nc).
    """

    def __init__(self, time, mtu_length, target_force, mtu_speed=None, target_rate=None):
        t = np.asarray(time, dtype=float)
        if t.ndim != 1 or t.size < 2 or not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
            raise DataError("MTUTrajectory: time must be a finite, strictly increasing (nt,) array, nt >= 2")
        nt = t.size
        cols = [_columns(x, nt, w) for x, w in ((mtu_length, "mtu_length"), (target_force, "target_force"))
                if x is not None]
        if mtu_speed is not None:
            cols.append(_columns(mtu_speed, nt, "mtu_speed"))
        if target_rate is not None:
            cols.append(_columns(target_rate, nt, "target_rate"))
        nc = max(c.shape[1] for c in cols)
        if any(c.shape[1] not in (1, nc) for c in cols):
            raise DataError(f"MTUTrajectory: column counts {[c.shape[1] for c in cols]} do not broadcast")
        b = lambda x, w: np.broadcast_to(_columns(x, nt, w), (nt, nc)).copy()  # noqa: E731
        self.time, self.n_columns = t, nc
        self.t0, self.t1 = float(t[0]), float(t[-1])
        l = b(mtu_length, "mtu_length")
        if mtu_speed is None:
            self._length = CubicSpline(t, l, axis=0)
        else:
            self._length = CubicHermiteSpline(t, l, b(mtu_speed, "mtu_speed"), axis=0)
        self._speed = self._length.derivative()
        f = b(target_force, "target_force")
        if target_rate is None:
            self._target = PchipInterpolator(t, f, axis=0)
        else:
            self._target = CubicHermiteSpline(t, f, b(target_rate, "target_rate"), axis=0)
        self._rate = self._target.derivative()

    def length(self, t) -> np.ndarray:
        """MTU length [m], (n, nc)."""
        return self._length(np.atleast_1d(t))

    def speed(self, t) -> np.ndarray:
        """MTU lengthening speed [m/s], (n, nc)."""
        return self._speed(np.atleast_1d(t))

    def target(self, t) -> np.ndarray:
        """Target tendon force [N], (n, nc)."""
        return self._target(np.atleast_1d(t))

    def target_rate(self, t) -> np.ndarray:
        """Target tendon-force rate [N/s], (n, nc)."""
        return self._rate(np.atleast_1d(t))


class MTUPlant:
    """An MTU plant for closed-loop simulation: tendon force (and activation) states.

    ``MTUPlant(p, tendon='damped', activation_dynamics=None, curves='native', damping=None,
    substeps=None, activation_model='native', scalar=False)``: ``tendon`` 'damped' (the
    closed-form MTU) or 'compliant'; ``activation_dynamics`` (default: True for 'compliant',
    False for 'damped') puts the first-order activation dynamics in front, so that the input is
    the excitation; ``substeps`` ROS2 steps per control period (default 2 for 'damped', 4 for
    'compliant'); ``scalar`` (one Thelen muscle, damped, no activation dynamics) works on Python
    floats. State: ``force`` (normalized tendon force F~) and ``activation`` ((nm,) arrays, or
    floats).
    """

    def __init__(self, p, tendon: str = "damped", activation_dynamics: bool | None = None,
                 curves: str = "native", damping=None, substeps: int | None = None,
                 activation_model: str = "native", scalar: bool = False):
        if tendon not in PLANTS:
            raise DataError(f"MTUPlant: tendon must be one of {PLANTS}, got {tendon!r}")
        self.p, self.tendon, self.curves = p, tendon, curves
        self.activation_dynamics = (tendon == "compliant") if activation_dynamics is None else bool(activation_dynamics)
        self.substeps = int(substeps if substeps is not None else (2 if tendon == "damped" else 4))
        if self.substeps < 1:
            raise DataError(f"MTUPlant: substeps must be >= 1, got {substeps}")
        self.activation_model = activation_model
        self._activation = ActivationDynamics(p, activation_model)
        self.scalar = bool(scalar)
        if self.scalar and (tendon != "damped" or self.activation_dynamics):
            raise DataError("MTUPlant(scalar=True) is the damped plant without activation dynamics")
        self.f0 = np.asarray(p.max_isometric_force, float)
        if tendon == "damped":
            self.model = ClosedFormMTU(p, curves, damping, scalar=self.scalar)
            self._tendon = self.model.derivative
            if self.scalar:
                self.f0 = float(self.f0[0])
        else:
            self.model = None
            self._tendon = _compliant_rhs(p, curves)
        self.reset(0.0, np.nan_to_num(np.asarray(p.minimum_activation, float), nan=0.0))

    @property
    def input(self) -> str:
        """'excitation' with activation dynamics, else 'activation'."""
        return "excitation" if self.activation_dynamics else "activation"

    def reset(self, force, activation) -> None:
        """Set the normalized tendon force and the activation."""
        if self.scalar:
            self.force, self.activation = float(np.asarray(force).reshape(-1)[0]), float(np.asarray(activation).reshape(-1)[0])
        else:
            nm = self.p.n_muscles
            self.force = np.broadcast_to(np.asarray(force, float), (nm,)).copy()
            self.activation = np.broadcast_to(np.asarray(activation, float), (nm,)).copy()

    def force_rate(self, l_mt, v_mt, activation, force):
        """dF~/dt [1/s] of the plant's tendon."""
        return self._tendon(l_mt, v_mt, activation, force)

    def _activation_rate(self, a, e):
        return self._activation.rate(a, e)

    def step(self, command, lengths, speeds, h: float) -> None:
        """Advance the state over ``len(lengths) - 1`` substeps of ``h`` seconds with the command
        (activation or excitation) held; ``lengths`` / ``speeds`` are the MTU length [m] and
        speed [m/s] at the substep nodes (each (nm,) or a float)."""
        if self.scalar:
            self._step_scalar(command, lengths, speeds, h)
            return
        F, a = self.force, self.activation
        tendon = self._tendon
        gh = _GAMMA * h
        for j in range(len(lengths) - 1):
            l0, v0, l1, v1 = lengths[j], speeds[j], lengths[j + 1], speeds[j + 1]
            act = a if self.activation_dynamics else command
            dF0 = tendon(l0, v0, act, F)
            delta = 1e-7 * (abs(F) + 1.0)
            jF = (tendon(l0, v0, act, F + delta) - dF0) / delta
            if self.scalar:
                wF = 1.0 / (1.0 - gh * (jF if jF < 0.0 else 0.0))
            else:
                wF = 1.0 / (1.0 - gh * np.minimum(jF, 0.0))
            k1F = wF * dF0
            if self.activation_dynamics:
                da0 = self._activation_rate(a, command)
                da_delta = 1e-7
                ja = (self._activation_rate(a + da_delta, command) - da0) / da_delta
                wa = 1.0 / (1.0 - gh * np.minimum(ja, 0.0))
                k1a = wa * da0
                a1 = a + h * k1a
                dF1 = tendon(l1, v1, a1, F + h * k1F)
                k2a = wa * (self._activation_rate(a1, command) - 2.0 * k1a)
                a = a + 1.5 * h * k1a + 0.5 * h * k2a
            else:
                dF1 = tendon(l1, v1, act, F + h * k1F)
            k2F = wF * (dF1 - 2.0 * k1F)
            F = F + 1.5 * h * k1F + 0.5 * h * k2F
        self.force = F
        if self.activation_dynamics:
            self.activation = a
        else:
            self.activation = command

    def _step_scalar(self, a, lengths, speeds, h: float) -> None:
        """:meth:`step` on floats (damped tendon, activation as input): the same ROS2 steps."""
        F = self.force
        tendon = self.model.derivative
        gh = _GAMMA * h
        for j in range(len(lengths) - 1):
            l0, v0 = lengths[j], speeds[j]
            dF0 = tendon(l0, v0, a, F)
            delta = 1e-7 * (abs(F) + 1.0)
            jF = (tendon(l0, v0, a, F + delta) - dF0) / delta
            wF = 1.0 / (1.0 - gh * jF) if jF < 0.0 else 1.0
            k1F = wF * dF0
            k2F = wF * (tendon(lengths[j + 1], speeds[j + 1], a, F + h * k1F) - 2.0 * k1F)
            F = F + 1.5 * h * k1F + 0.5 * h * k2F
        self.force = F
        self.activation = a

    def steady_activation(self, l_mt, v_mt, force, rate, iterations: int = 60):
        """The activation in [a_min, 1] at which dF~/dt = ``rate`` at normalized ``force``
        (bisection; dF~/dt increases with a wherever the fiber is loaded; the nearer end where
        the rate is out of reach). (nm,) arrays."""
        amin = np.nan_to_num(np.asarray(self.p.minimum_activation, float), nan=0.0)
        lo, hi = amin.copy(), np.ones_like(amin)
        r_lo = self._tendon(l_mt, v_mt, lo, force) - rate
        r_hi = self._tendon(l_mt, v_mt, hi, force) - rate
        for _ in range(iterations):
            mid = 0.5 * (lo + hi)
            up = self._tendon(l_mt, v_mt, mid, force) - rate < 0.0
            lo, hi = np.where(up, mid, lo), np.where(up, hi, mid)
        a = 0.5 * (lo + hi)
        return np.where(r_lo >= 0.0, amin, np.where(r_hi <= 0.0, 1.0, a))


def _compliant_rhs(p, curves):
    try:
        if CompliantDerivative.supports(p, curves):
            return CompliantDerivative(p, curves)
    except ImportError:  # pragma: no cover - the fused path is optional
        pass

    def rhs(l_mt, v_mt, a, F):
        return compliant_tendon(p, l_mt, v_mt, a, F, curves)[0]
    return rhs


@dataclass(frozen=True)
class ClosedLoopResult:
    """Result of :func:`simulate_closed_loop`; per-column arrays (nt, nc), one row per tick.

    ``time`` (nt,) [s]; ``names`` (nc,); ``f0`` (nc,) [N]; ``target`` and ``force`` (the plant's
    tendon force) [N]; ``command`` (what the controller sent: activation or excitation, per
    ``command_kind``); ``activation_command`` (the controller's saturated activation);
    ``activation`` (the plant's activation state, or the command without activation dynamics);
    ``saturation`` (+1 / -1 / 0); ``controller`` and ``plant`` (descriptions); ``dt`` [s];
    ``step_seconds`` (wall time per loop tick, controller plus plant).
    """

    time: np.ndarray
    names: tuple
    f0: np.ndarray
    target: np.ndarray
    force: np.ndarray
    command: np.ndarray
    command_kind: str
    activation_command: np.ndarray
    activation: np.ndarray
    saturation: np.ndarray
    controller: str
    plant: str
    dt: float
    step_seconds: float

    @property
    def error(self) -> np.ndarray:
        """force - target [N], (nt, nc)."""
        return self.force - self.target

    def rms_error(self, percent: bool = True, t_from: float | None = None) -> np.ndarray:
        """RMS tracking error per column over the ticks (from ``t_from``), in % of F0 (or N)."""
        k = slice(None) if t_from is None else self.time >= t_from
        rms = np.sqrt(np.mean(self.error[k] ** 2, axis=0))
        return 100.0 * rms / self.f0 if percent else rms

    def max_error(self, percent: bool = True) -> np.ndarray:
        """Largest absolute tracking error per column, in % of F0 (or N)."""
        m = np.max(np.abs(self.error), axis=0)
        return 100.0 * m / self.f0 if percent else m


def simulate_closed_loop(controller, plant: MTUPlant, trajectory: MTUTrajectory, *, dt: float = 1e-3,
                         t0: float | None = None, t1: float | None = None, initial_force=None,
                         initial_activation=None) -> ClosedLoopResult:
    """Run ``controller`` against ``plant`` along ``trajectory`` with a loop period ``dt`` [s].

    The plant starts at the target force (or ``initial_force`` [N]) with the activation that
    gives the target's rate there (:meth:`MTUPlant.steady_activation`, or
    ``initial_activation``); the controller is reset (integrator 0, activation estimate at
    that activation). At each tick t_k the controller reads l_MT(t_k), v_MT(t_k), the plant's
    tendon force and the target and its rate; the plant then advances to t_k + dt. Raises
    :class:`~biomech.errors.SolverError` (with the time) when the plant state is not finite.
    """
    if plant.scalar:
        raise DataError("simulate_closed_loop: use an array plant (MTUPlant(scalar=False)); "
                        "scalar plants are for single-muscle loops written by the caller")
    nc = trajectory.n_columns
    if plant.p.n_muscles != nc or controller.model.n_muscles != nc:
        raise DataError(f"simulate_closed_loop: the trajectory has {nc} columns but the plant has "
                        f"{plant.p.n_muscles} muscle(s) and the controller's model "
                        f"{controller.model.n_muscles}")
    if controller.output != plant.input:
        raise DataError(f"simulate_closed_loop: the controller sends the {controller.output} but the "
                        f"plant takes the {plant.input} (give the controller an ActivationStage "
                        "exactly when the plant has activation dynamics)")
    t0 = trajectory.t0 if t0 is None else float(t0)
    t1 = trajectory.t1 if t1 is None else float(t1)
    n = int(math.floor((t1 - t0) / dt + 1e-9))
    if n < 1 or t0 < trajectory.t0 - 1e-12 or t0 + n * dt > trajectory.t1 + 1e-9:
        raise DataError(f"simulate_closed_loop: [{t0}, {t1}] with dt {dt} is not inside the "
                        f"trajectory's [{trajectory.t0}, {trajectory.t1}]")
    ns = plant.substeps
    h = dt / ns
    grid = np.minimum(t0 + h * np.arange(n * ns + 1), trajectory.t1)
    L, V = trajectory.length(grid), trajectory.speed(grid)
    ticks = grid[::ns]
    R, Rd = trajectory.target(ticks), trajectory.target_rate(ticks)
    f0 = plant.f0
    F_init = R[0] / f0 if initial_force is None else np.broadcast_to(np.asarray(initial_force, float), (nc,)) / f0
    if initial_activation is None:
        a_init = plant.steady_activation(L[0], V[0], F_init, Rd[0] / f0)
    else:
        a_init = np.broadcast_to(np.asarray(initial_activation, float), (nc,))
    plant.reset(F_init, a_init)
    controller.reset(activation=a_init)
    force, act, cmd, acmd, sat = (np.empty((n + 1, nc)) for _ in range(5))
    tic = _time.perf_counter()
    for k in range(n + 1):
        j = k * ns
        force[k] = plant.force * f0
        act[k] = plant.activation
        u = controller(L[j], V[j], force[k], R[k], Rd[k])
        cmd[k], acmd[k], sat[k] = u, controller.activation_command, controller.saturation
        if k == n:
            break
        plant.step(u, L[j:j + ns + 1], V[j:j + ns + 1], h)
        if not np.all(np.isfinite(plant.force)):
            raise SolverError(f"simulate_closed_loop: non-finite tendon force at t = {ticks[k + 1]:.4f} s "
                              f"(columns {np.flatnonzero(~np.isfinite(plant.force))[:8].tolist()})")
    step_s = (_time.perf_counter() - tic) / max(n, 1)
    plant_desc = f"{plant.tendon}{' + activation dynamics' if plant.activation_dynamics else ''}"
    return ClosedLoopResult(
        time=ticks, names=tuple(str(x) for x in plant.p.names), f0=np.asarray(f0, float) + np.zeros(nc),
        target=R, force=force, command=cmd, command_kind=controller.output, activation_command=acmd,
        activation=act, saturation=sat, controller=controller.kind, plant=plant_desc, dt=float(dt),
        step_seconds=step_s)
