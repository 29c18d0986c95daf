"""A plain description of a musculoskeletal model, independent of its file format.

The .osim importer and the URDF + sidecar loader both produce a :class:`ModelSpec`; the
Pinocchio model and the coordinate map are built from it by :mod:`biomech.model.build`.
Everything is SI: metres, kilograms, radians.

Transforms are 4x4 homogeneous matrices ``X_A_B`` that map coordinates in frame B to
coordinates in frame A (``p_A = X_A_B @ [p_B, 1]``).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from biomech.spec.forces import ForceSpecs
from biomech.spec.functions import Function

GROUND = "ground"


@dataclass(frozen=True)
class BodySpec:
    """A rigid body: ``mass`` (kg), ``com`` (3,) in the body frame (m), ``inertia`` (3, 3)
    about the centre of mass in the body frame (kg m^2)."""

    name: str
    mass: float
    com: np.ndarray
    inertia: np.ndarray


@dataclass(frozen=True)
class CoordinateSpec:
    """An OpenSim coordinate. ``motion`` is 'rotational', 'translational' or 'coupled';
    ``range`` (2,) and ``default`` are in rad or m."""

    name: str
    joint: str
    motion: str
    default: float
    default_speed: float
    range: tuple
    locked: bool
    clamped: bool


@dataclass(frozen=True)
class AxisSpec:
    """One transform axis of a joint: a rotation about, or translation along, ``axis``
    (unit (3,), in the joint's parent frame F as OpenSim's SpatialTransform defines it)
    by ``function(coordinate)``; ``coordinate`` None means the value is constant."""

    label: str
    kind: str  # 'rotation' | 'translation'
    axis: np.ndarray
    function: Function
    coordinate: str | None


@dataclass(frozen=True)
class JointSpec:
    """A joint: X_P_F places the joint frame F in the parent body, X_C_M the frame M in the
    child body; ``axes`` are applied as OpenSim's SpatialTransform does (translations in F,
    then the rotations as a body-fixed sequence)."""

    name: str
    osim_type: str
    parent: str
    child: str
    X_P_F: np.ndarray
    X_C_M: np.ndarray
    axes: tuple
    coordinates: tuple


@dataclass(frozen=True)
class CouplerSpec:
    """CoordinateCouplerConstraint: ``dependent = scale_factor * function(independent)``."""

    name: str
    dependent: str
    independent: str
    function: Function
    scale_factor: float


@dataclass(frozen=True)
class MarkerSpec:
    """A marker fixed in ``body`` at ``location`` (3,) metres in the body frame."""

    name: str
    body: str
    location: np.ndarray
    fixed: bool = False


@dataclass
class ModelSpec:
    """Everything the builder needs; joints are in topological order (parents first)."""

    name: str
    source: str
    gravity: np.ndarray
    bodies: list[BodySpec] = field(default_factory=list)
    joints: list[JointSpec] = field(default_factory=list)
    coordinates: list[CoordinateSpec] = field(default_factory=list)
    couplers: list[CouplerSpec] = field(default_factory=list)
    markers: list[MarkerSpec] = field(default_factory=list)
    credits: str = ""
    #: the muscles' paths (:class:`~biomech.spec.paths.MusclePathSpec`, in file order) and
    #: parameters (:class:`~biomech.spec.muscle_parameters.MuscleParameters`, same order);
    #: empty / None for a skeleton-only spec
    muscle_paths: tuple = ()
    muscle_parameters: object = None
    #: non-muscle forces, actuators and contact geometry of the model
    forces: ForceSpecs = field(default_factory=ForceSpecs)
