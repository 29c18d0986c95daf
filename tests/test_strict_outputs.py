"""Results are never half-written, never mixed, never overwritten by a second writer (issue
#19): atomic writes with injected failures (an exception in the writer, ``ulimit -f`` in a
subprocess), the results-folder lock, staged analyze reruns, and the session manifest's
strictness (names, duplicates, types, fingerprint)."""
from __future__ import annotations

import json
import os
import shutil
import subprocess
import sys
import textwrap

import numpy as np
import pytest

from biomech.errors import BiomechError, DataError
from biomech.io.atomic import atomic_path, atomic_write
from biomech.io.storage import read_storage, write_storage
from biomech.pipeline.folder import LOCK_FILE, RUN_MANIFEST, folder_lock, make_folder
from conftest import DATA, ROOT

WALK = DATA / "gait2392/subject01_walk1_ik.mot"
GRF = DATA / "gait2392/subject01_walk1_grf.xml"
GRF_MOT = DATA / "gait2392/subject01_walk1_grf.mot"
OSIM = DATA / "gait2392/subject01_simbody.osim"
PY = sys.executable
ENV = {**os.environ, "PYTHONPATH": str(ROOT)}


def _listing(folder):
    return sorted(p.name for p in folder.iterdir())


# ---------------------------------------------------------------- atomic writes

def _write_storage(p):
    write_storage(p, np.arange(3.0), ["a"], np.ones((3, 1)))


def _write_trc(p):
    from biomech.io.trc import write_trc
    write_trc(p, np.arange(3.0) / 100, ["m"], np.ones((3, 1, 3)))


def _write_loads(p):
    from biomech.io.external_loads import write_external_loads
    write_external_loads(p, [{"name": "f", "applied_to_body": "calcn_r", "force_identifier": "f_v"}], "grf.mot")


def _write_json(p):
    from biomech.pipeline.analyze import write_json
    write_json(p, {"a": 1.0})


def _write_html(p):
    from biomech.report.html import HtmlDocument
    HtmlDocument("t").write(p)


def _write_osim(p):
    from biomech.io.osim_write import OsimDocument
    OsimDocument.read(OSIM).write(p)


def _write_session(p):
    from biomech.pipeline.session import make_session, write_session
    write_session(make_session("s", [{"name": "t", "model": str(OSIM), "coordinates": str(WALK)}]), p)


WRITERS = {"storage.sto": _write_storage, "markers.trc": _write_trc, "loads.xml": _write_loads,
           "summary.json": _write_json, "report.html": _write_html, "model.osim": _write_osim,
           "session.toml": _write_session}


@pytest.mark.parametrize("fname", list(WRITERS))
def test_a_failed_write_leaves_the_previous_file(tmp_path, monkeypatch, fname):
    """The writer's final rename fails (as a full disk would fail the write): the previous
    complete file is still there, byte for byte, and no temporary file is left."""
    p = tmp_path / fname
    p.write_text("previous complete content\n")
    real = os.replace

    def full_disk(src, dst):
        raise OSError(28, "No space left on device")

    monkeypatch.setattr(os, "replace", full_disk)
    with pytest.raises(BiomechError, match=rf"{fname}: cannot be written \(No space left on device\)"):
        WRITERS[fname](p)
    monkeypatch.setattr(os, "replace", real)
    assert p.read_text() == "previous complete content\n"
    assert _listing(tmp_path) == [fname]


@pytest.mark.parametrize("fname", list(WRITERS))
def test_every_writer_writes_a_complete_file(tmp_path, fname):
    p = tmp_path / fname
    WRITERS[fname](p)
    assert p.stat().st_size > 0 and _listing(tmp_path) == [fname]


def test_an_exception_inside_the_writer_leaves_no_file(tmp_path):
    p = tmp_path / "x.sto"
    with pytest.raises(RuntimeError):
        with atomic_path(p) as tmp:
            tmp.write_text("half")
            raise RuntimeError("writer crashed")
    assert not p.exists() and _listing(tmp_path) == []


