"""Muscle paths over wrap surfaces against OpenSim 4.6 (tests/reference/make_wrap_paths.py: arm26
at 50 random poses, LaiArnold at 50 random poses and along the drop jumps DJ1 and DJ2).

OpenSim 4.6 is not a clean reference everywhere here, and these tests say so rather than chase
it:

- Its ``computeMomentArm`` is a force construction that assumes the wrap's tangent points are
  stationary; its cylinder (one wrap object, no visualizer) and ellipsoid constructions are
  not, so the moment arm differs from -dL/dq of its own lengths (by up to ~7 mm here). The
  reference is therefore -dL/dq by central differences of OpenSim's lengths.
- With several wrap objects (LaiArnold's gastrocnemii, arm26's TRIlong) it stops its sweeps
  early (0.5 mm of length change, 8 sweeps), so its reported length is not the length of its
  own current path (stale wrap lengths), and its moment arms and length derivatives disagree
  with each other. There, ours (the converged path) are compared and the differences printed,
  not asserted; ours are checked for self-consistency instead.
"""
import numpy as np
import pytest

import biomech as bm
from conftest import load, reference

LENGTH_TOL = 1e-4  # m
MOMENT_ARM_TOL = 5e-4  # m (or m/m)
BAND = 2e-4  # rad or m: moment arms within this of a wrap transition are not compared (2 x OpenSim's FD step)


def _setup(name):
    model = load(name)
    ref = reference(f"wrap_paths_{name}.npz")
    assert tuple(ref["muscle_names"]) == model.muscles.names
    assert tuple(ref["coord_names"]) == model.coord_names
    return model, ref


def _independent(model):
    dep = {c.dependent for c in model.couplers}
    return [c for c in range(model.nq) if model.coord_names[c] not in dep]


def _near_transition(model, q, step=BAND):
    """(n, nm) True where some wrap object of the muscle changes status (starts, stops, or wraps
    another segment) within ``step`` of q along some independent coordinate."""
    paths = model.muscles.paths
    inst_m = np.array([model.muscles.names.index(m) for m, _ in paths.wrap_objects], dtype=int)
    s0 = paths.wrap_status(model, q)
    changed = np.zeros_like(s0, dtype=bool)
    for c in _independent(model):
        dq = np.zeros(model.nq)
        dq[c] = step
        for sgn in (1, -1):
            changed |= paths.wrap_status(model, model.apply_couplers(q + sgn * dq)) != s0
    out = np.zeros((q.shape[0], model.nm), dtype=bool)
    for i, m in enumerate(inst_m):
        out[:, m] |= changed[:, i]
    return out


def _describe(ref, k):
    t = str(ref["trial"][k])
    return f"pose {k}" + (f" ({t} t={ref['trial_time'][k]:.3f} s)" if t else " (random)")


@pytest.mark.parametrize("name", ["arm26", "laiarnold"])
def test_paths_with_at_most_one_wrap_object_match_opensim(name):
    model, ref = _setup(name)
    q = ref["q"]
    geo = bm.muscle_geometry(model, q)
    ind = _independent(model)
    single = ref["n_wrap_objects"] <= 1
    wrapped = ref["n_wrap_objects"] == 1
    assert wrapped.sum() >= 4
    # lengths: every pose, every such muscle
    dl = np.abs(geo.lengths - ref["length"])[:, single]
    # moment arms against -dL/dq of OpenSim's lengths, away from wrap transitions
    r = geo.constrained_moment_arms[:, :, ind]
    fd = ref["length_fd_moment_arm"][:, :, ind]
    err = np.abs(r - fd).max(axis=2)
    band = _near_transition(model, q)
    keep = ~band[:, single]
    err_s = err[:, single]
    osim_ma = np.abs(r - ref["moment_arm"][:, :, ind]).max(axis=2)[:, wrapped]
    osim_self = np.abs(ref["moment_arm"][:, :, ind] - fd).max(axis=2)[:, wrapped]
    names = np.array(model.muscles.names)
    excluded = [(int(k), str(n)) for k, j in zip(*np.nonzero(band[:, single])) for n in [names[single][j]]]
    print(f"\n{name}: {single.sum()} muscles with at most one wrap object ({wrapped.sum()} with one), "
          f"{q.shape[0]} poses")
    print(f"  length |ours - OpenSim| max {dl.max():.2e} m (wrapped muscles: "
          f"{np.abs(geo.lengths - ref['length'])[:, wrapped].max():.2e} m)")
    print(f"  moment arm |ours - (-dL/dq of OpenSim)| max {err_s[keep].max():.2e} m over {keep.sum()} "
          f"(pose, muscle) entries; {(~keep).sum()} entries within {BAND:g} of a wrap transition left out"
          + (":" if excluded else ""))
    for k, mus in excluded:
        print(f"    {_describe(ref, k)}: {mus} (|diff| {err[k, list(names).index(mus)]:.2e} m)")
    print(f"  for comparison, OpenSim's computeMomentArm vs -dL/dq of its own lengths (wrapped muscles): "
          f"max {osim_self.max():.2e} m; ours vs computeMomentArm max {osim_ma.max():.2e} m")
    assert dl.max() < LENGTH_TOL
    assert err_s[keep].max() < MOMENT_ARM_TOL
    assert keep.mean() > 0.95


