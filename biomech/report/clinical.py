"""Clinical names and signs of the report's kinematic and kinetic variables.

A model coordinate maps to a clinical variable (``"Knee flexion (+) / extension"``) through a
sign: the factor that turns the model's value into the clinical convention (Vicon Plug-in Gait,
pyCGM2): flexion, adduction, internal rotation, dorsiflexion, inversion, anterior pelvic tilt,
pelvis up and forward on the side shown are positive. Moments are internal moments, extensor,
abductor, internal rotator and plantarflexor positive (the labs' convention); powers are
generation (+) / absorption (-) and need no sign.

Where a coordinate's sign differs between models the sign is read from the model's range:
gait2392's knee_angle spans [-120, 10] deg (flexion negative), Rajagopal's and LaiArnold's
[0, 120] deg (flexion positive).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class ClinicalVariable:
    """One plotted variable of one side: ``coordinate`` (the model's name), ``title`` (the
    clinical name with its positive direction), ``angle_sign`` (model -> clinical factor of the
    angle) and ``moment_sign`` / ``moment_title`` of its internal moment."""

    key: str
    coordinate: str
    title: str
    angle_sign: float
    moment_title: str
    moment_sign: float
    plane: str


# stem -> (key, angle title, moment title, angle sign, moment sign relative to the angle, plane)
_TABLE = {
    "pelvis_tilt": ("pelvic_tilt", "Pelvic tilt: anterior (+) / posterior", "", -1.0, 0.0, "sagittal"),
    "pelvis_list": ("pelvic_obliquity", "Pelvic obliquity: up (+) / down", "", None, 0.0, "frontal"),
    "pelvis_rotation": ("pelvic_rotation", "Pelvic rotation: forward (+) / backward", "", None, 0.0, "transverse"),
    "hip_flexion": ("hip_flexion", "Hip flexion (+) / extension", "Hip moment: extensor (+) / flexor", 1.0, -1.0,
                    "sagittal"),
    "hip_adduction": ("hip_adduction", "Hip adduction (+) / abduction", "Hip moment: abductor (+) / adductor",
                      1.0, -1.0, "frontal"),
    "hip_rotation": ("hip_rotation", "Hip rotation: internal (+) / external",
                     "Hip moment: internal rotator (+) / external", 1.0, 1.0, "transverse"),
    "knee_angle": ("knee_flexion", "Knee flexion (+) / extension", "Knee moment: extensor (+) / flexor", None, -1.0,
                   "sagittal"),
    "knee_flexion": ("knee_flexion", "Knee flexion (+) / extension", "Knee moment: extensor (+) / flexor", None,
                     -1.0, "sagittal"),
    "knee_adduction": ("knee_adduction", "Knee adduction (+) / abduction", "Knee moment: abductor (+) / adductor",
                       1.0, -1.0, "frontal"),
    "knee_rotation": ("knee_rotation", "Knee rotation: internal (+) / external",
                      "Knee moment: internal rotator (+) / external", 1.0, 1.0, "transverse"),
    "ankle_angle": ("ankle_dorsiflexion", "Ankle dorsiflexion (+) / plantarflexion",
                    "Ankle moment: plantarflexor (+) / dorsiflexor", 1.0, -1.0, "sagittal"),
    "subtalar_angle": ("subtalar_inversion", "Subtalar inversion (+) / eversion",
                       "Subtalar moment: evertor (+) / invertor", 1.0, -1.0, "frontal"),
}
#: the order of the kinematics and kinetics panels (rows: pelvis, hip, knee, ankle)
PANEL_ORDER = ("pelvic_tilt", "pelvic_obliquity", "pelvic_rotation", "hip_flexion", "hip_adduction", "hip_rotation",
               "knee_flexion", "knee_adduction", "knee_rotation", "ankle_dorsiflexion", "subtalar_inversion",
               "foot_progression")
FOOT_PROGRESSION = "Foot progression: internal (+) / external"


def _flexion_sign(coord_range) -> float:
    """+1 when the model's flexion is positive (range mostly above zero), else -1."""
    lo, hi = (float(x) for x in coord_range)
    return 1.0 if abs(hi) >= abs(lo) else -1.0


def clinical_variables(coord_names, coord_range, side: str) -> list[ClinicalVariable]:
    """The clinical variables of ``side`` ('r' or 'l') the model has, in :data:`PANEL_ORDER`.
    Pelvic obliquity and rotation are of the pelvis on that side (OpenSim's pelvis_list and
    pelvis_rotation are positive when the right side goes down and forward)."""
    out = {}
    for i, name in enumerate(coord_names):
        stem = name[:-2] if name.endswith(("_r", "_l")) else name
        if stem not in _TABLE or (name.endswith(("_r", "_l")) and not name.endswith("_" + side)):
            continue
        key, title, mtitle, sign, msign, plane = _TABLE[stem]
        if stem == "pelvis_list":
            sign = -1.0 if side == "r" else 1.0
        elif stem == "pelvis_rotation":
            sign = 1.0 if side == "r" else -1.0
        elif sign is None:
            sign = _flexion_sign(np.asarray(coord_range)[i])
        if key not in out:
            out[key] = ClinicalVariable(key, name, title, sign, mtitle, sign * msign, plane)
    return [out[k] for k in PANEL_ORDER if k in out]


def side_name(side: str) -> str:
    return {"r": "right", "l": "left"}.get(side, side or "both")


#: the lab convention: red = left, green = right
SIDE_COLORS = {"l": "#d62728", "r": "#2ca02c", "": "#333333"}
