"""Model scaling as OpenSim 4.6 does it (``ModelScaler``, ``Model::scale``), on an .osim document.

Scale factors (:func:`scale_factors`, OpenSim's ``ModelScaler::processModel``): every body
starts at (1, 1, 1); the steps of ``scaling_order`` then overwrite them in turn:

- ``measurements``: for each applied Measurement, the mean over its marker pairs of
  (experimental distance / model distance). The model distance is taken in the model's default
  pose; the experimental one is the mean over the frames of the time range (MarkerData's
  frame range: from the last frame at or before t0 to the first at or after t1). A marker
  missing from the model or the file, or missing in a frame, makes the measurement unusable:
  it is skipped with a warning, as OpenSim does. The factor is written into the listed axes of
  the listed bodies;
- ``manualScale``: each applied Scale sets all three factors of its segment.

Geometry (:func:`scale_geometry`, each component's ``extendScale``), with s the factors of the
base body of the frame the component is attached to:

- Body: ``mass_center *= s``; every Frame's attached geometry: ``scale_factors *= s``;
- PhysicalOffsetFrame (joint frames included): ``translation *= s`` (its parent frame's body);
- Marker, PathPoint, ConditionalPathPoint: ``location *= s``;
- MovingPathPoint: each coordinate-driven location function becomes ``s_axis * f``;
- CustomJoint (factors of its parent frame's body): each translation TransformAxis function,
  except a LinearFunction with coefficients exactly (1, 0) (a true degree of freedom), becomes
  ``(|axis| . s) * f`` (wrapped in, or multiplied into, a MultiplierFunction);
- wrap objects: ``translation *= s``; with R the wrap frame's rotation and
  ``k_i = |R[:, i] * s|``: ellipsoid ``dimensions[i] *= k_i``; cylinder ``radius *= (k_0 + k_1)/2``,
  ``length *= k_2``; sphere ``radius *= mean(s)``; torus radii ``*= (k_0 + k_1)/2``.

Inertial properties (:func:`scaled_inertia`, ``Body::scaleInertialProperties``), for every body,
masses scaled by ``s_x s_y s_z`` unless the mass distribution is preserved: equal factors scale the
inertia by ``s^2`` (and the mass factor); unequal ones model the body as a cylinder along the axis
of smallest moment (radius from ``I_axis = m r^2 / 2``, length from ``I_other = m (L^2/12 + r^2/4)``),
scale the length by the axial factor and ``r^2`` by the two other factors, and recompute the
moments; products of inertia are scaled by the two factors of their axes (and the mass factor).
A subject mass then scales every body's mass and inertia by ``subject mass / total mass``
(:func:`scale_masses`, ``Body::scaleMass``).

Muscles (:func:`rescale_muscles`, ``Muscle::extendPostScale``): optimal fibre length and tendon
slack length are multiplied by (path length after / before scaling), both in the default pose.
"""
from __future__ import annotations

import math
import warnings
from dataclasses import dataclass, field

import numpy as np

from biomech.errors import DataError, ModelError
from biomech.spec.transforms import rotation_body_fixed_xyz

__all__ = ["ScaleFactors", "measurement_factor", "scale_factors", "scale_geometry", "scaled_inertia",
           "scale_inertial_properties", "scale_masses", "total_mass", "rescale_muscles",
           "marker_frame_range"]

GROUND = "ground"
_EPS = np.finfo(float).eps
_SIGNIFICANT = _EPS ** 0.875  # SimTK::SignificantReal, isNumericallyEqual's default tolerance