@pytest.mark.parametrize("signal_ignored", [True, False])
def test_ulimit_fsize_leaves_the_previous_file(tmp_path, signal_ignored):
    """A subprocess under RLIMIT_FSIZE (``ulimit -f``) writes a storage file bigger than the
    limit over a complete one: with SIGXFSZ ignored the write fails with a DataError, with
    the default action the process is killed mid-write; either way the previous file is
    intact and nothing partial sits under its name."""
    p = tmp_path / "big.sto"
    write_storage(p, np.arange(5.0), ["a"], np.ones((5, 1)))
    before = p.read_bytes()
    code = textwrap.dedent(f"""
        import resource, signal, sys
        import numpy as np
        from biomech.io.storage import write_storage
        signal.signal(signal.SIGXFSZ, signal.{'SIG_IGN' if signal_ignored else 'SIG_DFL'})  # Python ignores it
        resource.setrlimit(resource.RLIMIT_FSIZE, (20000, 20000))
        try:
            write_storage({str(p)!r}, np.arange(20000.0), ["a", "b"], np.ones((20000, 2)))
        except Exception as exc:
            print(type(exc).__name__, exc)
            sys.exit(2)
    """)
    r = subprocess.run([PY, "-c", code], capture_output=True, text=True, env=ENV, timeout=120)
    if signal_ignored:
        assert r.returncode == 2 and r.stdout.startswith("DataError") and "big.sto: cannot be written" in r.stdout
        assert _listing(tmp_path) == ["big.sto"]
    else:
        assert r.returncode < 0  # killed by SIGXFSZ
        assert all(n == "big.sto" or (n.startswith(".big.sto.") and n.endswith(".tmp")) for n in _listing(tmp_path))
    assert p.read_bytes() == before
    assert read_storage(p).data.shape == (5, 1)


def test_atomic_write_of_bytes_and_text(tmp_path):
    atomic_write(tmp_path / "a.bin", b"\x00\x01")
    atomic_write(tmp_path / "b.txt", "é\n")
    assert (tmp_path / "a.bin").read_bytes() == b"\x00\x01" and (tmp_path / "b.txt").read_text("utf-8") == "é\n"


# ---------------------------------------------------------------- the results-folder lock

def test_a_second_writer_gets_a_clear_error(tmp_path):
    with folder_lock(tmp_path / "res"):
        with pytest.raises(DataError, match=rf"res: this results folder is in use by another biomech run "
                                            rf"\(pid {os.getpid()} since .*\); wait"):
            with folder_lock(tmp_path / "res"):
                pass
    with folder_lock(tmp_path / "res"):  # released: free again
        pass


def test_the_lock_holds_across_processes_and_dies_with_its_holder(tmp_path):
    from biomech.pipeline.batch import run_batch
    from biomech.pipeline.session import make_session

    res = tmp_path / "res"
    holder = subprocess.Popen([PY, "-c", textwrap.dedent(f"""
        import sys, time
        from biomech.pipeline.folder import folder_lock
        with folder_lock({str(res)!r}):
            print("locked", flush=True)
            time.sleep(60)
    """)], stdout=subprocess.PIPE, text=True, env=ENV)
    try:
        assert holder.stdout.readline().strip() == "locked"
        session = make_session("s", [{"name": "t", "model": str(OSIM), "coordinates": str(WALK)}])
        with pytest.raises(DataError, match=rf"in use by another biomech run \(pid {holder.pid} "):
            run_batch(session, res, workers=0, report=False, progress=False)
    finally:
        holder.kill()
        holder.wait()
    with folder_lock(res):  # the killed holder's lock went with it
        pass


def test_an_out_folder_that_cannot_be_created_is_a_message(tmp_path):
    (tmp_path / "file").write_text("x")
    with pytest.raises(DataError, match=r"file/sub: cannot create the results folder"):
        make_folder(tmp_path / "file" / "sub")
    with pytest.raises(DataError, match=r"file: cannot create the results folder: a file of that name exists"):
        make_folder(tmp_path / "file")


# ---------------------------------------------------------------- analyze reruns: never mixed, never lost

def _config(**kw):
    from biomech.pipeline.config import trial_config
    values = {"name": "walk", "model": str(OSIM), "coordinates": str(WALK), "external_loads": str(GRF),
              "time_window": [0.6, 0.66], "tendon": ["rigid"], "reserves": 100.0, **kw}
    return trial_config(values)


@pytest.fixture(scope="module")
def analysed(tmp_path_factory):
    from biomech.pipeline.analyze import analyze_trial
    out = tmp_path_factory.mktemp("trial") / "walk"
    analyze_trial(_config(), out, report=False)
    return out


