"""Path-continuity check: where do muscle lengths or moment arms jump as a coordinate moves?

Each coordinate is swept through its range with the others at their defaults. Between two
neighbouring samples a smooth path changes length by about ``-r dq``; a conditional path
point switching (or, later, a wrap surface engaging) shows up as a length change that the
moment arm does not explain, or as a step in the moment arm. Each suspect interval is
narrowed by bisection to the switching angle.
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np


@dataclass(frozen=True)
class PathJump:
    """A discontinuity of ``muscle`` along ``coordinate`` at ``at`` (rad or m):
    ``length_jump`` m and ``moment_arm_jump`` m (with respect to that coordinate)."""

    muscle: str
    coordinate: str
    at: float
    length_jump: float
    moment_arm_jump: float


def check_paths(model, n_samples: int = 361, length_tol: float = 1e-5, moment_arm_tol: float = 1e-3,
                coordinates=None) -> list[PathJump]:
    """Sweep every (or each named) unlocked coordinate and list the jumps found."""
    from biomech.api import muscle_geometry

    out = []
    q0 = model.default_q()
    names = coordinates or [n for n, locked in zip(model.coord_names, model.coord_locked) if not locked]
    dependents = {c.dependent for c in model.couplers}
    for cname in names:
        if cname in dependents:
            continue
        c = model.coord_index(cname)
        lo, hi = model.coord_range[c]
        x = np.linspace(lo, hi, n_samples)

        def at(values):
            q = np.repeat(q0[None], np.size(values), axis=0)
            q[:, c] = values
            return muscle_geometry(model, model.apply_couplers(q))

        g = at(x)
        L, r = g.lengths, g.moment_arms[:, :, c]
        dx = np.diff(x)[:, None]
        predicted = -0.5 * (r[1:] + r[:-1]) * dx
        resid = np.abs(np.diff(L, axis=0) - predicted)
        dr = np.abs(np.diff(r, axis=0))
        # a smooth moment arm changes by O(dx); flag steps far above the local trend
        trend = np.median(dr, axis=0, keepdims=True) * 20 + 1e-12
        suspects = np.argwhere((resid > length_tol) | ((dr > moment_arm_tol) & (dr > trend)))
        # keep the worst interval per muscle and neighbourhood: steps are isolated
        suspects = [(k, m) for k, m in suspects
                    if resid[k, m] >= resid[max(k - 1, 0), m] and resid[k, m] >= resid[min(k + 1, len(resid) - 1), m]]
        for k, m in suspects:
            a, b = x[k], x[k + 1]
            for _ in range(30):  # bisection towards the step, if there is one
                mid = 0.5 * (a + b)
                gm = at(np.array([a, mid, b]))
                La, Lm, Lb = gm.lengths[:, m]
                ra, rm_, rb = gm.moment_arms[:, m, c]
                left = abs(Lm - La + 0.5 * (ra + rm_) * (mid - a)) / length_tol + abs(rm_ - ra) / moment_arm_tol
                right = abs(Lb - Lm + 0.5 * (rm_ + rb) * (b - mid)) / length_tol + abs(rb - rm_) / moment_arm_tol
                a, b = (a, mid) if left >= right else (mid, b)
            ge = at(np.array([a, b]))
            dl = float(ge.lengths[1, m] - ge.lengths[0, m])
            dr_ = float(ge.moment_arms[1, m, c] - ge.moment_arms[0, m, c])
            if abs(dl) > length_tol or abs(dr_) > moment_arm_tol:  # a real step, not curvature
                out.append(PathJump(model.muscles.names[m], cname, 0.5 * (a + b), dl, dr_))
    # one entry per (muscle, coordinate, location)
    unique = {}
    for j in out:
        unique.setdefault((j.muscle, j.coordinate, round(j.at, 6)), j)
    return list(unique.values())


def format_jumps(jumps: list[PathJump]) -> str:
    if not jumps:
        return "No discontinuities found."
    lines = [f"{'muscle':<16} {'coordinate':<20} {'at':>10} {'length jump (mm)':>17} {'moment-arm jump (mm)':>21}"]
    for j in sorted(jumps, key=lambda j: (j.coordinate, j.muscle, j.at)):
        lines.append(f"{j.muscle:<16} {j.coordinate:<20} {j.at:>10.5f} {1e3 * j.length_jump:>17.3f} "
                     f"{1e3 * j.moment_arm_jump:>21.3f}")
    return "\n".join(lines)
