"""The frozen :class:`Model`: Pinocchio skeleton, coordinates and their map, markers, muscles.

A Model is built once (:func:`biomech.load_model`) and never changes; per-evaluation work
buffers come from :meth:`Model.data` (Pinocchio's Model/Data split).
"""
from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np
import pinocchio as pin  # noqa: F401  (annotations: the Model holds a pin.Model and makes pin.Data)

from biomech.errors import DataError
from biomech.model.coordinate_map import CoordinateMap
from biomech.spec.model import ModelSpec


@dataclass(frozen=True, eq=False)
class Model:
    """An immutable musculoskeletal model.

    Coordinates are the OpenSim coordinates, by name and in CoordinateSet order; arrays named
    ``coord_*`` have shape ``(nq,)``. Angles in rad, lengths in m.
    """

    name: str
    source: str
    pin: pin.Model
    cmap: CoordinateMap
    coord_names: tuple
    coord_motion: tuple
    coord_joint: tuple
    coord_range: np.ndarray  # (nq, 2)
    coord_default: np.ndarray
    coord_default_speed: np.ndarray
    coord_locked: np.ndarray
    coord_clamped: np.ndarray
    couplers: tuple
    body_names: tuple  # without ground
    body_frame_ids: np.ndarray  # Pinocchio frame id of each body's frame
    body_joint_ids: np.ndarray  # Pinocchio joint each body is attached to
    body_mass: np.ndarray
    marker_names: tuple
    marker_frame_ids: np.ndarray  # Pinocchio frame of the marker's body
    marker_location: np.ndarray  # (n_markers, 3) in the body frame
    gravity: np.ndarray
    spec: ModelSpec = field(repr=False)
    muscles: object = None  # biomech.path.muscle_set.MuscleSet

    # ----------------------------------------------------------------- sizes
    @property
    def nq(self) -> int:
        """Number of user (OpenSim) coordinates."""
        return len(self.coord_names)

    @property
    def nm(self) -> int:
        """Number of muscles."""
        return 0 if self.muscles is None else self.muscles.nm

    @property
    def total_mass(self) -> float:
        return float(self.body_mass.sum())

    @property
    def coord_is_rotational(self) -> np.ndarray:
        return np.array([m == "rotational" for m in self.coord_motion])

    def data(self) -> pin.Data:
        """A fresh Pinocchio work buffer for this model (``pin.Data(model)``: the same buffer
        as ``createData()``, built without the bindings' copy, about 3x faster)."""
        return pin.Data(self.pin)

    def coord_index(self, name: str) -> int:
        try:
            return self.coord_names.index(name)
        except ValueError:
            raise DataError(f"model {self.name!r} has no coordinate {name!r} "
                            f"(has: {', '.join(self.coord_names)})") from None

    def body_index(self, name: str) -> int:
        """Index into ``body_names``; ground is -1."""
        if name == "ground":
            return -1
        try:
            return self.body_names.index(name)
        except ValueError:
            raise DataError(f"model {self.name!r} has no body {name!r} "
                            f"(has: ground, {', '.join(self.body_names)})") from None

    def default_q(self) -> np.ndarray:
        """(nq,) default coordinate values with couplers applied."""
        return self.apply_couplers(self.coord_default.copy())

    def apply_couplers(self, q: np.ndarray) -> np.ndarray:
        """Set every dependent coordinate of a CoordinateCouplerConstraint from its
        independent one; q (..., nq), modified copy returned."""
        q = np.array(q, dtype=float, copy=True)
        for c in self.couplers:
            i, d = self.coord_index(c.independent), self.coord_index(c.dependent)
            q[..., d] = c.scale_factor * c.function.value(q[..., i])
        return q

    def summary(self) -> str:
        lines = [f"Model {self.name!r} from {self.source}",
                 f"  {len(self.body_names)} bodies, total mass {self.total_mass:.3f} kg",
                 f"  {self.nq} coordinates ({self.cmap.npin} Pinocchio dofs): {', '.join(self.coord_names)}",
                 f"  {len(self.couplers)} coordinate couplers, {len(self.marker_names)} markers, {self.nm} muscles"]
        return "\n".join(lines)

    def __repr__(self) -> str:
        """One line (the full description is :meth:`summary`)."""
        return (f"Model({self.name!r}, {len(self.body_names)} bodies, {self.nq} coordinates, {self.nm} muscles, "
                f"{len(self.marker_names)} markers, {self.total_mass:.2f} kg)")
