"""Reference forward simulations from OpenSim 4.6's Manager: the jumper on its contact spheres and
two hanging legs whose knee is driven past its range.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimvenv/bin/python tests/reference/make_forward_free.py [case ...] [--accuracy A]

Cases (all from the model's default state otherwise, zero excitation: no controller, so every
muscle's control is 0):

* ``jumper``: ``data/jumper/DynamicJumperModel.osim`` as it is (free pelvis, crouched on both feet);
* ``gait10dof``: ``data/gait10dof18musc/gait10dof18musc.osim`` with the three pelvis coordinates
  locked, right hip flexed, knee flexed and swung into extension (so it leaves its range at once);
* ``gait2392``: ``data/gait2392/subject01_simbody.osim`` with the six pelvis coordinates locked,
  the same swing of the right leg.

Every muscle's activation is set to 0.05 and ``Model.equilibrateMuscles`` gives the fiber lengths.
``Manager`` with RungeKuttaMerson at the given accuracy (1e-10 by default) integrates 0.5 s in
1 ms calls of ``Manager.integrate``; after each call the state is copied and recorded: every state
variable by name, ``getUDot`` after ``realizeAcceleration``, every state variable's derivative
(``getStateVariableDerivativeValue``), every HuntCrossleyForce's ``getRecordValues`` and every
CoordinateLimitForce's ``calcLimitForce``, and each muscle's tendon force.

Writes ``tests/reference/data/forward_free_<case>.npz`` (float32 where a test needs no more, float64
for the states and accelerations) and a README section.
"""
from __future__ import annotations

import sys
import time

import numpy as np
import opensim as osim
from make_kinematics import DATA, OUT, append_readme, opensim_version

T1, DT = 0.5, 1e-3
ACTIVATION = 0.05
CASES = {
    "jumper": dict(model=DATA / "jumper" / "DynamicJumperModel.osim", lock=(), pose={}, speed={}),
    "gait10dof": dict(model=DATA / "gait10dof18musc" / "gait10dof18musc.osim",
                      lock=("pelvis_tilt", "pelvis_tx", "pelvis_ty"),
                      pose={"hip_flexion_r": 0.6, "knee_angle_r": -0.8, "ankle_angle_r": 0.1,
                            "hip_flexion_l": -0.2, "knee_angle_l": -0.3},
                      speed={"knee_angle_r": 14.0, "hip_flexion_r": -2.0}),
    "gait2392": dict(model=DATA / "gait2392" / "subject01_simbody.osim",
                     lock=("pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz"),
                     pose={"hip_flexion_r": 0.6, "knee_angle_r": -0.8, "ankle_angle_r": 0.1,
                           "hip_flexion_l": -0.2, "knee_angle_l": -0.3},
                     speed={"knee_angle_r": 14.0, "hip_flexion_r": -2.0}),
}


def initial_state(case: dict):
    model = osim.Model(str(case["model"]))
    cs = model.getCoordinateSet()
    for name in case["lock"]:
        cs.get(name).setDefaultLocked(True)
    for name, value in case["pose"].items():
        cs.get(name).setDefaultValue(value)
    for name, value in case["speed"].items():
        cs.get(name).setDefaultSpeedValue(value)
    state = model.initSystem()
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        muscles.get(i).setActivation(state, ACTIVATION)
    model.equilibrateMuscles(state)
    return model, state


def names_of(array) -> list[str]:
    return [array.get(i) for i in range(array.getSize())]


class Recorder:
    """Everything the tests compare, at one state."""

    def __init__(self, model):
        self.model = model
        self.svn = names_of(model.getStateVariableNames())
        fs = model.getForceSet()
        self.contacts = [osim.HuntCrossleyForce.safeDownCast(fs.get(i)) for i in range(fs.getSize())
                         if fs.get(i).getConcreteClassName() == "HuntCrossleyForce"]
        self.limits = [osim.CoordinateLimitForce.safeDownCast(fs.get(i)) for i in range(fs.getSize())
                       if fs.get(i).getConcreteClassName() == "CoordinateLimitForce"]
        self.muscles = model.getMuscles()
        self.rows = {k: [] for k in ("time", "states", "derivatives", "udot", "contact", "limit", "tendon_force")}

    def labels(self) -> dict:
        contact = [f"{c.getName()}.{lab}" for c in self.contacts for lab in names_of(c.getRecordLabels())]
        return dict(state_names=np.array(self.svn), contact_labels=np.array(contact),
                    limit_names=np.array([f.getName() for f in self.limits]),
                    muscle_names=np.array([self.muscles.get(i).getName() for i in range(self.muscles.getSize())]))

    def record(self, state) -> None:
        s = osim.State(state)
        m = self.model
        m.realizeAcceleration(s)
        self.rows["time"].append(s.getTime())
        self.rows["states"].append([m.getStateVariableValue(s, n) for n in self.svn])
        self.rows["derivatives"].append([m.getStateVariableDerivativeValue(s, n) for n in self.svn])
        self.rows["udot"].append(s.getUDot().to_numpy().copy())
        rec = []
        for c in self.contacts:
            values = c.getRecordValues(s)
            rec += [values.get(i) for i in range(values.getSize())]
        self.rows["contact"].append(rec)
        self.rows["limit"].append([f.calcLimitForce(s) for f in self.limits])
        self.rows["tendon_force"].append([self.muscles.get(i).getTendonForce(s) for i in range(self.muscles.getSize())])


