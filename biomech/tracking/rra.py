"""Residual reduction (OpenSim's RRA): adjust a body's mass centre from the average residuals,
then track the kinematics with joint torques and residual actuators only.

OpenSim 4.6's RRATool, reproduced:

1. desired kinematics padded, low-passed (FIR, 6 Hz in the shipped setup) and splined
   (:mod:`biomech.tracking.kinematics`);
2. inverse dynamics at the samples between the first and last sample at or before t0 and t1,
   with every actuator of the force set solving ``T(q) f = tau_ID`` (the ``InverseDynamics``
   analysis; square for a set of residuals plus one actuator per joint coordinate); the residual
   forces FX, FY, FZ, MX, MY, MZ averaged over time (trapezoid, ``Storage::computeAverage``);
3. the adjusted body's mass centre moved by ``dx = MZ / (m g)``, ``dz = -MX / (m g)`` (each at
   most 0.1 m; ``com_x -= dx``, ``com_z -= dz`` in the body frame), and the recommended total
   mass change ``FY / g_y`` spread over the bodies in proportion to their mass (OpenSim prints
   it; here ``adjust_mass=True`` applies it);
4. tracking of the kinematics by the adjusted model driven by the force set alone
   (:class:`~biomech.tracking.cmc.Tracker` with the slow target: stresses plus weighted
   acceleration errors, 1 ms intervals), whose coordinates are the adjusted kinematics.
"""
from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from biomech.errors import DataError
from biomech.model.actuators import ActuatorSet, actuator_generalized_forces
from biomech.inverse.dynamics import generalized_forces
from biomech.tracking.cmc import Tracker, TrackingResult
from biomech.tracking.kinematics import DesiredKinematics
from biomech.model.build import build_model
from biomech.model.loads import sample_external_loads

RESIDUALS = ("FX", "FY", "FZ", "MX", "MY", "MZ")
#: RRATool's bound on each mass-centre shift (m).
COM_LIMIT = 0.1


@dataclass
class ResidualAdjustment:
    """The mass-properties adjustment of one RRA pass: ``average_residuals`` {FX..MZ} (N, N m)
    before, ``body``, its mass centre before/after (3,) m in the body frame, the recommended
    ``mass_change`` (kg, total) and the ``masses`` {body: kg} after (changed only with
    ``adjust_mass``); ``model`` the adjusted model (skeleton)."""

    average_residuals: dict
    body: str
    com_before: np.ndarray
    com_after: np.ndarray
    mass_change: float
    masses: dict
    model: object


def average_residuals(model, kinematics: DesiredKinematics, external_loads, actuators: ActuatorSet,
                      t0: float, t1: float) -> dict:
    """Time averages {FX..MZ} of the residual actuators' forces that, with every actuator of
    ``actuators``, reproduce the desired kinematics (step 2 of the module docstring)."""
    missing = [r for r in RESIDUALS if r not in actuators.names]
    if missing:
        raise DataError(f"residual reduction needs residual actuators named {', '.join(RESIDUALS)}; "
                        f"the force set lacks {', '.join(missing)}")
    ts = kinematics.time
    tol = 1e-9 * max(1.0, abs(ts[-1]))
    first = max(int(np.searchsorted(ts, t0 + tol, side="right")) - 1, 0)
    last = max(int(np.searchsorted(ts, t1 + tol, side="right")) - 1, 0)
    t = ts[first:last + 1]
    if t.size < 2:
        raise DataError(f"residual reduction: fewer than two samples in [{t0}, {t1}] s")
    q, u, a = kinematics.q(t), kinematics.u(t), kinematics.udot(t)
    loads = sample_external_loads(model, external_loads, t) if external_loads is not None else None
    tau = np.atleast_2d(generalized_forces(model, q, u, a, loads))
    T = actuator_generalized_forces(model, actuators, q)  # (n, nq, na) per unit control
    controls = np.stack([np.linalg.lstsq(T[k], tau[k], rcond=None)[0] for k in range(t.size)])
    forces = controls * actuators.optimal_force[None, :]
    span = t[-1] - t[0]
    idx = [actuators.names.index(r) for r in RESIDUALS]
    return {r: float(np.trapezoid(forces[:, i], t) / span) for r, i in zip(RESIDUALS, idx)}


