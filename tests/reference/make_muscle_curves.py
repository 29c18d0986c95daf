"""Reference muscle curves and activation dynamics from OpenSim 4.6.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_muscle_curves.py

Writes tests/reference/data/muscle_curves_degroote2016.npz, muscle_curves_thelen2003.npz,
muscle_curves_millard2012.npz, muscle_activation.npz and a README section.

- DeGroote: DeGrooteFregly2016Muscle curve methods (calcActiveForceLengthMultiplier, ...).
- Millard: the curve objects ActiveForceLengthCurve, ForceVelocityCurve,
  ForceVelocityInverseCurve, FiberForceLengthCurve, TendonForceLengthCurve (calcValue,
  calcDerivative(x, 1)).
- Thelen: Thelen2003Muscle's curves are not exposed, so each muscle is put in a one-muscle
  model (slider joint; path length = coordinate value) and read back at random states
  (fiber length, activation, path length and speed).
- Activation: MuscleFirstOrderActivationDynamicModel.calcDerivative; DeGroote's activation
  derivative from a model's state derivative, one parameter set per process (OpenSim 4.6 keeps
  the first DeGroote muscle's activation constants in function-local statics).
"""
from __future__ import annotations

import json
import math
import subprocess
import sys
from pathlib import Path

import numpy as np
import opensim as osim

sys.path.insert(0, str(Path(__file__).parent))
from make_kinematics import OUT, append_readme, opensim_version  # noqa: E402

osim.Logger.setLevelString("error")
SEED = 20240701

# ------------------------------------------------------------------------------------------
# parameter sets (OpenSim property name -> value); the tests rebuild them from the npz keys
# ------------------------------------------------------------------------------------------
DEGROOTE_SETS = [
    {},
    {"active_force_width_scale": 1.5, "passive_fiber_strain_at_one_norm_force": 0.4,
     "tendon_strain_at_one_norm_force": 0.033},
    {"active_force_width_scale": 1.2, "passive_fiber_strain_at_one_norm_force": 0.8,
     "tendon_strain_at_one_norm_force": 0.1},
    {"ignore_passive_fiber_force": True},
]
THELEN_SETS = [
    {},
    {"max_isometric_force": 819.0, "optimal_fiber_length": 0.0535, "tendon_slack_length": 0.078,
     "pennation_angle_at_optimal": 0.2, "FmaxTendonStrain": 0.033, "FmaxMuscleStrain": 0.6,
     "KshapeActive": 0.5, "KshapePassive": 4.0, "Af": 0.3, "Flen": 1.8},
    {"max_isometric_force": 1500.0, "optimal_fiber_length": 0.12, "tendon_slack_length": 0.3,
     "pennation_angle_at_optimal": 0.35, "max_contraction_velocity": 8.0,
     "FmaxTendonStrain": 0.06, "FmaxMuscleStrain": 0.5, "KshapeActive": 0.3,
     "KshapePassive": 6.0, "Af": 0.2, "Flen": 1.6, "fv_linear_extrap_threshold": 0.9,
     "minimum_activation": 0.05, "min_control": 0.05},
]
MILLARD_CURVE_SETS = [
    {},
    {  # data/opencap-dropjump LaiArnold addbrev_r
        "ActiveForceLengthCurve": {"min_norm_active_fiber_length": 0.25,
                                   "transition_norm_fiber_length": 0.77,
                                   "max_norm_active_fiber_length": 1.9,
                                   "shallow_ascending_slope": 0.75, "minimum_value": 0.0},
        "FiberForceLengthCurve": {"strain_at_zero_force": -0.19276431146402398,
                                  "strain_at_one_norm_force": 0.50155221853694232,
                                  "stiffness_at_low_force": 0.2,
                                  "stiffness_at_one_norm_force": 2.8805305845119613,
                                  "curviness": 0.75},
        "ForceVelocityInverseCurve": {"concentric_slope_at_vmax": 0.125,
                                      "eccentric_slope_at_vmax": 0.075},
    },
    {
        "ActiveForceLengthCurve": {"min_norm_active_fiber_length": 0.5,
                                   "transition_norm_fiber_length": 0.8,
                                   "max_norm_active_fiber_length": 1.7,
                                   "shallow_ascending_slope": 0.6, "minimum_value": 0.05},
        "ForceVelocityCurve": {"concentric_slope_at_vmax": 0.05, "concentric_slope_near_vmax": 0.2,
                               "isometric_slope": 4.0, "eccentric_slope_at_vmax": 0.1,
                               "eccentric_slope_near_vmax": 0.2,
                               "max_eccentric_velocity_force_multiplier": 1.6,
                               "concentric_curviness": 0.5, "eccentric_curviness": 0.7},
        "FiberForceLengthCurve": {"strain_at_zero_force": 0.1, "strain_at_one_norm_force": 0.6,
                                  "stiffness_at_low_force": 0.3,
                                  "stiffness_at_one_norm_force": 3.0, "curviness": 0.6},
        "TendonForceLengthCurve": {"strain_at_one_norm_force": 0.04,
                                   "stiffness_at_one_norm_force": 40.0,
                                   "norm_force_at_toe_end": 0.6, "curviness": 0.7},
    },
]
ACTIVATION_SETS = [(0.015, 0.050, 0.01), (0.010, 0.040, 0.2)]
DEGROOTE_ACTIVATION_SETS = [(0.015, 0.060, 0.1), (0.03, 0.10, 10.0)]


