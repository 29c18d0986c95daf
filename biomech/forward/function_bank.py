"""The vectorized bank of one-variable functions lives in :mod:`biomech.path.function_bank`
(the muscle path geometry uses it too); re-exported here for the forward modules."""
from biomech.path.function_bank import FunctionBank

__all__ = ["FunctionBank"]
