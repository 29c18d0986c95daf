"""Isolated musculotendon-unit simulation: the in-silico dynamometer.

:func:`simulate_mtu` integrates one or several MTUs whose length l_MT(t) and excitation u(t)
are prescribed, with a stiff method of :func:`scipy.integrate.solve_ivp`, and returns the
activation, tendon force, fiber length, fiber velocity and pennation angle at the requested
times (an :class:`MTUSimulation`).

States, for nm muscles: the activation a (nm,) when activation dynamics are on, followed by
the tendon-force state of the tendon formulation (normalized tendon force F~ for
'compliant' and 'damped', (nm,); the fully-activated force F~max for 'fully-activated', of
the elastic muscles only: the rigid ones, l_s/l_opt <= 1, ignore it; none for 'rigid').
Each muscle's states depend only on themselves, so the Jacobian is a 2 x 2 block pattern of
diagonals; it is handed to the solver as ``jac_sparsity``, which finite-differences
the whole Jacobian in two extra evaluations whatever nm is. The default method is BDF (about
half the evaluations of Radau on these problems). Where the muscles allow it (all Thelen2003
or all DeGroote2016, see :class:`~biomech.muscle.fast_compliant.CompliantDerivative`) the
tendon-state derivative of 'compliant', 'damped' and 'fully-activated' comes from the fused
path, equal to the generic formulation to round-off; the outputs are always computed by the
generic formulation at the output times.

A fiber at its minimum length (Thelen's and Millard's clamp) is held there while it would
shorten, as in OpenSim; that makes dF/dt jump where the fiber reaches the clamp, which an
implicit step cannot cross. The clamp is handled as a mode switch with terminal events
(:class:`_ClampModes`): the integration runs segment-wise between the switches.

Initial state: a(t0) = ``initial_activation`` (default u(t0)); the tendon state at the static
equilibrium of its formulation at l_MT(t0) and a(t0) (zero fiber velocity,
:func:`~biomech.muscle.tendon.static_equilibrium_tendon_force`), unless ``initial_state``
is given. The static equilibrium is the exact initial state when v_MT(t0) = 0 and a is
steady; otherwise it is a consistent starting guess that the tendon settles from within a
few milliseconds.

Units: SI (m, m/s, N, s, rad). Arrays of per-muscle quantities are (nt, nm), time first.
"""
from __future__ import annotations

import bisect
from dataclasses import dataclass
from typing import Callable

import numpy as np
from scipy.interpolate import CubicSpline
from scipy.sparse import bmat, csr_matrix, diags

from biomech.errors import DataError, SolverError
from biomech.muscle import activation as _activation
from biomech.muscle.curves import get_curves
from biomech.muscle.fast_compliant import CompliantDerivative
from biomech.muscle.geometry import minimum_fiber_length
from biomech.io.osim_muscle_properties import with_curve_family
from biomech.spec.muscle_parameters import MuscleParameters
from biomech.muscle.tendon import (slack_extension, tendon_from_state, clamp_activation,
                                   compliant_tendon, damped_tendon, fully_activated_tendon,
                                   linear_force_velocity_fit, rigid_tendon,
                                   static_equilibrium_tendon_force)
from biomech.numerics.hybrid import Modes, integrate_hybrid

__all__ = ["MTUSimulation", "simulate_mtu", "TENDON_FORMULATIONS", "PiecewiseLinear",
           "MTU_OUTPUTS"]

#: Tendon formulations :func:`simulate_mtu` accepts.
TENDON_FORMULATIONS = ("compliant", "fully-activated", "rigid", "damped")
#: Per-muscle outputs of an :class:`MTUSimulation` (attribute names; units in its docstring).
MTU_OUTPUTS = ("excitation", "activation", "tendon_force", "normalized_tendon_force",
               "fiber_length", "fiber_velocity", "pennation_angle", "mtu_length", "mtu_velocity")


