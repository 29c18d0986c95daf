"""Numerical methods shared by the solvers (inverse/, forward/, control/) and the pipeline:
OpenSim's processing of coordinates (padding, Butterworth filtering, quintic splines) in
:mod:`~biomech.numerics.coordinates`."""
