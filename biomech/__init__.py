"""biomech: muscle-driven human movement analysis on Pinocchio.

>>> import biomech as bm
>>> model = bm.load_model("data/gait2392/subject01_simbody.osim")   # doctest: +SKIP

The facade is defined here from the layers. Its names are resolved on first use (PEP 562
``__getattr__``): ``import biomech`` and the command line's start-up stay cheap (about 0.1 s
instead of 1.9 s), and a name costs its own import only. The functions that take files
(``inverse_dynamics``, ``static_optimization``, ``inverse_kinematics``, ``simulate``) are the
:mod:`biomech.tools` ones: they accept paths or objects.
"""
from biomech.errors import BiomechError, DataError, ModelError, SolverError
from biomech.version import __version__

#: facade name -> module that defines it
_FACADE = {
    "load_model": "biomech.tools.load",
    "body_poses": "biomech.model.kinematics",
    "marker_positions": "biomech.model.kinematics",
    "muscle_geometry": "biomech.path.muscle_set",
    "MuscleGeometry": "biomech.path.geometry",
    "inverse_dynamics": "biomech.tools.inverse_dynamics",
    "generalized_forces": "biomech.inverse.dynamics",
    "InverseDynamicsResult": "biomech.inverse.dynamics",
    "static_optimization": "biomech.tools.static_optimization",
    "compliant_static_optimization": "biomech.tools.static_optimization",
    "StaticOptimizationResult": "biomech.inverse.static_optimization",
    "inverse_kinematics": "biomech.tools.inverse_kinematics",
    "IKResult": "biomech.inverse.kinematics",
    "read_ik_setup": "biomech.io.ik_setup",
    "IKTaskSet": "biomech.io.ik_setup",
    "scale_model": "biomech.pipeline.scale",
    "read_scale_setup": "biomech.io.scale_setup",
    "simulate": "biomech.tools.forward",
    "SimulationResult": "biomech.forward.results",
    "read_storage": "biomech.io.storage",
    "read_trc": "biomech.io.trc",
    "read_external_loads": "biomech.io.external_loads",
}

__all__ = ["BiomechError", "DataError", "ModelError", "SolverError", "__version__", *_FACADE]


def __getattr__(name: str):
    module = _FACADE.get(name)
    if module is None:
        raise AttributeError(f"module 'biomech' has no attribute {name!r}")
    import importlib  # resolved once per name, then cached in the module's globals

    value = getattr(importlib.import_module(module), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(_FACADE))
