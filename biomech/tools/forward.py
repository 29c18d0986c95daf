"""Forward simulation from files or objects (``bm.simulate``): reads the controls, states,
coordinates, external loads and actuators and calls :func:`biomech.forward.simulation.simulate`."""
from __future__ import annotations

import os

from biomech.errors import DataError
from biomech.forward.controllers import CorrectionController
from biomech.forward.controls import Controls
from biomech.forward.results import SimulationResult
from biomech.forward.simulation import coordinates_at as _coordinates_at
from biomech.forward.simulation import simulate as _simulate
from biomech.io.storage import read_storage
from biomech.tools import inputs


def read_controls(path) -> Controls:
    """A controls .sto/.mot file (OpenSim ``_controls.sto``: one column per actuator)."""
    if not os.path.exists(str(path)):
        raise DataError(f"{path}: file not found")
    return Controls.from_table(read_storage(path))


def as_controls(value) -> Controls | None:
    """A controls .sto path, a Controls, or None."""
    return read_controls(value) if inputs.is_path(value) else value


def simulate(model, controls=None, initial_state=None, *, t0: float = 0.0, t1: float, external_loads=None,
             initial_coordinates=None, actuators=None, **options) -> SimulationResult:
    """Forward simulation of ``model`` from t0 to t1 s. ``controls``: a ``_controls.sto`` path,
    a Controls or None (zero); ``initial_state``: a states .sto path or Table, a dict, a state
    vector or None; ``initial_coordinates``, ``external_loads``, ``actuators``: paths or
    objects. Other options as :func:`biomech.forward.simulation.simulate`."""
    if inputs.is_path(initial_state):
        initial_state = inputs.table(initial_state)
    return _simulate(model, as_controls(controls), initial_state, t0=t0, t1=t1,
                     external_loads=inputs.external_loads(external_loads),
                     initial_coordinates=None if initial_coordinates is None else inputs.table(initial_coordinates),
                     actuators=inputs.actuators(actuators, model), **options)


def coordinates_at(model, coordinates, t: float):
    """q, v (nq,) at time t from a motion file or Table (quintic spline and its derivative)."""
    return _coordinates_at(model, inputs.table(coordinates), t)


def correction_from_states(model, states, kp: float = 100.0, kv: float = 20.0) -> CorrectionController:
    """OpenSim's CorrectionController toward the trajectory of a states file or Table."""
    return CorrectionController.from_states(model, inputs.table(states), kp, kv)
