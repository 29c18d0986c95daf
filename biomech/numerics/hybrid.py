"""One hybrid integrator: a stiff ODE solver run segment by segment across discrete mode switches.

Both the skeleton's forward dynamics (:func:`biomech.forward.integrate.integrate`: conditional
path points that enter or leave a path, where the tendon states are carried across the jump in
MTU length) and the MTU simulation (:func:`biomech.muscle.simulate.simulate_mtu`: fibers held at
or released from their minimum length) are piecewise-smooth systems. Within a mode the
right-hand side is smooth and :func:`scipy.integrate.solve_ivp` integrates it; a *switch event*
(a terminal event function of the current mode) ends the segment, the :class:`Modes` object
maps the event state to the next mode (and state), and the integration restarts there.

Resource guards (:class:`Guards`): a largest number of steps, a wall-clock budget and a
divergence bound on the state; when one trips, the integration ends with ``status == 2`` and a
message naming the guard, the outputs reached so far and the last accepted step as the final
row, rather than running on (or hanging).

Shapes: ``y0`` (n,), ``t_eval`` (nt,) increasing; outputs ``t`` (k,), ``y`` (k, n), ``modes``
(k,) the mode at each output time (a held output of the mode's ``tag``).
"""
from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np
from scipy.integrate import solve_ivp

from biomech.errors import SolverError


class Modes:
    """The discrete part of a hybrid system (subclass it; the base class has one mode and no
    switches, i.e. a plain ODE).

    ``initial(t, y)`` the mode at the start; ``activate(mode)`` is called before each segment
    (e.g. to set what the right-hand side holds fixed); ``events(mode)`` the terminal switch
    events of that mode (callables ``(t, y) -> float`` with ``direction``); ``switch(t, y,
    fired, mode)`` the state after the events ``fired`` (indices into ``events(mode)``) at (t, y):
    returns ``(t, y, mode)`` (a switch may step off the switching surface); ``tag(mode)`` what
    the outputs record of a mode (default the mode itself)."""

    def initial(self, t, y):
        return None

    def activate(self, mode) -> None:
        return None

    def events(self, mode) -> list:
        return []

    def switch(self, t, y, fired, mode):
        return t, y, mode

    def tag(self, mode):
        return mode


@dataclass
class Guards:
    """Resource limits of one integration: ``max_steps`` accepted steps (all segments),
    ``max_wall_time`` seconds, ``max_abs_state``: a state component beyond this (or non-finite)
    is divergence. None disables a guard."""

    max_steps: int | None = 1_000_000
    max_wall_time: float | None = None
    max_abs_state: float | None = 1e8


class _GuardTripped(Exception):
    pass


class _StepWatch:
    """A non-terminal event that solve_ivp evaluates once per accepted step: counts the steps,
    keeps the last accepted (t, y) and trips the guards."""

    terminal = False
    direction = 0.0

    def __init__(self, guards: Guards, tic: float):
        self.g = guards
        self.tic = tic
        self.steps = 0
        self.last = None
        self._seen = None

    def __call__(self, t, y):
        if self._seen == t:  # solve_ivp calls it again only to locate a root: not a step
            return 1.0
        self._seen = t
        self.steps += 1
        g = self.g
        if g.max_abs_state is not None and not (np.all(np.isfinite(y)) and np.abs(y).max() <= g.max_abs_state):
            raise _GuardTripped(f"divergence guard: a state component left +-{g.max_abs_state:g} (or is not finite) "
                                f"at t = {t:.6g} s")
        self.last = (float(t), np.array(y, dtype=float))
        if g.max_steps is not None and self.steps > g.max_steps:
            raise _GuardTripped(f"step guard: more than {g.max_steps} steps (t = {t:.6g} s)")
        if g.max_wall_time is not None and _time.perf_counter() - self.tic > g.max_wall_time:
            raise _GuardTripped(f"wall-time guard: more than {g.max_wall_time:g} s of computation (t = {t:.6g} s)")
        return 1.0


@dataclass
class HybridResult:
    """Outputs of :func:`integrate_hybrid`. ``status`` 0: reached the end; 1: a terminal user
    event; 2: a resource guard stopped it (``message`` says which); -1: the solver failed."""

    t: np.ndarray
    y: np.ndarray
    modes: list
    status: int
    message: str
    t_events: list = field(default_factory=list)
    y_events: list = field(default_factory=list)
    segments: int = 0
    steps: int = 0
    nfev: int = 0
    njev: int = 0
    nlu: int = 0


def _terminal(event):
    """A switch event as solve_ivp needs it: terminal, with its direction."""
    if getattr(event, "terminal", False) is True:
        return event

    def ev(t, y):
        return event(t, y)
    ev.terminal = True
    ev.direction = getattr(event, "direction", 0.0)
    return ev


