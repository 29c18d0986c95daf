"""The gait-lab sections of a trial report: spatio-temporal table, joint angles, joint moments
(N m/kg) and powers (W/kg), ground reaction forces (% body weight), muscle activations and forces
by group, and EMG; left (red) and right (green) overlaid, every cycle thin and the mean bold, a
grey band of normative data (:mod:`biomech.report.normative`) or of the trial's own cycles.

Every figure's curves are also written as a CSV file (:class:`CurveExport`), one column per
curve, sampled at the plotted abscissa (% of cycle or s)."""
from __future__ import annotations

import re
from pathlib import Path

import numpy as np

from biomech.report.axis import CurveAxis
from biomech.report.clinical import FOOT_PROGRESSION, clinical_variables, side_name
from biomech.report.figures import side_panels
from biomech.report.groups import group_members, group_mean, group_sum
from biomech.report.spatiotemporal import ROWS, progression_axes, spatiotemporal

G = 9.80665
#: the trial's own band needs this many cycles (both sides pooled); with fewer it would only
#: span the difference between the sides
MIN_BAND_CYCLES = 4
#: the plane of each clinical variable, as a panel title says it
PLANE = {"hip_flexion": "flexion/extension", "hip_adduction": "ab/adduction", "hip_rotation": "rotation",
         "knee_flexion": "flexion/extension", "knee_adduction": "ab/adduction", "knee_rotation": "rotation",
         "ankle_dorsiflexion": "dorsi/plantarflexion", "subtalar_inversion": "inversion/eversion"}


class CurveExport:
    """The CSV files of a report's curves, in ``folder`` (created on first write)."""

    def __init__(self, folder: Path):
        self.folder = Path(folder)
        self.written: list[Path] = []

    def write(self, name: str, axis: CurveAxis, panels: list[dict]) -> Path:
        x = axis.x if axis.x is not None else np.linspace(0, 100, axis.n)
        cols, labels = [x], ["percent_of_cycle" if axis.x is None else "time_s"]
        for p in panels:
            key = p.get("key") or re.sub(r"\W+", "_", p["title"]).strip("_").lower()
            for s, entry in p.get("sides", {}).items():
                for k, cv in enumerate(np.atleast_2d(entry["curves"])):
                    labels.append(f"{key}_{side_name(s)}_{k + 1}")
                    cols.append(cv)
            if p.get("band") is not None:
                labels += [f"{key}_band_mean", f"{key}_band_sd"]
                cols += [np.asarray(p["band"][0]), np.asarray(p["band"][1])]
            for line in p.get("extra", []):
                if line.get("label", "_") != "_" and len(line["y"]) == len(x):
                    labels.append(f"{key}_{re.sub(r'[^A-Za-z0-9]+', '_', line['label']).strip('_')}")
                    cols.append(np.asarray(line["y"]))
        self.folder.mkdir(parents=True, exist_ok=True)
        path = self.folder / f"{name}.csv"
        data = np.column_stack(cols)
        header = ",".join(labels)
        np.savetxt(path, data, delimiter=",", header=header, comments="", fmt="%.6g")
        self.written.append(path)
        return path


def _band(normative, key: str, axis: CurveAxis, sides: dict):
    """(mean, sd) of the normative data for ``key`` when given; else of the trial's own cycles
    (both sides pooled, :data:`MIN_BAND_CYCLES` cycles or more); None on a time axis."""
    if axis.mode != "cycle":
        return None
    if normative is not None:
        return normative.band(key, axis.n)
    pooled = np.concatenate([np.atleast_2d(v["curves"]) for v in sides.values()]) if sides else np.empty((0,))
    if pooled.shape[0] < MIN_BAND_CYCLES:
        return None
    with np.errstate(all="ignore"):
        return np.nanmean(pooled, axis=0), np.nanstd(pooled, axis=0)


def band_label(normative, axis: CurveAxis) -> str:
    return normative.label if normative is not None else "this trial's cycles (both sides): mean ± 1 SD"


def _side_entry(axis: CurveAxis, t, y, side: str) -> dict:
    return {"curves": axis.curves(t, y, side), "toe_off": axis.toe_off(side)}


def _figure(doc, export, axis, panels, name, title, caption, normative, ncols=3):
    panels = [p for p in panels if any(np.size(v["curves"]) for v in p["sides"].values())]
    if not panels:
        return
    for p in panels:
        p["vlines"] = list(axis.vlines)
        p["x"] = axis.x
    path = export.write(name, axis, panels)
    drawn = normative is not None and any(p.get("band") is not None for p in panels)
    doc.figure(side_panels(panels, title=title, xlabel=axis.xlabel, ncols=ncols,
                           band_label=band_label(normative, axis)),
               f"{caption} {axis.describe()} Data: {path.parent.name}/{path.name}."
               + (f" {normative.note}" if drawn and normative.note else ""))


def _variables(results, side):
    m = results.summary.get("model", {})
    rng = m.get("coord_range") or [[0.0, 0.0]] * len(m.get("coord_names", []))
    return clinical_variables(m.get("coord_names", []), rng, side)


