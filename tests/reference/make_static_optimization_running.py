"""Reference static optimization from OpenSim 4.6 (AnalyzeTool + StaticOptimization) of the
Hamner running trial (subject02, one right stride), issue #6.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_static_optimization_running.py

Reads tests/reference/data/so_hamner_run_actuators.xml (residuals and reserves, committed) and
writes so_hamner_run_activation.sto, setup_so_hamner_run.xml and a README section.
"""
from __future__ import annotations

import statistics
import sys

import numpy as np

from make_kinematics import DATA, OUT, REPO, append_readme, opensim_version, read_mot
from make_static_optimization import (ACTIVATION_EXPONENT, CONVERGENCE, LOWPASS_HZ, MAX_ITER, run_so,
                                      so_setup)

NAME = "hamner_run"
T0, T1 = 1.1, 1.7667  # right heel strike to the next (vertical GRF > 20 N), 41 IK frames at 60 Hz
REPEATS = 3
MODEL = DATA / "hamner" / "subject02_scaled.osim"
COORDS = DATA / "hamner" / "subject02_running_ik.mot"
LOADS = DATA / "hamner" / "External_Loads.xml"
ACTUATORS = OUT / "so_hamner_run_actuators.xml"


def main() -> None:
    r = run_so(NAME, lambda tmp: so_setup(tmp, NAME, MODEL, COORDS, LOADS, [ACTUATORS], T0, T1), REPEATS)
    cols, act, _ = read_mot(OUT / f"so_{NAME}_activation.sto")
    assert np.all(np.isfinite(act))
    mus = [i for i, c in enumerate(cols) if not c.startswith(("reserve_", "residual_"))]
    acts = [i for i, c in enumerate(cols) if c.startswith(("reserve_", "residual_"))]
    a, u = act[:, 1:][:, mus], act[:, 1:][:, acts]
    sat = sorted(set(cols[mus[j]] for j in np.where(a >= 0.999)[1]))
    walls, msgs = r["walls"], r["messages"]
    print(f"activation {act.shape}; muscles {len(mus)}, actuators {len(acts)}; a in [{a.min():.4f}, {a.max():.4f}];"
          f" |u| max {np.abs(u).max():.3f}; saturated {sat}; messages {len(msgs)} {msgs[:3]}")
    body = f"""
Tool: OpenSim {opensim_version()} AnalyzeTool with a StaticOptimization analysis (Python
bindings). Script: `tests/reference/make_static_optimization_running.py` (setup built by
`so_setup` in make_static_optimization.py). No randomness. Issue #6.

Files: `so_{NAME}_activation.sto` ({act.shape[0]} rows; {len(mus)} muscle activations, then the
controls (force / optimal_force) of the {len(acts)} actuators), `setup_so_{NAME}.xml` (exact setup; absolute
paths of the machine that ran it), `so_{NAME}_actuators.xml` (input, written by hand for this
reference).

Settings: model `{MODEL.relative_to(REPO)}` (92 Thelen2003Muscle, 37 coordinates of which 8 locked:
subtalar, mtp, wrists), force_set_files `{ACTUATORS.relative_to(REPO)}` appended (replace_force_set =
false), external_loads_file `{LOADS.relative_to(REPO)}`, coordinates_file `{COORDS.relative_to(REPO)}`,
lowpass_cutoff_frequency_for_coordinates = {LOWPASS_HZ:g} Hz, time {T0}–{T1} s (one right stride:
right heel strike at 1.100 s to the next at 1.767 s, from the vertical GRF),
solve_for_equilibrium_for_auxiliary_states = false. StaticOptimization: step_interval = 1,
use_model_force_set = true, activation_exponent = {ACTIVATION_EXPONENT:g}, use_muscle_physiology = true,
optimizer_convergence_criterion = {CONVERGENCE:g}, optimizer_max_iterations = {MAX_ITER}.

Actuators (why): CoordinateActuators with unbounded controls. Residuals `residual_pelvis_*` on the
six pelvis coordinates, optimal force 100 (N or N m): muscles are internal forces and produce no
generalized force on the pelvis (root) coordinates, so these only absorb the dynamic
inconsistency of the unadjusted (no RRA) kinematics and GRF, and are fully determined by the
equations. Reserves `reserve_*` (10 N m) on every other unlocked coordinate: the arms have no
muscles, so their reserves carry the arm dynamics; on the leg and lumbar coordinates 10 N m keeps
reserves costly (control² like an activation² for every 10 N m) so the muscles do the work.

Result summary: muscle activations in [{a.min():.4f}, {a.max():.4f}]; largest |control|
{np.abs(u).max():.3f}; muscles reaching ≥ 0.999: {', '.join(sat) if sat else 'none'}. OpenSim log lines
(level warn, first run) mentioning failure/warnings: {len(msgs)}{(' (first: `' + msgs[0][:160] + '`)') if msgs else ''}.

Wall time of `tool.run()` (model loading excluded): median {statistics.median(walls):.2f} s of
{REPEATS} ({', '.join(f'{w:.2f}' for w in walls)}), 1 core (machine shared with other jobs);
`AnalyzeTool(setup)` construction: median {statistics.median(r['loads']):.2f} s.
"""
    append_readme("Static optimization, Hamner run (make_static_optimization_running.py)", body)


if __name__ == "__main__":
    sys.exit(main())
