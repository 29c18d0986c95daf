"""The report of one trial, built from its results folder alone (:class:`TrialResults`).

Sections: summary (settings, status, residuals, reserves, infeasible frames, timings), events,
joint moments, activations and muscle forces normalized to the cycle, the rigid-versus-compliant
comparison per muscle group, agreement with reference results, residuals and reserves over
time with their thresholds, tracking (rra and track steps: tracking errors, residuals before and
after RRA, tracking muscle forces beside static optimization's), warnings and errors.
"""
from __future__ import annotations

from pathlib import Path

import numpy as np

from biomech.report.clinical import clinical_variables, side_name
from biomech.report.compare import reference_agreement
from biomech.report.cycles import cycle_curves, mean_and_spread
from biomech.report.figures import COLORS, color, cycle_panels, time_panels
from biomech.report.groups import group_members, group_mean, group_sum
from biomech.report.axis import CurveAxis
from biomech.report.diagnostics import section_diagnostics, section_emg
from biomech.report.emg import emg_panels
from biomech.report.gait import (CurveExport, section_grf, section_kinematics, section_kinetics, section_muscles,
                                 section_spatiotemporal)
from biomech.report.html import HtmlDocument
from biomech.io.storage import read_storage
from biomech.report.normative import Normative, default_normative, read_normative
from biomech.report.results import TrialResults, load_results
from biomech.report.status import assess, warning_sentences
from biomech.report.tracking import has_tracking, section_tracking


def _pct(x):
    """A fraction as a percentage; None (not computable) stays None."""
    return None if x is None else 100.0 * x


#: limits drawn on the residual and reserve figures (see biomech.inverse.dynamics and
#: biomech.pipeline.analyze for their sources)
RESIDUAL_FORCE_PCT_BW = 5.0
RESIDUAL_MOMENT_PCT_BW_H = 1.0
RESERVE_FRACTION = 0.10
_LEG = ("hip_flexion", "hip_adduction", "hip_rotation", "knee_angle", "knee_flexion", "ankle_angle", "subtalar_angle",
        "mtp_angle")


# ------------------------------------------------------------------------------ helpers
def leg_coordinates(results) -> list[str]:
    """The side's leg coordinates the moment plots show (all rotational non-root coordinates
    when the model has none of the usual names)."""
    m = results.summary.get("model", {})
    names, motion = m.get("coord_names", []), m.get("coord_motion", [])
    side = results.side
    legs = [n for n in names if n.endswith("_" + side) and n[: -len(side) - 1] in _LEG]
    if legs:
        return legs
    roots = set(m.get("root_coordinates", []))
    return [n for n, mo in zip(names, motion) if mo == "rotational" and n not in roots][:12]


def _id_label(table, coord: str) -> str | None:
    for suffix in ("_moment", "_force"):
        if coord + suffix in table.labels:
            return coord + suffix
    return None


def toe_off_percent(cycles: list[dict]) -> float | None:
    vals = [100.0 * (c["toe_off"] - c["start"]) / (c["end"] - c["start"]) for c in cycles
            if c.get("toe_off") is not None and c["end"] > c["start"]]
    return float(np.mean(vals)) if vals else None


def cycle_description(cycles: list[dict]) -> str:
    if not cycles:
        return "no cycle"
    kind = cycles[0]["kind"]
    if kind == "window":
        return (f"no complete cycle in the window: curves span the window {cycles[0]['start']:.3f}–"
                f"{cycles[0]['end']:.3f} s (0–100 %)")
    what = {"gait": "gait cycle(s), foot strike to foot strike", "contact": "contact phase(s), landing to take-off"}[kind]
    side = f" of the {'right' if cycles[0]['side'] == 'r' else 'left'} foot" if cycles[0].get("side") else ""
    spans = ", ".join(f"{c['start']:.3f}–{c['end']:.3f} s" for c in cycles)
    return f"{len(cycles)} {what}{side}: {spans}"