def set_props(obj, props: dict) -> None:
    for key, value in props.items():
        getattr(obj, f"set_{key}")(value)


def one_muscle_model(muscle):
    """Ground -> slider -> body; the muscle runs from the ground origin to the body origin."""
    model = osim.Model()
    model.setGravity(osim.Vec3(0))
    body = osim.Body("b", 1.0, osim.Vec3(0), osim.Inertia(1))
    model.addBody(body)
    joint = osim.SliderJoint("j", model.getGround(), osim.Vec3(0), osim.Vec3(0),
                             body, osim.Vec3(0), osim.Vec3(0))
    coord = joint.updCoordinate()
    coord.setName("x")
    coord.setRangeMin(-10.0)
    coord.setRangeMax(10.0)
    model.addJoint(joint)
    muscle.addNewPathPoint("origin", model.getGround(), osim.Vec3(0))
    muscle.addNewPathPoint("insertion", body, osim.Vec3(0))
    model.addForce(muscle)
    state = model.initSystem()
    return model, state, model.getCoordinateSet().get("x")


# ------------------------------------------------------------------------------------------
def degroote_curves() -> dict:
    l = np.linspace(0.0, 2.2, 441)
    v = np.linspace(-1.5, 1.5, 301)
    fvi = np.linspace(0.0, 1.79, 359)
    lt = np.linspace(0.9, 1.15, 501)
    fti = np.linspace(-0.19, 3.0, 320)
    out = {"l": l, "v": v, "fv_grid": fvi, "lt": lt, "ft_grid": fti}
    keys = ["fl", "dfl", "fpe", "dfpe", "fv", "fvinv", "ft", "dft", "ltinv", "dltinv"]
    res = {k: [] for k in keys}
    for props in DEGROOTE_SETS:
        m = osim.DeGrooteFregly2016Muscle()
        set_props(m, props)
        m.finalizeFromProperties()
        res["fl"].append([m.calcActiveForceLengthMultiplier(x) for x in l])
        res["dfl"].append([m.calcActiveForceLengthMultiplierDerivative(x) for x in l])
        res["fpe"].append([m.calcPassiveForceMultiplier(x) for x in l])
        res["dfpe"].append([m.calcPassiveForceMultiplierDerivative(x) for x in l])
        res["fv"].append([m.calcForceVelocityMultiplier(x) for x in v])
        res["fvinv"].append([m.calcForceVelocityInverseCurve(x) for x in fvi])
        res["ft"].append([m.calcTendonForceMultiplier(x) for x in lt])
        res["dft"].append([m.calcTendonForceMultiplierDerivative(x) for x in lt])
        ltinv = [m.calcTendonForceLengthInverseCurve(x) for x in fti]
        res["ltinv"].append(ltinv)
        # d(l~T)/dt for dF~/dt = 1 is dl~T/dF~
        res["dltinv"].append([m.calcTendonForceLengthInverseCurveDerivative(1.0, x) for x in ltinv])
    out.update({k: np.array(vv) for k, vv in res.items()})
    for name in ("active_force_width_scale", "passive_fiber_strain_at_one_norm_force",
                 "tendon_strain_at_one_norm_force", "ignore_passive_fiber_force"):
        default = getattr(osim.DeGrooteFregly2016Muscle(), f"get_{name}")()
        out[f"param_{name}"] = np.array([float(s.get(name, default)) for s in DEGROOTE_SETS])
    return out


