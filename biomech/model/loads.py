"""External loads on the model: sampled at the kinematics' times, turned into Pinocchio forces.

OpenSim's ExternalForce semantics (``OpenSim/Simulation/Model/ExternalForce.cpp``): each
force, point and torque column is interpolated over time (a constant for 1 sample, linear
for 2 or 3, an interpolating cubic GCVSpline — the natural cubic spline — for more); at each
state the force and torque are rotated from their stated frame into ground, the point is
re-expressed from its stated frame (ground for lab data) into the applied body at the
current pose, and the load acts on that body station. Without a point identifier the force
acts at the body origin.

This module is the one implementation of those semantics: :class:`LoadColumns` resolves an
ExternalLoads on a model (bodies, columns, checks) and interpolates its columns;
:func:`sample_external_loads` samples it at a trial's frames for inverse dynamics and static
optimization, and :class:`biomech.forward.loads.PrescribedLoads` evaluates it at any time of
a forward simulation.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from scipy.interpolate import PPoly, interp1d
from scipy.linalg.lapack import dgtsv

from biomech.errors import DataError


@dataclass(frozen=True)
class SampledLoad:
    """One external load at the frames' times: arrays (n, 3), in their stated frames."""

    name: str
    body: int  # model body index (never ground)
    force_frame: int  # body index, -1 for ground
    point_frame: int
    force: np.ndarray
    point: np.ndarray | None
    torque: np.ndarray | None


class NaturalCubic:
    """The natural cubic spline through y (n, m) at x (n,), n >= 3, evaluated at any times.

    The arithmetic is scipy's ``CubicSpline(x, y, axis=0, bc_type="natural")`` operation for
    operation (the same tridiagonal system for the knot slopes solved by the same LAPACK
    ``gtsv``, the same Hermite coefficients and PPoly's evaluation order), so the values are
    bit for bit scipy's; only the coefficients of the intervals asked for are formed, and
    none of scipy's per-call checks run (the caller has checked the data)."""

    def __init__(self, x: np.ndarray, y: np.ndarray):
        x = np.asarray(x, dtype=float)
        y = np.asarray(y, dtype=float)
        n = x.size
        dx = np.diff(x)
        dxr = dx[:, None]
        slope = np.diff(y, axis=0) / dxr
        zero = np.zeros(y.shape[1])
        d = np.empty(n)  # diagonal, super- and sub-diagonal of scipy's banded matrix
        d[1:-1] = 2 * (dx[:-1] + dx[1:])
        d[0], d[-1] = 2 * dx[0], 2 * dx[-1]
        du = np.concatenate([dx[:1], dx[:-1]])
        dl = np.concatenate([dx[1:], dx[-1:]])
        b = np.empty(y.shape, order="F")
        inner = b[1:-1]  # 3 * (dxr[1:] * slope[:-1] + dxr[:-1] * slope[1:]), in place
        np.multiply(dxr[1:], slope[:-1], out=inner)
        inner += dxr[:-1] * slope[1:]
        inner *= 3
        b[0] = -0.5 * zero * dx[0] ** 2 + 3 * (y[1] - y[0])
        b[-1] = 0.5 * zero * dx[-1] ** 2 + 3 * (y[-1] - y[-2])
        _, _, _, s, info = dgtsv(dl, d, du, b, 1, 1, 1, 1)
        if info != 0:  # cannot happen for increasing x (the system is diagonally dominant)
            raise DataError(f"natural cubic spline: singular system (info {info}); x must increase strictly")
        self.x, self.y, self.dx, self.slope, self.s = x, y, dx, slope, s

    def __call__(self, at) -> np.ndarray:
        """Values (k, m) at times ``at`` (k,) (or (m,) at a scalar time); outside the knots the
        end polynomials extrapolate, as CubicSpline's default does."""
        at = np.asarray(at, dtype=float)
        scalar = at.ndim == 0
        at = at.reshape(-1)
        x, s = self.x, self.s
        i = np.clip(np.searchsorted(x, at, side="right") - 1, 0, x.size - 2)
        h = self.dx[i][:, None]
        m, s0, s1 = self.slope[i], s[i], s[i + 1]
        t = (s0 + s1 - 2 * m) / h
        c0 = t / h
        c1 = (m - s0) / h - t
        z = (at - x[i])[:, None]
        z2 = z * z
        out = (0.0 + self.y[i]) + s0 * z + c1 * z2 + c0 * (z2 * z)
        return out[0] if scalar else out

    def ppoly(self) -> PPoly:
        """The same spline as a scipy PPoly with every interval's coefficients (scipy's
        CubicHermiteSpline arithmetic): faster than ``__call__`` for many calls at one time
        each, as a forward simulation makes."""
        h = self.dx[:, None]
        m, s0, s1 = self.slope, self.s[:-1], self.s[1:]
        t = (s0 + s1 - 2 * m) / h
        c = np.stack((t / h, (m - s0) / h - t, s0, self.y[:-1]))
        return PPoly.construct_fast(c, self.x, extrapolate=True)