def moment_signs(results) -> dict:
    """coordinate -> (clinical moment sign, clinical moment title) of the side's coordinates
    (:mod:`biomech.report.clinical`): models with opposite knee signs then plot alike."""
    m = results.summary.get("model", {})
    names = m.get("coord_names", [])
    rng = m.get("coord_range") or [[0.0, 0.0]] * len(names)
    return {v.coordinate: (v.moment_sign, v.moment_title) for v in clinical_variables(names, rng, results.side)
            if v.moment_title}


def moment_curves(results, coords) -> dict:
    """coordinate -> (n_cycles, 101) joint moment per body mass (N m/kg or N/kg) over the cycles,
    in the clinical sign (extensor, abductor, plantarflexor positive) where the coordinate has one."""
    tab = results.table("id")
    signs = moment_signs(results)
    out = {}
    for c in coords:
        lab = _id_label(tab, c)
        if lab is not None:
            out[c] = cycle_curves(tab.time, signs.get(c, (1.0,))[0] * tab.column(lab) / results.mass, results.cycles)
    return out


def group_series(results, side: str, form: str, quantity: str, how: str = "mean"):
    """(time (n,) s, group -> (n,)) of a muscle quantity of one formulation on ``side``, summed
    over the group's muscles (``how='sum'``, forces) or their max-isometric-force-weighted mean;
    None when the formulation did not write the quantity."""
    tab = results.so(form, quantity)
    if tab is None:
        return None
    vals = results.muscle_columns(tab)
    f0 = results.muscles["max_isometric_force"]
    return tab.time, {g: group_sum(vals, idx) if how == "sum" else group_mean(vals, idx, f0)
                      for g, idx in group_members(results.muscles["names"], side).items()}


def group_curves(results, form: str, quantity: str, how: str = "mean") -> dict:
    """group -> (n_cycles, 101) of :func:`group_series` over the trial's cycles."""
    series = group_series(results, results.side, form, quantity, how)
    if series is None:
        return {}
    t, groups = series
    return {g: cycle_curves(t, y, results.cycles) for g, y in groups.items()}


def _bw(summary: dict) -> tuple[float | None, float | None]:
    """Body weight (N) and body weight x COM height (N m) implied by the residual summary."""
    r = summary.get("inverse_dynamics", {}).get("residuals", {})
    try:
        bw = 100.0 * r["force_peak_N"] / r["force_peak_pct_bw"]
        bwh = 100.0 * r["moment_peak_Nm"] / r["moment_peak_pct_bw_h"]
        return bw, bwh
    except (KeyError, ZeroDivisionError, TypeError):
        return None, None


