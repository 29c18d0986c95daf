"""Helpers shared by make_rra.py and make_cmc.py (OpenSim environment only).

A tool runs in a scratch directory holding copies of the shipped gait2392 files (setup, tasks,
actuators, control constraints, model, external loads, kinematics), so that its relative paths
resolve and nothing is written into data/. The raw results stay in the scratch directory
(``--keep DIR`` re-reads them without rerunning); what the tests need is written, subsampled, to
tests/reference/data/.
"""
from __future__ import annotations

import shutil
from pathlib import Path

import numpy as np

REPO = Path(__file__).resolve().parents[2]
GAIT = REPO / "data" / "gait2392"
OUT = Path(__file__).resolve().parent / "data"
GRID_DT = 0.01


def stage(files: list[str], work: Path, extra: dict[str, Path] | None = None) -> Path:
    """Copy ``files`` of data/gait2392/ into ``work`` (and ``extra`` {relative target: source})."""
    work.mkdir(parents=True, exist_ok=True)
    for name in files:
        shutil.copy(GAIT / name, work / name)
    for rel, src in (extra or {}).items():
        (work / rel).parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(src, work / rel)
    return work


def read_sto(path: Path) -> tuple[list[str], np.ndarray, dict[str, str]]:
    """Read an OpenSim .sto/.mot (header up to ``endheader``): labels (without time), rows, header."""
    lines = Path(path).read_text().splitlines()
    header: dict[str, str] = {}
    k = 0
    while lines[k].strip().lower() != "endheader":
        if "=" in lines[k]:
            key, val = lines[k].split("=", 1)
            header[key.strip()] = val.strip()
        k += 1
    labels = lines[k + 1].split("\t")
    rows = np.array([[float(x) for x in ln.split()] for ln in lines[k + 2:] if ln.strip()])
    return [lab.strip() for lab in labels[1:]], rows, header


def on_grid(time: np.ndarray, values: np.ndarray, t0: float, t1: float, dt: float = GRID_DT):
    """Linear interpolation of rows (time ascending, duplicates dropped) onto [t0, t1] every dt."""
    t, idx = np.unique(time, return_index=True)
    grid = np.round(np.arange(t0, t1 + 1e-9, dt), 10)
    grid = grid[(grid >= t[0] - 1e-12) & (grid <= t[-1] + 1e-12)]
    vals = values[idx]
    return grid, np.column_stack([np.interp(grid, t, vals[:, j]) for j in range(vals.shape[1])])
