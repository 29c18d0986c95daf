"""Integration of a :class:`~biomech.forward.dynamics.ForwardModel`.

- :func:`integrate` with a scipy method (default ``'BDF'``; ``'Radau'`` and ``'LSODA'`` also use
  the model's Jacobian; the explicit ``'RK45'``, ``'DOP853'`` suit passive skeletons only):
  ``scipy.integrate.solve_ivp`` with the structured Jacobian of
  :meth:`ForwardModel.jacobian`, output at requested times, stop events.
- :func:`integrate` with ``method='semi-implicit'``: linearly implicit Euler,
  ``(I - h J) dx = h f(t, x)``, one right-hand side per step, first order, strongly damping for
  the stiff muscle and contact modes: a fixed step ``h`` whose cost per simulated second is known
  in advance, for real-time use. The Jacobian and its factorization (:class:`BlockLU`) are
  refreshed every ``jacobian_interval`` steps (1 where contacts open and close); a step that
  fails (non-finite, or a normalized muscle state jumping by more than 0.5) is redone with fresh
  Jacobians in halves, recursively.

Events are callables ``event(t, x) -> float`` with optional ``terminal`` and ``direction``
attributes, as for solve_ivp; :mod:`biomech.forward.events` builds the common ones.
"""
from __future__ import annotations

import time as _time

import numpy as np

from biomech.errors import SolverError
from biomech.forward.defaults import DEFAULT_SAMPLE_RATE
from biomech.forward.linear_solve import BlockLU, StructuredBDF
from biomech.forward.results import SimulationResult
from biomech.numerics.hybrid import Guards, Modes, integrate_hybrid

FIXED_STEP_METHODS = ("semi-implicit",)


#: Absolute tolerance of the speeds relative to that of the other states (speeds are 10-100 times
#: larger than angles, normalized forces and activations).
SPEED_ATOL_FACTOR = 100.0


def state_atol(layout, atol) -> np.ndarray:
    """Per-state absolute tolerances (n,): ``atol`` for coordinates, tendon states and
    activations, ``SPEED_ATOL_FACTOR * atol`` for speeds; an array is used as given."""
    if np.ndim(atol) > 0:
        return np.asarray(atol, dtype=float)
    out = np.full(layout.n, float(atol))
    out[layout.w] *= SPEED_ATOL_FACTOR
    return out


#: Largest |state component| before a simulation counts as diverged (angles in rad, speeds in
#: rad/s, normalized muscle states: far beyond anything physical).
MAX_ABS_STATE = 1e6


def integrate(fm, x0, t0: float, t1: float, *, method: str = "BDF", rtol: float = 1e-4, atol=1e-5,
              t_eval=None, events=(), max_step: float = np.inf, first_step=None, step: float = 1e-3,
              jacobian_interval: int = 10, max_steps: int | None = 1_000_000, max_wall_time: float | None = None,
              max_abs_state: float | None = MAX_ABS_STATE) -> SimulationResult:
    """Integrate ``fm`` from state ``x0`` (n,) over [t0, t1] s.

    ``t_eval``: output times (default: every step for fixed-step methods, ``DEFAULT_SAMPLE_RATE``
    otherwise, plus t1). ``rtol``/``atol``: solve_ivp tolerances (``atol`` a scalar, see
    :func:`state_atol`, or (n,)). ``step`` and ``jacobian_interval``: the fixed-step methods'
    step [s] and Jacobian refresh period.

    Resource guards: ``max_steps`` accepted steps, ``max_wall_time`` seconds of computation,
    ``max_abs_state`` the divergence bound on every state component (None disables one). When
    one trips the result has ``status == 2``, ``message`` naming the guard, and the outputs up to
    the last accepted step (no exception, no hang)."""
    out, wall = _run(fm, x0, t0, t1, method, rtol, atol, t_eval, events, max_step, first_step, step,
                     jacobian_interval, Guards(max_steps=max_steps, max_wall_time=max_wall_time,
                                               max_abs_state=max_abs_state))
    return SimulationResult.from_integration(fm, method=method, wall_time=wall, **out)


def integrate_to(fm, x0, t0: float, t1: float, *, method: str = "BDF", rtol: float = 1e-4, atol=1e-5,
                 first_step=None, step: float = 1e-3, jacobian_interval: int = 10) -> np.ndarray:
    """The state (n,) at t1 of :func:`integrate` (same arguments, default guards), without the
    :class:`SimulationResult` (its muscle geometry and details at the output times cost about
    a millisecond: a tracking plant integrates one short interval at a time)."""
    out, _ = _run(fm, x0, t0, t1, method, rtol, atol, [t1], (), np.inf, first_step, step, jacobian_interval,
                  Guards(max_abs_state=MAX_ABS_STATE))
    return np.asarray(out["x"])[-1]