# ------------------------------------------------------------------------------ sections
def section_summary(doc: HtmlDocument, results) -> None:
    s = results.summary
    st = s.get("settings", {})
    verdict, reasons = assess(results)
    doc.verdict(f"Status: {verdict}" + ("" if reasons else " — residuals, reserves and solver flags within their "
                                        "limits"), verdict == "ok")
    if reasons:
        doc.bullets(reasons, "bad")
    m = s.get("model", {})
    rows = [["task", results.task], ["model", f"{m.get('name', st.get('model'))} ({m.get('source', '')})"],
            ["mass", f"{results.mass:.2f} kg" + (" (model)" if st.get("mass") is None else " (stated)")],
            ["coordinates", s.get("inputs", {}).get("coordinates") or st.get("coordinates")],
            ["external loads", s.get("inputs", {}).get("external_loads") or st.get("external_loads")],
            ["window", f"{s['window'][0]:.4f}–{s['window'][1]:.4f} s, {s.get('frames')} frames" if "window" in s
             else "–"],
            ["low-pass", f"{st.get('lowpass', st.get('lowpass_hz'))} Hz" if st.get("lowpass", st.get("lowpass_hz"))
             else "none"],
            ["formulations", ", ".join(st.get("tendon", st.get("formulations", [])))],
            ["actuators", st.get("actuators") or "none"],
            ["reserves", f"optimal force {st.get('reserves')} on every free coordinate" if st.get("reserves") else "none"],
            ["cycles", CurveAxis(results).describe() if results.task in ("walk", "run", "jump")
             else cycle_description(results.cycles)]]
    doc.table(["setting", "value"], rows, text_columns=2)
    res = s.get("inverse_dynamics", {}).get("residuals")
    if res:
        doc.heading("Residuals (inverse dynamics)", 3)
        doc.table(["quantity", "peak", "RMS", "peak relative", "limit", "verdict"],
                  [["force (N)", res["force_peak_N"], res["force_rms_N"], f"{res['force_peak_pct_bw']:.1f} % BW",
                    f"{RESIDUAL_FORCE_PCT_BW:g} % BW", "ok" if res["force_ok"] else "above"],
                   ["moment (N m)", res["moment_peak_Nm"], res["moment_rms_Nm"],
                    f"{res['moment_peak_pct_bw_h']:.2f} % BW·h", f"{RESIDUAL_MOMENT_PCT_BW_H:g} % BW·h",
                    "ok" if res["moment_ok"] else "above"]], text_columns=1,
                  classes=[["", "", "", "", "", "ok" if res["force_ok"] else "bad"],
                           ["", "", "", "", "", "ok" if res["moment_ok"] else "bad"]])
    so = s.get("static_optimization", {})
    if so:
        doc.heading("Static optimization", 3)
        rows, cls = [], []
        for form, r in so.items():
            if r.get("status") != "ok":
                rows.append([form, "failed", None, None, None, None, None, None, r.get("error", "")])
                cls.append(["", "bad"] + [""] * 7)
                continue
            reserves = {k: x for k, x in r["reserves"].items() if x.get("kind") == "reserve"}
            worst = max(reserves, key=lambda k: reserves[k]["peak"] / reserves[k]["limit"], default=None)
            rows.append([form, "ok", r["frames"], r["infeasible_frames"], r["failed_frames"], r["max_violation"],
                         None if worst is None else 100 * reserves[worst]["peak"] / reserves[worst]["limit"],
                         r["solve_time_s"], ("reserves within their limits" if r["reserves_ok"] else
                                             f"reserves above their limits (worst {worst})")])
            cls.append(["", "ok", "", "bad" if r["infeasible_frames"] else "", "bad" if r["failed_frames"] else "",
                        "", "" if r["reserves_ok"] else "bad", "", ""])
        doc.table(["formulation", "status", "frames", "infeasible", "failed", "max violation (N m)",
                   "worst reserve (% of its limit)", "solve time (s)", "note"], rows, text_columns=2, classes=cls)
        doc.paragraph("Reserve limit: 10 % of the coordinate's peak joint moment (OpenSim's guideline), at least "
                      "1 N m; infeasible frames are solved in the least-squares sense and flagged.", "note")
    t = s.get("timings", {})
    if t:
        doc.heading("Timings", 3)
        doc.table(["step", "seconds"], [[k.removesuffix("_s").replace("_", " "), v] for k, v in t.items()])


def section_events(doc: HtmlDocument, results) -> None:
    tab = results.table("vertical_grf")
    if tab is None:
        doc.paragraph("No external loads in ground: no events.", "note")
        return
    thr = results.summary.get("event_threshold_n", 20.0)
    panels = []
    for j, name in enumerate(tab.labels):
        ev = results.summary.get("events", {}).get(name, {})
        inside = lambda x: tab.time[0] <= x <= tab.time[-1]  # noqa: E731
        vl = [(x, "foot strike", "#1a7f37") for x in ev.get("foot_strike", []) if inside(x)] + \
             [(x, "toe off", "#b42318") for x in ev.get("toe_off", []) if inside(x)]
        panels.append({"title": f"{name} ({ev.get('body', '')})", "ylabel": "vertical force [N]",
                       "lines": [{"x": tab.time, "y": tab.data[:, j], "color": color("", j), "label": "_"}],
                       "hlines": [(thr, f"threshold {thr:g} N")], "vlines": vl,
                       "shade": [(c["start"], c["end"]) for c in results.cycles if c["kind"] != "window"]})
    doc.figure(time_panels(panels, title="Vertical ground reaction forces and events", ncols=min(3, len(panels))),
               f"Events from the vertical GRF (threshold {thr:g} N); shaded: {cycle_description(results.cycles)}.")


