"""Read an OpenSim 4.x ``.osim`` file into a :class:`~biomech.spec.model.ModelSpec`.

The XML is parsed with the standard library; OpenSim is never imported. What affects
kinematics or dynamics and is not supported is a :class:`~biomech.errors.ModelError`
naming the file, the element and its name; display geometry and appearance are ignored.

Semantics follow OpenSim (see ``OpenSim/Simulation/SimbodyEngine/CustomJoint.cpp``,
``SpatialTransform.cpp``, ``OffsetFrame.h``): PhysicalOffsetFrame orientation is a
body-fixed X-Y-Z sequence; a joint's child body sits at X_G_C = X_G_P X_P_F X_F_M(q) X_C_M^-1.
"""
from __future__ import annotations

import os
import re
import posixpath
import xml.etree.ElementTree as ET

import numpy as np

from biomech.errors import ModelError
from biomech.io.osim_functions import find_function_element, parse_function
from biomech.spec.transforms import rotation_body_fixed_xyz, transform
from biomech.spec.functions import Constant, Linear
from biomech.spec.model import (GROUND, AxisSpec, BodySpec, CoordinateSpec, CouplerSpec,
                                JointSpec, MarkerSpec, ModelSpec)

_SCOPED_TAG = re.compile(rb"<(/?)([A-Za-z_][\w.]*)::([\w.:]+)")

SUPPORTED_JOINTS = ("CustomJoint", "PinJoint", "WeldJoint", "SliderJoint", "BallJoint",
                    "FreeJoint", "UniversalJoint", "GimbalJoint", "PlanarJoint")


