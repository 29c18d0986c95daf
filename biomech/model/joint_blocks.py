"""Joints whose pose is a nonlinear function of several coordinates (OpenSim 4.6's
ConstantCurvatureJoint and EllipsoidJoint; the ellipsoid part of ScapulothoracicJoint).

Such a joint becomes a *block* of six Pinocchio dofs: three prismatic joints along the
axes of the joint's parent frame F (the M origin ``p(q)`` in F), then three revolute joints
(the rotation ``R_FM(q)`` as an Euler sequence, ``order``). The block's dofs are functions
of all of the joint's coordinates, so its part of the coordinate map is a dense block:

- ``q_pin[block] = phi(q[coords])``,
- ``v_pin[block] = G(q) u``  with ``G`` (6, k),
- ``a_pin[block] = G(q) udot + b(q, u)``,
- generalized forces ``tau[coords] += G^T tau_pin[block]``.

Two meanings of the joint's speeds ``u`` (see docs/ARCHITECTURE.md):

- exact (default): ``u = dq/dt`` and the body moves as the derivative of its pose;
  ``G = d phi / dq`` and ``b = (dG/dt) u``.
- OpenSim (``compat=True``): the across-joint spatial velocity is OpenSim's ``V_FM = H(q) u``
  and its acceleration ``H udot + Hdot u`` (Simbody's mobilizer), whatever that is. For the
  EllipsoidJoint ``u`` is the angular velocity of M in F expressed in F (Simbody's
  ``MobilizedBody::Ellipsoid``); for the ConstantCurvatureJoint it is OpenSim's
  ``getConstantCurveJacobian``, whose columns are the M-frame components of the true
  derivative, used by Simbody as F-frame components, and ``Hdot = 0``
  (``ConstantCurvatureJoint.cpp``, ``multiplyByHDotMatrix``). The pin rates that give a
  wanted F-frame angular velocity ``w`` are ``E^-1 w`` with ``E`` the Euler chain's
  angular-velocity matrix; its own velocity product ``Edot theta_dot`` is taken out of the
  accelerations so that Pinocchio's body accelerations are OpenSim's.

All arrays carry a leading frame axis ``n``.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from biomech.errors import ModelError
from biomech.spec.functions import Function

_AXES = {"x": np.array([1.0, 0.0, 0.0]), "y": np.array([0.0, 1.0, 0.0]), "z": np.array([0.0, 0.0, 1.0])}


def _rot(axis: str, angle: np.ndarray) -> np.ndarray:
    """(n, 3, 3) rotations about a principal axis."""
    c, s = np.cos(angle), np.sin(angle)
    R = np.zeros(angle.shape + (3, 3))
    i = "xyz".index(axis)
    j, k = (i + 1) % 3, (i + 2) % 3
    R[..., i, i] = 1.0
    R[..., j, j] = c
    R[..., k, k] = c
    R[..., j, k] = -s
    R[..., k, j] = s
    return R


def euler_chain(order: str, theta: np.ndarray):
    """Rotation and angular-velocity matrix of a body-fixed Euler sequence.

    theta (n, 3) rad -> R (n, 3, 3) = R_a1(t1) R_a2(t2) R_a3(t3); E (n, 3, 3) whose columns
    are the axes in F, so that w_F = E theta_dot."""
    R1 = _rot(order[0], theta[:, 0])
    R12 = R1 @ _rot(order[1], theta[:, 1])
    R = R12 @ _rot(order[2], theta[:, 2])
    E = np.stack([np.broadcast_to(_AXES[order[0]], R1.shape[:-1]), R1 @ _AXES[order[1]], R12 @ _AXES[order[2]]], axis=-1)
    return R, E


def euler_velocity_product(E: np.ndarray, rates: np.ndarray) -> np.ndarray:
    """(n, 3) ``Edot theta_dot``: the chain's angular acceleration at zero rate accelerations."""
    a1, a2, a3 = E[..., 0], E[..., 1], E[..., 2]
    w1 = a1 * rates[:, :1]
    w12 = w1 + a2 * rates[:, 1:2]
    return np.cross(w1, a2) * rates[:, 1:2] + np.cross(w12, a3) * rates[:, 2:3]


