"""``analyze_trial`` on the bundled walking trial (short window, all three formulations): the
files it writes are what the engine computes (identity with direct calls), agree with OpenSim's
own ID and SO outputs, and the summary's numbers are those of the written files (recomputed
here with plain numpy). A report rebuilds from the folder without any model or computation."""
from __future__ import annotations

import json
import sys
import warnings

import numpy as np
import pytest

from biomech.errors import DataError
from biomech.io.storage import read_storage
from conftest import DATA, REF, ROOT

sys.path.insert(0, str(ROOT / "examples"))

T0, T1 = 0.6, 1.0
TRICEPS = ["soleus_r", "med_gas_r", "lat_gas_r"]


_CACHE: dict = {}


@pytest.fixture(scope="session")
def walk_results(tmp_path_factory):
    """examples/walk_analysis.py on a short window: (folder, summary). Computed once per test
    session, also for the modules that import this fixture (tests/test_report_html.py)."""
    if "walk" not in _CACHE:
        import walk_analysis
        out = tmp_path_factory.mktemp("walk")
        _CACHE["walk"] = (out, walk_analysis.run(out, t0=T0, t1=T1))
    return _CACHE["walk"]


def _sto(folder, summary, *keys):
    node = summary["files"]
    for k in keys:
        node = node[k]
    return read_storage(folder / node)


def test_every_formulation_ran_and_wrote_opensim_files(walk_results):
    out, s = walk_results
    assert s["status"] == "ok", s["errors"]
    assert set(s["static_optimization"]) == {"rigid", "fully-activated", "compliant"}
    n = s["frames"]
    for form in ("rigid", "fully-activated", "compliant"):
        rec = s["static_optimization"][form]
        assert rec["status"] == "ok" and rec["frames"] == n
        for quantity in ("activation", "force", "status", "fiber_length", "normalized_fiber_length",
                         "fiber_velocity", "active_fiber_force", "passive_fiber_force", "tendon_force"):
            t = _sto(out, s, "static_optimization", form, quantity)
            assert t.n_rows == n and np.all(np.isfinite(t.data)), (form, quantity)
        status = _sto(out, s, "static_optimization", form, "status")
        assert rec["infeasible_frames"] == int(np.sum(status.column("status") == 1))
    ma = s["files"]["muscle_analysis"]
    assert len(ma["moment_arms"]) == s["model"]["nq"]
    assert read_storage(out / ma["length"]).labels[:2] == ["glut_med1_r", "glut_med2_r"]
    assert (out / "report.html").is_file()


def test_inverse_dynamics_file_is_the_engine_result_and_opensims(walk_results):
    import biomech as bm
    out, s = walk_results
    ours = _sto(out, s, "id")
    model = bm.load_model("lowerlimb43", variant="subject01")
    direct = bm.inverse_dynamics(model, DATA / "gait2392/subject01_walk1_ik.mot", DATA / "gait2392/subject01_walk1_grf.xml",
                                 t0=T0, t1=T1, lowpass=6.0)
    np.testing.assert_array_equal(ours.data, direct.tau)  # the file holds the exact floats
    ref = read_storage(REF / "id_gait2392_walk.sto")  # OpenSim 4.6 InverseDynamicsTool, gait2392
    inside = (ours.time >= ref.time[0]) & (ours.time <= ref.time[-1])
    worst = max(np.sqrt(np.mean((ours.column(c)[inside] - np.interp(ours.time[inside], ref.time, ref.column(c))) ** 2))
                for c in ref.labels)
    agreement = s["reference"]["id"]
    assert agreement["frames"] == inside.sum() == s["frames"]
    assert worst < 1e-6 and agreement["max_rms"] == pytest.approx(worst, rel=1e-6, abs=1e-12)


