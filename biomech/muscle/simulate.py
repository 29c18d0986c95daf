"""Isolated musculotendon-unit simulation: the in-silico dynamometer.

:func:`simulate_mtu` integrates one or several MTUs whose length l_MT(t) and excitation u(t)
are prescribed, with a stiff method of :func:`scipy.integrate.solve_ivp`, and returns the
activation, tendon force, fiber length, fiber velocity and pennation angle at the requested
times (an :class:`MTUSimulation`).

States, for nm muscles: the activation a (nm,) when activation dynamics are on, followed by
the tendon-force state (nm,) of the tendon formulation (normalized tendon force F~ for
'compliant' and 'damped', the fully-activated force F~max for 'fully-activated', none for
'rigid'). Each muscle's states depend only on themselves, so the Jacobian is a 2 x 2 block
pattern of diagonals; it is handed to the solver as ``jac_sparsity``, which finite-differences
the whole Jacobian in two extra evaluations whatever nm is. The default method is BDF (about
half the evaluations of Radau on these problems). Where the muscles allow it (all Thelen2003
or all DeGroote2016, see :class:`~biomech.muscle.fast_compliant.CompliantDerivative`) the
tendon-state derivative of 'compliant', 'damped' and 'fully-activated' comes from the fused
path, equal to the generic formulation to round-off; the outputs are always computed by the
generic formulation at the output times.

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
from scipy.integrate import solve_ivp
from scipy.interpolate import CubicSpline
from scipy.sparse import bmat, diags

from biomech.errors import DataError, SolverError
from biomech.muscle import activation as _activation
from biomech.muscle.curves import get_curves
from biomech.muscle.fast_compliant import CompliantDerivative
from biomech.muscle.parameters import MuscleParameters, with_curve_family
from biomech.muscle.tendon import (clamp_activation, compliant_tendon, damped_tendon,
                                   fully_activated_tendon, linear_force_velocity_fit, rigid_tendon,
                                   static_equilibrium_tendon_force)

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
    finite-difference Jacobians), ``njev``, ``nlu``, ``message``.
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
        which = _activation._models(p, model)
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


def _pattern(n_act: int, n_ten: int, nm: int):
    """Sparsity of d(rates)/d(states): da/da diagonal; dF/da and dF/dF diagonal."""
    eye = diags(np.ones(nm))
    if n_act and n_ten:
        return bmat([[eye, None], [eye, eye]], format="csc")
    return eye.tocsc()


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
        are filled by :func:`~biomech.muscle.parameters.with_curve_family`.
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

    # fused derivatives (biomech.muscle.fast_compliant) where the muscles allow; the
    # fully-activated state is the compliant one at a = 1 (0 for its rigid muscles)
    fast = None
    if tendon in ("compliant", "damped") and CompliantDerivative.supports(p, curves, tendon):
        fast = CompliantDerivative(p, curves, tendon, damping=damping, fit=fit)
    elif tendon == "fully-activated" and CompliantDerivative.supports(p, curves):
        full = CompliantDerivative(p, curves)
        ones = np.ones(nm)
        rigid = (np.asarray(p.tendon_slack_length, float)
                 / np.asarray(p.optimal_fiber_length, float) <= 1.0)

        def fast(l, v, a, f):
            out = full(l, v, ones, f)
            out[rigid] = 0.0
            return out

    def tendon_rate(l, v, a, f):
        if tendon == "compliant":
            return compliant_tendon(p, l, v, a, f, c)
        if tendon == "damped":
            return damped_tendon(p, l, v, a, f, c, damping=damping, fit=fit)
        return fully_activated_tendon(p, l, v, a, f, c)

    t0 = float(times[0])
    u0 = exc(t0)
    a0 = (np.broadcast_to(np.asarray(u0 if initial_activation is None else initial_activation,
                                     dtype=float), (nm,)).copy())
    n_act = nm if activation_dynamics else 0
    n_ten = 0 if tendon == "rigid" else nm
    y0 = [a0] if n_act else []
    if n_ten:
        if initial_state is None:
            f0 = static_equilibrium_tendon_force(
                p, length(t0), a0 if activation_dynamics else u0,
                formulation=tendon, curves=c, damping=damping)
        else:
            f0 = np.broadcast_to(np.asarray(initial_state, dtype=float), (nm,))
        y0.append(np.asarray(f0, dtype=float))

    activation_rate = _ActivationRate(p, activation_model) if n_act else None

    def rhs(t, y):
        u = exc(t)
        a = y[:nm] if n_act else u
        out = []
        if n_act:
            out.append(activation_rate(a, u))
        if n_ten:
            try:
                with np.errstate(all="ignore"):
                    if fast is not None:
                        dft = fast(np.asarray(length(t), float), np.asarray(speed(t), float),
                                   a, y[n_act:])
                    else:
                        dft, _ = tendon_rate(length(t), speed(t), a, y[n_act:])
            except SolverError:
                # a trial state the fiber cannot balance: NaN makes the solver shrink the step
                dft = np.full(nm, np.nan)
            out.append(dft)
        return np.concatenate(out)

    stats = dict(nfev=0, njev=0, nlu=0, message="no states: evaluated at the output times")
    if n_act or n_ten:
        y0v = np.concatenate(y0)
        r0 = rhs(t0, y0v)
        if not np.all(np.isfinite(r0)):
            bad = [str(p.names[k % nm]) for k in np.flatnonzero(~np.isfinite(r0))]
            raise SolverError(f"simulate_mtu: the state derivative is not finite at the initial "
                              f"state for muscle(s) {sorted(set(bad))}", time=t0)
        kw = {}
        if method in ("Radau", "BDF"):
            kw["jac_sparsity"] = _pattern(n_act, n_ten, nm)
        sol = solve_ivp(rhs, (t0, float(times[-1])), y0v, method=method, t_eval=times,
                        rtol=rtol, atol=atol, max_step=max_step, **kw)
        if sol.status != 0 or sol.y.shape[1] != times.size:
            t_fail = float(sol.t[-1]) if sol.t.size else t0
            raise SolverError(f"simulate_mtu ({tendon}, {method}): integration failed: "
                              f"{sol.message}", time=t_fail)
        y = sol.y.T
        stats = dict(nfev=int(sol.nfev), njev=int(sol.njev), nlu=int(sol.nlu),
                     message=str(sol.message))
    else:
        y = np.zeros((times.size, 0))

    u = np.stack([exc(t) for t in times])
    a_raw = y[:, :nm] if n_act else u
    l = np.stack([np.asarray(length(t), float) for t in times])
    v = np.stack([np.asarray(speed(t), float) for t in times])
    state = y[:, n_act:] if n_ten else None
    if tendon == "rigid":
        res = rigid_tendon(p, l, v, a_raw, c)
        detail, force, mtu = res, res.tendon_force, res
    else:
        _, res = tendon_rate(l, v, a_raw, state)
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
