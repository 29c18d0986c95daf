"""Shared test fixtures: paths to the bundled data and the committed OpenSim references."""
from __future__ import annotations

import functools
from pathlib import Path

import numpy as np
import pytest

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
REF = ROOT / "tests" / "reference" / "data"

MODELS = {
    "gait2392": DATA / "gait2392" / "subject01_simbody.osim",
    "gait10dof": DATA / "gait10dof18musc" / "subject01.osim",
    "hamner": DATA / "hamner" / "subject02_scaled.osim",
    "laiarnold": DATA / "opencap-dropjump" / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim",
    "arm26": DATA / "arm26" / "arm26.osim",
}


@functools.lru_cache(maxsize=None)
def load(name: str, muscles: bool = True):
    """Models are immutable, so tests share one instance per file."""
    import warnings

    import biomech

    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return biomech.load_model(MODELS[name], muscles=muscles)


def reference(name: str) -> dict:
    path = REF / name
    if not path.exists():
        pytest.fail(f"reference file {path} is missing; run the make_*.py script that writes it")
    with np.load(path, allow_pickle=False) as z:
        return {k: z[k] for k in z.files}
