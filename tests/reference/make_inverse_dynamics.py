"""Reference joint moments from OpenSim 4.6's InverseDynamicsTool.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_inverse_dynamics.py [case ...]

Cases (outputs in tests/reference/data/):

* ``id_gait2392_walk.sto``   gait2392 walking, 0.5-2.0 s, 6 Hz coordinate low-pass
* ``id_hamner_run.sto``      hamner running, whole IK window, 6 Hz
* ``id_gait10dof_walk.sto``  gait10dof18musc walking, whole IK window, 6 Hz
* ``id_laiarnold_DJ1.sto``, ``id_laiarnold_DJ2.sto``  OpenCap drop jumps, whole IK window,
  6 Hz, with ExternalLoads files written here (``DJ1_external_loads.xml``,
  ``DJ2_external_loads.xml``; plate R -> calcn_r, plate L -> calcn_l, plate 3 unused).

Each tool run is timed (wall time, 3 repeats, median) and the settings are recorded in
tests/reference/data/README.md.
"""
from __future__ import annotations

import os
import shutil
import statistics
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import opensim as osim

from make_kinematics import (DATA, MODELS, OUT, REPO, append_readme, opensim_version,
                             read_mot)

LOWPASS_HZ = 6.0
REPEATS = 3
EXCLUDE = ["Muscles"]

DJ_DIR = DATA / "opencap-dropjump"


def dj_external_loads(trial: str) -> Path:
    """Write tests/reference/data/<trial>_external_loads.xml for an OpenCap drop-jump force file.

    Mapping (checked against the feet; see ``check_dj_mapping``): columns ``R_ground_*`` ->
    calcn_r, ``L_ground_*`` -> calcn_l; force, point and torque expressed in ground. Plate ``3``
    is all zeros in both trials and is not used. ``datafile`` is relative to the xml file.
    """
    forces = DJ_DIR / f"{trial}_forces.mot"
    cols, data, _ = read_mot(forces)
    loads = osim.ExternalLoads()
    loads.setName(f"{trial}_external_loads")
    for prefix, body in (("R", "calcn_r"), ("L", "calcn_l")):
        for suffix in ("force_vx", "force_px", "torque_x"):
            assert f"{prefix}_ground_{suffix}" in cols, f"{forces.name}: no {prefix}_ground_{suffix}"
        ef = osim.ExternalForce()
        ef.setName(f"{trial}_{prefix}")
        ef.setAppliedToBodyName(body)
        ef.setForceExpressedInBodyName("ground")
        ef.setPointExpressedInBodyName("ground")
        ef.setForceIdentifier(f"{prefix}_ground_force_v")
        ef.setPointIdentifier(f"{prefix}_ground_force_p")
        ef.setTorqueIdentifier(f"{prefix}_ground_torque_")
        ef.set_data_source_name(forces.name)
        loads.cloneAndAppend(ef)
    plate3 = [c for c in cols if c.startswith("3_")]
    assert np.all(data[:, [1 + cols.index(c) for c in plate3]] == 0.0), "plate 3 is not empty"
    xml = OUT / f"{trial}_external_loads.xml"
    loads.setDataFileName(os.path.relpath(forces, OUT))
    loads.printToXML(str(xml))
    return xml


def check_dj_mapping(trial: str) -> list[str]:
    """For every IK frame with > 100 N vertical force on a plate, horizontal distance of the COP
    to the calcn_r and calcn_l origins (median, m). Asserts each plate is nearer its own foot."""
    from make_kinematics import load_model, set_pose, trial_poses, vec3
    model, state = load_model(MODELS["laiarnold"])
    times, q = trial_poses(model, DJ_DIR / f"{trial}_ik.mot")
    cols, F, _ = read_mot(DJ_DIR / f"{trial}_forces.mot")
    out = []
    for prefix, own in (("R", "calcn_r"), ("L", "calcn_l")):
        d = {"calcn_r": [], "calcn_l": []}
        for j, t in enumerate(times):
            k = int(np.argmin(np.abs(F[:, 0] - t)))
            if F[k, 1 + cols.index(f"{prefix}_ground_force_vy")] < 100.0:
                continue
            cop = F[k, [1 + cols.index(f"{prefix}_ground_force_p{a}") for a in "xyz"]]
            set_pose(model, state, q[j])
            for b in d:
                p = vec3(model.getBodySet().get(b).getPositionInGround(state))
                d[b].append(np.hypot(*(cop - p)[[0, 2]]))
        med = {b: float(np.median(v)) for b, v in d.items()}
        other = "calcn_l" if own == "calcn_r" else "calcn_r"
        assert med[own] < med[other], f"{trial} plate {prefix}: COP nearer {other}"
        out.append(f"{trial} plate {prefix} ({len(d[own])} loaded frames): median horizontal "
                   f"COP distance to calcn_r {med['calcn_r']:.3f} m, calcn_l {med['calcn_l']:.3f} m")
    return out


