"""Reference scaled models from OpenSim 4.6's ScaleTool.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_scale.py

Cases (each setup is written to tests/reference/data/setup_scale_<case>.xml with paths relative
to that folder, so biomech's tests run the very same setup):

* ``gait2392``: data/gait2392/subject01_Setup_Scale.xml as shipped (measurements then manual
  scales, subject mass 72.6 kg, preserve_mass_distribution, marker placement on the static
  trial 1-2 s), except that ``model_file`` names data/gait2392/gait2392_thelen2003muscle.osim:
  the setup's ``gait2392_simbody.osim`` (the generic model of OpenSim's example) is not in
  data/, and gait2392_thelen2003muscle.osim is that generic model as shipped with OpenSim 4.
* ``gait2392_nonuniform``: the same generic model, manual scales only, different X/Y/Z factors
  for several bodies (NONUNIFORM), preserve_mass_distribution false, no subject mass (-1: masses
  scale with the volume), no marker placement. Exercises the non-uniform inertia rule, the
  axis-weighted joint translation functions and the MovingPathPoint functions.
* ``arm26_nonuniform``: data/arm26/arm26.osim, manual non-uniform scales of both arm segments,
  preserve_mass_distribution false and a subject mass of 4 kg (volume scaling, then
  normalisation), no marker placement. Exercises the scaling of wrap objects (cylinders,
  ellipsoids).

Outputs in tests/reference/data/ per case: ``scale_<case>.osim`` (OpenSim's final model),
``scale_<case>.npz`` (see ``extract``) and ``setup_scale_<case>.xml``.

With ``--biomech`` (default when /work/main/.venv exists) biomech's scaler is run on the same
setups (``python -m biomech.cli.scale``); the file it writes is opened with
``opensim.Model`` and compared with OpenSim's own scaled model (masses, inertias, muscle
properties, markers, body origins at the random poses); the numbers go into the README.
"""
from __future__ import annotations

import copy
import subprocess
import sys
import tempfile
import xml.etree.ElementTree as ET
from pathlib import Path

import numpy as np
import opensim as osim

from make_kinematics import (DATA, OUT, REPO, append_readme, coordinate_names, mat33, opensim_version,
                             random_poses, set_pose, vec3)

SEED = 20240620
N_POSES = 40
CONVERGED_ACCURACY = 1e-10
VENV_PYTHON = REPO / ".venv" / "bin" / "python"

NONUNIFORM = {  # body: (x, y, z) manual scale factors
    "pelvis": (1.10, 0.95, 1.05),
    "femur_r": (0.92, 1.15, 1.04),
    "femur_l": (1.06, 0.97, 0.90),
    "tibia_r": (1.08, 0.93, 1.12),
    "tibia_l": (0.96, 1.07, 1.01),
    "calcn_r": (1.12, 0.90, 1.03),
    "toes_l": (0.90, 1.10, 1.20),
    "torso": (1.05, 1.10, 0.94),
}
ARM26 = {"r_humerus": (1.10, 0.90, 1.20), "r_ulna_radius_hand": (0.95, 1.15, 1.05)}

CASES = {
    "gait2392": dict(template=DATA / "gait2392" / "subject01_Setup_Scale.xml",
                     model=DATA / "gait2392" / "gait2392_thelen2003muscle.osim"),
    "gait2392_nonuniform": dict(template=DATA / "gait2392" / "subject01_Setup_Scale.xml",
                                model=DATA / "gait2392" / "gait2392_thelen2003muscle.osim",
                                manual=NONUNIFORM, order="manualScale", preserve=False, mass=-1.0,
                                place_markers=False),
    "arm26_nonuniform": dict(template=DATA / "gait2392" / "subject01_Setup_Scale.xml",
                             model=DATA / "arm26" / "arm26.osim", marker_set=None, measurements=False,
                             manual=ARM26, order="manualScale", preserve=False, mass=4.0,
                             place_markers=False),
}

osim.Logger.setLevelString("error")


# --------------------------------------------------------------------------------------------
# setups
# --------------------------------------------------------------------------------------------
def _rel(path: Path) -> str:
    """``path`` relative to OUT (where the setup is written), POSIX separators."""
    import os
    return Path(os.path.relpath(path, OUT)).as_posix()


