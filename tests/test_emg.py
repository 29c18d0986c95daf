"""EMG in: reading, processing, mapping, comparison, EMG-informed SO and EMG-driven moments.

References: analytic envelopes of synthetic signals (a rectified sine's mean is 2A/pi), bursts of
known timing, identities (EMG that *is* the SO excitation reproduces SO's forces and moments; gains
that generated the data are recovered by the calibration), the C3D's own labels and rates.
"""
from __future__ import annotations

import dataclasses
from pathlib import Path

import numpy as np
import pytest

from biomech.emg.comparison import compare_emg, excitation_targets
from biomech.emg.driven import calibrate_gains, emg_driven
from biomech.emg.processing import EMGProcessing, mvc_peaks, on_periods, onsets, process_emg, resample
from biomech.errors import DataError
from biomech.io.emg import EMGRecording, read_emg, read_emg_map
from biomech.io.storage import write_storage
from biomech.muscle.activation import excitations_tracking_activations, integrate_activation

DATA = Path(__file__).resolve().parents[1] / "data"
SPRINT = DATA / "c3d-sprinter"
CHANNELS = ["TA", "VMO", "VL", "RF", "AddMagnus", "GMED", "GMAX", "MHAMS", "LHAMS", "MGAST", "LGAST", "MSOLEUS"]


def _recording(data, rate=1500.0, labels=None):
    data = np.atleast_2d(np.asarray(data, float).T).T
    t = np.arange(data.shape[0]) / rate
    return EMGRecording("synthetic", t, labels or [f"c{j}" for j in range(data.shape[1])], data, rate)


# ------------------------------------------------------------------ reading

def test_c3d_emg_channels_rates_and_times():
    rec = read_emg(SPRINT / "JA1Gait35.c3d")
    assert rec.labels == CHANNELS            # the voltage channels outside the 8 plates
    assert rec.rate == 1500.0 and rec.data.shape == (1944, 12)
    assert rec.units == ["V"] * 12
    assert rec.time[0] == pytest.approx(832 / 250.0)   # first frame / point rate, as read_c3d
    zero = read_emg(SPRINT / "JA1Gait35.c3d", ["MSOLEUS", "TA"], start_at_zero=True)
    assert zero.labels == ["MSOLEUS", "TA"] and zero.time[0] == 0.0
    np.testing.assert_array_equal(zero.data[:, 1], rec.channel("TA"))


def test_table_emg_round_trip_and_errors(tmp_path):
    t = np.arange(300) / 1000.0
    x = np.column_stack([np.sin(2 * np.pi * 80 * t), np.cos(2 * np.pi * 60 * t)])
    write_storage(tmp_path / "emg.sto", t, ["A", "B"], x)
    rec = read_emg(tmp_path / "emg.sto")
    assert rec.rate == pytest.approx(1000.0) and rec.labels == ["A", "B"]
    np.testing.assert_allclose(rec.data, x, rtol=0, atol=0)
    csv = tmp_path / "emg.csv"
    csv.write_text("time,A,B\n" + "\n".join(f"{float(ti)!r},{float(a)!r},{float(b)!r}" for ti, (a, b) in zip(t, x)))
    np.testing.assert_array_equal(read_emg(csv, ["B"]).data[:, 0], x[:, 1])
    bad = t.copy()
    bad[100:] += 0.0004
    write_storage(tmp_path / "gap.sto", bad, ["A", "B"], x)
    with pytest.raises(DataError, match=r"gap.sto: EMG samples are not uniform"):
        read_emg(tmp_path / "gap.sto")
    with pytest.raises(DataError, match=r"emg.sto: no EMG channel 'C'"):
        read_emg(tmp_path / "emg.sto", ["C"])
    with pytest.raises(DataError, match=r"x.emg: unknown EMG file type"):
        read_emg(_touch(tmp_path / "x.emg"))


def _touch(p):
    p.write_text("")
    return p


# ------------------------------------------------------------------ processing

