"""Body constraints of a model (OpenSim 4.6's PointOnLineConstraint, PointConstraint,
WeldConstraint, ConstantDistanceConstraint; :class:`~biomech.spec.model.BodyConstraintSpec`):
position errors, their Jacobian in the user's coordinates and the acceleration bias, and
assembly (OpenSim's ``Model::assemble``).

Equations (world frame; ``x`` points, ``w`` angular velocities of the two bodies):

- point: ``x1 - x2 = 0`` (3);
- constant distance: ``|x1 - x2| - d = 0`` (1);
- point on line: ``n_i . (x_f - x_l) = 0``, i = 1, 2, with n_1, n_2 perpendicular to the line,
  fixed in the line body (2);
- weld: ``x1 - x2 = 0`` and ``log(R1^T R2) = 0`` (6; the rotation rows of the Jacobian are
  ``w2 - w1``, exact where the constraint holds).

Velocity level ``G(q) v = 0`` with ``G`` the Jacobian along the user's speeds (``compat``
gives OpenSim's speeds, see :mod:`biomech.model.joint_blocks`), acceleration level
``G a + b(q, v) = 0``. Coupler constraints are not here (``Model.apply_couplers``).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from biomech.errors import SolverError
from biomech.spec.model import GROUND

_LWA = pin.ReferenceFrame.LOCAL_WORLD_ALIGNED


def _skew(r):
    return np.array([[0, -r[2], r[1]], [r[2], 0, -r[0]], [-r[1], r[0], 0]])


def _perpendicular(d):
    a = np.array([1.0, 0, 0]) if abs(d[0]) < 0.9 else np.array([0, 1.0, 0])
    n1 = np.cross(d, a)
    n1 /= np.linalg.norm(n1)
    return n1, np.cross(d, n1)


def n_equations(model) -> int:
    return sum({"point": 3, "constant_distance": 1, "point_on_line": 2, "weld": 6}[c.kind]
               for c in model.spec.constraints)


def velocity_jacobian(model, q, compat: bool = False) -> np.ndarray:
    """(npin, nq) map from the user's speeds to Pinocchio's (``v_pin = J v``)."""
    eye = np.eye(model.nq)
    return np.stack([model.cmap.states(q, e, None, compat)[1] for e in eye], axis=1)


class _Frames:
    """Pinocchio kinematics of one state: a body's placement, point Jacobians and the
    accelerations at zero coordinate accelerations."""

    def __init__(self, model, q, v, compat):
        self.model, pm = model, model.pin
        self.d = model.data()
        qp, vp, ap = model.cmap.states(q, v, np.zeros(model.nq), compat)
        pin.forwardKinematics(pm, self.d, qp, vp, ap)
        pin.computeJointJacobians(pm, self.d, qp)
        pin.updateFramePlacements(pm, self.d)
        self.Jmap = velocity_jacobian(model, q, compat)

    def frame(self, body: str) -> int:
        return 0 if body == GROUND else int(self.model.body_frame_ids[self.model.body_index(body)])

    def pose(self, body: str, X_local: np.ndarray):
        M = self.d.oMf[self.frame(body)]
        return M.rotation @ X_local[:3, :3], M.rotation @ X_local[:3, 3] + M.translation

    def point(self, body: str, r_local: np.ndarray):
        """Position, Jacobian (3, nq) along the user speeds, velocity, bias acceleration
        of a point fixed in ``body``; and the body's angular Jacobian, velocity, bias."""
        pm, d = self.model.pin, self.d
        f = self.frame(body)
        M = d.oMf[f]
        r = M.rotation @ r_local
        J6 = pin.getFrameJacobian(pm, d, f, _LWA) @ self.Jmap
        V = pin.getFrameVelocity(pm, d, f, _LWA)
        A = pin.getFrameClassicalAcceleration(pm, d, f, _LWA)
        w, alpha = V.angular, A.angular
        Jp = J6[:3] - _skew(r) @ J6[3:]
        vel = V.linear + np.cross(w, r)
        acc = A.linear + np.cross(alpha, r) + np.cross(w, np.cross(w, r))
        return M.translation + r, Jp, vel, acc, J6[3:], w, alpha