def _set(parent: ET.Element, tag: str, text: str) -> None:
    el = parent.find(tag)
    if el is None:
        el = ET.SubElement(parent, tag)
    el.text = f" {text} "


def write_setup(case: str, spec: dict) -> Path:
    """The case's setup, derived from the template, with every file relative to OUT."""
    tree = ET.parse(spec["template"])
    tool = tree.getroot().find("ScaleTool")
    base = spec["template"].parent
    tool.set("name", "subject01" if case.startswith("gait2392") else "arm26_scaled")
    gmm = tool.find("GenericModelMaker")
    _set(gmm, "model_file", _rel(spec["model"]))
    ms_file = spec.get("marker_set", base / gmm.findtext("marker_set_file").strip())
    _set(gmm, "marker_set_file", _rel(ms_file) if ms_file is not None else "Unassigned")
    scaler = tool.find("ModelScaler")
    for tag in ("marker_file",):
        _set(scaler, tag, _rel(base / scaler.findtext(tag).strip()))
    placer = tool.find("MarkerPlacer")
    _set(placer, "marker_file", _rel(base / placer.findtext("marker_file").strip()))
    for node, tag in ((scaler, "output_model_file"), (scaler, "output_scale_file"),
                      (placer, "output_motion_file"), (placer, "output_model_file"),
                      (placer, "output_marker_file")):
        _set(node, tag, "Unassigned")
    if "order" in spec:
        _set(scaler, "scaling_order", spec["order"])
    if "preserve" in spec:
        _set(scaler, "preserve_mass_distribution", "true" if spec["preserve"] else "false")
    if "mass" in spec:
        _set(tool, "mass", f"{spec['mass']:.8f}")
    if spec.get("measurements", True) is False:
        objects = scaler.find("MeasurementSet/objects")
        for m in list(objects):
            objects.remove(m)
    if "manual" in spec:
        objects = scaler.find("ScaleSet/objects")
        template = copy.deepcopy(objects[0])
        for s in list(objects):
            objects.remove(s)
        for body, f in spec["manual"].items():
            s = copy.deepcopy(template)
            _set(s, "scales", " ".join(f"{v:.8f}" for v in f))
            _set(s, "segment", body)
            _set(s, "apply", "true")
            objects.append(s)
    if spec.get("place_markers", True) is False:
        _set(placer, "apply", "false")
    path = OUT / f"setup_scale_{case}.xml"
    ET.indent(tree, "\t")
    tree.write(path, encoding="UTF-8", xml_declaration=True)
    return path


# --------------------------------------------------------------------------------------------
# OpenSim run and extraction
# --------------------------------------------------------------------------------------------
def run_scale_tool(setup: Path, tmp: Path) -> dict:
    """Run the ScaleTool of ``setup`` with every path made absolute; outputs into tmp."""
    tool = osim.ScaleTool(str(setup))
    base = setup.parent

    def absolute(name: str) -> str:
        return str((base / name.strip()).resolve())

    tool.setPathToSubject("")
    g = tool.getGenericModelMaker()
    g.setModelFileName(absolute(g.getModelFileName()))
    if g.getMarkerSetFileName().strip() not in ("", "Unassigned"):
        g.setMarkerSetFileName(absolute(g.getMarkerSetFileName()))
    ms = tool.getModelScaler()
    ms.setMarkerFileName(absolute(ms.getMarkerFileName()))
    ms.setOutputModelFileName(str(tmp / "scaled_only.osim"))
    ms.setOutputScaleFileName(str(tmp / "scale_set.xml"))
    mp = tool.getMarkerPlacer()
    placed = mp.getApply()
    mp.setStaticPoseFileName(absolute(mp.getStaticPoseFileName()))
    mp.setOutputModelFileName(str(tmp / "scaled.osim"))
    mp.setOutputMotionFileName(str(tmp / "static_pose.mot"))
    ok = tool.run()
    # MarkerPlacer::processModel returns false when not applied, and so does ScaleTool::run
    assert ok or (not placed and (tmp / "scaled_only.osim").exists()), f"ScaleTool failed on {setup}"
    final = tmp / ("scaled.osim" if placed else "scaled_only.osim")
    return dict(tool=tool, final=final, scaled_only=tmp / "scaled_only.osim",
                scale_set=tmp / "scale_set.xml", static=tmp / "static_pose.mot" if placed else None,
                placed=placed)


