"""The tools layer: the only place that turns paths into objects and writes OpenSim-named files.

One module per OpenSim tool or task (:mod:`~biomech.tools.analyses`: BodyKinematics,
InverseDynamicsTool, MuscleAnalysis, StaticOptimization; :mod:`~biomech.tools.convert`,
:mod:`~biomech.tools.mtu`; :mod:`~biomech.tools.inputs`: path or object to object). The
solvers below (inverse/, forward/) take objects only; the command line and the pipeline call
these.
"""