#: the smallest share of the calcaneus-to-toes length along the direction of progression for a
#: foot progression angle (cos 75 deg)
FOOT_PROGRESSION_MIN_FLAT = 0.25


def foot_progression(results, side: str, fwd, right):
    """Foot progression angle (deg, internal +) of ``side`` over the segment file's time: the
    calcaneus-to-toes direction on the floor against the direction of progression."""
    seg = results.table("segments")
    if seg is None or f"toes_{side}_x" not in seg.labels:
        return None
    f = seg.columns([f"toes_{side}_{a}" for a in "xyz"]) - seg.columns([f"calcn_{side}_{a}" for a in "xyz"])
    ang = np.degrees(np.arctan2(f @ right, f @ fwd))  # (-180, 180]
    # a foot pitched beyond about 75 deg, or past vertical (running swing: toes down and behind),
    # has no forward direction on the floor: left out (NaN) rather than unwrapped, which piled up
    # turns of 360 deg through the near-vertical foot
    flat = f @ fwd >= FOOT_PROGRESSION_MIN_FLAT * np.linalg.norm(f, axis=1)
    ang = np.where(flat, ang, np.nan)
    return seg.time, (-ang if side == "r" else ang)


def section_kinematics(doc, results, axis, export, normative=None) -> None:
    tab = results.table("coordinates")
    if tab is None:
        doc.paragraph("No coordinates file in these results (written by biomech 0.x analyses only).", "note")
        return
    per_side = {s: {v.key: v for v in _variables(results, s)} for s in axis.sides}
    keys = [k for k in dict.fromkeys(k for v in per_side.values() for k in v)]
    fwd, _, right = progression_axes(results)
    panels = []
    for key in keys:
        sides, title = {}, None
        for s in axis.sides:
            v = per_side[s].get(key)
            if v is None or v.coordinate not in tab.labels:
                continue
            title = v.title
            sides[s] = _side_entry(axis, tab.time, v.angle_sign * tab.column(v.coordinate), s)
        if sides:
            word = title.split(":")[-1].split("(+)")[0].strip().split()[-1] if "(+)" in title else "angle"
            panels.append({"key": key, "title": title, "ylabel": f"{word} (+) [deg]", "sides": sides,
                           "band": _band(normative, key, axis, sides)})
    fp = {s: foot_progression(results, s, fwd, right) for s in axis.sides}
    if all(v is not None for v in fp.values()) and fp:
        sides = {s: _side_entry(axis, t, y, s) for s, (t, y) in fp.items()}
        panels.append({"key": "foot_progression", "title": FOOT_PROGRESSION, "ylabel": "internal (+) [deg]",
                       "sides": sides, "band": _band(normative, "foot_progression", axis, sides)})
    _figure(doc, export, axis, panels, "joint_angles", f"Joint angles ({results.name})",
            "Joint angles in the clinical convention (model coordinates with their sign mapped; positive direction "
            "on each axis); foot progression from the calcaneus-to-toes line on the floor (left out while "
            "the foot is pitched beyond 75 deg, as in running swing).", normative)


def _moment_label(results, coord):
    tab = results.table("id")
    for suffix in ("_moment", "_force"):
        if coord + suffix in tab.labels:
            return coord + suffix
    return None


def section_kinetics(doc, results, axis, export, normative=None) -> None:
    tab, speeds = results.table("id"), results.table("speeds")
    mass = results.mass
    mom, powr = [], []
    per_side = {s: [v for v in _variables(results, s) if v.moment_title] for s in axis.sides}
    keys = list(dict.fromkeys(v.key for vs in per_side.values() for v in vs))
    for key in keys:
        ms, ps, mt = {}, {}, None
        for s in axis.sides:
            v = next((v for v in per_side[s] if v.key == key), None)
            lab = _moment_label(results, v.coordinate) if v else None
            if lab is None:
                continue
            tau = tab.column(lab)
            mt = v.moment_title
            ms[s] = _side_entry(axis, tab.time, v.moment_sign * tau / mass, s)
            if speeds is not None and v.coordinate + "_speed" in speeds.labels:
                omega = np.radians(np.interp(tab.time, speeds.time, speeds.column(v.coordinate + "_speed")))
                ps[s] = _side_entry(axis, tab.time, tau * omega / mass, s)
        if ms:
            word = mt.split(":")[-1].split("(+)")[0].strip()
            joint = mt.split(":")[0]
            mom.append({"key": key + "_moment", "title": f"{joint} ({PLANE[key]})", "ylabel": f"{word} (+) [N m/kg]",
                        "sides": ms,
                        "band": _band(normative, key + "_moment", axis, ms)})
        if ps:
            name = mt.split(":")[0].replace("moment", "power")
            powr.append({"key": key + "_power", "title": f"{name} ({PLANE[key]})",
                         "ylabel": "generation (+) [W/kg]", "sides": ps,
                         "band": _band(normative, key + "_power", axis, ps)})
    _figure(doc, export, axis, mom, "joint_moments", f"Joint moments per body mass ({results.name})",
            "Internal joint moments from inverse dynamics, per body mass, in the labs' convention (extensor, "
            "abductor, internal rotator, plantarflexor positive).", normative)
    _figure(doc, export, axis, powr, "joint_powers", f"Joint powers per body mass ({results.name})",
            "Joint power = joint moment × angular velocity of the coordinate (the filtered speed inverse dynamics "
            "used), per body mass; generation positive, absorption negative.", normative)