def measurement_factors(tool) -> tuple[list[str], np.ndarray]:
    """Each applied measurement's factor, from OpenSim's own ModelScaler on the generic model."""
    scaler = tool.getModelScaler()
    mset = scaler.getMeasurementSet()
    if mset.getSize() == 0:
        return [], np.zeros(0)
    model = tool.createModel()
    state = model.initSystem()
    data = osim.MarkerData(scaler.getMarkerFileName())
    data.convertToUnits(model.getLengthUnits())
    names, factors = [], []
    for i in range(mset.getSize()):
        m = mset.get(i)
        if m.getApply():
            names.append(m.getName())
            factors.append(scaler.computeMeasurementScaleFactor(state, model, data, m))
    return names, np.array(factors)


def scale_set_factors(path: Path) -> dict[str, np.ndarray]:
    root = ET.parse(path).getroot()
    return {s.findtext("segment").strip(): np.array([float(v) for v in s.findtext("scales").split()])
            for s in root.iter("Scale")}


def geometry_factors(path: Path) -> dict[str, np.ndarray]:
    """Full-precision body scale factors: the scale_factors OpenSim wrote into each body's first
    attached Mesh (1 1 1 in the generic models)."""
    root = ET.parse(path).getroot()
    out = {}
    for body in root.iter("Body"):
        mesh = body.find("attached_geometry/Mesh")
        if mesh is not None:
            out[body.get("name")] = np.array([float(v) for v in mesh.findtext("scale_factors").split()])
    return out


def muscle_table(model, state) -> dict:
    ms = model.getMuscles()
    names = [ms.get(i).getName() for i in range(ms.getSize())]
    return dict(muscle_names=np.array(names),
                optimal_fiber_length=np.array([ms.get(i).getOptimalFiberLength() for i in range(ms.getSize())]),
                tendon_slack_length=np.array([ms.get(i).getTendonSlackLength() for i in range(ms.getSize())]),
                muscle_length_default=np.array([ms.get(i).getLength(state) for i in range(ms.getSize())]))


def marker_table(model) -> dict:
    mk = model.getMarkerSet()
    return dict(marker_names=np.array([mk.get(i).getName() for i in range(mk.getSize())]),
                marker_frame=np.array([mk.get(i).getParentFrame().getName() for i in range(mk.getSize())]),
                marker_location=np.array([vec3(mk.get(i).get_location()) for i in range(mk.getSize())]).reshape(-1, 3),
                marker_fixed=np.array([bool(mk.get(i).get_fixed()) for i in range(mk.getSize())]))


def wrap_table(path: Path) -> dict:
    """Wrap objects of a model file: body, name, type, translation and dimensions (radius,
    length for cylinders; dimensions for ellipsoids; radius for spheres; inner, outer radius for
    tori; NaN-padded to 3)."""
    root = ET.parse(path).getroot()
    rows = []
    for body in root.iter("Body"):
        for w in body.findall("WrapObjectSet/objects/*"):
            dims = {"WrapCylinder": ("radius", "length"), "WrapEllipsoid": ("dimensions",),
                    "WrapSphere": ("radius",), "WrapTorus": ("inner_radius", "outer_radius")}[w.tag]
            d = [float(v) for tag in dims for v in w.findtext(tag).split()]
            rows.append((body.get("name"), w.get("name"), w.tag,
                         [float(v) for v in w.findtext("translation").split()], d + [np.nan] * (3 - len(d))))
    return dict(wrap_body=np.array([r[0] for r in rows]), wrap_name=np.array([r[1] for r in rows]),
                wrap_type=np.array([r[2] for r in rows]),
                wrap_translation=np.array([r[3] for r in rows]).reshape(-1, 3),
                wrap_dimensions=np.array([r[4] for r in rows]).reshape(-1, 3))


