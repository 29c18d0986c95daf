"""Muscle parameters as arrays, one entry per muscle (format-neutral).

:class:`MuscleParameters` holds one numpy array of shape ``(nm,)`` per property. Properties a
muscle's class does not have are NaN (floats) so that a single set can mix Thelen, Millard and
DeGroote muscles. :func:`biomech.io.osim_muscle_properties.parse_muscle_properties` fills it
from an OpenSim model's muscle elements.

Units: forces in N, lengths in m, angles in rad, ``max_contraction_velocity`` in optimal fiber
lengths per second, time constants in s.
"""
from __future__ import annotations

from dataclasses import dataclass, field, fields
from typing import Sequence

import numpy as np

__all__ = ["MuscleParameters", "FAMILY_OF_CLASS", "SIGNIFICANT_REAL"]


#: OpenSim class name -> curve family name.
FAMILY_OF_CLASS: dict[str, str] = {
    "Thelen2003Muscle": "thelen2003",
    "Thelen2003Muscle_Deprecated": "thelen2003_deprecated",
    "DeGrooteFregly2016Muscle": "degroote2016",
    "Millard2012EquilibriumMuscle": "millard2012",
    "Schutte1993Muscle_Deprecated": "schutte1993",
    "Schutte1993Muscle": "schutte1993",
    "Delp1990Muscle_Deprecated": "delp1990",
    "Delp1990Muscle": "delp1990",
}

#: SimTK::SignificantReal (Eps^(7/8)), used by OpenSim in Millard's minimum fiber length.
SIGNIFICANT_REAL = float(np.finfo(float).eps) ** 0.875

# Spline-curve properties of the Schutte/Delp classes (nested OpenSim Function objects).
SPLINE_CURVES = ("tendon_force_length_curve", "active_force_length_curve",
                  "passive_force_length_curve", "force_velocity_curve")

# MuscleParameters field -> OpenSim property name, where they differ.
PROPERTY_OF_FIELD = {
    "pennation_at_optimal": "pennation_angle_at_optimal",
}

STR_FIELDS = ("names", "family", "osim_class", "tendon_compliance_dynamics_mode")
BOOL_FIELDS = ("ignore_tendon_compliance", "ignore_activation_dynamics", "applies_force",
                "ignore_passive_fiber_force", "use_fiber_damping")
OBJECT_FIELDS = SPLINE_CURVES


def _nan_field():
    return field(default=None)