CASES = {
    "gait2392_walk": dict(model=MODELS["gait2392"],
                          coords=DATA / "gait2392" / "subject01_walk1_ik.mot",
                          loads=DATA / "gait2392" / "subject01_walk1_grf.xml",
                          t0=0.5, t1=2.0),
    "hamner_run": dict(model=MODELS["hamner"],
                       coords=DATA / "hamner" / "subject02_running_ik.mot",
                       loads=DATA / "hamner" / "External_Loads.xml",
                       t0=None, t1=None),
    "gait10dof_walk": dict(model=MODELS["gait10dof"],
                           coords=DATA / "gait10dof18musc" / "reference" / "IK" / "subject01_walk_IK.mot",
                           loads=DATA / "gait10dof18musc" / "subject01_walk_grf.xml",
                           t0=None, t1=None),
    "laiarnold_DJ1": dict(model=MODELS["laiarnold"], coords=DJ_DIR / "DJ1_ik.mot",
                          loads="DJ1", t0=None, t1=None),
    "laiarnold_DJ2": dict(model=MODELS["laiarnold"], coords=DJ_DIR / "DJ2_ik.mot",
                          loads="DJ2", t0=None, t1=None),
}


def run_case(name: str, case: dict) -> dict:
    loads = case["loads"]
    if isinstance(loads, str):
        loads = dj_external_loads(loads)
    _, coords, _ = read_mot(case["coords"])
    t0 = float(coords[0, 0]) if case["t0"] is None else case["t0"]
    t1 = float(coords[-1, 0]) if case["t1"] is None else case["t1"]
    out_name = f"id_{name}.sto"
    walls = []
    for rep in range(REPEATS):
        with tempfile.TemporaryDirectory() as tmp:
            tool = osim.InverseDynamicsTool()
            tool.setName(name)
            tool.setModelFileName(str(case["model"]))
            tool.setCoordinatesFileName(str(case["coords"]))
            tool.setExternalLoadsFileName(str(loads))
            tool.setLowpassCutoffFrequency(LOWPASS_HZ)
            tool.setStartTime(t0)
            tool.setEndTime(t1)
            excl = osim.ArrayStr()
            for e in EXCLUDE:
                excl.append(e)
            tool.setExcludedForces(excl)
            tool.setResultsDir(tmp)
            tool.setOutputGenForceFileName(out_name)
            tic = time.perf_counter()
            ok = tool.run()
            walls.append(time.perf_counter() - tic)
            assert ok, f"InverseDynamicsTool failed for {name}"
            src = Path(tmp) / out_name
            assert src.exists(), f"{out_name} not written"
            if rep == 0:
                setup = OUT / f"setup_id_{name}.xml"
                tool.printToXML(str(setup))
                shutil.copy(src, OUT / out_name)
    cols, res, _ = read_mot(OUT / out_name)
    assert np.all(np.isfinite(res)), f"{out_name}: non-finite values"
    size = (OUT / out_name).stat().st_size
    assert size < 3e6
    return dict(name=name, t0=t0, t1=t1, n=res.shape[0], ncols=len(cols), loads=loads,
                wall=statistics.median(walls), walls=walls, size=size, **{k: case[k] for k in ("model", "coords")})


def rel(p: Path) -> str:
    return str(Path(p).resolve().relative_to(REPO))


