"""Rigid transforms as OpenSim describes them (4x4 homogeneous matrices, body-fixed X-Y-Z angles)."""
from __future__ import annotations

import numpy as np


def rotation_body_fixed_xyz(angles) -> np.ndarray:
    """R = Rx(a1) Ry(a2) Rz(a3) (OpenSim's setRotationToBodyFixedXYZ); angles in rad."""
    a, b, c = angles
    ca, sa, cb, sb, cc, sc = np.cos(a), np.sin(a), np.cos(b), np.sin(b), np.cos(c), np.sin(c)
    rx = np.array([[1, 0, 0], [0, ca, -sa], [0, sa, ca]])
    ry = np.array([[cb, 0, sb], [0, 1, 0], [-sb, 0, cb]])
    rz = np.array([[cc, -sc, 0], [sc, cc, 0], [0, 0, 1]])
    return rx @ ry @ rz


def transform(rotation: np.ndarray, translation) -> np.ndarray:
    """4x4 homogeneous transform from a (3, 3) rotation and a (3,) translation."""
    X = np.eye(4)
    X[:3, :3] = rotation
    X[:3, 3] = translation
    return X
