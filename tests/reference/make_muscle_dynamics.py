"""Reference musculotendon dynamics from OpenSim 4.6 (one-muscle models).

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_muscle_dynamics.py

Writes tests/reference/data/muscle_dynamics_<class>.npz (thelen2003, millard2012,
degroote2016) and a README section. Per muscle (property sets below):

- ``rigid_*``: ``calcInextensibleTendonActiveFiberForce(s, 1.0)`` (the static-optimization
  force at full activation) on a grid of path length x path speed;
- ``state_*``: random states (activation, fiber length or normalized tendon force, path length
  and speed) with what OpenSim computes from them: tendon force, fiber and tendon velocity,
  fiber length, force-velocity multiplier, active and passive fiber force (DeGroote: the
  explicit normalized-tendon-force derivative);
- ``equil_*``: ``Model.equilibrateMuscles`` at zero path speed: the static equilibrium tendon
  force for random activations and path lengths.
"""
from __future__ import annotations

import math
import sys
from pathlib import Path

import numpy as np
import opensim as osim

sys.path.insert(0, str(Path(__file__).parent))
from make_kinematics import OUT, append_readme, opensim_version  # noqa: E402
from make_muscle_curves import MILLARD_CURVE_SETS, THELEN_SETS, one_muscle_model, set_props  # noqa: E402

osim.Logger.setLevelString("error")
SEED = 20240702
N_STATES = 300
N_EQUIL = 40

MILLARD_SETS = [
    {},
    {"fiber_damping": 0.0, "pennation_angle_at_optimal": 0.25, "optimal_fiber_length": 0.06,
     "tendon_slack_length": 0.25, "max_isometric_force": 800.0},
    {"fiber_damping": 0.01, "pennation_angle_at_optimal": 0.11478092, "optimal_fiber_length": 0.12365405572489439,
     "tendon_slack_length": 0.042517675062320334, "max_isometric_force": 625.81967213114797,
     "curves": MILLARD_CURVE_SETS[1]},
    {"fiber_damping": 0.0, "pennation_angle_at_optimal": 0.3, "optimal_fiber_length": 0.08,
     "tendon_slack_length": 0.15, "max_isometric_force": 1200.0, "max_contraction_velocity": 12.0,
     "curves": MILLARD_CURVE_SETS[2]},
]
DEGROOTE_SETS = [
    {},
    {"pennation_angle_at_optimal": 0.25, "active_force_width_scale": 1.3,
     "tendon_strain_at_one_norm_force": 0.06, "passive_fiber_strain_at_one_norm_force": 0.5,
     "fiber_damping": 0.05, "optimal_fiber_length": 0.08, "tendon_slack_length": 0.25,
     "max_isometric_force": 1200.0},
]
CURVE_GETTER = {"ActiveForceLengthCurve": "upd_ActiveForceLengthCurve",
                "ForceVelocityCurve": "upd_ForceVelocityCurve",
                "FiberForceLengthCurve": "upd_FiberForceLengthCurve",
                "TendonForceLengthCurve": "upd_TendonForceLengthCurve"}


def build(cls: str, props: dict):
    mus = getattr(osim, cls)()
    mus.setName("m")
    props = dict(props)
    curves = props.pop("curves", {})
    set_props(mus, props)
    for group, cprops in curves.items():
        if group in CURVE_GETTER:
            set_props(getattr(mus, CURVE_GETTER[group])(), cprops)
    model, state, coord = one_muscle_model(mus)
    mus = getattr(osim, cls).safeDownCast(model.getForceSet().get("m"))
    return model, state, coord, mus


def rigid_grid(model, state, coord, mus):
    lopt, lts = mus.getOptimalFiberLength(), mus.getTendonSlackLength()
    vmax = mus.getMaxContractionVelocity() * lopt
    s = np.linspace(-0.2, 1.9, 43)
    vs = np.linspace(-1.2, 1.2, 25)
    lmt = lts + lopt * s
    vmt = vmax * vs
    force = np.full((len(lmt), len(vmt)), np.nan)
    for i, l in enumerate(lmt):
        for j, v in enumerate(vmt):
            coord.setValue(state, float(l), False)
            coord.setSpeedValue(state, float(v))
            model.realizeVelocity(state)
            try:
                force[i, j] = mus.calcInextensibleTendonActiveFiberForce(state, 1.0)
            except RuntimeError:
                pass
    return lmt, vmt, force


