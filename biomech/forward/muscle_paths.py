"""Muscle path geometry at one state for the forward right-hand side.

The evaluator is the model's own :class:`biomech.path.geometry.CompiledPaths` (one path
evaluator for batched and single-state use): :meth:`~biomech.path.geometry.CompiledPaths.evaluate_state`
takes the body placements and joint Jacobians the right-hand side has already computed
(shared with loads and contact) and maps the moment arms to the free coordinates. Paths over
wrap objects are handled too.
"""
from __future__ import annotations

import numpy as np


class PathEvaluator:
    """All muscle paths of ``model`` (``model.muscles.paths``), for one state at a time.

    Body slot 0 is ground, slot ``1 + b`` model body ``b`` (``model.body_names`` order).
    """

    def __init__(self, model):
        self.model = model
        self.paths = model.muscles.paths
        self.nm = self.paths.nm
        self.n_points = self.paths.n_points

    def evaluate(self, q: np.ndarray, X: np.ndarray, J: np.ndarray, Hmap: np.ndarray,
                 coord_col: np.ndarray | None = None, coord_gain: np.ndarray | None = None,
                 with_kinematic: bool = False, active: np.ndarray | None = None):
        """Lengths (nm,) m and moment arms (nm, ncols): see
        :meth:`biomech.path.geometry.CompiledPaths.evaluate_state`."""
        return self.paths.evaluate_state(q, X, J, Hmap, coord_col, coord_gain, with_kinematic, active)

    def active(self, q: np.ndarray) -> np.ndarray:
        """(n_points,) bool, path order: the points in the path at user coordinates q (nq,)."""
        return self.paths.active(q)

    def switch_bounds(self) -> np.ndarray:
        """(k, 2) unique (user coordinate, value) at which some conditional point enters or
        leaves its path (range limits widened by OpenSim's tolerance)."""
        return self.paths.switch_bounds()
