"""A lab session in batch: the bundled trials of examples/bundled_session.toml on a local
process pool (or a Dask cluster), resumable, with one error record per bad trial.

``python examples/batch_session.py`` runs the session; run it twice and the second run skips
every trial. ``--broken`` adds two bad trials (a missing file, a coordinate file from another
model); ``--scheduler tcp://host:8786`` runs on a Dask cluster."""
from __future__ import annotations

import argparse
import dataclasses
from pathlib import Path

from bundled import DATA, RESULTS

from biomech.pipeline import load_session, run_batch, trial_config

SESSION = Path(__file__).resolve().parent / "bundled_session.toml"
#: a short window inside each trial's (for quick runs and the tests)
SHORT = {"walk": (0.6, 0.9), "run": (1.1, 1.4), "dropjump1": (1.45, 1.75), "dropjump2": (1.25, 1.55)}


def broken_trials() -> list:
    """Two trials that cannot be analysed: a coordinates file that does not exist, and the
    drop jump's LaiArnold coordinates given to the walking subject's lowerlimb43 model."""
    common = {"model": "lowerlimb43", "variant": "subject01", "task": "walk", "tendon": ["rigid"]}
    return [trial_config(dict(common, name="broken_missing_file", coordinates=str(DATA / "gait2392/walk2_ik.mot"))),
            trial_config(dict(common, name="broken_other_model", coordinates=str(DATA / "opencap-dropjump/DJ1_ik.mot"),
                              external_loads=str(DATA / "opencap-dropjump/DJ1_external_loads.xml"),
                              time_window=[1.45, 1.75]))]


def session(short: bool = False, broken: bool = False, repeat: int = 1):
    """The bundled session; ``short``: short windows, rigid (+ fully-activated for walking);
    ``broken``: with the two bad trials; ``repeat``: every trial ``repeat`` times (``<name>_<k>``)."""
    s = load_session(SESSION)
    trials = list(s.trials)
    if short:
        trials = [dataclasses.replace(t, time_window=SHORT[t.name], muscle_analysis=False,
                                      tendon=("rigid", "fully-activated") if t.task == "walk" else ("rigid",))
                  for t in trials]
    if repeat > 1:
        trials = [dataclasses.replace(t, name=f"{t.name}_{k}") for k in range(repeat) for t in trials]
    if broken:
        trials += broken_trials()
    return dataclasses.replace(s, trials=tuple(trials))


def run(out=RESULTS / "examples" / "bundled_session", workers: int | None = 2, scheduler=None, short: bool = False,
        broken: bool = False, repeat: int = 1, report: bool = True, progress=True, force: bool = False):
    result = run_batch(session(short, broken, repeat), out, workers=workers, scheduler=scheduler, report=report,
                       progress=progress, force=force)
    print(result.table())
    print(f"{len(result.failed)} of {len(result.records)} trials failed; {result.wall_s:.1f} s; results in {out}")
    return result


def main(argv=None):
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=RESULTS / "examples" / "bundled_session")
    ap.add_argument("--workers", type=int, default=2)
    ap.add_argument("--scheduler")
    ap.add_argument("--short", action="store_true")
    ap.add_argument("--broken", action="store_true")
    a = ap.parse_args(argv)
    return run(a.out, a.workers, a.scheduler, a.short, a.broken).exit_code


if __name__ == "__main__":
    raise SystemExit(main())
