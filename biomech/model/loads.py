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
    for f, b, frames in checked:
        sampled = []
        for arr, what in ((f.force, "force"), (f.point, "point"), (f.torque, "torque")):
            if arr is None:
                sampled.append(None)
                continue
            if not np.all(np.isfinite(arr)):
                raise DataError(f"{loads.path}: ExternalForce {f.name!r}: its {what} columns contain NaN")
            sampled.append(_interpolate(np.asarray(loads.time, dtype=float), np.asarray(arr, dtype=float), times))
        out.append(SampledLoad(f.name, b, frames[0], frames[1], *sampled))
    return out


def _check_times(loads, times):
    t = np.asarray(loads.time, dtype=float)
    # frames may sit a hair outside the data (OpenSim's resampling of the coordinates):
    # allow one load sample of extrapolation, no more
    tol = float(np.min(np.diff(t))) if t.size > 1 else 1e-6
    if times.size and (times.min() < t[0] - tol or times.max() > t[-1] + tol):
        raise DataError(f"{loads.path}: the load data cover [{t[0]}, {t[-1]}] s, but frames are requested "
                        f"over [{times.min()}, {times.max()}] s")


def cross3(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Cross product of two 3-vectors (np.cross costs ~20 us per call on small inputs)."""
    return np.array([a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]])


def frame_placement(model, data: pin.Data, body: int) -> pin.SE3:
    """Placement of a model body (index, -1 for ground) in ground after framesForwardKinematics."""
    if body < 0:
        return pin.SE3.Identity()
    return data.oMf[int(model.body_frame_ids[body])]


def external_forces(model, data: pin.Data, loads: list[SampledLoad], k: int) -> list[pin.Force]:
    """Pinocchio ``fext`` (one Force per joint, in the joint's local frame) for frame k.

    ``data`` must hold the frame placements of the current pose (framesForwardKinematics)."""
    fext = [pin.Force.Zero() for _ in range(model.pin.njoints)]
    for L in loads:
        Xf = frame_placement(model, data, L.force_frame)
        Xb = frame_placement(model, data, L.body)
        F = Xf.rotation @ L.force[k]
        if L.point is None:
            p = Xb.translation
        else:
            Xp = frame_placement(model, data, L.point_frame)
            p = Xp.rotation @ L.point[k] + Xp.translation
        T = Xf.rotation @ L.torque[k] if L.torque is not None else np.zeros(3)
        world = pin.Force(F, cross3(p, F) + T)  # about the ground origin, in ground axes
        j = int(model.body_joint_ids[L.body])
        fext[j] += data.oMi[j].actInv(world)
    return fext
