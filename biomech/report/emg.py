"""EMG in the trial report, when the trial's results folder holds the EMG files:

- ``<trial>_emg_envelopes.sto``: time + one column per channel, normalised envelopes (0-1);
- ``<trial>_emg_map.json``: ``{"channel": ["muscle_name", ...]}``;
- ``<trial>_emg_onoff.sto`` (optional): 1 where a channel is on, 0 where off.

Each channel's envelope over the cycles of its side (the side of its mapped muscles) is drawn
beside the activations of its mapped muscles (mean over the cycles, one line per formulation),
with its on/off bars (on where the channel is on in more than half of the cycles)."""
from __future__ import annotations

import json

import numpy as np

from biomech.report.figures import color


def emg_files(results) -> dict:
    f = results.folder
    n = results.name
    out = {"envelopes": f / f"{n}_emg_envelopes.sto", "map": f / f"{n}_emg_map.json",
           "onoff": f / f"{n}_emg_onoff.sto"}
    return {k: p for k, p in out.items() if p.is_file()}


def _side(muscles: list[str]) -> str:
    sides = {m[-1] for m in muscles if m[-2:] in ("_r", "_l")}
    return sides.pop() if len(sides) == 1 else ""


def emg_panels(results, axis) -> list[dict]:
    """One panel per mapped channel (see the module docstring); [] without EMG files."""
    from biomech.io.storage import read_storage  # EMG files are optional: read only when present

    files = emg_files(results)
    if "envelopes" not in files or "map" not in files:
        return []
    env = read_storage(files["envelopes"])
    mapping = json.loads(files["map"].read_text())
    onoff = read_storage(files["onoff"]) if "onoff" in files else None
    names = results.muscles.get("names", [])
    acts = {f: results.so(f, "activation") for f in results.formulations}
    panels = []
    for ch, muscles in mapping.items():
        if ch not in env.labels:
            continue
        muscles = [m for m in muscles if m in names]
        side = _side(muscles) or (axis.sides[0] if axis.sides else "r")
        if side not in axis.sides:
            continue
        x = axis.x if axis.x is not None else np.linspace(0, 100, axis.n)
        extra, bars = [], []
        for i, (form, tab) in enumerate(acts.items()):
            if tab is None or not muscles:
                continue
            a = np.mean([np.nanmean(axis.curves(tab.time, tab.column(m), side), axis=0) for m in muscles], axis=0)
            extra.append({"x": x, "y": a, "color": color(form, i), "style": "-", "lw": 1.4,
                          "label": f"activation, {form}"})
        if onoff is not None and ch in onoff.labels:
            on = np.nanmean(axis.curves(onoff.time, onoff.column(ch), side), axis=0) > 0.5
            edges = np.flatnonzero(np.diff(np.r_[0, on.astype(int), 0]))
            for a, b in zip(edges[::2], edges[1::2]):
                bars.append({"x0": x[a], "x1": x[b - 1], "y": 0.97, "color": "#444444", "label": "EMG on"})
        panels.append({"key": f"emg_{ch}", "title": f"{ch} → {', '.join(muscles) or 'unmapped'}",
                       "ylabel": "envelope, activation [0-1]", "zero_line": False,
                       "sides": {side: {"curves": axis.curves(env.time, env.column(ch), side),
                                        "toe_off": axis.toe_off(side), "label": f"EMG envelope, {side}"}},
                       "extra": extra, "bars": bars})
    return panels