def model_arrays(path: Path, q: np.ndarray | None = None, seed: int | None = None) -> dict:
    """Everything compared of one model file; random poses drawn (``seed``) or given (``q``)."""
    model = osim.Model(str(path))
    state = model.initSystem()
    bodies = model.getBodySet()
    out = dict(body_names=np.array([bodies.get(i).getName() for i in range(bodies.getSize())]),
               body_mass=np.array([bodies.get(i).getMass() for i in range(bodies.getSize())]),
               body_com=np.array([vec3(bodies.get(i).getMassCenter()) for i in range(bodies.getSize())]),
               total_mass=model.getTotalMass(state))
    inertia = []
    for i in range(bodies.getSize()):
        I = bodies.get(i).getInertia()
        inertia.append(np.r_[vec3(I.getMoments()), vec3(I.getProducts())])
    out["body_inertia"] = np.array(inertia)
    out.update(muscle_table(model, state))
    out.update(marker_table(model))
    out.update(wrap_table(path))
    if q is None:
        q = random_poses(model, np.random.default_rng(seed), N_POSES)
    pos, rot, mk, lengths = [], [], [], []
    markers = model.getMarkerSet()
    muscles = model.getMuscles()
    for k in range(q.shape[0]):
        set_pose(model, state, q[k])
        lengths.append([muscles.get(i).getLength(state) for i in range(muscles.getSize())])
        pos.append([vec3(bodies.get(i).getPositionInGround(state)) for i in range(bodies.getSize())])
        rot.append([mat33(bodies.get(i).getTransformInGround(state).R()) for i in range(bodies.getSize())])
        mk.append([vec3(markers.get(i).getLocationInGround(state)) for i in range(markers.getSize())])
    out.update(coord_names=np.array(coordinate_names(model)), q=q, body_pos=np.array(pos),
               body_rot=np.array(rot), marker_pos=np.array(mk).reshape(q.shape[0], -1, 3),
               muscle_length=np.array(lengths).reshape(q.shape[0], -1))
    return out


def static_pose(path: Path, coord_names) -> np.ndarray:
    """The static pose OpenSim's MarkerPlacer solved (its states file), CoordinateSet order."""
    lines = path.read_text().splitlines()
    k = next(i for i, line in enumerate(lines) if line.strip().lower() == "endheader")
    labels = lines[k + 1].split("\t")
    values = [float(v) for v in lines[k + 2].split()]
    col = {lab.strip(): v for lab, v in zip(labels, values)}
    out = []
    for name in coord_names:
        key = next(lab for lab in col if lab.endswith(f"/{name}/value"))
        out.append(col[key])
    return np.array(out)


def _write_trc(path: Path, names: list[str], xyz: np.ndarray, times: tuple) -> None:
    """A .trc in metres holding the same marker positions at each of ``times``."""
    n = len(names)
    lines = [f"PathFileType\t4\t(X/Y/Z)\t{path.name}",
             "DataRate\tCameraRate\tNumFrames\tNumMarkers\tUnits\tOrigDataRate\tOrigDataStartFrame\tOrigNumFrames",
             f"60\t60\t{len(times)}\t{n}\tm\t60\t1\t{len(times)}",
             "Frame#\tTime\t" + "\t\t\t".join(names),
             "\t\t" + "\t".join(f"X{i + 1}\tY{i + 1}\tZ{i + 1}" for i in range(n)), ""]
    for k, t in enumerate(times):
        lines.append(f"{k + 1}\t{t!r}\t" + "\t".join(repr(float(v)) for v in xyz.ravel()))
    path.write_text("\n".join(lines) + "\n")


