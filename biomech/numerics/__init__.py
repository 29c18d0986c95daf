"""Shared numerical machinery: the hybrid (events, held modes) integrator of :mod:`biomech.numerics.hybrid`."""
