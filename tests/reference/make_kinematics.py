"""Reference kinematics from OpenSim 4.6 (random poses) and a BodyKinematics run.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_kinematics.py

Writes to tests/reference/data/:

* ``kinematics_<model>.npz`` for gait2392, gait10dof, hamner, laiarnold, arm26:
  60 random poses, each independent coordinate uniform in [range_min, range_max]
  (numpy ``default_rng(SEED)``), dependent coordinates of CoordinateCouplerConstraints set
  from the constraint function; body frame origins/rotations and markers in ground, plus
  mass properties and gravity.
* ``gait2392_walk_BodyKinematics_pos_global.sto`` (+ vel/acc) from AnalyzeTool/BodyKinematics
  on data/gait2392/subject01_walk1_ik.mot.

The helpers here (model loading, coordinate sampling, pose setting with checks) are reused by
the other ``make_*.py`` scripts of this directory.
"""
from __future__ import annotations

import shutil
import sys
import tempfile
import time
from pathlib import Path

import numpy as np
import opensim as osim

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data"
OUT = Path(__file__).resolve().parent / "data"

MODELS = {
    "gait2392": DATA / "gait2392" / "subject01_simbody.osim",
    "gait10dof": DATA / "gait10dof18musc" / "subject01.osim",
    "hamner": DATA / "hamner" / "subject02_scaled.osim",
    "laiarnold": DATA / "opencap-dropjump" / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim",
    "arm26": DATA / "arm26" / "arm26.osim",
}

SEED = 20240611
N_POSES = 60
ROTATIONAL, TRANSLATIONAL, COUPLED = 1, 2, 3

osim.Logger.setLevelString("error")


# --------------------------------------------------------------------------------------------
# shared helpers
# --------------------------------------------------------------------------------------------
def load_model(path: Path, unlock: bool = True):
    """Load an .osim model and return (model, state) after initSystem.

    With ``unlock``, coordinates locked by default are unlocked in the returned state
    (``Coordinate.setValue`` silently ignores a locked coordinate); see ``locked_names``.
    """
    if not path.is_file():
        raise FileNotFoundError(f"model file {path} not found")
    model = osim.Model(str(path))
    state = model.initSystem()
    if unlock:
        cs = model.getCoordinateSet()
        for i in range(cs.getSize()):
            if cs.get(i).getLocked(state):
                cs.get(i).setLocked(state, False)
    return model, state


def locked_names(model) -> list[str]:
    """Coordinates locked by default in the model file."""
    cs = model.getCoordinateSet()
    return [cs.get(i).getName() for i in range(cs.getSize()) if cs.get(i).getDefaultLocked()]


def coordinate_names(model) -> list[str]:
    cs = model.getCoordinateSet()
    return [cs.get(i).getName() for i in range(cs.getSize())]


def couplers(model) -> list[dict]:
    """CoordinateCouplerConstraints of the model: dependent name, independent names, function,
    scale factor (dependent = scale_factor * f(independent...))."""
    out = []
    cset = model.getConstraintSet()
    for i in range(cset.getSize()):
        c = cset.get(i)
        cc = osim.CoordinateCouplerConstraint.safeDownCast(c)
        if cc is None:
            continue
        if cc.get_isEnforced() is False:
            continue
        names = cc.getIndependentCoordinateNames()
        indep = [names.get(j) for j in range(names.getSize())]
        scale = float(cc.getPropertyByName("scale_factor").toString())
        out.append(dict(name=cc.getName(), dep=cc.getDependentCoordinateName(), indep=indep,
                        function=cc.getFunction(), scale=scale))
    return out


def coupler_value(cp: dict, q_by_name: dict[str, float]) -> float:
    x = osim.Vector(len(cp["indep"]), 0.0)
    for j, n in enumerate(cp["indep"]):
        x.set(j, q_by_name[n])
    return cp["scale"] * cp["function"].calcValue(x)


def coupler_derivative(cp: dict, q_by_name: dict[str, float], j: int) -> float:
    """d(dependent)/d(independent j) at the given values."""
    x = osim.Vector(len(cp["indep"]), 0.0)
    for k, n in enumerate(cp["indep"]):
        x.set(k, q_by_name[n])
    deriv = osim.StdVectorInt()
    deriv.append(j)
    return cp["scale"] * cp["function"].calcDerivative(deriv, x)