def comparison_pairs(results) -> list[tuple[str, str]]:
    """The formulation pairs the report compares, each in its own section: rigid against
    compliant, rigid against fully-activated (those the trial has)."""
    if "rigid" not in results.formulations:
        return []
    return [("rigid", f) for f in ("compliant", "fully-activated") if f in results.formulations]


def axis_group_curves(results, axis, side: str, form: str, quantity: str, how: str = "mean") -> dict:
    """group -> (k, n) of a muscle quantity of one formulation over ``side``'s windows of the
    report's curve axis (:class:`CurveAxis`), as :func:`group_series`."""
    series = group_series(results, side, form, quantity, how)
    if series is None:
        return {}
    t, groups = series
    return {g: axis.curves(t, y, side) for g, y in groups.items()}


def section_comparison(doc: HtmlDocument, results, axis: CurveAxis, form_a: str, form_b: str,
                       export: CurveExport | None = None) -> None:
    """``form_a`` against ``form_b`` (exactly these two): the summary's per-group numbers and the
    group fiber forces and states on the report's curve axis."""
    c = results.summary.get("comparison", {}).get(f"{form_a}_vs_{form_b}")
    a, b = form_a, form_b
    if c:
        rows = []
        for g, v in c["groups"].items():
            rows.append([g, v["force_peak_N"][a], v["force_peak_N"][b], v["force_rms_difference_N"],
                         v["force_rms_difference_pct"], v["force_r"], _pct(v["passive_share"][a]),
                         _pct(v["passive_share"][b]), v["activation_mean"][a], v["activation_mean"][b],
                         v["activation_rms_difference"], v["normalized_fiber_length_mean"][a],
                         v["normalized_fiber_length_mean"][b], v["fiber_velocity_peak_m_s"][a],
                         v["fiber_velocity_peak_m_s"][b]])
        doc.table(["group", f"peak force {a} (N)", f"peak force {b} (N)", "force RMS diff (N)", "RMS diff (% peak)",
                   "r", f"passive {a} (%)", f"passive {b} (%)", f"mean act. {a}", f"mean act. {b}", "act. RMS diff",
                   f"l/lopt {a}", f"l/lopt {b}", f"peak |v| {a} (m/s)", f"peak |v| {b} (m/s)"], rows)
        doc.paragraph(f"Over {c['frames']} frames ({c['window'][0]:.3f}–{c['window'][1]:.3f} s), {c['side']} side. "
                      "Passive share: passive / (active + passive) fiber force impulse along the tendon (for the "
                      "rigid tendon with passive force excluded, as OpenSim, the part the fibers would carry). Fiber "
                      "states are the group's max-isometric-force-weighted means.", "note")
    side = results.side if results.side in axis.sides else (axis.sides or [results.side])[0]
    qty = [("active_fiber_force", "sum", "active —, passive -- [N]"),
           ("normalized_fiber_length", "mean", "fiber length [l/lopt]"),
           ("fiber_velocity", "mean", "fiber velocity [m/s]")]
    curves = {(f, q): axis_group_curves(results, axis, side, f, q, how) for f in (a, b) for q, how, _ in qty}
    passive = {f: axis_group_curves(results, axis, side, f, "passive_fiber_force", "sum") for f in (a, b)}
    panels, exported = [], []
    for g in group_members(results.muscles["names"], side):
        for q, how, label in qty:
            lines, extra = [], []
            for f in (a, b):
                cv = curves[(f, q)].get(g)
                if cv is None or not cv.size:
                    continue
                lines.append({"label": f, "y": mean_and_spread(cv)[0], "curves": cv, "color": color(f)})
                extra.append({"label": f"{f}_mean", "y": lines[-1]["y"]})
                if q == "active_fiber_force" and g in passive[f]:
                    lines.append({"label": "_", "y": mean_and_spread(passive[f][g])[0], "color": color(f),
                                  "style": "--"})
                    extra.append({"label": f"passive_{f}_mean", "y": lines[-1]["y"]})
            if lines:
                panels.append({"title": g, "ylabel": label, "lines": lines, "vlines": list(axis.vlines)})
                exported.append({"key": f"{g}_{q}_{side_name(side)}".replace(" ", "_"), "sides": {}, "extra": extra})
    if not panels:
        return
    data = f" Data: {export.write(f'{a}_vs_{b}', axis, exported).name}." if export is not None else ""
    how_many = {"cycle": f"mean (bold) and each (thin) of the {side_name(side)} foot's gait cycles",
                "contact": "the contact phase", "time": "the analysed window"}[axis.mode]
    doc.figure(cycle_panels(panels, title=f"{a.capitalize()} against {b} tendon: fiber forces and states by group "
                            f"({side_name(side)} side)", ncols=3, x=axis.x, xlabel=axis.xlabel,
                            toe_off=axis.toe_off(side) if axis.mode == "cycle" else None),
               f"Per muscle group ({side_name(side)} side), {a} and {b} tendon, {how_many}: active and passive fiber "
               "force along the tendon (summed), fiber length and velocity (max-isometric-force-weighted means). "
               f"Muscle forces and activations of the same groups are in the muscle section. {axis.describe()}{data}")


