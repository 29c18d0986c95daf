"""The report's verdict and what explains it.

:func:`assess` says "ok" only when the inverse-dynamics residuals, every reserve and every
solver flag are within their limits and nothing failed; otherwise "check" (or "failed" when no
static optimization result exists), with the reasons in words. :func:`passive_diagnostics` and
:func:`reserve_diagnostics` explain the two usual causes of implausible muscle results: large
passive fiber forces (the model's passive force-length curve, which antagonists must then
cancel: co-contraction caused by the model, not by the solver) and reserves that carry a joint.
:func:`warning_sentences` turns warnings into grouped sentences.
"""
from __future__ import annotations

import re

import numpy as np

from biomech.report.groups import group_members

RESIDUAL_FORCE_PCT_BW = 5.0
RESIDUAL_MOMENT_PCT_BW_H = 1.0


def assess(results) -> tuple[str, list[str]]:
    """("ok" | "check" | "failed", reasons)."""
    s = results.summary
    reasons = []
    for where, e in s.get("errors", {}).items():
        reasons.append(f"{where} failed: {e.get('type')}: {e.get('message')}")
    res = s.get("inverse_dynamics", {}).get("residuals", {})
    if res and not res.get("force_ok", True):
        reasons.append(f"residual force peaks at {res['force_peak_pct_bw']:.1f} % of body weight "
                       f"({res['force_peak_N']:.0f} N; limit {RESIDUAL_FORCE_PCT_BW:g} % BW, Hicks et al. 2015): the "
                       "ground reaction forces and the kinematics disagree")
    if res and not res.get("moment_ok", True):
        reasons.append(f"residual moment peaks at {res['moment_peak_pct_bw_h']:.2f} % of body weight × COM height "
                       f"({res['moment_peak_Nm']:.0f} N m; limit {RESIDUAL_MOMENT_PCT_BW_H:g} %)")
    for form, r in s.get("static_optimization", {}).items():
        if r.get("status") != "ok":
            continue
        bad = {k: v for k, v in r.get("reserves", {}).items() if v.get("kind") == "reserve" and not v.get("ok", True)}
        if bad:
            worst = max(bad, key=lambda k: bad[k]["peak"] / bad[k]["limit"])
            w = bad[worst]
            reasons.append(f"{form}: {len(bad)} reserve(s) above their limit, worst {worst} at "
                           f"{100 * w['peak'] / w['limit']:.0f} % of its limit ({w['peak']:.1f} of {w['limit']:.1f} "
                           f"N m, {100 * w['fraction_of_peak_moment']:.0f} % of the peak joint moment)")
        if r.get("infeasible_frames"):
            reasons.append(f"{form}: {r['infeasible_frames']} of {r['frames']} frames infeasible (solved in the "
                           f"least-squares sense, largest violation {r['max_violation']:.3g} N m)")
        if r.get("failed_frames"):
            reasons.append(f"{form}: the solver failed on {r['failed_frames']} frames")
        if r.get("excitation_out_of_range_frames"):
            reasons.append(f"{form}: excitations outside [0, 1] on {r['excitation_out_of_range_frames']} frames")
    for step in ("rra", "track"):
        r = s.get(step, {})
        if r.get("status") == "ok" and r.get("flagged_intervals"):
            reasons.append(f"{step}: {r['flagged_intervals']} of {r['intervals']} intervals flagged (desired "
                           f"accelerations not met, largest violation {r['max_violation']:.3g} rad/s²)")
    if not any(r.get("status") == "ok" for r in s.get("static_optimization", {}).values()) \
            and s.get("static_optimization"):
        return "failed", reasons
    return ("check" if reasons else "ok"), reasons


def _moment_arms(results, coord):
    ma = results.summary.get("files", {}).get("muscle_analysis", {})
    name = next((f for f in ma.get("moment_arms", []) if f.endswith(f"_MomentArm_{coord}.sto")), None)
    if name is None:
        return None
    from biomech.io.storage import read_storage  # read on demand: only when the diagnostic runs
    return read_storage(results.folder / name)


