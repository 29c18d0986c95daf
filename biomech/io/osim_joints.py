"""OpenSim 4.6 joints whose pose is a nonlinear function of several coordinates:
ConstantCurvatureJoint, EllipsoidJoint, ScapulothoracicJoint (read into a
:class:`~biomech.spec.model.JointBlockSpec`; the kinematics are in
:mod:`biomech.model.joint_blocks`).

- ConstantCurvatureJoint (``ConstantCurvatureJoint.cpp``): coordinates x, z, y rotations;
  R_FM = Rx Rz Ry of (q + ``neutral_angle_x_z_y``); the M origin at the end of a circular arc
  of ``length`` bent towards R_FM e_y.
- EllipsoidJoint (Simbody ``MobilizedBody::Ellipsoid``): R_FM = body-fixed X-Y-Z of q; the M
  origin on the ellipsoid of ``radii_x_y_z`` where its normal is M's z axis.
- ScapulothoracicJoint (``ScapulothoracicJoint.cpp``): an ellipsoid (radii swapped to
  y, x, z) in F rotated by pi/2 about z, then the winging pin about
  ``scapula_winging_axis_direction`` through ``scapula_winging_axis_origin``, four
  coordinates (abduction, elevation, upward rotation, winging).
"""
from __future__ import annotations

import numpy as np

from biomech.spec.functions import Linear
from biomech.spec.model import AxisSpec, JointBlockSpec

BLOCK_JOINTS = ("ConstantCurvatureJoint", "EllipsoidJoint", "ScapulothoracicJoint")


def _rz(angle: float) -> np.ndarray:
    c, s = np.cos(angle), np.sin(angle)
    X = np.eye(4)
    X[:2, :2] = [[c, -s], [s, c]]
    return X


def _frame_with_z(direction: np.ndarray, origin: np.ndarray) -> np.ndarray:
    """A transform whose z axis is ``direction`` (only the axis matters: it is used as
    W Rz(q) W^-1)."""
    z = direction / np.linalg.norm(direction)
    x = np.cross([0.0, 0.0, 1.0], z) if abs(z[2]) < 0.9 else np.cross(z, [0.0, 1.0, 0.0])
    x /= np.linalg.norm(x)
    X = np.eye(4)
    X[:3, :3] = np.column_stack([x, np.cross(z, x), z])
    X[:3, 3] = origin
    return X


def block_joint(reader, joint, jtype: str, who: str, cnames: list, X_P_F: np.ndarray, X_C_M: np.ndarray):
    """(axes, block, X_P_F, X_C_M) of a multi-coordinate joint; ``reader`` is the
    :class:`~biomech.io.osim.OsimReader` (for its number parsing and errors)."""
    need = 4 if jtype == "ScapulothoracicJoint" else 3
    if len(cnames) != need:
        raise reader.err(f"{who}: expected {need} coordinates, found {len(cnames)}")
    eye4 = np.eye(4)
    if jtype == "ConstantCurvatureJoint":
        neutral = reader._vec(joint, "neutral_angle_x_z_y", 3, default=(0, 0, 0), owner=who)
        length = reader._float(joint, "length", default=1.0, owner=who)
        if length <= 0:
            raise reader.err(f"{who}: <length> must be positive, got {length}")
        block = JointBlockSpec("constant_curvature", tuple(cnames), "xzy", (neutral, length), eye4)
        return [], block, X_P_F, X_C_M
    if jtype == "EllipsoidJoint":
        radii = reader._vec(joint, "radii_x_y_z", 3, owner=who)
        return [], JointBlockSpec("ellipsoid", tuple(cnames), "xyz", (radii,), eye4), X_P_F, X_C_M
    radii = reader._vec(joint, "thoracic_ellipsoid_radii_x_y_z", 3, owner=who)
    if not np.all(np.isfinite(radii)):
        raise reader.err(f"{who}: <thoracic_ellipsoid_radii_x_y_z> must hold 3 numbers")
    origin = reader._vec(joint, "scapula_winging_axis_origin", 2, default=(0, 0), owner=who)
    direction = reader._float(joint, "scapula_winging_axis_direction", default=0.0, owner=who)
    W = _frame_with_z(np.array([-np.sin(direction), np.cos(direction), 0.0]), np.array([origin[0], origin[1], 0.0]))
    block = JointBlockSpec("ellipsoid", tuple(cnames[:3]), "xyz", (radii[[1, 0, 2]],), _rz(-np.pi / 2) @ W)
    winging = AxisSpec("winging", "rotation", np.array([0.0, 0.0, 1.0]), Linear(1.0, 0.0), cnames[3])
    return [winging], block, X_P_F @ _rz(np.pi / 2), X_C_M @ W