@dataclass(frozen=True)
class MTUSimulation:
    """Result of :func:`simulate_mtu`. Per-muscle arrays have shape (nt, nm).

    ``time`` (nt,) [s]; ``names`` (nm,); ``tendon`` and ``curves`` as requested;
    ``excitation`` and ``activation`` (the activation the muscle uses, i.e. clamped to
    [minimum_activation, 1]); ``tendon_force`` [N] and ``normalized_tendon_force`` (/ F0);
    ``fiber_length`` [m], ``fiber_velocity`` [m/s] (lengthening positive),
    ``pennation_angle`` [rad]; ``mtu_length`` [m] and ``mtu_velocity`` [m/s] as prescribed;
    ``tendon_state``: the integrated tendon state (normalized; for 'fully-activated' the force
    at full activation F~max, whose fiber quantities are those of the a = 1 MTU, while
    ``tendon_force`` = a A + P; None for 'rigid'); ``details``: the formulation's
    :class:`~biomech.muscle.tendon.MuscleTendonResult` (or
    :class:`~biomech.muscle.tendon.FullyActivatedResult`) at the output times.
    Solver statistics: ``nfev`` (right-hand-side evaluations, including those of the
    finite-difference Jacobians), ``njev``, ``nlu``, ``message``, and ``segments``: the number
    of integration segments (1 + the mode switches at the fibers' minimum-length clamps, see
    :class:`_ClampModes`).
    """

    time: np.ndarray
    names: np.ndarray
    tendon: str
    curves: str
    excitation: np.ndarray
    activation: np.ndarray
    tendon_force: np.ndarray
    normalized_tendon_force: np.ndarray
    fiber_length: np.ndarray
    fiber_velocity: np.ndarray
    pennation_angle: np.ndarray
    mtu_length: np.ndarray
    mtu_velocity: np.ndarray
    tendon_state: np.ndarray | None
    details: object
    nfev: int = 0
    njev: int = 0
    nlu: int = 0
    message: str = ""
    segments: int = 1

    def muscle_columns(self, muscle: str | int) -> tuple[list[str], np.ndarray]:
        """Labels :data:`MTU_OUTPUTS` and the (nt, 9) data of one muscle (name or position),
        ready for :func:`biomech.io.storage.write_storage`."""
        k = int(np.flatnonzero(self.names == muscle)[0]) if isinstance(muscle, str) else int(muscle)
        return list(MTU_OUTPUTS), np.column_stack([getattr(self, f)[:, k] for f in MTU_OUTPUTS])


class PiecewiseLinear:
    """Linear interpolation of samples ``values`` (nt,) or (nt, nm) at strictly increasing
    ``times`` (nt,), held constant outside (OpenSim PiecewiseLinearFunction inside the knots).
    Calling it with a scalar time returns (nm,) (or a scalar for 1-D values)."""

    def __init__(self, times, values):
        self.times = np.asarray(times, dtype=float)
        self.values = np.asarray(values, dtype=float)
        if self.times.ndim != 1 or self.times.size < 2 or np.any(np.diff(self.times) <= 0):
            raise DataError("PiecewiseLinear: times must be 1-D, strictly increasing, at least 2")
        self._slopes = np.diff(self.values, axis=0) / np.diff(self.times).reshape(
            (-1,) + (1,) * (self.values.ndim - 1))
        self._t = self.times.tolist()
        self._last = len(self._t) - 2

    def __call__(self, t):
        t = float(t)
        k = min(max(bisect.bisect_right(self._t, t) - 1, 0), self._last)
        dt = min(max(t - self._t[k], 0.0), self._t[k + 1] - self._t[k])
        return self.values[k] + dt * self._slopes[k]


def _check_times(times) -> np.ndarray:
    t = np.asarray(times, dtype=float)
    if t.ndim != 1 or t.size < 2:
        raise DataError(f"simulate_mtu: times must be a 1-D array of at least 2 time stamps, "
                        f"got shape {t.shape}")
    if not np.all(np.isfinite(t)) or np.any(np.diff(t) <= 0):
        raise DataError("simulate_mtu: times must be finite and strictly increasing")
    return t


def _samples(x, times, nm: int, what: str) -> np.ndarray:
    a = np.asarray(x, dtype=float)
    if a.ndim == 1:
        a = a[:, None]
    if a.ndim != 2 or a.shape[0] != times.size or a.shape[1] not in (1, nm):
        raise DataError(f"simulate_mtu: {what} samples must have shape ({times.size},) or "
                        f"({times.size}, {nm}) (one row per time stamp), got {np.shape(x)}")
    if not np.all(np.isfinite(a)):
        raise DataError(f"simulate_mtu: {what} samples hold NaN or inf")
    return np.broadcast_to(a, (times.size, nm)).copy()


