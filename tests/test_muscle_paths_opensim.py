"""Muscle lengths, lengthening speeds and moment arms against OpenSim 4.6
(tests/reference/make_muscle_paths.py: 50 random poses plus every 5th trial frame)."""
import numpy as np
import pytest

import biomech as bm
from conftest import load, reference

SWITCH_BAND = 1e-4  # rad: moment arms are not compared this close to a conditional point's switch


def _near_switch(model, q):
    """(n_poses, nm) True where some conditional point of the muscle is within SWITCH_BAND of switching."""
    paths = model.muscles.paths
    out = np.zeros((q.shape[0], model.nm), dtype=bool)
    for k, c in zip(paths.cond_pt, paths.cond_coord):
        if c < 0:
            continue
        lo = paths.cond_lo[list(paths.cond_pt).index(k)]
        hi = paths.cond_hi[list(paths.cond_pt).index(k)]
        near = (np.abs(q[:, c] - lo) < SWITCH_BAND) | (np.abs(q[:, c] - hi) < SWITCH_BAND)
        out[near, paths.pt_muscle[k]] = True
    return out


@pytest.mark.parametrize("name", ["gait2392", "hamner", "gait10dof"])
def test_lengths_speeds_moment_arms_match_opensim(name):
    model = load(name)
    ref = reference(f"muscle_paths_{name}.npz")
    assert tuple(ref["muscle_names"]) == model.muscles.names
    assert tuple(ref["coord_names"]) == model.coord_names
    assert ref["is_trial_frame"].sum() > 0 and (~ref["is_trial_frame"]).sum() >= 50
    geo = bm.muscle_geometry(model, ref["q"], ref["u"])
    assert np.abs(geo.lengths - ref["length"]).max() < 1e-6
    assert np.abs(geo.speeds - ref["speed"]).max() < 1e-6
    skip = _near_switch(model, ref["q"])
    err = np.abs(geo.moment_arms - ref["moment_arm"]).max(axis=2)
    print(f"{name}: {skip.sum()} (pose, muscle) pairs within {SWITCH_BAND} rad of a conditional switch")
    assert err[~skip].max() < 1e-5


@pytest.mark.parametrize("name", ["gait2392", "hamner"])
def test_moment_arms_are_minus_dl_dq(name):
    """Identity: R = -dl/dq by central differences, and speeds = -R v, at random poses."""
    model = load(name)
    rng = np.random.default_rng(7)
    lo, hi = model.coord_range.T
    q = rng.uniform(lo + 0.05 * (hi - lo), hi - 0.05 * (hi - lo), size=(6, model.nq))
    v = rng.normal(size=q.shape)
    geo = bm.muscle_geometry(model, q, v)
    h = 1e-6
    fd = np.empty_like(geo.moment_arms)
    for c in range(model.nq):
        dq = np.zeros(model.nq)
        dq[c] = h
        fd[:, :, c] = -(bm.muscle_geometry(model, q + dq).lengths - bm.muscle_geometry(model, q - dq).lengths) / (2 * h)
    skip = _near_switch(model, q)
    err = np.abs(fd - geo.moment_arms).max(axis=2)
    assert err[~skip].max() < 1e-7
    np.testing.assert_allclose(geo.speeds, -np.einsum("nmc,nc->nm", geo.moment_arms, v), atol=1e-12)


def test_batched_equals_single_frame():
    model = load("gait2392")
    ref = reference("muscle_paths_gait2392.npz")
    q = ref["q"][:5]
    batch = bm.muscle_geometry(model, q)
    for k in range(q.shape[0]):
        one = bm.muscle_geometry(model, q[k])
        np.testing.assert_array_equal(one.lengths, batch.lengths[k])
        np.testing.assert_allclose(one.moment_arms, batch.moment_arms[k], atol=1e-15)
