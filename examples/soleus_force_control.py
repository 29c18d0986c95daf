"""Closed-loop control of the soleus tendon force with the closed-form MTU (issue 12).

Two controllers from :mod:`biomech.control` (feedback linearization of the closed-form MTU
with a PI outer loop; PI with model-based feed-forward) run at 1 kHz against two plants (the
closed-form MTU itself; the full compliant MTU with first-order activation dynamics in front)
for the soleus of gait2392 (``soleus_r``, Thelen2003 parameters):

(a) an in-silico dynamometer: the MTU held at the length of three ankle angles (5, 10 and 15
    degrees of dorsiflexion, where the soleus can reach 86 to 91 % of F0 isometrically); from a
    5 % F0 baseline, smoothed steps (quintic, 0.15 s rise) and ramps (0.75 s up, 0.5 s down) to
    20, 50 and 80 % of F0;
(b) walking: the MTU length and speed of the sample walk (subject01_walk1, 0.5 to 2.0 s) and
    the soleus force of the compliant static-optimization solution of the same trial as target.

Writes figures and ``summary.json`` to results/soleus_force_control/ and prints the RMS
tracking errors in % of F0. Run with ``python examples/soleus_force_control.py``.
"""
from __future__ import annotations

import json
import time
from pathlib import Path

import numpy as np

import biomech as bm
from biomech.control import (ActivationStage, ClosedFormMTU, MTUPlant, MTUTrajectory,
                             closed_form_affine, compliant_linearization, feedback_linearization,
                             pi_feedforward, simulate_closed_loop)
from biomech.muscle.tendon import damped_tendon

ROOT = Path(__file__).resolve().parents[1]
DATA = ROOT / "data" / "gait2392"
OUT = ROOT / "results" / "soleus_force_control"

MUSCLE = "soleus_r"
DT = 1e-3                      # 1 kHz loop
ANGLES_DEG = (5.0, 10.0, 15.0)
LEVELS = (0.2, 0.5, 0.8)       # of F0
BASELINE = 0.05                # of F0
DURATION = 2.0                 # s, each dynamometer trial
STEP_ON, STEP_OFF, STEP_RISE = 0.25, 1.25, 0.15
RAMP_UP, RAMP_TOP, RAMP_DOWN_END = (0.25, 1.0), 1.25, 1.75
WALK = (0.5, 2.0)
CONTROLLERS = ("feedback-linearization", "pi-feedforward")
PLANTS = ("damped", "compliant")
#: What the issue asks, in % of F0 RMS
THRESHOLDS = {"damped": 1.0, "compliant": 5.0}


def load():
    return bm.load_model(DATA / "subject01_simbody.osim")


def _smooth_step(t, t_on, rise):
    s = np.clip((t - t_on) / rise, 0.0, 1.0)
    value = s ** 3 * (10.0 - 15.0 * s + 6.0 * s * s)
    rate = np.where((t > t_on) & (t < t_on + rise), 30.0 * s * s * (1.0 - s) ** 2 / rise, 0.0)
    return value, rate


def _ramp(t, t_a, t_b):
    value = np.clip((t - t_a) / (t_b - t_a), 0.0, 1.0)
    rate = np.where((t > t_a) & (t < t_b), 1.0 / (t_b - t_a), 0.0)
    return value, rate


def dynamometer_cases(model, muscle=MUSCLE, angles_deg=ANGLES_DEG, levels=LEVELS, duration=DURATION):
    """The dynamometer protocol as one :class:`MTUTrajectory` with a column per case.

    Returns ``(cases, trajectory, params)``: ``cases`` a list of dicts (angle_deg, profile
    'step' or 'ramp', level) in column order; ``params`` the muscle's parameters repeated once
    per column (each case is simulated as its own copy of the muscle)."""
    i = model.muscles.index(muscle)
    j = model.coord_names.index("ankle_angle_r")
    f0 = float(model.muscles.params.max_isometric_force[i])
    t = np.round(np.arange(0.0, duration + 0.5 * DT, DT), 12)
    cases, lengths, forces, rates = [], [], [], []
    for deg in angles_deg:
        q = np.array(model.default_q(), float)
        q[j] = np.deg2rad(deg)
        l_mt = float(bm.muscle_geometry(model, q).lengths[i])
        for level in levels:
            up, r_up = _smooth_step(t, STEP_ON, STEP_RISE)
            down, r_down = _smooth_step(t, STEP_OFF, STEP_RISE)
            ramp_up, rr_up = _ramp(t, *RAMP_UP)
            ramp_down, rr_down = _ramp(t, RAMP_TOP, RAMP_DOWN_END)
            for profile, shape, rate in (("step", up - down, r_up - r_down),
                                         ("ramp", ramp_up - ramp_down, rr_up - rr_down)):
                cases.append({"angle_deg": deg, "profile": profile, "level": level, "mtu_length": l_mt})
                lengths.append(np.full(t.size, l_mt))
                forces.append(f0 * (BASELINE + (level - BASELINE) * shape))
                rates.append(f0 * (level - BASELINE) * rate)
    L = np.array(lengths).T
    traj = MTUTrajectory(t, L, np.array(forces).T, mtu_speed=np.zeros_like(L), target_rate=np.array(rates).T)
    params = model.muscles.params.select([i] * len(cases))
    return cases, traj, params


