"""Forward simulation of stiff and constrained models against OpenSim's Manager, at matched accuracy.

Cases (tests/reference/make_forward_free.py; the same model, initial state and zero excitation on
both sides, 0.5 s):

- ``jumper``: DynamicJumperModel on its 10 contact spheres, 8 couplers, 3 limit forces, 54 Thelen
  muscles, free pelvis;
- ``gait10dof``: gait10dof18musc (18 damped Millard muscles) hanging from a locked pelvis, the
  right knee swung past its range;
- ``gait2392``: subject01_simbody (92 Thelen muscles) hanging the same way.

OpenSim: ``Manager`` with RungeKuttaMerson at accuracy 1e-6 from the equilibrated initial state,
``Manager.integrate(0.5)`` timed (model building and initSystem not). biomech: ``simulate`` from
OpenSim's initial state (model in memory), BDF at the tolerance of ``RTOL``. The check line gives
both sides' errors against OpenSim's accuracy-1e-10 trajectory (tests/reference/data/
forward_free_<case>.npz): RMS and largest coordinate error over the free rotational coordinates,
and ours' cost breakdown (right-hand sides, Jacobians, their time).
"""
from __future__ import annotations

import warnings

import numpy as np
from harness import REPO, Entry, opensim

ORDER = 41
T1 = 0.5
OSIM_ACCURACY = 1e-6
#: ours' tolerance per case: the loosest (of 1e-5, 3e-6) whose error against the tight reference is
#: at most OpenSim's at accuracy 1e-6 (gait10dof at 1e-5: 0.003 deg RMS / 0.005 deg max against
#: OpenSim's 0.001 / 0.004; at 3e-6: 0.001 / 0.001)
RTOL = {"jumper": 1e-5, "gait10dof": 3e-6, "gait2392": 1e-5}
REF = REPO / "tests" / "reference" / "data"
MODELS = {"jumper": REPO / "data" / "jumper" / "DynamicJumperModel.osim",
          "gait10dof": REPO / "data" / "gait10dof18musc" / "gait10dof18musc.osim",
          "gait2392": REPO / "data" / "gait2392" / "subject01_simbody.osim"}


def _opensim_run(osim, case, ref):
    model = osim.Model(str(MODELS[case]))
    cs = model.getCoordinateSet()
    for name in ref["locked"]:
        cs.get(str(name)).setDefaultLocked(True)
    for name, value in zip(ref["pose_names"], ref["pose_values"]):
        cs.get(str(name)).setDefaultValue(float(value))
    for name, value in zip(ref["speed_names"], ref["speed_values"]):
        cs.get(str(name)).setDefaultSpeedValue(float(value))
    state = model.initSystem()
    muscles = model.getMuscles()
    for i in range(muscles.getSize()):
        muscles.get(i).setActivation(state, 0.05)
    model.equilibrateMuscles(state)
    names = list(ref["state_names"])
    result = {}

    def run():
        manager = osim.Manager(model)
        manager.setIntegratorMethod(osim.Manager.IntegratorMethod_RungeKuttaMerson)
        manager.setIntegratorAccuracy(OSIM_ACCURACY)
        s = osim.State(state)
        s.setTime(0.0)
        manager.initialize(s)
        manager.integrate(T1)
        table = manager.getStatesTable()
        result["time"] = np.array(table.getIndependentColumn())
        labels = list(table.getColumnLabels())
        data = table.getMatrix().to_numpy()
        result["q"] = np.column_stack([data[:, labels.index(n)] for n in names if n.endswith("/value")])
        result["names"] = [n for n in names if n.endswith("/value")]
    return run, result


def _errors(model, ref, time, values, value_names):
    """RMS and largest error [deg or mm] of the free coordinates over the reference's 1 kHz grid."""
    skip = set(ref["locked"]) | {c.dependent for c in model.couplers}
    names = list(ref["state_names"])
    rot, trans = [], []
    for c, coord in enumerate(model.coord_names):
        label = next(n for n in names if n.endswith(f"/{coord}/value"))
        if coord in skip:
            continue
        theirs = ref["states"][:, names.index(label)]
        mine = np.interp(ref["time"], time, values[:, value_names.index(label)])
        (rot if model.coord_motion[c] == "rotational" else trans).append(mine - theirs)
    rot = np.rad2deg(np.array(rot))
    out = f"{np.sqrt(np.mean(rot ** 2, axis=1)).max():.3f} deg RMS, {np.abs(rot).max():.3f} deg max"
    if trans:
        trans = 1e3 * np.array(trans)
        out += f", translations {np.sqrt(np.mean(trans ** 2, axis=1)).max():.2f} mm RMS"
    return out


def _case(case, quick, osim):
    from biomech.forward.simulation import simulate
    from biomech.forward.state import coordinate_state_labels
    from biomech.tools.load import load_model

    path = REF / f"forward_free_{case}.npz"
    if not path.is_file():  # the jumper's tight reference is at accuracy 1e-8 (1e-10 was impractically slow)
        path = REF / f"forward_free_{case}_acc1e-08.npz"
    if not path.is_file():
        return None
    ref = dict(np.load(path))
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        model = load_model(MODELS[case])
    d = dict(zip(ref["state_names"], ref["states"][0]))
    values, speeds = coordinate_state_labels(model)
    init = dict(q=np.array([d[v] for v in values]), v=np.array([d[s] for s in speeds]),
                activation=np.array([d[f"/forceset/{m}/activation"] for m in model.muscles.names]),
                fiber_length=np.array([d[f"/forceset/{m}/fiber_length"] for m in model.muscles.names]))
    last = {}
    rtol = RTOL[case]

    def ours():
        last["res"] = simulate(model, None, init, t0=0.0, t1=T1, locked=list(ref["locked"]) or None, rtol=rtol,
                               atol=0.1 * rtol, t_eval=ref["time"])
        return last["res"]

    theirs, result = (None, {}) if osim is None else _opensim_run(osim, case, ref)

    def check():
        res = last.get("res") or ours()
        mine = _errors(model, ref, res.time, res.q, list(values))
        line = (f"errors against OpenSim at accuracy {float(ref['accuracy']):g} - ours (rtol {rtol:g}): {mine}; real-time factor "
                f"{res.real_time_factor:.3f}; cost of its {res.wall_time:.1f} s: {res.n_rhs} right-hand sides "
                f"({res.rhs_time:.1f} s), {res.n_jac} Jacobians ({res.jac_time:.1f} s)")
        if theirs is not None:
            if "q" not in result:
                theirs()
            line += f"; OpenSim (accuracy {OSIM_ACCURACY:g}): " + _errors(model, ref, result["time"], result["q"],
                                                                         result["names"])
        return line

    span_ms = int(round(T1 * 1000))
    return Entry(name=f"forward simulation at matched accuracy: {case}", unit="simulated ms", ours=ours,
                 opensim=theirs, ours_units=span_ms, opensim_units=span_ms, target_ratio=10.0, check=check,
                 repeats=1, opensim_repeats=1,
                 notes=f"OpenSim `Manager` RungeKuttaMerson accuracy {OSIM_ACCURACY:g}, `integrate({T1})` timed; ours "
                       f"`simulate(..., rtol={rtol:g}, atol={0.1 * rtol:g})` (BDF, structured Jacobian). Errors of "
                       "both against OpenSim's accuracy-1e-10 run in the check line (benchmarks/bench_forward_free.py).")


def entries(quick: bool = False) -> list[Entry]:
    osim = opensim()
    cases = ("gait10dof",) if quick else ("jumper", "gait10dof", "gait2392")
    return [e for e in (_case(c, quick, osim) for c in cases) if e is not None]