def _as_function(f: Callable, nm: int, what: str) -> Callable:
    def g(t):
        return np.broadcast_to(np.asarray(f(t), dtype=float), (nm,))
    return g


def _inputs(p, l_mt, v_mt, excitation, times):
    nm = p.n_muscles
    if callable(l_mt):
        if v_mt is None:
            raise DataError("simulate_mtu: l_mt is a function, so v_mt (a function of time giving "
                            "dl_MT/dt in m/s) is needed too")
        if not callable(v_mt):
            raise DataError("simulate_mtu: v_mt must be a function of time when l_mt is one")
        length, speed = _as_function(l_mt, nm, "l_mt"), _as_function(v_mt, nm, "v_mt")
    else:
        samples = _samples(l_mt, times, nm, "l_mt")
        if v_mt is not None:
            raise DataError("simulate_mtu: v_mt is taken from the spline through the l_mt samples; "
                            "pass l_mt and v_mt as functions to prescribe both")
        spline = CubicSpline(times, samples, axis=0)
        dspline = spline.derivative()
        length, speed = spline, dspline
    if callable(excitation):
        exc = _as_function(excitation, nm, "excitation")
    else:
        exc = PiecewiseLinear(times, _samples(excitation, times, nm, "excitation"))
    return length, speed, exc


class _ActivationRate:
    """da/dt of :func:`~biomech.muscle.activation.activation_derivative`, with the split of
    the muscles by activation model done once."""

    def __init__(self, p, model):
        which = _activation.activation_models(p, model)
        self.nm = p.n_muscles
        self.groups = [(which == name, p.select(which == name), _activation._RATE[str(name)])
                       for name in np.unique(which)]

    def __call__(self, a, u):
        if len(self.groups) == 1:
            _, q, rate = self.groups[0]
            return rate(q, a, u)
        out = np.empty(self.nm)
        for mask, q, rate in self.groups:
            out[mask] = rate(q, a[mask], u[mask])
        return out


def _pattern(n_act: int, ten: np.ndarray, nm: int):
    """Sparsity of d(rates)/d(states), states [a (n_act = nm or 0), F of the muscles ten]:
    da/da diagonal; dF/da (each F on its muscle's a) and dF/dF diagonal."""
    if n_act and ten.size:
        pick = csr_matrix((np.ones(ten.size), (np.arange(ten.size), ten)), shape=(ten.size, nm))
        return bmat([[diags(np.ones(nm)), None], [pick, diags(np.ones(ten.size))]], format="csc")
    return diags(np.ones(n_act or ten.size)).tocsc()


