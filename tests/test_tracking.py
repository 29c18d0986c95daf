"""Tracking (CMC) and residual reduction (RRA) against OpenSim 4.6 on the gait2392 walk, plus
identities: the FIR filter on sinusoids, the readers on the shipped files, flagged infeasible
intervals, and the round trip of the written states and controls through the forward tool.

References: tests/reference/data/rra_gait2392_walk.npz (make_rra.py) and
cmc_gait2392_walk_to_0.8.npz (make_cmc.py --t1 0.8). Short windows keep the tests fast."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from biomech.errors import DataError
from biomech.tools.load import read_actuators
from biomech.tracking.rra import adjust_mass_properties, average_residuals, rra
from biomech.tracking.cmc import Tracker
from biomech.tracking.kinematics import desired_kinematics, lowpass_fir
from biomech.io.cmc_setup import (read_control_constraints, read_control_steps, read_tracking_setup,
                                  read_tracking_tasks)
from biomech.io.external_loads import read_external_loads
from biomech.io.osim_adjust import write_adjusted_model
from biomech.io.storage import Table, read_storage
from biomech.tools.load import load_model

ROOT = Path(__file__).resolve().parents[1]
GAIT = ROOT / "data" / "gait2392"
REF = ROOT / "tests" / "reference" / "data"
RRA_REF = REF / "rra_gait2392_walk.npz"
CMC_REF = REF / "cmc_gait2392_walk_to_0.8.npz"


@pytest.fixture(scope="module")
def rra_ref():
    return np.load(RRA_REF)


@pytest.fixture(scope="module")
def skeleton():
    return load_model(GAIT / "subject01_simbody.osim", muscles=False)


@pytest.fixture(scope="module")
def loads():
    return read_external_loads(GAIT / "subject01_walk1_grf.xml")


def _opensim_rra_kinematics(ref) -> Table:
    """OpenSim 4.6's RRA kinematics (every row it wrote), the desired kinematics of its CMC."""
    return Table(path="rra_gait2392_walk.npz", name="OpenSim RRA", time=ref["q_full_time"],
                 labels=[str(n) for n in ref["q_names"]], data=ref["q_full_deg"], in_degrees=True)


def _rms_by_coordinate(model, time, q, ref_time, ref_names, ref_deg):
    """RMS difference per coordinate (deg for rotations, m for translations) of q (n, nq) in SI
    against a reference in degrees, interpolated at ``time``."""
    out = {}
    names = [str(n) for n in ref_names]
    for n in names:
        c = model.coord_index(n)
        r = np.interp(time, ref_time, ref_deg[:, names.index(n)])
        mine = np.rad2deg(q[:, c]) if model.coord_motion[c] == "rotational" else q[:, c]
        out[n] = float(np.sqrt(np.mean((mine - r) ** 2)))
    return out


# ------------------------------------------------------------------------------ identities
def test_fir_lowpass_passes_dc_and_low_frequencies_and_stops_high_ones():
    dt = 0.01
    t = np.arange(400) * dt
    slow = 2.0 + np.sin(2 * np.pi * 1.0 * t)
    fast = 0.5 * np.sin(2 * np.pi * 20.0 * t)
    y = lowpass_fir((slow + fast)[:, None], dt, 6.0)[:, 0]
    inner = slice(60, 340)  # away from the reflected ends
    assert np.abs(y[inner] - slow[inner]).max() < 0.01
    assert np.abs(lowpass_fir(np.full((200, 1), 3.0), dt, 6.0) - 3.0).max() < 1e-12


def test_held_first_order_activation_is_the_exact_solution(skeleton):
    """The closed form the CMC predictor uses against classical Runge-Kutta in 4000 steps, both
    branches (activation, deactivation), from below the minimum activation too, and the rate
    identity da/dt = f(a, u) at the end."""
    from biomech.muscle.activation import activation_derivative, held_activation, held_first_order_activation
    p = load_model(GAIT / "subject01_simbody.osim").muscles.params
    rng = np.random.default_rng(20261223)
    a0 = rng.uniform(0.0, 1.0, (6, p.n_muscles))
    a0[0] = 0.0  # below the minimum activation (0.01)
    u = rng.uniform(0.02, 1.0, (6, p.n_muscles))
    for dt in (1e-4, 0.003, 0.01, 0.03, 0.2):
        exact = held_first_order_activation(p, a0, u, dt)
        assert np.abs(exact - held_activation(p, a0, u, dt, "first_order", steps=4000)).max() < 1e-8, dt
        h = 1e-6
        rate = (held_first_order_activation(p, a0, u, dt + h) - held_first_order_activation(p, a0, u, dt - h)) / (2 * h)
        inside = exact > 0.0101  # the rate identity away from the minimum's kink
        f = activation_derivative(p, exact, u, "first_order")
        assert (np.abs(rate - f) / (1.0 + np.abs(f)))[inside].max() < 1e-5, dt


