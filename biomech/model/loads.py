"""External loads on the model: sampled at the kinematics' times, turned into Pinocchio forces.

OpenSim's ExternalForce semantics (``OpenSim/Simulation/Model/ExternalForce.cpp``): each
force, point and torque column is interpolated over time (a constant for 1 sample, linear
for 2 or 3, an interpolating cubic GCVSpline — the natural cubic spline — for more); at each
state the force and torque are rotated from their stated frame into ground, the point is
re-expressed from its stated frame (ground for lab data) into the applied body at the
current pose, and the load acts on that body station. Without a point identifier the force
acts at the body origin.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin
from scipy.interpolate import CubicSpline, interp1d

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


def _interpolate(t: np.ndarray, y: np.ndarray, at: np.ndarray) -> np.ndarray:
    if t.size == 1:
        return np.repeat(y[:1], at.size, axis=0)
    if t.size <= 3:
        return interp1d(t, y, axis=0, fill_value="extrapolate")(at)
    return CubicSpline(t, y, axis=0, bc_type="natural")(at)


def sample_external_loads(model, loads, times: np.ndarray) -> list[SampledLoad]:
    """Interpolate every ExternalForce of ``loads`` (an :class:`~biomech.io.external_loads.ExternalLoads`)
    at ``times`` (n,) s, checking that the bodies exist and the times are covered."""
    times = np.asarray(times, dtype=float)
    out, checked = [], []
    for f in loads.forces:
        def body(name, role):
            try:
                return model.body_index(name)
            except DataError:
                raise DataError(f"{loads.path}: ExternalForce {f.name!r}: {role} {name!r} is not a body of model "
                                f"{model.name!r} (bodies: ground, {', '.join(model.body_names)})") from None
        b = body(f.applied_to_body, "applied_to_body")
        if b < 0:
            raise DataError(f"{loads.path}: ExternalForce {f.name!r} is applied to ground; it must act on a body")
        frames = (body(f.force_expressed_in_body, "force_expressed_in_body"),
                  body(f.point_expressed_in_body, "point_expressed_in_body"))
        checked.append((f, b, frames))
    _check_times(loads, times)
    # one spline through every column of every load (force, point, torque), then split
    t = np.asarray(loads.time, dtype=float)
    blocks = []
    for f, b, frames in checked:
        for arr, what in ((f.force, "force"), (f.point, "point"), (f.torque, "torque")):
            if arr is None:
                continue
            if not np.all(np.isfinite(arr)):
                raise DataError(f"{loads.path}: ExternalForce {f.name!r}: its {what} columns contain NaN")
            blocks.append(np.asarray(arr, dtype=float))
    sampled = iter(np.split(_interpolate(t, np.hstack(blocks), times), len(blocks), axis=1)) if blocks else iter(())
    for f, b, frames in checked:
        parts = [None if arr is None else next(sampled) for arr in (f.force, f.point, f.torque)]
        out.append(SampledLoad(f.name, b, frames[0], frames[1], *parts))
    return out


def _check_times(loads, times):
    t = np.asarray(loads.time, dtype=float)
    # frames may sit a hair outside the data (OpenSim's resampling of the coordinates):
    # allow one load sample of extrapolation, no more
    tol = float(np.min(np.diff(t))) if t.size > 1 else 1e-6
    if times.size and (times.min() < t[0] - tol or times.max() > t[-1] + tol):
        raise DataError(f"{loads.path}: the load data cover [{t[0]}, {t[-1]}] s, but frames are requested "
                        f"over [{times.min()}, {times.max()}] s")


def frame_placement(model, data: pin.Data, body: int) -> pin.SE3:
    """Placement of a model body (index, -1 for ground) in ground after framesForwardKinematics."""
    if body < 0:
        return pin.SE3.Identity()
    return data.oMf[int(model.body_frame_ids[body])]


def world_wrench(load: SampledLoad, placements: dict | None = None) -> np.ndarray:
    """(n, 6) wrench [force, moment about the ground origin] of one load in ground axes.

    ``placements`` maps body index -> (n, 4, 4) body placements, needed only when the force,
    torque or point is expressed in a body frame (lab data is in ground)."""
    def R(b):
        return placements[b][:, :3, :3]

    F = load.force if load.force_frame < 0 else np.einsum("nij,nj->ni", R(load.force_frame), load.force)
    if load.point is None:
        p = placements[load.body][:, :3, 3]
    elif load.point_frame < 0:
        p = load.point
    else:
        Xp = placements[load.point_frame]
        p = np.einsum("nij,nj->ni", Xp[:, :3, :3], load.point) + Xp[:, :3, 3]
    M = np.cross(p, F)
    if load.torque is not None:
        M = M + (load.torque if load.force_frame < 0 else np.einsum("nij,nj->ni", R(load.force_frame), load.torque))
    return np.concatenate([F, M], axis=1)


def body_support(model) -> np.ndarray:
    """(n_bodies, npin) 0/1: which Pinocchio dofs move each model body."""
    pm = model.pin
    out = np.zeros((len(model.body_names), pm.nv))
    for b, jid in enumerate(model.body_joint_ids):
        for s in pm.supports[int(jid)]:
            if s > 0:
                out[b, pm.joints[s].idx_v] = 1.0
    return out
