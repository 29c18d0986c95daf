"""Vectorized Hill-type musculotendon physics (knows nothing of Pinocchio).

- :class:`MuscleParameters` (:mod:`biomech.spec.muscle_parameters`), each OpenSim class's defaults
  and the .osim property import (:mod:`biomech.io.osim_muscle_properties`), re-exported here.
- :mod:`~biomech.muscle.curves`: the curve-family interface, :func:`get_curves`
  ('degroote2016', 'thelen2003', 'zajac1989', 'millard2012', 'native').
- :mod:`~biomech.muscle.tendon`: rigid, compliant, fully-activated and damped formulations.
- :mod:`~biomech.muscle.rigid_tendon_forces`: OpenSim static-optimization muscle forces.
- :mod:`~biomech.muscle.activation`: activation dynamics and their inversion.
"""
from biomech.io.osim_muscle_properties import default_parameters, parse_muscle_properties, with_curve_family
from biomech.muscle.activation import activation_derivative, excitation_from_activation
from biomech.muscle.curves import CURVE_FAMILIES, CurveFamily, get_curves
from biomech.muscle.rigid_tendon_forces import (rigid_tendon_active_force_at_full_activation,
                                                rigid_tendon_passive_force)
from biomech.muscle.tendon import (FullyActivatedResult, MuscleTendonResult, compliant_tendon,
                                   damped_tendon, fully_activated_tendon, linear_force_velocity_fit,
                                   rigid_tendon, static_equilibrium_tendon_force)
from biomech.spec.muscle_parameters import MuscleParameters

__all__ = [
    "MuscleParameters", "parse_muscle_properties", "default_parameters", "with_curve_family",
    "CurveFamily", "get_curves", "CURVE_FAMILIES",
    "MuscleTendonResult", "FullyActivatedResult", "rigid_tendon", "compliant_tendon",
    "fully_activated_tendon", "damped_tendon", "linear_force_velocity_fit",
    "static_equilibrium_tendon_force",
    "rigid_tendon_active_force_at_full_activation", "rigid_tendon_passive_force",
    "activation_derivative", "excitation_from_activation",
]
