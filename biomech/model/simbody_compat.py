"""Simbody's approximation of a coupled CustomJoint's velocity terms, for OpenSim parity.

OpenSim's CustomJoint is a Simbody ``MobilizedBody::FunctionBased``. Its ``buildHdot``
(Simbody ``MobilizedBodyImpl.h``) differentiates the rotation part ``W = [a1, R1 a2, R2 a3]``
as ``Wdot = [0, w1 x W2, w2 x W3]`` with ``w1 = W Fq (u0, 0, 0...)`` and
``w2 = W Fq (u0, u1, 0...)``: the angular velocity produced by the joint's first one and
first two mobilities. That is exact when mobility k drives rotation axis k (pelvis, hip),
but when one coordinate drives several rotation axes (the walker knee of the Rajagopal and
LaiArnold models: three rotations, all functions of ``knee_angle``) the exact terms are the
angular velocities of the first one and first two *axes*, and Simbody's across-joint angular
acceleration carries an extra ``Delta alpha = (Wdot_simbody - Wdot_exact) Fq u``.

biomech computes the exact dynamics. This module gives the correction that, added to the
Pinocchio accelerations of the joint's rotation dofs, reproduces OpenSim's numbers — used
only when a caller asks for OpenSim's behaviour (``simbody_compat=True``), and by the tests
that show this is the whole difference.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
import pinocchio as pin


@dataclass(frozen=True)
class _CoupledJoint:
    axes: np.ndarray  # (3, 3) rotation axes a1, a2, a3 (rows), unit, in F
    functions: tuple  # rotation functions (3,)
    axis_coord: np.ndarray  # (3,) user coordinate of each rotation axis (-1: constant)
    joint_coords: np.ndarray  # (N,) the joint's coordinates, Simbody's mobility order
    pin_dofs: np.ndarray  # (3,) Pinocchio dof of each rotation axis


def coupled_joints(model) -> list[_CoupledJoint]:
    """The CustomJoints where Simbody's Wdot differs from the exact one."""
    out = []
    cindex = {n: i for i, n in enumerate(model.coord_names)}
    for j in model.spec.joints:
        if j.osim_type != "CustomJoint":
            continue
        rots = [a for a in j.axes if a.kind == "rotation"]
        if len(rots) != 3:
            continue
        coords = [cindex[c] for c in j.coordinates]
        axis_coord = np.array([cindex[a.coordinate] if a.coordinate else -1 for a in rots])
        # Simbody's order assumption holds when rotation axis k is driven only by mobility k
        diagonal = all(axis_coord[k] < 0 or (k < len(coords) and axis_coord[k] == coords[k]) for k in range(3))
        if diagonal or np.any(axis_coord < 0):
            continue
        dofs = [model.pin.joints[model.pin.getJointId(f"{j.name}_{a.label}")].idx_v for a in rots]
        out.append(_CoupledJoint(np.array([a.axis for a in rots]), tuple(a.function for a in rots), axis_coord,
                                 np.array(coords), np.array(dofs)))
    return out


def simbody_acceleration_correction(model, q: np.ndarray, v: np.ndarray, joints=None) -> np.ndarray:
    """(n, npin) accelerations to add to ``a_pin`` so that Pinocchio reproduces Simbody's
    FunctionBased velocity terms; q, v (n, nq)."""
    q = np.atleast_2d(q)
    v = np.atleast_2d(v)
    out = np.zeros((q.shape[0], model.cmap.npin))
    for jt in (coupled_joints(model) if joints is None else joints):
        for k in range(q.shape[0]):
            s = np.array([f.value(q[k, c]) for f, c in zip(jt.functions, jt.axis_coord)])
            fq = np.array([f.d1(q[k, c]) for f, c in zip(jt.functions, jt.axis_coord)])  # d s_i / d its coordinate
            R1 = pin.exp3(jt.axes[0] * s[0])
            R2 = R1 @ pin.exp3(jt.axes[1] * s[1])
            W = np.column_stack([jt.axes[0], R1 @ jt.axes[1], R2 @ jt.axes[2]])
            N = jt.joint_coords.size
            # Fq: (3, N) partials of the rotation values w.r.t. the joint's mobilities
            Fq = np.zeros((3, N))
            for i in range(3):
                Fq[i, list(jt.joint_coords).index(jt.axis_coord[i])] = fq[i]
            u = v[k, jt.joint_coords]
            uv1 = np.zeros(N)
            uv1[0] = u[0]
            uv2 = u.copy()
            if N > 2:
                uv2[2] = 0.0
            w_sim1, w_sim2 = W @ Fq @ uv1, W @ Fq @ uv2
            sd = Fq @ u  # rate of each rotation value
            w_ex1 = W[:, 0] * sd[0]
            w_ex2 = w_ex1 + W[:, 1] * sd[1]
            dW = np.column_stack([np.zeros(3), np.cross(w_sim1 - w_ex1, W[:, 1]), np.cross(w_sim2 - w_ex2, W[:, 2])])
            dalpha = dW @ sd
            out[k, jt.pin_dofs] += np.linalg.solve(W, dalpha)
    return out
