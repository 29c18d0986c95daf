"""``load_model``: the one front door to a model (placeholder until the lower-layer move lands)."""
from biomech.model.load import load_model

__all__ = ["load_model"]