def random_poses(model, rng: np.random.Generator, n: int) -> np.ndarray:
    """(n, n_coords) poses: uniform in each coordinate's range; dependent coupler coordinates
    from their constraint function."""
    names = coordinate_names(model)
    cs = model.getCoordinateSet()
    lo = np.array([cs.get(i).getRangeMin() for i in range(len(names))])
    hi = np.array([cs.get(i).getRangeMax() for i in range(len(names))])
    q = rng.uniform(lo, hi, size=(n, len(names)))
    apply_couplers(model, names, q)
    return q


def apply_couplers(model, names: list[str], q: np.ndarray, u: np.ndarray | None = None) -> None:
    """Overwrite dependent coupler coordinates (in place) in q (and u, by the chain rule)."""
    index = {n: i for i, n in enumerate(names)}
    for cp in couplers(model):
        d = index[cp["dep"]]
        for k in range(q.shape[0]):
            qd = {n: q[k, index[n]] for n in cp["indep"]}
            q[k, d] = coupler_value(cp, qd)
            if u is not None:
                u[k, d] = sum(coupler_derivative(cp, qd, j) * u[k, index[n]]
                              for j, n in enumerate(cp["indep"]))


def set_pose(model, state, q: np.ndarray, u: np.ndarray | None = None, tol: float = 1e-12) -> None:
    """Set every coordinate value (and speed) without enforcing constraints, realize, and check
    OpenSim reports exactly what was set and that constraints (couplers) are satisfied."""
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        cs.get(i).setValue(state, float(q[i]), False)
        if u is not None:
            cs.get(i).setSpeedValue(state, float(u[i]))
    if u is None:
        model.realizePosition(state)
    else:
        model.realizeVelocity(state)
    got = np.array([cs.get(i).getValue(state) for i in range(cs.getSize())])
    if not np.allclose(got, q, rtol=0, atol=tol):
        bad = int(np.argmax(np.abs(got - q)))
        raise AssertionError(f"coordinate {cs.get(bad).getName()}: set {q[bad]!r}, got {got[bad]!r}")
    if u is not None:
        gotu = np.array([cs.get(i).getSpeedValue(state) for i in range(cs.getSize())])
        assert np.allclose(gotu, u, rtol=0, atol=tol), "speeds differ from what was set"
    qerr = state.getQErr()
    qerr = np.array([qerr.get(i) for i in range(qerr.size())])
    if qerr.size and np.max(np.abs(qerr)) > 1e-9:
        raise AssertionError(f"position constraint error {np.max(np.abs(qerr)):.3e}")
    if u is not None:
        uerr = state.getUErr()
        uerr = np.array([uerr.get(i) for i in range(uerr.size())])
        if uerr.size and np.max(np.abs(uerr)) > 1e-9:
            raise AssertionError(f"velocity constraint error {np.max(np.abs(uerr)):.3e}")


def vec3(v) -> np.ndarray:
    return np.array([v.get(0), v.get(1), v.get(2)])


def mat33(R) -> np.ndarray:
    return np.array([[R.get(i, j) for j in range(3)] for i in range(3)])


def read_mot(path: Path) -> tuple[list[str], np.ndarray, bool]:
    """Columns (without time), data (n_rows, 1 + n_cols) with time first, inDegrees flag."""
    lines = path.read_text().splitlines()
    in_deg = False
    for k, line in enumerate(lines):
        if line.strip().lower().startswith("indegrees"):
            in_deg = line.split("=")[1].strip().lower() == "yes"
        if line.strip().lower() == "endheader":
            break
    header = lines[k + 1].split()
    data = np.array([[float(x) for x in line.split()] for line in lines[k + 2:] if line.strip()])
    return header[1:], data, in_deg


def trial_poses(model, path: Path, every: int = 1) -> tuple[np.ndarray, np.ndarray]:
    """Poses (n, n_coords) in model order from a coordinates .mot (OpenSim semantics: only
    Rotational coordinates are converted from degrees); missing columns take default values;
    dependent coupler coordinates from the constraint. Returns (times, q)."""
    names = coordinate_names(model)
    cols, data, in_deg = read_mot(path)
    data = data[::every]
    cs = model.getCoordinateSet()
    q = np.empty((data.shape[0], len(names)))
    for i, n in enumerate(names):
        c = cs.get(i)
        if n in cols:
            v = data[:, 1 + cols.index(n)].copy()
            if in_deg and c.getMotionType() == ROTATIONAL:
                v = np.deg2rad(v)
        else:
            v = np.full(data.shape[0], c.getDefaultValue())
        q[:, i] = v
    apply_couplers(model, names, q)
    return data[:, 0], q