def states_fiber_length(model, state, coord, mus, rng, amin):
    """Thelen / Millard: fiber length is the state."""
    lopt, lts = mus.getOptimalFiberLength(), mus.getTendonSlackLength()
    f0 = mus.getMaxIsometricForce()
    vmax = mus.getMaxContractionVelocity() * lopt
    w = lopt * math.sin(mus.getPennationAngleAtOptimalFiberLength())
    e0 = (mus.get_FmaxTendonStrain() if hasattr(mus, "get_FmaxTendonStrain")
          else mus.getTendonForceLengthCurve().getStrainAtOneNormForce())
    cols = {k: [] for k in ("activation", "path_length", "path_speed", "fiber_length",
                            "norm_tendon_force", "fiber_velocity", "tendon_velocity", "fv",
                            "active_fiber_force", "passive_fiber_force", "tendon_length")}
    while len(cols["activation"]) < N_STATES:
        a = rng.uniform(max(amin, 0.02), 1.0)
        lm = rng.uniform(0.55, 1.6) * lopt
        strain = rng.uniform(0.002, 1.5 * e0)
        lmt = lts * (1 + strain) + math.sqrt(lm * lm - w * w)
        vmt = rng.uniform(-0.5, 0.5) * vmax
        coord.setValue(state, lmt, False)
        coord.setSpeedValue(state, vmt)
        mus.setActivation(state, a)
        mus.setFiberLength(state, lm)
        try:
            model.realizeDynamics(state)
            vals = (a, lmt, vmt, mus.getFiberLength(state), mus.getTendonForce(state) / f0,
                    mus.getFiberVelocity(state), mus.getTendonVelocity(state),
                    mus.getForceVelocityMultiplier(state), mus.getActiveFiberForce(state),
                    mus.getPassiveFiberForce(state), mus.getTendonLength(state))
        except RuntimeError:
            continue
        for k, v in zip(cols, vals):
            cols[k].append(v)
    return {k: np.array(v) for k, v in cols.items()}


def states_degroote(model, state, coord, mus, rng):
    lopt, lts = mus.getOptimalFiberLength(), mus.getTendonSlackLength()
    vmax = mus.getMaxContractionVelocity() * lopt
    w = lopt * math.sin(mus.getPennationAngleAtOptimalFiberLength())
    cols = {k: [] for k in ("activation", "path_length", "path_speed", "norm_tendon_force",
                            "norm_tendon_force_derivative", "fiber_length", "fiber_velocity",
                            "tendon_velocity", "fv", "active_fiber_force", "passive_fiber_force")}
    for _ in range(N_STATES):
        # physically meaningful states: the tendon force that a force-velocity multiplier in
        # [0.05, 1.75] would give (DeGroote's f_V range is [0, 1.79])
        a = rng.uniform(0.05, 1.0)
        lm = rng.uniform(0.5, 1.5) * lopt
        fv = rng.uniform(0.05, 1.75)
        lmn = lm / lopt
        ft = (a * mus.calcActiveForceLengthMultiplier(lmn) * fv
              + mus.calcPassiveForceMultiplier(lmn)) * math.sqrt(lm * lm - w * w) / lm
        lmt = lts * mus.calcTendonForceLengthInverseCurve(ft) + math.sqrt(lm * lm - w * w)
        vmt = rng.uniform(-0.5, 0.5) * vmax
        coord.setValue(state, lmt, False)
        coord.setSpeedValue(state, vmt)
        mus.setActivation(state, a)
        mus.setNormalizedTendonForce(state, ft)
        model.realizeAcceleration(state)
        vals = (a, lmt, vmt, ft, mus.getStateVariableDerivativeValue(state, "normalized_tendon_force"),
                mus.getFiberLength(state), mus.getFiberVelocity(state), mus.getTendonVelocity(state),
                mus.getForceVelocityMultiplier(state), mus.getActiveFiberForce(state),
                mus.getPassiveFiberForce(state))
        for k, v in zip(cols, vals):
            cols[k].append(v)
    return {k: np.array(v) for k, v in cols.items()}


def equilibria(model, state, coord, mus, rng, amin, e0):
    lopt, lts = mus.getOptimalFiberLength(), mus.getTendonSlackLength()
    f0 = mus.getMaxIsometricForce()
    w = lopt * math.sin(mus.getPennationAngleAtOptimalFiberLength())
    cols = {k: [] for k in ("activation", "path_length", "norm_tendon_force")}
    while len(cols["activation"]) < N_EQUIL:
        a = rng.uniform(max(amin, 0.02), 1.0)
        lm = rng.uniform(0.6, 1.5) * lopt
        lmt = lts * (1 + rng.uniform(0.0, 1.0) * e0) + math.sqrt(lm * lm - w * w)
        coord.setValue(state, lmt, False)
        coord.setSpeedValue(state, 0.0)
        mus.setActivation(state, a)
        try:
            model.equilibrateMuscles(state)
            model.realizeDynamics(state)
        except RuntimeError:
            continue
        for k, v in zip(cols, (a, lmt, mus.getTendonForce(state) / f0)):
            cols[k].append(v)
    return {k: np.array(v) for k, v in cols.items()}