def place_markers_python(setup: Path, scaled_only: Path, tmp: Path, accuracy: float | None) -> dict:
    """MarkerPlacer::processModel replicated with the Python API on the ModelScaler's output,
    with the IK solver's accuracy set (None: the solver's default, as the MarkerPlacer leaves
    it). Returns the static pose and the placed markers (parent frame, location)."""
    tool = osim.ScaleTool(str(setup))
    mp = tool.getMarkerPlacer()
    trc = str((setup.parent / mp.getStaticPoseFileName().strip()).resolve())
    t0, t1 = mp.getTimeRange().get(0), mp.getTimeRange().get(1)
    model = osim.Model(str(scaled_only))
    data = osim.MarkerData(trc)
    data.averageFrames(mp.getMaxMarkerMovement(), t0, t1)
    data.convertToUnits(model.getLengthUnits())
    names = [data.getMarkerNames().get(i) for i in range(data.getNumMarkers())]
    frame = data.getFrame(0)
    xyz = np.array([vec3(frame.getMarker(i)) for i in range(len(names))])
    keep = osim.ArrayStr()
    for n in names:
        keep.append(n)
    model.deleteUnusedMarkers(keep)
    state = model.initSystem()
    state.setTime(t0)
    path = tmp / f"static_mean_{accuracy}.trc"
    _write_trc(path, names, xyz, (t0, t1))
    weights = osim.SetMarkerWeights()
    crefs = osim.SimTKArrayCoordinateReference()
    tasks = mp.getIKTaskSet()
    cs = model.getCoordinateSet()
    for i in range(tasks.getSize()):
        task = tasks.get(i)
        if not task.getApply():
            continue
        ct = osim.IKCoordinateTask.safeDownCast(task)
        if ct is None:
            weights.cloneAndAppend(osim.MarkerWeight(task.getName(), task.getWeight()))
            continue
        value = (cs.get(ct.getName()).getValue(state) if ct.getValueType() == osim.IKCoordinateTask.DefaultValue
                 else ct.getValue())
        ref = osim.CoordinateReference(ct.getName(), osim.Constant(value))
        ref.setWeight(ct.getWeight())
        crefs.push_back(ref)
    mref = osim.MarkersReference(str(path), weights)
    solver = osim.InverseKinematicsSolver(model, mref, crefs, float("inf"))
    if accuracy is not None:
        solver.setAccuracy(accuracy)
    solver.assemble(state)
    model.realizePosition(state)
    ground = model.getGround()
    mk = model.updMarkerSet()
    for i in range(mk.getSize()):
        m = mk.get(i)
        if m.get_fixed() or m.getName() not in names:
            continue
        p = xyz[names.index(m.getName())]
        if np.all(np.isfinite(p)):
            m.set_location(ground.findStationLocationInAnotherFrame(state, osim.Vec3(*p), m.getParentFrame()))
    q = np.array([cs.get(j).getValue(state) for j in range(cs.getSize())])
    return dict(q=q, names=np.array([mk.get(i).getName() for i in range(mk.getSize())]),
                location=np.array([vec3(mk.get(i).get_location()) for i in range(mk.getSize())]))


def make_case(case: str, spec: dict, tmp: Path) -> dict:
    setup = write_setup(case, spec)
    run = run_scale_tool(setup, tmp)
    final = OUT / f"scale_{case}.osim"
    final.write_text(run["final"].read_text())
    arrays = model_arrays(final, seed=SEED + sorted(CASES).index(case))
    generic = osim.Model(str(spec["model"]))
    gstate = generic.initSystem()
    gm = muscle_table(generic, gstate)
    arrays.update({f"generic_{k}": v for k, v in gm.items() if k != "muscle_names"})
    factors_file = scale_set_factors(run["scale_set"])
    factors_geo = geometry_factors(final)
    names = list(arrays["body_names"])
    arrays["scale_factors"] = np.array([factors_geo.get(b, factors_file[b]) for b in names])
    arrays["scale_factors_from_file"] = np.array([factors_file[b] for b in names])
    m_names, m_factors = measurement_factors(run["tool"])
    arrays["measurement_names"] = np.array(m_names)
    arrays["measurement_factor"] = m_factors
    only = osim.Model(str(run["scaled_only"]))
    only.initSystem()
    so = marker_table(only)
    arrays["scaled_only_marker_names"] = so["marker_names"]
    arrays["scaled_only_marker_location"] = so["marker_location"]
    ostate = only.initSystem()
    arrays["scaled_only_muscle_length_default"] = muscle_table(only, ostate)["muscle_length_default"]
    if run["static"] is not None:
        arrays["static_q"] = static_pose(run["static"], list(arrays["coord_names"]))
        # the same placement driven from Python: with the solver's default accuracy it must give
        # the ScaleTool's markers; with a tight accuracy it gives the converged static pose
        same = place_markers_python(setup, run["scaled_only"], tmp, None)
        order = [list(same["names"]).index(n) for n in arrays["marker_names"]]
        arrays["replicated_marker_error"] = np.abs(same["location"][order] - arrays["marker_location"]).max()
        assert arrays["replicated_marker_error"] < 1e-4, "the Python placement does not reproduce the ScaleTool"
        conv = place_markers_python(setup, run["scaled_only"], tmp, CONVERGED_ACCURACY)
        arrays["converged_static_q"] = conv["q"]
        arrays["converged_marker_location"] = conv["location"][order]
        print(f"{case}: converged placement moves markers by up to "
              f"{1e3 * np.abs(conv['location'][order] - arrays['marker_location']).max():.2f} mm")
    arrays["seed"] = SEED + sorted(CASES).index(case)
    np.savez_compressed(OUT / f"scale_{case}.npz", **arrays)
    print(f"{case}: wrote scale_{case}.osim/.npz, setup_scale_{case}.xml; "
          f"total mass {arrays['total_mass']:.6f} kg")
    return dict(setup=setup, arrays=arrays, final=final)