@dataclass(frozen=True)
class ScaleFactors:
    """Per-body scale factors and how they were obtained.

    Attributes:
        body_names: the model's bodies (BodySet order).
        factors: (n_bodies, 3) X, Y, Z factors.
        measurement_names: the applied measurements that gave a factor, in setup order.
        measurement_factors: (n_measurements,) their factors.
        skipped: names of applied measurements that could not be computed (a marker missing).
        ignored_segments: bodies named by measurements or scales that are not in the model.
    """

    body_names: tuple
    factors: np.ndarray
    measurement_names: tuple = ()
    measurement_factors: np.ndarray = field(default_factory=lambda: np.zeros(0))
    skipped: tuple = ()
    ignored_segments: tuple = ()

    def of(self, body: str) -> np.ndarray:
        """(3,) factors of ``body`` (ones for ground)."""
        if body == GROUND:
            return np.ones(3)
        return self.factors[self.body_names.index(body)]

    def as_dict(self) -> dict:
        return {b: self.factors[i].copy() for i, b in enumerate(self.body_names)}


# ----------------------------------------------------------------------------- scale factors


def marker_frame_range(time: np.ndarray, t0: float, t1: float) -> tuple[int, int]:
    """OpenSim MarkerData::findFrameRange: first frame = the last one at or before t0 (else 0),
    last frame = the first one from there at or after t1 (else the last). Inclusive indices."""
    if t0 > t1:
        raise DataError(f"time range start {t0:g} s is after its end {t1:g} s")
    time = np.asarray(time, dtype=float)
    before = np.flatnonzero(time <= t0)
    i0 = int(before[-1]) if before.size else 0
    after = np.flatnonzero(time[i0:] >= t1)
    i1 = i0 + int(after[0]) if after.size else time.size - 1
    return i0, i1


def measurement_factor(model_positions: dict, markers, measurement, time_range) -> tuple[float, str]:
    """Factor of one Measurement: mean over its marker pairs of experimental / model distance.

    Args:
        model_positions: {marker name: (3,) position in ground at the default pose, m}.
        markers: the static trial (:class:`~biomech.io.trc.MarkerTable`, m).
        measurement: a :class:`~biomech.io.scale_setup.Measurement`.
        time_range: (t0, t1) in s.

    Returns:
        (factor, "") or (NaN, reason) when it cannot be computed (OpenSim then skips it).
    """
    if not measurement.marker_pairs:
        return math.nan, "it has no marker pairs"
    i0, i1 = marker_frame_range(markers.time, *time_range)
    names = list(markers.marker_names)
    ratios = []
    for a, b in measurement.marker_pairs:
        for m in (a, b):
            if m not in model_positions:
                return math.nan, f"marker {m!r} is not in the model"
            if m not in names:
                return math.nan, f"marker {m!r} is not in {markers.path or 'the marker file'}"
        model_d = float(np.linalg.norm(model_positions[a] - model_positions[b]))
        xyz = markers.xyz[i0:i1 + 1]
        exp_d = float(np.mean(np.linalg.norm(xyz[:, names.index(b)] - xyz[:, names.index(a)], axis=1)))
        if not np.isfinite(exp_d):
            return math.nan, f"marker {a!r} or {b!r} is missing in frames {i0}-{i1} of the marker file"
        ratios.append(exp_d / model_d)
    return float(np.mean(ratios)), ""