def test_a_failed_rerun_keeps_the_previous_summary(analysed, tmp_path):
    from biomech.pipeline.analyze import analyze_trial
    out = tmp_path / "walk"
    shutil.copytree(analysed, out)
    before = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != LOCK_FILE}
    bad = _config(external_loads=str(tmp_path / "missing.xml"))
    with pytest.raises(DataError, match="external_loads file .*missing.xml does not exist"):
        analyze_trial(bad, out, report=False)
    after = {p.name: p.read_bytes() for p in out.iterdir() if p.is_file() and p.name != LOCK_FILE}
    assert after == before and "summary.json" in after
    assert not [p for p in out.iterdir() if p.is_dir()]  # no staging folder left


def test_a_rerun_with_other_settings_removes_the_old_runs_files(analysed, tmp_path):
    from biomech.pipeline.analyze import analyze_trial
    out = tmp_path / "walk"
    shutil.copytree(analysed, out)
    old = set(_listing(out))
    assert any("MuscleAnalysis_Length" in n for n in old)
    (out / "my_notes.txt").write_text("not biomech's")
    summary = analyze_trial(_config(muscle_analysis=False), out, report=False)
    new = set(_listing(out))
    assert not any("MuscleAnalysis_Length" in n or "MomentArm" in n for n in new)
    assert "my_notes.txt" in new and "summary.json" in new and RUN_MANIFEST in new
    manifest = json.loads((out / RUN_MANIFEST).read_text())
    assert set(manifest["files"]) == new - {"my_notes.txt", RUN_MANIFEST, LOCK_FILE}
    assert summary["fingerprint"] == manifest["fingerprint"]
    assert ".staging-" not in json.dumps(summary) and ".staging-" not in (out / "summary.json").read_text()


def test_a_folder_from_before_run_manifests_is_cleaned_from_its_summary(analysed, tmp_path):
    from biomech.pipeline.analyze import analyze_trial
    out = tmp_path / "walk"
    shutil.copytree(analysed, out)
    (out / RUN_MANIFEST).unlink()
    analyze_trial(_config(muscle_analysis=False), out, report=False)
    assert not any("MuscleAnalysis_Length" in n for n in _listing(out))


def test_analyze_into_a_locked_folder_is_refused(analysed, tmp_path):
    from biomech.pipeline.analyze import analyze_trial
    with folder_lock(tmp_path / "walk"):
        with pytest.raises(DataError, match="in use by another biomech run"):
            analyze_trial(_config(), tmp_path / "walk", report=False)


# ---------------------------------------------------------------- the session manifest

def _session(tmp_path, body: str):
    from biomech.pipeline.session import load_session
    p = tmp_path / "s.toml"
    p.write_text(textwrap.dedent(body))
    return load_session(p)


TRIAL = f'model = "{OSIM}"\ncoordinates = "{WALK}"\n'


@pytest.mark.parametrize("name", ["/tmp/elsewhere", "../outside", "a/b", ".."])
def test_session_name_outside_the_results_folder_is_refused(tmp_path, name):
    with pytest.raises(DataError, match=r"s.toml: name = .* cannot name a folder inside the results folder"):
        _session(tmp_path, f'name = "{name}"\n[[trial]]\nname = "t"\n{TRIAL}')


def test_duplicate_trial_names_are_refused_before_anything_runs(tmp_path):
    with pytest.raises(DataError, match=r"s.toml: trial name\(s\) used more than once: 't' \(entries 1, 3\)"):
        _session(tmp_path, f'[[trial]]\nname = "t"\n{TRIAL}[[trial]]\nname = "u"\n{TRIAL}[[trial]]\nname = "t"\n{TRIAL}')