def test_held_first_order_activation_matches_the_lambert_w_form_to_round_off(skeleton):
    """The closed form's activation branch (solved by Newton's method on the log of the gap)
    against scipy's complex Lambert W of the same expression, over the whole range of
    activations, excitations and times a tracking run uses (and beyond: 1 s)."""
    from scipy.special import lambertw

    from biomech.muscle.activation import held_first_order_activation
    p = load_model(GAIT / "subject01_simbody.osim").muscles.params
    rng = np.random.default_rng(7)
    n = 4000
    a0 = np.concatenate([rng.uniform(0.01, 1.0, (n, p.n_muscles)), np.full((1, p.n_muscles), 0.01)])
    u = np.concatenate([rng.uniform(0.01, 1.0, (n, p.n_muscles)), np.ones((1, p.n_muscles))])
    u[:50] = a0[:50] + 10.0 ** rng.uniform(-15, -3, (50, p.n_muscles))  # just above the activation
    u = np.minimum(u, 1.0)
    dt = np.concatenate([10.0 ** rng.uniform(-6, 0, (n, 1)), np.full((1, 1), 0.03)])
    ta = np.asarray(p.activation_time_constant, float)
    c = 0.5 + 1.5 * u
    b, w0 = 1.5 / c, np.maximum(u - a0, 0.0)
    ref = u - (-lambertw(-b * w0 * np.exp(-b * w0 - dt / (ta * c))).real / b)
    ours = held_first_order_activation(p, a0, u, dt)
    up = u > a0
    assert up.sum() > 0.4 * up.size
    assert np.abs(ours - ref)[up].max() < 1e-14


def test_readers_on_the_shipped_files():
    tasks = read_tracking_tasks(GAIT / "gait2392_CMC_Tasks.xml")
    assert len(tasks) == 23
    gains = {t.coordinate: (t.kp, t.kv) for t in tasks}
    assert gains.pop("subtalar_angle_r") == (1600.0, 80.0)  # the shipped file's one exception
    assert set(gains.values()) == {(100.0, 20.0)}
    rra_tasks = {t.coordinate: t for t in read_tracking_tasks(GAIT / "gait2392_RRA_Tasks.xml")}
    assert rra_tasks["pelvis_ty"].weight == 5.0 and rra_tasks["lumbar_extension"].weight == 50.0
    bounds = read_control_constraints(GAIT / "gait2392_CMC_ControlConstraints.xml")
    assert bounds["mtp_angle_l_reserve"] == (-1.0, 1.0) and bounds["lumbar_extension_reserve"] == (-1000.0, 1000.0)
    cmc = read_tracking_setup(GAIT / "subject01_Setup_CMC.xml")
    assert cmc.tool == "CMCTool" and cmc.interval == 0.01 and cmc.use_fast_target and cmc.lowpass < 0
    rra_setup = read_tracking_setup(GAIT / "subject01_Setup_RRA.xml")
    assert rra_setup.tool == "RRATool" and rra_setup.interval == 0.001 and rra_setup.adjust_com
    assert rra_setup.adjusted_com_body == "torso" and rra_setup.lowpass == 6.0
    with pytest.raises(DataError, match="not found"):
        read_tracking_tasks(GAIT / "no_such_tasks.xml")