def rebuild_curve(curve) -> None:
    """Make a Millard curve object rebuild itself after set_<property>() calls: set_ only marks
    the object stale, calcValue would use the old curve; the public setters rebuild."""
    name = curve.getConcreteClassName()
    if name == "ActiveForceLengthCurve":
        curve.setMinValue(curve.getMinValue())
    elif name in ("ForceVelocityCurve", "ForceVelocityInverseCurve"):
        curve.setConcentricCurviness(curve.getConcentricCurviness())
    elif name == "FiberForceLengthCurve":
        curve.setCurveStrains(curve.getStrainAtZeroForce(), curve.getStrainAtOneNormForce())
    elif name == "TendonForceLengthCurve":
        curve.setStrainAtOneNormForce(curve.getStrainAtOneNormForce())


# ------------------------------------------------------------------------------------------
def millard_curves() -> dict:
    l = np.linspace(0.0, 2.2, 441)
    v = np.linspace(-1.3, 1.3, 261)
    fvi = np.linspace(-0.1, 1.8, 381)
    lt = np.linspace(0.97, 1.12, 601)
    out = {"l": l, "v": v, "fv_grid": fvi, "lt": lt}
    classes = ["ActiveForceLengthCurve", "ForceVelocityCurve", "ForceVelocityInverseCurve",
               "FiberForceLengthCurve", "TendonForceLengthCurve"]
    grids = {"ActiveForceLengthCurve": l, "ForceVelocityCurve": v,
             "ForceVelocityInverseCurve": fvi, "FiberForceLengthCurve": l,
             "TendonForceLengthCurve": lt}
    short = {"ActiveForceLengthCurve": "afl", "ForceVelocityCurve": "fv",
             "ForceVelocityInverseCurve": "fvinv", "FiberForceLengthCurve": "fpe",
             "TendonForceLengthCurve": "fse"}
    vals = {c: [] for c in classes}
    ders = {c: [] for c in classes}
    params: dict[str, list] = {}
    for k, spec in enumerate(MILLARD_CURVE_SETS):
        for cls in classes:
            curve = getattr(osim, cls)()
            props = dict(spec.get(cls, {}))
            if cls == "ForceVelocityInverseCurve":
                # same shape as the ForceVelocityCurve of this set, own (positive) end slopes
                base = {kk: vv for kk, vv in spec.get("ForceVelocityCurve", {}).items()
                        if "slope_at_vmax" not in kk}
                props = {**base, **props}
            set_props(curve, props)
            rebuild_curve(curve)
            x = grids[cls]
            vals[cls].append([curve.calcValue(t) for t in x])
            ders[cls].append([curve.calcDerivative(t, 1) for t in x])
            for i in range(curve.getNumProperties()):
                prop = curve.getPropertyByIndex(i)
                name = prop.getName()
                key = f"param_{short[cls]}_{name}"
                if prop.size() == 0:
                    getter = {"stiffness_at_low_force": "getStiffnessAtLowForceInUse",
                              "stiffness_at_one_norm_force": "getStiffnessAtOneNormForceInUse",
                              "curviness": "getCurvinessInUse",
                              "norm_force_at_toe_end": "getNormForceAtToeEndInUse"}[name]
                    value = getattr(curve, getter)()
                else:
                    value = float(getattr(curve, f"get_{name}")())  # full precision
                params.setdefault(key, []).append(value)
    for cls in classes:
        out[short[cls]] = np.array(vals[cls])
        out["d" + short[cls]] = np.array(ders[cls])
    out.update({k: np.array(v) for k, v in params.items()})
    return out