@dataclass(frozen=True)
class JointBlock:
    """A multi-coordinate joint in the coordinate map: ``pin_dofs`` (6,) Pinocchio dof
    indices (translations x, y, z in F, then the rotations of ``order``), ``coords`` (3,)
    user coordinate indices (the joint's first three)."""

    name: str
    kind: str  # 'constant_curvature' | 'ellipsoid'
    pin_dofs: np.ndarray
    coords: np.ndarray
    order: str
    params: tuple  # constant_curvature: (neutral (3,), length); ellipsoid: (radii (3,),)

    # ------------------------------------------------------------------ poses
    def angles(self, q: np.ndarray) -> np.ndarray:
        """(n, 3) Euler angles of R_FM for the joint's coordinates q (n, 3)."""
        if self.kind == "constant_curvature":
            return q + self.params[0]
        return q

    def translation(self, q: np.ndarray) -> np.ndarray:
        """(n, 3) M origin in F."""
        if self.kind == "constant_curvature":
            return _cc_translation(self.angles(q), self.params[1])
        R, _ = euler_chain(self.order, q)
        return np.asarray(self.params[0]) * R[..., 2]

    def q_pin(self, q: np.ndarray) -> np.ndarray:
        """(n, 6) Pinocchio positions of the block."""
        return np.concatenate([self.translation(q), self.angles(q)], axis=1)

    # ------------------------------------------------------------- velocities
    def velocity_map(self, q: np.ndarray, u: np.ndarray, compat: bool):
        """``G`` (n, 6, 3) and the bias ``b`` (n, 6) such that ``v_pin = G u`` and
        ``a_pin = G udot + b``."""
        theta = self.angles(q)
        R, E = euler_chain(self.order, theta)
        if self.kind == "constant_curvature":
            if compat:
                S, L = _cc_opensim_jacobian(theta, self.params[1], R)
                Ei = np.linalg.inv(E)
                G = np.concatenate([L, Ei @ S], axis=1)
                rates = np.einsum("nij,nj->ni", G[:, 3:], u)
                b = np.concatenate([np.zeros_like(u), -np.einsum("nij,nj->ni", Ei, euler_velocity_product(E, rates))], 1)
                return G, b
            J = _cc_translation_jacobian(theta, R, E, self.params[1])
            G = np.concatenate([J, np.broadcast_to(np.eye(3), J.shape)], axis=1)
            h = 1e-5  # second directional derivative of p: central difference of the exact Jacobian
            Jp = _cc_translation_jacobian(*_with_chain(self.order, theta + h * u), self.params[1])
            Jm = _cc_translation_jacobian(*_with_chain(self.order, theta - h * u), self.params[1])
            b_lin = np.einsum("nij,nj->ni", Jp - Jm, u) / (2 * h)
            return G, np.concatenate([b_lin, np.zeros_like(u)], axis=1)
        # ellipsoid: p = radii * n, n = R e_z
        radii = np.asarray(self.params[0])
        nrm = R[..., 2]
        if compat:
            w = u  # Simbody: u is w_FM expressed in F
            Ei = np.linalg.inv(E)
            Grot = Ei
        else:
            w = np.einsum("nij,nj->ni", E, u)
            Ei = None
            Grot = np.broadcast_to(np.eye(3), E.shape)
        Wcols = E if not compat else np.broadcast_to(np.eye(3), E.shape)  # dw/du columns
        Glin = radii[:, None] * np.cross(np.swapaxes(Wcols, 1, 2), nrm[:, None, :]).transpose(0, 2, 1)
        G = np.concatenate([Glin, Grot], axis=1)
        if compat:
            rates = np.einsum("nij,nj->ni", Ei, u)
            b_rot = -np.einsum("nij,nj->ni", Ei, euler_velocity_product(E, rates))
            alpha0 = np.zeros_like(u)
        else:
            b_rot = np.zeros_like(u)
            alpha0 = euler_velocity_product(E, u)  # angular acceleration at udot = 0
        b_lin = radii * (np.cross(alpha0, nrm) + np.cross(w, np.cross(w, nrm)))
        return G, np.concatenate([b_lin, b_rot], axis=1)


def _with_chain(order, theta):
    R, E = euler_chain(order, theta)
    return theta, R, E


# ---------------------------------------------------------------- constant curvature
_BEND_LO, _BEND_HI = 0.001, 0.999  # OpenSim's "near vertical" thresholds on sin(theta)


def _cc_parts(theta):
    cx, sx = np.cos(theta[:, 0]), np.sin(theta[:, 0])
    cz, sz = np.cos(theta[:, 1]), np.sin(theta[:, 1])
    lin = np.stack([-sz, cx * cz, cz * sx], axis=1)  # R e_y
    dlin = np.zeros(theta.shape[:1] + (3, 3))  # [row, coordinate]
    dlin[:, :, 0] = np.stack([0 * cx, -sx * cz, cz * cx], axis=1)
    dlin[:, :, 1] = np.stack([-cz, -cx * sz, -sz * sx], axis=1)
    s = np.sqrt(lin[:, 0] ** 2 + lin[:, 2] ** 2)
    straight = (s < _BEND_LO) | (s > _BEND_HI)
    return lin, dlin, s, straight