def test_band_pass_passes_100_hz_and_rejects_5_hz():
    rate = 1500.0
    t = np.arange(int(2 * rate)) / rate
    s = EMGProcessing(normalize="none")
    env_100 = process_emg(_recording(np.sin(2 * np.pi * 100 * t)), s).envelope[:, 0]
    env_5 = process_emg(_recording(np.sin(2 * np.pi * 5 * t)), s).envelope[:, 0]
    mid = slice(int(0.5 * rate), int(1.5 * rate))
    # full-wave rectified sine of amplitude G (the band-pass gain at 100 Hz, squared by the forward
    # and backward passes): mean 2 G / pi, which the 6 Hz envelope keeps
    # (sampled: 15 samples a period, whose |sin| average cot(pi / 30) / 15 = 0.6343, not 2/pi)
    gain = np.abs(_band_response([100.0], rate))[0] ** 2
    assert 0.99 < gain <= 1.0
    assert env_100[mid].mean() == pytest.approx(gain / np.tan(np.pi / 30) / 15, rel=1e-4)
    assert env_5[mid].max() < 0.01 * 2 / np.pi


def _band_response(freqs, rate, band=(20.0, 450.0), order=4):
    from scipy import signal
    sos = signal.butter(order, band, btype="bandpass", fs=rate, output="sos")
    return signal.sosfreqz(sos, worN=np.asarray(freqs, float), fs=rate)[1]


def test_envelope_matches_scipy_reference_and_normalisations():
    from scipy import signal
    rng = np.random.default_rng(3)
    rate = 1000.0
    x = rng.normal(size=(2000, 2)) * np.array([1.0, 3.0]) + 0.7
    s = EMGProcessing(band=(20, 400), order=4, envelope_cutoff=8.0, normalize="none")
    env = process_emg(_recording(x, rate), s).envelope
    y = x - x.mean(axis=0)
    y = signal.filtfilt(*signal.butter(4, [20 / 500, 400 / 500], btype="band"), y, axis=0,
                        padtype="odd", padlen=3 * (2 * 4 + 1), method="pad")
    ref = np.maximum(signal.filtfilt(*signal.butter(4, 8 / 500), np.abs(y), axis=0), 0)
    # sos and (b, a) forms of the same filters; edges differ by their padding
    np.testing.assert_allclose(env[200:-200], ref[200:-200], rtol=2e-3, atol=1e-4 * ref.max())
    peak = process_emg(_recording(x, rate), dataclasses.replace(s, normalize="peak"))
    np.testing.assert_allclose(peak.envelope.max(axis=0), 1.0)
    mvc = mvc_peaks(_recording(2 * x, rate), s)
    norm = process_emg(_recording(x, rate), dataclasses.replace(s, normalize="mvc", mvc=mvc))
    np.testing.assert_allclose(norm.envelope.max(axis=0), 0.5, rtol=1e-12)


def test_burst_found_at_its_time():
    rate = 1500.0
    rng = np.random.default_rng(0)
    t = np.arange(int(1.5 * rate)) / rate
    burst = (t >= 0.5) & (t < 0.8)
    x = rng.normal(size=t.size) * np.where(burst, 1.0, 0.02)
    pe = process_emg(_recording(x, rate))
    on = onsets(pe.envelope, pe.time, threshold=0.5, min_duration=0.03)[:, 0]
    (start, stop), = on_periods(on, pe.time)
    assert start == pytest.approx(0.5, abs=0.03) and stop == pytest.approx(0.8, abs=0.03)
    # the envelope of stationary noise: unit white noise band-passed forward and backward is Gaussian
    # with variance mean(|H(f)|^4) over 0-750 Hz, and the mean of |x| is sqrt(2/pi) times its RMS
    var = np.mean(np.abs(_band_response(np.linspace(0, rate / 2, 4001), rate)) ** 4)
    noise = rng.normal(size=int(4 * rate))
    raw = process_emg(_recording(noise, rate), EMGProcessing(normalize="none")).envelope[:, 0]
    assert raw[1500:-1500].mean() == pytest.approx(np.sqrt(2 / np.pi * var), rel=0.03)