def _segment(fun, t, t1, y, method, t_eval, events, kw, label):
    if kw.get("first_step") is not None and kw["first_step"] > t1 - t:  # a segment shorter than it
        kw = dict(kw, first_step=None)
    try:
        return solve_ivp(fun, (t, t1), y, method=method, t_eval=t_eval, events=events, **kw)
    except SolverError:
        raise
    except (RuntimeError, ValueError, np.linalg.LinAlgError) as exc:  # e.g. a singular Newton matrix
        raise SolverError(f"{label}: integration failed: {exc}", time=t) from None


def integrate_hybrid(fun, t_span, y0, t_eval, *, method="BDF", modes: Modes | None = None, events=(),
                     guards: Guards | None = None, max_segments: int = 10000, max_stalls: int = 50,
                     label: str = "integration", **solver_options) -> HybridResult:
    """Integrate ``y' = fun(t, y)`` over ``t_span`` from ``y0`` with the mode switches of ``modes``.

    ``events``: user events (solve_ivp's form); a terminal one ends the integration (status 1)
    if it comes no later than the next switch. ``solver_options`` go to solve_ivp (rtol, atol,
    jac, max_step, first_step, a solver's own options). A switch that makes no progress (the
    segment shorter than 1e-12 of the time) more than ``max_stalls`` times in a row, or more
    than ``max_segments`` segments, raise :class:`~biomech.errors.SolverError` (chattering).
    """
    modes = modes if modes is not None else Modes()
    guards = guards if guards is not None else Guards()
    t0, t1 = float(t_span[0]), float(t_span[1])
    t_eval = np.asarray(t_eval, dtype=float)
    y = np.asarray(y0, dtype=float)
    n_user = len(events)
    watch = _StepWatch(guards, _time.perf_counter())
    t, mode = t0, modes.initial(t0, y)
    times, states, tags = [], [], []
    t_events = [[] for _ in events]
    y_events = [[] for _ in events]
    stats = dict(nfev=0, njev=0, nlu=0)
    status, message, stalls = 0, "reached the end time", 0

    def emit(st, sy):
        if st.size:
            last = times[-1][-1] if times else -np.inf
            keep = st > last
            if not keep.any():  # (an empty entry would hide the last time emitted)
                return
            times.append(st[keep])
            states.append(sy[keep])
            tags.extend([modes.tag(mode)] * int(keep.sum()))

    for segment in range(1, max_segments + 1):
        modes.activate(mode)
        switches = [_terminal(e) for e in modes.events(mode)]
        all_events = list(events) + list(switches) + [watch]
        seg_eval = t_eval[(t_eval >= t) & (t_eval <= t1)]
        try:
            sol = _segment(fun, t, t1, y, method, seg_eval, all_events, solver_options, label)
        except _GuardTripped as trip:
            if watch.last is not None and watch.last[0] > (times[-1][-1] if times else -np.inf):
                emit(np.array([watch.last[0]]), watch.last[1][None])
            status, message = 2, str(trip)
            break
        for k in stats:
            stats[k] += int(getattr(sol, k, 0))
        st = np.asarray(sol.t, dtype=float)
        sy = np.asarray(sol.y, dtype=float).reshape(y.size, -1).T
        if st.size and st[0] == t0 and segment == 1:
            sy[0] = y  # the initial state exactly, not its interpolant
        emit(st, sy)
        if sol.status < 0:
            status, message = -1, str(sol.message)
            break
        for i in range(n_user):
            t_events[i] += list(sol.t_events[i])
            y_events[i] += list(sol.y_events[i])
        if sol.status == 0:
            break
        user_hit = [sol.t_events[i][-1] for i in range(n_user)
                    if len(sol.t_events[i]) and getattr(events[i], "terminal", False)]
        fired = [j for j in range(len(switches)) if len(sol.t_events[n_user + j])]
        t_sw = min((sol.t_events[n_user + j][-1] for j in fired), default=np.inf)
        if user_hit and min(user_hit) <= t_sw:
            status, message = 1, "a termination event occurred"
            break
        first = [j for j in fired if sol.t_events[n_user + j][-1] == t_sw]
        y_sw = np.asarray(sol.y_events[n_user + first[0]][-1], dtype=float)
        stalls = stalls + 1 if t_sw - t <= 1e-12 * max(1.0, abs(t_sw)) else 0
        if stalls > max_stalls:
            raise SolverError(f"{label}: mode switches {first} keep firing without progress (chattering)", time=t_sw)
        t, y, mode = modes.switch(t_sw, y_sw, first, mode)
        if t >= t1:
            break
    else:
        raise SolverError(f"{label}: more than {max_segments} mode switches", time=t)
    n = y.size
    return HybridResult(t=np.concatenate(times) if times else np.zeros(0),
                        y=np.concatenate(states) if states else np.zeros((0, n)), modes=tags, status=status,
                        message=message, t_events=[np.array(v) for v in t_events],
                        y_events=[np.array(v).reshape(-1, n) for v in y_events], segments=segment,
                        steps=watch.steps, **stats)