@dataclass(frozen=True)
class _Columns:
    force: slice | None
    point: slice | None
    torque: slice | None


def row_cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (..., 3) arrays (np.cross's arithmetic, without its overhead)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


class LoadColumns:
    """The ExternalForces of ``loads`` (:class:`~biomech.io.external_loads.ExternalLoads`)
    resolved on ``model``: per load the applied body and the frames (model body indices, -1
    for ground) and the columns of one (n_t, n_columns) data block holding its force, point
    and torque (N, m, N m). Raises DataError naming the file and the force for an unknown body,
    a load on ground, or NaN in the data."""

    def __init__(self, model, loads):
        self.source = str(loads.path)
        self.names: list[str] = []
        body, force_frame, point_frame, blocks = [], [], [], []
        self.columns: list[_Columns] = []
        col = 0
        for f in loads.forces:
            def resolve(name, role):
                try:
                    return model.body_index(name)
                except DataError:
                    raise DataError(f"{loads.path}: ExternalForce {f.name!r}: {role} {name!r} is not a body of "
                                    f"model {model.name!r} (bodies: ground, {', '.join(model.body_names)})") from None
            b = resolve(f.applied_to_body, "applied_to_body")
            if b < 0:
                raise DataError(f"{loads.path}: ExternalForce {f.name!r} is applied to ground; it must act on a body")
            self.names.append(f.name)
            body.append(b)
            force_frame.append(resolve(f.force_expressed_in_body, "force_expressed_in_body"))
            point_frame.append(resolve(f.point_expressed_in_body, "point_expressed_in_body"))
        for f in loads.forces:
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
            self.columns.append(_Columns(*cols))
        self.n = len(self.names)
        self.body = np.array(body, dtype=int)
        self.force_frame = np.array(force_frame, dtype=int)
        self.point_frame = np.array(point_frame, dtype=int)
        self.time = np.asarray(loads.time, dtype=float)
        # column-major: the spline's tridiagonal solve (LAPACK) takes it without a copy
        self.data = np.empty((self.time.size, 3 * len(blocks)), order="F")
        for j, arr in enumerate(blocks):
            self.data[:, 3 * j:3 * j + 3] = arr
        # all forces and points in ground, every load with a point, torques on all or none:
        # the wrenches are a few vectorized index operations
        cs = self.columns
        self.in_ground = bool(np.all(self.force_frame < 0) and np.all(self.point_frame < 0)
                              and all(c.force is not None and c.point is not None for c in cs)
                              and len({c.torque is None for c in cs}) <= 1)
        if self.in_ground:
            def idx(which):
                return np.array([np.arange(getattr(c, which).start, getattr(c, which).stop) for c in cs],
                                dtype=int).reshape(-1, 3)
            self._fcols, self._pcols = idx("force"), idx("point")
            self._tcols = idx("torque") if cs and cs[0].torque is not None else None

    @property
    def t_range(self) -> tuple[float, float]:
        return float(self.time[0]), float(self.time[-1])

    def interpolant(self, many_calls: bool = False):
        """Callable ``f(t)``: the columns (k, n_columns) at times t (k,), or (n_columns,) at a
        scalar t: constant for 1 sample, linear for 2 or 3, natural cubic for more (OpenSim's
        choice for ExternalForce). ``many_calls``: built for many evaluations (all interval
        coefficients formed once) rather than one."""
        t, y = self.time, self.data
        if t.size > 1 and not np.all(np.diff(t) > 0):
            k = int(np.flatnonzero(np.diff(t) <= 0)[0])
            raise DataError(f"{self.source}: the load data's time must increase strictly; sample {k + 2} repeats "
                            f"the time {t[k + 1]} s of the sample before it")
        if t.size == 1:
            def const(at, y0=y[0]):
                at = np.asarray(at, dtype=float)
                return y0.copy() if at.ndim == 0 else np.repeat(y0[None], at.size, axis=0)
            return const
        if t.size <= 3:
            return interp1d(t, y, axis=0, fill_value="extrapolate")
        spline = NaturalCubic(t, y)
        return spline.ppoly() if many_calls else spline

    def check_times(self, times: np.ndarray) -> None:
        """DataError unless the frames ``times`` lie within the data (one load sample of
        extrapolation allowed: OpenSim's resampling of the coordinates may put the frames a
        hair outside)."""
        t = self.time
        tol = float(np.min(np.diff(t))) if t.size > 1 else 1e-6
        if times.size and (times.min() < t[0] - tol or times.max() > t[-1] + tol):
            raise DataError(f"{self.source}: the load data cover [{t[0]}, {t[-1]}] s, but frames are requested "
                            f"over [{times.min()}, {times.max()}] s")

    def ground_wrenches(self, y: np.ndarray) -> np.ndarray:
        """(..., n_loads, 6) wrenches [force, moment about the ground origin] in ground from the
        columns y (..., n_columns), for loads all in ground (``in_ground``)."""
        take = y.__getitem__ if y.ndim == 1 else (lambda cols: y[:, cols])
        F = take(self._fcols)
        M = row_cross(take(self._pcols), F)
        if self._tcols is not None:
            M = M + take(self._tcols)
        return np.concatenate([F, M], axis=-1)

    def wrench(self, k: int, y: np.ndarray, placement) -> np.ndarray:
        """(..., 6) wrench [force, moment about the ground origin] in ground of load ``k`` from
        the columns y (..., n_columns); ``placement(b)`` gives body b's (..., 4, 4) placement in
        ground (asked only for the bodies the load is expressed in, or its body without a point)."""
        c = self.columns[k]
        F = y[..., c.force] if c.force is not None else np.zeros(y.shape[:-1] + (3,))
        return load_wrench(int(self.body[k]), int(self.force_frame[k]), int(self.point_frame[k]), F,
                           None if c.point is None else y[..., c.point],
                           None if c.torque is None else y[..., c.torque], placement)


def load_wrench(body: int, force_frame: int, point_frame: int, force: np.ndarray, point: np.ndarray | None,
                torque: np.ndarray | None, placement) -> np.ndarray:
    """(..., 6) wrench [force, moment about the ground origin] in ground axes of one load: force
    (..., 3) N and torque (..., 3) N m (or None) expressed in body ``force_frame``, acting at
    point (..., 3) m expressed in body ``point_frame`` (or, when None, at the origin of
    ``body``); frames are model body indices, -1 for ground. ``placement(b)`` gives body b's
    (..., 4, 4) placement in ground; it is asked only for body frames the load needs."""
    F = force
    if force_frame >= 0:
        Rf = placement(force_frame)[..., :3, :3]
        F = np.einsum("...ij,...j->...i", Rf, force)
    if point is None:
        p = placement(body)[..., :3, 3]
    elif point_frame < 0:
        p = point
    else:
        Xp = placement(point_frame)
        p = np.einsum("...ij,...j->...i", Xp[..., :3, :3], point) + Xp[..., :3, 3]
    M = row_cross(p, F)
    if torque is not None:
        M = M + (np.einsum("...ij,...j->...i", Rf, torque) if force_frame >= 0 else torque)
    return np.concatenate([F, M], axis=-1)


def sample_external_loads(model, loads, times: np.ndarray) -> list[SampledLoad]:
    """Interpolate every ExternalForce of ``loads`` (an :class:`~biomech.io.external_loads.ExternalLoads`)
    at ``times`` (n,) s, checking that the bodies exist and the times are covered."""
    times = np.asarray(times, dtype=float)
    lc = LoadColumns(model, loads)
    lc.check_times(times)
    y = lc.interpolant()(times) if lc.data.shape[1] else np.zeros((times.size, 0))
    out = []
    for k, c in enumerate(lc.columns):
        parts = [None if sl is None else y[:, sl] for sl in (c.force, c.point, c.torque)]
        if parts[0] is None:
            parts[0] = np.zeros((times.size, 3))
        out.append(SampledLoad(lc.names[k], int(lc.body[k]), int(lc.force_frame[k]), int(lc.point_frame[k]), *parts))
    return out


def world_wrench(load: SampledLoad, placements: dict | None = None) -> np.ndarray:
    """(n, 6) wrench [force, moment about the ground origin] of one load in ground axes.

    ``placements`` maps body index -> (n, 4, 4) body placements, needed only when the force,
    torque or point is expressed in a body frame (lab data is in ground)."""
    return load_wrench(load.body, load.force_frame, load.point_frame, load.force, load.point, load.torque,
                       lambda b: placements[b])


def body_support(model, bodies=None) -> np.ndarray:
    """(n_bodies, npin) 0/1: which Pinocchio dofs move each model body (rows of the bodies
    listed in ``bodies`` only, when given; the others stay zero)."""
    pm = model.pin
    idx_v, nv = list(pm.idx_vs), list(pm.nvs)
    out = np.zeros((len(model.body_names), pm.nv))
    for b in (range(len(model.body_names)) if bodies is None else bodies):
        for s in pm.supports[int(model.body_joint_ids[b])]:
            if s > 0:
                out[b, idx_v[s]:idx_v[s] + nv[s]] = 1.0
    return out