# ------------------------------------------------------------------------------------------
def thelen_curves() -> dict:
    rng = np.random.default_rng(SEED)
    n = 600
    cols = ["activation", "norm_fiber_length", "cos_pennation", "norm_tendon_length",
            "fal", "fpe", "fse", "dfse", "fiber_stiffness", "fv", "norm_fiber_velocity",
            "fiber_velocity", "tendon_velocity", "path_length", "path_speed"]
    out = {c: [] for c in cols}
    for props in THELEN_SETS:
        mus = osim.Thelen2003Muscle()
        mus.setName("m")
        set_props(mus, props)
        model, state, coord = one_muscle_model(mus)
        mus = osim.Thelen2003Muscle.safeDownCast(model.getForceSet().get("m"))
        f0, lopt, lts = mus.getMaxIsometricForce(), mus.getOptimalFiberLength(), mus.getTendonSlackLength()
        vmax = mus.getMaxContractionVelocity() * lopt
        e0 = mus.get_FmaxTendonStrain()
        amin = mus.get_minimum_activation()
        w = lopt * math.sin(mus.getPennationAngleAtOptimalFiberLength())
        rows = {c: [] for c in cols}
        for _ in range(n):
            a = rng.uniform(amin, 1.0)
            lm = rng.uniform(0.45, 1.75) * lopt
            strain = rng.uniform(-0.02, 1.6 * e0)
            lmt = lts * (1 + strain) + math.sqrt(lm * lm - w * w)
            vmt = rng.uniform(-0.5, 0.5) * vmax
            coord.setValue(state, lmt, False)
            coord.setSpeedValue(state, vmt)
            mus.setActivation(state, a)
            mus.setFiberLength(state, lm)
            model.realizeDynamics(state)
            rows["activation"].append(a)
            rows["norm_fiber_length"].append(mus.getNormalizedFiberLength(state))
            rows["cos_pennation"].append(mus.getCosPennationAngle(state))
            rows["norm_tendon_length"].append(mus.getTendonLength(state) / lts)
            rows["fal"].append(mus.getActiveForceLengthMultiplier(state))
            rows["fpe"].append(mus.getPassiveForceMultiplier(state))
            rows["fse"].append(mus.getTendonForce(state) / f0)
            rows["dfse"].append(mus.getTendonStiffness(state) * lts / f0)
            rows["fiber_stiffness"].append(mus.getFiberStiffness(state) * lopt / f0)
            rows["fv"].append(mus.getForceVelocityMultiplier(state))
            rows["norm_fiber_velocity"].append(mus.getNormalizedFiberVelocity(state))
            rows["fiber_velocity"].append(mus.getFiberVelocity(state))
            rows["tendon_velocity"].append(mus.getTendonVelocity(state))
            rows["path_length"].append(mus.getLength(state))
            rows["path_speed"].append(mus.getLengtheningSpeed(state))
        for c in cols:
            out[c].append(rows[c])
    res = {c: np.array(v) for c, v in out.items()}
    default = osim.Thelen2003Muscle()
    for name in ("max_isometric_force", "optimal_fiber_length", "tendon_slack_length",
                 "pennation_angle_at_optimal", "max_contraction_velocity", "FmaxTendonStrain",
                 "FmaxMuscleStrain", "KshapeActive", "KshapePassive", "Af", "Flen",
                 "fv_linear_extrap_threshold", "minimum_activation", "min_control"):
        res[f"param_{name}"] = np.array([float(s.get(name, getattr(default, f"get_{name}")()))
                                         for s in THELEN_SETS])
    return res