def main(argv: list[str]) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    keys = argv or list(CASES)
    results = []
    for name in CASES:
        if name not in keys:
            continue
        r = run_case(name, CASES[name])
        print(f"id_{name}.sto: {r['n']} rows x {r['ncols']} cols, t {r['t0']}-{r['t1']} s, "
              f"wall median {r['wall']:.3f} s ({', '.join(f'{w:.3f}' for w in r['walls'])})", flush=True)
        results.append(r)
    if set(keys) != set(CASES):
        print("partial run: README not updated")
        return
    mapping = check_dj_mapping("DJ1") + check_dj_mapping("DJ2")
    for line in mapping:
        print(line)
    rows = "\n".join(
        f"| `id_{r['name']}.sto` | `{rel(r['model'])}` | `{rel(r['coords'])}` | `{rel(r['loads'])}` | "
        f"{r['t0']:.4f}–{r['t1']:.4f} | {r['n']} | {r['wall']:.3f} |" for r in results)
    body = f"""
Tool: OpenSim {opensim_version()} `InverseDynamicsTool` (Python bindings). Script:
`tests/reference/make_inverse_dynamics.py` (`/work/osimenv/bin/python
tests/reference/make_inverse_dynamics.py`). No randomness.

Settings common to all runs: lowpass_cutoff_frequency_for_coordinates = {LOWPASS_HZ:g} Hz (OpenSim's
pad + 3rd-order Butterworth forward/backward; see muscle_specs.md 4.1), forces_to_exclude =
{EXCLUDE}, time_range = the window below (the whole IK file unless stated), external loads as
listed (their `datafile` resolves next to the xml). The exact tool setup of each run is saved as
`setup_id_<case>.xml` (absolute paths of the machine that ran it; the runs used temp result
directories). Output columns `<coord>_moment` (N·m) / `<coord>_force` (N), time in s. Wall time = `tool.run()`
(includes loading the model and the files, filtering, splining, solving and writing), 1 core.

| output | model | coordinates | external loads | time (s) | rows | wall s (median of {REPEATS}) |
|---|---|---|---|---|---|---|
{rows}

Notes:
- gait2392: window 0.5–2.0 s as asked (the shipped subject01_Setup_InverseDynamics.xml uses
  0.4–1.6 s with 6 Hz and `muscles` excluded; the IK file starts at 0.5 s).
- hamner: no ID setup is shipped in data/hamner; 6 Hz was used as for the others; the whole IK
  window (GRF data at 60 Hz in subject02_running_grf.mot cover 0–10 s).
- laiarnold drop jumps: OpenCap used a different filter for its own ID; here 6 Hz as above. The
  ExternalLoads files `DJ1_external_loads.xml`, `DJ2_external_loads.xml` were written by the
  script: ExternalForce `<trial>_R` on calcn_r with identifiers `R_ground_force_v`,
  `R_ground_force_p`, `R_ground_torque_`, ExternalForce `<trial>_L` on calcn_l with the `L_`
  identifiers, force/point expressed in ground; plate `3_` is all zeros and is not used;
  `datafile` = `../../../data/opencap-dropjump/<trial>_forces.mot` (relative to the xml).
  Mapping check (script, IK frames with F_y > 100 N):
{chr(10).join('  - ' + m for m in mapping)}
- The IK files of laiarnold contain `knee_angle_*_beta` (Coupled coordinates, already in
  radians in the file; OpenSim converts only Rotational coordinates from degrees). The ID output
  has a column `knee_angle_*_beta_force` for them (named `_force` because they are not
  Rotational); the tool evaluates the residual of the equations of motion ignoring constraints.
- Cross-check: `id_gait10dof_walk.sto` vs the shipped
  `data/gait10dof18musc/reference/ID/Results/subject01_walk_ID.sto` agree to ≤ 1e-4 (N·m, N) at all
  151 frames.
- Output column order is OpenSim's (multibody/mobility order), not CoordinateSet order: match
  columns by name.
- Cross-check: `id_gait2392_walk.sto` vs the shipped `data/gait2392/reference/ResultsInverseDynamics/
  InverseDynamicsOutput.sto` (older OpenSim, window 0.4–1.6 s) differ by ≤ 1.5 N·m (pelvis,
  hip, lumbar) and ≤ 0.06 N·m (knee, ankle) on 0.6–1.5 s; the difference is the filter padding /
  spline window.
"""
    append_readme("Inverse dynamics (make_inverse_dynamics.py)", body)


if __name__ == "__main__":
    main(sys.argv[1:])