def flatten_params(sets, cls):
    default = getattr(osim, cls)()
    names = sorted({k for s in sets for k in s if k != "curves"})
    out = {}
    for name in names:
        out[f"param_{name}"] = np.array([float(s.get(name, getattr(default, f"get_{name}")()))
                                         for s in sets])
    groups = sorted({g for s in sets for g in s.get("curves", {}) if g in CURVE_GETTER})
    for g in groups:
        keys = sorted({k for s in sets for k in s.get("curves", {}).get(g, {})})
        for k in keys:
            vals = [s.get("curves", {}).get(g, {}).get(k, np.nan) for s in sets]
            out[f"param_{g}_{k}"] = np.array(vals, dtype=float)
    return out


def run(cls: str, sets: list, rng) -> dict:
    data: dict = {}
    for k, props in enumerate(sets):
        model, state, coord, mus = build(cls, props)
        lmt, vmt, force = rigid_grid(model, state, coord, mus)
        data[f"rigid_path_length_{k}"] = lmt
        data[f"rigid_path_speed_{k}"] = vmt
        data[f"rigid_force_{k}"] = force
        if cls == "DeGrooteFregly2016Muscle":
            st = states_degroote(model, state, coord, mus, rng)
            amin, e0 = 0.0, mus.get_tendon_strain_at_one_norm_force()
        else:
            amin = mus.get_minimum_activation()
            st = states_fiber_length(model, state, coord, mus, rng, amin)
            e0 = (mus.get_FmaxTendonStrain() if cls == "Thelen2003Muscle"
                  else mus.getTendonForceLengthCurve().getStrainAtOneNormForce())
        data.update({f"state_{key}_{k}": v for key, v in st.items()})
        eq = equilibria(model, state, coord, mus, rng, amin, e0)
        data.update({f"equil_{key}_{k}": v for key, v in eq.items()})
    data.update(flatten_params(sets, cls))
    data["n_sets"] = np.array(len(sets))
    return data


def main() -> None:
    rng = np.random.default_rng(SEED)
    out = {
        "muscle_dynamics_thelen2003.npz": run("Thelen2003Muscle", THELEN_SETS, rng),
        "muscle_dynamics_millard2012.npz": run("Millard2012EquilibriumMuscle", MILLARD_SETS, rng),
        "muscle_dynamics_degroote2016.npz": run("DeGrooteFregly2016Muscle", DEGROOTE_SETS, rng),
    }
    for name, data in out.items():
        np.savez_compressed(OUT / name, **data)
        print(f"wrote {name} ({(OUT / name).stat().st_size / 1024:.0f} kB)")
    append_readme("Muscle dynamics (make_muscle_dynamics.py)", f"""
Tool: OpenSim {opensim_version()} Python bindings. Script: `tests/reference/make_muscle_dynamics.py`
(`/work/osimenv/bin/python tests/reference/make_muscle_dynamics.py`). Seed {SEED}. One-muscle
models (slider joint, path length = coordinate value, see `make_muscle_curves.one_muscle_model`).
Property sets: Thelen2003Muscle as in `make_muscle_curves.THELEN_SETS` (3); Millard2012EquilibriumMuscle
4 sets (defaults, damped 0.1; undamped pennated; LaiArnold `addbrev_r`, damping 0.01; undamped with
custom curves, whose minimum_value and concentric slope at vmax OpenSim raises); DeGrooteFregly2016Muscle
2 sets (defaults; pennated with damping 0.05 and non-default curves). Stored as `param_*` arrays.

- `rigid_force_<k>`: `calcInextensibleTendonActiveFiberForce(state, 1.0)` on path length
  l_s + l_opt x linspace(-0.2, 1.9, 43) by speed v_max l_opt x linspace(-1.2, 1.2, 25).
- `state_*_<k>`: {N_STATES} random states per set (activation, fiber length [Thelen, Millard] or normalized
  tendon force [DeGroote, set from a force-velocity multiplier ~ U[0.05, 1.75]], path length and speed) and OpenSim's tendon force, fiber and tendon velocity,
  fiber length, force-velocity multiplier, active and passive fiber force (after `realizeDynamics`;
  DeGroote: `realizeAcceleration` and the explicit `normalized_tendon_force` derivative).
- `equil_*_<k>`: {N_EQUIL} random (activation, path length) at zero speed after `Model.equilibrateMuscles`
  (OpenSim tolerance 1e-8 F0 for Thelen/Millard; bisection to 1e-10 for DeGroote): tendon force / F0.
""")


if __name__ == "__main__":
    main()
