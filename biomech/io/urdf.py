"""The skeleton of a model as a URDF file, and back.

Writing follows :mod:`biomech.model.build` exactly, so that a URDF parser (Pinocchio's,
yourdfpy) sees the same kinematic tree biomech builds from the .osim:

- every body is a link named after the body, with its mass, centre of mass and inertia
  (about the centre of mass, body axes); ground is the root link ``ground``;
- every OpenSim joint is a chain of one-degree-of-freedom URDF joints, one per transform
  axis that depends on a coordinate, named ``<joint>_<axis label>`` (``knee_r_rotation1``,
  ``knee_r_translation1``): translations first, then rotations, constant axes folded into
  the origins; between two of them sits a massless link ``<joint>_<axis label>_link``;
- where the child body does not coincide with the frame of the chain's last joint, a fixed
  joint ``<joint>_offset`` places it; a joint without coordinates (a WeldJoint, or one whose
  coordinates were locked) is a fixed joint named after it.

Joint limits are the coordinate's range mapped through the axis function (the image of the
range); ``effort`` and ``velocity`` are 0 because the skeleton has no joint motors (muscles
act through the sidecar). What URDF cannot say — which coordinate drives each URDF joint
through which function, coordinate names, defaults, couplers, muscles, markers — is in the
sidecar (:mod:`biomech.io.sidecar`); :func:`spec_from_urdf` puts the two back together.
Units: metres, kilograms, radians.
"""
from __future__ import annotations

import xml.etree.ElementTree as ET
from dataclasses import dataclass
from pathlib import Path

import numpy as np
import pinocchio as pin

from biomech.errors import ModelError
from biomech.spec.functions import Constant, Function
from biomech.spec.model import GROUND, AxisSpec, BodySpec, JointSpec, ModelSpec

#: Samples used to find the image of a coordinate range under a non-identity axis function.
_LIMIT_SAMPLES = 2001


@dataclass(frozen=True)
class UrdfJoint:
    """One URDF joint. ``origin`` (4, 4) places the joint frame in the parent link's frame;
    ``axis`` (3,) is in the joint frame (None for fixed joints); ``limit`` (lower, upper) in
    rad or m (None if absent). For the chains biomech writes, ``label``, ``coordinate`` and
    ``function`` say which transform axis of which OpenSim joint this is."""

    name: str
    type: str  # 'revolute' | 'continuous' | 'prismatic' | 'fixed'
    parent: str
    child: str
    origin: np.ndarray
    axis: np.ndarray | None = None
    limit: tuple | None = None
    osim_joint: str = ""
    label: str | None = None
    coordinate: str | None = None
    function: Function | None = None


@dataclass(frozen=True)
class UrdfLink:
    """A URDF link; ``inertial`` is (mass kg, com (3,) m, inertia (3, 3) kg m^2 about the com
    in link axes) or None for a link without ``<inertial>``."""

    name: str
    inertial: tuple | None


@dataclass(frozen=True)
class UrdfSkeleton:
    name: str
    links: tuple  # UrdfLink, file order
    joints: tuple  # UrdfJoint, file order
    path: str = ""

    def joint(self, name: str) -> UrdfJoint:
        for j in self.joints:
            if j.name == name:
                return j
        raise ModelError(f"{self.path}: the URDF has no joint {name!r}")

    def link(self, name: str) -> UrdfLink:
        for lk in self.links:
            if lk.name == name:
                return lk
        raise ModelError(f"{self.path}: the URDF has no link {name!r}")


# ----------------------------------------------------------------------------- layout
def _homogeneous(M: pin.SE3) -> np.ndarray:
    X = np.eye(4)
    X[:3, :3] = M.rotation
    X[:3, 3] = M.translation
    return X


def _se3(X: np.ndarray) -> pin.SE3:
    return pin.SE3(np.array(X[:3, :3]), np.array(X[:3, 3]))


def intermediate_link_name(joint: str, label: str) -> str:
    """Name of the massless link that the URDF joint ``<joint>_<label>`` moves."""
    return f"{joint}_{label}_link"


