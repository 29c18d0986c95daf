"""The gait-lab trial report on the bundled walk (both feet's cycles, 0.5-2.48 s, rigid and
compliant tendons): its numbers against values computed here independently (events from the
GRF file's threshold crossings, step lengths from the TRC heel markers, angles from the IK file,
GRF from the .mot, powers from moment x angular velocity), its figures' labels and units, the
status, warnings in words, and EMG panels from synthetic EMG files."""
from __future__ import annotations

import html
import json
import re
import shutil
import sys
from types import SimpleNamespace

import numpy as np
import pytest

from biomech.io.storage import read_storage, write_storage
from biomech.io.trc import read_trc
from conftest import DATA, ROOT

sys.path.insert(0, str(ROOT / "examples"))

G = 9.80665
_CACHE: dict = {}


@pytest.fixture(scope="module")
def walk(tmp_path_factory):
    if "walk" not in _CACHE:
        import walk_analysis
        out = tmp_path_factory.mktemp("gait_walk")
        _CACHE["walk"] = (out, walk_analysis.run(out, t0=0.5, t1=2.48, formulations=("rigid", "compliant")))
    return _CACHE["walk"]


def _csv(path):
    with open(path) as f:
        header = f.readline().strip().split(",")
    data = np.loadtxt(path, delimiter=",", skiprows=1)
    return {h: data[:, i] for i, h in enumerate(header)}


def _figures(html_text):
    return [json.loads(html.unescape(m)) for m in re.findall(r'data-axes="([^"]+)"', html_text)]


def _crossings(t, f, thr=20.0):
    above = f > thr
    k = np.flatnonzero(above[1:] != above[:-1])
    tc = t[k] + (thr - f[k]) / (f[k + 1] - f[k]) * (t[k + 1] - t[k])
    return tc[above[k + 1]], tc[~above[k + 1]]


def test_spatiotemporal_values_match_an_independent_computation(walk):
    out, s = walk
    from biomech.report.results import load_results
    from biomech.report.spatiotemporal import spatiotemporal
    st = spatiotemporal(load_results(out))
    grf = read_storage(DATA / "gait2392/subject01_walk1_grf.mot")
    strikes, offs = {}, {}
    for side, col in (("r", "ground_force_vy"), ("l", "1_ground_force_vy")):
        strikes[side], offs[side] = _crossings(grf.time, grf.column(col))
    trc = read_trc(DATA / "gait2392/subject01_walk1.trc")
    heel = {"r": trc.marker("R.Heel"), "l": trc.marker("L.Heel")}  # (n, 3) m

    def heel_x(side, t):
        return np.interp(t, trc.time, heel[side][:, 0])

    for side, other in (("r", "l"), ("l", "r")):
        a, b = [x for x in strikes[side] if 0.5 <= x <= 2.48][:2]
        off = [x for x in offs[side] if a < x < b][0]
        o_strike = [x for x in strikes[other] if a < x < b][0]
        o_off = [x for x in offs[other] if a < x < o_strike][0]
        expected = {"stride_time_s": b - a, "stance_pct": 100 * (off - a) / (b - a),
                    "step_time_s": b - o_strike,
                    "double_support_pct": 100 * ((o_off - a) + (off - o_strike)) / (b - a),
                    "step_length_m": heel_x(side, b) - heel_x(other, b),
                    "stride_length_m": heel_x(side, b) - heel_x(other, b) + heel_x(other, o_strike)
                    - heel_x(side, o_strike)}
        got = st[side]["mean"]
        for key, want in expected.items():
            assert got[key] == pytest.approx(want, rel=0.02), (side, key, got[key], want)
        assert got["swing_pct"] == pytest.approx(100 - expected["stance_pct"], rel=0.02)
        assert got["speed_m_s"] == pytest.approx(expected["stride_length_m"] / expected["stride_time_s"], rel=0.02)
    steps = [b - o for side, other in (("r", "l"), ("l", "r"))
             for b in [x for x in strikes[side] if 0.5 <= x <= 2.48][1:2]
             for o in [max(x for x in strikes[other] if x < b)]]
    assert st["cadence_steps_min"] == pytest.approx(60 / np.mean(steps), rel=0.02)
    assert 0.9 < st["speed_m_s"] < 1.6  # a normal walking speed, though the pelvis stays in place
    assert abs(st["pelvis_speed_over_ground_m_s"]) < 0.1