def walking_case(model, muscle=MUSCLE, t0=WALK[0], t1=WALK[1]):
    """MTU length and speed of the sample walk and, as target, the muscle's force in the
    compliant static-optimization solution of the same trial. Returns
    ``(trajectory, params, so_result)``."""
    from biomech.numerics.coordinates import prepare_coordinates
    from biomech.io.storage import read_storage
    i = model.muscles.index(muscle)
    ik = DATA / "subject01_walk1_ik.mot"
    coords = prepare_coordinates(model, read_storage(ik), t0, t1, 6.0)
    geo = bm.muscle_geometry(model, coords.q, coords.v)
    so = bm.static_optimization(
        model, ik, DATA / "subject01_walk1_grf.xml", actuators=DATA / "gait2392_SO_Residual_Actuators.xml",
        t0=t0, t1=t1, lowpass=6.0, reserves=10.0, tendon="compliant")
    if not np.allclose(so.time, coords.time, atol=1e-9):
        raise RuntimeError("static optimization frames differ from the coordinate frames")
    traj = MTUTrajectory(coords.time, geo.lengths[:, i], so.muscle_force[:, i], mtu_speed=geo.speeds[:, i])
    return traj, model.muscles.params.select([i]), so


def make_controller(kind, params, plant):
    """The controller ``kind`` on the closed-form model of ``params``, with an activation stage
    when the plant has activation dynamics (default gains)."""
    model = ClosedFormMTU(params, scalar=False)
    stage = ActivationStage(params, DT) if plant == "compliant" else None
    build = feedback_linearization if kind == "feedback-linearization" else pi_feedforward
    return build(model, dt=DT, stage=stage)


def run_cases(params, traj, controllers=CONTROLLERS, plants=PLANTS, anti_windup=True):
    """{(controller, plant): ClosedLoopResult} for every combination."""
    out = {}
    for plant_kind in plants:
        for kind in controllers:
            ctl = make_controller(kind, params, plant_kind)
            ctl.anti_windup = anti_windup
            out[kind, plant_kind] = simulate_closed_loop(ctl, MTUPlant(params, plant_kind), traj, dt=DT)
    return out


# -----------------------------------------------------------------------------------------
# exactness, linearization, step cost
# -----------------------------------------------------------------------------------------
def exactness(params, n=2000, seed=0):
    """Largest |affine - damped_tendon| / max(1, |dF/dt|) over random soleus states."""
    rng = np.random.default_rng(seed)
    l_mt = rng.uniform(0.27, 0.32, n)[:, None]
    v_mt = rng.uniform(-0.3, 0.3, n)[:, None]
    a = rng.uniform(0.0, 1.0, n)[:, None]
    F = rng.uniform(-0.05, 1.2, n)[:, None]
    ref, _ = damped_tendon(params, l_mt, v_mt, a, F)
    form = closed_form_affine(params, l_mt, v_mt, F)
    generic = np.max(np.abs(form.derivative_at_activation(a) - ref) / np.maximum(1.0, np.abs(ref)))
    m = ClosedFormMTU(params)
    fused = max(abs(m.derivative(float(l_mt[k, 0]), float(v_mt[k, 0]), float(a[k, 0]), float(F[k, 0])) - ref[k, 0])
                / max(1.0, abs(ref[k, 0])) for k in range(min(n, 500)))
    return {"states": n, "affine_vs_damped_tendon": float(generic), "fused_scalar_vs_damped_tendon": float(fused)}


