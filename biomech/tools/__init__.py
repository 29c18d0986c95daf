"""The layer that turns paths into objects (models, tables) and writes OpenSim-named files.

Solvers in :mod:`biomech.inverse`, :mod:`biomech.forward` and :mod:`biomech.control` take
objects; the command line and the pipeline come through here.
"""