def joint_chains(spec: ModelSpec) -> list[tuple[JointSpec, list[UrdfJoint]]]:
    """The URDF joints of every OpenSim joint, in the spec's (depth-first) joint order.

    Mirrors :func:`biomech.model.build.build_model`: the origins are the placements it gives
    Pinocchio's one-dof joints, computed with the same SE3 products.
    """
    out = []
    for j in spec.joints:
        P = _se3(j.X_P_F)
        parent_link = j.parent
        chain: list[UrdfJoint] = []
        ordered = [a for a in j.axes if a.kind == "translation"] + [a for a in j.axes if a.kind == "rotation"]
        for a in ordered:
            if a.coordinate is None:
                c = float(a.function.value(0.0))
                if a.kind == "translation":
                    P = P * pin.SE3(np.eye(3), np.asarray(a.axis, dtype=float) * c)
                else:
                    P = P * pin.SE3(pin.exp3(np.asarray(a.axis, dtype=float) * c), np.zeros(3))
                continue
            link = intermediate_link_name(j.name, a.label)
            chain.append(UrdfJoint(f"{j.name}_{a.label}", "revolute" if a.kind == "rotation" else "prismatic",
                                   parent_link, link, _homogeneous(P), np.asarray(a.axis, dtype=float), None,
                                   j.name, a.label, a.coordinate, a.function))
            parent_link = link
            P = pin.SE3.Identity()
        place = _homogeneous(P * _se3(j.X_C_M).inverse())
        if chain and np.array_equal(place, np.eye(4)):
            last = chain[-1]
            chain[-1] = UrdfJoint(last.name, last.type, last.parent, j.child, last.origin, last.axis, None,
                                  last.osim_joint, last.label, last.coordinate, last.function)
        else:
            chain.append(UrdfJoint(f"{j.name}_offset" if chain else j.name, "fixed", parent_link, j.child, place,
                                   osim_joint=j.name))
        out.append((j, chain))
    return out


def _function_image(fn: Function, lo: float, hi: float) -> tuple[float, float]:
    """(min, max) of fn over [lo, hi] (sampled densely, knots and ends included)."""
    if fn.is_identity:
        return float(lo), float(hi)
    x = np.linspace(lo, hi, _LIMIT_SAMPLES)
    knots = getattr(fn, "x", None)
    if knots is not None:
        k = np.asarray(knots, dtype=float)
        x = np.concatenate([x, k[(k > lo) & (k < hi)]])
    y = np.asarray(fn.value(x), dtype=float)
    return float(y.min()), float(y.max())


# ----------------------------------------------------------------------------- writing
def _num(x: float) -> str:
    """Shortest text that reads back to the same double."""
    x = float(x)
    if x == 0.0:
        return "0"
    return repr(x)


def _vec(v) -> str:
    return " ".join(_num(x) for x in np.asarray(v, dtype=float).ravel())


def _origin(parent: ET.Element, X: np.ndarray) -> None:
    rpy = pin.rpy.matrixToRpy(np.asarray(X[:3, :3], dtype=float))
    rpy = np.where(np.abs(rpy) < 1e-300, 0.0, rpy)
    ET.SubElement(parent, "origin", xyz=_vec(X[:3, 3]), rpy=_vec(rpy))


def _comment(text: str) -> ET.Element:
    """An XML comment (``--`` is not allowed inside one)."""
    while "--" in text:
        text = text.replace("--", "- -")
    return ET.Comment(text)


def _describe(fn: Function) -> str:
    if fn.is_identity:
        return "equal to"
    inner = fn.inner.kind if hasattr(fn, "inner") else ""
    return f"a {fn.kind}{f' of a {inner}' if inner else ''} of"


