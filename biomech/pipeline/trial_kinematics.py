"""The kinematic and load files a gait report needs besides inverse dynamics, written by
:func:`biomech.pipeline.analyze.analyze_trial` into the trial's results folder:

- ``<n>_coordinates.sto``: the coordinates of the input file (IK result) at the analysis frames,
  degrees for rotational and metres for translational coordinates, unfiltered;
- ``<n>_speeds.sto``: the coordinate speeds inverse dynamics used (low-pass filtered spline
  derivative), deg/s and m/s (joint power = moment x speed);
- ``<n>_segments.sto``: body frame origins in ground (m) of the root body (pelvis), the feet
  (``calcn_r``/``calcn_l``) and toes, and the root body's x axis in ground (its heading);
- ``<n>_grf.sto``: the three force components in ground (N) of every ground-expressed load;
- jump phases: :func:`jump_phases` splits a contact at the lowest pelvis height into landing
  and propulsion.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from biomech.io.storage import write_storage
from biomech.model.kinematics import body_poses
from biomech.numerics.coordinates import coordinate_values

#: bodies whose origins ``<n>_segments.sto`` holds when the model has them (the root body is added)
SEGMENT_BODIES = ("calcn_r", "calcn_l", "toes_r", "toes_l")


def _write(path: Path, time, labels, data, name: str, in_degrees: bool = False) -> str:
    write_storage(path, time, list(labels), np.asarray(data, float), name=name, in_degrees=in_degrees)
    return path.name


def root_body(model) -> str:
    """The body the ground joint moves (pelvis in gait models)."""
    for j in model.spec.joints:
        if j.parent == "ground":
            return j.child
    return model.body_names[0]


def write_coordinates_and_speeds(model, table, kinematics, out: Path, name: str) -> dict:
    """``<n>_coordinates.sto`` (the input file's values at the frames) and ``<n>_speeds.sto``
    (the speeds of inverse dynamics), degrees for rotational coordinates."""
    q_file = coordinate_values(model, table, missing="default")
    t = np.asarray(table.time, float)
    time = kinematics.time
    q = np.column_stack([np.interp(time, t, q_file[:, j]) for j in range(model.nq)])
    rot = np.array([m == "rotational" for m in model.coord_motion])
    scale = np.where(rot, 180.0 / np.pi, 1.0)
    names = list(model.coord_names)
    return {"coordinates": _write(out / f"{name}_coordinates.sto", time, names, q * scale, "Coordinates", True),
            "speeds": _write(out / f"{name}_speeds.sto", time, [n + "_speed" for n in names],
                             kinematics.v * scale, "Speeds", True)}


def write_segments(model, kinematics, out: Path, name: str) -> str:
    """``<n>_segments.sto``: origins (m) of the root body and the feet, and the root body's
    x axis, in ground, at the frames."""
    root = root_body(model)
    bodies = [root] + [b for b in SEGMENT_BODIES if b in model.body_names and b != root]
    idx = [model.body_names.index(b) for b in bodies]
    pos, rot = body_poses(model, kinematics.q)
    labels, cols = [], []
    for b, i in zip(bodies, idx):
        for k, ax in enumerate("xyz"):
            labels.append(f"{b}_{ax}")
            cols.append(pos[:, i, k])
    for k, ax in enumerate("xyz"):
        labels.append(f"{root}_heading_{ax}")
        cols.append(rot[:, idx[0], k, 0])
    return _write(out / f"{name}_segments.sto", kinematics.time, labels, np.column_stack(cols), "Segments")


def write_grf(loads, t0: float, t1: float, out: Path, name: str) -> str | None:
    """``<n>_grf.sto``: ``<load>_vx``, ``_vy``, ``_vz`` (N, ground axes) of every load expressed
    in ground, from 0.05 s before the window to 0.05 s after it."""
    ground = [F for F in loads.forces if F.force_expressed_in_body == "ground"]
    if not ground:
        return None
    keep = (loads.time >= t0 - 0.05) & (loads.time <= t1 + 0.05)
    labels = [f"{F.name}_v{ax}" for F in ground for ax in "xyz"]
    data = np.column_stack([F.force[keep, k] for F in ground for k in range(3)])
    return _write(out / f"{name}_grf.sto", loads.time[keep], labels, data, "Ground reaction forces")


def jump_phases(contacts: list[dict], time, pelvis_height) -> list[dict]:
    """Landing and propulsion of each contact phase (dicts with ``start``, ``end`` s): landing
    from contact to the lowest pelvis height inside it, propulsion from there to take-off.
    Returns dicts ``{"contact": s, "lowest": s, "take_off": s}``."""
    t = np.asarray(time, float)
    h = np.asarray(pelvis_height, float)
    out = []
    for c in contacts:
        inside = (t >= c["start"]) & (t <= c["end"])
        if not inside.any():
            continue
        k = np.flatnonzero(inside)[int(np.argmin(h[inside]))]
        out.append({"contact": float(c["start"]), "lowest": float(t[k]), "take_off": float(c["end"])})
    return out
