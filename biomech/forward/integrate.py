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
from scipy.integrate import solve_ivp

from biomech.errors import SolverError
from biomech.forward.linear_solve import BlockLU, StructuredBDF
from biomech.forward.results import SimulationResult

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


def integrate(fm, x0, t0: float, t1: float, *, method: str = "BDF", rtol: float = 1e-4, atol=1e-5,
              t_eval=None, events=(), max_step: float = np.inf, first_step=None, step: float = 1e-3,
              jacobian_interval: int = 10) -> SimulationResult:
    """Integrate ``fm`` from state ``x0`` (n,) over [t0, t1] s.

    ``t_eval``: output times (default: every step for fixed-step methods, 100 Hz otherwise, plus
    t1). ``rtol``/``atol``: solve_ivp tolerances (``atol`` a scalar, see :func:`state_atol`, or
    (n,)). ``step`` and
    ``jacobian_interval``: the fixed-step methods' step [s] and Jacobian refresh period."""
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
        out = _fixed_step(fm, x0, t0, t1, step, method, jacobian_interval, t_eval, events)
    else:
        if t_eval is None:
            t_eval = np.unique(np.append(np.arange(t0, t1, 0.01), t1))
        t_eval = np.asarray(t_eval, dtype=float)
        out = _solve_ivp_with_switches(fm, x0, t0, t1, method, rtol, state_atol(fm.layout, atol), t_eval,
                                       list(events), max_step,
                                       first_step)
    wall = _time.perf_counter() - tic
    if out["status"] < 0:
        raise SolverError(f"forward integration ({method}) failed: {out['message']}",
                          time=float(out["time"][-1]) if len(out["time"]) else t0)
    return SimulationResult.from_integration(fm, method=method, wall_time=wall, **out)


def _solve_ivp_with_switches(fm, x0, t0, t1, method, rtol, atol, t_eval, events, max_step, first_step):
    """solve_ivp, stopped at every conditional-path-point switch to carry the tendon states
    across the jump in MTU length (:meth:`ForwardModel.remap_tendon_states`), then resumed."""
    implicit = method in ("BDF", "Radau", "LSODA")
    kw = dict(jac=fm.jacobian) if implicit else {}
    solver = method
    if method == "BDF":  # the same method, its Newton systems solved through their block structure
        solver = StructuredBDF
        kw["layout"] = fm.layout
    if first_step is not None:
        kw["first_step"] = first_step
    switches = fm.path_switch_events()
    all_events = list(events) + switches
    n_user = len(events)
    times, states = [], []
    t_events = [[] for _ in events]
    y_events = [[] for _ in events]
    t, x = t0, np.asarray(x0, dtype=float)
    status, message = 0, "reached the end time"
    n_switch = 0
    while True:
        seg_eval = t_eval[(t_eval >= t) & (t_eval <= t1)]
        try:
            sol = solve_ivp(fm, (t, t1), x, method=solver, t_eval=seg_eval, rtol=rtol, atol=atol,
                            events=all_events or None, max_step=max_step, **kw)
        except SolverError:
            raise
        except (ValueError, np.linalg.LinAlgError) as exc:
            raise SolverError(f"forward integration ({method}) failed: {exc}", time=t) from None
        st, sy = np.asarray(sol.t, dtype=float), np.asarray(sol.y, dtype=float).reshape(x.size, -1)
        if st.size:
            last = max((tt[-1] for tt in times if tt.size), default=-np.inf)
            keep = st > last
            times.append(st[keep])
            states.append(sy.T[keep])
        if sol.status < 0:
            return dict(time=np.concatenate(times) if times else np.zeros(0),
                        x=np.concatenate(states) if states else np.zeros((0, x.size)),
                        status=-1, message=str(sol.message), t_events=t_events, y_events=y_events, steps=None)
        for i in range(n_user):
            t_events[i] += list(sol.t_events[i])
            y_events[i] += list(sol.y_events[i])
        if sol.status == 0:
            break
        user_hit = [i for i in range(n_user) if len(sol.t_events[i]) and getattr(events[i], "terminal", False)]
        hits = [(sol.t_events[n_user + j][-1], j) for j in range(len(switches)) if len(sol.t_events[n_user + j])]
        if user_hit and (not hits or min(sol.t_events[i][-1] for i in user_hit) <= min(h for h, _ in hits)):
            status, message = 1, "a termination event occurred"
            break
        t_sw = min(h for h, _ in hits)
        j = min(hits)[1]
        x = fm.remap_tendon_states(t_sw, sol.y_events[n_user + j][-1])
        t = t_sw
        n_switch += 1
        if n_switch > 10000:
            raise SolverError("forward integration: more than 10000 path switches; a coordinate is chattering "
                              "across a conditional path point's range limit", time=t)
        # leave the switching surface before the event functions are armed again
        if t >= t1:
            break
        step = min(1e-9 * max(1.0, abs(t)), 0.5 * (t1 - t))
        x = x + step * fm(t, x)
        t = t + step
    return dict(time=np.concatenate(times) if times else np.zeros(0),
                x=np.concatenate(states) if states else np.zeros((0, x.size)), status=status, message=message,
                t_events=[np.array(v) for v in t_events],
                y_events=[np.array(v).reshape(-1, x.size) for v in y_events], steps=None)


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


def _fixed_step(fm, x0, t0, t1, h, scheme, jacobian_interval, t_eval, events):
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
    times, xs = times[:last + 1], xs[:last + 1]
    if t_eval is not None:
        te = np.asarray(t_eval, dtype=float)
        te = te[(te >= times[0] - 1e-12) & (te <= times[-1] + 1e-12)]
        xs = np.column_stack([np.interp(te, times, xs[:, j]) for j in range(n)]) if te.size else xs[:0]
        times = te
    return dict(time=times, x=xs, status=status, message=message,
                t_events=[np.array(v) for v in t_events],
                y_events=[np.array(v).reshape(-1, n) for v in y_events], steps=n_steps)