class OsimReader:
    """One .osim file being read. Use :func:`read_osim`."""

    def __init__(self, path: str):
        self.path = str(path)
        self.fname = os.path.basename(self.path)
        try:
            with open(self.path, "rb") as fh:
                raw = fh.read()
        except FileNotFoundError:
            raise ModelError(f"{self.path}: file not found") from None
        except OSError as exc:
            raise ModelError(f"{self.path}: cannot be read ({exc})") from None
        # OpenSim writes nested class names such as <HuntCrossleyForce::ContactParametersSet>,
        # which are not XML names; rename them before parsing.
        raw = _SCOPED_TAG.sub(rb"<\1\2__\3", raw)
        try:
            root = ET.fromstring(raw)
        except ET.ParseError as exc:
            raise ModelError(f"{self.path}: not a valid XML file ({exc})") from None
        if root.tag != "OpenSimDocument":
            raise ModelError(f"{self.fname}: root element is <{root.tag}>, expected <OpenSimDocument>")
        version = int(root.get("Version", "0") or 0)
        model = root.find("Model")
        if model is None:
            raise ModelError(f"{self.fname}: no <Model> element under <OpenSimDocument>")
        bodyset = model.find("BodySet")
        nested_joints = bodyset is not None and bodyset.find("objects/Body/Joint") is not None
        if version < 30500 or nested_joints or model.find("JointSet") is None:
            raise ModelError(
                f"{self.fname}: this is an OpenSim 3.x (or older) model (document Version "
                f"{version}{', joints nested inside bodies' if nested_joints else ''}); biomech reads "
                "OpenSim 4.x files. Upgrade it by opening it in OpenSim 4.x and saving it "
                "(File > Save Model As...), or with opensim.Model(path).printToXML(new_path).")
        self.version = version
        self.model = model
        self.name = model.get("name", os.path.splitext(self.fname)[0])
        self._index_components()

    # ------------------------------------------------------------------ helpers
    def err(self, msg: str) -> ModelError:
        return ModelError(f"{self.fname}: {msg}")

    def _vec(self, elem: ET.Element, tag: str, n: int, default=None, owner: str = "") -> np.ndarray:
        text = elem.findtext(tag)
        if text is None or not text.strip():
            if default is None:
                raise self.err(f"{owner}: missing <{tag}>")
            return np.asarray(default, dtype=float)
        try:
            v = np.array([float(t) for t in text.split()])
        except ValueError:
            raise self.err(f"{owner}: <{tag}> must hold {n} numbers, got {text.strip()!r}") from None
        if v.size != n:
            raise self.err(f"{owner}: <{tag}> must hold {n} numbers, got {v.size}")
        return v

    def _float(self, elem: ET.Element, tag: str, default=None, owner: str = "") -> float:
        text = elem.findtext(tag)
        if text is None or not text.strip():
            if default is None:
                raise self.err(f"{owner}: missing <{tag}>")
            return float(default)
        try:
            return float(text)
        except ValueError:
            raise self.err(f"{owner}: <{tag}> must be a number, got {text.strip()!r}") from None

    @staticmethod
    def _bool(elem: ET.Element, tag: str, default=False) -> bool:
        text = elem.findtext(tag)
        if text is None or not text.strip():
            return default
        return text.strip().lower() in ("true", "1", "yes")

    # ------------------------------------------------------------- components
    def _index_components(self):
        """Map absolute component paths to frame elements and owners."""
        self.frames: dict[str, tuple[str, ET.Element | None, str]] = {}  # path -> (kind, elem, owner path)
        self.body_elems: dict[str, ET.Element] = {}
        self.frames["/ground"] = ("ground", None, "")
        ground = self.model.find("Ground")
        if ground is not None:
            self._index_offset_frames(ground.find("components"), "/ground")
        for body in self.model.findall("BodySet/objects/Body"):
            name = body.get("name")
            if not name:
                raise self.err("a <Body> in the BodySet has no name")
            self.body_elems[name] = body
            self.frames[f"/bodyset/{name}"] = ("body", body, "/bodyset")
            self._index_offset_frames(body.find("components"), f"/bodyset/{name}")
        for joint in self.model.findall("JointSet/objects/*"):
            jname = joint.get("name", "")
            self._index_offset_frames(joint.find("frames"), f"/jointset/{jname}")
        self._index_offset_frames(self.model.find("components"), "")

    def _index_offset_frames(self, container: ET.Element | None, owner: str):
        if container is None:
            return
        for fr in container:
            if fr.tag == "PhysicalOffsetFrame":
                path = f"{owner}/{fr.get('name')}"
                self.frames[path] = ("offset", fr, owner)
                self._index_offset_frames(fr.find("components"), path)

    def _resolve_path(self, ref: str, owner: str) -> str:
        ref = ref.strip()
        if ref in ("ground", "/ground"):
            return "/ground"
        cand = ref if ref.startswith("/") else posixpath.normpath(posixpath.join(owner or "/", ref))
        if cand in self.frames:
            return cand
        # OpenSim 4.0 files sometimes give the bare body name or a path relative to another level.
        last = ref.rstrip("/").split("/")[-1]
        if last == "ground":
            return "/ground"
        hits = [p for p in self.frames if p.split("/")[-1] == last]
        if len(hits) == 1:
            return hits[0]
        return ""

    def resolve_frame(self, ref: str, owner: str, who: str, _depth: int = 0) -> tuple[str, np.ndarray]:
        """Return (body name, X_body_frame) for a frame reference found at ``owner``."""
        path = self._resolve_path(ref, owner)
        if not path:
            raise self.err(f"{who}: frame {ref!r} does not exist in the model")
        kind, elem, frame_owner = self.frames[path]
        if kind == "ground":
            return GROUND, np.eye(4)
        if kind == "body":
            return elem.get("name"), np.eye(4)
        if _depth > 20:
            raise self.err(f"{who}: frame {ref!r} has a cycle of offset frames")
        parent_ref = elem.findtext("socket_parent")
        if not parent_ref:
            raise self.err(f"{who}: PhysicalOffsetFrame {elem.get('name')!r} has no <socket_parent>")
        fname = f"PhysicalOffsetFrame {elem.get('name')!r}"
        body, X_b_parent = self.resolve_frame(parent_ref, path, who, _depth + 1)
        t = self._vec(elem, "translation", 3, default=(0, 0, 0), owner=fname)
        o = self._vec(elem, "orientation", 3, default=(0, 0, 0), owner=fname)
        return body, X_b_parent @ transform(rotation_body_fixed_xyz(o), t)

    # ------------------------------------------------------------------ bodies
    def bodies(self) -> list[BodySpec]:
        out = []
        for name, b in self.body_elems.items():
            who = f"Body {name!r}"
            mass = self._float(b, "mass", default=0.0, owner=who)
            if mass < 0:
                raise self.err(f"{who}: <mass> is negative ({mass})")
            com = self._vec(b, "mass_center", 3, default=(0, 0, 0), owner=who)
            i6 = self._vec(b, "inertia", 6, default=(0, 0, 0, 0, 0, 0), owner=who)
            xx, yy, zz, xy, xz, yz = i6
            inertia = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
            out.append(BodySpec(name, mass, com, inertia))
        return out

    # ------------------------------------------------------------------ joints
    def _coordinates_of(self, joint: ET.Element, jname: str) -> list[ET.Element]:
        return list(joint.findall("coordinates/Coordinate"))

    def joints_and_coordinates(self) -> tuple[list[JointSpec], list[CoordinateSpec]]:
        joints: list[JointSpec] = []
        coord_specs: dict[str, CoordinateSpec] = {}
        coord_order: list[str] = []
        for joint in self.model.findall("JointSet/objects/*"):
            jtype, jname = joint.tag, joint.get("name", "")
            who = f"{jtype} {jname!r}"
            if jtype not in SUPPORTED_JOINTS:
                raise self.err(f"{who}: joint type {jtype} is not supported (supported: "
                               f"{', '.join(SUPPORTED_JOINTS)})")
            if self._bool(joint, "reverse"):
                raise self.err(f"{who}: reversed joints (<reverse>true</reverse>) are not supported")
            owner = f"/jointset/{jname}"
            pref = joint.findtext("socket_parent_frame") or joint.findtext("parent_body")
            cref = joint.findtext("socket_child_frame") or joint.findtext("child_body")
            if not pref or not cref:
                raise self.err(f"{who}: missing <socket_parent_frame> or <socket_child_frame>")
            parent, X_P_F = self.resolve_frame(pref, owner, who)
            child, X_C_M = self.resolve_frame(cref, owner, who)
            if child == GROUND:
                raise self.err(f"{who}: ground cannot be a joint's child")
            coords = self._coordinates_of(joint, jname)
            cnames = [c.get("name") for c in coords]
            axes = self._axes(joint, jtype, who, cnames)
            motions = self._motion_types(jtype, axes, cnames)
            for c in coords:
                cn = c.get("name")
                cwho = f"Coordinate {cn!r} of {who}"
                rng = self._vec(c, "range", 2, default=(-np.pi, np.pi), owner=cwho)
                if cn in coord_specs:
                    raise self.err(f"{cwho}: a coordinate of that name already exists")
                coord_specs[cn] = CoordinateSpec(
                    name=cn, joint=jname, motion=motions[cn],
                    default=self._float(c, "default_value", default=0.0, owner=cwho),
                    default_speed=self._float(c, "default_speed_value", default=0.0, owner=cwho),
                    range=(float(rng[0]), float(rng[1])),
                    locked=self._bool(c, "locked"), clamped=self._bool(c, "clamped"))
                coord_order.append(cn)
            joints.append(JointSpec(jname, jtype, parent, child, X_P_F, X_C_M, tuple(axes), tuple(cnames)))
        joints = self._topological(joints)
        return joints, [coord_specs[n] for n in self._coordinate_order(joints, coord_order)]

    @staticmethod
    def _coordinate_order(joints, coord_order):
        # OpenSim's CoordinateSet follows the JointSet order as listed in the file.
        return coord_order

    def _topological(self, joints: list[JointSpec]) -> list[JointSpec]:
        by_child: dict[str, JointSpec] = {}
        for j in joints:
            if j.child in by_child:
                raise self.err(f"Body {j.child!r} is the child of two joints ({by_child[j.child].name!r} "
                               f"and {j.name!r}); closed loops need constraints, which are not supported")
            by_child[j.child] = j
        for b in self.body_elems:
            if b not in by_child:
                raise self.err(f"Body {b!r} is not connected to the model by any joint")
        # Depth-first from ground, children in file order: Pinocchio's algorithms (crba, aba)
        # need every subtree's joints to be contiguous.
        children: dict[str, list[JointSpec]] = {}
        for j in joints:
            children.setdefault(j.parent, []).append(j)
        ordered, stack = [], list(reversed(children.get(GROUND, [])))
        while stack:
            j = stack.pop()
            ordered.append(j)
            stack.extend(reversed(children.get(j.child, [])))
        if len(ordered) != len(joints):
            placed = {j.name for j in ordered}
            names = ", ".join(repr(j.name) for j in joints if j.name not in placed)
            raise self.err(f"joints {names} do not connect to ground (a loop or a missing parent body)")
        return ordered

    def _axes(self, joint, jtype, who, cnames) -> list[AxisSpec]:
        ex, ey, ez = np.eye(3)
        ident = Linear(1.0, 0.0)

        def need(n):
            if len(cnames) != n:
                raise self.err(f"{who}: expected {n} coordinate(s), found {len(cnames)}")

        if jtype == "CustomJoint":
            return self._spatial_transform(joint, who, cnames)
        if jtype == "WeldJoint":
            need(0)
            return []
        if jtype == "PinJoint":
            need(1)
            return [AxisSpec("rotation1", "rotation", ez, ident, cnames[0])]
        if jtype == "SliderJoint":
            need(1)
            return [AxisSpec("translation1", "translation", ex, ident, cnames[0])]
        if jtype == "UniversalJoint":
            need(2)
            return [AxisSpec("rotation1", "rotation", ex, ident, cnames[0]),
                    AxisSpec("rotation2", "rotation", ey, ident, cnames[1])]
        if jtype in ("GimbalJoint", "BallJoint"):
            need(3)
            return [AxisSpec(f"rotation{k + 1}", "rotation", e, ident, cnames[k])
                    for k, e in enumerate((ex, ey, ez))]
        if jtype == "FreeJoint":
            need(6)
            return ([AxisSpec(f"rotation{k + 1}", "rotation", e, ident, cnames[k]) for k, e in enumerate((ex, ey, ez))]
                    + [AxisSpec(f"translation{k + 1}", "translation", e, ident, cnames[3 + k])
                       for k, e in enumerate((ex, ey, ez))])
        if jtype == "PlanarJoint":
            need(3)
            return [AxisSpec("rotation1", "rotation", ez, ident, cnames[0]),
                    AxisSpec("translation1", "translation", ex, ident, cnames[1]),
                    AxisSpec("translation2", "translation", ey, ident, cnames[2])]
        raise self.err(f"{who}: joint type {jtype} is not supported")

    def _spatial_transform(self, joint, who, cnames) -> list[AxisSpec]:
        st = joint.find("SpatialTransform")
        if st is None:
            raise self.err(f"{who}: missing <SpatialTransform>")
        defaults = {"rotation1": (1, 0, 0), "rotation2": (0, 1, 0), "rotation3": (0, 0, 1),
                    "translation1": (1, 0, 0), "translation2": (0, 1, 0), "translation3": (0, 0, 1)}
        found = {ta.get("name"): ta for ta in st.findall("TransformAxis")}
        axes = []
        for label in defaults:
            ta = found.get(label)
            if ta is None:
                continue
            awho = f"{who} TransformAxis {label!r}"
            coords = (ta.findtext("coordinates") or "").split()
            axis = self._vec(ta, "axis", 3, default=defaults[label], owner=awho)
            norm = np.linalg.norm(axis)
            if norm == 0:
                raise self.err(f"{awho}: <axis> is zero")
            axis = axis / norm
            fe = find_function_element(ta, "function")
            if fe is None:
                if len(coords) > 1:
                    raise self.err(f"{awho}: several coordinates and no function")
                fn = Linear(1.0, 0.0) if coords else Constant(0.0)
            else:
                fn = parse_function(fe, f"{self.fname}: {awho}")
            if len(coords) > 1:
                raise self.err(f"{awho}: functions of several coordinates ({', '.join(coords)}) are not supported")
            coord = coords[0] if coords else None
            if coord is not None and coord not in cnames:
                raise self.err(f"{awho}: coordinate {coord!r} is not one of the joint's coordinates ({', '.join(cnames)})")
            if coord is None and not fn.is_constant:
                # OpenSim evaluates a function of no coordinates as constant; keep its value at 0.
                fn = Constant(float(fn.value(0.0)))
            kind = "rotation" if label.startswith("rotation") else "translation"
            axes.append(AxisSpec(label, kind, axis, fn, coord))
        return axes

    @staticmethod
    def _motion_types(jtype, axes, cnames) -> dict[str, str]:
        """OpenSim's Coordinate motion type. CustomJoint (OpenSim 4.6): the first transform
        axis that uses the coordinate through a LinearFunction of slope 1 decides rotational
        or translational; a coordinate reached only through other functions is 'coupled'."""
        out = {}
        for cn in cnames:
            mt = "coupled"
            for ax in axes:
                if ax.coordinate == cn:
                    fn = ax.function
                    if type(fn) is Linear and abs(fn.slope) == 1.0:
                        mt = "rotational" if ax.kind == "rotation" else "translational"
                        break
                    if jtype != "CustomJoint":
                        mt = "rotational" if ax.kind == "rotation" else "translational"
                        break
            out[cn] = mt
        return out

    # ------------------------------------------------------------- constraints
    def couplers(self, coord_names: set[str]) -> list[CouplerSpec]:
        out = []
        for c in self.model.findall("ConstraintSet/objects/*"):
            who = f"{c.tag} {c.get('name')!r}"
            enforced = self._bool(c, "isEnforced", default=True) and not self._bool(c, "isDisabled", default=False)
            if not enforced:
                continue
            if c.tag != "CoordinateCouplerConstraint":
                raise self.err(f"{who}: constraint type {c.tag} is not supported "
                               "(supported: CoordinateCouplerConstraint)")
            ind = (c.findtext("independent_coordinate_names") or "").split()
            dep = (c.findtext("dependent_coordinate_name") or "").strip()
            if len(ind) != 1:
                raise self.err(f"{who}: exactly one independent coordinate is supported, found {len(ind)}")
            for n in ind + [dep]:
                if n not in coord_names:
                    raise self.err(f"{who}: coordinate {n!r} does not exist in the model")
            fe = find_function_element(c, "coupled_coordinates_function")
            if fe is None:
                raise self.err(f"{who}: missing <coupled_coordinates_function>")
            fn = parse_function(fe, f"{self.fname}: {who}")
            out.append(CouplerSpec(c.get("name", ""), dep, ind[0], fn,
                                   self._float(c, "scale_factor", default=1.0, owner=who)))
        return out

    # ----------------------------------------------------------------- markers
    def markers(self) -> list[MarkerSpec]:
        out = []
        for m in self.model.findall("MarkerSet/objects/Marker"):
            name = m.get("name", "")
            who = f"Marker {name!r}"
            ref = m.findtext("socket_parent_frame") or m.findtext("body")
            if not ref:
                raise self.err(f"{who}: missing <socket_parent_frame>")
            body, X = self.resolve_frame(ref, "/markerset", who)
            loc = self._vec(m, "location", 3, default=(0, 0, 0), owner=who)
            out.append(MarkerSpec(name, body, X[:3, :3] @ loc + X[:3, 3], self._bool(m, "fixed")))
        return out

    def gravity(self) -> np.ndarray:
        return self._vec(self.model, "gravity", 3, default=(0, -9.80665, 0), owner="Model")


def read_osim(path) -> ModelSpec:
    """Parse an OpenSim 4.x model file's skeleton into a :class:`ModelSpec` (bodies, joints,
    coordinates, constraints, markers). :func:`biomech.io.osim_model.read_osim_model` adds the
    muscles and the other forces."""
    return skeleton_spec(OsimReader(path))


def skeleton_spec(r: OsimReader) -> ModelSpec:
    """The skeleton of the file ``r`` reads, as a :class:`ModelSpec` (no muscles, no forces)."""
    joints, coords = r.joints_and_coordinates()
    return ModelSpec(name=r.name, source=r.path, gravity=r.gravity(), bodies=r.bodies(),
                     joints=joints, coordinates=coords,
                     couplers=r.couplers({c.name for c in coords}), markers=r.markers(),
                     credits=(r.model.findtext("credits") or "").strip())
