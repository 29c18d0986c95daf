"""``simulate``: the front door of forward dynamics (what motion do these excitations produce?).

Builds the :class:`~biomech.forward.dynamics.ForwardModel`, the initial state and integrates
(:func:`~biomech.forward.integrate.integrate`). Initial states come from a states file in
OpenSim's form (ForwardTool's ``states_file``: the last row at or before t0), from
coordinates (a motion file at a time: the quintic spline of the coordinates and its
derivative, as OpenSim's tools differentiate), or from arrays; muscles without a given state
start at static equilibrium.
"""
from __future__ import annotations

import numpy as np

from biomech.errors import DataError
from biomech.forward.dynamics import ForwardModel
from biomech.forward.integrate import integrate
from biomech.forward.state import initial_values_from_table
from biomech.numerics.coordinates import coordinate_values, natural_quintic
from biomech.io.storage import Table
from biomech.options import require_object


def coordinates_at(model, coordinates, t: float):
    """q, v (nq,) at time t from a motion file or Table (quintic spline and its derivative)."""
    table = require_object(coordinates, "coordinates", "biomech.tools.forward.coordinates_at")
    where = getattr(table, "path", None) or "coordinates"
    tt = np.asarray(table.time, dtype=float)
    if not (tt[0] - 1e-9 <= t <= tt[-1] + 1e-9):
        raise DataError(f"{where}: time {t} s lies outside the data [{tt[0]}, {tt[-1]}] s")
    q = coordinate_values(model, table, missing="default")
    if tt.size >= 6:
        spl = natural_quintic(tt, q)
        return model.apply_couplers(spl(t)), spl(t, 1)
    qi = np.array([np.interp(t, tt, q[:, c]) for c in range(model.nq)])
    return model.apply_couplers(qi), np.zeros(model.nq)


def simulate(model, controls=None, initial_state=None, *, t0: float = 0.0, t1: float, external_loads=None,
             initial_coordinates=None, actuators=None, tendon="native", locked=None, method: str = "BDF",
             rtol: float = 1e-4, atol: float = 1e-5, t_eval=None, events=(), step: float = 1e-3,
             model_forces: bool = True, muscles: bool = True, correction=None, **integrate_options):
    """Forward simulation of ``model`` from t0 to t1 s; returns a
    :class:`~biomech.forward.results.SimulationResult`.

    ``controls``: a ``_controls.sto`` path, a :class:`~biomech.forward.controls.Controls`, or
    None (zero). ``initial_state``: a states .sto path or Table (OpenSim state names), a dict
    with any of ``q``, ``v`` (nq,), ``activation`` (nm,), ``tendon_state`` (ns,),
    ``fiber_length`` (nm,), a state vector (n,), or None (model defaults).
    ``initial_coordinates``: a motion file whose coordinates (and spline speeds) at t0 start
    the simulation (instead of ``initial_state``). ``correction``: a
    :class:`~biomech.forward.controllers.CorrectionController`. Other options: see :class:`ForwardModel` and
    :func:`~biomech.forward.integrate.integrate`.
    """
    init = {}
    x0 = None
    if initial_coordinates is not None:
        if initial_state is not None:
            raise DataError("give either initial_state or initial_coordinates, not both")
        init["q"], init["v"] = coordinates_at(model, initial_coordinates, t0)
    elif isinstance(initial_state, Table):
        q, v, act, lm, ft = initial_values_from_table(model, initial_state, t0)
        init = dict(q=q, v=v, activation=act if model.nm else None, fiber_length=lm if model.nm else None,
                    normalized_tendon_force=ft if model.nm else None)
    elif isinstance(initial_state, dict):
        init = dict(initial_state)
    elif initial_state is not None:
        require_object(initial_state, "initial_state", "bm.simulate")
        x0 = np.asarray(initial_state, dtype=float)
    q_fixed = init.get("q")
    fm = ForwardModel(model, controls, q_fixed=q_fixed, locked=locked, tendon=tendon, external_loads=external_loads,
                      actuators=actuators, model_forces=model_forces, muscles=muscles, correction=correction)
    if x0 is None:
        ts = init.get("tendon_state")
        ft = init.pop("normalized_tendon_force", None)
        if ts is None and ft is not None and fm.has_muscles:
            ts = np.asarray(ft, dtype=float)[fm.muscles.stateful]
        x0 = fm.initial_state(q=init.get("q"), v=init.get("v"), activation=init.get("activation"),
                              tendon_state=ts, fiber_length=init.get("fiber_length"))
    return integrate(fm, x0, t0, t1, method=method, rtol=rtol, atol=atol, t_eval=t_eval, events=events,
                     step=step, **integrate_options)
