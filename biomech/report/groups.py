"""Muscle groups of the comparisons (formulations, tracking): triceps surae, quadriceps, hamstrings,
hip flexors, gluteals and dorsiflexors, by muscle name in the gait2392 / Hamner (``med_gas_r``) and the
Rajagopal / LaiArnold (``gasmed_r``) naming."""
from __future__ import annotations

import numpy as np

#: group -> name stems (the muscle name without its ``_r`` / ``_l`` side suffix)
MUSCLE_GROUPS = {
    "triceps surae": ("soleus", "med_gas", "lat_gas", "gasmed", "gaslat"),
    "quadriceps": ("rect_fem", "vas_med", "vas_int", "vas_lat", "recfem", "vasmed", "vasint", "vaslat"),
    "hamstrings": ("semimem", "semiten", "bifemlh", "bifemsh", "bflh", "bfsh"),
    "hip flexors": ("iliacus", "psoas"),
    "gluteals": ("glut_max1", "glut_max2", "glut_max3", "glut_med1", "glut_med2", "glut_med3",
                 "glut_min1", "glut_min2", "glut_min3", "glmax1", "glmax2", "glmax3", "glmed1", "glmed2",
                 "glmed3", "glmin1", "glmin2", "glmin3"),
    "dorsiflexors": ("tib_ant", "ext_dig", "ext_hal", "per_tert", "tibant", "edl", "ehl"),
}


def _stem_side(name: str) -> tuple[str, str]:
    for side in ("r", "l"):
        if name.endswith("_" + side):
            return name[:-2], side
    return name, ""


def group_members(muscle_names, side: str = "r") -> dict[str, np.ndarray]:
    """Indices (into ``muscle_names``) of each group's muscles on ``side`` ('r' or 'l'; '' for
    models without sides). Groups with no muscle in the model are left out."""
    out = {}
    stems = [_stem_side(n) for n in muscle_names]
    for group, names in MUSCLE_GROUPS.items():
        idx = [i for i, (stem, s) in enumerate(stems) if stem in names and (s == side or not side)]
        if idx:
            out[group] = np.array(idx, dtype=int)
    return out


def group_sum(values: np.ndarray, members: np.ndarray) -> np.ndarray:
    """Sum over a group's muscles of values (n, nm) -> (n,) (forces, N)."""
    return np.asarray(values, float)[:, members].sum(axis=1)


def group_mean(values: np.ndarray, members: np.ndarray, weights: np.ndarray) -> np.ndarray:
    """Weighted mean over a group's muscles of values (n, nm) -> (n,), weights (nm,) (for
    activations and normalized fiber lengths: the maximum isometric forces)."""
    w = np.asarray(weights, float)[members]
    return np.asarray(values, float)[:, members] @ (w / w.sum())
