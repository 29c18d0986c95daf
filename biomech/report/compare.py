"""Numbers the reports show, computed from saved results only.

- :func:`formulation_comparison`: the thesis comparison of two static optimization
  formulations (rigid against compliant tendons) per muscle group: group force, its active and
  passive parts, activation, fiber length and velocity.
- :func:`agreement`: RMS difference and Pearson correlation per column between our table and a
  reference table (e.g. OpenSim's own ID or SO output), over the times both cover;
  :func:`reference_agreement` applies it to the references a trial's settings name.
"""
from __future__ import annotations

import os

import numpy as np

from biomech.report.groups import group_members, group_mean, group_sum
from biomech.errors import BiomechError
from biomech.io.storage import read_storage

#: which of our tables each reference setting is compared with
_trapezoid = getattr(np, "trapezoid", None) or np.trapz

REFERENCE_KINDS = {"reference_id": ("id", None), "reference_so_activation": ("so", "activation"),
                   "reference_so_force": ("so", "force")}


def _interp_onto(t_src, y_src, t_dst) -> np.ndarray:
    """Columns of y_src (n, k) at t_dst, linear; NaN outside [t_src[0], t_src[-1]]."""
    y = np.asarray(y_src, float)
    out = np.full((len(t_dst), y.shape[1]), np.nan)
    inside = (t_dst >= t_src[0] - 1e-9) & (t_dst <= t_src[-1] + 1e-9)
    for j in range(y.shape[1]):
        out[inside, j] = np.interp(t_dst[inside], t_src, y[:, j])
    return out


def _rms(d) -> float:
    d = np.asarray(d, float)
    d = d[np.isfinite(d)]
    return float(np.sqrt(np.mean(d ** 2))) if d.size else float("nan")


def _corr(a, b) -> float:
    a, b = np.asarray(a, float), np.asarray(b, float)
    ok = np.isfinite(a) & np.isfinite(b)
    a, b = a[ok], b[ok]
    if a.size < 3 or np.std(a) == 0 or np.std(b) == 0:
        return float("nan")
    return float(np.corrcoef(a, b)[0, 1])


def agreement(ours, reference, columns=None) -> dict:
    """Per column common to both tables (or ``columns``): RMS difference, Pearson r, peak of
    the reference, over our frames that the reference covers (reference interpolated linearly
    onto our times). Returns ``{"columns": {label: {...}}, "frames": n, "worst": label,
    "max_rms": ..., "median_r": ..., "missing": [labels of ours absent from the reference]}``."""
    labels = [c for c in (columns or ours.labels) if c in reference.labels]
    t = ours.time
    inside = (t >= reference.time[0] - 1e-9) & (t <= reference.time[-1] + 1e-9)
    out = {"columns": {}, "frames": int(inside.sum()), "missing": [c for c in (columns or ours.labels)
                                                                     if c not in reference.labels]}
    if not labels or not inside.any():
        out.update(worst=None, max_rms=float("nan"), median_r=float("nan"))
        return out
    mine = ours.columns(labels)[inside]
    ref = _interp_onto(reference.time, reference.columns(labels), t[inside])
    for j, lab in enumerate(labels):
        out["columns"][lab] = {"rms": _rms(mine[:, j] - ref[:, j]), "r": _corr(mine[:, j], ref[:, j]),
                               "reference_peak": float(np.nanmax(np.abs(ref[:, j])))}
    rms = {k: v["rms"] for k, v in out["columns"].items()}
    out["worst"] = max(rms, key=lambda k: rms[k] if np.isfinite(rms[k]) else -1)
    out["max_rms"] = rms[out["worst"]]
    rs = [v["r"] for v in out["columns"].values() if np.isfinite(v["r"])]
    out["median_r"] = float(np.median(rs)) if rs else float("nan")
    return out


def reference_agreement(results, formulation: str = "rigid") -> dict:
    """Agreement with each reference the trial's settings name (``reference_id``: our inverse
    dynamics; ``reference_so_activation`` / ``_force``: our ``formulation`` static optimization).
    A reference file that cannot be read gives ``{"error": ...}``."""

    out = {}
    for key, (kind, quantity) in REFERENCE_KINDS.items():
        path = results.settings.get(key)
        if not path:
            continue
        entry = {"file": path, "compared_with": "inverse dynamics" if kind == "id" else f"{formulation} {quantity}"}
        try:
            ours = results.table("id") if kind == "id" else results.so(formulation, quantity)
            if ours is None:
                entry["error"] = f"no {entry['compared_with']} results to compare with"
            elif not os.path.isfile(path):
                entry["error"] = f"{path}: no such file"
            else:
                entry.update(agreement(ours, read_storage(path)))
        except BiomechError as exc:
            entry["error"] = str(exc)
        out[key[len("reference_"):]] = entry
    return out


