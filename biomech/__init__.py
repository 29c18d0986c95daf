"""biomech: muscle-driven human movement analysis on Pinocchio."""
from biomech.errors import BiomechError, DataError, ModelError, SolverError

__version__ = "0.1.0"
from biomech.model.load import load_model