def section_reference(doc: HtmlDocument, results, agreement: dict) -> None:
    if not agreement:
        doc.paragraph("No reference results given (settings reference_id, reference_so_activation, "
                      "reference_so_force).", "note")
        return
    for kind, entry in agreement.items():
        doc.heading(f"{kind}: {entry['compared_with']} against {Path(entry['file']).name}", 3)
        if "error" in entry:
            doc.verdict(entry["error"], False)
            continue
        cols = sorted(entry["columns"].items(), key=lambda kv: -(kv[1]["rms"] if kv[1]["rms"] is not None else -1))
        doc.paragraph(f"{entry['frames']} frames compared; largest RMS {entry['max_rms']:.3g} ({entry['worst']}); "
                      f"median correlation {entry['median_r']:.3f}." if entry["worst"] else "No common columns.")
        limit = 40
        doc.table(["column", "RMS difference", "correlation r", "reference peak"],
                  [[k, v["rms"], v["r"], v["reference_peak"]] for k, v in cols[:limit]])
        if len(cols) > limit:
            doc.paragraph(f"... and {len(cols) - limit} more columns with smaller differences.", "note")
        ours = results.table("id") if kind == "id" else results.so("rigid", kind.split("_")[-1])
        ref = read_storage(entry["file"])
        if kind == "id":
            show = [lab for lab in (_id_label(ours, c) for c in leg_coordinates(results)) if lab in entry["columns"]]
        else:
            show = [k for k, _ in cols[:4]]
        panels = []
        for lab in show[:12]:
            unit = ("[N]" if lab.endswith("_force") else "[N m]") if kind == "id" else \
                ("[0-1]" if kind.endswith("activation") else "[N]")
            panels.append({"title": lab, "ylabel": f"{kind.split('_')[-1]} {unit}", "lines": [
                {"x": ours.time, "y": ours.column(lab), "label": "biomech", "color": COLORS["rigid"]},
                {"x": ref.time, "y": ref.column(lab), "label": "reference", "color": COLORS["reference"],
                 "style": "--"}]})
        if panels:
            doc.figure(time_panels(panels, title=f"{entry['compared_with']}: ours against the reference", ncols=4),
                       f"Overlay of {len(panels)} columns ({'leg coordinates' if kind == 'id' else 'largest RMS'}).")


