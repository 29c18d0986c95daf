"""The public functions of biomech, re-exported by the package (``import biomech as bm``)."""
from __future__ import annotations

from biomech.errors import ModelError
from biomech.inverse.compliant_static_optimization import compliant_static_optimization
from biomech.inverse.dynamics import InverseDynamicsResult, generalized_forces, inverse_dynamics
from biomech.inverse.kinematics import IKResult, inverse_kinematics
from biomech.inverse.static_optimization import StaticOptimizationResult, static_optimization
from biomech.io.ik_setup import IKTaskSet, read_ik_setup
from biomech.model.kinematics import body_poses, marker_positions
from biomech.model.load import load_model
from biomech.forward.results import SimulationResult
from biomech.forward.simulation import simulate
from biomech.path.geometry import MuscleGeometry
from biomech.pipeline.scale import scale_model
from biomech.io.scale_setup import read_scale_setup


def muscle_geometry(model, q, v=None, data=None) -> MuscleGeometry:
    """MTU lengths (…, nm) m, lengthening speeds (…, nm) m/s (with ``v``) and moment arms
    (…, nm, nq) m of every muscle, for q (nq,) or (n_frames, nq) and optional v of the same
    shape. Moment arms are ``-dl/dq`` (OpenSim's sign), computed analytically."""
    if model.muscles is None:
        raise ModelError(f"model {model.name!r} has no muscles")
    return model.muscles.paths.evaluate(model, q, v, data)


__all__ = ["load_model", "body_poses", "marker_positions", "muscle_geometry", "inverse_dynamics",
           "generalized_forces", "InverseDynamicsResult", "MuscleGeometry", "static_optimization",
           "compliant_static_optimization", "StaticOptimizationResult", "inverse_kinematics", "IKResult",
           "read_ik_setup", "IKTaskSet", "scale_model", "read_scale_setup", "simulate", "SimulationResult"]