def _own_path_lower_bound(ref):
    """OpenSim's current path of each multi-wrap muscle: the distances between its consecutive
    points (straight pieces, and the chords of its arcs between a wrap's two tangent points), a
    lower bound of the length of that path (n, nmw)."""
    pts = ref["multi_path_points"]
    ok = ~np.isnan(pts[..., 0])
    seg = np.linalg.norm(np.diff(np.nan_to_num(pts), axis=2), axis=-1)
    both = ok[..., 1:] & ok[..., :-1]
    return np.where(both, seg, 0.0).sum(-1)


@pytest.mark.parametrize("name", ["arm26", "laiarnold"])
def test_paths_with_several_wrap_objects_compared_with_opensim(name):
    model, ref = _setup(name)
    q = ref["q"]
    geo = bm.muscle_geometry(model, q)
    ind = _independent(model)
    multi = list(ref["multi_muscle_names"])
    assert multi
    r = geo.constrained_moment_arms[:, :, ind]
    fd = ref["length_fd_moment_arm"][:, :, ind]
    osim = ref["moment_arm"][:, :, ind]
    bound = _own_path_lower_bound(ref)
    print(f"\n{name}: paths with several wrap objects, {q.shape[0]} poses (ours: the converged path)")
    print(f"  {'muscle':10s} {'length diff (mm): median':>25s} {'max':>7s} | {'moment arm vs computeMomentArm':>30s} "
          f"| {'vs -dL/dq of OpenSim':>20s} | OpenSim's own: {'MA vs -dL/dq':>12s} {'L < own path':>13s}")
    stale_total = 0
    for a, mus in enumerate(multi):
        j = model.muscles.names.index(mus)
        dlen = geo.lengths[:, j] - ref["length"][:, j]
        stale = ref["length"][:, j] < bound[:, a] - 1e-5
        stale_total += stale.sum()
        print(f"  {mus:10s} {1e3 * np.median(np.abs(dlen)):25.2f} {1e3 * np.abs(dlen).max():7.2f} | "
              f"{1e3 * np.abs(r[:, j] - osim[:, j]).max():27.2f} mm | {1e3 * np.abs(r[:, j] - fd[:, j]).max():17.2f} mm | "
              f"{1e3 * np.abs(osim[:, j] - fd[:, j]).max():12.2f} mm {stale.sum():6d} poses")
    print(f"  ('L < own path': OpenSim's reported length is shorter than the straight pieces plus arc chords "
          f"of its own current path; {stale_total} (pose, muscle) entries)")
    # OpenSim's inconsistencies are real in this data (the point of not asserting against it)
    if name == "laiarnold":
        assert stale_total > 0
    jm = [model.muscles.names.index(m) for m in multi]
    assert np.abs(osim[:, jm] - fd[:, jm]).max() > 1e-3
    # ours are self-consistent at these poses: moment arm = -dl/dq of our lengths
    h = 1e-6
    ours_fd = np.zeros_like(r)
    for col, c in enumerate(ind):
        dq = np.zeros(model.nq)
        dq[c] = h
        lp = bm.muscle_geometry(model, model.apply_couplers(q + dq)).lengths[:, jm]
        lm = bm.muscle_geometry(model, model.apply_couplers(q - dq)).lengths[:, jm]
        ours_fd[:, jm, col] = -(lp - lm) / (2 * h)
    keep = ~_near_transition(model, q, step=2e-6)[:, jm]
    self_err = np.abs(ours_fd[:, jm] - r[:, jm]).max(axis=2)
    print(f"  ours: moment arm vs -dl/dq of our lengths max {self_err[keep].max():.2e} m "
          f"({(~keep).sum()} entries next to a transition left out)")
    assert self_err[keep].max() < 1e-7


def test_speeds_are_minus_R_v_and_match_the_derivative_of_opensim_lengths():
    """muscle_paths_laiarnold.npz: random speeds u and OpenSim's length derivative along them
    (central differences of getLength over +/- 1e-4 s); for the muscles with at most one wrap
    object our speed (= -R u) matches it."""
    model = load("laiarnold")
    ref = reference("muscle_paths_laiarnold.npz")
    wref = reference("wrap_paths_laiarnold.npz")
    q, u = ref["q"], ref["u"]
    geo = bm.muscle_geometry(model, q, u)
    np.testing.assert_allclose(geo.speeds, -np.einsum("nmc,nc->nm", geo.moment_arms, u), rtol=0, atol=1e-12)
    single = wref["n_wrap_objects"] <= 1
    paths = model.muscles.paths
    s0 = paths.wrap_status(model, q)
    near = np.zeros_like(s0, dtype=bool)
    for sgn in (1, -1):
        near |= paths.wrap_status(model, model.apply_couplers(q + sgn * 2e-4 * u)) != s0
    band = np.zeros((q.shape[0], model.nm), dtype=bool)
    for i, (m, _) in enumerate(paths.wrap_objects):
        band[:, model.muscles.names.index(m)] |= near[:, i]
    err = np.abs(geo.speeds - ref["speed_fd"])[:, single]
    keep = ~band[:, single]
    print(f"\nlaiarnold speeds vs d/dt of OpenSim's lengths: max {err[keep].max():.2e} m/s "
          f"({(~keep).sum()} entries next to a transition left out)")
    assert err[keep].max() < 1e-5
