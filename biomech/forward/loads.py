"""Prescribed external loads (an ExternalLoads file) during a forward simulation.

OpenSim's ExternalForce semantics, implemented once in :mod:`biomech.model.loads` (which
inverse dynamics uses too): each force, point and torque column is interpolated in time
(constant for 1 sample, linear for 2 or 3, the interpolating natural cubic spline for more);
at each state the force and torque are rotated from their stated frame into ground, and a
point given in ground (lab data) is re-expressed as a station of the applied body at the
current pose, i.e. the force acts on the body at the point of ground where the data put it at
that instant. Without a point the force acts at the body origin. Here the interpolant is
built once and evaluated at any t.
"""
from __future__ import annotations

import numpy as np

from biomech.errors import DataError
from biomech.model.loads import LoadColumns


class PrescribedLoads:
    """The ExternalForces of ``loads`` (:class:`~biomech.io.external_loads.ExternalLoads`) on
    ``model``; :meth:`wrenches` gives each load's wrench in ground at time t."""

    def __init__(self, model, loads):
        self._lc = lc = LoadColumns(model, loads)
        self.source = lc.source
        self.names = list(lc.names)
        self.n = lc.n
        self.body, self.force_frame, self.point_frame = lc.body, lc.force_frame, lc.point_frame
        self.t_range = lc.t_range
        self._spline = lc.interpolant(many_calls=True) if lc.data.shape[1] else (lambda t: np.zeros(0))
        self._last_t, self._last_y = None, None

    @property
    def in_ground(self) -> bool:
        """True when every force and point is given in ground (the wrenches do not depend on the pose)."""
        return self._lc.in_ground

    def check_window(self, t0: float, t1: float) -> None:
        lo, hi = self.t_range
        tol = 1e-9 * max(1.0, abs(hi))
        if t0 < lo - tol or t1 > hi + tol:
            raise DataError(f"{self.source}: the load data cover [{lo}, {hi}] s, but the simulation runs over "
                            f"[{t0}, {t1}] s")

    def ground_wrenches_at(self, times: np.ndarray) -> np.ndarray:
        """(n_times, n_loads, 6) wrenches in ground at ``times`` (n_times,) for loads given in
        ground (``in_ground``): one vectorized spline evaluation."""
        if not self.in_ground:
            raise DataError(f"{self.source}: the loads are expressed in a body; their wrenches depend on the pose")
        y = np.asarray(self._spline(np.asarray(times, dtype=float)), dtype=float).reshape(len(times), -1)
        return self._lc.ground_wrenches(y)

    def wrenches(self, t: float, X: np.ndarray) -> np.ndarray:
        """(n_loads, 6) wrenches [force, moment about the ground origin] in ground at time t.

        ``X`` (1 + n_bodies, 4, 4): placements of ground (slot 0) and the bodies (slot 1 + b)."""
        if self._last_t != t:
            self._last_t, self._last_y = t, np.asarray(self._spline(t), dtype=float)
        y = self._last_y
        lc = self._lc
        if lc.in_ground:  # force, point (and torque) in ground: one vectorized pass
            return lc.ground_wrenches(y)
        out = np.zeros((self.n, 6))
        for k in range(self.n):
            out[k] = lc.wrench(k, y, lambda b: X[1 + b])
        return out