def scale_factors(body_names, scaler, model_positions: dict | None = None, markers=None) -> ScaleFactors:
    """The per-body factors of a ModelScaler setup (see the module docstring).

    Args:
        body_names: the model's bodies.
        scaler: a :class:`~biomech.io.scale_setup.ModelScalerSetup`.
        model_positions: {marker: (3,) m} of the generic model (with its marker set) in the
            default pose; needed by ``measurements``.
        markers: the static trial; needed by ``measurements``.

    Raises:
        DataError: measurements are used without a marker file or a time range.
    """
    body_names = tuple(body_names)
    index = {b: i for i, b in enumerate(body_names)}
    factors = np.ones((len(body_names), 3))
    m_names, m_factors, skipped, ignored = [], [], [], []
    for step in scaler.scaling_order:
        if step == "measurements":
            applied = [m for m in scaler.measurements if m.apply]
            if not applied:
                continue
            if markers is None or model_positions is None:
                raise DataError("ModelScaler: measurements are used but no <marker_file> is given")
            if scaler.time_range is None:
                raise DataError("ModelScaler: measurements are used but <time_range> is not given")
            for m in applied:
                f, why = measurement_factor(model_positions, markers, m, scaler.time_range)
                if not np.isfinite(f):
                    warnings.warn(f"measurement {m.name!r} not used to scale the model: {why}", stacklevel=2)
                    skipped.append(m.name)
                    continue
                m_names.append(m.name)
                m_factors.append(f)
                for body, axes in m.body_scales:
                    if body not in index:
                        ignored.append(body)
                        continue
                    for ax in axes:
                        factors[index[body], "XYZ".index(ax)] = f
        elif step == "manualScale":
            for s in scaler.manual_scales:
                if not s.apply:
                    continue
                if s.segment not in index:
                    ignored.append(s.segment)
                    continue
                factors[index[s.segment]] = s.factors
        else:
            raise DataError(f"ModelScaler: unknown scaling step {step!r} (expected 'measurements' or 'manualScale')")
    return ScaleFactors(body_names, factors, tuple(m_names), np.array(m_factors), tuple(skipped),
                        tuple(dict.fromkeys(ignored)))


# ----------------------------------------------------------------------------- geometry


def _axis_weighted(axis, s) -> float:
    return float(np.abs(axis) @ s)


def scale_geometry(doc, factors: ScaleFactors) -> None:
    """Scale every geometric property of the document in place (module docstring)."""
    of = factors.of
    bodies = doc.bodies()
    for name, body in bodies.items():
        s = of(name)
        com = doc.vector(body, "mass_center", 3, default=(0, 0, 0), who=f"Body {name!r}")
        doc.set_property(body, "mass_center", com * s)

    for path, kind, elem in list(doc.frames()):
        base = doc.frame_base_body(path)
        s = of(base)
        who = f"frame {path!r}"
        for geo in elem.findall("attached_geometry/*"):
            if geo.find("scale_factors") is not None:
                doc.set_property(geo, "scale_factors", doc.vector(geo, "scale_factors", 3, who=who) * s)
        if kind == "offset":
            parent = elem.findtext("socket_parent")
            pbody = doc.frame_body(parent, path, who)[0]
            t = doc.vector(elem, "translation", 3, default=(0, 0, 0), who=who)
            doc.set_property(elem, "translation", t * of(pbody))
        for wrap in elem.findall("WrapObjectSet/objects/*"):
            _scale_wrap_object(doc, wrap, s, f"{who}, {wrap.tag} {wrap.get('name')!r}")

    for joint in doc.joints():
        if joint.tag != "CustomJoint":
            continue
        jname = joint.get("name", "")
        who = f"CustomJoint {jname!r}"
        parent = doc.frame_body(joint.findtext("socket_parent_frame") or "", f"/jointset/{jname}", who)[0]
        s = of(parent)
        axes = joint.findall("SpatialTransform/TransformAxis")
        for k, axis_el in enumerate(axes):
            if not (axis_el.get("name", "").startswith("translation") or (len(axes) == 6 and k >= 3)):
                continue
            slot = doc.function_slot(axis_el, "function")
            if slot is None:
                continue  # OpenSim's default: a LinearFunction (a dof) or Constant(0)
            container, fn = slot
            if fn.tag == "LinearFunction":
                c = doc.vector(fn, "coefficients", 2, who=who)
                if c[0] == 1.0 and c[1] == 0.0:
                    continue
            axis = doc.vector(axis_el, "axis", 3, default=(1, 0, 0), who=who)
            doc.multiply_function(container, fn, _axis_weighted(axis, s))

    for m in doc.markers():
        who = f"Marker {m.get('name')!r}"
        ref = m.findtext("socket_parent_frame") or m.findtext("body") or ""
        body = doc.frame_body(ref, "/markerset", who)[0]
        doc.set_property(m, "location", doc.vector(m, "location", 3, default=(0, 0, 0), who=who) * of(body))

    for force in doc.forces():
        fname = force.get("name", "")
        for gp in force.iter("GeometryPath"):
            owner = f"/forceset/{fname}/{gp.get('name', 'geometrypath')}"
            for p in gp.findall("PathPointSet/objects/*"):
                who = f"{force.tag} {fname!r}, {p.tag} {p.get('name')!r}"
                ref = p.findtext("socket_parent_frame") or p.findtext("body") or ""
                s = of(doc.frame_body(ref, owner, who)[0])
                if p.tag in ("PathPoint", "ConditionalPathPoint"):
                    doc.set_property(p, "location", doc.vector(p, "location", 3, who=who) * s)
                elif p.tag == "MovingPathPoint":
                    for k, ax in enumerate("xyz"):
                        if not (p.findtext(f"socket_{ax}_coordinate") or "").strip():
                            continue  # OpenSim scales only the coordinate-driven components
                        slot = doc.function_slot(p, f"{ax}_location")
                        if slot is not None:
                            doc.multiply_function(slot[0], slot[1], float(s[k]))
                else:
                    raise ModelError(f"{doc.path.name}: {who}: path point type {p.tag} cannot be scaled")

    contact = doc.model.find("ContactGeometrySet/objects")
    if contact is not None and len([c for c in contact if isinstance(c.tag, str)]):
        warnings.warn(f"{doc.path.name}: contact geometry is not scaled by biomech (its location and size "
                      f"keep their generic values)", stacklevel=2)