def adjust_mass_properties(model, residuals: dict, body: str = "torso", adjust_mass: bool = False):
    """Step 3 of the module docstring; returns a :class:`ResidualAdjustment`."""
    spec = model.spec
    names = [b.name for b in spec.bodies]
    if body not in names:
        raise DataError(f"model {model.name!r} has no body {body!r} to adjust (bodies: {', '.join(names)})")
    g = np.asarray(model.gravity, float)
    b = spec.bodies[names.index(body)]
    weight = abs(g[1]) * b.mass
    if weight <= 0:
        raise DataError(f"body {body!r} has no weight; its mass centre cannot be adjusted")
    dx = float(np.clip(residuals["MZ"] / weight, -COM_LIMIT, COM_LIMIT))
    dz = float(np.clip(-residuals["MX"] / weight, -COM_LIMIT, COM_LIMIT))
    com = np.asarray(b.com, float).copy()
    com_new = com - np.array([dx, 0.0, dz])
    dmass = residuals["FY"] / g[1]
    total = sum(x.mass for x in spec.bodies)
    bodies = []
    for x in spec.bodies:
        mass = x.mass + dmass * x.mass / total if adjust_mass else x.mass
        bodies.append(dataclasses.replace(x, mass=mass, com=com_new if x.name == body else x.com))
    new = build_model(dataclasses.replace(spec, bodies=bodies))
    return ResidualAdjustment(dict(residuals), body, com, com_new, float(dmass),
                              {x.name: x.mass for x in bodies}, new)


@dataclass
class RRAResult:
    """Both passes of a residual reduction: ``adjustment`` (:class:`ResidualAdjustment`, None
    when not adjusted), ``tracking`` (:class:`TrackingResult` of the adjusted model: its
    coordinates are the adjusted kinematics), ``residuals_after`` {FX..MZ} the tracked run's
    average residual forces."""

    adjustment: ResidualAdjustment | None
    tracking: TrackingResult
    residuals_after: dict

    def write(self, out_dir, name: str) -> dict:
        """The tracking outputs (OpenSim's RRA names: ``<name>_Kinematics_q.sto``,
        ``_Actuation_force.sto``, ``_controls.sto``, ``_states.sto``, ``_pErr.sto``) and
        ``<name>_avgResiduals.txt``."""
        from pathlib import Path
        out = Path(out_dir)
        paths = self.tracking.write(out, name)
        lines = ["Average Residuals:", ""] + [f"{k} average = {v!r}" for k, v in self.residuals_after.items()]
        if self.adjustment is not None:
            adj = self.adjustment
            lines += ["", f"Average residuals before adjusting {adj.body} COM:"]
            lines += [f"{k} = {v!r}" for k, v in adj.average_residuals.items()]
            lines += [f"{adj.body} mass_center before = {' '.join(map(repr, adj.com_before.tolist()))}",
                      f"{adj.body} mass_center after = {' '.join(map(repr, adj.com_after.tolist()))}",
                      f"recommended total mass change = {adj.mass_change!r}"]
        paths["avgResiduals"] = out / f"{name}_avgResiduals.txt"
        paths["avgResiduals"].write_text("\n".join(lines) + "\n")
        return paths


def tracked_residuals(result: TrackingResult) -> dict:
    """Time averages {FX..MZ} of a tracking run's residual actuator forces (trapezoid over the
    interval ends; the forces are held over each interval)."""
    names = list(result.simulation.actuator_names)
    f = result.simulation.actuator_forces
    t = result.simulation.time
    return {r: float(np.trapezoid(f[:, names.index(r)], t) / (t[-1] - t[0])) for r in RESIDUALS if r in names}


def rra(model, kinematics: DesiredKinematics, external_loads, actuators: ActuatorSet, *, t0: float, t1: float,
        tasks=None, control_bounds=None, adjust_body: str | None = "torso", adjust_mass: bool = False,
        com_window: tuple | None = None, interval: float = 0.001, **options) -> RRAResult:
    """Residual reduction (see the module docstring). ``actuators``: the RRA force set (the
    model's own forces are replaced, as ``replace_force_set`` does); ``adjust_body`` None skips
    the adjustment; ``com_window`` (t0, t1) the residuals' averaging window (default the tracked
    window; OpenSim's ``initial/final_time_for_com_adjustment``); ``options`` go to :class:`Tracker`."""
    adjustment = None
    tracked_model = model
    if adjust_body:
        c0, c1 = com_window if com_window is not None else (t0, t1)
        res = average_residuals(model, kinematics, external_loads, actuators, c0, c1)
        adjustment = adjust_mass_properties(model, res, adjust_body, adjust_mass)
        tracked_model = adjustment.model
    if tracked_model.muscles is not None:
        tracked_model = dataclasses.replace(tracked_model, muscles=None)
    options.setdefault("method", "heun")  # 2 right-hand sides per 1 ms step: within 0.017 deg of OpenSim (RK4: 0.015)
    tracker = Tracker(tracked_model, kinematics, external_loads, tasks=tasks, actuators=actuators, muscles=False,
                      interval=interval, target="slow", bounds=control_bounds, **options)
    result = tracker.run(t0, t1)
    return RRAResult(adjustment, result, tracked_residuals(result))
