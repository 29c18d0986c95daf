"""Body frames at one state: placements, point velocities, and wrenches as generalized forces.

Forces that act on bodies (external loads, contact, point-to-point springs, point and torque
actuators) enter the equations of motion as ``tau_pin = sum_b (J_b^T W_b)``, with ``W_b`` the
wrench on body b in ground axes about the ground origin and ``J_b`` Pinocchio's world
(spatial) joint Jacobian restricted to the dofs that move body b. Slot 0 is ground, slot
``1 + b`` model body b.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin


class BodyFrames:
    """Which Pinocchio dofs move each body slot, and the frame ids to read placements from."""

    def __init__(self, model):
        pm = model.pin
        self.frame_ids = [0] + [int(f) for f in model.body_frame_ids]
        self.n_slots = len(self.frame_ids)
        self.support = np.zeros((self.n_slots, model.cmap.npin))
        for s, fid in enumerate(self.frame_ids):
            if s == 0:
                continue
            for j in pm.supports[pm.frames[fid].parentJoint]:
                if j > 0:
                    self.support[s, pm.joints[j].idx_v] = 1.0

    def placements(self, data: pin.Data) -> np.ndarray:
        """(n_slots, 4, 4) after ``updateFramePlacements``."""
        oMf = data.oMf
        return np.array([oMf[f].homogeneous for f in self.frame_ids])

    def generalized(self, slots: np.ndarray, W: np.ndarray, J: np.ndarray) -> np.ndarray:
        """tau_pin (npin,) of wrenches W (k, 6) [force, moment about the ground origin] on the
        body slots ``slots`` (k,); ground (slot 0) receives nothing."""
        return ((W @ J) * self.support[slots]).sum(axis=0)

    def twists(self, J: np.ndarray, v_pin: np.ndarray) -> np.ndarray:
        """(n_slots, 6) spatial velocity [linear at the ground origin, angular] of every slot."""
        return self.support @ (J * v_pin).T

    @staticmethod
    def point_velocity(twist: np.ndarray, p: np.ndarray) -> np.ndarray:
        """Velocity (k, 3) of ground points p (k, 3) fixed in bodies with twists (k, 6)."""
        return twist[:, :3] + cross(twist[:, 3:], p)


def cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """Row-wise cross product of (k, 3) arrays (np.cross without its overhead)."""
    out = np.empty(np.broadcast_shapes(a.shape, b.shape))
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out