def constraint_terms(model, q, v=None, compat: bool = False):
    """Position errors ``e`` (m,), Jacobian ``G`` (m, nq) along the user speeds and the
    acceleration bias ``b`` (m,) (``G a + b = 0``) at q, v (nq,)."""
    v = np.zeros(model.nq) if v is None else np.asarray(v, dtype=float)
    fr = _Frames(model, np.asarray(q, dtype=float), v, compat)
    E, G, B = [], [], []
    for c in model.spec.constraints:
        p = c.params
        if c.kind in ("point", "constant_distance"):
            x1, J1, v1, a1, *_ = fr.point(c.body1, c.X1[:3, :3] @ p["location1"] + c.X1[:3, 3])
            x2, J2, v2, a2, *_ = fr.point(c.body2, c.X2[:3, :3] @ p["location2"] + c.X2[:3, 3])
            r, rd, rdd, Jr = x1 - x2, v1 - v2, a1 - a2, J1 - J2
            if c.kind == "point":
                E.append(r), G.append(Jr), B.append(rdd)
            else:
                L = np.linalg.norm(r)
                n = r / L
                E.append([L - p["distance"]]), G.append(n[None] @ Jr)
                B.append([n @ rdd + (rd @ rd - (n @ rd) ** 2) / L])
        elif c.kind == "point_on_line":
            R1, _ = fr.pose(c.body1, c.X1)
            xl, Jl, vl, al, Jw, w, alpha = fr.point(c.body1, c.X1[:3, :3] @ p["point"] + c.X1[:3, 3])
            xf, Jf, vf, af, *_ = fr.point(c.body2, c.X2[:3, :3] @ p["follower"] + c.X2[:3, 3])
            r, rd, rdd = xf - xl, vf - vl, af - al
            for n_loc in _perpendicular(p["direction"]):
                n = R1 @ n_loc
                E.append([n @ r])
                G.append((n @ (Jf - Jl) + np.cross(n, r) @ Jw)[None])
                B.append([np.cross(alpha, n) @ r + np.cross(w, np.cross(w, n)) @ r
                          + 2 * np.cross(w, n) @ rd + n @ rdd])
        elif c.kind == "weld":
            R1, _ = fr.pose(c.body1, c.X1)
            R2, _ = fr.pose(c.body2, c.X2)
            x1, J1, _, a1, Jw1, _, al1 = fr.point(c.body1, c.X1[:3, 3])
            x2, J2, _, a2, Jw2, _, al2 = fr.point(c.body2, c.X2[:3, 3])
            E.append(x1 - x2), G.append(J1 - J2), B.append(a1 - a2)
            E.append(R1 @ pin.log3(R1.T @ R2)), G.append(Jw2 - Jw1), B.append(al2 - al1)
    if not E:
        return np.zeros(0), np.zeros((0, model.nq)), np.zeros(0)
    return np.concatenate(E), np.vstack(G), np.concatenate(B)


def coupler_jacobian(model, q) -> tuple[np.ndarray, np.ndarray]:
    """The free coordinates (not locked, not coupler-dependent) and ``C = dq/dz`` (nq, nz)."""
    dep = {model.coord_index(c.dependent) for c in model.couplers}
    free = np.array([i for i in range(model.nq) if i not in dep and not model.coord_locked[i]], dtype=int)
    C = np.zeros((model.nq, free.size))
    C[free, np.arange(free.size)] = 1.0
    col = {int(i): k for k, i in enumerate(free)}
    for c in model.couplers:
        i = model.coord_index(c.independent)
        if i in col:
            C[model.coord_index(c.dependent), col[i]] = c.scale_factor * float(c.function.d1(q[i]))
    return free, C


def assemble(model, q0, tol: float = 1e-12, max_iter: int = 50) -> np.ndarray:
    """OpenSim's ``Model::assemble``: the coordinates nearest ``q0`` (sum of squared changes
    of the free coordinates, rad and m alike) that satisfy every body constraint, couplers
    applied, locked coordinates held. Raises SolverError if it cannot."""
    q0 = model.apply_couplers(np.asarray(q0, dtype=float))
    q = q0.copy()
    for _ in range(max_iter):
        e, Gq, _ = constraint_terms(model, q)
        free, C = coupler_jacobian(model, q)
        J = Gq @ C
        z, z0 = q[free], q0[free]
        # min |z + dz - z0|^2  s.t.  e + J dz = 0
        dz = (z0 - z) - np.linalg.pinv(J) @ (J @ (z0 - z) + e)
        q[free] = z + dz
        q = model.apply_couplers(q)
        if np.abs(dz).max() < tol and np.abs(e).max() < tol:
            break
    e, _, _ = constraint_terms(model, q)
    if e.size and np.abs(e).max() > 1e-9:
        raise SolverError(f"{model.source}: assembly failed, constraint error {np.abs(e).max():.2e}")
    return q
