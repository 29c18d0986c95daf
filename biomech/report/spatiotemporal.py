"""Spatio-temporal parameters of a walking or running trial from its events (foot strikes and toe
offs of each foot, :mod:`biomech.pipeline.events`) and the segment positions
(``<n>_segments.sto``: calcaneus origins and the pelvis heading).

Definitions (per cycle of a foot, strike ``a`` to its next strike ``b``; the other foot's events
inside the cycle):

- stride time ``b - a``; stance time from ``a`` to the foot's toe off; stance % and swing %;
- step time: from the other foot's strike to this foot's strike;
- double support %: (this strike to the other foot's toe off) + (the other foot's strike to this
  foot's toe off), as % of the stride (zero where a flight phase separates the contacts: running);
- step length: distance along the direction of progression from the other foot's calcaneus to
  this foot's at this foot's strike (as Vicon and pyCGM2 measure it at the heel);
- stride length: the two step lengths of the stride (this foot's at ``b`` and the other's inside
  the cycle); overground it equals the heel's displacement, and on a treadmill (walking in
  place) it is the distance the belt carried the body;
- speed: stride length / stride time; cadence: 60 / mean step time (steps/min).

The direction of progression is the ground axis nearest to the mean pelvis heading.
"""
from __future__ import annotations

import numpy as np


def progression_axes(results) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """(forward, up, right) unit vectors in ground: up is ground y (OpenSim's convention), forward
    the horizontal ground axis (+-x or +-z) nearest to the root body's mean heading."""
    seg = results.table("segments")
    root = results.summary.get("model", {}).get("root_body") or "pelvis"
    up = np.array([0.0, 1.0, 0.0])
    heading = np.nanmean(seg.columns([f"{root}_heading_{a}" for a in "xyz"]), axis=0) if seg is not None \
        else np.array([1.0, 0.0, 0.0])
    k = 0 if abs(heading[0]) >= abs(heading[2]) else 2
    fwd = np.zeros(3)
    fwd[k] = np.sign(heading[k]) or 1.0
    return fwd, up, np.cross(fwd, up)


def _foot_events(results) -> dict:
    """side -> (strikes, toe offs) of that side's loads (sorted, s)."""
    out = {}
    for ev in results.summary.get("events", {}).values():
        s = ev.get("side")
        if s in ("l", "r"):
            st, off = out.setdefault(s, ([], []))
            st.extend(ev["foot_strike"])
            off.extend(ev["toe_off"])
    return {s: (np.sort(a), np.sort(b)) for s, (a, b) in out.items()}


def _heel_distance(seg, time_at: float, side: str, fwd) -> float:
    """(this calcaneus - other calcaneus) . forward at ``time_at`` (m), NaN outside the file."""
    if not seg.time[0] <= time_at <= seg.time[-1]:
        return float("nan")
    other = "l" if side == "r" else "r"
    p = [np.array([np.interp(time_at, seg.time, seg.column(f"calcn_{s}_{a}")) for a in "xyz"]) for s in (side, other)]
    return float((p[0] - p[1]) @ fwd)


def spatiotemporal(results) -> dict:
    """Per side: lists of the per-cycle values and their means (keys: stride_time_s,
    stance_pct, swing_pct, double_support_pct, step_time_s, step_length_m, stride_length_m,
    speed_m_s), plus ``cadence_steps_min`` and ``speed_m_s`` over both sides. Empty without
    cycles or segment positions."""
    seg = results.table("segments")
    events = _foot_events(results)
    by_side = results.summary.get("cycles_by_side") or {}
    if seg is None or not by_side or not all(s in events for s in ("l", "r")) \
            or not all(f"calcn_{s}_x" in seg.labels for s in ("l", "r")):
        return {}
    fwd, _, _ = progression_axes(results)
    out = {}
    for side, cycles in by_side.items():
        other = "l" if side == "r" else "r"
        o_strike, o_off = events[other]
        rows = []
        for c in cycles:
            a, b, off = c["start"], c["end"], c.get("toe_off")
            stride = b - a
            o_s = o_strike[(o_strike > a) & (o_strike < b)]
            o_o = o_off[(o_off > a) & (o_off < b)]
            prev = o_strike[o_strike < b]
            r = {"stride_time_s": stride,
                 "stance_pct": 100 * (off - a) / stride if off is not None else np.nan,
                 "step_time_s": b - prev[-1] if prev.size else np.nan,
                 "step_length_m": _heel_distance(seg, b, side, fwd)}
            r["swing_pct"] = 100 - r["stance_pct"]
            if off is not None and o_s.size:
                # initial: until the other foot leaves (before its next strike); terminal: from the other
                # foot's strike until this one leaves. Running has flight phases instead: zero.
                first_off = o_o[o_o < o_s[0]]
                initial = first_off[0] - a if first_off.size else 0.0
                terminal = max(off - o_s[0], 0.0)
                r["double_support_pct"] = 100 * (initial + terminal) / stride
            else:
                r["double_support_pct"] = np.nan
            other_step = _heel_distance(seg, o_s[0], other, fwd) if o_s.size else np.nan
            r["stride_length_m"] = r["step_length_m"] + other_step
            r["speed_m_s"] = r["stride_length_m"] / stride
            rows.append(r)
        out[side] = {k: [r[k] for r in rows] for k in rows[0]} if rows else {}
        out[side]["mean"] = {k: float(np.nanmean(v)) if np.isfinite(v).any() else None
                             for k, v in out[side].items()} if rows else {}
    steps = [t for s in out.values() for t in s.get("step_time_s", []) if np.isfinite(t)]
    speeds = [v for s in out.values() for v in s.get("speed_m_s", []) if np.isfinite(v)]
    out["cadence_steps_min"] = 60.0 / float(np.mean(steps)) if steps else None
    out["speed_m_s"] = float(np.mean(speeds)) if speeds else None
    root = results.summary.get("model", {}).get("root_body") or "pelvis"
    p = seg.columns([f"{root}_{a}" for a in "xyz"]) @ fwd
    out["pelvis_speed_over_ground_m_s"] = float((p[-1] - p[0]) / (seg.time[-1] - seg.time[0]))
    return out


ROWS = [("speed_m_s", "speed", "m/s"), ("stride_time_s", "stride time", "s"), ("step_time_s", "step time", "s"),
        ("stride_length_m", "stride length", "m"), ("step_length_m", "step length", "m"),
        ("stance_pct", "stance", "% cycle"), ("swing_pct", "swing", "% cycle"),
        ("double_support_pct", "double support", "% cycle")]
