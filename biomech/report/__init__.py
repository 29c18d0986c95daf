"""Reports built from saved results only (a report can be rebuilt without recomputing):
one self-contained HTML file per trial (:func:`trial_report`) or per session
(:func:`session_report`); :func:`build_report` picks one from the folders it is given.

This layer reads results folders (:mod:`biomech.report.results`) with :mod:`biomech.io` and
draws with matplotlib; it imports nothing from :mod:`biomech.pipeline`, which calls it.
"""
from __future__ import annotations

import os
from pathlib import Path

from biomech.errors import DataError
from biomech.report.results import TrialResults, load_results, load_session_results
from biomech.report.session import session_report
from biomech.report.trial import trial_report
from biomech.report.results import is_session


def build_report(paths, out, *, references: dict | None = None, normative=None, progress=None):
    """The report of saved results: one trial folder gives a trial report, a session folder or
    several trial folders a session report. Returns the path written."""
    paths = [Path(p) for p in ([paths] if isinstance(paths, (str, Path)) else paths)]
    single = len(paths) == 1 and not is_session(paths[0])
    out = report_path(out, "report.html" if single else "session_report.html")
    if single:
        return trial_report(paths[0], out, references=references, normative=normative, progress=progress)
    return session_report(paths, out)


def report_path(out, default_name: str):
    """Where a report given ``--out out`` goes: ``out`` itself, or ``out/<default_name>`` when
    ``out`` names a folder (an existing one, or a path ending in '/'); the folder is created
    (DataError with the reason when it cannot be)."""
    text = str(out)
    out = Path(out)
    if text.endswith(("/", os.sep)) or out.is_dir():
        out = out / default_name
    try:
        out.parent.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise DataError(f"{out.parent}: cannot create the folder for the report ({exc.strerror or exc})") from None
    return out


__all__ = ["TrialResults", "load_results", "load_session_results", "trial_report", "session_report", "build_report"]
