"""biomech: muscle-driven human movement analysis on Pinocchio.

>>> import biomech as bm
>>> model = bm.load_model("data/gait2392/subject01_simbody.osim")   # doctest: +SKIP
"""
from biomech.errors import BiomechError, DataError, ModelError, SolverError
from biomech.api import (InverseDynamicsResult, MuscleGeometry, body_poses, generalized_forces,
                         inverse_dynamics, load_model, marker_positions, muscle_geometry)

__version__ = "0.1.0"

__all__ = ["BiomechError", "DataError", "ModelError", "SolverError", "load_model", "body_poses",
           "marker_positions", "muscle_geometry", "inverse_dynamics", "generalized_forces",
           "InverseDynamicsResult", "MuscleGeometry"]
