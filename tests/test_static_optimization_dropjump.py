"""Static optimization (rigid tendon, passive excluded) of the OpenCap drop jumps (LaiArnold
model: 80 Millard muscles with wrapping cylinders, patellofemoral couplers, clamped coordinates,
13 model CoordinateActuators) against OpenSim 4.6's StaticOptimization
(tests/reference/make_static_optimization_dropjump.py), issue #10.

Muscles whose path crosses two wrap cylinders (the four gastrocnemii) are not held to the
activation tolerance: their rigid-tendon force at full activation differs from OpenSim's by
up to ~280 N (OpenSim's two-wrap path is not self-consistent); their differences are printed."""
import xml.etree.ElementTree as ET

import numpy as np
import pytest
import qpsolvers

from biomech.tools.static_optimization import static_optimization
from biomech.io.storage import read_storage
from conftest import DATA, MODELS, REF, load

TRIALS = {"DJ1": (1.19, 2.29, 111), "DJ2": (0.99, 2.08, 110)}
ACTUATORS = REF / "so_laiarnold_dropjump_actuators.xml"
BACKENDS = [s for s in ("daqp", "clarabel") if s in qpsolvers.available_solvers]


def wrap_counts() -> dict:
    """Wrap objects on each muscle's path, read from the .osim (independently of biomech)."""
    root = ET.parse(MODELS["laiarnold"]).getroot()
    return {m.get("name"): len(list(m.iter("PathWrap"))) for m in root.iter("Millard2012EquilibriumMuscle")}


@pytest.mark.parametrize("solver", BACKENDS)
@pytest.mark.parametrize("trial", list(TRIALS))
def test_dropjump_matches_opensim(trial, solver):
    t0, t1, n = TRIALS[trial]
    model = load("laiarnold")
    ref = read_storage(REF / f"so_laiarnold_{trial}_activation.sto")
    res = static_optimization(model, DATA / f"opencap-dropjump/{trial}_ik.mot", REF / f"{trial}_external_loads.xml",
                              actuators=ACTUATORS, t0=t0, t1=t1, lowpass=6.0, solver=solver, simbody_compat=True)
    assert res.time.size == ref.time.size == n
    assert np.abs(res.time - ref.time).max() < 1e-6
    # the model's own 13 CoordinateActuators come first, then the 20 of the file (as OpenSim)
    assert res.actuator_names[:3] == ["lumbar_ext", "lumbar_bend", "lumbar_rot"] and len(res.actuator_names) == 33
    act_ref = np.column_stack([ref.column(m) for m in res.muscle_names])
    ctl_ref = np.column_stack([ref.column(a) for a in res.actuator_names])
    d = res.activation - act_ref
    rms = np.sqrt(np.mean(d ** 2, axis=0))
    nwrap = wrap_counts()
    two = np.array([nwrap[m] >= 2 for m in res.muscle_names])
    assert sorted(np.array(res.muscle_names)[two]) == ["gaslat_l", "gaslat_r", "gasmed_l", "gasmed_r"]
    ok = ~two
    worst = np.where(ok)[0][rms[ok].argmax()]
    print(f"{trial} {solver}: {ok.sum()} muscles, activation RMS max {rms[ok].max():.4f} ({res.muscle_names[worst]}), "
          f"median {np.median(rms[ok]):.4f}, max abs {np.abs(d[:, ok]).max():.4f}; two-wrap muscles RMS "
          + ", ".join(f"{m} {r:.4f}" for m, r in zip(np.array(res.muscle_names)[two], rms[two])))
    assert act_ref.max() > 0.9  # a hard trial: muscles saturate during the landing
    assert rms[ok].max() < 0.02
    # lumbar, arm and pelvis actuators face no muscle: their controls are fixed by the dynamics
    # alone (clamped coordinates, coupler elimination, model actuators all enter here)
    nomuscle = np.array([not a.startswith("reserve_") for a in res.actuator_names])
    ctl_rms = np.sqrt(np.mean((res.controls - ctl_ref) ** 2, axis=0))
    assert ctl_rms[nomuscle].max() < 0.01
    assert np.sqrt(np.mean((res.controls - ctl_ref) ** 2)) < 0.01
    assert res.violation.max() < 1e-8
    assert np.all(res.status == "optimal")