# ------------------------------------------------------------------------------ RRA
def test_rra_residuals_and_torso_adjustment_match_opensim(skeleton, loads, rra_ref):
    kin = desired_kinematics(skeleton, read_storage(GAIT / "subject01_walk1_ik.mot"), lowpass=6.0)
    acts = read_actuators(GAIT / "gait2392_RRA_Actuators.xml", skeleton)
    res = average_residuals(skeleton, kin, loads, acts, 0.5, 2.0)
    # OpenSim 4.6 (opensim_rra.log): before adjusting, FX=-3.60789 FY=-0.427828 FZ=-0.477378
    # MX=11.1573 MY=-4.31252 MZ=-6.65037
    opensim = dict(FX=-3.60789, FY=-0.427828, FZ=-0.477378, MX=11.1573, MY=-4.31252, MZ=-6.65037)
    for k, v in opensim.items():
        assert res[k] == pytest.approx(v, abs=2e-4), k
    adj = adjust_mass_properties(skeleton, res, "torso")
    assert np.abs(adj.com_before - rra_ref["torso_com_before"]).max() < 1e-12
    assert np.abs(adj.com_after - rra_ref["torso_com_after"]).max() < 1e-6  # m (the goal: 1 mm)
    assert adj.mass_change == pytest.approx(-0.427828 / -9.80665, abs=1e-5)


def test_rra_tracking_short_window_follows_opensim_kinematics(skeleton, loads, rra_ref, tmp_path):
    kin = desired_kinematics(skeleton, read_storage(GAIT / "subject01_walk1_ik.mot"), lowpass=6.0)
    acts = read_actuators(GAIT / "gait2392_RRA_Actuators.xml", skeleton)
    out = rra(skeleton, kin, loads, acts, t0=0.5, t1=0.6, com_window=(0.5, 2.0),
              tasks=read_tracking_tasks(GAIT / "gait2392_RRA_Tasks.xml"),
              control_bounds=read_control_constraints(GAIT / "gait2392_RRA_ControlConstraints.xml"),
              steps=read_control_steps(GAIT / "gait2392_RRA_ControlConstraints.xml"))
    assert not out.tracking.flagged.any()
    sim = out.tracking.simulation
    rms = _rms_by_coordinate(skeleton, sim.time, sim.q, rra_ref["q_full_time"], rra_ref["q_names"],
                             rra_ref["q_full_deg"])
    worst = max(rms, key=rms.get)
    assert rms[worst] < 0.5, (worst, rms[worst])
    paths = out.write(tmp_path, "walk_RRA")
    for key in ("states", "q", "forces", "controls", "pErr", "avgResiduals"):
        assert Path(paths[key]).exists(), key
    model_path = write_adjusted_model(GAIT / "subject01_simbody.osim", tmp_path / "adjusted.osim",
                                      mass_centers={"torso": out.adjustment.com_after})
    again = load_model(model_path, muscles=False)
    torso = next(b for b in again.spec.bodies if b.name == "torso")
    assert np.abs(torso.com - out.adjustment.com_after).max() < 1e-15


def test_rra_whole_stride_matches_opensim_kinematics_and_residuals(skeleton, loads, rra_ref):
    """OpenSim 4.6's RRATool on the shipped setup (0.5-2.0 s, 1500 intervals of 1 ms): the
    adjusted kinematics on every coordinate (measured: at most 0.017 deg RMS, mtp_angle_l; with
    the QP set up at the current state moving with the desired accelerations instead of
    OpenSim's desired state plus the errors, the toes were 0.81 deg off and the ankles 0.47) and
    the final average residuals (measured within 0.012 N m of OpenSim's)."""
    kin = desired_kinematics(skeleton, read_storage(GAIT / "subject01_walk1_ik.mot"), lowpass=6.0)
    acts = read_actuators(GAIT / "gait2392_RRA_Actuators.xml", skeleton)
    constraints = GAIT / "gait2392_RRA_ControlConstraints.xml"
    out = rra(skeleton, kin, loads, acts, t0=0.5, t1=2.0, tasks=read_tracking_tasks(GAIT / "gait2392_RRA_Tasks.xml"),
              control_bounds=read_control_constraints(constraints), steps=read_control_steps(constraints))
    assert not out.tracking.flagged.any()
    sim = out.tracking.simulation
    rms = _rms_by_coordinate(skeleton, sim.time, sim.q, rra_ref["q_full_time"], rra_ref["q_names"],
                             rra_ref["q_full_deg"])
    worst = max(rms, key=rms.get)
    assert rms[worst] < 0.05, (worst, rms[worst])
    theirs = dict(zip([str(n) for n in rra_ref["avg_residual_names"]], rra_ref["avg_residuals"]))
    for k, v in theirs.items():
        assert out.residuals_after[k] == pytest.approx(v, abs=0.03), (k, out.residuals_after[k], v)


