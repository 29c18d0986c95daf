"""Reference muscle paths over wrap surfaces from OpenSim 4.6: lengths, moment arms, and the
derivative of OpenSim's own lengths.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_wrap_paths.py

Writes ``tests/reference/data/wrap_paths_<model>.npz`` for laiarnold (the 50 random poses of
``muscle_paths_laiarnold.npz`` and every 2nd frame of the drop jumps DJ1 and DJ2) and arm26 (the
50 random poses of ``muscle_paths_arm26.npz``). For every muscle, per pose: ``getLength``,
``computeMomentArm`` for every coordinate, and -dL/dq by central differences of ``getLength``
(independent coordinates; a coupler's dependent coordinate follows its constraint), plus, for
paths with several wrap objects, the points of OpenSim's current path (path points and wrap
tangent points) in ground.
"""
from __future__ import annotations

import time

import numpy as np
import opensim as osim

from make_kinematics import (DATA, MODELS, OUT, REPO, append_readme, apply_couplers, coordinate_names,
                             couplers, load_model, opensim_version, set_pose, trial_poses)

FD_STEP = 1e-4  # rad or m, central differences of getLength
TRIAL_EVERY = 2
RUNS = {
    "laiarnold": dict(random_from="muscle_paths_laiarnold.npz", n_random=50,
                      trials=[DATA / "opencap-dropjump" / "DJ1_ik.mot", DATA / "opencap-dropjump" / "DJ2_ik.mot"]),
    "arm26": dict(random_from="muscle_paths_arm26.npz", n_random=50, trials=[]),
}
MAX_PATH_POINTS = 16


def lengths_at(model, state, q: np.ndarray, muscles: list) -> np.ndarray:
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        cs.get(i).setValue(state, float(q[i]), False)
    model.realizePosition(state)
    return np.array([m.getLength(state) for m in muscles])


def current_path(mus, state) -> tuple[np.ndarray, list[str]]:
    """Ground positions of the current path's points and, per point, its wrap object ('' for a
    path point)."""
    cp = mus.getGeometryPath().getCurrentPath(state)
    pts, wraps = [], []
    for i in range(cp.getSize()):
        p = cp.get(i)
        loc = p.getLocationInGround(state)
        pts.append([loc.get(0), loc.get(1), loc.get(2)])
        pwp = osim.PathWrapPoint.safeDownCast(p)
        wraps.append(pwp.getWrapObject().getName() if pwp is not None else "")
    return np.array(pts), wraps


def run(key: str, cfg: dict) -> tuple[dict, dict]:
    model, state = load_model(MODELS[key])
    names = coordinate_names(model)
    nc = len(names)
    base = np.load(OUT / cfg["random_from"])
    assert list(base["coord_names"]) == names
    q_parts = [base["q"][:cfg["n_random"]]]
    trial_names = [""] * cfg["n_random"]
    trial_time = [np.nan] * cfg["n_random"]
    for path in cfg["trials"]:
        t, qt = trial_poses(model, path, every=TRIAL_EVERY)
        q_parts.append(qt)
        trial_names += [path.stem.replace("_ik", "")] * len(t)
        trial_time += list(t)
    q = np.vstack(q_parts)
    n = q.shape[0]
    deps = [c["dep"] for c in couplers(model)]
    indep = [i for i, nm in enumerate(names) if nm not in deps]

    all_muscles = model.getMuscles()
    wrapped = [all_muscles.get(m) for m in range(all_muscles.getSize())]  # every muscle
    nw = len(wrapped)
    n_objects = np.array([m.getGeometryPath().getWrapSet().getSize() for m in wrapped])
    multi = [j for j in range(nw) if n_objects[j] >= 2]
    cs = model.getCoordinateSet()
    length = np.empty((n, nw))
    moment_arm = np.empty((n, nw, nc))
    fd = np.full((n, nw, nc), np.nan)
    path_pts = np.full((n, len(multi), MAX_PATH_POINTS, 3), np.nan)
    path_wrap = np.full((n, len(multi), MAX_PATH_POINTS), "", dtype="<U40")
    t_len = t_ma = 0.0
    for k in range(n):
        for c in indep:
            dq = np.zeros(nc)
            dq[c] = FD_STEP
            qp, qm = (q[k] + dq)[None], (q[k] - dq)[None]
            apply_couplers(model, names, qp)
            apply_couplers(model, names, qm)
            fd[k, :, c] = -(lengths_at(model, state, qp[0], wrapped) - lengths_at(model, state, qm[0], wrapped)) / (
                2 * FD_STEP)
        tic = time.perf_counter()
        set_pose(model, state, q[k])
        length[k] = [m.getLength(state) for m in wrapped]
        t_len += time.perf_counter() - tic
        for a, j in enumerate(multi):
            pts, wr = current_path(wrapped[j], state)
            assert len(pts) <= MAX_PATH_POINTS
            path_pts[k, a, :len(pts)] = pts
            path_wrap[k, a, :len(pts)] = wr
        tic = time.perf_counter()
        for j, mus in enumerate(wrapped):
            for c in range(nc):
                moment_arm[k, j, c] = mus.computeMomentArm(state, cs.get(c))
        t_ma += time.perf_counter() - tic
        if k % 20 == 0:
            print(f"  {key} pose {k}/{n}", flush=True)
    for arr, label in ((length, "length"), (moment_arm, "moment_arm"), (fd[:, :, indep], "fd")):
        if not np.all(np.isfinite(arr)):
            raise AssertionError(f"{key}: non-finite {label}")
    arrays = dict(
        coord_names=np.array(names, dtype=np.str_),
        muscle_names=np.array([m.getName() for m in wrapped], dtype=np.str_),
        n_wrap_objects=n_objects,
        q=q, trial=np.array(trial_names, dtype=np.str_), trial_time=np.array(trial_time),
        length=length, moment_arm=moment_arm, length_fd_moment_arm=fd, fd_step=np.float64(FD_STEP),
        multi_muscle_names=np.array([wrapped[j].getName() for j in multi], dtype=np.str_),
        multi_path_points=path_pts, multi_path_wrap=path_wrap,
    )
    info = dict(n=n, n_trial=sum(1 for t in trial_names if t), nw=nw, nc=nc, multi=[wrapped[j].getName() for j in multi],
                t_len=t_len / n, t_ma=t_ma / n)
    return arrays, info


