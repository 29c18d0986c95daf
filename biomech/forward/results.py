"""The result of a forward simulation, and its OpenSim-format files.

``write(out_dir, name)`` writes what OpenSim's ForwardTool and its analyses write:

- ``<name>_states.sto``: every coordinate's ``/jointset/<joint>/<coord>/value`` and ``/speed``
  (rad, m; locked and dependent coordinates included), per muscle
  ``/forceset/<muscle>/activation`` and its tendon state as OpenSim names it:
  ``fiber_length`` (m) for fiber-length muscles (Thelen, Millard; computed from the tendon
  force), ``normalized_tendon_force`` for DeGroote; a fully-activated state is written as
  ``/forceset/<muscle>/fully_activated_tendon_force`` (normalized);
- ``<name>_Kinematics_q.sto`` and ``<name>_Kinematics_u.sto``: coordinates and speeds with
  rotational ones in degrees (OpenSim's Kinematics analysis, ``inDegrees=yes``);
  the speeds in both files are OpenSim's generalized speeds (the angular velocity of M in F for
  the rotations of Ellipsoid, Scapulothoracic, Ball and Free joints:
  :meth:`~biomech.model.coordinate_map.CoordinateMap.opensim_speeds`), while the result's ``u``
  is the coordinates' rates that forward dynamics integrates;
- ``<name>_Actuation_force.sto``: tendon force of every muscle and force of every other
  actuator (N, N m), as OpenSim's Actuation analysis;
- ``<name>_controls.sto``: excitations and actuator controls.
"""
from __future__ import annotations

from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from biomech.dataframe import to_dataframe
from biomech.forward.state import coordinate_state_labels, tendon_state_name
from biomech.path.muscle_set import muscle_geometry
from biomech.io.storage import write_storage