# ------------------------------------------------------------------------------ CMC
@pytest.fixture(scope="module")
def cmc_model(rra_ref, tmp_path_factory):
    """OpenSim 4.6's RRA-adjusted model: the scaled model with its torso mass centre moved."""
    path = write_adjusted_model(GAIT / "subject01_simbody.osim", tmp_path_factory.mktemp("cmc") / "adjusted.osim",
                                mass_centers={"torso": rra_ref["torso_com_after"]})
    return load_model(path)


def _cmc_tracker(model, rra_ref, loads, **kw):
    kin = desired_kinematics(model, _opensim_rra_kinematics(rra_ref))
    acts = read_actuators(GAIT / "gait2392_CMC_Actuators.xml", model)
    constraints = GAIT / "gait2392_CMC_ControlConstraints.xml"
    return Tracker(model, kin, loads, actuators=acts, tasks=read_tracking_tasks(GAIT / "gait2392_CMC_Tasks.xml"),
                   bounds=read_control_constraints(constraints), steps=read_control_steps(constraints), **kw)


def test_cmc_short_window_tracks_without_flags_and_writes_opensim_files(cmc_model, rra_ref, loads, tmp_path):
    tracker = _cmc_tracker(cmc_model, rra_ref, loads)
    res = tracker.run(0.5, 0.6)
    # OpenSim's start: the muscle states from a 0.03 s window, tracking from t0 + 0.03
    assert res.interval_start[0] == pytest.approx(0.53) and res.interval_start.size == 7
    assert not res.flagged.any() and res.violation.max() < 1e-5
    perr = np.abs(res.position_error)
    rot = np.array([cmc_model.coord_motion[cmc_model.coord_index(n)] == "rotational" for n in res.task_names])
    # OpenSim 4.6's pErr RMS over 0.53-0.8 s: every coordinate within 0.23 deg but the toes
    # (mtp_angle_r 5.3 deg, mtp_angle_l 1.3 deg: 1 N m reserves on the lightest segment)
    mtp = np.array(["mtp" in n for n in res.task_names])
    rms = np.sqrt(np.mean(perr ** 2, axis=0))
    assert np.rad2deg(rms[rot & ~mtp]).max() < 0.5 and perr[:, ~rot].max() < 0.0005
    assert np.rad2deg(rms[mtp]).max() < 6.0
    assert np.all((res.simulation.activation >= 0) & (res.simulation.activation <= 1))
    paths = res.write(tmp_path, "walk")
    for key in ("states", "controls", "forces", "q", "pErr"):
        assert Path(paths[key]).exists()
    ctrl = read_storage(paths["controls"])
    assert len(ctrl.labels) == cmc_model.nm + tracker.na


def test_infeasible_interval_is_flagged_with_its_violation(cmc_model, rra_ref, loads):
    # residuals and reserves clamped to zero: the muscles alone cannot hold the pelvis
    names = [a.name for a in read_actuators(GAIT / "gait2392_CMC_Actuators.xml", cmc_model).actuators]
    tracker = _cmc_tracker(cmc_model, rra_ref, loads)
    tracker.lo[tracker.nm:] = 0.0
    tracker.hi[tracker.nm:] = 0.0
    x = tracker.fm.initial_state(tracker.kin.q(0.5), tracker.kin.u(0.5))
    _, status, violation, _, _ = tracker.control(0.5, x)
    assert status == "least-squares" and violation > 1.0, (status, violation, names[:3])