def test_angles_are_the_ik_files_with_the_clinical_sign(walk):
    out, s = walk
    ang = _csv(out / "report_data" / "joint_angles.csv")
    ik = read_storage(DATA / "gait2392/subject01_walk1_ik.mot")
    for side in ("r", "l"):
        c = s["cycles_by_side"][side][0]
        grid = np.linspace(c["start"], c["end"], 101)
        name = {"r": "right", "l": "left"}[side]
        # gait2392 knee flexion is negative: the report's knee flexion is -knee_angle
        np.testing.assert_allclose(ang[f"knee_flexion_{name}_1"], -np.interp(grid, ik.time, ik.column(f"knee_angle_{side}")),
                                   atol=2e-3)  # two linear resamplings (IK rows -> frames -> cycle)
        np.testing.assert_allclose(ang[f"hip_flexion_{name}_1"], np.interp(grid, ik.time, ik.column(f"hip_flexion_{side}")),
                                   atol=2e-3)  # two linear resamplings (IK rows -> frames -> cycle)
        assert ang[f"knee_flexion_{name}_1"].max() > 55  # swing knee flexion, positive


def test_grf_percent_body_weight_is_the_mot_over_mass_times_g(walk):
    out, s = walk
    f = _csv(out / "report_data" / "ground_reaction_forces.csv")
    mot = read_storage(DATA / "gait2392/subject01_walk1_grf.mot")
    bw = s["model"]["mass_kg"] * G
    for side, prefix in (("r", "ground_force_v"), ("l", "1_ground_force_v")):
        c = s["cycles_by_side"][side][0]
        grid = np.linspace(c["start"], c["end"], 101)
        name = {"r": "right", "l": "left"}[side]
        for key, col, sign in (("grf_vertical", "y", 1), ("grf_anterior", "x", 1),
                               ("grf_medial", "z", -1 if side == "r" else 1)):
            want = sign * 100 * np.interp(grid, mot.time, mot.column(prefix + col)) / bw
            np.testing.assert_allclose(f[f"{key}_{name}_1"], want, atol=1e-3 * 100)
        assert f[f"grf_vertical_{name}_1"].max() == pytest.approx(110, abs=15)


def test_joint_power_is_moment_times_angular_velocity(walk):
    out, s = walk
    p = _csv(out / "report_data" / "joint_powers.csv")
    ids = read_storage(out / s["files"]["id"])
    ik = read_storage(DATA / "gait2392/subject01_walk1_ik.mot")
    speeds = read_storage(next(out.glob("*_speeds.sto")))
    m = s["model"]["mass_kg"]
    for side, name in (("r", "right"), ("l", "left")):
        c = s["cycles_by_side"][side][0]
        grid = np.linspace(c["start"], c["end"], 101)
        for coord, key in (("knee_angle", "knee_flexion"), ("ankle_angle", "ankle_dorsiflexion"),
                           ("hip_flexion", "hip_flexion")):
            omega = np.gradient(np.radians(ik.column(f"{coord}_{side}")), ik.time)  # unfiltered IK derivative
            want = np.interp(grid, ids.time, ids.column(f"{coord}_{side}_moment")) * np.interp(grid, ik.time, omega) / m
            got = p[f"{key}_power_{name}_1"]
            # the report uses inverse dynamics' 6 Hz-filtered speeds: equal up to the filter
            assert np.sqrt(np.mean((got - want) ** 2)) < 0.08 * np.abs(want).max(), (coord, side)
            # and exactly moment x the speed inverse dynamics used (the trial's _speeds.sto, deg/s)
            w = np.radians(speeds.column(f"{coord}_{side}_speed"))
            exact = np.interp(grid, ids.time, ids.column(f"{coord}_{side}_moment") * np.interp(ids.time, speeds.time, w)) / m
            # (the clinical sign flips angle and moment together, so the product is the model's)
            np.testing.assert_allclose(got, exact, rtol=1e-5, atol=1e-5 * np.abs(exact).max())  # the CSV has 6 digits
    assert p["ankle_dorsiflexion_power_right_1"].max() > 1.5  # push-off generation (W/kg)


def test_every_axis_has_a_label_with_units_and_both_sides_are_shown(walk):
    out, _ = walk
    text = (out / "report.html").read_text()
    figs = _figures(text)
    assert len(figs) >= 8
    for fig in figs:
        assert any(a["x"] for a in fig["axes"]), fig
        for a in fig["axes"]:
            assert re.search(r"\[[^\]]+\]$", a["y"]), a
            assert not a["x"] or re.search(r"\[[^\]]+\]$", a["x"]), a
            assert a["tick_pt"] >= 9, a
    gait = [f for f in figs if "left (mean)" in f["legend"]]
    assert len(gait) >= 6 and all("right (mean)" in f["legend"] for f in gait)
    assert "% of cycle" not in text
    for name in ("joint_angles", "joint_moments", "joint_powers", "ground_reaction_forces", "muscle_activation",
                 "muscle_force"):
        cols = _csv(out / "report_data" / f"{name}.csv")
        assert any("_left_" in k for k in cols) and any("_right_" in k for k in cols), name


