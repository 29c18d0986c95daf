"""Path-continuity check: where do muscle lengths or moment arms jump as a coordinate moves?

Each coordinate is swept through its range with the others at their defaults. Between two
neighbouring samples a smooth path changes length by about ``-r dq``; a conditional path
point switching, or a path starting or stopping to wrap over a surface (or wrapping another
of its segments), shows up as a length change that the moment arm does not explain, or as a
step in the moment arm. Each suspect interval is narrowed by bisection to the switching
angle. Wrap transitions are also found directly, from where each wrap object's status
(wrapping or not, and which segment) changes between samples; they are reported when the
length or the moment arm jumps there, with the coordinate range over which the wrap object
is active next to the transition (OpenSim's wrap constructions are not all smooth: a
cylinder's tangent points leaving its length, a quadrant-forced wrap, or two wrap objects
exchanging segments make steps).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np
from biomech.path.muscle_set import muscle_geometry

_BISECT = 40  # halvings of a sample interval (361 samples over 2 rad: ~5e-15 rad)
#: Jumps are measured between points this far (rad or m) either side of the located switch:
#: close enough that a smooth path changes by far less than the tolerances, far enough to step
#: over the degenerate sliver of some OpenSim constructions right at a transition (e.g. a
#: cylinder wrap whose arc vanishes as the segment leaves the surface).
_STEP = 1e-6


@dataclass(frozen=True)
class PathJump:
    """A discontinuity of ``muscle`` along ``coordinate`` at ``at`` (rad or m):
    ``length_jump`` m and ``moment_arm_jump`` m (with respect to that coordinate), going up the
    coordinate. ``cause``: ``"conditional path point"``, ``"starts wrapping"``, ``"stops
    wrapping"``, ``"wraps another segment"`` or ``""`` (not identified); for wraps
    ``wrap_object`` and ``wrap_range``, the coordinate interval (rad or m) of the sweep over
    which that wrap object is active on the wrapping side of the transition."""

    muscle: str
    coordinate: str
    at: float
    length_jump: float
    moment_arm_jump: float
    cause: str = ""
    wrap_object: str | None = None
    wrap_range: tuple | None = None


@dataclass(frozen=True)
class WrapRange:
    """The coordinate intervals (rad or m) of a sweep of ``coordinate`` over which ``muscle``
    wraps over ``wrap_object`` (to the sampling resolution)."""

    muscle: str
    wrap_object: str
    coordinate: str
    ranges: tuple


def _sweep_coordinates(model, coordinates):
    names = coordinates or [n for n, locked in zip(model.coord_names, model.coord_locked) if not locked]
    dependents = {c.dependent for c in model.couplers}
    return [c for c in names if c not in dependents]


def _at(model, q0, c, values):
    q = np.repeat(q0[None], np.size(values), axis=0)
    q[:, c] = values
    return model.apply_couplers(q)


def wrap_ranges(model, n_samples: int = 361, coordinates=None) -> list[WrapRange]:
    """For every wrap object of every muscle and every swept coordinate, the intervals over
    which it wraps (empty tuples are left out)."""
    paths = model.muscles.paths
    objects = paths.wrap_objects
    if not objects:
        return []
    out = []
    q0 = model.default_q()
    for cname in _sweep_coordinates(model, coordinates):
        c = model.coord_index(cname)
        lo, hi = model.coord_range[c]
        x = np.linspace(lo, hi, n_samples)
        on = paths.wrap_status(model, _at(model, q0, c, x)) >= 0  # (n, ni)
        for i, (muscle, wobj) in enumerate(objects):
            runs = _runs(x, on[:, i])
            if runs:
                out.append(WrapRange(muscle, wobj, cname, runs))
    return out


def _runs(x, mask) -> tuple:
    """Intervals of x where mask holds (each from its first to its last sample)."""
    if not np.any(mask):
        return ()
    edges = np.flatnonzero(np.diff(np.r_[False, mask, False].astype(int)))
    return tuple((float(x[a]), float(x[b - 1])) for a, b in zip(edges[::2], edges[1::2]))


def check_paths(model, n_samples: int = 361, length_tol: float = 1e-5, moment_arm_tol: float = 1e-3,
                coordinates=None) -> list[PathJump]:
    """Sweep every (or each named) unlocked coordinate and list the jumps found."""

    out = []
    q0 = model.default_q()
    paths = model.muscles.paths
    objects = paths.wrap_objects
    inst_muscle = np.array([model.muscles.names.index(m) for m, _ in objects], dtype=int)
    for cname in _sweep_coordinates(model, coordinates):
        c = model.coord_index(cname)
        lo, hi = model.coord_range[c]
        x = np.linspace(lo, hi, n_samples)

        def at(values):
            return muscle_geometry(model, _at(model, q0, c, values))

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
        status = paths.wrap_status(model, _at(model, q0, c, x)) if objects else np.zeros((n_samples, 0), int)
        if suspects:
            ks = np.array([k for k, _ in suspects])
            ms = np.array([m for _, m in suspects])
            a, b = x[ks].copy(), x[ks + 1].copy()
            ns = ks.size
            idx = np.arange(ns)
            for _ in range(30):  # bisection towards the step, if there is one (all suspects at once)
                mid = 0.5 * (a + b)
                gm = at(np.concatenate([a, mid, b]))
                La, Lm, Lb = (gm.lengths[idx + j * ns, ms] for j in range(3))
                ra, rm_, rb = (gm.moment_arms[idx + j * ns, ms, c] for j in range(3))
                left = np.abs(Lm - La + 0.5 * (ra + rm_) * (mid - a)) / length_tol + np.abs(rm_ - ra) / moment_arm_tol
                right = np.abs(Lb - Lm + 0.5 * (rm_ + rb) * (b - mid)) / length_tol + np.abs(rb - rm_) / moment_arm_tol
                go_left = left >= right
                b = np.where(go_left, mid, b)
                a = np.where(go_left, a, mid)
            ge = at(np.concatenate([a - _STEP, b + _STEP]))
            dl = ge.lengths[idx + ns, ms] - ge.lengths[idx, ms]
            dr_ = ge.moment_arms[idx + ns, ms, c] - ge.moment_arms[idx, ms, c]
            for k in np.flatnonzero((np.abs(dl) > length_tol) | (np.abs(dr_) > moment_arm_tol)):  # real steps
                out.append(_classified(model, paths, objects, inst_muscle, q0, c, cname, int(ms[k]), float(a[k]),
                                       float(b[k]), float(dl[k]), float(dr_[k]), x, status))
        if objects:
            out += _wrap_transitions(model, paths, objects, inst_muscle, q0, c, cname, x, status, at,
                                     length_tol, moment_arm_tol)
    # one entry per (muscle, coordinate, location)
    unique = {}
    for j in sorted(out, key=lambda j: j.cause == ""):
        unique.setdefault((j.muscle, j.coordinate, round(j.at, 6)), j)
    return list(unique.values())


def _classified(model, paths, objects, inst_muscle, q0, c, cname, m, a, b, dl, dr_, x, status):
    """A located step: a wrap object of the muscle changing status across [a, b], or a
    conditional point switching, or unidentified."""
    name = model.muscles.names[m]
    if objects:
        sa, sb = paths.wrap_status(model, _at(model, q0, c, np.array([a, b])))
        for i in np.flatnonzero((inst_muscle == m) & (sa != sb)):
            return _wrap_jump(name, cname, 0.5 * (a + b), dl, dr_, objects[i][1], sa[i], sb[i], x, status[:, i])
    specs = {s.name: s for s in model.muscles.specs}
    cond = [p for p in specs[name].points if p.kind == "conditional" and p.coordinate == cname]
    if any(min(abs(bound - 0.5 * (a + b)) for bound in p.range) < 1e-4 for p in cond):
        return PathJump(name, cname, 0.5 * (a + b), dl, dr_, "conditional path point")
    return PathJump(name, cname, 0.5 * (a + b), dl, dr_)


def _wrap_jump(muscle, cname, at, dl, dr_, wobj, s_before, s_after, x, status_i):
    if s_before < 0 <= s_after:
        cause, side = "starts wrapping", x > at
    elif s_after < 0 <= s_before:
        cause, side = "stops wrapping", x < at
    else:
        cause, side = "wraps another segment", np.ones_like(x, dtype=bool)
    runs = [rg for rg in _runs(x, (status_i >= 0) & side)]
    near = min(runs, key=lambda rg: min(abs(rg[0] - at), abs(rg[1] - at))) if runs else None
    return PathJump(muscle, cname, at, dl, dr_, cause, wobj, near)


def _wrap_transitions(model, paths, objects, inst_muscle, q0, c, cname, x, status, at, length_tol, moment_arm_tol):
    """Status changes of wrap objects between samples, located by (batched) bisection on the
    status and kept where length or moment arm jumps."""
    ks, ii = np.nonzero(status[1:] != status[:-1])
    if ks.size == 0:
        return []
    a, b = x[ks].copy(), x[ks + 1].copy()
    sa = status[ks, ii]
    for _ in range(_BISECT):
        mid = 0.5 * (a + b)
        sm = paths.wrap_status(model, _at(model, q0, c, mid))[np.arange(mid.size), ii]
        left = sm != sa  # the change happens in [a, mid]
        b = np.where(left, mid, b)
        a = np.where(left, a, mid)
    n = a.size
    ge = at(np.concatenate([a - _STEP, b + _STEP]))
    m = inst_muscle[ii]
    dl = ge.lengths[np.arange(n) + n, m] - ge.lengths[np.arange(n), m]
    dr = ge.moment_arms[np.arange(n) + n, m, c] - ge.moment_arms[np.arange(n), m, c]
    s_after = paths.wrap_status(model, _at(model, q0, c, b))[np.arange(n), ii]
    out = []
    for k in np.flatnonzero((np.abs(dl) > length_tol) | (np.abs(dr) > moment_arm_tol)):
        out.append(_wrap_jump(model.muscles.names[m[k]], cname, float(0.5 * (a[k] + b[k])), float(dl[k]),
                              float(dr[k]), objects[ii[k]][1], sa[k], s_after[k], x, status[:, ii[k]]))
    return out


def format_jumps(jumps: list[PathJump]) -> str:
    if not jumps:
        return "No discontinuities found."
    lines = [f"{'muscle':<16} {'coordinate':<20} {'at':>10} {'length jump (mm)':>17} {'moment-arm jump (mm)':>21}  cause"]
    for j in sorted(jumps, key=lambda j: (j.coordinate, j.muscle, j.at)):
        cause = j.cause
        if j.wrap_object:
            cause += f" over {j.wrap_object}"
            if j.wrap_range:
                cause += f" (wraps over [{j.wrap_range[0]:.4f}, {j.wrap_range[1]:.4f}])"
        lines.append(f"{j.muscle:<16} {j.coordinate:<20} {j.at:>10.5f} {1e3 * j.length_jump:>17.3f} "
                     f"{1e3 * j.moment_arm_jump:>21.3f}  {cause}")
    return "\n".join(lines)
