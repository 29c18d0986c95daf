"""Prescribed external loads (an ExternalLoads file) during a forward simulation.

OpenSim's ExternalForce semantics, as :mod:`biomech.model.loads` applies them to inverse
dynamics: each force, point and torque column is interpolated in time (constant for 1 sample,
linear for 2 or 3, the interpolating natural cubic spline for more); at each state the force
and torque are rotated from their stated frame into ground, and a point given in ground (lab
data) is re-expressed as a station of the applied body at the current pose, i.e. the force
acts on the body at the point of ground where the data put it at that instant. Without a point
the force acts at the body origin. Here the interpolant is built once and evaluated at any t.
"""
from __future__ import annotations

import numpy as np
from scipy.interpolate import CubicSpline, interp1d

from biomech.errors import DataError
from biomech.forward.bodies import cross


class PrescribedLoads:
    """The ExternalForces of ``loads`` (:class:`~biomech.io.external_loads.ExternalLoads`) on
    ``model``; :meth:`wrenches` gives each load's wrench in ground at time t."""

    def __init__(self, model, loads):
        self.source = str(loads.path)
        self.names = []
        self.body, self.force_frame, self.point_frame = [], [], []
        blocks, self._cols = [], []
        col = 0
        for f in loads.forces:
            def body(name, role):
                try:
                    return model.body_index(name)
                except DataError:
                    raise DataError(f"{loads.path}: ExternalForce {f.name!r}: {role} {name!r} is not a body of "
                                    f"model {model.name!r} (bodies: ground, {', '.join(model.body_names)})") from None
            b = body(f.applied_to_body, "applied_to_body")
            if b < 0:
                raise DataError(f"{loads.path}: ExternalForce {f.name!r} is applied to ground; it must act on a body")
            self.names.append(f.name)
            self.body.append(b)
            self.force_frame.append(body(f.force_expressed_in_body, "force_expressed_in_body"))
            self.point_frame.append(body(f.point_expressed_in_body, "point_expressed_in_body"))
            cols = []
            for arr, what in ((f.force, "force"), (f.point, "point"), (f.torque, "torque")):
                if arr is None:
                    cols.append(None)
                    continue
                arr = np.asarray(arr, dtype=float)
                if not np.all(np.isfinite(arr)):
                    raise DataError(f"{loads.path}: ExternalForce {f.name!r}: its {what} columns contain NaN")
                blocks.append(arr)
                cols.append(slice(col, col + 3))
                col += 3
            self._cols.append(cols)
        self.n = len(self.names)
        t = np.asarray(loads.time, dtype=float)
        self.t_range = (float(t[0]), float(t[-1]))
        data = np.hstack(blocks) if blocks else np.zeros((t.size, 0))
        if t.size == 1:
            self._spline = lambda x, d=data: d[0]
        elif t.size <= 3:
            self._spline = interp1d(t, data, axis=0, fill_value="extrapolate")
        else:
            self._spline = CubicSpline(t, data, axis=0, bc_type="natural")
        self.body = np.array(self.body, dtype=int)
        self.force_frame = np.array(self.force_frame, dtype=int)
        self.point_frame = np.array(self.point_frame, dtype=int)
        self._simple = bool(np.all(self.force_frame < 0) and np.all(self.point_frame < 0)
                            and all(c[0] is not None and c[1] is not None for c in self._cols))
        if self._simple:
            self._fcols = np.array([np.arange(c[0].start, c[0].stop) for c in self._cols], dtype=int).reshape(-1, 3)
            self._pcols = np.array([np.arange(c[1].start, c[1].stop) for c in self._cols], dtype=int).reshape(-1, 3)
            self._tcols = (np.array([np.arange(c[2].start, c[2].stop) for c in self._cols], dtype=int).reshape(-1, 3)
                           if all(c[2] is not None for c in self._cols) else None)
            if self._tcols is None and any(c[2] is not None for c in self._cols):
                self._simple = False
        self._last_t, self._last_y = None, None

    def check_window(self, t0: float, t1: float) -> None:
        lo, hi = self.t_range
        tol = 1e-9 * max(1.0, abs(hi))
        if t0 < lo - tol or t1 > hi + tol:
            raise DataError(f"{self.source}: the load data cover [{lo}, {hi}] s, but the simulation runs over "
                            f"[{t0}, {t1}] s")

    def wrenches(self, t: float, X: np.ndarray) -> np.ndarray:
        """(n_loads, 6) wrenches [force, moment about the ground origin] in ground at time t.

        ``X`` (1 + n_bodies, 4, 4): placements of ground (slot 0) and the bodies (slot 1 + b)."""
        if self._last_t != t:
            self._last_t, self._last_y = t, np.asarray(self._spline(t), dtype=float)
        y = self._last_y
        if self._simple:  # force, point (and torque) in ground: one vectorized pass
            F = y[self._fcols]
            p = y[self._pcols]
            M = cross(p, F)
            if self._tcols is not None:
                M = M + y[self._tcols]
            return np.concatenate([F, M], axis=1)
        out = np.zeros((self.n, 6))
        for k in range(self.n):
            cf, cp, ct = self._cols[k]
            F = y[cf] if cf is not None else np.zeros(3)
            ff = self.force_frame[k]
            if ff >= 0:
                F = X[1 + ff, :3, :3] @ F
            if cp is None:
                p = X[1 + self.body[k], :3, 3]
            else:
                p = y[cp]
                pf = self.point_frame[k]
                if pf >= 0:
                    p = X[1 + pf, :3, :3] @ p + X[1 + pf, :3, 3]
            M = cross(p, F)
            if ct is not None:
                T = y[ct]
                M = M + (X[1 + ff, :3, :3] @ T if ff >= 0 else T)
            out[k, :3], out[k, 3:] = F, M
        return out
