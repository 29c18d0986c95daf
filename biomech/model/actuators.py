"""Non-muscle actuators (reserves, residuals, the model's own) of a model, and their generalized
forces per unit control at each frame. Force-set files are read by :mod:`biomech.io.force_set`.

Semantics of OpenSim's classes (``OpenSim/Actuators``): every actuator's force is
``control * optimal_force``; a CoordinateActuator acts on its coordinate; a PointActuator
pushes ``direction`` (in ground if ``force_is_global``, else in the body) at ``point`` of
``body`` (in ground if ``point_is_global``, else in the body); a TorqueActuator applies
``axis`` (in ground if ``torque_is_global``, else in bodyA) as a torque on bodyA and its
opposite on bodyB. The ``<defaults>`` block of old force-set files holds templates and is
ignored; disabled actuators (``isDisabled`` true, ``appliesForce`` false) are skipped.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin

from biomech.errors import DataError, ModelError



@dataclass(frozen=True)
class Actuator:
    name: str
    kind: str
    optimal_force: float
    min_control: float
    max_control: float
    coordinate: int = -1  # CoordinateActuator
    body: int = -1  # PointActuator body / TorqueActuator bodyA (model body index, -1 ground)
    body_b: int = -1  # TorqueActuator bodyB
    point: np.ndarray | None = None
    point_is_global: bool = False
    direction: np.ndarray | None = None  # PointActuator direction / TorqueActuator axis (unit)
    direction_is_global: bool = True


@dataclass(frozen=True)
class ActuatorSet:
    actuators: tuple

    @property
    def names(self) -> list[str]:
        return [a.name for a in self.actuators]

    @property
    def n(self) -> int:
        return len(self.actuators)

    @property
    def optimal_force(self) -> np.ndarray:
        return np.array([a.optimal_force for a in self.actuators], dtype=float)

    @property
    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        return (np.array([a.min_control for a in self.actuators], dtype=float),
                np.array([a.max_control for a in self.actuators], dtype=float))

    def __add__(self, other: "ActuatorSet") -> "ActuatorSet":
        return ActuatorSet(self.actuators + other.actuators)


def actuators_from_specs(model, specs, source: str = "") -> ActuatorSet:
    """The :class:`ActuatorSet` of ``model`` for actuator specs (e.g. those
    :func:`biomech.io.force_set.read_force_set` reads): coordinate and body names resolved to
    the model's indices; DataError naming ``source`` and the actuator if one is not in the model."""
    out = []
    for s in specs:
        where = f"{source}: {s.kind} {s.name!r}"
        if s.kind == "CoordinateActuator" and s.coordinate not in model.coord_names:
            raise DataError(f"{where}: coordinate {s.coordinate!r} is not in model {model.name!r}")
        for body in (s.body, s.body_b):
            try:
                if body:
                    model.body_index(body)
            except DataError:
                raise DataError(f"{where}: body {body!r} is not in model {model.name!r}") from None
        out.append(actuator_from_spec(model, s))
    return ActuatorSet(tuple(out))


def reserve_actuators(model, optimal_force: float = 1.0, coordinates=None, bound: float = np.inf) -> ActuatorSet:
    """A CoordinateActuator ``reserve_<coord>`` on every (or each named) coordinate."""
    names = coordinates or [n for n, locked in zip(model.coord_names, model.coord_locked) if not locked]
    dependents = {c.dependent for c in model.couplers}
    return ActuatorSet(tuple(Actuator(f"reserve_{n}", "CoordinateActuator", float(optimal_force), -bound, bound,
                                      coordinate=model.coord_index(n)) for n in names if n not in dependents))


def actuator_generalized_forces(model, actuators: ActuatorSet, q: np.ndarray, data=None) -> np.ndarray:
    """(n, nq, na): generalized force of each actuator at unit control (times its optimal force)."""
    q = np.atleast_2d(np.asarray(q, dtype=float))
    n = q.shape[0]
    out = np.zeros((n, model.nq, actuators.n))
    d = data if data is not None else model.data()
    spatial = [k for k, a in enumerate(actuators.actuators) if a.kind != "CoordinateActuator"]
    for k, a in enumerate(actuators.actuators):
        if a.kind == "CoordinateActuator":
            out[:, a.coordinate, k] = a.optimal_force
    if not spatial:
        return out
    qp = model.cmap.q_pin(q)
    Jmap = model.cmap.jacobian(q)
    for i in range(n):
        pin.computeJointJacobians(model.pin, d, qp[i])
        pin.updateFramePlacements(model.pin, d)
        frames = {}  # body -> (placement, frame Jacobian at its origin), once per body and frame
        for k in spatial:
            a = actuators.actuators[k]
            tau = np.zeros(model.cmap.npin)
            for body, sign in ((a.body, 1.0), (a.body_b, -1.0)) if a.kind == "TorqueActuator" else ((a.body, 1.0),):
                if body < 0:
                    continue
                if body not in frames:
                    fid = int(model.body_frame_ids[body])
                    frames[body] = d.oMf[fid], pin.getFrameJacobian(model.pin, d, fid, pin.LOCAL_WORLD_ALIGNED)
                X, J = frames[body]
                if a.kind == "PointActuator":
                    p = a.point if a.point_is_global else X.act(a.point)
                    f = a.direction if a.direction_is_global else X.rotation @ a.direction
                    Jp = J[:3] - pin.skew(p - X.translation) @ J[3:]
                    tau += Jp.T @ f
                else:
                    axis = a.direction if a.direction_is_global else d.oMf[int(model.body_frame_ids[a.body])].rotation @ a.direction
                    tau += sign * (J[3:].T @ axis)
            out[i, :, k] = a.optimal_force * (tau @ Jmap[i])
    return out


def model_actuators(model) -> ActuatorSet:
    """The enabled CoordinateActuators, PointActuators and TorqueActuators in the model's own
    ForceSet, as its spec carries them (read from the .osim, or from a converted model's
    sidecar). OpenSim's StaticOptimization with ``use_model_force_set = true`` optimizes their
    controls together with the muscles'."""
    forces = model.spec.forces
    if forces.actuator_errors:
        raise ModelError(forces.actuator_errors[0])
    return ActuatorSet(tuple(actuator_from_spec(model, s) for s in forces.actuators))


def actuator_from_spec(model, s) -> Actuator:
    """An :class:`Actuator` of ``model`` from a parsed actuator spec (names resolved to the
    model's coordinate and body indices)."""
    kw = dict(name=s.name, kind=s.kind, optimal_force=s.optimal_force, min_control=s.min_control,
              max_control=s.max_control)
    if s.kind == "CoordinateActuator":
        return Actuator(coordinate=model.coord_index(s.coordinate), **kw)
    return Actuator(body=model.body_index(s.body) if s.body else -1,
                    body_b=model.body_index(s.body_b) if s.body_b else -1, point=s.point,
                    point_is_global=s.point_is_global, direction=s.direction,
                    direction_is_global=s.direction_is_global, **kw)
