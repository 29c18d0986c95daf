"""Moment arms with the coupler constraints enforced against OpenSim 4.6 (computeMomentArm and
MuscleAnalysis, tests/reference/make_muscle_analysis.py and make_muscle_paths.py) on the
LaiArnold drop-jump model (developed on) and the JA1 sprint model (not), and the identities:
R_constrained = R_partial @ dq/dq_indep, and -dL/dq along the constraint by central
differences of our own lengths."""
import numpy as np
import pytest

import biomech as bm
from biomech.io.storage import Table, read_storage
from biomech.path.constrained import coupling_vectors
from biomech.tools.analyses import muscle_analysis
from conftest import DATA, load, reference

TOL_PLAIN = 1e-5   # m, muscles without wrap objects
TOL_WRAPPED = 5e-4  # m, wrapped muscles, against OpenSim's own -dL/dq (central differences)
SWITCH_BAND = 2e-4  # rad: entries this close to a conditional point's switch or a wrap transition are left out


@pytest.fixture(scope="module")
def ja1():
    import warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.load_model(DATA / "c3d-sprinter" / "JA1_optimized.osim")


def _models(ja1):
    return {"laiarnold": load("laiarnold"), "ja1": ja1}


def _wrap_counts(model):
    counts = np.zeros(model.nm, dtype=int)
    for m, _ in model.muscles.paths.wrap_objects:
        counts[model.muscles.names.index(m)] += 1
    return counts


def _unstable(model, q):
    """(n, nm) True where a conditional point or a wrap object of the muscle changes within
    SWITCH_BAND of q along some independent coordinate (moment arms jump there)."""
    paths = model.muscles.paths
    dep = {c.dependent for c in model.couplers}
    out = np.zeros((q.shape[0], model.nm), dtype=bool)
    a0 = paths.active(q)
    w0 = paths.wrap_status(model, q) if paths.wrap_objects else None
    inst = np.array([model.muscles.names.index(m) for m, _ in paths.wrap_objects], dtype=int)
    for c in range(model.nq):
        if model.coord_names[c] in dep:
            continue
        for sgn in (1, -1):
            dq = np.zeros(model.nq)
            dq[c] = sgn * SWITCH_BAND
            qq = model.apply_couplers(q + dq)
            changed = paths.active(qq) != a0
            for k, mm in zip(*np.nonzero(changed)):
                out[k, paths.pt_muscle[mm]] = True
            if w0 is not None:
                wc = paths.wrap_status(model, qq) != w0
                for k, i in zip(*np.nonzero(wc)):
                    out[k, inst[i]] = True
    return out


def test_constrained_moment_arms_are_the_total_derivative_of_length():
    """Identity on LaiArnold: about an independent coordinate, R_partial @ C equals -dL/dq with
    the dependent coordinate following (central differences of our lengths), for muscles
    without wrap objects; the speeds are -R_partial v and -R_constrained v_indep alike."""
    model = load("laiarnold")
    rng = np.random.default_rng(5)
    lo, hi = model.coord_range.T
    q = model.apply_couplers(rng.uniform(lo + 0.1 * (hi - lo), hi - 0.1 * (hi - lo), size=(4, model.nq)))
    geo = bm.muscle_geometry(model, q)
    C = coupling_vectors(model, q)
    np.testing.assert_allclose(geo.constrained_moment_arms, geo.moment_arms @ C, atol=1e-15)
    plain = _wrap_counts(model) == 0
    h = 1e-6
    for name in ("knee_angle_r", "knee_angle_l", "hip_flexion_r"):
        c = model.coord_index(name)
        dq = np.zeros(model.nq)
        dq[c] = h
        fd = -(bm.muscle_geometry(model, model.apply_couplers(q + dq)).lengths
               - bm.muscle_geometry(model, model.apply_couplers(q - dq)).lengths) / (2 * h)
        assert np.abs(fd - geo.constrained_moment_arms[:, :, c])[:, plain].max() < 1e-7
    # the quadriceps: the patella part of the knee moment arm is in the constrained one only
    i = model.muscles.names.index("recfem_r")
    k, b = model.coord_index("knee_angle_r"), model.coord_index("knee_angle_r_beta")
    np.testing.assert_allclose(geo.constrained_moment_arms[:, i, k], geo.moment_arms[:, i, k] + geo.moment_arms[:, i, b],
                               atol=1e-14)