def write_urdf(spec: ModelSpec, path, *, sidecar_name: str = "") -> list[tuple[JointSpec, list[UrdfJoint]]]:
    """Write the skeleton of ``spec`` to ``path`` (a .urdf file); returns :func:`joint_chains`
    (what the sidecar records about each URDF joint)."""
    chains = joint_chains(spec)
    ranges = {c.name: c.range for c in spec.coordinates}
    bodies = {b.name: b for b in spec.bodies}
    names = {GROUND} | set(bodies)
    jnames: set[str] = set()
    for _, chain in chains:
        for uj in chain:
            if uj.name in jnames:
                raise ModelError(f"{spec.source}: two URDF joints would be called {uj.name!r}")
            jnames.add(uj.name)
            if uj.child not in bodies:
                if uj.child in names:
                    raise ModelError(f"{spec.source}: the intermediate link {uj.child!r} has the name of a body")
                names.add(uj.child)

    robot = ET.Element("robot", name=spec.name)
    robot.append(_comment(
        f" Skeleton of {spec.name!r}, written by biomech from {Path(str(spec.source)).name}. Units: m, kg, rad. "
        f"Joints named <joint>_<axis> are the one-dof pieces of an OpenSim joint; links named *_link are massless. "
        f"Which coordinate drives each joint, through which function, and the muscles and markers are in "
        f"{sidecar_name or 'the sidecar file'}. "))
    ET.SubElement(robot, "link", name=GROUND)
    for b in spec.bodies:
        link = ET.SubElement(robot, "link", name=b.name)
        inertial = ET.SubElement(link, "inertial")
        ET.SubElement(inertial, "origin", xyz=_vec(b.com), rpy="0 0 0")
        ET.SubElement(inertial, "mass", value=_num(b.mass))
        I = np.asarray(b.inertia, dtype=float)
        ET.SubElement(inertial, "inertia", ixx=_num(I[0, 0]), ixy=_num(I[0, 1]), ixz=_num(I[0, 2]),
                      iyy=_num(I[1, 1]), iyz=_num(I[1, 2]), izz=_num(I[2, 2]))
    for _, chain in chains:
        for uj in chain:
            if uj.child not in bodies:
                ET.SubElement(robot, "link", name=uj.child)
    for j, chain in chains:
        for uj in chain:
            if uj.type == "fixed":
                robot.append(_comment(f" {j.name} ({j.osim_type}): fixed placement of {uj.child} "))
            else:
                robot.append(_comment(f" {j.name} ({j.osim_type}) {uj.label}: {uj.type} joint "
                                        f"{_describe(uj.function)} coordinate {uj.coordinate} "))
            el = ET.SubElement(robot, "joint", name=uj.name, type=uj.type)
            ET.SubElement(el, "parent", link=uj.parent)
            ET.SubElement(el, "child", link=uj.child)
            _origin(el, uj.origin)
            if uj.type != "fixed":
                ET.SubElement(el, "axis", xyz=_vec(uj.axis))
                lo, hi = _function_image(uj.function, *ranges[uj.coordinate])
                ET.SubElement(el, "limit", lower=_num(lo), upper=_num(hi), effort="0", velocity="0")
    ET.indent(robot, space="  ")
    tree = ET.ElementTree(robot)
    try:
        tree.write(str(path), encoding="utf-8", xml_declaration=True)
    except OSError as exc:
        raise ModelError(f"{path}: cannot be written ({exc.strerror or exc})") from None
    return chains


# ----------------------------------------------------------------------------- reading
def _floats(text: str | None, n: int, where: str, default=None) -> np.ndarray:
    if text is None:
        if default is None:
            raise ModelError(f"{where}: missing")
        return np.asarray(default, dtype=float)
    try:
        v = np.array([float(t) for t in text.split()])
    except ValueError:
        raise ModelError(f"{where}: expected {n} numbers, got {text!r}") from None
    if v.size != n:
        raise ModelError(f"{where}: expected {n} numbers, got {v.size}")
    return v


def _read_origin(el: ET.Element | None, where: str) -> np.ndarray:
    X = np.eye(4)
    if el is None:
        return X
    xyz = _floats(el.get("xyz"), 3, f"{where} <origin xyz>", default=(0, 0, 0))
    rpy = _floats(el.get("rpy"), 3, f"{where} <origin rpy>", default=(0, 0, 0))
    X[:3, :3] = pin.rpy.rpyToMatrix(*rpy) if np.any(rpy) else np.eye(3)
    X[:3, 3] = xyz
    return X


def _attr_float(el: ET.Element, name: str, where: str) -> float:
    text = el.get(name)
    if text is None:
        raise ModelError(f"{where}: missing attribute {name!r}")
    try:
        return float(text)
    except ValueError:
        raise ModelError(f"{where}: attribute {name}={text!r} is not a number") from None