def passive_diagnostics(results, side: str, threshold_fraction: float = 0.1) -> list[dict]:
    """Per tendon formulation (and rigid when it counts passive force): the muscles of ``side``
    whose passive fiber force along the tendon exceeds ``threshold_fraction`` of their maximum
    isometric force, with when (s), how much (N), and per coordinate the moment (N m) their
    passive forces produce at that time against the inverse-dynamics moment."""
    names = results.muscles.get("names", [])
    f0 = results.muscles.get("max_isometric_force", np.ones(len(names)))
    out = []
    ids = results.table("id")
    coords = [c for c in ("hip_flexion", "knee_angle", "knee_flexion", "ankle_angle") if f"{c}_{side}_moment"
              in ids.labels]
    for form in results.formulations:
        rec = results.summary.get("static_optimization", {}).get(form, {})
        if form == "rigid" and not rec.get("passive", False):
            continue
        tab = results.so(form, "passive_fiber_force")
        if tab is None:
            continue
        pas = results.muscle_columns(tab)
        on_side = [i for i, n in enumerate(names) if n.endswith("_" + side)]
        big = [i for i in on_side if np.nanmax(pas[:, i]) > threshold_fraction * f0[i]]
        if not big:
            continue
        k = int(np.nanargmax(pas[:, big].sum(axis=1)))
        t = float(tab.time[k])
        entry = {"formulation": form, "time": t, "muscles": [], "moments": []}
        for i in sorted(big, key=lambda i: -np.nanmax(pas[:, i])):
            j = int(np.nanargmax(pas[:, i]))
            entry["muscles"].append({"name": names[i], "peak_N": float(pas[j, i]), "at": float(tab.time[j]),
                                     "of_max_isometric": float(pas[j, i] / f0[i])})
        for c in coords:
            arms = _moment_arms(results, f"{c}_{side}")
            if arms is None:
                continue
            r = np.array([np.interp(t, arms.time, arms.column(names[i])) for i in big])
            passive_moment = float(pas[k, big] @ r)
            id_moment = float(np.interp(t, ids.time, ids.column(f"{c}_{side}_moment")))
            entry["moments"].append({"coordinate": f"{c}_{side}", "passive_Nm": passive_moment, "id_Nm": id_moment})
        out.append(entry)
    return out


def group_of(name: str) -> str | None:
    for g, idx in group_members([name], name[-1] if name[-2:] in ("_r", "_l") else "").items():
        return g
    return None


def reserve_diagnostics(results) -> list[dict]:
    """Reserves above their limit: formulation, coordinate, peak (N m), when (s), and the share of
    the inverse-dynamics moment the reserve carries at its peak."""
    out = []
    ids = results.table("id")
    for form in results.formulations:
        rec = results.summary.get("static_optimization", {}).get(form, {})
        force = results.so(form, "force")
        for name, v in rec.get("reserves", {}).items():
            if v.get("kind") != "reserve" or v.get("ok", True) or name not in force.labels:
                continue
            y = force.column(name)
            k = int(np.nanargmax(np.abs(y)))
            lab = v["coordinate"] + "_moment"
            tau = float(np.interp(force.time[k], ids.time, ids.column(lab))) if lab in ids.labels else float("nan")
            out.append({"formulation": form, "coordinate": v["coordinate"], "peak": float(y[k]),
                        "time": float(force.time[k]), "id_moment": tau,
                        "share": float(y[k] / tau) if tau else float("nan"), "limit": v["limit"]})
    return out


_NUMPY = [(r"invalid value encountered in (\w+)", "invalid (not-a-number) values arose in an array operation ({0})"),
          (r"divide by zero encountered in (\w+)", "a division by zero arose in an array operation ({0})"),
          (r"overflow encountered in (\w+)", "a number overflowed in an array operation ({0})"),
          (r"underflow encountered in (\w+)", "a number underflowed in an array operation ({0})"),
          (r"Mean of empty slice", "a mean was taken over samples with no data"),
          (r"All-NaN (slice|axis) encountered", "a statistic was taken over samples with no data"),
          (r"Degrees of freedom <= 0", "a spread was taken over fewer than two samples")]


def in_words(message: str) -> str:
    """A warning message with numpy's floating-point texts put into words."""
    for pattern, words in _NUMPY:
        m = re.search(pattern, message)
        if m:
            return words.format(*m.groups())
    return message


def warning_sentences(summary: dict) -> list[str]:
    """The analysis' warnings grouped by origin and put into words, one sentence per group."""
    recs = summary.get("warning_records")
    if recs is None:  # older summaries: "Category: message" strings
        recs = []
        for w in summary.get("warnings", []):
            cat, _, msg = w.partition(": ")
            recs.append({"category": cat, "message": msg, "where": "", "count": 1})
    groups: dict = {}
    for r in recs:
        numeric = any(re.search(p, r["message"]) for p, _ in _NUMPY)
        key = (r.get("where", ""), numeric)
        groups.setdefault(key, []).append(r)
    out = []
    for (where, numeric), rs in groups.items():
        n = sum(r.get("count", 1) for r in rs)
        what = sorted({in_words(r["message"]) for r in rs})
        place = f" in {where}" if where else ""
        if numeric:
            out.append(f"{n} floating-point warning(s){place}: " + "; ".join(what) + ". These arise in intermediate "
                       "arrays (for example a frame a solver flagged); the result files record each frame's status.")
        else:
            out.extend(f"{w}{place}" + (f" ({n} times)" if n > 1 and len(what) == 1 else "") for w in what)
    return out