@dataclass(frozen=True)
class MuscleParameters:
    """Per-muscle parameters, one array of shape ``(nm,)`` per property.

    Float properties a muscle's class lacks are NaN. All arrays are read-only.

    Common (Muscle base class)
        ``names``, ``osim_class`` (OpenSim class name), ``family`` (curve family: 'thelen2003',
        'thelen2003_deprecated', 'degroote2016', 'millard2012', 'schutte1993', 'delp1990' or
        'unknown'), ``max_isometric_force`` [N], ``optimal_fiber_length`` [m],
        ``tendon_slack_length`` [m], ``pennation_at_optimal`` [rad], ``max_contraction_velocity``
        [optimal fiber lengths / s], ``min_control``, ``max_control``, ``optimal_force``,
        ``ignore_tendon_compliance``, ``ignore_activation_dynamics``, ``applies_force`` (bool),
        ``default_activation``.
    Activation
        ``activation_time_constant``, ``deactivation_time_constant`` [s], ``minimum_activation``
        (0 for classes without one), ``activation_dynamics_smoothing`` (DeGroote's tanh b).
    Pennation
        ``maximum_pennation_angle`` [rad] (fixed-width pennation model of Thelen and Millard;
        NaN: no clamp, as in DeGroote).
    Thelen2003 (and _Deprecated)
        ``FmaxTendonStrain, FmaxMuscleStrain, KshapeActive, KshapePassive, Af, Flen,
        fv_linear_extrap_threshold``; deprecated only: ``Vmax, Vmax0, damping``.
    DeGrooteFregly2016
        ``active_force_width_scale, passive_fiber_strain_at_one_norm_force,
        tendon_strain_at_one_norm_force, fiber_damping, ignore_passive_fiber_force,
        tendon_compliance_dynamics_mode, default_normalized_tendon_force``.
    Millard2012Equilibrium
        ``fiber_damping`` (0 when below OpenSim's 0.001 threshold), ``use_fiber_damping``, and
        the curve properties ``afl_*`` (ActiveForceLengthCurve), ``fv_*`` (ForceVelocityCurve),
        ``fpe_*`` (FiberForceLengthCurve), ``fse_*`` (TendonForceLengthCurve), with OpenSim's
        names after the prefix. Optional curve properties hold the values OpenSim computes
        when the file leaves them empty, and ``afl_minimum_value`` and the ``fv_*_slope_at_vmax``
        hold the values after OpenSim's damped/undamped adjustment, i.e. the curves OpenSim
        evaluates (see :func:`_millard_effective`).
    Schutte1993 / Delp1990
        ``time_scale, activation1, activation2, damping, mass`` and the spline curves
        ``tendon_force_length_curve`` ... as object arrays of ``(x, y)`` tuples (None if absent).
    """

    names: np.ndarray
    osim_class: np.ndarray
    family: np.ndarray
    max_isometric_force: np.ndarray
    optimal_fiber_length: np.ndarray
    tendon_slack_length: np.ndarray
    pennation_at_optimal: np.ndarray
    max_contraction_velocity: np.ndarray
    min_control: np.ndarray
    max_control: np.ndarray
    optimal_force: np.ndarray = _nan_field()
    ignore_tendon_compliance: np.ndarray = _nan_field()
    ignore_activation_dynamics: np.ndarray = _nan_field()
    applies_force: np.ndarray = _nan_field()
    default_activation: np.ndarray = _nan_field()
    # activation
    activation_time_constant: np.ndarray = _nan_field()
    deactivation_time_constant: np.ndarray = _nan_field()
    minimum_activation: np.ndarray = _nan_field()
    activation_dynamics_smoothing: np.ndarray = _nan_field()
    # pennation
    maximum_pennation_angle: np.ndarray = _nan_field()
    # Thelen 2003
    FmaxTendonStrain: np.ndarray = _nan_field()
    FmaxMuscleStrain: np.ndarray = _nan_field()
    KshapeActive: np.ndarray = _nan_field()
    KshapePassive: np.ndarray = _nan_field()
    Af: np.ndarray = _nan_field()
    Flen: np.ndarray = _nan_field()
    fv_linear_extrap_threshold: np.ndarray = _nan_field()
    Vmax: np.ndarray = _nan_field()
    Vmax0: np.ndarray = _nan_field()
    damping: np.ndarray = _nan_field()
    # DeGroote-Fregly 2016
    active_force_width_scale: np.ndarray = _nan_field()
    passive_fiber_strain_at_one_norm_force: np.ndarray = _nan_field()
    tendon_strain_at_one_norm_force: np.ndarray = _nan_field()
    ignore_passive_fiber_force: np.ndarray = _nan_field()
    tendon_compliance_dynamics_mode: np.ndarray = _nan_field()
    default_normalized_tendon_force: np.ndarray = _nan_field()
    # damping (DeGroote, Millard)
    fiber_damping: np.ndarray = _nan_field()
    use_fiber_damping: np.ndarray = _nan_field()
    # Millard 2012 curves
    afl_min_norm_active_fiber_length: np.ndarray = _nan_field()
    afl_transition_norm_fiber_length: np.ndarray = _nan_field()
    afl_max_norm_active_fiber_length: np.ndarray = _nan_field()
    afl_shallow_ascending_slope: np.ndarray = _nan_field()
    afl_minimum_value: np.ndarray = _nan_field()
    fv_concentric_slope_at_vmax: np.ndarray = _nan_field()
    fv_concentric_slope_near_vmax: np.ndarray = _nan_field()
    fv_isometric_slope: np.ndarray = _nan_field()
    fv_eccentric_slope_at_vmax: np.ndarray = _nan_field()
    fv_eccentric_slope_near_vmax: np.ndarray = _nan_field()
    fv_max_eccentric_velocity_force_multiplier: np.ndarray = _nan_field()
    fv_concentric_curviness: np.ndarray = _nan_field()
    fv_eccentric_curviness: np.ndarray = _nan_field()
    fpe_strain_at_zero_force: np.ndarray = _nan_field()
    fpe_strain_at_one_norm_force: np.ndarray = _nan_field()
    fpe_stiffness_at_low_force: np.ndarray = _nan_field()
    fpe_stiffness_at_one_norm_force: np.ndarray = _nan_field()
    fpe_curviness: np.ndarray = _nan_field()
    fse_strain_at_one_norm_force: np.ndarray = _nan_field()
    fse_stiffness_at_one_norm_force: np.ndarray = _nan_field()
    fse_norm_force_at_toe_end: np.ndarray = _nan_field()
    fse_curviness: np.ndarray = _nan_field()
    # Schutte 1993 / Delp 1990
    time_scale: np.ndarray = _nan_field()
    activation1: np.ndarray = _nan_field()
    activation2: np.ndarray = _nan_field()
    mass: np.ndarray = _nan_field()
    tendon_force_length_curve: np.ndarray = _nan_field()
    active_force_length_curve: np.ndarray = _nan_field()
    passive_force_length_curve: np.ndarray = _nan_field()
    force_velocity_curve: np.ndarray = _nan_field()

    def __post_init__(self) -> None:
        n = len(np.asarray(self.names))
        for f in fields(self):
            value = getattr(self, f.name)
            if f.name in STR_FIELDS:
                arr = np.asarray([""] * n if value is None else value, dtype=object).astype(str)
            elif f.name in BOOL_FIELDS:
                arr = (np.zeros(n, dtype=bool) if value is None
                       else np.asarray(value, dtype=bool))
            elif f.name in OBJECT_FIELDS:
                arr = np.empty(n, dtype=object)
                if value is not None:
                    arr[:] = list(value)
            else:
                arr = (np.full(n, np.nan) if value is None
                       else np.asarray(value, dtype=float))
            arr = np.array(arr, copy=True)
            if arr.shape != (n,):
                raise ValueError(f"MuscleParameters.{f.name}: shape {arr.shape}, expected ({n},)")
            arr.setflags(write=False)
            object.__setattr__(self, f.name, arr)

    # -------------------------------------------------------------------------------------
    @property
    def n_muscles(self) -> int:
        """Number of muscles ``nm``."""
        return len(self.names)

    def __len__(self) -> int:
        return self.n_muscles

    def index(self, name: str) -> int:
        """Position of the muscle called ``name``."""
        hits = np.flatnonzero(self.names == name)
        if len(hits) == 0:
            raise KeyError(f"no muscle named {name!r} (have: {', '.join(self.names[:10])}...)")
        return int(hits[0])

    def select(self, which) -> "MuscleParameters":
        """Parameters of a subset of muscles (boolean mask, index array or list of names)."""
        which = np.asarray(which)
        if which.dtype.kind in "US":
            which = np.array([self.index(n) for n in which], dtype=int)
        # the arrays are already validated: skip __post_init__ (select runs in hot loops)
        sub = object.__new__(MuscleParameters)
        for f in fields(self):
            arr = getattr(self, f.name)[which]
            arr.setflags(write=False)
            object.__setattr__(sub, f.name, arr)
        return sub

    def replace(self, **changes) -> "MuscleParameters":
        """A copy with some arrays replaced (scalars are broadcast to ``(nm,)``)."""
        values = {f.name: getattr(self, f.name) for f in fields(self)}
        for key, value in changes.items():
            if key not in values:
                raise TypeError(f"MuscleParameters has no field {key!r}")
            if np.ndim(value) == 0 and key not in OBJECT_FIELDS:
                value = np.full(self.n_muscles, value, dtype=np.asarray(values[key]).dtype)
            values[key] = value
        return MuscleParameters(**values)

    @staticmethod
    def concatenate(parts: Sequence["MuscleParameters"]) -> "MuscleParameters":
        """Join parameter sets muscle-wise."""
        return MuscleParameters(**{
            f.name: np.concatenate([getattr(p, f.name) for p in parts]) for f in fields(MuscleParameters)
        })

    # geometry shared by all families -----------------------------------------------------
    @property
    def fiber_width(self) -> np.ndarray:
        """Constant fiber height ``w = l_opt sin(alpha_opt)`` [m], shape (nm,)."""
        return self.optimal_fiber_length * np.sin(self.pennation_at_optimal)


# =========================================================================================
# parsing
# =========================================================================================
