"""Gait and task events from the ground reaction forces.

A foot strike is where the vertical force of an ExternalForce rises through a threshold and a
toe off where it falls through it again (linear interpolation between samples). Contacts and
flights shorter than ``min_duration`` are merged away, so force-plate noise around the
threshold does not make events. The cycle a trial is normalized to depends on its task:

- ``walk`` / ``run``: a gait cycle, foot strike to the next foot strike of the same foot;
- ``jump``: the contact phase, first rise of the summed vertical force of all loads (landing)
  to its next fall (take-off).

Times in seconds, forces in newtons; "vertical" is ``up`` (OpenSim's ground y axis by default).
"""
from __future__ import annotations

from dataclasses import dataclass

import numpy as np

#: default vertical-force threshold (N) of a contact
DEFAULT_THRESHOLD = 20.0
#: contacts and flights shorter than this (s) are not events
DEFAULT_MIN_DURATION = 0.05


@dataclass(frozen=True)
class ContactEvents:
    """The events of one external load: ``foot_strike`` and ``toe_off`` times (s), sorted;
    ``side`` 'r', 'l' or '' from the body's name; ``in_contact_at_start`` whether the force is
    above the threshold at the first sample."""

    name: str
    body: str
    side: str
    foot_strike: tuple
    toe_off: tuple
    in_contact_at_start: bool

    def as_dict(self) -> dict:
        return {"body": self.body, "side": self.side, "foot_strike": list(self.foot_strike),
                "toe_off": list(self.toe_off), "in_contact_at_start": self.in_contact_at_start}


@dataclass(frozen=True)
class Cycle:
    """One cycle: ``kind`` 'gait' (strike to strike), 'contact' (landing to take-off) or
    'window' (no complete cycle in the window: the window itself); ``start``, ``end`` (s);
    ``toe_off`` (s) inside the cycle where known (gait), else None; ``side`` of the foot."""

    kind: str
    start: float
    end: float
    side: str = ""
    load: str = ""
    toe_off: float | None = None

    def as_dict(self) -> dict:
        return {"kind": self.kind, "start": self.start, "end": self.end, "side": self.side, "load": self.load,
                "toe_off": self.toe_off}


def _side(body: str) -> str:
    b = body.lower()
    return "r" if b.endswith("_r") else "l" if b.endswith("_l") else ""


def threshold_crossings(time, force, threshold: float = DEFAULT_THRESHOLD,
                        min_duration: float = DEFAULT_MIN_DURATION) -> tuple[np.ndarray, np.ndarray, bool]:
    """Rising and falling crossings of ``force`` (n,) through ``threshold`` at ``time`` (n,).

    Returns (rises, falls, above_at_start): times (s) interpolated linearly between the two
    samples around each crossing; contact or flight intervals shorter than ``min_duration``
    are removed (the crossings around them dropped)."""
    t = np.asarray(time, dtype=float)
    f = np.nan_to_num(np.asarray(force, dtype=float), nan=0.0)
    above = f > threshold
    k = np.flatnonzero(above[1:] != above[:-1])  # crossing between samples k and k+1
    with np.errstate(divide="ignore", invalid="ignore"):
        w = np.where(f[k + 1] != f[k], (threshold - f[k]) / (f[k + 1] - f[k]), 0.5)
    tc = t[k] + np.clip(w, 0.0, 1.0) * (t[k + 1] - t[k])
    rising = above[k + 1]
    # drop short intervals: repeatedly remove the shortest interval between consecutive crossings
    keep = np.ones(tc.size, dtype=bool)
    while True:
        idx = np.flatnonzero(keep)
        if idx.size < 2:
            break
        gaps = np.diff(tc[idx])
        j = int(np.argmin(gaps))
        if gaps[j] >= min_duration:
            break
        keep[idx[j]] = keep[idx[j + 1]] = False
    tc, rising = tc[keep], rising[keep]
    return tc[rising], tc[~rising], bool(above[0]) if above.size else False