# --------------------------------------------------------------------------------------------
# biomech's file, opened by OpenSim
# --------------------------------------------------------------------------------------------
def check_biomech(case: str, made: dict, tmp: Path) -> dict | None:
    if not VENV_PYTHON.exists():
        return None
    out = tmp / f"biomech_{case}.osim"
    cmd = [str(VENV_PYTHON), "-m", "biomech.cli.scale", "--setup", str(made["setup"]), "--out", str(out)]
    res = subprocess.run(cmd, cwd=REPO, capture_output=True, text=True)
    if res.returncode != 0:
        print(res.stdout, res.stderr, file=sys.stderr)
        raise RuntimeError(f"biomech scale failed on {case}")
    ref = made["arrays"]
    got = model_arrays(out, q=ref["q"])  # opensim.Model(...) + initSystem: raises if OpenSim cannot open it
    rel = lambda a, b: float(np.max(np.abs(a - b) / np.maximum(np.abs(b), 1e-12))) if np.size(b) else 0.0  # noqa: E731
    assert list(got["body_names"]) == list(ref["body_names"])
    assert list(got["muscle_names"]) == list(ref["muscle_names"])
    mk = {n: i for i, n in enumerate(got["marker_names"])}
    assert set(mk) == set(ref["marker_names"])
    order = [mk[n] for n in ref["marker_names"]]
    inertia_ok = np.abs(ref["body_inertia"]) > 1e-12
    return dict(mass=rel(got["body_mass"], ref["body_mass"]),
                inertia=rel(got["body_inertia"][inertia_ok], ref["body_inertia"][inertia_ok]) if inertia_ok.any() else 0.0,
                lopt=rel(got["optimal_fiber_length"], ref["optimal_fiber_length"]),
                lts=rel(got["tendon_slack_length"], ref["tendon_slack_length"]),
                marker=float(np.max(np.abs(got["marker_location"][order] - ref["marker_location"]))) if order else 0.0,
                marker_converged=float(np.max(np.abs(got["marker_location"][order] - ref["converged_marker_location"])))
                if "converged_marker_location" in ref else float("nan"),
                origin=float(np.max(np.abs(got["body_pos"] - ref["body_pos"]))),
                length=float(np.max(np.abs(got["muscle_length"] - ref["muscle_length"])))
                if ref["muscle_names"].size else 0.0)