# ------------------------------------------------------------------------------------------
def first_order_activation() -> dict:
    a = np.linspace(-0.1, 1.1, 25)
    u = np.linspace(-0.2, 1.2, 29)
    rates = []
    for ta, td, amin in ACTIVATION_SETS:
        m = osim.MuscleFirstOrderActivationDynamicModel()
        m.set_activation_time_constant(ta)
        m.set_deactivation_time_constant(td)
        m.set_minimum_activation(amin)
        m.finalizeFromProperties()
        rates.append([[m.calcDerivative(ai, ui) for ui in u] for ai in a])
    return {"a": a, "u": u, "first_order_rate": np.array(rates),
            "first_order_params": np.array(ACTIVATION_SETS)}


def degroote_activation_subprocess(ta: float, td: float, b: float) -> list:
    """Run in a fresh process: rates on the grid for one DeGroote activation parameter set."""
    a = np.linspace(0.0, 1.0, 21)
    u = np.linspace(0.0, 1.0, 21)
    mus = osim.DeGrooteFregly2016Muscle()
    mus.setName("m")
    mus.set_activation_time_constant(ta)
    mus.set_deactivation_time_constant(td)
    mus.set_activation_dynamics_smoothing(b)
    model, state, coord = one_muscle_model(mus)
    mus = osim.DeGrooteFregly2016Muscle.safeDownCast(model.getForceSet().get("m"))
    coord.setValue(state, 0.3, False)
    mus.setNormalizedTendonForce(state, 0.4)
    rates = []
    for ai in a:
        row = []
        for ui in u:
            mus.setActivation(state, float(ai))
            model.realizeVelocity(state)
            controls = model.updControls(state)
            controls.set(0, float(ui))
            model.setControls(state, controls)
            model.realizeAcceleration(state)
            row.append(mus.getStateVariableDerivativeValue(state, "activation"))
        rates.append(row)
    return rates


def degroote_activation() -> dict:
    rates = []
    for ta, td, b in DEGROOTE_ACTIVATION_SETS:
        proc = subprocess.run([sys.executable, __file__, "--degroote-activation", str(ta), str(td), str(b)],
                              check=True, capture_output=True, text=True)
        rates.append(json.loads(proc.stdout.strip().splitlines()[-1]))
    return {"degroote_a": np.linspace(0.0, 1.0, 21), "degroote_u": np.linspace(0.0, 1.0, 21),
            "degroote_rate": np.array(rates), "degroote_params": np.array(DEGROOTE_ACTIVATION_SETS)}


DEFAULT_CLASSES = ["Thelen2003Muscle", "Thelen2003Muscle_Deprecated", "Millard2012EquilibriumMuscle",
                   "DeGrooteFregly2016Muscle", "Schutte1993Muscle_Deprecated", "Delp1990Muscle_Deprecated"]


