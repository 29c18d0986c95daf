"""Numerical methods shared by the solvers (inverse/, forward/, control/), the muscle layer and the
pipeline: OpenSim's processing of coordinates (padding, Butterworth filtering, quintic splines) in
:mod:`~biomech.numerics.coordinates`; the hybrid (events, held modes) integrator of the skeleton and
the MTU in :mod:`~biomech.numerics.hybrid`."""