def append_readme(section_title: str, body: str) -> None:
    """Replace (or append) our own section of tests/reference/data/README.md."""
    OUT.mkdir(parents=True, exist_ok=True)
    readme = OUT / "README.md"
    text = readme.read_text() if readme.exists() else (
        "# Reference data\n\nFiles produced by the committed `tests/reference/make_*.py` scripts.\n"
        "Each section names tool, version, model, settings, script and seed.\n")
    start = f"<!-- BEGIN {section_title} -->"
    end = f"<!-- END {section_title} -->"
    block = f"{start}\n## {section_title}\n\n{body.strip()}\n{end}\n"
    if start in text and end in text:
        pre = text.split(start)[0]
        post = text.split(end, 1)[1].lstrip("\n")
        text = pre + block + ("\n" + post if post else "")
    else:
        text = text.rstrip("\n") + "\n\n" + block
    readme.write_text(text)


def opensim_version() -> str:
    return osim.GetVersionAndDate()


# --------------------------------------------------------------------------------------------
# kinematics
# --------------------------------------------------------------------------------------------
def model_kinematics(key: str, seed: int) -> dict:
    model, state = load_model(MODELS[key])
    rng = np.random.default_rng(seed)
    q = random_poses(model, rng, N_POSES)
    bodies = model.getBodySet()
    markers = model.getMarkerSet()
    nb, nk = bodies.getSize(), markers.getSize()
    body_pos = np.empty((N_POSES, nb, 3))
    body_rot = np.empty((N_POSES, nb, 3, 3))
    marker_pos = np.empty((N_POSES, nk, 3))
    for k in range(N_POSES):
        set_pose(model, state, q[k])
        for b in range(nb):
            body = bodies.get(b)
            body_pos[k, b] = vec3(body.getPositionInGround(state))
            X = body.getTransformInGround(state)
            body_rot[k, b] = mat33(X.R())
            assert np.allclose(vec3(X.p()), body_pos[k, b], atol=1e-14)
        for m in range(nk):
            marker_pos[k, m] = vec3(markers.get(m).getLocationInGround(state))
    body_mass = np.array([bodies.get(b).getMass() for b in range(nb)])
    body_com = np.array([vec3(bodies.get(b).getMassCenter()) for b in range(nb)])
    inertia = []
    for b in range(nb):
        I = bodies.get(b).getInertia()
        inertia.append(np.concatenate([vec3(I.getMoments()), vec3(I.getProducts())]))
    total_mass = model.getTotalMass(state)
    assert abs(total_mass - body_mass.sum()) < 1e-9
    return dict(
        coord_names=np.array(coordinate_names(model), dtype=np.str_),
        q=q,
        body_names=np.array([bodies.get(b).getName() for b in range(nb)], dtype=np.str_),
        body_pos=body_pos,
        body_rot=body_rot,
        marker_names=np.array([markers.get(m).getName() for m in range(nk)], dtype=np.str_),
        marker_pos=marker_pos,
        total_mass=np.float64(total_mass),
        body_mass=body_mass,
        body_com=body_com,
        body_inertia=np.array(inertia),
        gravity=vec3(model.getGravity()),
        seed=np.int64(seed),
    )


def body_kinematics_run() -> dict:
    """AnalyzeTool + BodyKinematics on the gait2392 walking IK; returns settings and timings."""
    model_file = MODELS["gait2392"]
    coords = DATA / "gait2392" / "subject01_walk1_ik.mot"
    _, data, _ = read_mot(coords)
    t0, t1 = float(data[0, 0]), float(data[-1, 0])
    name = "gait2392_walk"
    with tempfile.TemporaryDirectory() as tmp:
        tool = osim.AnalyzeTool()
        tool.setName(name)
        tool.setModelFilename(str(model_file))
        tool.setCoordinatesFileName(str(coords))
        tool.setLowpassCutoffFrequency(-1.0)
        tool.setInitialTime(t0)
        tool.setFinalTime(t1)
        tool.setResultsDir(tmp)
        tool.setSolveForEquilibrium(False)
        bk = osim.BodyKinematics()
        bk.setName("BodyKinematics")
        bk.setInDegrees(True)
        bk.setExpressResultsInLocalFrame(False)
        bk.setStepInterval(1)
        bk.setStartTime(t0)
        bk.setEndTime(t1)
        tool.getAnalysisSet().cloneAndAppend(bk)
        setup = Path(tmp) / "setup_analyze.xml"
        tool.printToXML(str(setup))
        tool = osim.AnalyzeTool(str(setup))
        tic = time.perf_counter()
        ok = tool.run()
        wall = time.perf_counter() - tic
        assert ok, "AnalyzeTool failed"
        produced = sorted(p.name for p in Path(tmp).iterdir())
        for kind in ("pos", "vel", "acc"):
            src = Path(tmp) / f"{name}_BodyKinematics_{kind}_global.sto"
            assert src.exists(), f"{src.name} not produced (have {produced})"
            shutil.copy(src, OUT / src.name)
    return dict(t0=t0, t1=t1, wall=wall, n_rows=data.shape[0])


