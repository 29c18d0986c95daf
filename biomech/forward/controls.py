"""Controls of a forward simulation: muscle excitations and actuator controls over time.

A controls file in OpenSim's ``<name>_controls.sto`` form (what CMC and the ForwardTool write:
one column per actuator, named by the actuator, e.g. ``soleus_r`` or ``/forceset/soleus_r``) is
read directly. The controls are linear in time between samples and extrapolated linearly with
the first and last segments outside the file's span, as OpenSim's ControlLinear does
(``use_steps`` false; checked against OpenSim 4.6 by tests/reference/make_forward.py). An
actuator without a column gets control 0 (OpenSim's default control), with a warning naming
the muscles and actuators left out; a column that is neither raises a DataError.

Controls can also be given as constants (:meth:`Controls.constant`) or as any callable
``u(t) -> (n,)`` (:meth:`Controls.from_function`).
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from biomech.errors import DataError
from biomech.muscle.activation import excitation_from_activation
from biomech.muscle.activation import excitations_tracking_activations


def _actuator_of(label: str) -> str:
    """``soleus_r`` from ``soleus_r``, ``/forceset/soleus_r`` or ``soleus_r.excitation``."""
    lab = label.strip()
    if lab.startswith("/"):
        parts = [p for p in lab.split("/") if p]
        return parts[1] if len(parts) >= 2 and parts[0] == "forceset" else parts[-1]
    for suffix in (".excitation", ".control"):
        if lab.endswith(suffix):
            return lab[: -len(suffix)]
    return lab


@dataclass(frozen=True)
class Controls:
    """Controls named ``names`` (n,): linear between ``time`` (k,) samples of ``values``
    (k, n), or a callable ``function(t) -> (n,)`` when given."""

    names: tuple
    time: np.ndarray | None = None
    values: np.ndarray | None = None
    function: object = None
    source: str = ""

    @classmethod
    def constant(cls, names, values) -> "Controls":
        values = np.broadcast_to(np.asarray(values, dtype=float), (len(names),))
        return cls(tuple(names), np.zeros(1), values[None].copy(), source="constant")

    @classmethod
    def from_function(cls, names, function) -> "Controls":
        return cls(tuple(names), function=function, source="function")

    @classmethod
    def from_table(cls, table) -> "Controls":
        where = getattr(table, "path", None) or "controls table"
        t = np.asarray(table.time, dtype=float)
        if t.size == 0:
            raise DataError(f"{where}: no rows")
        if np.any(np.diff(t) < 0):
            raise DataError(f"{where}: time must not decrease")
        if not np.all(np.isfinite(table.data)):
            bad = [table.labels[c] for c in np.flatnonzero(~np.isfinite(table.data).all(axis=0))]
            raise DataError(f"{where}: column(s) {', '.join(bad[:8])} contain NaN or infinite values")
        return cls(tuple(_actuator_of(lab) for lab in table.labels), t, np.asarray(table.data, dtype=float),
                   source=str(where))

    def __call__(self, t: float) -> np.ndarray:
        """Controls (n,) at time t."""
        if self.function is not None:
            return np.asarray(self.function(t), dtype=float)
        tt = self.time
        if tt.size == 1:
            return self.values[0].copy()
        k = min(max(int(np.searchsorted(tt, t, side="right")) - 1, 0), tt.size - 2)
        dt = tt[k + 1] - tt[k]
        if dt <= 0:
            return self.values[k + 1].copy()
        f = (t - tt[k]) / dt
        return self.values[k] + f * (self.values[k + 1] - self.values[k])

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        """Sample times strictly inside (t0, t1), where the controls have kinks."""
        if self.time is None:
            return np.zeros(0)
        return self.time[(self.time > t0) & (self.time < t1)]


class ControlMap:
    """Controls bound to a model: excitations (nm,) of the muscles and controls (na,) of the
    non-muscle actuators (``actuator_names``), evaluated at a time."""

    def __init__(self, controls: Controls | None, muscle_names, actuator_names, *, default: float = 0.0):
        self.controls = controls
        self.muscle_names = tuple(muscle_names)
        self.actuator_names = tuple(actuator_names)
        nm, na = len(self.muscle_names), len(self.actuator_names)
        if controls is None:
            self._m = np.full(nm, -1)
            self._a = np.full(na, -1)
        else:
            col = {}
            for i, n in enumerate(controls.names):
                col.setdefault(n, i)
            known = set(self.muscle_names) | set(self.actuator_names)
            unknown = [n for n in controls.names if n not in known]
            if unknown:
                raise DataError(f"{controls.source}: control column(s) {', '.join(unknown[:10])} name no muscle or "
                                f"actuator of the model (muscles: {', '.join(self.muscle_names[:6])}, ...; "
                                f"actuators: {', '.join(self.actuator_names) or 'none'})")
            self._m = np.array([col.get(n, -1) for n in self.muscle_names], dtype=int)
            self._a = np.array([col.get(n, -1) for n in self.actuator_names], dtype=int)
            left = [n for n, c in zip(self.muscle_names + self.actuator_names, np.concatenate([self._m, self._a]))
                    if c < 0]
            if left:
                warnings.warn(f"{controls.source}: no controls for {len(left)} actuator(s) "
                              f"({', '.join(left[:8])}{', ...' if len(left) > 8 else ''}); their control is "
                              f"{default}", stacklevel=3)
        self.default = float(default)
        self._last_t = None
        self._last = None
        self._nm = nm
        # sampled controls: columns already in (muscles, actuators) order
        self._table = None
        if controls is not None and controls.function is None:
            idx = np.concatenate([self._m, self._a]).astype(int)
            vals = np.where(idx >= 0, controls.values[:, np.maximum(idx, 0)] if idx.size else 0.0, self.default)
            self._table = (controls.time, np.ascontiguousarray(vals))

    def __call__(self, t: float):
        """(excitations (nm,), actuator controls (na,)) at time t (arrays to be read, not written)."""
        if self._last_t == t:
            return self._last
        if self._table is not None:
            tt, vals = self._table
            if tt.size == 1:
                u = vals[0]
            else:
                k = min(max(int(np.searchsorted(tt, t, side="right")) - 1, 0), tt.size - 2)
                f = (t - tt[k]) / (tt[k + 1] - tt[k]) if tt[k + 1] > tt[k] else 1.0
                u = vals[k] + f * (vals[k + 1] - vals[k])
            e, c = u[:self._nm], u[self._nm:]
        else:
            u = np.zeros(0) if self.controls is None else self.controls(t)
            e = np.where(self._m >= 0, u[np.maximum(self._m, 0)] if u.size else 0.0, self.default)
            c = np.where(self._a >= 0, u[np.maximum(self._a, 0)] if u.size else 0.0, self.default)
        self._last_t, self._last = t, (e, c)
        return e, c

    def at_times(self, times) -> tuple[np.ndarray, np.ndarray]:
        """(excitations (n, nm), actuator controls (n, na)) at the times (n,): the values of
        ``self(t)`` at each, vectorized for sampled controls (the same arithmetic)."""
        times = np.asarray(times, dtype=float)
        if self._table is None:
            e, c = np.empty((times.size, self._m.size)), np.empty((times.size, self._a.size))
            for k, t in enumerate(times.tolist()):
                e[k], c[k] = self(t)
            return e, c
        tt, vals = self._table
        if tt.size == 1:
            u = np.repeat(vals[:1], times.size, axis=0)
        else:
            k = np.clip(np.searchsorted(tt, times, side="right") - 1, 0, tt.size - 2)
            t0, t1 = tt[k], tt[k + 1]
            rising = t1 > t0
            f = np.where(rising, (times - t0) / np.where(rising, t1 - t0, 1.0), 1.0)
            u = vals[k] + f[:, None] * (vals[k + 1] - vals[k])
        return u[:, :self._nm], u[:, self._nm:]

    def breakpoints(self, t0: float, t1: float) -> np.ndarray:
        return np.zeros(0) if self.controls is None else self.controls.breakpoints(t0, t1)


def excitations_from_activations(params, time, activation, *, model: str = "native", extra=None) -> Controls:
    """Controls whose excitations reproduce the activations ``activation`` (n, nm) at ``time``
    (n,) s through the muscles' activation dynamics (:func:`biomech.muscle.activation.
    excitation_from_activation` with da/dt from a cubic spline of the activations): the way
    from a static-optimization result to a forward simulation of the same trial. ``extra``:
    optional ``(names, values (n, k))`` of other actuators' controls (e.g. reserves)."""
    from scipy.interpolate import CubicSpline


    time = np.asarray(time, dtype=float)
    act = np.asarray(activation, dtype=float)
    rate = CubicSpline(time, act, axis=0)(time, 1) if time.size > 1 else np.zeros_like(act)
    u = excitation_from_activation(params, act, rate, model=model)
    names = tuple(str(n) for n in params.names)
    if extra is not None:
        names += tuple(extra[0])
        u = np.column_stack([u, np.asarray(extra[1], dtype=float)])
    return Controls(names, time, u, source="excitations from activations")


def controls_from_static_optimization(result, params) -> Controls:
    """Controls that replay a static-optimization result forward: the muscles' excitations
    whose activation dynamics reach the solved activations at every frame, replayed linearly
    between frames as a controls file is (:func:`biomech.muscle.activation.
    excitations_tracking_activations`, within each muscle's [min_control, max_control]),
    followed by the reserve and residual actuators' controls (``result.controls``, (n, na)),
    linear between the result's frames (``result.time``, (n,) s). ``params``: the model's
    MuscleParameters."""

    time = np.asarray(result.time, dtype=float)
    act = np.asarray(result.activation, dtype=float)
    if not np.all(np.isfinite(act)):
        bad = np.flatnonzero(~np.isfinite(act).all(axis=1))
        raise DataError(f"static-optimization result: activations are NaN at {bad.size} frame(s) "
                        f"(first at t = {time[bad[0]]:.4f} s); failed frames cannot be replayed")
    exc, _ = excitations_tracking_activations(params, time, act)  # within the control bounds
    names = tuple(str(n) for n in result.muscle_names) + tuple(str(n) for n in result.actuator_names)
    values = np.column_stack([exc, np.asarray(result.controls, dtype=float).reshape(time.size, -1)])
    return Controls(names, time, values, source="static-optimization solution")
