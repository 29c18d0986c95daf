"""The bundled lab trials of ``data/manifest.toml`` as :class:`biomech.pipeline.TrialConfig`
objects (the examples and their tests start from these)."""
from __future__ import annotations

from pathlib import Path

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    import tomli as tomllib

from biomech.pipeline import trial_config

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data"
#: OpenSim 4.6 outputs for the bundled trials (tests/reference/data/README.md says how they were made)
REFERENCE = ROOT / "tests" / "reference" / "data"
RESULTS = ROOT / "results"


def manifest_trials() -> dict:
    """name -> the manifest's entry of every bundled trial."""
    with open(DATA / "manifest.toml", "rb") as fh:
        return {t["name"]: t for t in tomllib.load(fh)["trial"]}


def bundled_trial(name: str, **settings):
    """The bundled trial ``name`` (walk, run, dropjump1, dropjump2) with its model, files, window,
    filter and OpenSim's inverse dynamics as the reference; ``settings`` (any key of
    biomech.pipeline.config.TRIAL_KEYS) override or add to them."""
    t = manifest_trials()[name]
    values = {"name": name, "task": t["task"], "model": t["model"], "coordinates": t["coordinates"],
              "external_loads": t["external_loads"], "time_window": t["time_window"],
              "lowpass": t["lowpass"], "simbody_compat": t["simbody_compat"],
              "reference_id": str(REFERENCE / t["reference_id"])}
    if "subject" in t:
        values["variant"] = t["subject"]
    values.update(settings)
    return trial_config(values, base=DATA)