@pytest.mark.parametrize("entry, says", [
    ('simbody_compat = "no"', r"simbody_compat = 'no': expected true or false"),
    ("muscle_analysis = 1", r"muscle_analysis = 1: expected true or false"),
    ("allow_extra_columns = \"yes\"", r"allow_extra_columns = 'yes': expected true or false"),
    ('time_window = ["a", 0.5]', r"time_window = \['a', 0.5\]: expected \[t0, t1\]"),
    ("time_window = [0.5]", r"time_window = \[0.5\]: expected \[t0, t1\]"),
    ('mass = "heavy"', r"mass = 'heavy': expected a body mass in kg"),
    ("mass = nan", r"mass = nan: expected a body mass in kg"),
    ("mass = -70.0", r"mass = -70.0: expected a body mass in kg"),
    ('lowpass = "fast"', r"lowpass = 'fast': expected a cut-off frequency"),
    ("lowpass = -6.0", r"lowpass = -6.0: expected a cut-off frequency"),
    ("lowpass = 0", r"lowpass = 0: expected a cut-off frequency"),
    ("lowpass = inf", r"lowpass = inf: expected a cut-off frequency"),
    ("reserves = nan", r"reserves = nan: expected an optimal force"),
    ("event_threshold_n = -5.0", r"event_threshold_n = -5.0: expected a finite number >= 0"),
    ("tendon = [1, 2]", r"tendon = \[1, 2\]: expected a list of names"),
    ("solver = 3", r"solver = 3: expected a string"),
    ('external_loads = ["a.xml"]', r"external_loads = \['a.xml'\]: expected a string"),
])
def test_manifest_type_errors_fail_only_their_trial(tmp_path, entry, says):
    s = _session(tmp_path, f'[[trial]]\nname = "bad"\n{TRIAL}{entry}\n[[trial]]\nname = "good"\n{TRIAL}')
    assert [t.name for t in s.trials] == ["good"]
    [bad] = s.invalid
    assert bad.name == "bad" and re_search(rf"s.toml: trial 'bad': {says}", bad.message), bad.message


def re_search(pattern, text):
    import re
    return re.search(pattern, text)


def test_lowpass_false_in_a_manifest_means_no_filter(tmp_path):
    """false (TOML has no null) is no filter; the deprecated lowpass_hz = 0 keeps its old meaning."""
    with pytest.warns(DeprecationWarning, match="lowpass_hz"):
        s = _session(tmp_path, f'[[trial]]\nname = "a"\n{TRIAL}lowpass = false\n[[trial]]\nname = "b"\n{TRIAL}'
                               f'lowpass_hz = 0\n')
    assert [t.lowpass for t in s.trials] == [None, None]


def test_invalid_entries_get_error_json_and_the_batch_says_so(tmp_path):
    from biomech.pipeline.batch import run_batch
    s = _session(tmp_path, f'[[trial]]\nname = "bad1"\n{TRIAL}mass = "heavy"\n'
                           f'[[trial]]\nname = "bad2"\n{TRIAL}time_window = ["a", 0.5]\n')
    res = run_batch(s, tmp_path / "out", workers=0, report=False, progress=False)
    assert res.exit_code == 2 and [r["status"] for r in res.records] == ["failed", "failed"]
    for name, says in (("bad1", "mass = 'heavy'"), ("bad2", "time_window = \\['a', 0.5\\]")):
        err = json.loads((tmp_path / "out" / name / "error.json").read_text())
        assert err["type"] == "DataError" and re_search(says, err["message"])


def test_the_fingerprint_covers_a_data_file_named_by_data_source_name(tmp_path):
    from biomech.pipeline.config import fingerprint
    text = GRF.read_text()
    text = text.replace("<datafile> subject01_walk1_grf.mot </datafile>", "<datafile></datafile>")
    text = text.replace("<data_source_name> Unassigned </data_source_name>",
                        "<data_source_name> grf_data.mot </data_source_name>")
    (tmp_path / "grf.xml").write_text(text)
    shutil.copy(GRF_MOT, tmp_path / "grf_data.mot")
    cfg = _config(external_loads=str(tmp_path / "grf.xml"))
    assert str(tmp_path / "grf_data.mot") in cfg.input_files()["external_loads_data"]
    before = fingerprint(cfg)
    g = read_storage(tmp_path / "grf_data.mot")
    write_storage(tmp_path / "grf_data.mot", g.time, g.labels, 2.0 * g.data)  # doubled GRF
    assert fingerprint(cfg) != before


def test_no_raw_numpy_warning_from_an_analysis_with_infeasible_frames(tmp_path):
    """No reserves: frames are infeasible (least squares), yet neither the engine nor the report
    emits a raw numpy RuntimeWarning ('invalid value encountered in ...')."""
    import warnings

    from biomech.pipeline.analyze import analyze_trial
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        s = analyze_trial(_config(reserves=0, time_window=[0.6, 0.7], task="walk"), tmp_path / "w", report=True)
    assert s["static_optimization"]["rigid"]["infeasible_frames"] > 0
    raw = [str(w.message) for w in caught if issubclass(w.category, RuntimeWarning)]
    raw += [w for w in s["warnings"] if w.startswith("RuntimeWarning")]
    assert raw == []
