"""OpenSim 4.6 constraints between bodies (PointOnLineConstraint, PointConstraint,
WeldConstraint, ConstantDistanceConstraint), read into
:class:`~biomech.spec.model.BodyConstraintSpec`. CoordinateCouplerConstraint is read by
:meth:`biomech.io.osim.OsimReader.couplers`."""
from __future__ import annotations

import numpy as np

from biomech.spec.model import BodyConstraintSpec

BODY_CONSTRAINTS = ("PointOnLineConstraint", "PointConstraint", "WeldConstraint", "ConstantDistanceConstraint")

# kind, socket (or legacy body property) names of the two frames
_SOCKETS = {"PointOnLineConstraint": ("point_on_line", ("line_body",), ("follower_body",)),
            "PointConstraint": ("point", ("body_1",), ("body_2",)),
            "WeldConstraint": ("weld", ("frame1", "body_1"), ("frame2", "body_2")),
            "ConstantDistanceConstraint": ("constant_distance", ("body_1",), ("body_2",))}


def _frame(reader, c, names, who):
    for n in names:
        ref = c.findtext(f"socket_{n}") or c.findtext(n)
        if ref and ref.strip():
            return reader.resolve_frame(ref, f"/constraintset/{c.get('name', '')}", who)
    raise reader.err(f"{who}: missing <socket_{names[0]}>")


def body_constraint(reader, c) -> BodyConstraintSpec:
    """One constraint element of the ConstraintSet (an enforced one of BODY_CONSTRAINTS)."""
    who = f"{c.tag} {c.get('name')!r}"
    kind, s1, s2 = _SOCKETS[c.tag]
    b1, X1 = _frame(reader, c, s1, who)
    b2, X2 = _frame(reader, c, s2, who)
    if b1 == b2:
        raise reader.err(f"{who}: both frames are on body {b1!r}")
    def vec(tag):
        return reader._vec(c, tag, 3, default=(0, 0, 0), owner=who)

    if kind == "point_on_line":
        d = reader._vec(c, "line_direction_vec", 3, owner=who)
        if np.linalg.norm(d) == 0:
            raise reader.err(f"{who}: <line_direction_vec> is zero")
        params = {"direction": d / np.linalg.norm(d), "point": vec("point_on_line"), "follower": vec("point_on_follower")}
    elif kind == "weld":
        params = {}
    else:
        params = {"location1": vec("location_body_1"), "location2": vec("location_body_2")}
        if kind == "constant_distance":
            params["distance"] = reader._float(c, "constant_distance", owner=who)
    return BodyConstraintSpec(c.get("name", ""), kind, b1, X1, b2, X2, params)
