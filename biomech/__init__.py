"""biomech: muscle-driven human movement analysis on Pinocchio.

>>> import biomech as bm
>>> model = bm.load_model("data/gait2392/subject01_simbody.osim")   # doctest: +SKIP
"""
from biomech.errors import BiomechError, DataError, ModelError, SolverError
from biomech.api import (IKResult, IKTaskSet, InverseDynamicsResult, MuscleGeometry, StaticOptimizationResult,
                         body_poses, compliant_static_optimization, generalized_forces, inverse_dynamics,
                         inverse_kinematics, load_model, marker_positions, muscle_geometry, read_ik_setup,
                         SimulationResult, read_scale_setup, scale_model, simulate, static_optimization)

__version__ = "0.1.0"

__all__ = ["BiomechError", "DataError", "ModelError", "SolverError", "load_model", "body_poses",
           "marker_positions", "muscle_geometry", "inverse_dynamics", "generalized_forces",
           "InverseDynamicsResult", "MuscleGeometry", "static_optimization", "compliant_static_optimization",
           "StaticOptimizationResult", "inverse_kinematics", "IKResult", "read_ik_setup", "IKTaskSet",
           "scale_model", "read_scale_setup", "simulate", "SimulationResult"]