def section_residuals_reserves(doc: HtmlDocument, results) -> None:
    res = results.table("id_residuals")
    bw, bwh = _bw(results.summary)
    panels = []
    if res is not None:
        fmag = np.linalg.norm(res.columns(["FX", "FY", "FZ"]), axis=1)
        mmag = np.linalg.norm(res.columns(["MX", "MY", "MZ"]), axis=1)
        panels.append({"title": "residual force", "ylabel": "|F| [N]", "lines": [{"x": res.time, "y": fmag, "label": "|F|"}],
                       "hlines": [(RESIDUAL_FORCE_PCT_BW / 100 * bw, f"{RESIDUAL_FORCE_PCT_BW:g} % BW")] if bw else []})
        panels.append({"title": "residual moment", "ylabel": "|M| [N m]",
                       "lines": [{"x": res.time, "y": mmag, "label": "|M|", "color": "#ff7f0e"}],
                       "hlines": [(RESIDUAL_MOMENT_PCT_BW_H / 100 * bwh, f"{RESIDUAL_MOMENT_PCT_BW_H:g} % BW·h")]
                       if bwh else []})
    rows, cls, residual_rows = [], [], []
    for form in results.formulations:
        rec = results.summary.get("static_optimization", {}).get(form, {})
        tab = results.so(form, "force")
        lines = []
        reserves = {k: v for k, v in rec.get("reserves", {}).items() if v.get("kind") == "reserve"}
        top = sorted(reserves.items(), key=lambda kv: -kv[1]["fraction_of_peak_moment"])
        for i, (name, v) in enumerate(top[:6]):
            if name in tab.labels and v["peak_moment"]:
                lines.append({"x": tab.time, "y": tab.column(name) / v["peak_moment"], "label": name,
                              "color": color("", i)})
        shown = [kv for kv in top if not kv[1]["ok"]] or top[:3]
        for name, v in shown:
            rows.append([form, name, v["peak"], v["rms"], v["peak_moment"], 100 * v["fraction_of_peak_moment"],
                         v["limit"], "ok" if v["ok"] else "above"])
            cls.append([""] * 7 + ["ok" if v["ok"] else "bad"])
        within = len(top) - sum(1 for _, v in top if not v["ok"])
        if within:
            rows.append([form, f"{within} reserves within their limit", None, None, None, None, None, "ok"])
            cls.append([""] * 7 + ["ok"])
        resid = {k: v for k, v in rec.get("reserves", {}).items() if v.get("kind") == "residual"}
        if resid:
            residual_rows.append([form, ", ".join(f"{k} {v['peak']:.3g}" for k, v in resid.items())])
        if lines:
            panels.append({"title": f"reserves ({form})", "ylabel": "reserve / peak moment [1]", "lines": lines,
                           "hlines": [(RESERVE_FRACTION, "±10 %"), (-RESERVE_FRACTION, "_")]})
    if panels:
        doc.figure(time_panels(panels, title="Residuals and reserves", ncols=3, legend="panel"),
                   "Root residuals of inverse dynamics with the Hicks et al. (2015) limits; the six largest reserves "
                   "of each formulation relative to their coordinate's peak moment, with OpenSim's 10 % guideline.")
    if rows:
        doc.table(["formulation", "reserve", "peak (N m or N)", "RMS", "peak joint moment", "% of peak moment",
                   "limit", "verdict"], rows, text_columns=2, classes=cls)
        doc.paragraph("Limit: 10 % of the coordinate's peak joint moment (OpenSim's guideline), at least 1 N m "
                      "(coordinates such as mtp carry almost no moment).", "note")
    if residual_rows:
        doc.table(["formulation", "residual actuators: peak (N or N m)"], residual_rows, text_columns=2)