class _ClampModes:
    """The minimum-length clamp as a mode switch of each muscle that has one.

    OpenSim (Thelen, Millard) holds a fiber at its minimum length while it would shorten: the
    fiber velocity is set to 0 there, so dF/dt jumps from k_T (v_MT - v_M/cos) / l_s to
    k_T v_MT / l_s where the fiber reaches the clamp shortening. The solution then slides along
    the clamp, which an implicit step cannot land on (no state solves the step equation across
    the jump: BDF shrinks its step until it stalls). Here each clampable muscle is either
    *free* (the hold rule off: the fiber may shorten past the clamp, its force-length
    quantities taken at the minimum length) or *held* (fiber velocity 0, dF/dt =
    k_T v_MT / l_s, whatever the state: the along-tendon fiber length stays where it was, as
    in OpenSim, and the integration error cannot carry the state back across the clamp, where
    the tendon is slack and a tiny force error is a large length error). Within a mode the
    right-hand side is continuous; terminal events switch the mode and the integration
    restarts from the event state: free -> held where the along-tendon fiber length reaches
    the clamp (1e-9 of it inside, so that OpenSim's rule applies at the switch) while
    shortening, or where a free fiber inside the clamp starts to shorten; held -> free where
    the (unheld) fiber velocity turns positive, the point at which OpenSim's rule releases the
    fiber and both modes agree. The outputs are evaluated with OpenSim's rule, and as held
    where the integration held the fiber: a held state need not stay exactly on the clamp
    (where 0 < F~ < STIFFNESS_FLOOR_FORCE the rate takes the floor stiffness, not the curve's,
    which moves it by up to ~1e-5 l_s for Thelen's tendon; and the integration error).
    """

    MARGIN = 1e-9
    RELEASE = 1e-12  # v~ releasing a held fiber (not 0: an unheld v~ identically 0, slack at a Millard clamp, chattered)

    def __init__(self, p, idx, pos, length, speed, exc, n_act, formulation, curves):
        # idx: the clampable muscles; pos: their tendon states' positions after the activations
        self.idx, self.pos, self.n_act, self.nm = idx, pos, n_act, p.n_muscles
        self.q = p.select(idx)
        self.length, self.speed, self.exc, self.formulation = length, speed, exc, formulation
        self.c = curves
        w = np.asarray(self.q.fiber_width, float)
        lmin = minimum_fiber_length(self.q)
        self.lopt = np.asarray(self.q.optimal_fiber_length, float)
        self.lts = np.asarray(self.q.tendon_slack_length, float)
        self.lat_clamp = np.sqrt(np.maximum(lmin * lmin - w * w, 0.0)) * (1.0 - self.MARGIN)
        self.slack = slack_extension(curves, self.q)
        self.held = np.zeros(idx.size, dtype=bool)
        self._rates = {}
        self._key = None

    def _rate(self, need):
        """The formulation on the clampable muscles ``need`` (boolean mask), cached."""
        key = need.tobytes()
        if key not in self._rates:
            self._rates[key] = self.formulation(self.idx[need])
        return self._rates[key]

    def values(self, t, y):
        """Of the clampable muscles at (t, y): the along-tendon fiber length minus that at
        the clamp [m] (the tendon length as in biomech.muscle.tendon._fiber_state), and the
        normalized fiber velocity without the hold rule where the events need it (held
        muscles, free ones inside the clamp; NaN elsewhere); cached."""
        key = (t, y.tobytes())
        if key != self._key:
            k, n = self.idx, self.n_act
            f = y[n:][self.pos]
            l_mt = np.asarray(self.length(t), float)[k]
            slack = self.slack & (f < 0)
            if np.any(slack):
                l_t, k_t = tendon_from_state(self.c, self.q, np.where(slack, 0.0, f))
                l_t = np.where(slack, l_t + self.lts * f / k_t, l_t)
            else:
                l_t = self.lts * self.c.tendon_force_length_inverse(f, self.q)[0]
            d = l_mt - l_t - self.lat_clamp
            vn = np.full(k.size, np.nan)
            need = self.held | (d <= 0)
            if np.any(need):
                a = y[:self.nm][k] if n else np.asarray(self.exc(t), float)[k]
                with np.errstate(all="ignore"):
                    _, res = self._rate(need)(
                        l_mt[need], np.asarray(self.speed(t), float)[k][need], a[need], f[need],
                        hold=np.zeros(int(need.sum()), dtype=bool))
                vn[need] = getattr(res, "at_full_activation", res).normalized_fiber_velocity
            self._vals = (d, vn)
            self._key = key
        return self._vals

    def initial_modes(self, t, y):
        """Held where OpenSim's rule holds the fiber at (t, y)."""
        d, vn = self.values(t, y)
        return (d <= 0) & (vn <= 0)

    def events(self, held):
        """Terminal events of the mode switches, one per clampable muscle."""
        self.held = held.copy()
        self._key = None
        out = []
        for j in range(self.idx.size):
            if held[j]:
                def ev(t, y, j=j):
                    return self.values(t, y)[1][j] - self.RELEASE
                ev.direction = 1.0
            else:
                def ev(t, y, j=j):
                    d, vn = self.values(t, y)
                    return d[j] if d[j] > 0 else max(d[j], self.lopt[j] * vn[j])
                ev.direction = -1.0
            ev.terminal = True
            out.append(ev)
        return out


#: most integration segments (mode switches at the fiber clamps + 1) simulate_mtu accepts
MAX_SEGMENTS = 10000


class _HeldFibers(Modes):
    """:class:`_ClampModes` as the hybrid integrator's modes: a mode is the held mask of the
    clampable muscles; each switch event flips its muscle's mask."""

    def __init__(self, modes, set_held):
        self.m, self.set_held = modes, set_held

    def initial(self, t, y):
        return self.m.initial_modes(t, y) if self.m is not None else np.zeros(0, bool)

    def activate(self, held):
        self.set_held(self.m.pos[held] if self.m is not None else np.zeros(0, int))

    def events(self, held):
        return self.m.events(held) if self.m is not None else []

    def switch(self, t, y, fired, held):
        held = held.copy()
        held[fired] = ~held[fired]
        return t, y, held


