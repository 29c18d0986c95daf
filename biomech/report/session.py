"""The report of a session (or of several trial folders), from saved results only: the session
table with every error record, then per task the joint moments, activations and muscle forces
normalized to the cycle (mean and spread across trials), the rigid-versus-compliant numbers of
every trial and the agreement with reference results."""
from __future__ import annotations

from pathlib import Path

import numpy as np

from biomech.report.cycles import mean_and_spread
from biomech.report.figures import color, cycle_panels
from biomech.report.html import HtmlDocument
from biomech.report.results import TrialResults, is_session, load_session_results
from biomech.report.trial import group_curves, leg_coordinates, moment_curves, moment_signs, toe_off_percent
from biomech.report.tracking import session_row


def _pct(x):
    """A fraction as a percentage; None (not computable) stays None."""
    return None if x is None else 100.0 * x


def _records_from_trials(trials: list[TrialResults]) -> list[dict]:
    out = []
    for t in trials:
        s = t.summary
        res = s.get("inverse_dynamics", {}).get("residuals", {})
        out.append({"name": t.name, "task": t.task, "status": t.status, "frames": s.get("frames"),
                    "residual_force_pct_bw": res.get("force_peak_pct_bw"),
                    "static_optimization": {f: {"status": r.get("status"), "infeasible_frames": r.get("infeasible_frames"),
                                                "reserves_ok": r.get("reserves_ok")}
                                            for f, r in s.get("static_optimization", {}).items()},
                    "seconds": s.get("timings", {}).get("total_s"),
                    "message": "; ".join(f"{k}: {v['message']}" for k, v in s.get("errors", {}).items())})
    return out


def _section_table(doc: HtmlDocument, records: list[dict]) -> None:
    rows, cls = [], []
    for r in records:
        so = r.get("static_optimization", {})
        infeasible = ", ".join(f"{f} {v['infeasible_frames']}" for f, v in so.items() if v.get("status") == "ok")
        failed_forms = [f for f, v in so.items() if v.get("status") != "ok"]
        reserves = all(v.get("reserves_ok") for v in so.values() if v.get("status") == "ok") if so else None
        rows.append([r["name"], r.get("subject") or "", r.get("task") or "", r["status"],
                     (infeasible or "–") + (f" ({', '.join(failed_forms)} failed)" if failed_forms else ""),
                     "–" if reserves is None else ("ok" if reserves else "above"),
                     r.get("frames"), r.get("residual_force_pct_bw"), r.get("seconds")])
        cls.append(["", "", "", {"ok": "ok", "skipped": "ok", "failed": "bad", "partial": "bad"}.get(r["status"], ""),
                    "bad" if failed_forms else "", "" if reserves in (None, True) else "bad", "", "", ""])
    doc.table(["trial", "subject", "task", "status", "infeasible frames", "reserves", "frames",
               "residual force (% BW)", "time (s)"], rows, text_columns=6, classes=cls)
    bad = [r for r in records if r["status"] in ("failed", "partial")]
    if bad:
        doc.heading("Error records", 3)
        for r in bad:
            doc.verdict(f"{r['name']} ({r['status']}): {r.get('message', '')}", False)


def _section_task(doc: HtmlDocument, task: str, trials: list[TrialResults]) -> None:
    n = len(trials)
    toe = [toe_off_percent(t.cycles) for t in trials]
    toe = float(np.mean([x for x in toe if x is not None])) if any(x is not None for x in toe) else None
    # joint moments: each trial's mean cycle, then mean and SD across trials
    coords = []
    for t in trials:
        coords += [c for c in leg_coordinates(t) if c not in coords]
    per_trial = [moment_curves(t, coords) for t in trials]
    panels = []
    for c in coords:
        means = [mean_and_spread(m[c])[0] for m in per_trial if c in m and len(m[c])]
        if not means:
            continue
        mean, sd = mean_and_spread(np.stack(means))
        title = next((moment_signs(t)[c][1] for t in trials if c in moment_signs(t)), c)
        panels.append({"title": f"{c}: {title.split(': ')[-1]}" if title != c else c, "ylabel": "moment [N m/kg]",
                       "lines": [{"label": f"mean ± SD of {len(means)} trial(s)",
                                                                 "y": mean, "spread": sd, "curves": np.stack(means),
                                                                 "color": "#333333"}]})
    if panels:
        doc.figure(cycle_panels(panels, title=f"{task}: joint moments per body mass", toe_off=toe),
                   f"Joint moments normalized to the cycle; thin lines: each trial's mean cycle ({n} trial(s)).")
    forms = []
    for t in trials:
        forms += [f for f in t.formulations if f not in forms]
    for quantity, how, unit, title, scale in (("activation", "mean", "activation", "activations", False),
                                              ("tendon_force", "sum", "force / body weight", "muscle forces", True)):
        groups, lines_by_group = [], {}
        for f in forms:
            per = []
            for t in trials:
                if f in t.formulations:
                    gc = group_curves(t, f, quantity, how)
                    bw = t.mass * 9.80665 if scale else 1.0
                    per.append({g: mean_and_spread(cv)[0] / bw for g, cv in gc.items() if len(cv)})
            for g in (per[0] if per else {}):
                if g not in groups:
                    groups.append(g)
                stack = [p[g] for p in per if g in p]
                mean, sd = mean_and_spread(np.stack(stack))
                lines_by_group.setdefault(g, []).append({"label": f, "y": mean, "spread": sd, "color": color(f)})
        if groups:
            doc.figure(cycle_panels([{"title": g, "ylabel": unit, "lines": lines_by_group[g]} for g in groups],
                                    title=f"{task}: {title} by muscle group", ncols=5, toe_off=toe),
                       f"{title.capitalize()} per formulation: mean ± SD across the trials' mean cycles.")