def test_settings_refused_with_reasons():
    rec = _recording(np.zeros((100, 1)), rate=800.0)
    with pytest.raises(DataError, match="Nyquist"):
        process_emg(rec)                       # 450 Hz >= 400 Hz
    with pytest.raises(DataError, match="envelope cut-off"):
        EMGProcessing(envelope_cutoff=0).checked(1500.0)
    with pytest.raises(DataError, match="flat signal"):
        process_emg(_recording(np.zeros((3000, 1))))
    with pytest.raises(DataError, match="EMG covers"):
        resample(np.arange(10.0), np.zeros((10, 1)), [0.0, 9.5], delay=1.0)


def test_delay_shifts_the_envelope():
    t = np.linspace(0, 1, 1001)
    v = np.sin(2 * np.pi * t)[:, None]
    np.testing.assert_allclose(resample(t, v, [0.5], delay=0.05)[0, 0], np.sin(2 * np.pi * 0.45), atol=1e-5)


# ------------------------------------------------------------------ mapping and comparison

def test_map_file_resolves_on_the_model_and_names_errors(tmp_path):
    emap = read_emg_map(SPRINT / "JA1Gait35_emg_map.toml")
    names = ["tibant_r", "semimem_r", "semiten_r", "tibant_l"]
    sub = dataclasses.replace(emap, channels={"TA": ("tibant",), "MHAMS": ("semimem", "semiten")})
    assert sub.resolve(names) == {"TA": [0], "MHAMS": [1, 2]}
    with pytest.raises(DataError, match=r"JA1Gait35_emg_map.toml: channel 'VMO' maps to muscle 'vasmed' \(or vasmed_r\)"):
        emap.resolve(names)
    bad = tmp_path / "map.toml"
    bad.write_text('side = "x"\n[channels]\nTA = ["tibant"]\n')
    with pytest.raises(DataError, match=r"map.toml: side = 'x'"):
        read_emg_map(bad)
    bad.write_text('[channels]\nTA = 3\n')
    with pytest.raises(DataError, match=r"channels.TA must be a muscle name"):
        read_emg_map(bad)


def test_comparison_identities():
    t = np.linspace(0, 1, 201)
    e = np.clip(np.sin(2 * np.pi * t), 0, None)[:, None]
    act = np.column_stack([e[:, 0], np.roll(e[:, 0], 20), 0.5 * e[:, 0]])
    cmp = compare_emg("x", t, e, ["c"], {"c": [0, 1, 2]}, act, ["m0", "m1", "m2"], threshold=0.1, min_duration=0)
    same, shifted, half = cmp.rows
    assert same.correlation == pytest.approx(1.0) and same.rms == 0 and same.timing_agreement == 1.0
    assert half.correlation == pytest.approx(1.0) and half.timing_agreement == 1.0   # timing, not amplitude
    on = e[:, 0] > 0.1
    on_s = np.roll(e[:, 0], 20) > 0.1
    assert shifted.timing_agreement == pytest.approx(np.mean(on == on_s))
    assert shifted.rms == pytest.approx(np.sqrt(np.mean((act[:, 1] - e[:, 0]) ** 2)))
    tg = excitation_targets(e, ["c"], {"c": [2]}, 4)
    assert np.isnan(tg[:, [0, 1, 3]]).all() and np.array_equal(tg[:, 2], e[:, 0])


# ------------------------------------------------------------------ with a model

@pytest.fixture(scope="module")
def walk():
    import biomech as bm
    from biomech.inverse.so_frames import prepare_frames
    from biomech.tools import inputs
    g = DATA / "gait2392"
    model = bm.load_model(g / "subject01_simbody.osim")
    args = (g / "subject01_walk1_ik.mot", g / "subject01_walk1_grf.xml")
    so = bm.static_optimization(model, *args, actuators=g / "gait2392_SO_Residual_Actuators.xml", t0=0.6, t1=1.0,
                                lowpass=6.0)
    frames = prepare_frames(model, inputs.table(args[0]), inputs.external_loads(args[1]), None, None, 0.6, 1.0, 6.0)
    return model, so, frames