def _run(fm, x0, t0, t1, method, rtol, atol, t_eval, events, max_step, first_step, step, jacobian_interval,
         guards):
    """The integration behind :func:`integrate`: ``(outputs, wall time)``."""
    x0 = np.asarray(x0, dtype=float)
    if x0.shape != (fm.layout.n,):
        raise SolverError(f"initial state has shape {x0.shape}, expected ({fm.layout.n},) (see biomech.forward.state)")
    if not t1 > t0:
        raise SolverError(f"the end time t1 = {t1} s must come after t0 = {t0} s")
    if fm.loads is not None:
        fm.loads.check_window(t0, t1)
    fm.n_rhs = fm.n_jac = 0
    fm.rhs_time = fm.jac_time = 0.0
    tic = _time.perf_counter()
    if method in FIXED_STEP_METHODS:
        out = _fixed_step(fm, x0, t0, t1, step, method, jacobian_interval, t_eval, events, guards)
    else:
        if t_eval is None:
            t_eval = np.unique(np.append(np.arange(t0, t1, 1.0 / DEFAULT_SAMPLE_RATE), t1))
        t_eval = np.asarray(t_eval, dtype=float)
        out = _solve_ivp_with_switches(fm, x0, t0, t1, method, rtol, state_atol(fm.layout, atol), t_eval,
                                       list(events), max_step, first_step, guards)
    wall = _time.perf_counter() - tic
    if out["status"] < 0:
        raise SolverError(f"forward integration ({method}) failed: {out['message']}",
                          time=float(out["time"][-1]) if len(out["time"]) else t0)
    return out, wall


class _PathSwitches(Modes):
    """The conditional path points as the hybrid system's switches: at each, the tendon states
    are carried across the jump in MTU length (:meth:`ForwardModel.remap_tendon_states`), and
    the state is stepped off the switching surface before the events are armed again."""

    def __init__(self, fm, t1):
        self.fm, self.t1 = fm, t1
        self.switches = fm.path_switch_events()

    def events(self, mode):
        return self.switches

    def switch(self, t, y, fired, mode):
        fm = self.fm
        x = fm.remap_tendon_states(t, y)
        if t >= self.t1:
            return t, x, mode
        step = min(1e-9 * max(1.0, abs(t)), 0.5 * (self.t1 - t))
        return t + step, x + step * fm(t, x), mode


def _solve_ivp_with_switches(fm, x0, t0, t1, method, rtol, atol, t_eval, events, max_step, first_step, guards):
    """solve_ivp through :func:`biomech.numerics.hybrid.integrate_hybrid`, stopped at every
    conditional-path-point switch to carry the tendon states across the jump in MTU length."""
    implicit = method in ("BDF", "Radau", "LSODA")
    kw = dict(jac=fm.jacobian) if implicit else {}
    solver = method
    if method == "BDF":  # the same method, its Newton systems solved through their block structure
        solver = StructuredBDF
        kw["layout"] = fm.layout
    if first_step is not None:
        kw["first_step"] = first_step
    res = integrate_hybrid(fm, (t0, t1), x0, t_eval, method=solver, modes=_PathSwitches(fm, t1), events=events,
                           guards=guards, label=f"forward integration ({method})", rtol=rtol, atol=atol,
                           max_step=max_step, **kw)
    return dict(time=res.t, x=res.y, status=res.status, message=res.message, t_events=res.t_events,
                y_events=res.y_events, steps=None)


#: Largest change of a tendon state or activation in one fixed step before the step is redone in
#: smaller steps (these states are normalized: a change of more than this is a failed step).
MAX_MUSCLE_STATE_CHANGE = 0.5
MAX_SUBSTEP_DEPTH = 5


def _euler_step(fm, lu, t, x, h):
    """One linearly implicit Euler step, or None when it fails (non-finite, or a muscle state
    jumping by more than MAX_MUSCLE_STATE_CHANGE)."""
    try:
        dx = h * lu.solve(fm(t, x))
    except SolverError:
        return None
    L = fm.layout
    if not np.all(np.isfinite(dx)):
        return None
    if L.ns + L.nm and np.abs(dx[L.s.start:]).max() > MAX_MUSCLE_STATE_CHANGE:
        return None
    return x + dx