def read_urdf(path) -> UrdfSkeleton:
    """Parse a URDF file into links and joints (geometry, visuals and collisions are ignored)."""
    path = str(path)
    try:
        root = ET.parse(path).getroot()
    except FileNotFoundError:
        raise ModelError(f"{path}: file not found") from None
    except ET.ParseError as exc:
        raise ModelError(f"{path}: not a valid XML file ({exc})") from None
    if root.tag != "robot":
        raise ModelError(f"{path}: root element is <{root.tag}>, expected <robot>")
    links = []
    for lk in root.findall("link"):
        name = lk.get("name")
        if not name:
            raise ModelError(f"{path}: a <link> has no name")
        where = f"{path}: link {name!r}"
        inertial = lk.find("inertial")
        if inertial is None:
            links.append(UrdfLink(name, None))
            continue
        X = _read_origin(inertial.find("origin"), where + " <inertial>")
        m = inertial.find("mass")
        if m is None:
            raise ModelError(f"{where}: <inertial> has no <mass>")
        mass = _attr_float(m, "value", where + " <mass>")
        ie = inertial.find("inertia")
        if ie is None:
            raise ModelError(f"{where}: <inertial> has no <inertia>")
        c = {k: _attr_float(ie, k, where + " <inertia>") for k in ("ixx", "ixy", "ixz", "iyy", "iyz", "izz")}
        I = np.array([[c["ixx"], c["ixy"], c["ixz"]], [c["ixy"], c["iyy"], c["iyz"]], [c["ixz"], c["iyz"], c["izz"]]])
        R = X[:3, :3]
        links.append(UrdfLink(name, (mass, X[:3, 3].copy(), I if np.array_equal(R, np.eye(3)) else R @ I @ R.T)))
    joints = []
    for je in root.findall("joint"):
        name = je.get("name")
        where = f"{path}: joint {name!r}"
        if not name:
            raise ModelError(f"{path}: a <joint> has no name")
        jtype = je.get("type")
        if jtype not in ("revolute", "continuous", "prismatic", "fixed"):
            raise ModelError(f"{where}: type {jtype!r} is not supported (revolute, continuous, prismatic, fixed)")
        pe, ce = je.find("parent"), je.find("child")
        if pe is None or ce is None or not pe.get("link") or not ce.get("link"):
            raise ModelError(f"{where}: missing <parent link=...> or <child link=...>")
        axis = None
        if jtype != "fixed":
            ae = je.find("axis")
            axis = _floats(None if ae is None else ae.get("xyz"), 3, f"{where} <axis xyz>", default=(1, 0, 0))
            n = np.linalg.norm(axis)
            if n == 0:
                raise ModelError(f"{where}: <axis> is zero")
            axis = axis if n == 1.0 else axis / n
        limit = None
        le = je.find("limit")
        if le is not None and le.get("lower") is not None and le.get("upper") is not None:
            limit = (_attr_float(le, "lower", where + " <limit>"), _attr_float(le, "upper", where + " <limit>"))
        joints.append(UrdfJoint(name, jtype, pe.get("link"), ce.get("link"), _read_origin(je.find("origin"), where),
                                axis, limit))
    return UrdfSkeleton(root.get("name", ""), tuple(links), tuple(joints), path)


# ------------------------------------------------------------------ URDF + joint map -> spec
def _constant_translation(t: np.ndarray, label: str) -> AxisSpec:
    n = float(np.linalg.norm(t))
    return AxisSpec(label, "translation", t / n, Constant(n), None)


def _constant_rotation(R: np.ndarray, label: str) -> AxisSpec:
    w = pin.log3(R)
    n = float(np.linalg.norm(w))
    return AxisSpec(label, "rotation", w / n, Constant(n), None)


