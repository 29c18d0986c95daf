"""Reference moment arms with coupler constraints from OpenSim 4.6: MuscleAnalysis output,
``computeMomentArm`` and OpenSim's own central-difference -dL/dq along the constraints.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimvenv/bin/python tests/reference/make_muscle_analysis.py [model ...]

Writes ``tests/reference/data/muscle_analysis_<model>.npz`` for

* ``laiarnold`` (couplers ``knee_angle_*_beta``): the 50 random poses and the DJ1 frames of
  ``muscle_paths_laiarnold.npz`` (same q);
* ``ja1`` (``data/c3d-sprinter/JA1_optimized.osim``, not used in development): 20 random poses
  (independent coordinates uniform in their ranges, dependent ones from the constraint) and every
  10th frame of ``JA1Gait35_ik.mot``.

For each pose: every muscle's ``computeMomentArm`` about every coordinate; a MuscleAnalysis
(``MuscleAnalysis.step`` at each pose, moment arms for ``all`` coordinates, written by its own
``printResults``), read back file by file (``MomentArm_<coord>.sto``, columns in muscle order);
and ``-dL/dq`` by central differences of ``getLength`` (h = 1e-5 rad/m) about every independent
coordinate with the dependent coordinates following through the coupler function
(``dl_dq_fd``, NaN for dependent coordinates).
"""
from __future__ import annotations

import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import opensim as osim

from make_kinematics import (DATA, OUT, append_readme, apply_couplers, coordinate_names, couplers,
                             opensim_version, random_poses, set_pose, trial_poses)

FD_STEP = 1e-5
MODELS = {
    "laiarnold": DATA / "opencap-dropjump" / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim",
    "ja1": DATA / "c3d-sprinter" / "JA1_optimized.osim",
}
SEED_JA1 = 20261223


def poses(key: str, model):
    if key == "laiarnold":
        ref = np.load(OUT / "muscle_paths_laiarnold.npz")
        return ref["q"].copy(), ref["is_trial_frame"].copy()
    rng = np.random.default_rng(SEED_JA1)
    q_rand = random_poses(model, rng, 20)
    _, q_trial = trial_poses(model, DATA / "c3d-sprinter" / "JA1Gait35_ik.mot", every=10)
    q = np.vstack([q_rand, q_trial])
    trial = np.zeros(q.shape[0], dtype=bool)
    trial[20:] = True
    return q, trial


def lengths_at(model, state, q):
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        cs.get(i).setValue(state, float(q[i]), False)
    model.realizePosition(state)
    ms = model.getMuscles()
    return np.array([ms.get(m).getLength(state) for m in range(ms.getSize())])