def test_integrate_activation_against_fine_steps(walk):
    model, so, _ = walk
    p = model.muscles.params
    u = np.clip(so.activation * 1.3, 0, 1)
    sub = int(np.ceil(np.diff(so.time).max() / 1e-3))          # steps of at most 1 ms, as emg_driven
    a1ms = integrate_activation(p, so.time, u, substeps=sub)
    afine = integrate_activation(p, so.time, u, substeps=20 * sub)
    assert np.abs(a1ms - afine).max() < 2e-4


def test_emg_driven_reproduces_so_when_emg_is_the_so_excitation(walk):
    from biomech.muscle.rigid_tendon_forces import rigid_tendon_passive_force
    model, so, frames = walk
    p = model.muscles.params
    names = model.muscles.names
    idx = [names.index("vas_int_r"), names.index("soleus_r")]
    sub = int(np.ceil(np.diff(so.time).max() / 1e-3))          # emg_driven's steps of at most 1 ms
    u, reached = excitations_tracking_activations(p, so.time, so.activation, substeps=sub)
    res = emg_driven(model, frames, u[:, idx], ["VI", "SOL"], {"VI": idx[:1], "SOL": idx[1:]})
    # the activations SO solved are reached wherever the activation dynamics can reach them
    # (SO has none: its vasti drop faster than deactivation allows at some frames)
    np.testing.assert_allclose(res.activation, reached[:, idx], atol=1e-9)
    ok = np.abs(reached[:, idx] - so.activation[:, idx]) < 1e-6
    assert ok.mean() > 0.7
    # rigid tendon: F = a A + P, A the SO's force at full activation, P the passive fiber force
    fmax = so.details.max_force[:, idx]
    passive = rigid_tendon_passive_force(p.select(idx), frames.geometry.lengths[:, idx], frames.geometry.speeds[:, idx])
    np.testing.assert_allclose(res.muscle_force, res.activation * fmax + passive, rtol=1e-12, atol=1e-9)
    np.testing.assert_allclose((res.muscle_force - passive)[ok], so.muscle_force[:, idx][ok], atol=1e-5 * fmax.max())
    # the generalized forces are the moment arms times the forces
    free = res.coord_names.index("knee_angle_r")
    R = frames.geometry.moment_arms[:, idx, model.coord_index("knee_angle_r")]
    np.testing.assert_allclose(res.moments[:, free], np.sum(R * res.muscle_force, axis=1), rtol=1e-12, atol=1e-9)


def test_calibration_recovers_the_gains_that_made_the_moments(walk):
    model, so, frames = walk
    names = model.muscles.names
    resolved = {"A": [names.index("soleus_r"), names.index("med_gas_r")], "B": [names.index("tib_ant_r")],
                "C": [names.index("vas_int_r")]}
    rng = np.random.default_rng(1)
    env = np.clip(0.3 + 0.2 * np.sin(np.linspace(0, 6, so.time.size)[:, None] + rng.uniform(0, 6, 3)), 0, 1)
    truth = {"A": 1.6, "B": 0.7, "C": 1.2}
    made = emg_driven(model, frames, env, ["A", "B", "C"], resolved, gains=truth)
    from biomech.inverse.so_frames import free_coordinates
    tau = np.zeros_like(frames.tau)
    tau[:, free_coordinates(model)] = made.moments
    synthetic = dataclasses.replace(frames, tau=tau)
    got = calibrate_gains(model, synthetic, env, ["A", "B", "C"], resolved)
    for c in truth:
        assert got[c] == pytest.approx(truth[c], rel=1e-3)
    again = emg_driven(model, synthetic, env, ["A", "B", "C"], resolved, gains=got)
    for a in again.agreement():
        assert a.explained > 0.999999