def _scale_wrap_object(doc, wrap, s, who: str) -> None:
    t = doc.vector(wrap, "translation", 3, default=(0, 0, 0), who=who)
    doc.set_property(wrap, "translation", t * s)
    R = rotation_body_fixed_xyz(doc.vector(wrap, "xyz_body_rotation", 3, default=(0, 0, 0), who=who))
    k = np.linalg.norm(R * s[:, None], axis=0)  # |R[:, i] * s| for i = x, y, z of the wrap frame
    if wrap.tag == "WrapEllipsoid":
        doc.set_property(wrap, "dimensions", doc.vector(wrap, "dimensions", 3, who=who) * k)
    elif wrap.tag == "WrapCylinder":
        doc.set_property(wrap, "radius", doc.number(wrap, "radius", who=who) * 0.5 * (k[0] + k[1]))
        doc.set_property(wrap, "length", doc.number(wrap, "length", who=who) * k[2])
    elif wrap.tag == "WrapSphere":
        doc.set_property(wrap, "radius", doc.number(wrap, "radius", who=who) * float(np.sum(s)) / 3.0)
    elif wrap.tag == "WrapTorus":
        for tag in ("inner_radius", "outer_radius"):
            doc.set_property(wrap, tag, doc.number(wrap, tag, who=who) * 0.5 * (k[0] + k[1]))
    else:
        raise ModelError(f"{doc.path.name}: {who}: wrap object type {wrap.tag} cannot be scaled")


# ----------------------------------------------------------------------------- mass properties


def _numerically_equal(a: float, b: float) -> bool:
    """SimTK::isNumericallyEqual with its default tolerance."""
    scale = max(abs(a), abs(b))
    return abs(a - b) <= (_SIGNIFICANT * scale if scale > 1.0 else _SIGNIFICANT)


