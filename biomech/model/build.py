"""Build a Pinocchio model and the coordinate map from a :class:`ModelSpec`.

Each OpenSim joint becomes a chain of one-dof Pinocchio joints, one per transform axis
that depends on a coordinate: the translations first (along axes fixed in the parent
joint frame F), then the rotations about unaligned axes in their body-fixed order. This
reproduces OpenSim's SpatialTransform ``X_FM = [R(s0 a1) R(s1 a2) R(s2 a3), s3 t1 + s4 t2 + s5 t3]``.
Constant axes are folded into the fixed placements between sub-joints. The intermediate
links are massless; the body's inertia is attached to the last sub-joint.
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin

from biomech.errors import ModelError
from biomech.model.coordinate_map import CoordinateMap
from biomech.model.model import Model
from biomech.spec.model import GROUND, ModelSpec


def _se3(X: np.ndarray) -> pin.SE3:
    return pin.SE3(np.array(X[:3, :3]), np.array(X[:3, 3]))


def _rot(axis: np.ndarray, angle: float) -> np.ndarray:
    return pin.exp3(np.asarray(axis, dtype=float) * float(angle))


def build_model(spec: ModelSpec, muscles=None) -> Model:
    """Turn a spec into a frozen :class:`Model` (muscles attached by the caller)."""
    m = pin.Model()
    m.name = spec.name
    m.gravity = pin.Motion(np.asarray(spec.gravity, dtype=float), np.zeros(3))
    coord_names = [c.name for c in spec.coordinates]
    cindex = {n: i for i, n in enumerate(coord_names)}

    body_joint = {GROUND: 0}
    body_place = {GROUND: pin.SE3.Identity()}
    body_frame = {GROUND: 0}
    pin_coord: list[int] = []
    functions = []
    bodies = {b.name: b for b in spec.bodies}

    for j in spec.joints:
        if j.parent not in body_joint:
            raise ModelError(f"{spec.source}: joint {j.name!r}: parent body {j.parent!r} is not placed yet")
        parent_jid = body_joint[j.parent]
        parent_frame = body_frame[j.parent]
        P = body_place[j.parent] * _se3(j.X_P_F)
        ordered = [a for a in j.axes if a.kind == "translation"] + [a for a in j.axes if a.kind == "rotation"]
        for a in ordered:
            if a.coordinate is None:
                c = float(a.function.value(0.0))
                if a.kind == "translation":
                    P = P * pin.SE3(np.eye(3), a.axis * c)
                else:
                    P = P * pin.SE3(_rot(a.axis, c), np.zeros(3))
                continue
            jm = (pin.JointModelPrismaticUnaligned(np.asarray(a.axis, dtype=float)) if a.kind == "translation"
                  else pin.JointModelRevoluteUnaligned(np.asarray(a.axis, dtype=float)))
            jid = m.addJoint(parent_jid, jm, P, f"{j.name}_{a.label}")
            parent_frame = m.addJointFrame(jid, parent_frame)
            parent_jid = jid
            P = pin.SE3.Identity()
            pin_coord.append(cindex[a.coordinate])
            functions.append(a.function)
        place = P * _se3(j.X_C_M).inverse()
        body = bodies[j.child]
        # appendBodyToJoint expects the inertia in the body frame and places it itself
        m.appendBodyToJoint(parent_jid, pin.Inertia(float(body.mass), body.com, body.inertia), place)
        body_frame[j.child] = m.addBodyFrame(j.child, parent_jid, place, parent_frame)
        body_joint[j.child] = parent_jid
        body_place[j.child] = place

    body_names = tuple(b.name for b in spec.bodies)  # OpenSim BodySet order
    marker_frames, marker_locs, marker_names = [], [], []
    for mk in spec.markers:
        if mk.body != GROUND and mk.body not in body_frame:
            raise ModelError(f"{spec.source}: marker {mk.name!r} is on body {mk.body!r}, which does not exist")
        marker_names.append(mk.name)
        marker_frames.append(body_frame[mk.body])
        marker_locs.append(mk.location)

    cs = spec.coordinates
    return Model(
        name=spec.name, source=spec.source, pin=m,
        cmap=CoordinateMap(pin_coord, functions, len(coord_names)),
        coord_names=tuple(coord_names),
        coord_motion=tuple(c.motion for c in cs),
        coord_joint=tuple(c.joint for c in cs),
        coord_range=np.array([c.range for c in cs], dtype=float).reshape(-1, 2),
        coord_default=np.array([c.default for c in cs], dtype=float),
        coord_default_speed=np.array([c.default_speed for c in cs], dtype=float),
        coord_locked=np.array([c.locked for c in cs], dtype=bool),
        coord_clamped=np.array([c.clamped for c in cs], dtype=bool),
        couplers=tuple(spec.couplers),
        body_names=body_names,
        body_frame_ids=np.array([body_frame[b] for b in body_names], dtype=int),
        body_joint_ids=np.array([body_joint[b] for b in body_names], dtype=int),
        body_mass=np.array([bodies[b].mass for b in body_names], dtype=float),
        marker_names=tuple(marker_names),
        marker_frame_ids=np.array(marker_frames, dtype=int),
        marker_location=np.array(marker_locs, dtype=float).reshape(-1, 3),
        gravity=np.asarray(spec.gravity, dtype=float),
        spec=spec, muscles=muscles)
