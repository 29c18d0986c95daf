"""Compliant contact between spheres and half-spaces (the ground), as OpenSim models it.

Geometry (Simbody ``ContactGeometry``): a half-space is solid on the x > 0 side of its frame, so
its outward normal is ``n = -x``; a sphere of radius R centred at c is indented by
``d = R - (c - p0) . n``. The contact point is half-way through the overlap,
``c - (R - d/2) n`` (both models place it there for equal stiffness), and ``v`` is the sphere
body's velocity there relative to the half-space's body, ``v_n = -v . n`` (positive when
approaching), ``v_t`` its tangential part.

``HuntCrossleyForce`` (Simbody ``HuntCrossleyForceImpl::calcForce``): for surfaces with
stiffnesses K1, K2 (as in the .osim file; Simbody keeps ``k_i = K_i^(2/3)``) and dissipations
c1, c2, ``s1 = k2/(k1 + k2)``, ``k = k1 s1``,
``c = c1 s1 + c2 (1 - s1)``; Hertz ``f_H = 4/3 k d sqrt(R k d)`` (d > 0), ``f = f_H (1 + 3/2 c v_n)``,
normal force f, where Simbody stops at the first touching pair with ``f <= 0`` (in the order
of the force's geometry list) and applies neither it nor the later pairs of that force; friction with the harmonic means of the coefficients
``mu = 2 m1 m2/(m1 + m2)``, ``v_r = |v_t|/v_trans``,
``f_f = f (min(v_r, 1)(mu_d + 2(mu_s - mu_d)/(1 + v_r^2)) + mu_v |v_t|)`` opposing the slip.
Every sphere of a contact set touches every half-space of the same set (sphere-sphere pairs are
not evaluated).

``SmoothSphereHalfSpaceForce`` (Simbody ``SmoothSphereHalfSpaceForceImpl::calcForce``, Serrancoli
& Falisse): ``k = 1/2 stiffness^(2/3)``, ``f_H = 4/3 k sqrt(R k) (d^2 + cf)^(3/4)
(1/2 + 1/2 tanh(b_d d))``, ``f = f_H (1 + 3/2 c v_n)(1/2 + 1/2 tanh(b_v (v_n + 2/(3c))))``,
``|v_t|`` replaced by ``sqrt(|v_t|^2 + cf)`` in the friction law above.

Forces are returned as wrenches on the sphere bodies (and their opposites on the half-space
bodies, ground excluded) for :class:`~biomech.forward.bodies.BodyFrames`.
"""
from __future__ import annotations

import numpy as np

from biomech.errors import ModelError
from biomech.forward.bodies import cross


def _harmonic(a, b):
    with np.errstate(invalid="ignore", divide="ignore"):
        return np.where((a != 0) | (b != 0), 2.0 * a * b / (a + b), 0.0)