def test_emg_informed_so_keeps_the_joint_equations(walk):
    import biomech as bm
    model, so, _ = walk
    g = DATA / "gait2392"
    k = [model.muscles.names.index(n) for n in ("tib_ant_r", "soleus_r", "rect_fem_r")]
    target = np.full((so.time.size, model.nm), np.nan)
    target[:, k] = 0.3

    def tracking(t):
        assert np.array_equal(t, so.time)
        return target

    dist = []
    for w in (1e-3, 1.0, 100.0):
        inf = bm.static_optimization(model, g / "subject01_walk1_ik.mot", g / "subject01_walk1_grf.xml",
                                     actuators=g / "gait2392_SO_Residual_Actuators.xml", t0=0.6, t1=1.0, lowpass=6.0,
                                     tracking=tracking, tracking_weight=w)
        assert not inf.flagged.any() and inf.violation.max() < 1e-6
        dist.append(float(np.sqrt(np.mean((inf.activation[:, k] - 0.3) ** 2))))
    plain = float(np.sqrt(np.mean((so.activation[:, k] - 0.3) ** 2)))
    assert dist[0] == pytest.approx(plain, abs=2e-3)
    assert plain > dist[1] > dist[2] and dist[2] < 0.5 * plain


@pytest.mark.parametrize("tendon", ["fully-activated", "compliant"])
def test_emg_informed_tendon_formulations(walk, tendon):
    import biomech as bm
    model, _, _ = walk
    g = DATA / "gait2392"
    k = [model.muscles.names.index(n) for n in ("tib_ant_r", "soleus_r", "rect_fem_r")]

    def tracking(t):
        e = np.full((t.size, model.nm), np.nan)
        e[:, k] = 0.25
        return e

    kw = dict(actuators=g / "gait2392_SO_Residual_Actuators.xml", reserves=10.0, t0=0.6, t1=0.9, lowpass=6.0,
              tendon=tendon)
    args = (model, g / "subject01_walk1_ik.mot", g / "subject01_walk1_grf.xml")
    plain = bm.static_optimization(*args, **kw)
    informed = bm.static_optimization(*args, **kw, tracking=tracking, tracking_weight=10.0)
    assert not informed.flagged.any() and informed.violation.max() < 1e-6
    d_plain = np.sqrt(np.mean((plain.activation[:, k] - 0.25) ** 2))
    d_inf = np.sqrt(np.mean((informed.activation[:, k] - 0.25) ** 2))
    assert d_inf < 0.6 * d_plain


def test_ja1_sprint_emg_against_rigid_and_informed(tmp_path):
    """The shipped sprint: 11 mapped channels on JA1_optimized (80 Millard muscles), the right
    stance phase (right foot strike 0.352 s to foot off 0.476 s, C3D events on the IK's clock)."""
    import json

    import biomech as bm
    from biomech.tools.emg import emg_analysis
    model = bm.load_model(SPRINT / "JA1_optimized.osim")
    r = emg_analysis(model, SPRINT / "JA1Gait35_ik.mot", SPRINT / "JA1Gait35_external_forces.xml",
                     SPRINT / "JA1Gait35.c3d", SPRINT / "JA1Gait35_emg_map.toml", tmp_path, "JA1Gait35",
                     t0=0.34, t1=0.49, reserves=10.0, formulations=("rigid",), informed=True, informed_weight=1.0)
    names = {p.name for p in r.paths}
    assert {"JA1Gait35_emg_envelopes.sto", "JA1Gait35_emg_onoff.sto", "JA1Gait35_emg_map.json",
            "JA1Gait35_emg_comparison.csv", "JA1Gait35_emg_driven_moments.sto", "JA1Gait35_emg_driven.json",
            "JA1Gait35_rigid_emg_informed_activation.sto"} <= names
    mapped = json.loads((tmp_path / "JA1Gait35_emg_map.json").read_text())
    assert mapped["MHAMS"] == ["semimem_r", "semiten_r"] and "AddMagnus" not in mapped
    rows = (tmp_path / "JA1Gait35_emg_comparison.csv").read_text().splitlines()
    assert len(rows) == 1 + 2 * 16                     # header, 16 mapped muscles, plain and informed
    plain, informed = r.solutions["rigid"], r.solutions["rigid+emg"]
    assert not informed.flagged.any() and informed.violation.max() < 1e-6      # the joint equations stay
    resolved = r.emg_map.resolve(model.muscles.names)
    k = [i for idx in resolved.values() for i in idx]
    targets = excitation_targets(r.envelopes, r.processed.labels, resolved, model.nm)[:, k]
    assert np.sqrt(np.mean((informed.activation[:, k] - targets) ** 2)) < \
        np.sqrt(np.mean((plain.activation[:, k] - targets) ** 2))
    d = json.loads((tmp_path / "JA1Gait35_emg_driven.json").read_text())
    assert {c["coordinate"] for c in d["coordinates"]} >= {"hip_flexion_r", "knee_angle_r", "ankle_angle_r"}
    assert all(np.isfinite(c["rms_Nm"]) for c in d["coordinates"])