def main() -> None:
    rows = []
    for key, cfg in RUNS.items():
        arrays, info = run(key, cfg)
        path = OUT / f"wrap_paths_{key}.npz"
        np.savez_compressed(path, **arrays)
        size = path.stat().st_size
        assert size < 2e6, f"{path.name} is {size} bytes"
        print(f"{path.name}: {info['n']} poses, {info['nw']} wrapped muscles, {size / 1e3:.0f} kB", flush=True)
        trials = ", ".join(f"`{p.relative_to(REPO)}`" for p in cfg["trials"]) or "—"
        rows.append(f"| `{path.name}` | `{MODELS[key].relative_to(REPO)}` | {cfg['n_random']} (from "
                    f"`{cfg['random_from']}`) + {info['n_trial']} | {trials} | {info['nw']} × {info['nc']} | "
                    f"{', '.join(info['multi'])} | {1e3 * info['t_ma']:.0f} |")
    body = f"""
Tool: OpenSim {opensim_version()} Python bindings. Script: `tests/reference/make_wrap_paths.py`
(`/work/osimenv/bin/python tests/reference/make_wrap_paths.py`). No randomness of its own.

Poses: the first 50 (random) poses of the `muscle_paths_<model>.npz` file named below, then
every {TRIAL_EVERY}nd row (0, 2, 4, ...) of each trial file (degrees → radians for Rotational
coordinates; dependent coupler coordinates from their constraint). Muscles: those the
ForceSet lists (all, in order; `n_wrap_objects` tells which wrap). Per pose: `setValue(state, q, False)` for
every coordinate, `realizePosition`; `getLength`; `computeMomentArm(state, coord)` for every
coordinate; and `length_fd_moment_arm[k, j, c] = -(getLength(q + h e_c) - getLength(q - h e_c)) / 2h`
with h = {FD_STEP:g} (rad or m) for every coordinate that is not a coupler's dependent one
(after the step the dependent coordinate is recomputed from its constraint, so for
`knee_angle_*` this is the total derivative along the constraint; NaN for the dependent ones).

Arrays: `coord_names` (nc,), `muscle_names` (nw,), `n_wrap_objects` (nw,), `q` (n, nc),
`trial` (n,) ('' for random poses, else `DJ1`/`DJ2`), `trial_time` (n,) s, `length` (n, nw) m,
`moment_arm` (n, nw, nc) m, `length_fd_moment_arm` (n, nw, nc) m, `fd_step`;
for the paths with two or more wrap objects, `multi_muscle_names` (nmw,),
`multi_path_points` (n, nmw, {MAX_PATH_POINTS}, 3) m, the points of `getCurrentPath` in ground (NaN
padded), and `multi_path_wrap` (n, nmw, {MAX_PATH_POINTS}) the wrap object of each point ('' for
path points), which show how the reported length compares with OpenSim's own current path.

| file | model | poses | trials | muscles × coords | several wrap objects | computeMomentArm ms/pose |
|---|---|---|---|---|---|---|
{chr(10).join(rows)}
"""
    append_readme("Wrap paths (make_wrap_paths.py)", body)


if __name__ == "__main__":
    main()