def main() -> None:
    OUT.mkdir(parents=True, exist_ok=True)
    lines = []
    for k, key in enumerate(MODELS):
        seed = SEED + k
        tic = time.perf_counter()
        arrays = model_kinematics(key, seed)
        path = OUT / f"kinematics_{key}.npz"
        np.savez_compressed(path, **arrays)
        size = path.stat().st_size
        assert size < 3e6, f"{path.name} is {size} bytes"
        print(f"{path.name}: q {arrays['q'].shape}, bodies {arrays['body_pos'].shape[1]}, "
              f"markers {arrays['marker_pos'].shape[1]}, {size/1e3:.0f} kB, "
              f"{time.perf_counter()-tic:.1f} s", flush=True)
        lines.append(f"| `kinematics_{key}.npz` | `{MODELS[key].relative_to(REPO)}` | {seed} | "
                     f"{arrays['q'].shape[1]} | {arrays['body_pos'].shape[1]} | "
                     f"{arrays['marker_pos'].shape[1]} |")
    bk = body_kinematics_run()
    print(f"BodyKinematics: {bk}", flush=True)
    body = f"""
Tool: OpenSim {opensim_version()} Python bindings. Script: `tests/reference/make_kinematics.py`
(`/work/osimenv/bin/python tests/reference/make_kinematics.py`).

### Random poses: `kinematics_<model>.npz`

{N_POSES} poses per model. Seed `numpy.random.default_rng(seed)` with seed per model below
(base {SEED} + model index). Each coordinate is drawn as one `rng.uniform(range_min, range_max,
size=(n_poses, n_coords))` call (model CoordinateSet order, internal units rad / m), including
locked coordinates: these are unlocked in the working state first (`coord.setLocked(state,
False)`; OpenSim's `setValue` silently ignores a locked coordinate), so they too take random
values (hamner: subtalar, mtp and wrist coordinates). Coordinates that are dependent in a
CoordinateCouplerConstraint (laiarnold: `knee_angle_r_beta`, `knee_angle_l_beta`) are then
overwritten with `scale_factor * f(independent)`; the stored `q` is exactly what was set.
Each pose: `coord.setValue(state, q, False)` for all coordinates, `model.realizePosition`,
asserted `getValue == q` (1e-12) and `|QErr| < 1e-9`.

| file | model | seed | coords | bodies | markers |
|---|---|---|---|---|---|
{chr(10).join(lines)}

Arrays: `coord_names` (n_coords,), `q` (60, n_coords), `body_names` (n_bodies,) BodySet order
(ground not included), `body_pos` (60, n_bodies, 3) = `body.getPositionInGround` (body frame
origin), `body_rot` (60, n_bodies, 3, 3) = `body.getTransformInGround(state).R()` (v_ground =
R @ v_body), `marker_names`, `marker_pos` (60, n_markers, 3) = `marker.getLocationInGround`,
`total_mass` = `model.getTotalMass`, `body_mass` (n_bodies,), `body_com` (n_bodies, 3) in the
body frame, `body_inertia` (n_bodies, 6) = `getInertia()` moments (xx, yy, zz) then products
(xy, xz, yz), about the COM in the body frame, `gravity` (3,), `seed`.

### BodyKinematics: `gait2392_walk_BodyKinematics_{{pos,vel,acc}}_global.sto`

AnalyzeTool, model `data/gait2392/subject01_simbody.osim`, coordinates_file
`data/gait2392/subject01_walk1_ik.mot` ({bk['n_rows']} rows), time {bk['t0']} to {bk['t1']} s,
lowpass_cutoff_frequency_for_coordinates = -1 (no filtering), solve_for_equilibrium false,
analysis BodyKinematics with in_degrees = true, express_results_in_body_local_frame = false
(ground), step_interval = 1, all bodies. AnalyzeTool converts degrees to radians, fits quintic
GCV splines (error variance 0, i.e. interpolating) to get speeds. Note: BodyKinematics reports
each body's **centre of mass** position in ground (not the frame origin) and its orientation as
body-fixed X-Y-Z angles in degrees; the last columns are the whole-body COM
(`center_of_mass_X/Y/Z`). Wall time of `tool.run()`: {bk['wall']:.2f} s.
"""
    append_readme("Kinematics (make_kinematics.py)", body)


if __name__ == "__main__":
    sys.exit(main())