def _integrate(rhs, set_held, modes, times, y0, method, tendon, kw):
    """The shared hybrid integrator (:func:`biomech.numerics.hybrid.integrate_hybrid`) across the
    clamp mode switches (:class:`_ClampModes`); returns the states at ``times`` (nt, ny), the
    held mask of the clampable muscles there (nt, n_clampable), and the solver statistics."""
    label = f"simulate_mtu ({tendon}, {method})"
    try:
        res = integrate_hybrid(rhs, (float(times[0]), float(times[-1])), y0, times, method=method,
                               modes=_HeldFibers(modes, set_held), max_segments=MAX_SEGMENTS, label=label, **kw)
    except SolverError as exc:
        if "mode switches" in str(exc) and modes is not None:
            raise SolverError(f"{label}: a fiber keeps switching at its minimum-length clamp without "
                              f"progress, or more than {MAX_SEGMENTS} switches ({exc})", time=exc.time) from None
        raise
    if res.status != 0:
        t_fail = float(res.t[-1]) if res.t.size else float(times[0])
        raise SolverError(f"{label}: integration failed: {res.message}", time=t_fail)
    held_out = np.array(res.modes, dtype=bool).reshape(times.size, -1)
    stats = dict(nfev=res.nfev, njev=res.njev, nlu=res.nlu, message=res.message, segments=res.segments)
    return res.y, held_out, stats