def run(key: str):
    model = osim.Model(str(MODELS[key]))
    ma = osim.MuscleAnalysis()
    ma.setName("MuscleAnalysis")
    ma.setComputeMoments(True)  # (the moment-arm files are written only with it)
    ma.setStepInterval(1)
    all_coords = osim.ArrayStr()
    all_coords.append("all")
    ma.setCoordinates(all_coords)
    model.addAnalysis(ma)
    state = model.initSystem()
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        if cs.get(i).getLocked(state):
            cs.get(i).setLocked(state, False)
    names = coordinate_names(model)
    muscles = model.getMuscles()
    nm, nc = muscles.getSize(), len(names)
    mnames = [muscles.get(m).getName() for m in range(nm)]
    q, is_trial = poses(key, model)
    n = q.shape[0]
    deps = {cp["dep"] for cp in couplers(model)}
    independent = np.array([nm_ not in deps for nm_ in names])
    cma = np.empty((n, nm, nc))
    fd = np.full((n, nm, nc), np.nan)
    tic = time.perf_counter()
    for k in range(n):
        set_pose(model, state, q[k])
        for m in range(nm):
            mus = muscles.get(m)
            for c in range(nc):
                cma[k, m, c] = mus.computeMomentArm(state, cs.get(c))
    t_cma = time.perf_counter() - tic
    for k in range(n):
        for c in np.flatnonzero(independent):
            qp, qm = q[k].copy(), q[k].copy()
            qp[c] += FD_STEP
            qm[c] -= FD_STEP
            two = np.vstack([qp, qm])
            apply_couplers(model, names, two)
            fd[k, :, c] = -(lengths_at(model, state, two[0]) - lengths_at(model, state, two[1])) / (2 * FD_STEP)
    # MuscleAnalysis at each pose, written by OpenSim itself
    ma_out = np.empty((n, nm, nc))
    with tempfile.TemporaryDirectory() as tmp:
        for k in range(n):
            state.setTime(0.01 * k)
            set_pose(model, state, q[k])
            model.realizeDynamics(state)
            if k == 0:
                ma.begin(state)
            ma.step(state, k)
        ma.printResults(key, tmp)
        written = sorted(p.name for p in Path(tmp).glob(f"{key}_MuscleAnalysis_MomentArm_*.sto"))
        for c, cname in enumerate(names):
            path = Path(tmp) / f"{key}_MuscleAnalysis_MomentArm_{cname}.sto"
            if not path.is_file():
                ma_out[:, :, c] = np.nan
                continue
            table = osim.TimeSeriesTable(str(path))
            labels = list(table.getColumnLabels())
            assert labels == mnames, (path.name, labels[:3])
            ma_out[:, :, c] = table.getMatrix().to_numpy()[-n:]
            times = np.array(table.getIndependentColumn())[-n:]
            assert np.allclose(times, 0.01 * np.arange(n)), times[:5]
    arrays = dict(coord_names=np.array(names, dtype=np.str_), muscle_names=np.array(mnames, dtype=np.str_),
                  q=q, is_trial_frame=is_trial, independent=independent, compute_moment_arm=cma,
                  muscle_analysis=ma_out, dl_dq_fd=fd,
                  written=np.array(written, dtype=np.str_))
    path = OUT / f"muscle_analysis_{key}.npz"
    np.savez_compressed(path, **arrays)
    dep_idx = [names.index(d) for d in sorted(deps)]
    same = {d: float(np.nanmax(np.abs(ma_out[:, :, names.index(d)] - cma[:, :, names.index(d)])))
            for d in sorted(deps)}
    print(f"{path.name}: {n} poses, {nm} muscles x {nc} coords, {path.stat().st_size / 1e3:.0f} kB, "
          f"computeMomentArm {t_cma / n * 1e3:.0f} ms/pose; MuscleAnalysis files {len(written)}; "
          f"MuscleAnalysis - computeMomentArm on dependents {same}", flush=True)
    return path, n, nm, nc, sorted(deps), len(written), dep_idx


def main(argv):
    OUT.mkdir(parents=True, exist_ok=True)
    rows = []
    for key in argv or list(MODELS):
        path, n, nm, nc, deps, nfiles, _ = run(key)
        rows.append(f"| `{path.name}` | `{MODELS[key].relative_to(DATA.parent)}` | {n} | {nm} x {nc} | "
                    f"{', '.join(deps) or '-'} | {nfiles} |")
    body = f"""
Tool: OpenSim {opensim_version()} Python bindings. Script: `tests/reference/make_muscle_analysis.py`.
Poses: laiarnold the q of `muscle_paths_laiarnold.npz` (50 random + every 5th DJ1 frame); ja1
20 random (seed {SEED_JA1}) + every 10th frame of `JA1Gait35_ik.mot`; dependent coupler
coordinates from their constraint. Arrays: `compute_moment_arm` (n, nm, nc) =
`muscle.computeMomentArm(state, coord)`; `muscle_analysis` (n, nm, nc) = the
`MomentArm_<coord>.sto` files a MuscleAnalysis (coordinates `all`, `step` at each pose) writes;
`dl_dq_fd` = -(L(q + h e_c) - L(q - h e_c)) / 2h, h = {FD_STEP}, dependent coordinates following
the coupler (NaN columns for dependent coordinates); `independent` (nc,) bool.

| file | model | poses | muscles x coords | coupler dependents | MomentArm files |
|---|---|---|---|---|---|
""" + "\n".join(rows) + "\n"
    append_readme("Moment arms with coupler constraints (make_muscle_analysis.py)", body)


if __name__ == "__main__":
    main(sys.argv[1:])
