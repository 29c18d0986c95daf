"""Reference muscle-tendon lengths, lengthening speeds and moment arms from OpenSim 4.6.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_muscle_paths.py [model ...]

Writes ``tests/reference/data/muscle_paths_<model>.npz`` for gait2392, hamner, gait10dof,
laiarnold and arm26: 50 random poses (independent coordinates uniform in their ranges,
dependent coupler coordinates from the constraint function) followed by every 5th frame of a
trial (where the model has one), random speeds, and per pose
``muscle.getLength``, ``muscle.getLengtheningSpeed`` and ``muscle.computeMomentArm`` for
every muscle × coordinate.
"""
from __future__ import annotations

import sys
import time

import numpy as np
import opensim as osim

from make_kinematics import (DATA, MODELS, OUT, REPO, append_readme, apply_couplers,
                             coordinate_names, couplers, load_model, locked_names,
                             opensim_version, random_poses, set_pose, trial_poses)

SEED = 20240612
N_RANDOM = 50
TRIAL_EVERY = 5
SPEED_SD_ROT = 1.0    # rad/s
SPEED_SD_TRANS = 0.3  # m/s
FD_STEP = 1e-4        # s, central difference of getLength along u (speed_fd)

TRIALS = {
    "gait2392": DATA / "gait2392" / "subject01_walk1_ik.mot",
    "hamner": DATA / "hamner" / "subject02_running_ik.mot",
    "gait10dof": DATA / "gait10dof18musc" / "reference" / "IK" / "subject01_walk_IK.mot",
    "laiarnold": DATA / "opencap-dropjump" / "DJ1_ik.mot",
    "arm26": None,
}


def translational_mask(model) -> np.ndarray:
    """True for coordinates that drive a translation (motion type Translational, or a Coupled
    coordinate that appears in a CustomJoint translation axis, as pelvis_t* in gait2392)."""
    names = coordinate_names(model)
    cs = model.getCoordinateSet()
    trans_coords = set()
    joints = model.getJointSet()
    for j in range(joints.getSize()):
        cj = osim.CustomJoint.safeDownCast(joints.get(j))
        if cj is None:
            continue
        st = cj.getSpatialTransform()
        for a in (3, 4, 5):
            ax = st.getTransformAxis(a)
            cn = ax.getCoordinateNamesInArray()
            for k in range(cn.getSize()):
                trans_coords.add(cn.get(k))
    mask = np.zeros(len(names), dtype=bool)
    for i, n in enumerate(names):
        mt = cs.get(i).getMotionType()
        mask[i] = mt == 2 or (mt == 3 and n in trans_coords)
    return mask


def raw_lengths(model, state, q: np.ndarray) -> np.ndarray:
    """getLength of every muscle at q (set without constraint checks; used for speed_fd)."""
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        cs.get(i).setValue(state, float(q[i]), False)
    model.realizePosition(state)
    muscles = model.getMuscles()
    return np.array([muscles.get(m).getLength(state) for m in range(muscles.getSize())])


def consistency(arrays: dict, dependent: list[str]) -> dict:
    """Counts of (pose, muscle) entries where OpenSim's speed differs from −R·u (dependent
    coupler coordinates excluded from the sum) by more than 1e-6 m/s, and from speed_fd by more
    than 1e-4 m/s, with the muscles concerned."""
    names = list(arrays["coord_names"])
    u = arrays["u"].copy()
    u[:, [names.index(d) for d in dependent]] = 0.0
    ru = -np.einsum("nmc,nc->nm", arrays["moment_arm"], u)
    out = {}
    for label, other, tol in (("R·u", ru, 1e-6), ("fd", arrays["speed_fd"], 1e-4)):
        bad = np.abs(arrays["speed"] - other) > tol
        out[label] = (int(bad.sum()), bad.size,
                      sorted(set(str(arrays["muscle_names"][j]) for j in np.where(bad)[1])),
                      float(np.max(np.abs(arrays["speed"] - other))))
    return out


