"""Trial files and session manifests: strict keys with messages that name the problem, paths
relative to the file, settings precedence (defaults < subject < trial), and fingerprints that
change exactly when an input's content or a setting changes."""
from __future__ import annotations

import shutil

import pytest

from biomech.errors import DataError
from biomech.pipeline import fingerprint, load_session, load_trial_config, trial_config
from conftest import DATA

WALK = {"name": "w", "model": "lowerlimb43", "variant": "subject01",
        "coordinates": str(DATA / "gait2392/subject01_walk1_ik.mot"),
        "external_loads": str(DATA / "gait2392/subject01_walk1_grf.xml")}


@pytest.mark.parametrize("change, message", [
    ({"formulation": ["rigid"]}, "unknown key\\(s\\) formulation"),
    ({"tendon": ["rigid", "elastic"]}, "unknown formulation\\(s\\) elastic"),
    ({"lowpass": 0}, "lowpass: the cut-off frequency must be a finite number of Hz > 0"),
    ({"lowpass": float("nan")}, "lowpass: the cut-off frequency must be"),
    ({"lowpass": "6"}, "lowpass: expected a cut-off frequency in Hz"),
    ({"simbody_compat": "no"}, "simbody_compat: expected true or false"),
    ({"time_window": [2.0, 1.0]}, "time_window must be \\[t0, t1\\]"),
    ({"task": "swim"}, "task 'swim' is not one of"),
    ({"name": "../x"}, "cannot name a results folder"),
])
def test_bad_trial_settings_name_the_problem(change, message):
    with pytest.raises(DataError, match=message):
        trial_config(dict(WALK, **change))


def test_trial_file_paths_are_relative_to_the_file(tmp_path):
    d = tmp_path / "lab"
    d.mkdir()
    shutil.copy(DATA / "gait2392/subject01_walk1_ik.mot", d / "walk_ik.mot")
    (d / "walk.toml").write_text('model = "lowerlimb43"\ncoordinates = "walk_ik.mot"\nlowpass = false\n'
                                 'tendon = "rigid"\nreserves = 0\n')
    cfg = load_trial_config(d / "walk.toml", task="walk")
    assert cfg.name == "walk" and cfg.task == "walk" and cfg.coordinates == str(d / "walk_ik.mot")
    assert cfg.lowpass is None and cfg.tendon == ("rigid",) and cfg.reserves is None


def test_deprecated_manifest_keys_still_work_and_warn(tmp_path):
    """lowpass_hz (0: no filter, its old meaning) and formulations are the old names of lowpass and tendon."""
    with pytest.warns(DeprecationWarning, match="deprecated, use"):
        cfg = trial_config(dict(WALK, lowpass_hz=0, formulations=["rigid"]))
    assert cfg.lowpass is None and cfg.tendon == ("rigid",)
    with pytest.warns(DeprecationWarning):
        assert trial_config(dict(WALK, lowpass_hz=8.0)).lowpass == 8.0
    with pytest.raises(DataError, match="give lowpass only"):
        trial_config(dict(WALK, lowpass_hz=8.0, lowpass=6.0))


def test_fingerprint_follows_content_and_settings(tmp_path):
    mot = tmp_path / "walk_ik.mot"
    shutil.copy(DATA / "gait2392/subject01_walk1_ik.mot", mot)
    a = trial_config(dict(WALK, coordinates=str(mot)))
    assert fingerprint(a) == fingerprint(trial_config(dict(WALK, coordinates=str(mot))))
    assert fingerprint(a) != fingerprint(trial_config(dict(WALK, coordinates=str(mot), lowpass=8.0)))
    before = fingerprint(a)
    mot.write_text(mot.read_text().replace("\n0.5", "\n0.50000", 1) + "\n")  # same numbers, new bytes
    assert fingerprint(a) != before
    assert "model" in a.input_files() and "external_loads_data" in a.input_files()


def test_session_settings_precedence_and_invalid_entries(tmp_path):
    (tmp_path / "s.toml").write_text(f'''name = "lab"
results = "out"
[defaults]
lowpass = 8.0
tendon = ["rigid"]
[subjects.s01]
model = "lowerlimb43"
variant = "subject01"
mass = 70.0
lowpass = 7.0
[[trial]]
name = "a"
subject = "s01"
coordinates = "{WALK['coordinates']}"
[[trial]]
name = "b"
subject = "s01"
lowpass_hz = 5.0  # the deprecated name, mixed with the new one at other levels
coordinates = "{WALK['coordinates']}"
[[trial]]
name = "c"
subject = "nobody"
coordinates = "{WALK['coordinates']}"
[[trial]]
name = "d"
subject = "s01"
coordinates = "{WALK['coordinates']}"
speed = 3
''')
    s = load_session(tmp_path / "s.toml")
    assert s.name == "lab" and s.results == str(tmp_path / "out")
    a, b = s.trials
    assert (a.lowpass, b.lowpass) == (7.0, 5.0)
    assert a.mass == 70.0 and a.tendon == ("rigid",) and a.subject == "s01"
    assert [t.name for t in s.invalid] == ["c", "d"]
    assert "trial 'c': unknown subject 'nobody' (subjects: s01)" in s.invalid[0].message
    assert "unknown key(s) speed" in s.invalid[1].message
    assert s.names == ["a", "b", "c", "d"]