def class_defaults() -> dict:
    """Scalar numeric/bool property defaults of each muscle class (and Millard's curve objects)."""
    out: dict = {}

    def scalars(obj) -> dict:
        vals = {}
        for i in range(obj.getNumProperties()):
            prop = obj.getPropertyByIndex(i)
            if prop.isObjectProperty() or prop.isListProperty() or prop.size() != 1:
                continue
            text = prop.toString().strip("()")
            if text in ("true", "false"):
                vals[prop.getName()] = text == "true"
            else:
                try:
                    vals[prop.getName()] = float(text)
                except ValueError:
                    vals[prop.getName()] = text
        return vals

    for cls in DEFAULT_CLASSES:
        out[cls] = scalars(osim.OpenSimObject.newInstanceOfType(cls))
    for cls in ("ActiveForceLengthCurve", "ForceVelocityCurve", "FiberForceLengthCurve",
                "TendonForceLengthCurve"):
        out[cls] = scalars(getattr(osim, cls)())
    return out


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    (OUT / "muscle_class_defaults.json").write_text(json.dumps(class_defaults(), indent=1, sort_keys=True))
    files = {
        "muscle_curves_degroote2016.npz": degroote_curves(),
        "muscle_curves_millard2012.npz": millard_curves(),
        "muscle_curves_thelen2003.npz": thelen_curves(),
        "muscle_activation.npz": {**first_order_activation(), **degroote_activation()},
    }
    for name, data in files.items():
        np.savez_compressed(OUT / name, **data)
        print(f"wrote {name} ({(OUT / name).stat().st_size / 1024:.0f} kB)")
    append_readme("Muscle curves (make_muscle_curves.py)", f"""
Tool: OpenSim {opensim_version()} Python bindings. Script: `tests/reference/make_muscle_curves.py`
(`/work/osimenv/bin/python tests/reference/make_muscle_curves.py`). Seed {SEED} (Thelen samples).
Parameter sets are stored in each file as `param_<OpenSim property>` arrays (one entry per set).

- `muscle_curves_degroote2016.npz`: DeGrooteFregly2016Muscle methods calcActiveForceLengthMultiplier
  (+Derivative), calcPassiveForceMultiplier (+Derivative), calcForceVelocityMultiplier,
  calcForceVelocityInverseCurve, calcTendonForceMultiplier (+Derivative),
  calcTendonForceLengthInverseCurve and calcTendonForceLengthInverseCurveDerivative(1, l) on dense
  grids, for 4 property sets (defaults; non-default width/passive/tendon strains; passive ignored).
- `muscle_curves_millard2012.npz`: ActiveForceLengthCurve, ForceVelocityCurve,
  ForceVelocityInverseCurve, FiberForceLengthCurve, TendonForceLengthCurve calcValue and
  calcDerivative(x, 1) on dense grids, 3 property sets (defaults; LaiArnold `addbrev_r`; custom;
  properties set with `set_<name>` and the curve rebuilt through a public setter, see `rebuild_curve`);
  optional properties left empty are stored with the values OpenSim uses (`...InUse`).
- `muscle_curves_thelen2003.npz`: Thelen2003Muscle in a one-muscle slider model, 600 random states
  per property set (3 sets: defaults; gait2392-like; custom with pennation 0.35 rad and minimum
  activation 0.05): activation ~ U[amin, 1], fiber length ~ U[0.45, 1.75] l_opt, tendon strain ~
  U[-0.02, 1.6 FmaxTendonStrain], path speed ~ U[-0.5, 0.5] v_max l_opt; read back normalized fiber
  length, cos pennation, tendon length, f_AL, f_PE, tendon force / F0, tendon and fiber stiffness,
  force-velocity multiplier and (normalized) fiber and tendon velocity.
- `muscle_class_defaults.json`: the scalar property defaults of `Object.newInstanceOfType(cls)` for
  {', '.join(DEFAULT_CLASSES)} and of Millard's four curve objects.
- `muscle_activation.npz`: MuscleFirstOrderActivationDynamicModel.calcDerivative(a, u) on a 25x29
  grid (a in [-0.1, 1.1], u in [-0.2, 1.2]) for (tau_a, tau_d, a_min) = {ACTIVATION_SETS}; the
  DeGrooteFregly2016Muscle activation state derivative on a 21x21 grid of (a, u) in [0, 1] for
  (tau_a, tau_d, smoothing) = {DEGROOTE_ACTIVATION_SETS}, each set in its own process because OpenSim
  4.6 keeps the first DeGroote muscle's activation constants in function-local statics.
""")


if __name__ == "__main__":
    if len(sys.argv) > 1 and sys.argv[1] == "--degroote-activation":
        ta, td, b = (float(x) for x in sys.argv[2:5])
        print(json.dumps(degroote_activation_subprocess(ta, td, b)))
    else:
        main()