def test_written_states_and_controls_restart_the_forward_simulation(cmc_model, rra_ref, loads, tmp_path):
    """The written controls (held excitations as steps) and the written initial state restart the
    forward simulation to the tracked trajectory: exactly with the fixed-step plant (the same
    step grid), within the integrator's tolerance with the adaptive BDF plant."""
    from biomech.tools.forward import read_controls
    from biomech.forward.dynamics import ForwardModel
    from biomech.forward.integrate import integrate
    from biomech.forward.state import initial_values_from_table

    acts = read_actuators(GAIT / "gait2392_CMC_Actuators.xml", cmc_model)
    # semi-implicit: the replay is one run over the whole span whose Jacobian refresh schedule
    # (numerics/hybrid.py) crosses the tracker's 10 ms interval boundaries: measured 2.5e-9 over
    # 0.53-0.56 s on the native tendons, 0 on the fully-activated ones
    for tendon, method, tol in (("native", "semi-implicit", 1e-6), ("fully-activated", "semi-implicit", 1e-6),
                                ("native", "BDF", 2e-2)):
        tracker = _cmc_tracker(cmc_model, rra_ref, loads, tendon=tendon, method=method, step=0.001)
        res = tracker.run(0.5, 0.56)
        assert not res.flagged.any(), tendon
        paths = res.write(tmp_path / f"{tendon}_{method}", "walk")
        states = read_storage(paths["states"])
        fm = ForwardModel(cmc_model, read_controls(paths["controls"]), tendon=tendon, external_loads=loads,
                          actuators=acts)
        q, v, a, lm, ft = initial_values_from_table(cmc_model, states, res.time[0])
        fa = tendon == "fully-activated"
        x0 = fm.initial_state(q, v, activation=a, fiber_length=None if fa else lm,
                              tendon_state=ft[fm.muscles.stateful] if fa else None)
        assert np.abs(x0 - res.simulation.x[0]).max() < 1e-9
        t = res.simulation.time
        if method == "semi-implicit":
            out = integrate(fm, x0, t[0], t[-1], method=method, step=tracker.step,
                            jacobian_interval=tracker.substeps, t_eval=t)
        else:
            out = integrate(fm, x0, t[0], t[-1], method=method, rtol=tracker.rtol, atol=tracker.rtol * 1e-2, t_eval=t)
        err = np.abs(out.x - res.simulation.x).max()
        assert err < tol, (tendon, method, err)


MUSCLE_GROUPS = {
    "quadriceps": ("rect_fem", "vas_med", "vas_int", "vas_lat"),
    "hamstrings": ("semimem", "semiten", "bifemlh", "bifemsh"),
    "triceps surae": ("med_gas", "lat_gas", "soleus"),
    "tibialis anterior": ("tib_ant",),
    "gluteals": ("glut_max1", "glut_max2", "glut_max3", "glut_med1", "glut_med2", "glut_med3", "glut_min1",
                 "glut_min2", "glut_min3"),
    "iliopsoas": ("iliacus", "psoas"),
}


def compare_with_opensim_cmc(model, res, ref) -> dict:
    """Per lower-limb group and side: RMS force difference over the window relative to OpenSim's
    group peak force, and the correlation of the group's summed activations; per coordinate the
    RMS difference of the kinematics (deg or m) and OpenSim's own pErr RMS."""
    sim = res.simulation
    t = np.round(ref["force_time"], 10)
    keep = t <= sim.time[-1] + 1e-9
    t = t[keep]
    k = np.searchsorted(np.round(sim.time, 10), t)
    assert np.allclose(sim.time[k], t)
    fnames = [str(n) for n in ref["force_names"]]
    snames = [str(n) for n in ref["states_names"]]
    out = {"groups": {}}
    for group, members in MUSCLE_GROUPS.items():
        for side in ("r", "l"):
            names = [f"{m}_{side}" for m in members]
            idx = [model.muscles.names.index(n) for n in names]
            ours_f = sim.tendon_force[k][:, idx].sum(axis=1)
            os_f = ref["force"][keep][:, [fnames.index(n) for n in names]].sum(axis=1)
            ours_a = sim.activation[k][:, idx].sum(axis=1)
            os_a = ref["states"][keep][:, [snames.index(f"/forceset/{n}/activation") for n in names]].sum(axis=1)
            # a group at its activation floor in either run has no correlation (NaN); its RMS
            # activation difference (summed over the group) says how far apart they are
            flat = min(ours_a.std(), os_a.std()) < 1e-6
            corr = float("nan") if flat else float(np.corrcoef(ours_a, os_a)[0, 1])
            out["groups"][f"{group} {side}"] = (float(np.sqrt(np.mean((ours_f - os_f) ** 2)) / os_f.max()), corr)
            out.setdefault("activation_rms", {})[f"{group} {side}"] = float(np.sqrt(np.mean((ours_a - os_a) ** 2)))
    qn = [str(n) for n in ref["kin_q_names"]]
    out["q_rms"] = _rms_by_coordinate(model, sim.time[k], sim.q[k], t, qn, ref["kin_q"][keep])
    pn = [str(n) for n in ref["perr_names"]]
    out["opensim_perr_rms"] = {n: float(np.sqrt(np.mean(ref["perr"][:, i] ** 2)))
                               for i, n in enumerate(pn)}
    return out