def linearization_check(params, n=2000, seed=1, h=1e-6):
    """Largest relative difference of the compliant linearization against central differences
    at smooth states (forward and backward differences agree to 1e-4)."""
    from biomech.muscle.tendon import compliant_tendon
    rng = np.random.default_rng(seed)
    l_mt = rng.uniform(0.27, 0.32, n)[:, None]
    v_mt = rng.uniform(-0.3, 0.3, n)[:, None]
    a = rng.uniform(0.02, 0.99, n)[:, None]
    F = rng.uniform(0.01, 1.2, n)[:, None]
    lin = compliant_linearization(params, l_mt, v_mt, a, F)
    f = lambda aa, ff: compliant_tendon(params, l_mt, v_mt, aa, ff)[0]  # noqa: E731
    out = {"states": n}
    for key, fp, fm, an in (("d_activation", f(a + h, F), f(a - h, F), lin.d_activation),
                            ("d_force", f(a, F + h), f(a, F - h), lin.d_force)):
        d0 = lin.derivative
        fwd, bwd, cen = (fp - d0) / h, (d0 - fm) / h, (fp - fm) / (2 * h)
        smooth = np.abs(fwd - bwd) <= 1e-4 * np.maximum(1.0, np.abs(cen))
        rel = np.abs(an - cen) / np.maximum(1.0, np.abs(cen))
        out[key] = {"max_relative_difference": float(rel[smooth].max()),
                    "median_relative_difference": float(np.median(rel[smooth])),
                    "smooth_states": int(smooth.sum())}
    return out


def leg_muscles(model):
    """The 43 muscles of the right leg of gait2392 (the right-side muscles but the trunk's)."""
    trunk = ("ercspn", "intobl", "extobl")
    return [n for n in model.muscles.names if n.endswith("_r") and not n.startswith(trunk)]