def spec_from_urdf(skeleton: UrdfSkeleton, *, name: str, source: str, gravity, body_order, joints,
                   coordinates, couplers=(), markers=(), credits: str = "") -> ModelSpec:
    """Rebuild a :class:`ModelSpec` from the URDF skeleton and the sidecar's joint map.

    ``joints``: one dict per OpenSim joint in depth-first order, with ``name``, ``osim_type``,
    ``parent``, ``child``, ``coordinates`` and ``urdf_joints`` — the chain, each entry with the
    URDF joint ``name`` and, for a moving one, ``label``, ``coordinate`` and ``function``
    (a :class:`Function`). Origins, axes, masses and inertias come from the URDF. Placements
    between the pieces of a chain become constant transform axes, so that
    :func:`biomech.model.build.build_model` gives back the same Pinocchio model.
    """
    where = skeleton.path
    ujoints = {j.name: j for j in skeleton.joints}
    links = {lk.name: lk for lk in skeleton.links}
    if len(ujoints) != len(skeleton.joints) or len(links) != len(skeleton.links):
        raise ModelError(f"{where}: duplicate link or joint names")
    used: set[str] = set()
    used_links = {GROUND}
    out_joints = []
    for jd in joints:
        jn = jd["name"]
        chain = []
        for entry in jd["urdf_joints"]:
            uj = ujoints.get(entry["name"])
            if uj is None:
                raise ModelError(f"{where}: the sidecar maps OpenSim joint {jn!r} to URDF joint {entry['name']!r}, "
                                 "which the URDF does not have")
            if uj.name in used:
                raise ModelError(f"{where}: URDF joint {uj.name!r} is listed twice in the sidecar")
            used.add(uj.name)
            moving = entry.get("label") is not None
            if moving != (uj.type != "fixed"):
                raise ModelError(f"{where}: URDF joint {uj.name!r} is {uj.type}, but the sidecar "
                                 f"{'maps a coordinate to it' if moving else 'maps no coordinate to it'}")
            chain.append((uj, entry))
        if not chain:
            raise ModelError(f"{where}: the sidecar lists no URDF joint for OpenSim joint {jn!r}")
        prev = jd["parent"]
        for uj, _ in chain:
            if uj.parent != prev:
                raise ModelError(f"{where}: URDF joint {uj.name!r} hangs from link {uj.parent!r}; the chain of "
                                 f"OpenSim joint {jn!r} needs it to hang from {prev!r}")
            prev = uj.child
            used_links.add(uj.child)
        if prev != jd["child"]:
            raise ModelError(f"{where}: the chain of OpenSim joint {jn!r} ends at link {prev!r}, expected {jd['child']!r}")
        moving = [(uj, e) for uj, e in chain if uj.type != "fixed"]
        fixed = [uj for uj, _ in chain if uj.type == "fixed"]
        if len(fixed) > 1 or (fixed and chain[-1][0] is not fixed[0]):
            raise ModelError(f"{where}: OpenSim joint {jn!r}: only its last URDF joint may be fixed")
        trans, rots = [], []
        X_P_F = np.eye(4)
        for k, (uj, e) in enumerate(moving):
            kind = "rotation" if uj.type in ("revolute", "continuous") else "translation"
            if k == 0:
                X_P_F = uj.origin
            else:
                t, R = uj.origin[:3, 3], uj.origin[:3, :3]
                if np.any(t != 0.0):
                    if rots:
                        raise ModelError(f"{where}: URDF joint {uj.name!r}: an offset after a rotation of the same "
                                         "OpenSim joint cannot be expressed as an OpenSim SpatialTransform")
                    trans.append(_constant_translation(t, f"offset{k}"))
                if not np.array_equal(R, np.eye(3)):
                    if kind == "translation":
                        raise ModelError(f"{where}: URDF joint {uj.name!r}: a translation after a rotation of the "
                                         "same OpenSim joint cannot be expressed as an OpenSim SpatialTransform")
                    rots.append(_constant_rotation(R, f"offset{k}"))
            if kind == "translation" and rots:
                raise ModelError(f"{where}: URDF joint {uj.name!r}: translations must come before rotations")
            (trans if kind == "translation" else rots).append(
                AxisSpec(e["label"], kind, np.asarray(uj.axis, dtype=float), e["function"], e["coordinate"]))
        if moving:
            X_C_M = _homogeneous(_se3(fixed[0].origin).inverse()) if fixed else np.eye(4)
        else:
            X_P_F, X_C_M = fixed[0].origin, np.eye(4)
        out_joints.append(JointSpec(jn, jd["osim_type"], jd["parent"], jd["child"], X_P_F, X_C_M,
                                    tuple(trans + rots), tuple(jd["coordinates"])))
    extra = [j.name for j in skeleton.joints if j.name not in used]
    if extra:
        raise ModelError(f"{where}: URDF joint(s) {', '.join(extra)} are not in the sidecar's joint map")
    bodies = []
    for bn in body_order:
        lk = links.get(bn)
        if lk is None:
            raise ModelError(f"{where}: the sidecar names body {bn!r}, which is not a link of the URDF")
        if lk.inertial is None:
            raise ModelError(f"{where}: link {bn!r} is a body but has no <inertial>")
        mass, com, inertia = lk.inertial
        bodies.append(BodySpec(bn, float(mass), np.asarray(com, dtype=float), np.asarray(inertia, dtype=float)))
    stray = [n for n in links if n not in used_links]
    if stray:
        raise ModelError(f"{where}: link(s) {', '.join(stray)} are attached by no joint of the sidecar's joint map")
    for lk in links.values():
        if lk.name not in set(body_order) | {GROUND} and lk.inertial is not None and lk.inertial[0] != 0.0:
            raise ModelError(f"{where}: link {lk.name!r} has mass but is not one of the sidecar's bodies")
    return ModelSpec(name=name, source=source, gravity=np.asarray(gravity, dtype=float), bodies=bodies,
                     joints=out_joints, coordinates=list(coordinates), couplers=list(couplers),
                     markers=list(markers), credits=credits)