# Over 100 lines: argument checks, the formulation's state set-up and the hybrid integration of one solver.
def simulate_mtu(p: MuscleParameters, l_mt, excitation, times, *, v_mt=None,
                 tendon: str = "compliant", curves: str = "native",
                 activation_dynamics: bool = True, activation_model: str = "native",
                 initial_activation=None, initial_state=None, damping=None,
                 method: str = "BDF", rtol: float = 1e-6, atol: float = 1e-8,
                 max_step: float = np.inf) -> MTUSimulation:
    """Integrate isolated MTUs under prescribed length and excitation.

    Parameters
    ----------
    p
        Parameters of the nm muscles (e.g. ``model.muscles.params.select([...])``).
    l_mt
        MTU length [m]: samples at ``times``, shape (nt,) (same for every muscle) or (nt, nm),
        interpolated by a not-a-knot cubic spline whose derivative gives v_MT; or a function
        of time returning (nm,) (or a scalar), together with ``v_mt``.
    excitation
        Excitation u: samples at ``times``, shape (nt,) or (nt, nm), interpolated linearly;
        or a function of time. With ``activation_dynamics=False`` it is the activation itself.
    times
        (nt,) strictly increasing output times [s]; the simulation runs from the first to the
        last.
    v_mt
        dl_MT/dt [m/s] as a function of time; only (and then required) when ``l_mt`` is a
        function.
    tendon
        'compliant' (default), 'fully-activated', 'rigid' or 'damped' (see
        :mod:`biomech.muscle.tendon`).
    curves
        Curve family name or 'native' (each muscle's OpenSim class). Missing curve properties
        are filled by :func:`~biomech.io.osim_muscle_properties.with_curve_family`.
    activation_dynamics, activation_model
        Integrate da/dt (:func:`~biomech.muscle.activation.activation_derivative` with this
        model) or take a = u.
    initial_activation, initial_state
        a(t0) (default u(t0)) and the tendon state at t0 (default its static equilibrium);
        scalars or (nm,).
    damping
        beta of the 'damped' formulation (default: the muscle's fiber damping, else 0.1).
    method, rtol, atol, max_step
        Passed to :func:`scipy.integrate.solve_ivp` ('BDF' or 'Radau' get the Jacobian
        sparsity; other methods are accepted as they are). BDF needs about half the
        evaluations of Radau here. ``atol`` applies to activation and normalized tendon force.
        ``max_step`` bounds the step, so that features of u(t) shorter than a step are not
        stepped over.

    Returns
    -------
    MTUSimulation

    Raises
    ------
    DataError
        Inputs of the wrong shape, non-finite samples, unknown formulation.
    SolverError
        The integration failed, or the solution is not finite (the message says where).
    """
    if tendon not in TENDON_FORMULATIONS:
        raise DataError(f"simulate_mtu: tendon {tendon!r}: expected one of {TENDON_FORMULATIONS}")
    times = _check_times(times)
    curve_name = curves if isinstance(curves, str) else getattr(curves, "name", "custom")
    if isinstance(curves, str) and curves != "native":
        p = with_curve_family(p, curves)
    c = get_curves(curves)
    nm = p.n_muscles
    length, speed, exc = _inputs(p, l_mt, v_mt, excitation, times)
    fit = linear_force_velocity_fit(p, c) if tendon == "damped" else None

    def formulation(k=None):
        """The tendon formulation's (dF/dt, result) for all muscles or the subset k."""
        q, fit_k, damping_k = p, fit, damping
        if k is not None:
            q = p.select(k)
            if fit is not None:
                fit_k = tuple(np.broadcast_to(np.asarray(x, float), (nm,))[k] for x in fit)
            if damping is not None and np.ndim(damping):
                damping_k = np.broadcast_to(np.asarray(damping, float), (nm,))[k]

        def rate(l, v, a, f, hold=None, stop=None):
            kw = dict(hold=hold, stop=stop)
            if tendon == "compliant":
                return compliant_tendon(q, l, v, a, f, c, **kw)
            if tendon == "damped":
                return damped_tendon(q, l, v, a, f, c, damping=damping_k, fit=fit_k, **kw)
            return fully_activated_tendon(q, l, v, a, f, c, **kw)
        return rate

    tendon_rate = formulation()

    # the muscles with an integrated tendon state: all of them, but none for 'rigid' and only
    # the elastic ones (l_s/l_opt > 1) for 'fully-activated', whose rigid muscles ignore the
    # state. (A state whose rate is identically 0 makes scipy's finite-difference Jacobian grow
    # its step tenfold at every evaluation, without bound: the perturbed state overflowed, the
    # rate came back non-finite, and the Newton matrix was "exactly singular".)
    if tendon == "rigid":
        ten = np.zeros(0, dtype=int)
    elif tendon == "fully-activated":
        ten = np.flatnonzero(np.asarray(p.tendon_slack_length, float)
                             / np.asarray(p.optimal_fiber_length, float) > 1.0)
    else:
        ten = np.arange(nm)
    ne, all_ten = ten.size, ten.size == nm
    q_ten = p if all_ten else p.select(ten)
    ten_rate = tendon_rate if all_ten else formulation(ten)
    # fused derivatives (biomech.muscle.fast_compliant) where the muscles allow; the
    # fully-activated state is the compliant one at a = 1
    fast = None
    if ne and tendon in ("compliant", "damped") and CompliantDerivative.supports(p, curves, tendon):
        fast = CompliantDerivative(p, curves, tendon, damping=damping, fit=fit)
    elif ne and tendon == "fully-activated" and CompliantDerivative.supports(q_ten, curves):
        fast = CompliantDerivative(q_ten, curves)
    ones_ten = np.ones(ne)

    t0 = float(times[0])
    u0 = exc(t0)
    a0 = (np.broadcast_to(np.asarray(u0 if initial_activation is None else initial_activation,
                                     dtype=float), (nm,)).copy())
    n_act = nm if activation_dynamics else 0
    y0 = [a0] if n_act else []
    f0 = None
    if tendon != "rigid":
        if initial_state is None:
            f0 = static_equilibrium_tendon_force(
                p, length(t0), a0 if activation_dynamics else u0,
                formulation=tendon, curves=c, damping=damping)
        else:
            f0 = np.broadcast_to(np.asarray(initial_state, dtype=float), (nm,))
        f0 = np.asarray(f0, dtype=float)
        y0.append(f0[ten])

    activation_rate = _ActivationRate(p, activation_model) if n_act else None
    # the muscles whose fiber can reach a minimum-length clamp: their hold rule is replaced
    # by the mode switch of _ClampModes (free: no hold; held: fiber velocity 0)
    clampable = minimum_fiber_length(q_ten) > 0            # (ne,), positions in ten
    no_hold = ~clampable
    if fast is not None:
        fast.hold = no_hold.copy()
    held = dict(stop=None)

    def rhs(t, y):
        u = exc(t)
        a = y[:nm] if n_act else u
        out = []
        if n_act:
            out.append(activation_rate(a, u))
        if ne:
            f = y[n_act:]
            try:
                with np.errstate(all="ignore"):
                    l_mt, v_mt = np.asarray(length(t), float), np.asarray(speed(t), float)
                    if not all_ten:
                        l_mt, v_mt = l_mt[ten], v_mt[ten]
                    a_ten = ones_ten if tendon == "fully-activated" else a
                    if fast is not None:
                        dft = fast(l_mt, v_mt, a_ten, f)
                    else:
                        dft, _ = ten_rate(l_mt, v_mt, a_ten, f, hold=no_hold, stop=held["stop"])
            except SolverError:
                # a trial state the fiber cannot balance: NaN makes the solver shrink the step
                dft = np.full(ne, np.nan)
            out.append(dft)
        return np.concatenate(out)

    def set_held(pos):
        # a held fiber does not move: the tendon takes the MTU velocity
        stop = np.zeros(ne, dtype=bool)
        stop[pos] = True
        held["stop"] = stop if pos.size else None
        if fast is not None:
            fast.stop = held["stop"]

    stats = dict(nfev=0, njev=0, nlu=0, message="no states: evaluated at the output times")
    stop_out = None
    if n_act or ne:
        y0v = np.concatenate(y0)
        r0 = rhs(t0, y0v)
        if not np.all(np.isfinite(r0)):
            owner = np.concatenate([np.arange(n_act), ten]).astype(int)
            bad = [str(p.names[owner[k]]) for k in np.flatnonzero(~np.isfinite(r0))]
            raise SolverError(f"simulate_mtu: the state derivative is not finite at the initial "
                              f"state for muscle(s) {sorted(set(bad))}", time=t0)
        kw = {}
        if method in ("Radau", "BDF"):
            kw["jac_sparsity"] = _pattern(n_act, ten, nm)
        pos = np.flatnonzero(clampable)
        modes = (_ClampModes(p, ten[pos], pos, length, speed, exc, n_act, formulation, c)
                 if pos.size else None)
        y, held_out, stats = _integrate(rhs, set_held, modes, times, y0v, method, tendon,
                                        dict(rtol=rtol, atol=atol, max_step=max_step, **kw))
        if modes is not None:
            stop_out = np.zeros((times.size, nm), dtype=bool)
            stop_out[:, modes.idx] = held_out
    else:
        y = np.zeros((times.size, 0))

    u = np.stack([exc(t) for t in times])
    a_raw = y[:, :nm] if n_act else u
    l = np.stack([np.asarray(length(t), float) for t in times])
    v = np.stack([np.asarray(speed(t), float) for t in times])
    state = None
    if f0 is not None:
        state = np.tile(f0, (times.size, 1))
        state[:, ten] = y[:, n_act:]
    if tendon == "rigid":
        res = rigid_tendon(p, l, v, a_raw, c)
        detail, force, mtu = res, res.tendon_force, res
    else:
        # OpenSim's hold rule, and held where the integration held the fiber
        _, res = tendon_rate(l, v, a_raw, state, stop=stop_out)
        if tendon == "fully-activated":
            detail, force, mtu = res, res.tendon_force, res.at_full_activation
        else:
            detail, force, mtu = res, res.tendon_force, res
    f0n = np.asarray(p.max_isometric_force, float)
    out = MTUSimulation(
        time=times, names=np.asarray(p.names), tendon=tendon, curves=curve_name,
        excitation=u, activation=clamp_activation(p, a_raw), tendon_force=force,
        normalized_tendon_force=force / f0n, fiber_length=mtu.fiber_length,
        fiber_velocity=mtu.fiber_velocity, pennation_angle=mtu.pennation_angle,
        mtu_length=l, mtu_velocity=v, tendon_state=state, details=detail, **stats)
    for name in ("activation", "tendon_force", "fiber_length", "fiber_velocity", "pennation_angle"):
        bad = ~np.isfinite(getattr(out, name))
        if np.any(bad):
            k = int(np.flatnonzero(bad.any(axis=1))[0])
            cols = [str(p.names[j]) for j in np.flatnonzero(bad.any(axis=0))]
            raise SolverError(f"simulate_mtu: non-finite {name} for muscle(s) {cols}",
                              frame=k, time=float(times[k]))
    return out