def main() -> None:
    with_biomech = "--no-biomech" not in sys.argv
    rows, checks = [], []
    with tempfile.TemporaryDirectory() as td:
        for case, spec in CASES.items():
            tmp = Path(td) / case
            tmp.mkdir()
            made = make_case(case, spec, tmp)
            a = made["arrays"]
            rows.append(f"| `{case}` | `{_rel(spec['model'])}` | {a['body_names'].size} | "
                        f"{a['muscle_names'].size} | {a['marker_names'].size} | {a['total_mass']:.6f} | "
                        f"{int(a['seed'])} |")
            if with_biomech:
                c = check_biomech(case, made, tmp)
                if c is not None:
                    checks.append(f"| `{case}` | {c['mass']:.1e} | {c['inertia']:.1e} | {c['lopt']:.1e} | "
                                  f"{c['lts']:.1e} | {1e3 * c['marker']:.2e} | {1e3 * c['marker_converged']:.2e} | "
                                  f"{1e3 * c['origin']:.2e} | {1e3 * c['length']:.2e} |")
                    print(f"{case}: biomech's file opened by OpenSim: {c}")
    body = f"""
Tool: OpenSim version {opensim_version()} `ScaleTool` (Python bindings). Script:
`tests/reference/make_scale.py` (`/work/osimenv/bin/python tests/reference/make_scale.py`).

Each case's setup is committed as `setup_scale_<case>.xml` (paths relative to this folder); the
script runs OpenSim's ScaleTool on it (paths made absolute, outputs to a temporary folder) and
keeps the final model as `scale_<case>.osim` (after marker placement when it is applied, else
the ModelScaler's output). Cases:

- `gait2392`: `data/gait2392/subject01_Setup_Scale.xml` as shipped (measurements torso, pelvis,
  thigh, shank, foot from the static trial 1-2 s, then the manual femur and tibia factors;
  subject mass 72.6 kg; preserve_mass_distribution true; marker placement with the setup's IK
  tasks), except `model_file`: the setup names `gait2392_simbody.osim`, which is not in data/;
  the generic model used is `data/gait2392/gait2392_thelen2003muscle.osim` (OpenSim 4's generic
  gait2392, no markers of its own: all come from `gait2392_Scale_MarkerSet.xml`).
- `gait2392_nonuniform`: same generic model, manual scales only, X/Y/Z factors differing for
  pelvis, femurs, tibiae, calcn_r, toes_l, torso; preserve_mass_distribution false; mass -1
  (no normalisation); no marker placement.
- `arm26_nonuniform`: `data/arm26/arm26.osim`, manual factors r_humerus (1.10, 0.90, 1.20),
  r_ulna_radius_hand (0.95, 1.15, 1.05); preserve_mass_distribution false; subject mass 4 kg;
  no marker placement; wrap cylinders and ellipsoids scaled.

| case | generic model | bodies | muscles | markers | total mass (kg) | pose seed |
|---|---|---|---|---|---|---|
{chr(10).join(rows)}

Arrays of `scale_<case>.npz` (of the final model unless prefixed): `body_names` (BodySet order),
`scale_factors` (n_bodies, 3) (from the scale_factors OpenSim writes into each body's attached
Mesh, full precision; `scale_factors_from_file` are the same from the ModelScaler's scale-set
file, 6 digits), `body_mass`, `body_com`, `body_inertia` (xx yy zz xy xz yz about the COM),
`total_mass`, `muscle_names`, `optimal_fiber_length`, `tendon_slack_length`,
`muscle_length_default` (path length at the default pose), `generic_*` the same of the generic
model, `scaled_only_muscle_length_default`, `marker_names`, `marker_frame`, `marker_location`
(in the parent frame), `marker_fixed`, `scaled_only_marker_*` (ModelScaler output, before
marker placement), `measurement_names`, `measurement_factor` (OpenSim's
`ModelScaler.computeMeasurementScaleFactor` on the generic model with the marker set),
`static_q` (the pose the MarkerPlacer's IK solved, from its states file; gait2392 only),
`wrap_*` (body, name, type, translation, dimensions), and {N_POSES} random poses `q`
(each coordinate uniform in its range, `default_rng(seed)`) with `body_pos`, `body_rot`,
`marker_pos` in ground and `muscle_length` (path lengths, m).

Marker placement and OpenSim's solver accuracy (gait2392): the MarkerPlacer solves the static
pose with `InverseKinematicsSolver` at its default accuracy (it sets none), which stops before
the minimum. The script replays the MarkerPlacer from Python on the ModelScaler's output (same
averaged markers, tasks, coordinate references, `assemble`, then each free marker moved to
`ground.findStationLocationInAnotherFrame`): with the default accuracy it reproduces the
ScaleTool's markers to `replicated_marker_error` (m); with `setAccuracy({CONVERGED_ACCURACY:g})` it
gives `converged_static_q` and `converged_marker_location`. The converged pose has a lower IK
cost; the torso markers (weight 1, a weakly determined lumbar joint) move by up to 7.9 mm
between the two.

biomech's scaler on the same setups (`python -m biomech.cli.scale --setup
setup_scale_<case>.xml --out ...`), the written file opened with `opensim.Model` + `initSystem`
and compared with OpenSim's scaled model (max relative error of masses, inertias, optimal fiber
and tendon slack lengths; max absolute error of marker locations, body origins at the random
poses and muscle path lengths at the random poses, mm; markers against the ScaleTool's output
and against the converged placement):

| case | mass | inertia | l_opt | l_ts | markers (mm) | markers, converged (mm) | origins (mm) | lengths (mm) |
|---|---|---|---|---|---|---|---|---|
{chr(10).join(checks) if checks else '| (not run) | | | | | | | | |'}
"""
    append_readme("Scaling (make_scale.py)", body)


if __name__ == "__main__":
    main()