def _cc_translation(theta, d):
    """OpenSim's ``ConstantCurvatureJoint::getTransform`` translation, (n, 3)."""
    lin, _, s, straight = _cc_parts(theta)
    ss = np.where(straight, 0.5, s)
    th = np.arcsin(ss)
    r = d / th
    hd = r - r * np.cos(th)
    bent = np.stack([hd * lin[:, 0] / ss, r * ss, hd * lin[:, 2] / ss], axis=1)
    return np.where(straight[:, None], d * lin, bent)


def _cc_dtranslation(theta, d):
    """OpenSim's ``dTranslation`` (n, 3, 3): d p / d theta in F on the bent branch."""
    lin, dlin, s, straight = _cc_parts(theta)
    ss = np.where(straight, 0.5, s)
    ds = (lin[:, 0, None] * dlin[:, 0] + lin[:, 2, None] * dlin[:, 2]) / ss[:, None]
    th = np.arcsin(ss)
    dth = ds / np.sqrt(1.0 - ss * ss)[:, None]
    r = d / th
    dr = (-d / (th * th))[:, None] * dth
    hd = r - r * np.cos(th)
    dhd = dr + (r * np.sin(th))[:, None] * dth - dr * np.cos(th)[:, None]
    dvd = (r * np.cos(th))[:, None] * dth + dr * ss[:, None]
    dT = np.empty_like(dlin)
    for row in (0, 2):
        dT[:, row] = ((lin[:, row] / ss)[:, None] * dhd + (hd / ss)[:, None] * dlin[:, row]
                      - (hd * lin[:, row] / (ss * ss))[:, None] * ds)
    dT[:, 1] = dvd
    return dT, straight


def _cc_translation_jacobian(theta, R, E, d):
    """Exact d p / d theta (n, 3, 3) in F (both of OpenSim's branches)."""
    dT, straight = _cc_dtranslation(theta, d)
    p_straight = d * R[..., 1]
    J_straight = np.cross(np.swapaxes(E, 1, 2), p_straight[:, None, :]).transpose(0, 2, 1)
    return np.where(straight[:, None, None], J_straight, dT)


def _cc_opensim_jacobian(theta, d, R):
    """OpenSim's ``getConstantCurveJacobian``: angular rows S (n, 3, 3) and linear rows
    L (n, 3, 3), both used by Simbody as F-frame components."""
    c1, s1 = np.cos(theta[:, 1]), np.sin(theta[:, 1])
    c2, s2 = np.cos(theta[:, 2]), np.sin(theta[:, 2])
    S = np.zeros(theta.shape[:1] + (3, 3))
    S[:, 0, 0], S[:, 0, 1] = c1 * c2, -s2
    S[:, 1, 0], S[:, 1, 2] = -s1, 1.0
    S[:, 2, 0], S[:, 2, 1] = c1 * s2, c2
    dT, straight = _cc_dtranslation(theta, d)
    L_bent = np.swapaxes(R, 1, 2) @ dT
    p = d * R[..., 1]
    L_straight = 0.5 * np.cross(np.swapaxes(S, 1, 2), p[:, None, :]).transpose(0, 2, 1)
    return S, np.where(straight[:, None, None], L_straight, L_bent)


class BlockDof(Function):
    """Stands for a block dof in the coordinate map's one-coordinate tables: such a dof is a
    function of several coordinates, so any code that evaluates it as a function of one
    coordinate is not block-aware and gets a clear error instead of a wrong number."""

    kind = "BlockDof"

    def __init__(self, joint: str):
        self.joint = joint

    def _refuse(self, *_):
        raise ModelError(f"joint {self.joint!r} moves as a function of several coordinates "
                         "(ConstantCurvatureJoint, EllipsoidJoint or ScapulothoracicJoint), which this "
                         "computation does not support yet")

    value = d1 = d2 = value_d1_d2 = _refuse

    def to_dict(self):
        self._refuse()


@dataclass(frozen=True)
class AngularVelocitySpeeds:
    """A BallJoint's or FreeJoint's rotation (three identity dofs, body-fixed X-Y-Z): its pose
    is in the one-coordinate map, but OpenSim's generalized speeds are Simbody's (``Ball``,
    ``Free`` mobilizers): the angular velocity of M in F expressed in F, not the angle rates.
    With ``compat=True`` the rates are ``E^-1 u`` and the accelerations ``E^-1 (udot - Edot
    theta_dot)``; without, the speeds are the rates (exact for ``u = dq/dt``)."""

    name: str
    pin_dofs: np.ndarray  # (3,)
    coords: np.ndarray  # (3,)

    def velocity_map(self, q: np.ndarray, u: np.ndarray):
        """``G`` (n, 3, 3) and bias (n, 3) of the OpenSim speeds: rates = G u, rate
        accelerations = G udot + b."""
        _, E = euler_chain("xyz", q)
        Ei = np.linalg.inv(E)
        rates = np.einsum("nij,nj->ni", Ei, u)
        return Ei, -np.einsum("nij,nj->ni", Ei, euler_velocity_product(E, rates))
