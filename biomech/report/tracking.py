"""The tracking section of a trial's report (steps rra and track), from the written files alone:
per-coordinate tracking error RMS (the ``_pErr.sto`` files), residual forces and moments RMS
before RRA (inverse dynamics' ``_id_residuals.sto``), after it (RRA's residual actuators in its
``_Actuation_force.sto``) and in the tracking run, and the muscle groups' forces of the tracking
run beside static optimization's."""
from __future__ import annotations

import numpy as np

from biomech.report.figures import color, time_panels
from biomech.report.groups import group_members, group_sum
from biomech.report.html import HtmlDocument

RESIDUALS = ("FX", "FY", "FZ", "MX", "MY", "MZ")
#: the tracking steps whose files the section reads, and their labels
STEPS = {"rra": "RRA", "track": "track (CMC)"}


def _rms(x) -> float:
    x = np.asarray(x, float)
    return float(np.sqrt(np.mean(x ** 2)))


def has_tracking(results) -> bool:
    files = results.summary.get("files", {})
    return any(step in files or step in results.summary for step in STEPS)


def tracking_error_rows(results) -> list[list]:
    """[coordinate, unit, RMS of RRA's pErr, RMS of track's pErr] per tracked coordinate
    (degrees for rotational coordinates, m for translations; None where a step did not track
    it or did not run)."""
    m = results.summary.get("model", {})
    motion = dict(zip(m.get("coord_names", []), m.get("coord_motion", [])))
    tables = {step: results.table(step, "pErr") for step in STEPS}
    names = []
    for tab in tables.values():
        names += [n for n in (tab.labels if tab is not None else []) if n not in names]
    rows = []
    for n in names:
        rotational = motion.get(n, "rotational") == "rotational"
        row = [n, "deg" if rotational else "m"]
        for tab in tables.values():
            if tab is None or n not in tab.labels:
                row.append(None)
                continue
            err = tab.column(n)
            row.append(_rms(np.rad2deg(err) if rotational else err))
        rows.append(row)
    return rows


def residual_rows(results) -> list[list]:
    """[residual, unit, RMS before RRA (inverse dynamics), RMS after RRA, RMS in the tracking
    run] for FX..MZ (N, N m); None where the file is absent."""
    tables = [results.table("id_residuals"), results.table("rra", "forces"), results.table("track", "forces")]
    rows = []
    for r in RESIDUALS:
        row = [r, "N" if r.startswith("F") else "N m"]
        row += [_rms(t.column(r)) if t is not None and r in t.labels else None for t in tables]
        rows.append(row)
    return rows


def group_force_panels(results) -> list[dict]:
    """One time panel per muscle group (the report's side): the group's summed force in the
    tracking run (``_Actuation_force.sto``) and in each static optimization formulation."""
    track = results.table("track", "forces")
    if track is None:
        return []
    names = results.muscles.get("names", [])
    side = results.side
    panels = []
    for g, idx in group_members(names, side).items():
        members = [names[i] for i in idx]
        if not all(n in track.labels for n in members):
            continue
        lines = [{"x": track.time, "y": track.columns(members).sum(axis=1), "label": "track", "color": "#111111"}]
        for form in results.formulations:
            so = results.so(form, "force")
            if so is not None:
                keep = (so.time >= track.time[0] - 1e-9) & (so.time <= track.time[-1] + 1e-9)
                lines.append({"x": so.time[keep], "y": group_sum(results.muscle_columns(so), idx)[keep],
                              "label": f"static optimization ({form})", "color": color(form), "style": "--"})
        panels.append({"title": f"{g} ({side})", "ylabel": "force [N]", "lines": lines})
    return panels