def scaled_inertia(mass: float, inertia6, s, scale_mass: bool) -> tuple[float, np.ndarray]:
    """One body's mass and inertia after OpenSim's Body::scaleInertialProperties.

    Args:
        mass: kg.
        inertia6: (6,) kg m^2, about the centre of mass: xx yy zz xy xz yz.
        s: (3,) scale factors.
        scale_mass: multiply the mass by |s_x s_y s_z| (False when the mass distribution is
            preserved).

    Returns:
        (mass, inertia6) after scaling.
    """
    s = np.asarray(s, dtype=float)
    xx, yy, zz, xy, xz, yz = np.asarray(inertia6, dtype=float)
    I = np.array([[xx, xy, xz], [xy, yy, yz], [xz, yz, zz]])
    unscaled = float(mass)
    mass_factor = abs(s[0] * s[1] * s[2])
    new_mass = unscaled * mass_factor if scale_mass else unscaled
    if new_mass <= _EPS:
        I = np.zeros((3, 3))
    elif _numerically_equal(s[0], s[1]) and _numerically_equal(s[1], s[2]):
        if scale_mass:
            I = I * mass_factor
        I = I * s[0] * s[0]
    else:
        d = np.diag(I)
        if d[0] <= d[1]:
            axis = 0 if d[0] <= d[2] else 2
        else:
            axis = 1 if d[1] <= d[2] else 2
        term = 2.0 * d[axis] / unscaled
        radius = math.sqrt(term) if term >= 0.0 else 0.0
        other = 1 if axis == 0 else 0
        term = 12.0 * (d[other] - 0.25 * unscaled * radius * radius) / unscaled
        length = (math.sqrt(term) if term >= 0.0 else 0.0) * s[axis]
        a, b = [i for i in range(3) if i != axis]
        rad_sqr = radius * s[a] * radius * s[b]
        moments = np.full(3, new_mass * (length * length / 12.0 + 0.25 * rad_sqr))
        moments[axis] = 0.5 * new_mass * rad_sqr
        products = I * np.outer(s, s)
        if scale_mass:
            products = products * mass_factor
        I = products
        I[np.diag_indices(3)] = moments
    return new_mass, np.array([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]])


def scale_inertial_properties(doc, factors: ScaleFactors, scale_mass: bool) -> None:
    """Body::scaleInertialProperties for every body of the document, in place."""
    for name, body in doc.bodies().items():
        who = f"Body {name!r}"
        mass = doc.number(body, "mass", default=0.0, who=who)
        inertia = doc.vector(body, "inertia", 6, default=(0, 0, 0, 0, 0, 0), who=who)
        m, i6 = scaled_inertia(mass, inertia, factors.of(name), scale_mass)
        doc.set_property(body, "mass", m)
        doc.set_property(body, "inertia", i6)


def total_mass(doc) -> float:
    """Sum of the body masses of the document, kg."""
    return float(sum(doc.number(b, "mass", default=0.0, who=f"Body {n!r}") for n, b in doc.bodies().items()))


def scale_masses(doc, factor: float) -> None:
    """Body::scaleMass for every body: mass and inertia times ``factor``, in place."""
    for name, body in doc.bodies().items():
        who = f"Body {name!r}"
        doc.set_property(body, "mass", doc.number(body, "mass", default=0.0, who=who) * factor)
        doc.set_property(body, "inertia", doc.vector(body, "inertia", 6, default=(0,) * 6, who=who) * factor)


# ----------------------------------------------------------------------------- muscles


def rescale_muscles(doc, muscle_names, ratio) -> None:
    """Muscle::extendPostScale: optimal_fiber_length and tendon_slack_length of each named
    muscle times ``ratio`` (path length after / before scaling; a ratio that is not finite and
    positive leaves the muscle unchanged, as OpenSim does for a zero pre-scale length)."""
    ratio = np.asarray(ratio, dtype=float)
    by_name = {f.get("name"): f for f in doc.forces()}
    for name, r in zip(muscle_names, ratio):
        if not (np.isfinite(r) and r > 0):
            continue
        f = by_name.get(name)
        if f is None:
            raise ModelError(f"{doc.path.name}: muscle {name!r} is not in the ForceSet")
        for tag in ("optimal_fiber_length", "tendon_slack_length"):
            if f.find(tag) is not None:
                doc.set_property(f, tag, doc.number(f, tag, who=f"{f.tag} {name!r}") * r)