def _reference(key):
    if key == "laiarnold":
        ref = reference("muscle_paths_laiarnold.npz")
        return ref["q"], ref["moment_arm"]
    ref = reference("muscle_analysis_ja1.npz")
    return ref["q"], ref["compute_moment_arm"]


@pytest.mark.parametrize("key", ["laiarnold", "ja1"])
def test_moment_arms_about_every_coordinate_match_compute_moment_arm(key, ja1):
    model = _models(ja1)[key]
    q, osim = _reference(key)
    geo = bm.muscle_geometry(model, q)
    plain = _wrap_counts(model) == 0
    keep = ~_unstable(model, q)
    err = np.abs(geo.constrained_moment_arms - osim).max(axis=2)
    raw = np.abs(geo.moment_arms - osim).max(axis=2)
    print(f"\n{key}: {plain.sum()} muscles without wrap objects, {q.shape[0]} poses: constrained moment arms vs "
          f"computeMomentArm max {err[:, plain][keep[:, plain]].max():.2e} m (raw partials: "
          f"{raw[:, plain].max():.2e} m); {(~keep[:, plain]).sum()} entries near a switch left out")
    assert err[:, plain][keep[:, plain]].max() < TOL_PLAIN
    assert keep[:, plain].mean() > 0.95


@pytest.mark.parametrize("key", ["laiarnold", "ja1"])
def test_wrapped_moment_arms_match_opensims_length_derivative(key, ja1):
    model = _models(ja1)[key]
    ref = reference(f"muscle_analysis_{key}.npz")
    q, fd = ref["q"], ref["dl_dq_fd"]
    ind = np.flatnonzero(ref["independent"])
    one = _wrap_counts(model) == 1
    if not one.any():
        pytest.skip(f"{key} has no muscle with one wrap object")
    geo = bm.muscle_geometry(model, q)
    keep = ~_unstable(model, q)
    err = np.abs(geo.constrained_moment_arms[:, :, ind] - fd[:, :, ind]).max(axis=2)[:, one]
    print(f"\n{key}: {one.sum()} muscles with one wrap object: max |R - (-dL/dq of OpenSim)| "
          f"{err[keep[:, one]].max():.2e} m over {keep[:, one].sum()} entries")
    assert err[keep[:, one]].max() < TOL_WRAPPED


@pytest.mark.parametrize("key", ["laiarnold", "ja1"])
def test_muscle_analysis_files_match_opensims_column_for_column(key, ja1, tmp_path):
    """The MomentArm_<coord>.sto files of `biomech muscle-analysis` against the files OpenSim's
    MuscleAnalysis writes at the same poses, for every coordinate (dependent ones included)."""
    model = _models(ja1)[key]
    ref = reference(f"muscle_analysis_{key}.npz")
    q = ref["q"]
    n = q.shape[0]
    table = Table(path=None, name="poses", time=0.01 * np.arange(n), labels=list(model.coord_names), data=q.copy())
    written = muscle_analysis(model, table, tmp_path, name=key)
    plain = _wrap_counts(model) == 0
    keep = ~_unstable(model, q)
    worst = 0.0
    for c, name in enumerate(model.coord_names):
        ours = read_storage(written[f"moment_arm_{name}"])
        assert list(ours.labels) == list(ref["muscle_names"])
        np.testing.assert_allclose(ours.time, 0.01 * np.arange(n), atol=1e-9)
        diff = np.abs(ours.data - ref["muscle_analysis"][:, :, c])[:, plain][keep[:, plain]]
        worst = max(worst, float(diff.max()))
    print(f"\n{key}: {len(model.coord_names)} MomentArm files, muscles without wrap objects: max |ours - "
          f"OpenSim MuscleAnalysis| {worst:.2e} m")
    assert worst < TOL_PLAIN