def _substeps(fm, I, t, x, h, scheme, h_nominal, depth=1):
    """The step [t, t + h] in two halves with fresh Jacobians, recursively."""
    if depth > MAX_SUBSTEP_DEPTH:
        raise SolverError(f"fixed-step integration ({scheme}, h = {h_nominal} s) diverged even in steps of "
                          f"{h:.2e} s; reduce the step", time=float(t))
    half = 0.5 * h
    for k in range(2):
        tk = t + k * half
        lu = BlockLU(I - half * fm.jacobian(tk, x), fm.layout)
        x_new = _euler_step(fm, lu, tk, x, half)
        x = x_new if x_new is not None else _substeps(fm, I, tk, x, half, scheme, h_nominal, depth + 1)
    return x


def _guard_message(guards, x, t, k, tic):
    """The tripped guard of the fixed-step loop after step k, or None."""
    if guards.max_abs_state is not None and not (np.all(np.isfinite(x)) and np.abs(x).max() <= guards.max_abs_state):
        return f"divergence guard: a state component left +-{guards.max_abs_state:g} at t = {t:.6g} s"
    if guards.max_steps is not None and k + 1 >= guards.max_steps:
        return f"step guard: {guards.max_steps} steps (t = {t:.6g} s)"
    if guards.max_wall_time is not None and _time.perf_counter() - tic > guards.max_wall_time:
        return f"wall-time guard: more than {guards.max_wall_time:g} s of computation (t = {t:.6g} s)"
    return None


def _fixed_step(fm, x0, t0, t1, h, scheme, jacobian_interval, t_eval, events, guards):
    n_steps = max(int(np.ceil((t1 - t0) / h - 1e-9)), 1)
    times = t0 + h * np.arange(n_steps + 1)
    times[-1] = t1
    n = x0.size
    I = np.eye(n)
    xs = np.empty((n_steps + 1, n))
    xs[0] = x0
    x = x0.copy()
    lu = None
    ev_vals = [float(e(t0, x0)) for e in events]
    track = bool(fm.path_switch_events())
    pattern = fm.paths.active(fm.coords.full_q(x0[fm.layout.z])) if track else None
    t_events = [[] for _ in events]
    y_events = [[] for _ in events]
    status, message = 0, "reached the end time"
    last = n_steps
    tic = _time.perf_counter()
    for k in range(n_steps):
        t, hk = times[k], times[k + 1] - times[k]
        if lu is None or k % jacobian_interval == 0:
            lu = BlockLU(I - hk * fm.jacobian(t, x), fm.layout)
        x_new = _euler_step(fm, lu, t, x, hk)
        if x_new is None:  # the step failed: redo it with fresh Jacobians in smaller steps
            x_new = _substeps(fm, I, t, x, hk, scheme, h)
            lu = None
        x = x_new
        if track:
            new = fm.paths.active(fm.coords.full_q(x[fm.layout.z]))
            if not np.array_equal(new, pattern):  # a conditional path point switched in this step
                x = fm.remap_tendon_states(times[k + 1], x, before=pattern)
                pattern = new
        xs[k + 1] = x
        stop = False
        for i, e in enumerate(events):
            g = float(e(times[k + 1], x))
            g0 = ev_vals[i]
            direction = getattr(e, "direction", 0)
            crossed = (g0 < 0 <= g or g0 > 0 >= g) and g != g0
            if crossed and (direction == 0 or np.sign(g - g0) == np.sign(direction)):
                frac = g0 / (g0 - g)
                te = t + frac * hk
                t_events[i].append(te)
                y_events[i].append(xs[k] + frac * (x - xs[k]))
                if getattr(e, "terminal", False):
                    stop = True
                    times[k + 1] = te
                    xs[k + 1] = y_events[i][-1]
            ev_vals[i] = g
        if stop:
            status, message, last = 1, "a termination event occurred", k + 1
            break
        tripped = _guard_message(guards, x, float(times[k + 1]), k, tic) if k + 1 < n_steps else None
        if tripped:  # a diverged state is not returned (as the adaptive methods do)
            status, message, last = 2, tripped, k if tripped.startswith("divergence") else k + 1
            break
    times, xs = times[:last + 1], xs[:last + 1]
    if t_eval is not None:
        te = np.asarray(t_eval, dtype=float)
        te = te[(te >= times[0] - 1e-12) & (te <= times[-1] + 1e-12)]
        xs = np.column_stack([np.interp(te, times, xs[:, j]) for j in range(n)]) if te.size else xs[:0]
        times = te
    return dict(time=times, x=xs, status=status, message=message,
                t_events=[np.array(v) for v in t_events],
                y_events=[np.array(v).reshape(-1, n) for v in y_events], steps=n_steps)