def step_cost(model, repeats=5, n=2000):
    """Wall time of one loop tick (controller + closed-form plant step, 1 ms, ROS2) [us]:
    one soleus on Python floats, and the 43 right-leg muscles as (43,) arrays; medians."""
    i = model.muscles.index(MUSCLE)
    one = model.muscles.params.select([i])
    names = leg_muscles(model)
    many = model.muscles.params.select(names)
    q = np.array(model.default_q(), float)
    geo = bm.muscle_geometry(model, q)
    idx = [model.muscles.index(n) for n in names]
    out = {"n_leg_muscles": len(names)}
    for kind, build in (("feedback-linearization", feedback_linearization), ("pi-feedforward", pi_feedforward)):
        # one muscle, scalar
        ctl = build(ClosedFormMTU(one), dt=DT)
        plant = MTUPlant(one, "damped", scalar=True)
        l = float(geo.lengths[i])
        f0 = plant.f0
        F = 0.3
        plant.reset(F, 0.3)
        ctl.reset(activation=0.3)
        L, V = (l, l), (0.0, 0.0)

        def tick():
            u = ctl(l, 0.0, plant.force * f0, F * f0, 0.0)
            plant.step(u, L, V, DT)
        out[kind] = {"one_muscle_us": _median_us(tick, repeats, n)}
        # 43 muscles, arrays
        ctl = build(ClosedFormMTU(many), dt=DT)
        plant = MTUPlant(many, "damped")
        l43 = geo.lengths[idx]
        v43 = np.zeros(len(idx))
        a43 = np.full(len(idx), 0.3)
        F43 = _equilibrium(plant, l43, a43)          # a feasible target: the isometric force at a = 0.3
        plant.reset(F43, a43)
        ctl.reset(activation=a43)
        f043 = plant.f0
        tgt = F43 * f043
        L43, V43 = np.stack([l43, l43]), np.stack([v43, v43])

        def tick43():
            u = ctl(l43, v43, plant.force * f043, tgt, v43)
            plant.step(u, L43, V43, DT)
        us = _median_us(tick43, repeats, max(n // 10, 100))
        out[kind]["leg_43_us"] = us
        out[kind]["leg_43_us_per_muscle"] = us / len(idx)
    return out


def _equilibrium(plant, l_mt, a, iterations=200):
    """Tendon force at which dF/dt = 0 for the closed-form plant at fixed length (bisection)."""
    lo, hi = np.zeros_like(a), np.full_like(a, 2.0)
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        grow = plant.force_rate(l_mt, 0 * l_mt, a, mid) > 0
        lo, hi = np.where(grow, mid, lo), np.where(grow, hi, mid)
    return 0.5 * (lo + hi)


def _median_us(fn, repeats, n):
    for _ in range(min(n, 200)):
        fn()
    samples = []
    for _ in range(repeats):
        t = time.perf_counter()
        for _ in range(n):
            fn()
        samples.append((time.perf_counter() - t) / n * 1e6)
    return float(np.median(samples))


# -----------------------------------------------------------------------------------------
# figures
# -----------------------------------------------------------------------------------------
_COLORS = {"feedback-linearization": "tab:blue", "pi-feedforward": "tab:orange"}


def _plot_dynamometer(cases, results, plant, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    angles = sorted({c["angle_deg"] for c in cases})
    fig, axes = plt.subplots(len(angles), 4, figsize=(16, 3.0 * len(angles)), squeeze=False, sharex=True)
    for r, deg in enumerate(angles):
        for c_, profile in enumerate(("step", "ramp")):
            cols = [k for k, c in enumerate(cases) if c["angle_deg"] == deg and c["profile"] == profile]
            axf, axa = axes[r, c_], axes[r, 2 + c_]
            for kind in CONTROLLERS:
                res = results[kind, plant]
                for n_, k in enumerate(cols):
                    if kind == CONTROLLERS[0]:
                        axf.plot(res.time, res.target[:, k] / res.f0[k] * 100, "k--", lw=1,
                                 label="target" if n_ == 0 else None)
                    axf.plot(res.time, res.force[:, k] / res.f0[k] * 100, color=_COLORS[kind], lw=1.2,
                             label=kind if n_ == 0 else None)
                    axa.plot(res.time, res.activation_command[:, k], color=_COLORS[kind], lw=1.2,
                             label=f"{kind} (activation command)" if n_ == 0 else None)
                    if res.command_kind == "excitation":
                        axa.plot(res.time, res.command[:, k], color=_COLORS[kind], lw=0.6, alpha=0.5,
                                 label=f"{kind} (excitation)" if n_ == 0 else None)
            axf.set_title(f"{profile}s, ankle {deg:g} deg")
            axa.set_title(f"command, {profile}s, ankle {deg:g} deg")
            axf.set_ylabel("tendon force (% F0)")
            axa.set_ylabel("activation / excitation")
            axa.set_ylim(-0.05, 1.05)
    for ax in axes[-1]:
        ax.set_xlabel("time (s)")
    axes[0, 0].legend(fontsize=7)
    axes[0, 2].legend(fontsize=7)
    fig.suptitle(f"soleus on the in-silico dynamometer; plant: {results[CONTROLLERS[0], plant].plant}")
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


def _plot_walking(results, path):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, axes = plt.subplots(2, 2, figsize=(13, 6.5), sharex=True)
    for c_, plant in enumerate(PLANTS):
        axf, axa = axes[0, c_], axes[1, c_]
        for kind in CONTROLLERS:
            res = results[kind, plant]
            if kind == CONTROLLERS[0]:
                axf.plot(res.time, res.target[:, 0], "k--", lw=1.2, label="target (compliant SO)")
            axf.plot(res.time, res.force[:, 0], color=_COLORS[kind], lw=1.1,
                     label=f"{kind} ({res.rms_error()[0]:.2f} % F0 RMS)")
            axa.plot(res.time, res.activation_command[:, 0], color=_COLORS[kind], lw=1.1,
                     label=f"{kind} activation command")
            if res.command_kind == "excitation":
                axa.plot(res.time, res.command[:, 0], color=_COLORS[kind], lw=0.6, alpha=0.5,
                         label=f"{kind} excitation")
        axf.set_title(f"walking; plant: {results[CONTROLLERS[0], plant].plant}")
        axf.set_ylabel("soleus tendon force (N)")
        axa.set_ylabel("activation / excitation")
        axa.set_xlabel("time (s)")
        axa.set_ylim(-0.05, 1.05)
        axf.legend(fontsize=7)
        axa.legend(fontsize=7)
    fig.tight_layout()
    fig.savefig(path, dpi=90)
    plt.close(fig)


# -----------------------------------------------------------------------------------------
def _summary_rows(cases, results, walk_results):
    rows = []
    for k, c in enumerate(cases):
        row = {"case": f"{c['profile']} to {c['level'] * 100:.0f}% F0, ankle {c['angle_deg']:g} deg",
               "kind": "dynamometer", **{x: c[x] for x in ("angle_deg", "profile", "level")}}
        for (kind, plant), res in results.items():
            row[f"{kind}|{plant}"] = float(res.rms_error()[k])
        rows.append(row)
    if walk_results is not None:
        row = {"case": "walking (subject01_walk1, target: compliant SO soleus force)", "kind": "walking"}
        for (kind, plant), res in walk_results.items():
            row[f"{kind}|{plant}"] = float(res.rms_error()[0])
        rows.append(row)
    return rows


def _command_range(*result_sets):
    lo, hi = np.inf, -np.inf
    for rs in result_sets:
        for res in rs.values():
            lo = min(lo, float(res.command.min()), float(res.activation_command.min()))
            hi = max(hi, float(res.command.max()), float(res.activation_command.max()))
    return [lo, hi]


def run(out: Path = OUT, quick: bool = False, timing: bool = True) -> dict:
    """Run the protocol, write figures and summary.json to ``out``, return the summary.

    ``quick``: one ankle angle, the 20 and 80 % levels, and 0.5 to 1.1 s of walking (for the
    tests); ``timing``: measure the loop-tick cost."""
    tic = time.perf_counter()
    out = Path(out)
    out.mkdir(parents=True, exist_ok=True)
    model = load()
    angles, levels = ((10.0,), (0.2, 0.8)) if quick else (ANGLES_DEG, LEVELS)
    cases, traj, params = dynamometer_cases(model, angles_deg=angles, levels=levels)
    dyn = run_cases(params, traj)
    walk_t = (WALK[0], 1.1) if quick else WALK
    wtraj, wparams, _ = walking_case(model, t0=walk_t[0], t1=walk_t[1])
    walk = run_cases(wparams, wtraj)
    soleus = model.muscles.params.select([model.muscles.index(MUSCLE)])
    figures = {}
    for plant in PLANTS:
        name = f"dynamometer_{plant}.png"
        _plot_dynamometer(cases, dyn, plant, out / name)
        figures[f"dynamometer_{plant}"] = name
    _plot_walking(walk, out / "walking.png")
    figures["walking"] = "walking.png"
    summary = {
        "muscle": MUSCLE, "model": "gait2392 (subject01_simbody.osim)", "dt": DT,
        "f0": float(soleus.max_isometric_force[0]), "thresholds_percent_f0": THRESHOLDS,
        "protocol": {"angles_deg": list(angles), "levels": list(levels), "baseline": BASELINE,
                     "duration_s": DURATION, "step_rise_s": STEP_RISE, "walking_window_s": list(walk_t)},
        "controllers": list(CONTROLLERS), "plants": {p: dyn[CONTROLLERS[0], p].plant for p in PLANTS},
        "rms_error_percent_f0": _summary_rows(cases, dyn, walk),
        "max_error_percent_f0": {f"{k}|{p}": float(max(dyn[k, p].max_error().max(), walk[k, p].max_error().max()))
                                 for k, p in dyn},
        "command_range": _command_range(dyn, walk),
        "exactness": exactness(soleus, n=500 if quick else 2000),
        "linearization": linearization_check(soleus, n=500 if quick else 2000),
        "step_cost_us": step_cost(model, repeats=3 if quick else 7, n=500 if quick else 3000) if timing else None,
        "figures": figures, "out_dir": str(out), "quick": quick, "seconds": None,
    }
    summary["seconds"] = time.perf_counter() - tic
    (out / "summary.json").write_text(json.dumps(summary, indent=1))
    return summary


def main():
    s = run()
    keys = [f"{k}|{p}" for p in PLANTS for k in CONTROLLERS]
    print("RMS tracking error, % of F0 (" + ", ".join(keys) + ")")
    for row in s["rms_error_percent_f0"]:
        print(f"  {row['case']:<62s} " + "  ".join(f"{row[k]:6.3f}" for k in keys))
    print(f"commanded activation/excitation range: {s['command_range']}")
    print(f"affine form vs damped_tendon: {s['exactness']['affine_vs_damped_tendon']:.2e}; "
          f"linearization vs finite differences: "
          f"{s['linearization']['d_activation']['max_relative_difference']:.2e} (d/da), "
          f"{s['linearization']['d_force']['max_relative_difference']:.2e} (d/dF)")
    if s["step_cost_us"]:
        for k in CONTROLLERS:
            c = s["step_cost_us"][k]
            print(f"loop tick, {k}: one muscle {c['one_muscle_us']:.1f} us; 43 muscles {c['leg_43_us']:.0f} us "
                  f"({c['leg_43_us_per_muscle']:.1f} us per muscle)")
    print(f"done in {s['seconds']:.1f} s; results in {OUT}")


if __name__ == "__main__":
    main()
