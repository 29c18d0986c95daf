"""Reference static optimization from OpenSim 4.6 (AnalyzeTool + StaticOptimization) of the
OpenCap drop jumps DJ1 and DJ2 (LaiArnold model with wrapping cylinders), issue #10.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_static_optimization_dropjump.py

Reads tests/reference/data/so_laiarnold_dropjump_actuators.xml (residuals and reserves,
committed) and writes so_laiarnold_DJ{1,2}_activation.sto, setup_so_laiarnold_DJ{1,2}.xml and a
README section.
"""
from __future__ import annotations

import statistics
import sys

import numpy as np

from make_kinematics import DATA, OUT, REPO, append_readme, opensim_version, read_mot
from make_static_optimization import (ACTIVATION_EXPONENT, CONVERGENCE, LOWPASS_HZ, MAX_ITER, run_so,
                                      so_setup)

TRIALS = {"DJ1": (1.19, 2.29), "DJ2": (0.99, 2.08)}  # the whole IK files (as setup_id_laiarnold_DJ*.xml)
REPEATS = 2
MODEL = DATA / "opencap-dropjump" / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim"
ACTUATORS = OUT / "so_laiarnold_dropjump_actuators.xml"


def main() -> None:
    lines = []
    for trial, (t0, t1) in TRIALS.items():
        name = f"laiarnold_{trial}"
        coords = DATA / "opencap-dropjump" / f"{trial}_ik.mot"
        loads = OUT / f"{trial}_external_loads.xml"
        r = run_so(name, lambda tmp: so_setup(tmp, name, MODEL, coords, loads, [ACTUATORS], t0, t1), REPEATS)
        cols, act, _ = read_mot(OUT / f"so_{name}_activation.sto")
        assert np.all(np.isfinite(act))
        isact = [c.startswith(("reserve_", "residual_", "lumbar_", "shoulder_", "elbow_", "pro_sup_")) for c in cols]
        mus = [i for i, f in enumerate(isact) if not f]
        acts = [i for i, f in enumerate(isact) if f]
        a, u = act[:, 1:][:, mus], act[:, 1:][:, acts]
        sat = sorted(set(cols[mus[j]] for j in np.where(a >= 0.999)[1]))
        msgs = r["messages"]
        print(f"{name}: activation {act.shape}; muscles {len(mus)}, actuators {len(acts)}; "
              f"a in [{a.min():.4f}, {a.max():.4f}]; |u| max {np.abs(u).max():.3f}; saturated {sat}; "
              f"messages {len(msgs)} {msgs[:3]}")
        lines.append(
            f"- {trial}: time {t0}–{t1} s ({act.shape[0]} frames), coordinates_file "
            f"`{coords.relative_to(REPO)}`, external_loads_file `{loads.relative_to(REPO)}`; "
            f"{len(mus)} muscle activations then {len(acts)} actuator controls; activations in "
            f"[{a.min():.4f}, {a.max():.4f}], largest |control| {np.abs(u).max():.3f}; muscles reaching ≥ 0.999: "
            f"{', '.join(sat) if sat else 'none'}; OpenSim log lines (warn) mentioning failure/warnings: {len(msgs)}"
            f"{(' (first: `' + msgs[0][:160] + '`)') if msgs else ''}; wall time of `tool.run()` median "
            f"{statistics.median(r['walls']):.2f} s of {REPEATS} ({', '.join(f'{w:.2f}' for w in r['walls'])}), "
            f"`AnalyzeTool(setup)` construction {statistics.median(r['loads']):.2f} s.")
    body = f"""
Tool: OpenSim {opensim_version()} AnalyzeTool with a StaticOptimization analysis (Python
bindings). Script: `tests/reference/make_static_optimization_dropjump.py` (setup built by
`so_setup` in make_static_optimization.py). No randomness. Issue #10.

Files: `so_laiarnold_DJ1_activation.sto`, `so_laiarnold_DJ2_activation.sto` (80 muscle
activations, then the controls = force / optimal_force of the 13 model CoordinateActuators and
the 20 appended ones), `setup_so_laiarnold_DJ1.xml`, `setup_so_laiarnold_DJ2.xml` (exact setups;
absolute paths of the machine that ran them), `so_laiarnold_dropjump_actuators.xml` (input,
written for this reference).

Settings: model `{MODEL.relative_to(REPO)}` (80 Millard2012EquilibriumMuscle, 88 wrap cylinders;
knee_angle_*_beta coupled to knee_angle_* by CoordinateCouplerConstraints; 13 CoordinateActuators
of 10 N m on lumbar and arm coordinates in the model), force_set_files
`{ACTUATORS.relative_to(REPO)}` appended (replace_force_set = false): residuals `residual_pelvis_*`
(100 N or N m) on the six pelvis coordinates and reserves `reserve_*` (10 N m) on the 14 leg
coordinates (hip ×3, knee, ankle, subtalar, mtp per side), controls unbounded: the pelvis
residuals take the dynamic inconsistency (muscles are internal and give no pelvis generalized
force), the reserves let every frame of the landing solve while costing as much as an
activation per 10 N m. lowpass_cutoff_frequency_for_coordinates = {LOWPASS_HZ:g} Hz,
solve_for_equilibrium_for_auxiliary_states = false. StaticOptimization: step_interval = 1,
use_model_force_set = true, activation_exponent = {ACTIVATION_EXPONENT:g}, use_muscle_physiology =
true, optimizer_convergence_criterion = {CONVERGENCE:g}, optimizer_max_iterations = {MAX_ITER}.
Machine shared with other jobs, 1 core.

Notes on the inputs that matter for a comparison: the IK files' `knee_angle_*_beta` columns hold
the knee angle in radians although the header says inDegrees=yes; AnalyzeTool's per-frame
assembly replaces them by `knee_angle_*` through the coupler (its Kinematics analysis reports
q_beta = q_knee), so only the coupled value matters. After the 6 Hz filter `arm_flex_r/l` and
`arm_rot_r/l` leave their clamped ±180° range in DJ1 (about 1.32–1.41 s and 1.68–1.77 s) and
`knee_angle_l` dips below 0 in DJ2 (1.20–1.21 s); the assembly clamps these values (speeds
untouched), which changes the lumbar, arm and pelvis equations at those frames. The four
gastrocnemii wrap over two cylinders each; their paths are the ones `wrap_paths_laiarnold.npz`
flags.

{chr(10).join(lines)}
"""
    append_readme("Static optimization, OpenCap drop jumps (make_static_optimization_dropjump.py)", body)


if __name__ == "__main__":
    sys.exit(main())
