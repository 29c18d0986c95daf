"""Tools: paths in, objects and OpenSim-named files out."""