def _section_comparison(doc: HtmlDocument, trials: list[TrialResults]) -> None:
    rows = []
    for t in trials:
        for key, c in t.summary.get("comparison", {}).items():
            a, b = c["formulations"]
            for g, v in c["groups"].items():
                rows.append([t.name, f"{a} vs {b}", g, v["force_peak_N"][a], v["force_peak_N"][b],
                             v["force_rms_difference_pct"], v["force_r"],
                             _pct(v["passive_share"][a]), _pct(v["passive_share"][b]),
                             v["activation_rms_difference"], v["normalized_fiber_length_rms_difference"]])
    if not rows:
        doc.paragraph("No trial has both the rigid and a tendon formulation.", "note")
        return
    doc.table(["trial", "formulations", "group", "peak force a (N)", "peak force b (N)", "force RMS diff (% peak)",
               "r", "passive a (%)", "passive b (%)", "activation RMS diff", "l/lopt RMS diff"], rows, text_columns=3)


def _section_reference(doc: HtmlDocument, trials: list[TrialResults]) -> None:
    rows = []
    for t in trials:
        for kind, e in t.summary.get("reference", {}).items():
            if "error" in e:
                rows.append([t.name, kind, Path(e["file"]).name, e["error"], None, None, None])
            else:
                rows.append([t.name, kind, Path(e["file"]).name, e.get("worst") or "–", e.get("max_rms"),
                             e.get("median_r"), e.get("frames")])
    if not rows:
        doc.paragraph("No reference results given.", "note")
        return
    doc.table(["trial", "reference", "file", "worst column", "largest RMS", "median r", "frames"], rows, text_columns=4)


def _section_tracking(doc: HtmlDocument, trials: list[TrialResults]) -> None:
    """Trials that ran rra or track: the worst tracked rotational coordinate and the residuals
    RRA is meant to reduce (the trial's own report has every coordinate and residual)."""
    rows = [r for r in (session_row(t) for t in trials) if r is not None]
    if not rows:
        return
    doc.heading("Tracking (RRA, CMC)")
    doc.table(["trial", "worst tracked coordinate", "unit", "tracking error RMS", "FY before RRA (N)",
               "FY after RRA (N)", "MZ before RRA (N m)", "MZ after RRA (N m)"], rows, text_columns=3)


def task_section(task: str, folders) -> str:
    """The HTML of one task's section of the session report (its figures rendered here), from
    the trial folders of that task in session order: the part of the report a batch worker
    renders while the other trials still run (:func:`biomech.pipeline.batch.run_batch`)."""
    trials = [TrialResults(f) for f in folders]
    doc = HtmlDocument("")
    _section_task(doc, task, [t for t in trials if t.summary.get("files", {}).get("id") and t.task == task])
    return "\n".join(doc.parts)


def session_report(paths, out, *, title: str | None = None, sections: dict | None = None) -> Path:
    """Write the session report of a session folder (``session_summary.json``) or of a list of
    trial folders to ``out``; return the path. ``sections``: task -> the HTML of its section
    already rendered by :func:`task_section` (the others are rendered here)."""
    paths = [Path(p) for p in ([paths] if isinstance(paths, (str, Path)) else paths)]
    if len(paths) == 1 and is_session(paths[0]):
        session, trials = load_session_results(paths[0])
        records, name = session["trials"], session.get("name", paths[0].name)
    else:
        trials = [TrialResults(p.parent if p.name == "summary.json" else p) for p in paths]
        records, name = _records_from_trials(trials), "trials"
    doc = HtmlDocument(title or f"biomech report — session {name}")
    counts = {s: sum(r["status"] == s for r in records) for s in ("ok", "skipped", "partial", "failed")}
    doc.verdict(", ".join(f"{v} {k}" for k, v in counts.items() if v) + f" of {len(records)} trial(s)",
                counts["failed"] + counts["partial"] == 0)
    doc.heading("Trials")
    _section_table(doc, records)
    good = [t for t in trials if t.summary.get("files", {}).get("id")]
    tasks = []
    for t in good:
        if t.task not in tasks:
            tasks.append(t.task)
    for task in tasks:
        doc.heading(f"Task: {task}")
        if sections and task in sections:
            doc.parts.append(sections[task])
        else:
            _section_task(doc, task, [t for t in good if t.task == task])
    pairs = sorted({tuple(c["formulations"]) for t in good for c in t.summary.get("comparison", {}).values()},
                   key=lambda p: p[1] != "compliant")
    doc.heading("; ".join(f"{a.capitalize()} against {b} tendon" for a, b in pairs) or "Formulation comparison")
    _section_comparison(doc, good)
    _section_tracking(doc, good)
    doc.heading("Agreement with reference results")
    _section_reference(doc, good)
    return doc.write(out)
