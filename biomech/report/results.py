"""Saved results, read back: a trial folder (``summary.json`` plus the OpenSim files it lists)
and a session folder (``session_summary.json`` plus one folder per trial). Reports are built
from these alone, so they can be rebuilt without recomputing anything."""
from __future__ import annotations

import json
from pathlib import Path

import numpy as np

from biomech.errors import DataError
from biomech.io.storage import read_storage

SUMMARY_FILE = "summary.json"
SESSION_FILE = "session_summary.json"


def _read_json(path: Path, what: str) -> dict:
    try:
        return json.loads(Path(path).read_text())
    except FileNotFoundError:
        raise DataError(f"{path}: no such file ({what})") from None
    except ValueError as exc:
        raise DataError(f"{path}: not valid JSON ({what}): {exc}") from None


class TrialResults:
    """One trial's saved results. ``summary`` is the dict of ``summary.json``; tables are read
    from the folder on first use (:class:`biomech.io.storage.Table`)."""

    def __init__(self, folder, summary: dict | None = None):
        self.folder = Path(folder)
        self.summary = summary if summary is not None else _read_json(self.folder / SUMMARY_FILE, "trial summary")
        self._tables: dict = {}

    # ------------------------------------------------------------------ identity
    @property
    def name(self) -> str:
        return self.summary.get("name", self.folder.name)

    @property
    def task(self) -> str:
        return self.summary.get("task", "other")

    @property
    def status(self) -> str:
        return self.summary.get("status", "unknown")

    @property
    def settings(self) -> dict:
        return self.summary.get("settings", {})

    @property
    def mass(self) -> float:
        return float(self.summary.get("model", {}).get("mass_kg") or 1.0)

    @property
    def cycles(self) -> list[dict]:
        return list(self.summary.get("cycles", []))

    @property
    def side(self) -> str:
        """The side whose muscles and coordinates the report shows: the gait cycle's foot,
        else the configured side."""
        for c in self.cycles:
            if c.get("side"):
                return c["side"]
        return self.settings.get("cycle_side", "r")

    @property
    def formulations(self) -> list[str]:
        """Formulations whose results were written (in the order they ran)."""
        return list(self.summary.get("files", {}).get("static_optimization", {}))

    @property
    def muscles(self) -> dict:
        m = self.summary.get("muscles", {})
        return {k: (np.asarray(v, float) if k != "names" else list(v)) for k, v in m.items()}

    # ------------------------------------------------------------------ tables
    def table(self, *keys):
        """The table listed under ``files[key0][key1]...`` of the summary, or None when it is not
        listed; DataError when it is listed but missing from the folder."""
        node = self.summary.get("files", {})
        for k in keys:
            if not isinstance(node, dict) or k not in node:
                return None
            node = node[k]
        if not isinstance(node, str):
            return None
        if node not in self._tables:
            path = self.folder / node
            if not path.is_file():
                raise DataError(f"{path}: listed in {self.folder / SUMMARY_FILE} but missing")
            self._tables[node] = read_storage(path)
        return self._tables[node]

    def so(self, form: str, quantity: str):
        """A static optimization table of formulation ``form``: 'activation', 'force', 'status',
        'excitation' or a fiber state ('fiber_length', 'normalized_fiber_length',
        'fiber_velocity', 'active_fiber_force', 'passive_fiber_force', 'tendon_force')."""
        return self.table("static_optimization", form, quantity)

    def muscle_columns(self, table) -> np.ndarray:
        """(n, nm) the muscles' columns of a static optimization table, in ``muscles['names']`` order."""
        return table.columns(self.muscles["names"])


def load_results(path) -> TrialResults:
    """A trial's results from its folder (or its ``summary.json``)."""
    p = Path(path)
    return TrialResults(p.parent if p.name == SUMMARY_FILE else p)


def is_session(path) -> bool:
    p = Path(path)
    return (p / SESSION_FILE).is_file() or p.name == SESSION_FILE


def load_session_results(path) -> tuple[dict, list[TrialResults]]:
    """A session folder's ``session_summary.json`` and the results of its trials that produced
    results (failed trials are in the summary's records only)."""
    p = Path(path)
    folder = p.parent if p.name == SESSION_FILE else p
    session = _read_json(folder / SESSION_FILE, "session summary")
    trials = []
    for rec in session.get("trials", []):
        sub = folder / rec.get("folder", rec["name"])
        if rec.get("status") in ("ok", "partial", "skipped") and (sub / SUMMARY_FILE).is_file():
            trials.append(TrialResults(sub))
    return session, trials
