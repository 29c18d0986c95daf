"""The sample lab trials of data/manifest.toml: every file is there and documented in
data/README.md, and every trial runs through inverse dynamics on its model — in this checkout and
from a fresh, non-editable install of the package — reproducing OpenSim 4.6's InverseDynamicsTool
(tests/reference/make_inverse_dynamics.py)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap
import warnings

import numpy as np
import pytest

import biomech as bm
from biomech.io.storage import read_storage
from conftest import DATA, REF, ROOT

try:
    import tomllib
except ModuleNotFoundError:  # Python 3.10
    tomllib = pytest.importorskip("tomli")

MANIFEST = DATA / "manifest.toml"
FILE_KEYS = ("model_file", "coordinates", "markers", "static_markers", "grf", "external_loads")
REQUIRED = ("name", "task", "model", "model_file", "coordinates", "markers", "grf", "external_loads", "time_window",
            "lowpass")
ID_TOL = 1e-6  # N m / N, RMS against OpenSim (as tests/test_inverse_dynamics_opensim.py)


def trials():
    with open(MANIFEST, "rb") as fh:
        man = tomllib.load(fh)
    assert man["schema_version"] == 1
    return man["trial"]


def load_trial_model(t, muscles=False):
    if t["model"].endswith(".osim"):
        return bm.load_model(DATA / t["model"], muscles=muscles)
    return bm.load_model(t["model"], variant=t.get("subject"), muscles=muscles)


def test_manifest_names_every_task_and_existing_files():
    ts = trials()
    assert {t["task"] for t in ts} == {"walk", "run", "jump"}
    assert len({t["name"] for t in ts}) == len(ts)
    for t in ts:
        missing = [k for k in REQUIRED if k not in t]
        assert not missing, (t["name"], missing)
        for key in FILE_KEYS:
            if key in t:
                assert (DATA / t[key]).is_file(), (t["name"], key, t[key])
        assert (REF / t["reference_id"]).is_file()
        lo, hi = t["time_window"]
        assert lo < hi


def test_every_data_file_is_documented_in_the_readme():
    readme = (DATA / "README.md").read_text()
    for t in trials():
        for key in FILE_KEYS:
            if key in t:
                assert os.path.basename(t[key]) in readme, (t["name"], t[key])
        section = readme[readme.index(f"trial `{t['name']}`"):]
        for word in ("Source", "Licence", "Rates", "Units"):
            assert word in section.split("\n### ")[0], (t["name"], word)


@pytest.mark.parametrize("trial", [t["name"] for t in trials()])
def test_trial_runs_through_inverse_dynamics(trial):
    t = next(x for x in trials() if x["name"] == trial)
    model = load_trial_model(t)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # the Hamner GRF header miscounts its rows (documented)
        res = bm.inverse_dynamics(model, DATA / t["coordinates"], DATA / t["external_loads"], t0=t["time_window"][0],
                                  t1=t["time_window"][1], lowpass=t["lowpass"], simbody_compat=t["simbody_compat"])
    assert np.all(np.isfinite(res.tau)) and res.tau.shape[1] == model.nq
    ref = read_storage(REF / t["reference_id"])
    assert res.time.size == ref.time.size
    worst = max(np.sqrt(np.mean((ref.column(lab) - res.tau[:, i]) ** 2)) for i, lab in enumerate(res.labels))
    s = res.residual_summary()
    print(f"{trial}: {res.time.size} frames, RMS vs OpenSim {worst:.1e}, residual force peak "
          f"{s['force_peak_pct_bw']:.0f}% BW")
    assert worst < ID_TOL


INSTALLED_CHECK = textwrap.dedent("""
    import json, sys, tomllib, warnings
    from pathlib import Path
    import numpy as np
    import biomech as bm
    from biomech.io.storage import read_storage
    data, ref = Path(sys.argv[1]), Path(sys.argv[2])
    out = {"biomech": bm.__file__, "models": {}, "trials": {}}
    for name in ("lowerlimb43", "lowerlimb43-2d"):
        for subject in (None, "subject01"):
            m = bm.load_model(name, subject=subject)
            out["models"][f"{name}/{subject}"] = [m.source, m.nq, m.nm]
    for t in tomllib.loads((data / "manifest.toml").read_text())["trial"]:
        m = (bm.load_model(data / t["model"], muscles=False) if t["model"].endswith(".osim")
             else bm.load_model(t["model"], variant=t.get("subject")))
        with warnings.catch_warnings():
            warnings.simplefilter("ignore")
            r = bm.inverse_dynamics(m, data / t["coordinates"], data / t["external_loads"], t0=t["time_window"][0],
                                    t1=t["time_window"][1], lowpass=t["lowpass"], simbody_compat=t["simbody_compat"])
        s = read_storage(ref / t["reference_id"])
        out["trials"][t["name"]] = max(float(np.sqrt(np.mean((s.column(l) - r.tau[:, i]) ** 2)))
                                       for i, l in enumerate(r.labels))
    print(json.dumps(out))
""")


@pytest.mark.skipif(sys.version_info < (3, 11), reason="the check script reads the manifest with tomllib")
def test_fresh_install_loads_bundled_models_and_runs_every_trial(tmp_path):
    """Build and install the package (pip, non-editable, into a folder of its own), then, from
    outside the checkout, load the bundled models by name and run every sample trial. A few
    seconds: pip builds the wheel."""
    src, site = tmp_path / "src", tmp_path / "site"
    src.mkdir()
    for name in ("pyproject.toml", "README.md"):
        shutil.copy(ROOT / name, src / name)
    shutil.copytree(ROOT / "biomech", src / "biomech", ignore=shutil.ignore_patterns("__pycache__", "*.pyc"))
    pip = subprocess.run([sys.executable, "-m", "pip", "install", "--no-deps", "--quiet", "--target", str(site),
                          str(src)], capture_output=True, text=True, timeout=300)
    assert pip.returncode == 0, pip.stdout + pip.stderr
    assert (site / "biomech" / "models" / "lowerlimb43" / "subject01" / "lowerlimb43.urdf").is_file()
    env = {k: v for k, v in os.environ.items() if k != "PYTHONPATH"}
    env["PYTHONPATH"] = str(site)
    run = subprocess.run([sys.executable, "-c", INSTALLED_CHECK, str(DATA), str(REF)], cwd=tmp_path, env=env,
                         capture_output=True, text=True, timeout=300)
    assert run.returncode == 0, run.stderr
    out = json.loads(run.stdout.strip().splitlines()[-1])
    assert out["biomech"].startswith(str(site)), out["biomech"]
    for key, (source, nq, nm) in out["models"].items():
        assert source.startswith(str(site)) and nm == 92 and nq == (10 if "2d" in key else 23), key
    print("installed package, RMS vs OpenSim:", {k: f"{v:.1e}" for k, v in out["trials"].items()})
    assert set(out["trials"]) == {t["name"] for t in trials()}
    assert max(out["trials"].values()) < ID_TOL