def test_rigid_activations_match_opensim_static_optimization(walk_results):
    out, s = walk_results
    ours = _sto(out, s, "static_optimization", "rigid", "activation")
    ref = read_storage(REF / "so_gait2392_walk_activation.sto")  # OpenSim 4.6 StaticOptimization
    muscles = s["muscles"]["names"]
    a = ours.columns(muscles)
    b = np.column_stack([np.interp(ours.time, ref.time, ref.column(m)) for m in muscles])
    rms = np.sqrt(np.mean((a - b) ** 2, axis=0))
    print(f"activation RMS vs OpenSim over {ours.n_rows} frames: max {rms.max():.4f} ({muscles[rms.argmax()]})")
    assert rms.max() < 0.01
    assert s["reference"]["so_activation"]["max_rms"] == pytest.approx(
        max(s["reference"]["so_activation"]["columns"][m]["rms"] for m in muscles + ["FX", "FY", "FZ", "MX", "MY", "MZ"]
            if m in s["reference"]["so_activation"]["columns"]))


def test_fiber_state_files_are_consistent(walk_results):
    out, s = walk_results
    lopt = np.asarray(s["muscles"]["optimal_fiber_length"])
    names = s["muscles"]["names"]
    for form in ("fully-activated", "compliant"):
        q = {k: _sto(out, s, "static_optimization", form, k).columns(names)
             for k in ("tendon_force", "active_fiber_force", "passive_fiber_force", "fiber_length",
                       "normalized_fiber_length")}
        f = _sto(out, s, "static_optimization", form, "force").columns(names)
        np.testing.assert_allclose(q["tendon_force"], q["active_fiber_force"] + q["passive_fiber_force"],
                                   rtol=1e-9, atol=1e-6)
        np.testing.assert_array_equal(q["tendon_force"], f)
        np.testing.assert_allclose(q["normalized_fiber_length"] * lopt, q["fiber_length"], rtol=1e-12)
        assert np.all(q["fiber_length"] > 0)
    rigid_t = _sto(out, s, "static_optimization", "rigid", "tendon_force").columns(names)
    rigid_f = _sto(out, s, "static_optimization", "rigid", "force").columns(names)
    np.testing.assert_array_equal(rigid_t, rigid_f)  # passive excluded, as OpenSim


def test_summary_numbers_are_those_of_the_files(walk_results):
    out, s = walk_results
    comp = s["comparison"]["rigid_vs_compliant"]["groups"]["triceps surae"]
    assert comp["muscles"] == ["med_gas_r", "lat_gas_r", "soleus_r"]
    fr = _sto(out, s, "static_optimization", "rigid", "tendon_force").columns(TRICEPS).sum(axis=1)
    fc = _sto(out, s, "static_optimization", "compliant", "tendon_force").columns(TRICEPS).sum(axis=1)
    assert comp["force_peak_N"]["rigid"] == pytest.approx(fr.max())
    assert comp["force_peak_N"]["compliant"] == pytest.approx(fc.max())
    assert comp["force_rms_difference_N"] == pytest.approx(np.sqrt(np.mean((fr - fc) ** 2)))
    assert set(s["comparison"]) == {"rigid_vs_compliant", "rigid_vs_fully-activated"}
    force = _sto(out, s, "static_optimization", "compliant", "force")
    res = s["static_optimization"]["compliant"]["reserves"]
    assert res["reserve_knee_angle_r"]["peak"] == pytest.approx(np.abs(force.column("reserve_knee_angle_r")).max())
    tau = _sto(out, s, "id").column("knee_angle_r_moment")
    assert res["reserve_knee_angle_r"]["fraction_of_peak_moment"] == pytest.approx(
        res["reserve_knee_angle_r"]["peak"] / np.abs(tau).max())
    r = s["inverse_dynamics"]["residuals"]
    resid = _sto(out, s, "id_residuals")
    assert r["force_peak_N"] == pytest.approx(np.linalg.norm(resid.columns(["FX", "FY", "FZ"]), axis=1).max())
    assert set(s["timings"]) >= {"inverse_dynamics_s", "so_rigid_s", "so_compliant_s", "report_s", "total_s"}
    assert json.loads((out / "summary.json").read_text()) == s


