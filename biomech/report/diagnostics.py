"""Report sections that explain results: large passive fiber forces and reserves that carry a
joint (numbers from :mod:`biomech.report.status`) and EMG against activations."""
from __future__ import annotations

import numpy as np

from biomech.report.clinical import side_name
from biomech.report.figures import side_panels
from biomech.report.status import passive_diagnostics, reserve_diagnostics


def _when(results, axis, t: float) -> str:
    """A time in s, with its % of the cycle that contains it where there is one."""
    for s, wins in axis.windows.items():
        for a, b in wins:
            if axis.mode == "cycle" and a <= t <= b:
                return f"{t:.2f} s ({100 * (t - a) / (b - a):.0f} % of the {side_name(s)} cycle)"
    return f"{t:.2f} s"


def section_diagnostics(doc, results, axis) -> None:
    said = False
    for side in axis.sides or [results.side]:
        for d in passive_diagnostics(results, side):
            said = True
            top = d["muscles"][:6]
            names = ", ".join(f"{m['name']} {m['peak_N']:.0f} N ({100 * m['of_max_isometric']:.0f} % of its maximum "
                              f"isometric force) at {_when(results, axis, m['at'])}" for m in top)
            more = f" and {len(d['muscles']) - len(top)} more" if len(d["muscles"]) > len(top) else ""
            doc.heading(f"{d['formulation']}: passive fiber force, {side_name(side)} side", 3)
            doc.paragraph(f"{len(d['muscles'])} muscle(s) carry passive fiber force above 10 % of their maximum "
                          f"isometric force: {names}{more}.")
            rows = []
            for mo in d["moments"]:
                need = mo["id_Nm"] - mo["passive_Nm"]
                rows.append([mo["coordinate"], mo["passive_Nm"], mo["id_Nm"], need])
            if rows:
                doc.table(["coordinate", "moment of these passive forces (N m)", "inverse dynamics moment (N m)",
                           "left for the active muscles (N m)"], rows, text_columns=1)
                worst = max(d["moments"], key=lambda mo: abs(mo["passive_Nm"]))
                doc.paragraph(
                    f"At {_when(results, axis, d['time'])}, when the passive forces peak, they produce "
                    f"{worst['passive_Nm']:.1f} N m about {worst['coordinate']} where inverse dynamics needs "
                    f"{worst['id_Nm']:.1f} N m. The antagonists' active force that cancels the excess is co-contraction "
                    "caused by the model's passive force-length curve (fibers stretched beyond their optimal length at "
                    "this pose), not by the solver: the passive force follows from the model's muscle parameters and "
                    "the pose alone, as in OpenSim.", "note")
    for r in reserve_diagnostics(results):
        said = True
        doc.paragraph(f"{r['formulation']}: the reserve of {r['coordinate']} peaks at {r['peak']:.1f} N m at "
                      f"{_when(results, axis, r['time'])}, {100 * abs(r['share']):.0f} % of the inverse-dynamics "
                      f"moment then ({r['id_moment']:.1f} N m; limit {r['limit']:.1f} N m): the muscles cannot "
                      "produce that moment there, and the reserve carries the joint.", "bad")
    if not said:
        doc.paragraph("No passive fiber force above 10 % of a muscle's maximum isometric force and no reserve above "
                      "its limit.", "ok")


def section_emg(doc, results, axis, export, panels) -> None:
    path = export.write("emg", axis, panels)
    for p in panels:
        p["vlines"] = list(axis.vlines)
        p["x"] = axis.x
    doc.figure(side_panels(panels, title="EMG envelopes against activations", xlabel=axis.xlabel, ncols=3),
               "Normalised EMG envelopes of each channel over its side's cycles (thin: cycles, bold: mean) beside the "
               "mean activation of its mapped muscles per formulation; bars: EMG on (in more than half of the "
               f"cycles). {axis.describe()} Data: {path.parent.name}/{path.name}.")
    rows = []
    for p in panels:
        env = np.nanmean(np.atleast_2d(next(iter(p["sides"].values()))["curves"]), axis=0)
        for line in p.get("extra", []):
            ok = np.isfinite(env) & np.isfinite(line["y"])
            if ok.sum() > 2 and np.std(env[ok]) > 0 and np.std(line["y"][ok]) > 0:
                r = float(np.corrcoef(env[ok], line["y"][ok])[0, 1])
                rms = float(np.sqrt(np.mean((env[ok] - line["y"][ok]) ** 2)))
                rows.append([p["title"], line["label"].split(", ")[-1], r, rms])
    if rows:
        doc.table(["channel → muscles", "formulation", "correlation r", "RMS difference"], rows, text_columns=2)