def run(name: str, accuracy: float) -> dict:
    case = CASES[name]
    model, state = initial_state(case)
    rec = Recorder(model)
    rec.record(state)
    manager = osim.Manager(model)
    manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
    manager.setIntegratorAccuracy(accuracy)
    manager.setIntegratorMaximumStepSize(DT)
    state.setTime(0.0)
    manager.initialize(state)
    n = int(round(T1 / DT))
    tic = time.perf_counter()
    wall_integrate = 0.0
    for k in range(1, n + 1):
        t0 = time.perf_counter()
        st = manager.integrate(k * DT)
        wall_integrate += time.perf_counter() - t0
        rec.record(st)
        if k % 50 == 0:
            print(f"{name}: t = {k * DT:.3f} s after {time.perf_counter() - tic:.0f} s", flush=True)
    out = {k: np.asarray(v, dtype=float) for k, v in rec.rows.items()}
    out.update(rec.labels())
    out.update(accuracy=accuracy, wall_time=wall_integrate, locked=np.array(case["lock"], dtype=str), pose_names=np.array(list(case["pose"]), dtype=str),
               pose_values=np.array(list(case["pose"].values()), dtype=float),
               speed_names=np.array(list(case["speed"]), dtype=str),
               speed_values=np.array(list(case["speed"].values()), dtype=float))
    for key in ("contact", "limit", "tendon_force"):
        out[key] = out[key].astype(np.float32) if key == "tendon_force" else out[key]
    suffix = "" if accuracy == 1e-10 else f"_acc{accuracy:.0e}"
    np.savez_compressed(OUT / f"forward_free_{name}{suffix}.npz", **out)
    print(f"{name}: accuracy {accuracy:g}, {wall_integrate:.1f} s of Manager.integrate", flush=True)
    return out


def write_readme() -> None:
    """The README section, from every forward_free_*.npz present (cases run separately)."""
    lines = []
    for path in sorted(OUT.glob("forward_free_*.npz")):
        with np.load(path) as ref:
            lines.append(f"- `{path.name}`: accuracy {float(ref['accuracy']):g}, Manager.integrate wall time "
                         f"{float(ref['wall_time']):.0f} s (niced, on a loaded 2-core machine)")
    body = f"""
Tool: OpenSim {opensim_version()} `Manager` (Python bindings). Script: `tests/reference/make_forward_free.py`
(`/work/osimvenv/bin/python tests/reference/make_forward_free.py [case ...] [--accuracy=A]`).

Cases: `jumper` (data/jumper/DynamicJumperModel.osim as it is: free pelvis, crouched on both feet, two
HuntCrossleyForces, couplers, three CoordinateLimitForces), `gait10dof`
(data/gait10dof18musc/gait10dof18musc.osim, pelvis locked, right knee swung into extension at 14 rad/s
from -0.8 rad so it leaves its range [-2.09, 0.17] rad), `gait2392` (data/gait2392/subject01_simbody.osim,
pelvis locked, the same swing). Every muscle's activation 0.05, no controller (zero excitation),
`Model.equilibrateMuscles`. RungeKuttaMerson at the accuracy named in the file (1e-10 unless the name
says otherwise), maximum step 1 ms, 0.5 s integrated in 1 ms `Manager.integrate` calls; after each: every
state variable (`state_names`, `states`), their derivatives (`derivatives`), `getUDot` after
`realizeAcceleration` (`udot`, mobility order), HuntCrossleyForce `getRecordValues` (`contact`,
`contact_labels`: per geometry, the total force and torque on its body), `CoordinateLimitForce.calcLimitForce`
(`limit`), tendon forces (`tendon_force`, float32). Row 0 is the initial state.
{chr(10).join(lines)}
"""
    append_readme("Forward simulations, free and hanging (make_forward_free.py)", body)


def main() -> None:
    args = [a for a in sys.argv[1:] if not a.startswith("--")]
    accuracy = 1e-10
    for a in sys.argv[1:]:
        if a.startswith("--accuracy="):
            accuracy = float(a.split("=", 1)[1])
    if "--readme-only" not in sys.argv:
        for name in args or list(CASES):
            run(name, accuracy)
    write_readme()


if __name__ == "__main__":
    main()