def model_paths(key: str, seed: int) -> tuple[dict, dict]:
    model, state = load_model(MODELS[key])
    rng = np.random.default_rng(seed)
    names = coordinate_names(model)
    nc = len(names)
    q_rand = random_poses(model, rng, N_RANDOM)
    trial = TRIALS[key]
    if trial is not None:
        times, q_trial = trial_poses(model, trial, every=TRIAL_EVERY)
    else:
        times, q_trial = np.empty(0), np.empty((0, nc))
    q = np.vstack([q_rand, q_trial])
    n = q.shape[0]
    is_trial = np.zeros(n, dtype=bool)
    is_trial[N_RANDOM:] = True
    trial_time = np.full(n, np.nan)
    trial_time[N_RANDOM:] = times
    trans = translational_mask(model)
    u = rng.standard_normal((n, nc)) * np.where(trans, SPEED_SD_TRANS, SPEED_SD_ROT)
    apply_couplers(model, names, q, u)

    muscles = model.getMuscles()
    nm = muscles.getSize()
    cs = model.getCoordinateSet()
    length = np.empty((n, nm))
    speed = np.empty((n, nm))
    moment_arm = np.empty((n, nm, nc))
    speed_fd = np.empty((n, nm))
    t_lv = t_ma = 0.0
    for k in range(n):
        lp = raw_lengths(model, state, q[k] + FD_STEP * u[k])
        lm = raw_lengths(model, state, q[k] - FD_STEP * u[k])
        speed_fd[k] = (lp - lm) / (2 * FD_STEP)
        tic = time.perf_counter()
        set_pose(model, state, q[k], u[k])
        for m in range(nm):
            mus = muscles.get(m)
            length[k, m] = mus.getLength(state)
            speed[k, m] = mus.getLengtheningSpeed(state)
        t_lv += time.perf_counter() - tic
        tic = time.perf_counter()
        for m in range(nm):
            mus = muscles.get(m)
            for c in range(nc):
                moment_arm[k, m, c] = mus.computeMomentArm(state, cs.get(c))
        t_ma += time.perf_counter() - tic
        if k % 20 == 0:
            print(f"  {key} pose {k}/{n}", flush=True)
    for arr, label in ((length, "length"), (speed, "speed"), (moment_arm, "moment_arm")):
        if not np.all(np.isfinite(arr)):
            raise AssertionError(f"{key}: non-finite {label}")
    arrays = dict(
        coord_names=np.array(names, dtype=np.str_),
        muscle_names=np.array([muscles.get(m).getName() for m in range(nm)], dtype=np.str_),
        muscle_types=np.array([muscles.get(m).getConcreteClassName() for m in range(nm)], dtype=np.str_),
        q=q, u=u, is_trial_frame=is_trial, trial_time=trial_time,
        length=length, speed=speed, moment_arm=moment_arm, speed_fd=speed_fd,
        is_translational=trans, seed=np.int64(seed),
    )
    info = dict(n=n, n_trial=int(is_trial.sum()), nm=nm, nc=nc,
                t_lv=t_lv / n, t_ma=t_ma / n, trial=trial,
                locked=locked_names(model), couplers=[c["dep"] for c in couplers(model)])
    info["consistency"] = consistency(arrays, info["couplers"])
    return arrays, info