def test_report_rebuilds_from_saved_results_without_computing(walk_results, tmp_path, monkeypatch):
    import shutil

    import biomech.inverse.dynamics
    import biomech.tools.load
    from biomech.report import build_report

    out, s = walk_results
    copy = tmp_path / "walk_copy"
    shutil.copytree(out, copy)
    (copy / "report.html").unlink()

    def forbidden(*a, **k):
        raise AssertionError("the report must not load a model or compute")

    monkeypatch.setattr(biomech.tools.load, "load_model", forbidden)
    monkeypatch.setattr(biomech.inverse.dynamics, "inverse_dynamics", forbidden)
    path = build_report(copy, tmp_path / "rebuilt.html")
    original = (out / "report.html").read_text()
    rebuilt = path.read_text()
    assert rebuilt.count("<img ") == original.count("<img ") >= 8
    assert "Rigid against compliant tendon" in rebuilt and "triceps surae" in rebuilt

def test_analyze_command_with_a_trial_file(tmp_path, capsys):
    from biomech.cli import main
    toml = tmp_path / "trial.toml"
    toml.write_text(f'''name = "walk_cli"
task = "walk"
model = "lowerlimb43"
variant = "subject01"
coordinates = "{DATA / 'gait2392/subject01_walk1_ik.mot'}"
external_loads = "{DATA / 'gait2392/subject01_walk1_grf.xml'}"
time_window = [0.6, 0.9]
tendon = ["rigid"]
''')
    rc = main(["analyze", str(toml), "--out", str(tmp_path / "res"), "--t1", "0.8", "--no-report",
               "--no-muscle-analysis"])
    assert rc == 0
    s = json.loads((tmp_path / "res" / "summary.json").read_text())
    assert s["settings"]["time_window"] == [0.6, 0.8] and s["window"][1] <= 0.8
    assert list(s["static_optimization"]) == ["rigid"] and "report" not in s["files"]
    assert "rigid: 0 infeasible" in capsys.readouterr().out


def test_coordinates_of_another_model_are_an_error(tmp_path):
    from biomech.pipeline import analyze_trial, trial_config
    cfg = trial_config({"name": "bad", "model": "lowerlimb43", "variant": "subject01",
                        "coordinates": str(DATA / "opencap-dropjump/DJ1_ik.mot"), "time_window": [1.3, 1.5]})
    with pytest.raises(DataError, match=r"DJ1_ik.mot: column\(s\) knee_angle_r_beta.*another model"):
        analyze_trial(cfg, tmp_path, report=False)
    cfg = trial_config({"name": "bad", "model": "lowerlimb43", "coordinates": str(DATA / "gait2392/missing.mot")})
    with pytest.raises(DataError, match=r"trial 'bad': coordinates file .*missing.mot does not exist"):
        analyze_trial(cfg, tmp_path, report=False)


def test_a_failing_formulation_is_recorded_and_the_rest_stand(tmp_path):
    from biomech.pipeline import analyze_trial, trial_config
    cfg = trial_config({"name": "w", "task": "walk", "model": "lowerlimb43", "variant": "subject01",
                        "coordinates": str(DATA / "gait2392/subject01_walk1_ik.mot"),
                        "external_loads": str(DATA / "gait2392/subject01_walk1_grf.xml"), "time_window": [0.6, 0.8],
                        "tendon": ["rigid"], "solver": "no-such-solver", "muscle_analysis": False})
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        s = analyze_trial(cfg, tmp_path)
    assert s["status"] == "partial"
    assert s["static_optimization"]["rigid"]["status"] == "failed"
    assert "no-such-solver" in s["errors"]["static_optimization:rigid"]["message"]
    assert (tmp_path / s["files"]["id"]).is_file() and (tmp_path / "report.html").is_file()
    assert "no-such-solver" in (tmp_path / "report.html").read_text()