def group_force_rows(results) -> list[list]:
    """[group, formulation, peak |force| track (N), peak |force| static optimization (N), RMS of
    track - static optimization (N)] per muscle group (the report's side) and formulation, the
    static optimization group force interpolated (linearly) at the tracking run's times, which
    lie within its frames."""
    track = results.table("track", "forces")
    if track is None:
        return []
    names = results.muscles.get("names", [])
    rows = []
    for g, idx in group_members(names, results.side).items():
        members = [names[i] for i in idx]
        if not all(n in track.labels for n in members):
            continue
        ft = track.columns(members).sum(axis=1)
        for form in results.formulations:
            so = results.so(form, "force")
            if so is None:
                continue
            fs = np.interp(track.time, so.time, group_sum(results.muscle_columns(so), idx))
            rows.append([g, form, float(np.abs(ft).max()), float(np.abs(fs).max()), _rms(ft - fs)])
    return rows


def session_row(results) -> list | None:
    """One line of the session report for a trial that ran a tracking step: [trial, worst tracked
    coordinate of track (or of RRA), its unit, its tracking-error RMS, FY and MZ residual RMS before
    RRA and after it], from the same tables as the trial's section; None without tracking."""
    if not has_tracking(results):
        return None
    errors = tracking_error_rows(results)
    col = 3 if any(r[3] is not None for r in errors) else 2
    rotational = [r for r in errors if r[col] is not None and r[1] == "deg"]
    worst = max(rotational, key=lambda r: r[col], default=None)
    res = {r[0]: r for r in residual_rows(results)}
    return [results.name, worst[0] if worst else None, "deg" if worst else None, worst[col] if worst else None,
            res["FY"][2], res["FY"][3], res["MZ"][2], res["MZ"][3]]


def section_tracking(doc: HtmlDocument, results) -> None:
    """Status of the rra and track steps, the tracking errors, the residuals, the group forces."""
    s = results.summary
    rows = []
    for step, label in STEPS.items():
        rec = s.get(step)
        if rec is None:
            continue
        if rec.get("status") != "ok":
            rows.append([label, "failed", None, None, None, None, rec.get("error", "")])
            continue
        rows.append([label, "ok", rec["intervals"], rec["flagged_intervals"], rec["max_violation"],
                     rec["wall_time_s"], f"from {rec['start']}" if "start" in rec else ""])
    if rows:
        doc.table(["step", "status", "intervals", "flagged", "max violation (rad/s²)", "time (s)", "note"], rows,
                  text_columns=2)
    err = tracking_error_rows(results)
    if err:
        doc.heading("Tracking errors (RMS of the position error, pErr)", 3)
        doc.table(["coordinate", "unit", "RRA", "track"], err, text_columns=2)
    if results.table("rra", "forces") is not None or results.table("track", "forces") is not None:
        doc.heading("Residual forces and moments (RMS)", 3)
        doc.table(["residual", "unit", "before RRA (inverse dynamics)", "after RRA", "track"], residual_rows(results),
                  text_columns=2)
        adj = s.get("rra", {}).get("adjustment")
        if adj:
            shift = 1e3 * (np.asarray(adj["com_after_m"]) - np.asarray(adj["com_before_m"]))
            doc.paragraph(f"RRA moved the {adj['body']} mass centre by ({shift[0]:.1f}, {shift[1]:.1f}, "
                          f"{shift[2]:.1f}) mm; recommended total mass change {adj['mass_change_kg']:.2f} kg.", "note")
    forces = group_force_rows(results)
    if forces:
        doc.heading("Muscle group forces: tracking and static optimization", 3)
        doc.table(["group", "formulation", "peak track (N)", "peak static optimization (N)", "RMS difference (N)"],
                  forces, text_columns=2)
    panels = group_force_panels(results)
    if panels:
        doc.figure(time_panels(panels, title="Muscle group forces: tracking against static optimization", ncols=3),
                   "Summed tendon force of each muscle group in the tracking run (computed muscle control, "
                   "_CMC_Actuation_force.sto) and in static optimization, over the tracked window. The two solve "
                   "different problems: tracking's tendon forces include passive fiber force (rigid static "
                   "optimization with passive = exclude, OpenSim's, leaves it out) and follow activation and "
                   "tendon dynamics from CMC's initial states; static optimization is frame by frame.")