def _aligned(results, form_a: str, form_b: str, quantity: str):
    """(time, values_a, values_b) of a muscle quantity, b interpolated onto a's frames."""
    ta, tb = results.so(form_a, quantity), results.so(form_b, quantity)
    a = results.muscle_columns(ta)
    b = _interp_onto(tb.time, results.muscle_columns(tb), ta.time)
    return ta.time, a, b


def formulation_comparison(results, form_a: str = "rigid", form_b: str = "compliant") -> dict:
    """Per muscle group of the trial's side (:mod:`biomech.report.groups`), over the frames
    both formulations have:

    - ``force_peak_N`` {a, b}: peak of the group's summed tendon force; ``force_rms_difference_N``
      and ``force_rms_difference_pct`` (of a's peak); ``force_r`` (correlation);
    - ``passive_share`` {a, b}: passive / (active + passive) fiber force impulse along the tendon
      (for the rigid formulation with OpenSim's ``passive='exclude'`` the passive part is what
      the fibers would carry, which the solution leaves out);
    - ``activation_mean`` {a, b} (max-isometric-force-weighted), ``activation_rms_difference``;
    - ``normalized_fiber_length_mean`` {a, b} and ``normalized_fiber_length_rms_difference``;
    - ``fiber_velocity_peak_m_s`` {a, b} (peak |weighted mean velocity|) and
      ``fiber_velocity_rms_difference_m_s``.
    """
    f0 = results.muscles["max_isometric_force"]
    members = group_members(results.muscles["names"], results.side)
    time, fa, fb = _aligned(results, form_a, form_b, "tendon_force")
    _, pa, pb = _aligned(results, form_a, form_b, "passive_fiber_force")
    _, ca, cb = _aligned(results, form_a, form_b, "active_fiber_force")
    _, aa, ab = _aligned(results, form_a, form_b, "activation")
    _, la, lb = _aligned(results, form_a, form_b, "normalized_fiber_length")
    _, va, vb = _aligned(results, form_a, form_b, "fiber_velocity")
    ok = np.all(np.isfinite(fb), axis=1) & np.all(np.isfinite(fa), axis=1)
    groups = {}
    for g, idx in members.items():
        Fa, Fb = group_sum(fa[ok], idx), group_sum(fb[ok], idx)
        Pa, Pb = group_sum(pa[ok], idx), group_sum(pb[ok], idx)
        Ca, Cb = group_sum(ca[ok], idx), group_sum(cb[ok], idx)
        Aa, Ab = group_mean(aa[ok], idx, f0), group_mean(ab[ok], idx, f0)
        La, Lb = group_mean(la[ok], idx, f0), group_mean(lb[ok], idx, f0)
        Va, Vb = group_mean(va[ok], idx, f0), group_mean(vb[ok], idx, f0)
        peak_a = float(np.max(np.abs(Fa))) if Fa.size else float("nan")

        def share(P, A):
            p_imp = _trapezoid(np.abs(P), time[ok]) if P.size > 1 else 0.0
            tot = p_imp + (_trapezoid(np.abs(A), time[ok]) if A.size > 1 else 0.0)
            return float(p_imp / tot) if tot > 0 else float("nan")

        groups[g] = {
            "muscles": [results.muscles["names"][i] for i in idx],
            "force_peak_N": {form_a: peak_a, form_b: float(np.max(np.abs(Fb))) if Fb.size else float("nan")},
            "force_rms_difference_N": _rms(Fa - Fb),
            "force_rms_difference_pct": 100.0 * _rms(Fa - Fb) / peak_a if peak_a > 0 else float("nan"),
            "force_r": _corr(Fa, Fb),
            "passive_share": {form_a: share(Pa, Ca), form_b: share(Pb, Cb)},
            "activation_mean": {form_a: float(np.mean(Aa)), form_b: float(np.mean(Ab))},
            "activation_rms_difference": _rms(Aa - Ab),
            "normalized_fiber_length_mean": {form_a: float(np.mean(La)), form_b: float(np.mean(Lb))},
            "normalized_fiber_length_rms_difference": _rms(La - Lb),
            "fiber_velocity_peak_m_s": {form_a: float(np.max(np.abs(Va))), form_b: float(np.max(np.abs(Vb)))},
            "fiber_velocity_rms_difference_m_s": _rms(Va - Vb),
        }
    return {"formulations": [form_a, form_b], "side": results.side, "frames": int(ok.sum()),
            "window": [float(time[0]), float(time[-1])], "groups": groups}