@dataclass
class SimulationResult:
    """Arrays over the output times ``time`` (n,) s.

    ``x`` (n, nx) the states (layout: ``layout``); ``q``, ``u`` (n, nq) every user coordinate
    and speed (rad, m; rad/s, m/s); ``activation``, ``excitation``, ``tendon_force`` [N],
    ``fiber_length`` [m], ``normalized_fiber_length`` (n, nm); ``tendon_state`` (n, ns);
    ``actuator_controls`` (n, na). ``status`` 0: reached t1, 1: a terminal event, 2: stopped by a
    resource guard (``message`` names it; see :func:`~biomech.forward.integrate.integrate`); ``t_events``
    per event; counters ``n_rhs``, ``n_jac``; timings ``wall_time``, ``rhs_time``, ``jac_time`` [s].
    """

    time: np.ndarray
    x: np.ndarray
    layout: object
    coord_names: tuple
    q: np.ndarray
    u: np.ndarray
    muscle_names: tuple
    activation: np.ndarray
    excitation: np.ndarray
    tendon_state: np.ndarray
    tendon_force: np.ndarray
    fiber_length: np.ndarray
    normalized_fiber_length: np.ndarray
    actuator_names: tuple
    actuator_controls: np.ndarray
    actuator_forces: np.ndarray
    method: str
    status: int
    message: str
    t_events: list = field(default_factory=list)
    y_events: list = field(default_factory=list)
    n_rhs: int = 0
    n_jac: int = 0
    steps: int | None = None
    wall_time: float = 0.0
    rhs_time: float = 0.0
    jac_time: float = 0.0
    model: object = field(default=None, repr=False)
    muscle_classes: tuple = ()
    tendon_formulation: tuple = ()

    @property
    def real_time_factor(self) -> float:
        """Simulated seconds per wall-clock second."""
        span = float(self.time[-1] - self.time[0]) if self.time.size else 0.0
        return span / self.wall_time if self.wall_time > 0 else np.inf

    def column(self, coord: str) -> np.ndarray:
        return self.q[:, self.coord_names.index(coord)]

    @classmethod
    def from_integration(cls, fm, *, time, x, status, message, t_events, y_events, steps, method, wall_time):
        model = fm.model
        time = np.asarray(time, dtype=float)
        x = np.asarray(x, dtype=float).reshape(time.size, fm.layout.n)
        L = fm.layout
        n = time.size
        q = np.empty((n, model.nq))
        u = np.empty((n, model.nq))
        if not model.couplers:  # free coordinates as they are, the others at their fixed values
            q[:] = fm.coords.q_fixed
            u[:] = 0.0
            q[:, fm.coords.index], u[:, fm.coords.index] = x[:, L.z], x[:, L.w]
        else:
            for k in range(n):
                cs = fm.coords.state(x[k, L.z], x[k, L.w])
                q[k], u[k] = cs.q, cs.v
        act = x[:, L.a]
        nm = L.nm
        exc, ctrl = fm.control_map.at_times(time)
        ft = np.zeros((n, nm))
        lm = np.zeros((n, nm))
        lmn = np.zeros((n, nm))
        if fm.has_muscles and n:
            geo = muscle_geometry(model, q, u)
            d = fm.muscles.details(np.atleast_2d(geo.lengths), np.atleast_2d(geo.speeds), act, x[:, L.s])
            ft, lm, lmn = d["tendon_force"], d["fiber_length"], d["normalized_fiber_length"]
        classes = tuple(str(c) for c in model.muscles.params.osim_class) if fm.has_muscles else ()
        return cls(time=time, x=x, layout=L, coord_names=model.coord_names, q=q, u=u,
                   muscle_names=L.muscle_names, activation=act, excitation=exc, tendon_state=x[:, L.s],
                   tendon_force=ft, fiber_length=lm, normalized_fiber_length=lmn,
                   actuator_names=fm.actuators.names, actuator_controls=ctrl,
                   actuator_forces=ctrl * fm.actuators.optimal_force, method=method, status=status,
                   message=message, t_events=list(t_events), y_events=list(y_events), n_rhs=fm.n_rhs,
                   n_jac=fm.n_jac, steps=steps, wall_time=wall_time, rhs_time=fm.rhs_time, jac_time=fm.jac_time,
                   model=model, muscle_classes=classes, tendon_formulation=tuple(fm.muscles.formulation)
                   if fm.has_muscles else ())

    # ------------------------------------------------------------------ files
    def state_table(self):
        """(labels, data (n, k)) of the states file (see the module docstring)."""
        model = self.model
        values, speeds = coordinate_state_labels(model)
        labels, cols = [], []
        u = model.cmap.opensim_speeds(self.q, self.u)  # OpenSim's speeds (angular velocities of ball-like joints)
        for c in range(model.nq):
            labels += [values[c], speeds[c]]
            cols += [self.q[:, c], u[:, c]]
        slot = {m: k for k, m in enumerate(self.layout.stateful)}
        for m, name in enumerate(self.muscle_names):
            labels.append(f"/forceset/{name}/activation")
            cols.append(self.activation[:, m])
            form = self.tendon_formulation[m] if self.tendon_formulation else "rigid"
            if form == "compliant":
                state = tendon_state_name(self.muscle_classes[m])
                labels.append(f"/forceset/{name}/{state}")
                cols.append(self.fiber_length[:, m] if state == "fiber_length" else self.tendon_state[:, slot[m]])
            elif form == "fully-activated":
                labels.append(f"/forceset/{name}/fully_activated_tendon_force")
                cols.append(self.tendon_state[:, slot[m]])
        return labels, np.column_stack(cols) if cols else np.zeros((self.time.size, 0))

    def __repr__(self) -> str:
        span = f"{self.time[0]:.3f}-{self.time[-1]:.3f} s" if self.time.size else "no samples"
        return (f"SimulationResult({span}, {self.time.size} samples, {len(self.coord_names)} coordinates, "
                f"{len(self.muscle_names)} muscles, {self.method}: {self.message})")

    def write(self, out_dir, name: str = "forward") -> list[Path]:
        """Write the files listed in the module docstring into ``out_dir``; returns their paths
        (states, q, u, then forces and controls when there are muscles or actuators)."""
        return list(self.write_files(out_dir, name).values())

    def to_pandas(self):
        """Coordinates (rad or m) as a DataFrame with a time index (s), and ``attrs['units']``
        (needs the optional ``pandas`` extra)."""
        model = self.model
        units = {c: ("rad" if m == "rotational" else "m") for c, m in zip(model.coord_names, model.coord_motion)}
        return to_dataframe(self.time, list(model.coord_names), self.q, units, name="forward simulation")

    def write_files(self, out_dir, name: str = "forward", skip=()) -> dict:
        """:meth:`write`, returning the paths by kind (states, q, u, forces, controls); the
        kinds in ``skip`` are not written (a caller that writes them its own way)."""
        out = Path(out_dir)
        out.mkdir(parents=True, exist_ok=True)
        model = self.model
        paths = {}
        labels, data = self.state_table()
        paths["states"] = write_storage(out / f"{name}_states.sto", self.time, labels, data,
                                        name=f"{name}_states", in_degrees=False)
        rot = np.array([m == "rotational" for m in model.coord_motion])
        deg = np.where(rot, 180.0 / np.pi, 1.0)
        paths["q"] = write_storage(out / f"{name}_Kinematics_q.sto", self.time, list(model.coord_names),
                                   self.q * deg, name="Coordinates", in_degrees=True)
        paths["u"] = write_storage(out / f"{name}_Kinematics_u.sto", self.time, list(model.coord_names),
                                   model.cmap.opensim_speeds(self.q, self.u) * deg, name="Speeds", in_degrees=True)
        names = list(self.muscle_names) + list(self.actuator_names)
        if names:
            paths["forces"] = write_storage(out / f"{name}_Actuation_force.sto", self.time, names,
                                            np.column_stack([self.tendon_force, self.actuator_forces]),
                                            name="Actuation_force", in_degrees=False)
            if "controls" not in skip:
                paths["controls"] = write_storage(out / f"{name}_controls.sto", self.time, names,
                                                  np.column_stack([self.excitation, self.actuator_controls]),
                                                  name="controls", in_degrees=False)
        return paths