def test_status_is_check_with_the_residual_first(walk):
    out, s = walk
    from biomech.report.results import TrialResults
    from biomech.report.status import assess
    assert not s["inverse_dynamics"]["residuals"]["force_ok"]  # 16.9 % BW on this trial
    verdict, reasons = assess(TrialResults(out, s))
    assert verdict == "check" and reasons[0].startswith("residual force peaks at 1")
    text = (out / "report.html").read_text()
    assert "Status: check" in text and "Status: ok" not in text
    assert text.index("residual force peaks at") < text.index("Spatio-temporal")
    clean = json.loads(json.dumps(s))
    clean["inverse_dynamics"]["residuals"].update(force_ok=True, moment_ok=True)
    for rec in clean["static_optimization"].values():
        rec["infeasible_frames"] = rec["failed_frames"] = 0
        for r in rec["reserves"].values():
            r["ok"] = True
    assert assess(TrialResults(out, clean)) == ("ok", [])
    clean["static_optimization"]["compliant"]["infeasible_frames"] = 3
    verdict, reasons = assess(TrialResults(out, clean))
    assert verdict == "check" and "3 of" in reasons[0]


def test_passive_forces_are_explained_as_the_models(walk):
    out, s = walk
    text = (out / "report.html").read_text()
    assert "compliant: passive fiber force" in text
    assert "co-contraction caused by the model&#x27;s passive force-length curve" in text
    assert re.search(r"(semimem|bifemlh|semiten|rect_fem)_[rl] \d+ N", text)


def test_emg_beside_activations_and_warnings_in_words(walk, tmp_path):
    out, s = walk
    from biomech.report import trial_report
    from biomech.report.results import TrialResults
    folder = tmp_path / "with_emg"
    shutil.copytree(out, folder)
    t = np.linspace(0.5, 2.48, 400)
    c = s["cycles_by_side"]["r"][0]
    phase = (t - c["start"]) / (c["end"] - c["start"])
    burst = np.where((phase > 0.45) & (phase < 0.6), 1.0, 0.05)  # a soleus-like burst in late stance
    write_storage(folder / "walk_emg_envelopes.sto", t, ["MSOL", "TA_L"], np.column_stack([burst, 0.3 + 0 * t]))
    write_storage(folder / "walk_emg_onoff.sto", t, ["MSOL", "TA_L"], np.column_stack([burst > 0.5, 0 * t]))
    (folder / "walk_emg_map.json").write_text(json.dumps({"MSOL": ["soleus_r"], "TA_L": ["tib_ant_l"]}))
    noisy = json.loads(json.dumps(s))  # and warnings as numpy words them: the report puts them in words
    noisy["warning_records"] = [
        {"category": "RuntimeWarning", "message": "invalid value encountered in multiply",
         "where": "biomech.inverse.static_optimization", "count": 4},
        {"category": "RuntimeWarning", "message": "divide by zero encountered in divide",
         "where": "biomech.inverse.static_optimization", "count": 1},
        {"category": "UserWarning", "message": "muscle x: wrap surface y not applied", "where": "biomech.path", "count": 2}]
    text = trial_report(TrialResults(folder, noisy), folder / "report.html").read_text()
    assert "encountered in" not in text and "RuntimeWarning" not in text
    assert "5 floating-point warning(s) in biomech.inverse.static_optimization" in text
    assert "muscle x: wrap surface y not applied in biomech.path (2 times)" in text
    assert "EMG against activations" in text
    emg = _csv(folder / "report_data" / "emg.csv")
    env = emg["emg_MSOL_right_1"]
    on = np.flatnonzero(env > 0.5)
    assert 44 <= on[0] <= 46 and 59 <= on[-1] <= 61  # the burst at its % of the cycle
    assert "emg_MSOL_activation_rigid" in emg and "emg_TA_L_left_1" in emg
    fig = [f for f in _figures(text) if "EMG on" in f["legend"]]
    assert fig and "activation, rigid" in fig[0]["legend"]


def test_normative_csv_band_and_errors(tmp_path):
    from biomech.errors import DataError
    from biomech.report.normative import read_normative
    p = tmp_path / "norms.csv"
    p.write_text("# test norms\nvariable,percent,mean,sd\nknee_flexion,0,5,2\nknee_flexion,100,5,4\n"
                 "knee_flexion,50,25,3\n")
    mean, sd = read_normative(p).band("knee_flexion", 101)
    assert mean[25] == pytest.approx(15) and sd[75] == pytest.approx(3.5) and mean[50] == 25
    assert read_normative(p).band("hip_flexion", 101) is None
    p.write_text("variable,percent,mean,sd\nknee_flexion,0,x,2\n")
    with pytest.raises(DataError, match=r"norms.csv:2"):
        read_normative(p)