def _vertical(force: np.ndarray, up) -> np.ndarray:
    up = np.asarray(up, dtype=float)
    return np.asarray(force, dtype=float) @ (up / np.linalg.norm(up))


def contact_events(external_loads, threshold: float = DEFAULT_THRESHOLD, min_duration: float = DEFAULT_MIN_DURATION,
                   up=(0.0, 1.0, 0.0)) -> list[ContactEvents]:
    """Foot strikes and toe offs of every load of an :class:`~biomech.io.external_loads.ExternalLoads`
    whose force is expressed in ground (loads in body frames have no fixed vertical)."""
    out = []
    for F in external_loads.forces:
        if F.force_expressed_in_body != "ground":
            continue
        rises, falls, start = threshold_crossings(external_loads.time, _vertical(F.force, up), threshold,
                                                  min_duration)
        out.append(ContactEvents(F.name, F.applied_to_body, _side(F.applied_to_body),
                                 tuple(float(x) for x in rises), tuple(float(x) for x in falls), start))
    return out


def gait_cycles(events: list[ContactEvents], t0: float, t1: float, side: str | None = None) -> list[Cycle]:
    """Every complete gait cycle (strike to next strike of the same load) inside [t0, t1].
    ``side`` ('r' or 'l') keeps only that side's loads."""
    cycles = []
    for e in events:
        if side and e.side != side:
            continue
        s = [x for x in e.foot_strike if t0 - 1e-9 <= x <= t1 + 1e-9]
        for a, b in zip(s[:-1], s[1:]):
            off = [x for x in e.toe_off if a < x < b]
            cycles.append(Cycle("gait", a, b, e.side, e.name, off[0] if off else None))
    return sorted(cycles, key=lambda c: (c.start, c.side))


def contact_phases(external_loads, t0: float, t1: float, threshold: float = DEFAULT_THRESHOLD,
                   min_duration: float = DEFAULT_MIN_DURATION, up=(0.0, 1.0, 0.0)) -> list[Cycle]:
    """Contact phases of the summed vertical force of all ground-expressed loads (landing to
    take-off) that lie completely inside [t0, t1]."""
    total = sum((_vertical(F.force, up) for F in external_loads.forces if F.force_expressed_in_body == "ground"),
                np.zeros(external_loads.time.size))
    rises, falls, _ = threshold_crossings(external_loads.time, total, threshold, min_duration)
    out = []
    for r in rises:
        after = falls[falls > r]
        if after.size and t0 - 1e-9 <= r and after[0] <= t1 + 1e-9:
            out.append(Cycle("contact", float(r), float(after[0]), "", "all"))
    return out


def task_cycles(task: str, external_loads, t0: float, t1: float, *, side: str | None = "r",
                threshold: float = DEFAULT_THRESHOLD, min_duration: float = DEFAULT_MIN_DURATION,
                up=(0.0, 1.0, 0.0)) -> tuple[list[ContactEvents], list[Cycle]]:
    """The events of every load and the cycles of the task inside [t0, t1].

    walk/run: the gait cycles of ``side`` (the other side's when ``side`` has none, then any
    load's); jump: the contact phases. With no complete cycle the window is the one cycle
    (kind 'window'). Without external loads: no events, the window."""
    if external_loads is None:
        return [], [Cycle("window", float(t0), float(t1))]
    events = contact_events(external_loads, threshold, min_duration, up)
    if task == "jump":
        cycles = contact_phases(external_loads, t0, t1, threshold, min_duration, up)
    else:
        cycles = []
        for s in ([side, {"r": "l", "l": "r"}.get(side or "", None), None] if side else [None]):
            cycles = gait_cycles(events, t0, t1, s)
            if cycles:
                break
    if not cycles:
        cycles = [Cycle("window", float(t0), float(t1))]
    return events, cycles