CMC_WINDOWS = {  # reference file: (t0, t1) of OpenSim's run (it tracks from t0 + 0.03 s)
    CMC_REF: (0.5, 0.8),
    REF / "cmc_gait2392_walk_from_1.35_to_1.6.npz": (1.35, 1.6),
}


@pytest.mark.parametrize("ref_file", list(CMC_WINDOWS), ids=["0.5-0.8 s", "1.35-1.6 s"])
def test_cmc_against_opensim(cmc_model, rra_ref, loads, ref_file):
    """Against OpenSim 4.6's CMC on two windows (its 0.03 s of initial muscle states, then the
    10 ms intervals; 0.5-0.8 s: left stance, right swing to heel strike, the window the loop was
    developed on; 1.35-1.6 s: right swing and left stance, not developed on): tracking errors,
    muscle-group forces (RMS difference within 25% of OpenSim's group peak) and activations
    (correlation >= 0.8)."""
    ref = np.load(ref_file)
    res = _cmc_tracker(cmc_model, rra_ref, loads).run(*CMC_WINDOWS[ref_file])
    assert not res.flagged.any()
    cmp = compare_with_opensim_cmc(cmc_model, res, ref)
    perr = _perr_rms_deg(cmc_model, res)
    theirs = {n: float(np.rad2deg(v)) if cmc_model.coord_motion[cmc_model.coord_index(n)] == "rotational"
              else 1e3 * v for n, v in cmp["opensim_perr_rms"].items()}
    for name, (force_rel, corr) in cmp["groups"].items():
        print(f"{name:22s} force RMS / peak {force_rel:.3f}  activation correlation {corr:.3f}")
    print({n: (round(perr[n], 2), round(theirs[n], 2)) for n in perr})
    # tracking: every coordinate but the toes within 1 deg (1 mm) RMS and within 0.3 of OpenSim's
    # own pErr (measured: 0.5-0.8 s at most 0.30 deg against OpenSim's 0.23; 1.35-1.6 s knee_r
    # 0.81 against OpenSim's 0.83). The toes (1 N m reserves on the lightest segment) stay at
    # OpenSim's level: 5.3 / 2.7 deg against 5.3 / 1.3, and 6.8 / 11.5 against 4.5 / 10.4
    body = [n for n in perr if "mtp" not in n]
    assert max(perr[n] for n in body) < 1.0, perr
    assert max(perr[n] - theirs[n] for n in body) < 0.3, (perr, theirs)
    assert max(perr[n] - 1.6 * theirs[n] for n in perr if "mtp" in n) < 1.5, (perr, theirs)
    forces = {n: f for n, (f, _) in cmp["groups"].items()}
    corr = {n: c for n, (_, c) in cmp["groups"].items()}
    # measured: every group within 0.14 of OpenSim's peak (0.5-0.8 s tibialis anterior r 0.139,
    # 1.35-1.6 s gluteals r 0.10); correlations >= 0.84
    assert max(forces.values()) < 0.25, forces
    assert min(c for c in corr.values() if np.isfinite(c)) >= 0.8, corr
    # a group whose activations sit at the 0.02 floor all along in our run (the left quadriceps
    # over 0.5-0.8 s, the right over 1.35-1.6 s) has no correlation: OpenSim's IPOPT stops at its
    # convergence criterion of 0.1 (the shipped setup) and leaves bumps up to 0.05 there, a slightly
    # costlier point than the exact optimum daqp finds; their summed activations differ < 0.04 RMS
    flat = [n for n, c in corr.items() if not np.isfinite(c)]
    assert len(flat) <= 1 and all(cmp["activation_rms"][n] < 0.04 for n in flat), (flat, cmp["activation_rms"])


def _perr_rms_deg(model, res) -> dict:
    """RMS position error per task over the run (deg for rotations, mm for translations)."""
    rms = np.sqrt(np.mean(res.position_error ** 2, axis=0))
    return {n: float(np.rad2deg(v) if model.coord_motion[model.coord_index(n)] == "rotational" else 1e3 * v)
            for n, v in zip(res.task_names, rms)}
