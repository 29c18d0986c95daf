"""Every model under ``Models/`` of opensim-models imports, and at random poses its body origins
and MTU lengths match OpenSim 4.6 (tests/reference/make_opensim_models.py)."""
from __future__ import annotations

import gzip
from pathlib import Path

import numpy as np
import pytest

from biomech.model.kinematics import body_poses
from biomech.tools.load import load_model

REPO = Path(__file__).resolve().parents[1]
ZOO = REPO / "data" / "opensim-models-zoo"
REF = np.load(REPO / "tests" / "reference" / "data" / "opensim_models_zoo.npz")
MODELS = sorted(str(f.relative_to(ZOO))[:-3] for f in ZOO.rglob("*.osim.gz"))


def test_all_34_models_are_here():
    assert len(MODELS) == 34


@pytest.mark.parametrize("key", MODELS)
def test_model_matches_opensim(key, tmp_path):
    path = tmp_path / Path(key).name
    path.write_bytes(gzip.decompress((ZOO / f"{key}.gz").read_bytes()))
    model = load_model(path)
    order = [list(REF[f"{key}:coords"]).index(n) for n in model.coord_names]
    q = REF[f"{key}:q"][:, order]
    p, _ = body_poses(model, q)
    bodies = [model.body_index(b) for b in REF[f"{key}:bodies"]]
    dp = np.abs(p[:, bodies] - REF[f"{key}:p"]).max()
    worst = 0.0
    names = list(REF[f"{key}:muscles"])
    if names:
        assert model.muscles is not None and set(model.muscles.names) == set(names)
        L = model.muscles.paths.evaluate(model, q).lengths
        idx = [model.muscles.names.index(n) for n in names]
        diff = np.abs(L[:, idx] - REF[f"{key}:length"])
        multi = np.zeros(len(names), dtype=bool)
        multi[REF[f"{key}:multiwrap"]] = True
        assert all((len(model.muscles.specs[i].wraps) >= 2) == m for i, m in zip(idx, multi))
        worst = float(diff[:, ~multi].max(initial=0.0))
        if multi.any():
            # Over two or more wrap objects, OpenSim's reported length is at some poses shorter than
            # the polyline through the points of its own current path (recomputed in the reference
            # script): it is off its path there, and ours is the converged path.
            dm = diff[:, multi]
            off = REF[f"{key}:length"][:, multi] < REF[f"{key}:multiwrap_chords"] - 1e-9
            bad = dm > 1e-4
            print(f"{key}: multi-wrap poses off by > 0.1 mm: {int(bad.sum())}, of which OpenSim is off its own "
                  f"path {int((bad & off).sum())}; the others up to {dm[bad & ~off].max(initial=0) * 1e3:.2f} mm")
            assert dm[bad & ~off].max(initial=0.0) < 5e-3
            assert dm.max() < 1e-2
    if f"{key}:q_assembled" in REF:  # OpenSim's initSystem assembles the defaults
        qa = REF[f"{key}:q_assembled"][order]
        assert np.abs(model.default_q() - qa).max() < 1e-8
    print(f"{key}: body origins {dp:.1e} m, MTU lengths {worst:.1e} m")
    assert dp < 1e-6
    assert worst < 1e-4
