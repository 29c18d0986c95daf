"""The result of static optimization (every formulation) and its typed details, one dataclass
per formulation (:class:`RigidDetails`, :class:`FullyActivatedDetails`, :class:`CompliantDetails`)."""
from __future__ import annotations

import dataclasses
import warnings
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from biomech.dataframe import to_dataframe
from biomech.io.storage import write_storage


@dataclass(frozen=True)
class RigidDetails:
    """Rigid tendon: ``tau_id`` (n, nq) inverse-dynamics generalized forces, ``coord_names``,
    ``free`` (indices of the coordinates with an equation), ``max_force`` (n, nm) N the force at
    full activation, ``kinematics`` (the CoordinateSeries of the frames)."""

    tau_id: np.ndarray
    coord_names: tuple
    free: np.ndarray
    max_force: np.ndarray
    kinematics: object


@dataclass(frozen=True)
class TendonDetails:
    """The tendon-state formulations, per frame: ``tau_id`` (n, nq), ``coord_names``, ``free``,
    ``tendon_force`` (n, nm) N, ``fiber_length`` (n, nm) m, ``fiber_velocity`` (n, nm) m/s,
    ``active_fiber_force`` and ``passive_fiber_force`` along the tendon (n, nm) N, ``excitation``
    (n, nm), ``excitation_out_of_range`` (n, nm) bool, ``gauss_newton_iterations`` (n,),
    ``mtu_length`` (n, nm) m, ``mtu_speed`` (n, nm) m/s, ``moment_arms`` (n, nm, nq) m,
    ``actuator_columns`` (n, nq, na)."""

    tau_id: np.ndarray
    coord_names: tuple
    free: np.ndarray
    tendon_force: np.ndarray
    fiber_length: np.ndarray
    fiber_velocity: np.ndarray
    active_fiber_force: np.ndarray
    passive_fiber_force: np.ndarray
    excitation: np.ndarray
    excitation_out_of_range: np.ndarray
    gauss_newton_iterations: np.ndarray
    mtu_length: np.ndarray
    mtu_speed: np.ndarray
    moment_arms: np.ndarray
    actuator_columns: np.ndarray


@dataclass(frozen=True)
class FullyActivatedDetails(TendonDetails):
    """:class:`TendonDetails` plus ``fully_activated_tendon_force`` (n, nm) N, the integrated
    fully activated tendon-force state."""

    fully_activated_tendon_force: np.ndarray | None = None


@dataclass(frozen=True)
class CompliantDetails(TendonDetails):
    """:class:`TendonDetails` plus ``held_excitation`` (a :class:`~biomech.inverse.so_activation.HeldExcitation`
    over every sub-interval, to drive :func:`biomech.muscle.simulate.simulate_mtu`) and ``substeps``."""

    held_excitation: object = None
    substeps: int = 1


@dataclass
class StaticOptimizationResult:
    """Per frame: ``activation`` (n, nm), ``muscle_force`` (n, nm) N, ``controls`` (n, na),
    ``actuator_force`` (n, na) (N or N m), ``status`` (n,) 'optimal' | 'least-squares' | 'failed',
    ``violation`` (n,) max |equality residual| (N m), ``cost`` (n,), ``solve_time`` (n,) s;
    ``details``: what the formulation adds (:class:`RigidDetails`, :class:`FullyActivatedDetails`,
    :class:`CompliantDetails`)."""

    time: np.ndarray
    muscle_names: list
    actuator_names: list
    activation: np.ndarray
    muscle_force: np.ndarray
    controls: np.ndarray
    actuator_force: np.ndarray
    status: np.ndarray
    violation: np.ndarray
    cost: np.ndarray
    solve_time: np.ndarray
    solver: str
    tendon: str
    passive: str
    passive_force: np.ndarray | None = None
    details: RigidDetails | FullyActivatedDetails | CompliantDetails | None = None

    @property
    def extras(self) -> dict:
        """Deprecated: the fields of :attr:`details` as a dict (use ``details.<name>``)."""
        warnings.warn("StaticOptimizationResult.extras is deprecated: use .details (a dataclass per formulation)",
                      DeprecationWarning, stacklevel=2)
        if self.details is None:
            return {}
        return {f.name: getattr(self.details, f.name) for f in dataclasses.fields(self.details)}

    @property
    def flagged(self) -> np.ndarray:
        """Frames that are not a feasible optimum."""
        return self.status != "optimal"

    def output_files(self, out_dir, name: str) -> dict:
        """The files :meth:`write` writes, by kind (activation, force, status)."""
        out = Path(out_dir)
        return {kind: out / f"{name}_StaticOptimization_{kind}.sto" for kind in ("activation", "force", "status")}

    def write(self, out_dir, name: str) -> list[Path]:
        """OpenSim's ``<name>_StaticOptimization_activation.sto`` and ``_force.sto`` (muscles,
        then actuators) and ``_status.sto`` (status code, violation, cost, solve time); returns
        the paths written."""
        paths = self.output_files(out_dir, name)
        paths["status"].parent.mkdir(parents=True, exist_ok=True)
        labels = list(self.muscle_names) + list(self.actuator_names)
        write_storage(paths["activation"], self.time, labels, np.hstack([self.activation, self.controls]),
                      name="Static Optimization")
        write_storage(paths["force"], self.time, labels, np.hstack([self.muscle_force, self.actuator_force]),
                      name="Static Optimization")
        code = np.select([self.status == "optimal", self.status == "least-squares"], [0, 1], 2).astype(float)
        write_storage(paths["status"], self.time, ["status", "equality_violation", "cost", "solve_time"],
                      np.column_stack([code, self.violation, self.cost, self.solve_time]), name="Static Optimization",
                      header={"status_codes": "0 optimal, 1 least-squares (infeasible frame), 2 failed"})
        return list(paths.values())

    def to_pandas(self):
        """Activations and controls as a DataFrame (time index, s; muscle then actuator names;
        unitless), with the forces (N or N m) in ``attrs['force']`` as a second DataFrame and the
        per-frame status in the column ``status`` (needs the optional ``pandas`` extra)."""
        labels = list(self.muscle_names) + list(self.actuator_names)
        df = to_dataframe(self.time, labels, np.hstack([self.activation, self.controls]), "",
                          name=f"static optimization ({self.tendon})")
        df["status"] = self.status
        df.attrs["force"] = to_dataframe(self.time, labels, np.hstack([self.muscle_force, self.actuator_force]),
                                         {**{m: "N" for m in self.muscle_names},
                                          **{a: "N or N m" for a in self.actuator_names}})
        return df

    def __repr__(self) -> str:
        return (f"StaticOptimizationResult({self.tendon}, {self.time.size} frames, {len(self.muscle_names)} muscles, "
                f"{len(self.actuator_names)} actuators, {int(np.sum(self.flagged))} flagged, solver {self.solver})")