class ContactModel:
    """All sphere/half-space pairs of the model's HuntCrossleyForces and
    SmoothSphereHalfSpaceForces (:class:`~biomech.io.osim_forces.ForceSpecs`)."""

    def __init__(self, model, forces):
        geom = forces.geometry
        self.names = []
        self.group_names = []  # one per HuntCrossleyForce (its pairs are evaluated in order)
        rows = []  # (name, kind, sphere geometry, half-space geometry, params...)
        for hc in forces.hunt_crossley:
            members = []
            for prm in hc.parameters:
                for gname in prm.geometry:
                    members.append((gname, prm))
            spheres = [(g, p) for g, p in members if geom[g].kind == "ContactSphere"]
            planes = [(g, p) for g, p in members if geom[g].kind == "ContactHalfSpace"]
            for gs, ps in spheres:
                for gh, ph in planes:
                    if geom[gs].body == geom[gh].body:
                        continue
                    # Simbody stores stiffness^(2/3) per surface (HuntCrossleyForceImpl::Parameters)
                    ks, kh = ps.stiffness ** (2.0 / 3.0), ph.stiffness ** (2.0 / 3.0)
                    s1 = kh / (ks + kh) if (ks + kh) > 0 else 0.5
                    rows.append(dict(name=f"{hc.name}.{gs}.{gh}", smooth=False, sphere=geom[gs], plane=geom[gh],
                                     group=len(self.group_names),
                                     k=ks * s1, c=ps.dissipation * s1 + ph.dissipation * (1 - s1),
                                     us=_harmonic(ps.static_friction, ph.static_friction),
                                     ud=_harmonic(ps.dynamic_friction, ph.dynamic_friction),
                                     uv=_harmonic(ps.viscous_friction, ph.viscous_friction),
                                     vt=hc.transition_velocity, cf=0.0, bd=0.0, bv=0.0))
            self.group_names.append(hc.name)
        for sm in forces.smooth_contacts:
            rows.append(dict(name=sm.name, smooth=True, group=-1, sphere=geom[sm.sphere], plane=geom[sm.half_space],
                             k=0.5 * sm.stiffness ** (2.0 / 3.0), c=sm.dissipation, us=sm.static_friction,
                             ud=sm.dynamic_friction, uv=sm.viscous_friction, vt=sm.transition_velocity,
                             cf=sm.constant_contact_force, bd=sm.hertz_smoothing, bv=sm.hunt_crossley_smoothing))
        for r in rows:
            if r["vt"] <= 0:
                raise ModelError(f"{model.source}: contact {r['name']!r}: transition_velocity must be positive")
        self.n = len(rows)
        self.names = tuple(r["name"] for r in rows)

        def slot(body):
            return 0 if body == "ground" else 1 + model.body_index(body)

        self.sphere_slot = np.array([slot(r["sphere"].body) for r in rows], dtype=int)
        self.plane_slot = np.array([slot(r["plane"].body) for r in rows], dtype=int)
        self.center_local = np.array([r["sphere"].X_body_geometry[:3, 3] for r in rows], dtype=float).reshape(-1, 3)
        self.radius = np.array([r["sphere"].radius for r in rows], dtype=float)
        self.plane_point = np.array([r["plane"].X_body_geometry[:3, 3] for r in rows], dtype=float).reshape(-1, 3)
        self.plane_x = np.array([r["plane"].X_body_geometry[:3, 0] for r in rows], dtype=float).reshape(-1, 3)
        for key in ("k", "c", "us", "ud", "uv", "vt", "cf", "bd", "bv"):
            setattr(self, key, np.array([float(r[key]) for r in rows], dtype=float))
        self.smooth = np.array([r["smooth"] for r in rows], dtype=bool)
        self.group = np.array([r["group"] for r in rows], dtype=int)
        # the pairs of each HuntCrossleyForce after the first (k, later) mask
        self._later = (self.group[:, None] == self.group[None, :]) & (self.group[:, None] >= 0) & (
            np.arange(self.n)[None, :] > np.arange(self.n)[:, None])
        self.any_smooth = bool(self.smooth.any())
        self.all_on_ground = bool(np.all(self.plane_slot == 0))
        self.empty = self.n == 0

    def _geometry(self, X, twists):
        """Depth (k,), contact point (k, 3), outward normal (k, 3) and the sphere body's velocity
        relative to the half-space's there (k, 3)."""
        Xs = X[self.sphere_slot]
        Xp = X[self.plane_slot]
        c = np.einsum("kij,kj->ki", Xs[:, :3, :3], self.center_local) + Xs[:, :3, 3]
        p0 = np.einsum("kij,kj->ki", Xp[:, :3, :3], self.plane_point) + Xp[:, :3, 3]
        n = -np.einsum("kij,kj->ki", Xp[:, :3, :3], self.plane_x)  # outward normal of the half-space
        depth = self.radius - np.einsum("ki,ki->k", c - p0, n)
        point = c - (self.radius - 0.5 * depth)[:, None] * n
        vs = twists[self.sphere_slot]
        vp = twists[self.plane_slot]
        v = vs[:, :3] + cross(vs[:, 3:], point) - (vp[:, :3] + cross(vp[:, 3:], point))
        return depth, point, n, v

    def _law(self, depth, v, n):
        """Force (..., k, 3) on the sphere bodies for depths (..., k) and relative velocities
        (..., k, 3) (leading axes: perturbed copies for the Jacobian)."""
        vn_out = np.einsum("...i,...i->...", v, n)
        vn = -vn_out  # approach speed
        vt = v - vn_out[..., None] * n
        vt2 = np.einsum("...i,...i->...", vt, vt)
        f = np.zeros(depth.shape)
        vslip = np.sqrt(vt2)
        if np.any(~self.smooth):
            hc = ~self.smooth
            d = np.maximum(depth, 0.0)
            fh = (4.0 / 3.0) * self.k * d * np.sqrt(self.radius * self.k * d)
            fhc = fh * (1.0 + 1.5 * self.c * vn)
            # Simbody's calcForce *returns* at the first touching pair whose force is not
            # positive (a sphere leaving fast): that pair and every later pair of the same
            # HuntCrossleyForce apply nothing
            stop = hc & (depth > 0) & (fhc <= 0)
            dead = stop | ((stop.astype(float) @ self._later.astype(float)) > 0)
            f = np.where(hc & ~dead, np.maximum(fhc, 0.0), f)
        if self.any_smooth:
            sm = self.smooth
            fh = ((4.0 / 3.0) * self.k * np.sqrt(self.radius * self.k)
                  * (depth * depth + self.cf) ** 0.75 * (0.5 + 0.5 * np.tanh(self.bd * depth)))
            with np.errstate(divide="ignore"):
                cut = np.where(self.c > 0, vn + 2.0 / (3.0 * np.where(self.c > 0, self.c, 1.0)), np.inf)
            fs = fh * (1.0 + 1.5 * self.c * vn) * (0.5 + 0.5 * np.tanh(self.bv * cut))
            f = np.where(sm, fs, f)
            vslip = np.where(sm, np.sqrt(vt2 + self.cf), vslip)
        vrel = vslip / self.vt
        ff = f * (np.minimum(vrel, 1.0) * (self.ud + 2.0 * (self.us - self.ud) / (1.0 + vrel * vrel))
                  + self.uv * vslip)
        tdir = vt / np.where(vslip > 0, vslip, 1.0)[..., None]
        return f[..., None] * n - ff[..., None] * tdir

    def evaluate(self, X: np.ndarray, twists: np.ndarray):
        """Contact wrenches at placements X (n_slots, 4, 4) and body twists (n_slots, 6).

        Returns ``(slots, W, normal)``: body slots (k,), wrenches (k, 6) in ground about the
        origin, and each pair's force on its sphere body in ground (n_pairs, 3)."""
        depth, point, n, v = self._geometry(X, twists)
        F = self._law(depth, v, n)  # on the sphere's body
        W = np.concatenate([F, cross(point, F)], axis=1)
        if self.all_on_ground:
            return self.sphere_slot, W, F
        return np.concatenate([self.sphere_slot, self.plane_slot]), np.concatenate([W, -W]), F

    def derivatives(self, X: np.ndarray, twists: np.ndarray):
        """For the Jacobian: contact points (k, 3), dF/dc (k, 3, 3) (the force's change with the
        sphere centre, through the depth: -dF/dd n^T) and dF/dv (k, 3, 3), by central
        differences of the contact law alone (one batched call)."""
        depth, point, n, v = self._geometry(X, twists)
        hd = 1e-9
        hv = 1e-7 * np.maximum(1.0, np.abs(v).max())
        D = np.tile(depth, (8, 1))
        V = np.tile(v, (8, 1, 1))
        D[0] += hd
        D[1] -= hd
        for i in range(3):
            V[2 + 2 * i, :, i] += hv
            V[3 + 2 * i, :, i] -= hv
        F = self._law(D, V, n)
        dF_dd = (F[0] - F[1]) / (2 * hd)
        dF_dv = np.stack([(F[2 + 2 * i] - F[3 + 2 * i]) / (2 * hv) for i in range(3)], axis=-1)
        return point, -dF_dd[:, :, None] * n[:, None, :], dF_dv
