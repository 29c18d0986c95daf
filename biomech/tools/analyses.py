"""The OpenSim-style tools: one trial in, OpenSim-format files out.

Each function mirrors an OpenSim tool or analysis (BodyKinematics, InverseDynamicsTool,
MuscleAnalysis), takes paths or objects, writes into ``out_dir`` with OpenSim's file and
column names, and returns the paths written. The command line (:mod:`biomech.cli`) and the
pipeline are thin layers over these.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from biomech.numerics.coordinates import coordinate_values, prepare_coordinates
from biomech.io.storage import write_storage
from biomech.model.kinematics import body_fixed_xyz, body_poses
from biomech.path.muscle_set import muscle_geometry
from biomech.tools import inputs
from biomech.tools.inverse_dynamics import inverse_dynamics
from biomech.tools.load import load_model
from biomech.tools.static_optimization import static_optimization


def _name(path) -> str:
    stem = Path(path).stem
    for suffix in ("_ik", "_IK"):
        if stem.endswith(suffix):
            return stem[: -len(suffix)]
    return stem


def _model(model):
    return load_model(model) if inputs.is_path(model) else model


def body_kinematics(model, coordinates, out_dir, *, point: str = "com", name: str | None = None) -> Path:
    """Write ``<name>_BodyKinematics_pos_global.sto``: per body ``<body>_X/_Y/_Z`` (m) and
    body-fixed X-Y-Z orientation angles ``<body>_Ox/_Oy/_Oz`` (degrees), one row per row of the
    coordinates file, ground frame.

    ``point='com'`` (default) reports each body's centre of mass and appends the whole-body
    ``center_of_mass_X/Y/Z``, exactly as OpenSim's BodyKinematics analysis does;
    ``point='origin'`` reports the body frame origins instead. Coordinates missing from the
    file take their default values, with a warning naming them.
    """
    model = _model(model)
    table = inputs.table(coordinates)
    q = coordinate_values(model, table, missing="default")
    pos, rot = body_poses(model, q)
    if point == "com":
        com_local = np.array([b.com for b in model.spec.bodies])  # BodySet order = body_names
        pos = pos + np.einsum("nbij,bj->nbi", rot, com_local)
    elif point != "origin":
        raise ValueError("point must be 'com' or 'origin'")
    ang = np.rad2deg(body_fixed_xyz(rot))
    labels, cols = [], []
    for b, body in enumerate(model.body_names):
        labels += [f"{body}_X", f"{body}_Y", f"{body}_Z", f"{body}_Ox", f"{body}_Oy", f"{body}_Oz"]
        cols += [pos[:, b, 0], pos[:, b, 1], pos[:, b, 2], ang[:, b, 0], ang[:, b, 1], ang[:, b, 2]]
    if point == "com":
        masses = model.body_mass
        com = np.einsum("b,nbi->ni", masses, pos) / masses.sum()
        labels += ["center_of_mass_X", "center_of_mass_Y", "center_of_mass_Z"]
        cols += [com[:, 0], com[:, 1], com[:, 2]]
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    path = out_dir / f"{name or _name(getattr(table, 'path', None) or 'trial')}_BodyKinematics_pos_global.sto"
    write_storage(path, table.time, labels, np.column_stack(cols), name="Positions", in_degrees=True)
    return path


def inverse_dynamics_tool(model, coordinates, external_loads, out_dir, *, t0=None, t1=None, lowpass=None,
                          name: str | None = None, simbody_compat: bool = False) -> dict:
    """Run inverse dynamics and write ``<name>_id.sto`` (OpenSim's columns, N m and N) and
    ``<name>_id_residuals.sto`` (root residual force and moment). Returns paths and the summary."""
    model = _model(model)
    res = inverse_dynamics(model, coordinates, external_loads, t0=t0, t1=t1, lowpass=lowpass,
                           simbody_compat=simbody_compat)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = name or _name(coordinates if isinstance(coordinates, (str, Path)) else "trial")
    p, r = res.write(out_dir, name)
    return {"id": p, "residuals": r, "summary": res.residual_summary(), "result": res}


def muscle_analysis(model, coordinates, out_dir, *, speeds=None, t0=None, t1=None, lowpass=None,
                    name: str | None = None) -> dict:
    """OpenSim's MuscleAnalysis geometry outputs: ``<name>_MuscleAnalysis_Length.sto`` (m),
    ``<name>_MuscleAnalysis_MomentArm_<coord>.sto`` for every coordinate (m), and
    ``<name>_MuscleAnalysis_Speed.sto`` (m/s) from the given speeds file or from the quintic
    spline derivative of the coordinates, as OpenSim's AnalyzeTool does."""
    model = _model(model)
    table = inputs.table(coordinates)
    kin = prepare_coordinates(model, table, t0, t1, lowpass)
    v = kin.v
    if speeds is not None:
        st = inputs.table(speeds)
        vs = coordinate_values(model, st, missing="error")
        v = np.column_stack([np.interp(kin.time, st.time, vs[:, c]) for c in range(model.nq)])
    geo = muscle_geometry(model, kin.q, v)
    out_dir = Path(out_dir)
    out_dir.mkdir(parents=True, exist_ok=True)
    name = name or _name(coordinates if isinstance(coordinates, (str, Path)) else "trial")
    names = list(model.muscles.names)
    written = {"length": out_dir / f"{name}_MuscleAnalysis_Length.sto",
               "speed": out_dir / f"{name}_MuscleAnalysis_Speed.sto"}
    write_storage(written["length"], kin.time, names, geo.lengths, name="Length")
    write_storage(written["speed"], kin.time, names, geo.speeds, name="Speed")
    for c, coord in enumerate(model.coord_names):
        p = out_dir / f"{name}_MuscleAnalysis_MomentArm_{coord}.sto"
        write_storage(p, kin.time, names, geo.moment_arms[:, :, c], name=f"MomentArm_{coord}")
        written[f"moment_arm_{coord}"] = p
    return written


def static_optimization_tool(model, coordinates, external_loads, out_dir, *, actuators=None, t0=None, t1=None,
                             lowpass=None, tendon="rigid", passive="exclude", solver="daqp", reserves=None,
                             name: str | None = None, substeps: int = 1, simbody_compat: bool = False) -> dict:
    """Static optimization, written as OpenSim's ``<name>_StaticOptimization_activation.sto`` and
    ``_force.sto`` plus ``_status.sto`` (per-frame status, violation, cost, solve time).
    ``substeps``: tendon-dynamics sub-intervals per frame of the compliant formulation."""
    model = _model(model)
    options = dict(passive=passive) if tendon == "rigid" else dict(substeps=substeps)
    res = static_optimization(model, coordinates, external_loads, actuators=actuators, t0=t0, t1=t1,
                              lowpass=lowpass, tendon=tendon, solver=solver, reserves=reserves,
                              simbody_compat=simbody_compat, **options)
    name = name or _name(coordinates if isinstance(coordinates, (str, Path)) else "trial")
    return {"paths": res.write(out_dir, name), "result": res}  # paths: list of the files written