def main(argv: list[str]) -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    keys = argv or list(TRIALS)
    rows, notes = [], []
    for idx, key in enumerate(TRIALS):
        if key not in keys:
            continue
        seed = SEED + idx
        arrays, info = model_paths(key, seed)
        path = OUT / f"muscle_paths_{key}.npz"
        np.savez_compressed(path, **arrays)
        size = path.stat().st_size
        assert size < 3e6, f"{path.name} is {size} bytes"
        print(f"{path.name}: {info['n']} poses ({info['n_trial']} trial), {info['nm']} muscles x "
              f"{info['nc']} coords, {size/1e3:.0f} kB; per pose: length+speed "
              f"{1e3*info['t_lv']:.1f} ms, moment arms {1e3*info['t_ma']:.0f} ms", flush=True)
        trial = "—" if info["trial"] is None else f"`{info['trial'].relative_to(REPO)}`"
        parts = []
        for label, (nb, na, mus, worst) in info["consistency"].items():
            parts.append(f"speed vs {'−R·u' if label == 'R·u' else 'speed_fd'}: {nb}/{na} entries "
                         f"(max |diff| {worst:.2e} m/s)" + (f" [{', '.join(mus)}]" if mus else ""))
        print("  " + "; ".join(parts), flush=True)
        notes.append(f"- `{path.name}`: " + "; ".join(parts))
        rows.append(f"| `{path.name}` | `{MODELS[key].relative_to(REPO)}` | {seed} | "
                    f"{N_RANDOM} + {info['n_trial']} | {trial} | {info['nm']} × {info['nc']} | "
                    f"{1e3*info['t_lv']:.1f} | {1e3*info['t_ma']:.0f} |")
    body = f"""
Tool: OpenSim {opensim_version()} Python bindings. Script: `tests/reference/make_muscle_paths.py`
(`/work/osimenv/bin/python tests/reference/make_muscle_paths.py [model ...]`).

Poses: first {N_RANDOM} random (`numpy.random.default_rng(seed)`; one
`rng.uniform(range_min, range_max, size=({N_RANDOM}, n_coords))` draw, locked coordinates unlocked
in the state and sampled too), then every {TRIAL_EVERY}th row (rows 0, 5, 10, ...) of the trial
file (degrees → radians only for Rotational coordinates, as OpenSim does; coordinates missing
from the file take their default value). Dependent CoordinateCouplerConstraint coordinates
(laiarnold `knee_angle_*_beta`) are overwritten with `scale_factor·f(independent)` and their
speed with `f'·u_independent`. Speeds `u = rng.standard_normal((n_poses, n_coords))` (same rng,
drawn after the poses) times {SPEED_SD_ROT} rad/s (rotations) or {SPEED_SD_TRANS} m/s
(translations: motion type Translational, or Coupled coordinates used in a CustomJoint
translation axis, i.e. gait2392 `pelvis_t*`). Each pose: `setValue(state, q, False)`,
`setSpeedValue`, `realizeVelocity`, asserted `getValue == q`, `getSpeedValue == u`, constraint
errors < 1e-9.

Arrays: `coord_names` (nc,), `muscle_names` (nm,), `muscle_types` (nm,), `q` (n, nc) rad/m,
`u` (n, nc), `is_trial_frame` (n,) bool, `trial_time` (n,) s (NaN for random poses),
`length` (n, nm) = `muscle.getLength(state)` m, `speed` (n, nm) =
`muscle.getLengtheningSpeed(state)` m/s, `moment_arm` (n, nm, nc) =
`muscle.computeMomentArm(state, coord)` m (for every coordinate, including pelvis and
dependent ones), `speed_fd` (n, nm) = (getLength(q + h·u) − getLength(q − h·u)) / 2h with
h = {FD_STEP:g} s (OpenSim lengths; a consistency check, not an OpenSim output),
`is_translational` (nc,), `seed`.

Coupled coordinates (laiarnold): `computeMomentArm` for `knee_angle_r` and for the dependent
`knee_angle_r_beta` return the same number, the total derivative −dL/dq along the constraint
(patella follows the knee); so `speed = −Σ_c R_c u_c` holds with the dependent coordinates left
out of the sum.

Consistency of OpenSim's own outputs: (pose, muscle) entries where `speed` differs from `−R·u`
(dependent coordinates excluded) by more than 1e-6 m/s, or from `speed_fd` by more than
1e-4 m/s (wrap solutions are iterative, so finite differences of length carry noise). gait2392, hamner
and gait10dof are fully consistent. In laiarnold: (a) the gastrocnemii wrap over two objects
(`GasMed_at_shank_r`, `GasMed_at_condyles_r`, ...) and in some poses OpenSim's moment arms and
speed disagree with each other and with the derivative of its own length (e.g. a non-zero hip
moment arm for gasmed_r); (b) muscles wrapping over WrapCylinders (`AB_at_femshaft_r`,
`AL_at_femshaft_r`, `AMisch_at_condyles_r`, ...) have `speed == −R·u` but both differ from the
derivative of `length` by up to a few 0.1 mm/rad (e.g. addbrev_r hip_flexion_r moment arm 33.28
mm vs −dL/dq 33.03 mm, stable in h): OpenSim's cylinder wrap path is not exactly stationary in
the tangent points, so its force-based moment arm is not −dL/dq. arm26 (random shoulder/elbow
poses over the full range) shows the same for BIClong, BRA, TRIlong. A reimplementation that
differentiates its own length will match `length` and `speed_fd`, not OpenSim's `moment_arm`, in
these entries; tests should mask them (listed by the criteria below):
{{NOTES}}

Timings (OpenSim loop, per pose, 1 core of this machine; length+speed = set state, realize
velocity, read all muscles; moment arms = all muscles × all coordinates):

| file | model | seed | poses (random + trial) | trial | muscles × coords | length+speed ms/pose | moment arms ms/pose |
|---|---|---|---|---|---|---|---|
{chr(10).join(rows)}
"""
    body = body.replace("{NOTES}", "\n".join(notes))
    if set(keys) == set(TRIALS):
        append_readme("Muscle paths (make_muscle_paths.py)", body)
    else:
        print("partial run: README not updated")


if __name__ == "__main__":
    main(sys.argv[1:])