def _normative_rows(path):
    """variable -> (percent, mean, sd) read from the CSV here, without biomech's reader."""
    rows = {}
    for ln in path.read_text().splitlines()[1:]:
        if ln.startswith("#") or ln.startswith("variable"):
            continue
        var, pct, mean, sd = ln.split(",")
        rows.setdefault(var, []).append((float(pct), float(mean), float(sd)))
    return {k: np.array(v) for k, v in rows.items()}


#: r (walk's mean cycle against the normative mean) measured on the bundled walk, left / right:
#: a flipped sign would make each of these negative. Not here: pelvic obliquity (-0.15 / -0.20) and
#: hip rotation (-0.50 / -0.61), whose patterns on this subject differ from the children's whatever
#: the sign (their signs follow from the model's joint axes, biomech.report.clinical), and pelvic tilt
#: (+0.35, 17 deg offset of the pelvis frame).
SIGN_CHECKED = {"hip_flexion": 0.9, "knee_flexion": 0.9, "ankle_dorsiflexion": 0.5, "hip_adduction": 0.5,
                "pelvic_rotation": 0.8, "foot_progression": 0.4, "hip_flexion_moment": 0.7,
                "hip_adduction_moment": 0.7, "knee_flexion_moment": 0.6, "ankle_dorsiflexion_moment": 0.9,
                "hip_flexion_power": 0.5, "knee_flexion_power": 0.4, "ankle_dorsiflexion_power": 0.25}


def test_default_normative_band_is_drawn_and_its_signs_are_the_walks(walk):
    from biomech.report.normative import DEFAULT_WALK, DEFAULT_WALK_LABEL
    out, _ = walk
    figs = _figures((out / "report.html").read_text())
    banded = {f["title"].split(" (")[0] for f in figs if DEFAULT_WALK_LABEL in f["legend"]}
    assert banded == {"Joint angles", "Joint moments per body mass", "Joint powers per body mass"}
    norm = _normative_rows(DEFAULT_WALK)
    assert len(norm) == 19 and all(v.shape == (51, 3) for v in norm.values())
    files = {"angles": "joint_angles", "moment": "joint_moments", "power": "joint_powers"}
    for key, r_min in SIGN_CHECKED.items():
        cols = _csv(out / "report_data" / f"{files.get(key.split('_')[-1], 'joint_angles')}.csv")
        pct = cols["percent_of_cycle"]
        on_file = np.isin(pct, norm[key][:, 0])  # the band is the file's mean and SD at its own percents
        assert np.allclose(cols[f"{key}_band_mean"][on_file], norm[key][:, 1], atol=1e-6), key
        assert np.allclose(cols[f"{key}_band_sd"][on_file], norm[key][:, 2], atol=1e-6), key
        for side in ("left", "right"):
            mine = np.mean([v for k, v in cols.items() if re.fullmatch(rf"{key}_{side}_\d+", k)], axis=0)
            r = np.corrcoef(mine, np.interp(pct, norm[key][:, 0], norm[key][:, 1]))[0, 1]
            assert r > r_min, (key, side, r)


def test_rigid_against_compliant_on_the_reports_axis(walk):
    from biomech.report.axis import CurveAxis
    from biomech.report.html import HtmlDocument
    from biomech.report.results import load_results
    from biomech.report.trial import comparison_pairs, section_comparison
    out, _ = walk
    figs = _figures((out / "report.html").read_text())
    comp = [f for f in figs if f["title"].startswith("Rigid against compliant tendon")]
    assert len(comp) == 1 and set(comp[0]["legend"]) == {"rigid", "compliant"}
    assert {a["x"] for a in comp[0]["axes"]} - {""} == {"gait cycle [%]"}
    cols = _csv(out / "report_data" / "rigid_vs_compliant.csv")
    assert "triceps_surae_active_fiber_force_right_rigid_mean" in cols
    assert not any("fully" in k for k in cols)
    results = load_results(out)
    assert comparison_pairs(results) == [("rigid", "compliant")]
    three = SimpleNamespace(formulations=["rigid", "fully-activated", "compliant"])
    assert comparison_pairs(three) == [("rigid", "compliant"), ("rigid", "fully-activated")]  # one pair each
    for task, phases, xlabel in (("other", None, "time [s]"),
                                 ("jump", [{"contact": 0.7, "lowest": 0.9, "take_off": 1.2}], "time from contact [s]")):
        results.summary = dict(results.summary, task=task, phases=phases or [])
        doc = HtmlDocument("t")
        section_comparison(doc, results, CurveAxis(results), "rigid", "compliant")
        (fig,) = _figures("".join(doc.parts))
        assert {a["x"] for a in fig["axes"]} - {""} == {xlabel} and "%" not in fig["title"]