def test_analyze_with_emg_from_the_command_line(tmp_path):
    """`biomech analyze ... --emg --emg-map`: the EMG files, the summary and the exit code."""
    import json

    from biomech.cli import main
    out = tmp_path / "sprint"
    code = main(["analyze", "--model", str(SPRINT / "JA1_optimized.osim"),
                 "--coordinates", str(SPRINT / "JA1Gait35_ik.mot"),
                 "--external-loads", str(SPRINT / "JA1Gait35_external_forces.xml"), "--tendon", "rigid",
                 "--t0", "0.34", "--t1", "0.46", "--reserves", "10", "--no-muscle-analysis", "--no-report",
                 "--emg", str(SPRINT / "JA1Gait35.c3d"), "--emg-map", str(SPRINT / "JA1Gait35_emg_map.toml"),
                 "--out", str(out)])
    s = json.loads((out / "summary.json").read_text())
    assert "emg" not in s["errors"], s["errors"].get("emg")
    assert set(s["files"]["emg"]) >= {"JA1Gait35_emg_envelopes.sto", "JA1Gait35_emg_comparison.csv",
                                      "JA1Gait35_emg_driven.json"}
    rigid = s["emg"]["formulations"]["rigid"]
    assert len(rigid["muscles"]) == 16 and -1 <= rigid["mean_correlation"] <= 1
    assert {c["coordinate"] for c in s["emg"]["driven"]["coordinates"]} >= {"knee_angle_r", "ankle_angle_r"}
    assert code == (0 if s["status"] == "ok" else 1)


def test_manifest_emg_keys_checked(tmp_path):
    from biomech.pipeline.config import trial_config
    base = dict(name="t", model="lowerlimb43", coordinates=str(DATA / "gait2392" / "subject01_walk1_ik.mot"))
    emap = str(SPRINT / "JA1Gait35_emg_map.toml")
    c = trial_config(dict(base, emg=str(SPRINT / "JA1Gait35.c3d"), emg_map=emap,
                          emg_processing={"envelope_cutoff": 10, "band": [20, 400]},
                          emg_calibration_window=[0.3, 0.8]))
    assert dict(c.emg_processing) == {"envelope_cutoff": 10, "band": (20, 400)}
    assert "emg" in c.input_files() and "emg_map" in c.input_files()     # in the fingerprint
    with pytest.raises(DataError, match="emg and emg_map go together"):
        trial_config(dict(base, emg=str(SPRINT / "JA1Gait35.c3d")))
    with pytest.raises(DataError, match=r"emg_processing: unknown setting\(s\) cutoff"):
        trial_config(dict(base, emg=str(SPRINT / "JA1Gait35.c3d"), emg_map=emap, emg_processing={"cutoff": 6}))
    with pytest.raises(DataError, match=r"emg = .* should be a \.c3d or \.mot or \.sto or \.csv file"):
        trial_config(dict(base, emg="x.txt", emg_map=emap))