def section_grf(doc, results, axis, export, normative=None) -> None:
    grf = results.table("grf")
    if grf is None:
        doc.paragraph("No ground-expressed external loads: no ground reaction forces.", "note")
        return
    fwd, up, right = progression_axes(results)
    bw = results.mass * G
    loads = {}
    for name, ev in results.summary.get("events", {}).items():
        if f"{name}_vx" in grf.labels and ev.get("side"):
            loads.setdefault(ev["side"], []).append(name)
    comps = [("grf_anterior", "GRF anterior (+) / posterior", "anterior (+) [% BW]", lambda s: fwd),
             ("grf_vertical", "GRF vertical", "upward (+) [% BW]", lambda s: up),
             ("grf_medial", "GRF medial (+) / lateral", "medial (+) [% BW]", lambda s: -right if s == "r" else right)]
    panels = []
    for key, title, ylabel, direction in comps:
        sides = {}
        for s in axis.sides:
            if s not in loads:
                continue
            f = sum(grf.columns([f"{n}_v{a}" for a in "xyz"]) for n in loads[s])
            sides[s] = _side_entry(axis, grf.time, 100.0 * (f @ direction(s)) / bw, s)
        if sides:
            panels.append({"key": key, "title": title, "ylabel": ylabel, "sides": sides,
                           "band": _band(normative, key, axis, sides)})
    _figure(doc, export, axis, panels, "ground_reaction_forces", f"Ground reaction forces ({results.name})",
            f"Ground reaction force of each foot's loads in % of body weight ({results.mass:.1f} kg × g), along "
            "the direction of progression, vertical and medial.", normative)


def section_spatiotemporal(doc, results) -> dict:
    st = spatiotemporal(results)
    if not st:
        doc.paragraph("Spatio-temporal parameters need gait cycles of both feet and the segment positions.", "note")
        return st
    rows = []
    for key, what, unit in ROWS:
        vals = [st.get(s, {}).get("mean", {}).get(key) for s in ("l", "r")]
        rows.append([f"{what} ({unit})", *vals])
    rows.insert(1, ["cadence (steps/min)", st["cadence_steps_min"], st["cadence_steps_min"]])
    doc.table(["parameter", "left", "right"], rows, text_columns=1)
    n = {s: len(st.get(s, {}).get("stride_time_s", [])) for s in ("l", "r")}
    doc.paragraph(f"Means over {n['l']} left and {n['r']} right cycle(s). Step length: calcaneus to calcaneus along "
                  "the direction of progression at foot strike; stride length: the stride's two steps; speed: stride "
                  f"length / stride time (mean {st['speed_m_s']:.3f} m/s). The pelvis moved "
                  f"{st['pelvis_speed_over_ground_m_s']:.3f} m/s over ground"
                  + (" (treadmill or walking in place)" if abs(st["pelvis_speed_over_ground_m_s"])
                     < 0.5 * (st["speed_m_s"] or 0) else "") + ".", "note")
    return st


def muscle_group_panels(results, axis, quantity: str, how: str) -> list[dict]:
    """Group curves of each formulation, left and right (panels: groups x formulations)."""
    names, f0 = results.muscles["names"], results.muscles["max_isometric_force"]
    members = {s: group_members(names, s) for s in axis.sides}
    groups = list(dict.fromkeys(g for m in members.values() for g in m))
    panels = []
    unit = "activation [0-1]" if quantity == "activation" else "force [N]"
    for g in groups:
        for form in results.formulations:
            tab = results.so(form, "activation" if quantity == "activation" else "tendon_force")
            if tab is None:
                continue
            vals = results.muscle_columns(tab)
            sides = {}
            for s in axis.sides:
                if g in members[s]:
                    idx = members[s][g]
                    y = group_mean(vals, idx, f0) if how == "mean" else group_sum(vals, idx)
                    sides[s] = _side_entry(axis, tab.time, y, s)
            panels.append({"key": f"{g}_{form}".replace(" ", "_"), "title": f"{g} ({form})", "ylabel": unit,
                           "sides": sides, "zero_line": False})
    return panels


def section_muscles(doc, results, axis, export) -> None:
    if not results.formulations:
        doc.paragraph("No static optimization results.", "note")
        return
    ncols = len(results.formulations)
    for quantity, how, title, what in (("activation", "mean", "Activations", "maximum-isometric-force-weighted mean "
                                        "activation"), ("force", "sum", "Muscle forces", "summed tendon force")):
        panels = muscle_group_panels(results, axis, quantity, how)
        if not panels:
            doc.paragraph("No muscle of the compared groups in this model.", "note")
            return
        _figure(doc, export, axis, panels, f"muscle_{quantity}", f"{title} by muscle group and formulation",
                f"{title}: {what} of each group (rows) per formulation (columns).", None, ncols=ncols)
