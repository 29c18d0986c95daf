"""Non-muscle force elements and actuators of a model, and its contact geometry (format-neutral).

Filled by the importers (:mod:`biomech.io.osim_forces` for .osim, :mod:`biomech.io.sidecar`
for URDF + sidecar) and carried by the model's :class:`~biomech.spec.model.ModelSpec`.
Units are OpenSim's file units; the forward layer converts (e.g. CoordinateLimitForce limits
and stiffnesses are per degree for rotational coordinates).
"""
from __future__ import annotations

import os

from dataclasses import dataclass, field

import numpy as np

from biomech.errors import ModelError

#: OpenSim actuator classes (force = control x optimal_force).
ACTUATOR_KINDS = ("CoordinateActuator", "PointActuator", "TorqueActuator")


@dataclass(frozen=True)
class CoordinateLimitForceSpec:
    """OpenSim CoordinateLimitForce; limits and transition in degrees (rotational) or m,
    stiffnesses per degree or per m, damping per degree/s or m/s."""

    name: str
    coordinate: str
    upper_stiffness: float
    upper_limit: float
    lower_stiffness: float
    lower_limit: float
    damping: float
    transition: float


@dataclass(frozen=True)
class SpringGeneralizedForceSpec:
    """OpenSim SpringGeneralizedForce: tau = -stiffness (q - rest_length) - viscosity qdot (SI)."""

    name: str
    coordinate: str
    stiffness: float
    rest_length: float
    viscosity: float


@dataclass(frozen=True)
class PointToPointSpringSpec:
    """OpenSim PointToPointSpring between a point of body1 and one of body2 (body frames, m)."""

    name: str
    body1: str
    body2: str
    point1: np.ndarray
    point2: np.ndarray
    stiffness: float
    rest_length: float


@dataclass(frozen=True)
class ContactGeometrySpec:
    """A ContactSphere (``radius`` m) or ContactHalfSpace (the solid occupies x > 0 of its
    frame), placed by ``X_body_geometry`` (4, 4) in ``body`` ('ground' for ground)."""

    name: str
    kind: str
    body: str
    X_body_geometry: np.ndarray
    radius: float = 0.0


@dataclass(frozen=True)
class HuntCrossleyParameters:
    geometry: tuple
    stiffness: float
    dissipation: float
    static_friction: float
    dynamic_friction: float
    viscous_friction: float


@dataclass(frozen=True)
class HuntCrossleyForceSpec:
    name: str
    parameters: tuple  # of HuntCrossleyParameters
    transition_velocity: float


@dataclass(frozen=True)
class SmoothSphereHalfSpaceForceSpec:
    name: str
    sphere: str
    half_space: str
    stiffness: float
    dissipation: float
    static_friction: float
    dynamic_friction: float
    viscous_friction: float
    transition_velocity: float
    constant_contact_force: float
    hertz_smoothing: float
    hunt_crossley_smoothing: float


@dataclass(frozen=True)
class ActuatorSpec:
    """CoordinateActuator, PointActuator or TorqueActuator of the model (force = control x
    optimal_force); fields as :class:`biomech.model.actuators.Actuator`, bodies by name."""

    name: str
    kind: str
    optimal_force: float
    min_control: float
    max_control: float
    coordinate: str = ""
    body: str = ""
    body_b: str = ""
    point: np.ndarray | None = None
    point_is_global: bool = False
    direction: np.ndarray | None = None
    direction_is_global: bool = True


@dataclass(frozen=True)
class ForceSpecs:
    """Everything :func:`read_forces` found."""

    limit_forces: tuple = ()
    springs: tuple = ()
    point_springs: tuple = ()
    hunt_crossley: tuple = ()
    smooth_contacts: tuple = ()
    actuators: tuple = ()
    geometry: dict = field(default_factory=dict)
    #: ``(tag, message)`` of each force element the importer could not describe (an
    #: unsupported type, a missing coordinate ...); raised by the layer that needs it.
    errors: tuple = ()
    #: ``(tag, name)`` of each enabled controller inside the model (not supported).
    controllers: tuple = ()

    @property
    def actuator_errors(self) -> tuple:
        return tuple(m for tag, m in self.errors if tag in ACTUATOR_KINDS)


def checked_forces(spec) -> ForceSpecs:
    """The forces of a model spec, for a layer that applies all of them (forward dynamics):
    :class:`~biomech.errors.ModelError` if the importer could not describe one of them or the
    model holds controllers."""
    forces = spec.forces
    if forces.controllers:
        names = ", ".join(f"{tag} {name!r}" for tag, name in forces.controllers)
        raise ModelError(f"{os.path.basename(str(spec.source))}: the model's ControllerSet holds {names}; controllers "
                         "inside the model are not supported by forward dynamics: give the controls as a file instead")
    if forces.errors:
        raise ModelError(forces.errors[0][1])
    return forces
