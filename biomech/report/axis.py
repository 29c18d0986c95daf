"""The horizontal axis of a trial's curves, by task:

- walk / run: every gait cycle of each foot, 0-100 % from foot strike to the next foot strike of
  the same foot (toe off marked per side);
- jump: the contact phase on time from contact (s), with the lowest pelvis height (end of landing,
  start of propulsion) and take-off marked; both sides on the same contact;
- any other task: time (s) over the analysed window, no normalisation.
"""
from __future__ import annotations

import numpy as np

from biomech.report.cycles import N_CYCLE, normalize_to_cycle

#: samples of a time axis (jumps, other tasks)
N_TIME = 201


class CurveAxis:
    """Where each side's curves lie in time and how they are sampled.

    ``mode`` 'cycle', 'contact' or 'time'; ``windows[side]`` the list of (start, end) s of that
    side's curves; ``x`` None (0-100 % of the cycle) or the (n,) abscissa in s; ``xlabel``."""

    def __init__(self, results):
        s = results.summary
        task = results.task
        self.mode, self.windows, self.toe_offs, self.vlines = "time", {}, {}, []
        by_side = s.get("cycles_by_side")
        if task in ("walk", "run"):
            if by_side is None:  # results written before cycles_by_side: the summary's cycles
                by_side = {}
                for c in results.cycles:
                    if c["kind"] == "gait":
                        by_side.setdefault(c.get("side", ""), []).append(c)
            by_side = {k: v for k, v in by_side.items() if v}
            if by_side:
                self.mode = "cycle"
                self.windows = {k: [(c["start"], c["end"]) for c in v] for k, v in by_side.items()}
                self.toe_offs = {k: [100.0 * (c["toe_off"] - c["start"]) / (c["end"] - c["start"]) for c in v
                                     if c.get("toe_off") is not None] for k, v in by_side.items()}
        phases = s.get("phases") or []
        if task == "jump" and phases:
            self.mode = "contact"
            p = phases[0]
            self.contact = p["contact"]
            self.duration = p["take_off"] - p["contact"]
            self.windows = {k: [(p["contact"], p["take_off"])] for k in ("l", "r")}
            self.vlines = [(p["lowest"] - p["contact"], "lowest pelvis: landing | propulsion", "#555555"),
                           (self.duration, "take-off", "#000000")]
        if self.mode == "time":
            t0, t1 = s.get("window", [0.0, 1.0])
            self.windows = {k: [(t0, t1)] for k in ("l", "r")}
            self.t0, self.t1 = t0, t1

    @property
    def n(self) -> int:
        return N_CYCLE if self.mode == "cycle" else N_TIME

    @property
    def x(self):
        if self.mode == "cycle":
            return None
        if self.mode == "contact":
            return np.linspace(0.0, self.duration, N_TIME)
        return np.linspace(self.t0, self.t1, N_TIME)

    @property
    def xlabel(self) -> str:
        return {"cycle": "gait cycle [%]", "contact": "time from contact [s]", "time": "time [s]"}[self.mode]

    @property
    def sides(self) -> list[str]:
        return [s for s in ("l", "r") if self.windows.get(s)]

    def toe_off(self, side: str):
        v = self.toe_offs.get(side)
        return float(np.mean(v)) if v else None

    def curves(self, time, values, side: str) -> np.ndarray:
        """(k, n) the series ``values`` (n_frames,) at ``time`` over each of ``side``'s windows."""
        out = [normalize_to_cycle(time, values, a, b, self.n) for a, b in self.windows.get(side, [])]
        return np.stack(out) if out else np.empty((0, self.n))

    def describe(self) -> str:
        if self.mode == "cycle":
            parts = [f"{len(w)} {'left' if s == 'l' else 'right'} cycle(s) "
                     + ", ".join(f"{a:.3f}–{b:.3f} s" for a, b in w) for s, w in self.windows.items()]
            return "Gait cycles, foot strike to foot strike: " + "; ".join(parts) + "."
        if self.mode == "contact":
            return (f"Contact phase from {self.contact:.3f} s (landing) to take-off {self.duration:.3f} s later, "
                    "on time from contact (no cycle normalisation).")
        return f"No task cycles: curves over time, {self.t0:.3f}–{self.t1:.3f} s."