def section_messages(doc: HtmlDocument, results) -> None:
    s = results.summary
    if s.get("errors"):
        doc.heading("Errors", 2)
        for where, e in s["errors"].items():
            doc.verdict(f"{where}: {e['type']}: {e['message']}", False)
    sentences = warning_sentences(s)
    if sentences:
        doc.heading("Warnings", 2)
        doc.bullets(sentences, "note")


def trial_report(results, out=None, *, references: dict | None = None, normative=None, progress=None) -> Path:
    """Write the HTML report of one trial's results (a :class:`TrialResults` or its folder) to
    ``out`` (default: ``<folder>/report.html``) and return the path. ``references`` (keys
    ``reference_id``, ``reference_so_activation``, ``reference_so_force``) add or replace the
    reference files of the trial's settings. ``normative``: a normative-data CSV
    (:mod:`biomech.report.normative`) for the grey bands; None: the default of the task (walking:
    Schwartz et al. 2008, :func:`default_normative`), False or ``"none"``: the trial's own band.
    The plotted curves are also written as CSV files into ``<report stem>_data/`` beside the
    report. ``progress``: called with the name of each section as it starts."""

    if not isinstance(results, TrialResults):
        results = load_results(results)
    if normative is None:
        normative = default_normative(results.task)
    elif normative is False or str(normative).lower() == "none":
        normative = None
    elif not isinstance(normative, Normative):
        normative = read_normative(normative)
    if references:
        results.summary = dict(results.summary, settings=dict(results.settings, **{k: str(v) for k, v in
                                                                                   references.items() if v}))
    step = (lambda name: progress(name.lower())) if progress else (lambda name: None)
    step("summary")
    doc = HtmlDocument(f"biomech report — trial {results.name} ({results.task})")
    section_summary(doc, results)
    if results.summary.get("files", {}).get("id"):
        axis = CurveAxis(results)
        target = Path(out) if out is not None else results.folder / "report.html"
        export = CurveExport(target.parent / f"{target.stem}_data")
        if axis.mode == "cycle":
            step("Spatio-temporal parameters")
            doc.heading("Spatio-temporal parameters")
            section_spatiotemporal(doc, results)
        step("Events and cycles")
        doc.heading("Events and cycles")
        section_events(doc, results)
        doc.paragraph(axis.describe(), "note")
        step("Joint angles")
        doc.heading("Joint angles")
        section_kinematics(doc, results, axis, export, normative)
        step("Joint moments and powers")
        doc.heading("Joint moments and powers")
        section_kinetics(doc, results, axis, export, normative)
        step("Ground reaction forces")
        doc.heading("Ground reaction forces")
        section_grf(doc, results, axis, export, normative)
        step("Muscle activations and forces")
        doc.heading("Muscle activations and forces")
        section_muscles(doc, results, axis, export)
        emg = emg_panels(results, axis)
        if emg:
            step("EMG against activations")
            doc.heading("EMG against activations")
            section_emg(doc, results, axis, export, emg)
        step("Diagnostics: passive fiber forces and reserves")
        doc.heading("Diagnostics: passive fiber forces and reserves")
        section_diagnostics(doc, results, axis)
        pairs = comparison_pairs(results)
        for form_a, form_b in pairs:
            step(f"{form_a.capitalize()} against {form_b} tendon")
            doc.heading(f"{form_a.capitalize()} against {form_b} tendon")
            section_comparison(doc, results, axis, form_a, form_b, export)
        if not pairs:
            doc.heading("Formulation comparison")
            doc.paragraph("The comparison needs the rigid and a tendon (compliant or fully-activated) formulation.",
                          "note")
        step("Agreement with reference results")
        doc.heading("Agreement with reference results")
        section_reference(doc, results, reference_agreement(results))
        step("Residuals and reserves")
        doc.heading("Residuals and reserves")
        section_residuals_reserves(doc, results)
        if has_tracking(results):
            step("Tracking")
            doc.heading("Tracking: residual reduction and computed muscle control")
            section_tracking(doc, results)
    section_messages(doc, results)
    return doc.write(out if out is not None else results.folder / "report.html")
