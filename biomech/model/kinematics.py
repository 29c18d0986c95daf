"""Forward kinematics on the user's coordinates: body and marker poses in ground."""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from biomech.model.model import Model


def _as_frames(q: np.ndarray, nq: int) -> tuple[np.ndarray, bool]:
    q = np.asarray(q, dtype=float)
    single = q.ndim == 1
    q = q.reshape(-1, nq)
    return q, single


def body_poses(model: Model, q: np.ndarray, data: pin.Data | None = None):
    """Positions and orientations of every body frame in ground.

    Parameters
    ----------
    q : (nq,) or (n_frames, nq) coordinates (rad, m).

    Returns
    -------
    position : (n_frames, n_bodies, 3) m, body frame origins in ground.
    rotation : (n_frames, n_bodies, 3, 3), R with v_ground = R @ v_body.
    (The frame axis is dropped for a single pose.)
    """
    q, single = _as_frames(q, model.nq)
    d = data or model.data()
    qp = model.cmap.q_pin(q)
    nb = len(model.body_names)
    pos = np.empty((q.shape[0], nb, 3))
    rot = np.empty((q.shape[0], nb, 3, 3))
    fids = model.body_frame_ids
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(model.pin, d, qp[k])
        for b, f in enumerate(fids.tolist()):
            M = d.oMf[f]
            pos[k, b] = M.translation
            rot[k, b] = M.rotation
    return (pos[0], rot[0]) if single else (pos, rot)


def marker_positions(model: Model, q: np.ndarray, data: pin.Data | None = None) -> np.ndarray:
    """Model marker positions in ground, (n_frames, n_markers, 3) m ((n_markers, 3) for one pose)."""
    q, single = _as_frames(q, model.nq)
    d = data or model.data()
    qp = model.cmap.q_pin(q)
    out = np.empty((q.shape[0], len(model.marker_names), 3))
    for k in range(q.shape[0]):
        pin.framesForwardKinematics(model.pin, d, qp[k])
        for i, f in enumerate(model.marker_frame_ids.tolist()):
            M = d.oMf[f]
            out[k, i] = M.rotation @ model.marker_location[i] + M.translation
    return out[0] if single else out


def body_fixed_xyz(rotation: np.ndarray) -> np.ndarray:
    """Body-fixed X-Y-Z angles (rad) of rotation matrices (..., 3, 3), R = Rx(a) Ry(b) Rz(c),
    as OpenSim's ``convertRotationToBodyFixedXYZ`` returns them."""
    R = np.asarray(rotation)
    b = np.arcsin(np.clip(R[..., 0, 2], -1.0, 1.0))
    a = np.arctan2(-R[..., 1, 2], R[..., 2, 2])
    c = np.arctan2(-R[..., 0, 1], R[..., 0, 0])
    return np.stack([a, b, c], axis=-1)
