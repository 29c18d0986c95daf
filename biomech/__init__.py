"""biomech: muscle-driven human movement analysis on Pinocchio.

>>> import biomech as bm
>>> model = bm.load_model("data/gait2392/subject01_simbody.osim")   # doctest: +SKIP

The public functions, re-exported from the layers that define them (nothing inside the
package imports this module).
"""
from biomech.errors import BiomechError, DataError, ModelError, SolverError
from biomech.forward.results import SimulationResult
from biomech.forward.simulation import simulate
from biomech.inverse.compliant_static_optimization import compliant_static_optimization
from biomech.inverse.dynamics import InverseDynamicsResult, generalized_forces, inverse_dynamics
from biomech.inverse.kinematics import IKResult, inverse_kinematics
from biomech.inverse.static_optimization import StaticOptimizationResult, static_optimization
from biomech.io.ik_setup import IKTaskSet, read_ik_setup
from biomech.io.scale_setup import read_scale_setup
from biomech.model.kinematics import body_poses, marker_positions
from biomech.path.geometry import MuscleGeometry
from biomech.path.muscle_set import muscle_geometry
from biomech.pipeline.scale import scale_model
from biomech.tools.load import load_model
from biomech.version import __version__

__all__ = ["BiomechError", "DataError", "ModelError", "SolverError", "load_model", "body_poses",
           "marker_positions", "muscle_geometry", "inverse_dynamics", "generalized_forces",
           "InverseDynamicsResult", "MuscleGeometry", "static_optimization", "compliant_static_optimization",
           "StaticOptimizationResult", "inverse_kinematics", "IKResult", "read_ik_setup", "IKTaskSet",
           "scale_model", "read_scale_setup", "simulate", "SimulationResult", "__version__"]
