"""Static optimization (rigid tendon, passive excluded) of the Hamner running trial (one right
stride, 92 Thelen muscles, pelvis residuals and 10 N m reserves) against OpenSim 4.6's
StaticOptimization (tests/reference/make_static_optimization_running.py), issue #6."""
import numpy as np
import pytest
import qpsolvers

from biomech.tools.static_optimization import static_optimization
from biomech.io.storage import read_storage
from conftest import DATA, REF, load

RUN = (DATA / "hamner/subject02_running_ik.mot", DATA / "hamner/External_Loads.xml")
ACTUATORS = REF / "so_hamner_run_actuators.xml"
T0, T1 = 1.1, 1.7667
BACKENDS = [s for s in ("daqp", "clarabel") if s in qpsolvers.available_solvers]


@pytest.fixture(scope="module")
def reference():
    return read_storage(REF / "so_hamner_run_activation.sto")


@pytest.mark.parametrize("solver", BACKENDS)
def test_running_matches_opensim(solver, reference):
    model = load("hamner")
    res = static_optimization(model, *RUN, actuators=ACTUATORS, t0=T0, t1=T1, lowpass=6.0, solver=solver)
    ref = reference
    assert res.time.size == ref.time.size == 41
    assert np.abs(res.time - ref.time).max() < 1e-6
    assert len(res.actuator_names) == 29 and set(res.actuator_names) <= set(ref.labels)
    act_ref = np.column_stack([ref.column(m) for m in res.muscle_names])
    ctl_ref = np.column_stack([ref.column(a) for a in res.actuator_names])
    d = res.activation - act_ref
    rms = np.sqrt(np.mean(d ** 2, axis=0))
    ctl_rms = np.sqrt(np.mean((res.controls - ctl_ref) ** 2, axis=0))
    print(f"{solver}: activation RMS max {rms.max():.4f} ({res.muscle_names[rms.argmax()]}), max abs "
          f"{np.abs(d).max():.4f}; controls RMS max {ctl_rms.max():.2e} ({res.actuator_names[ctl_rms.argmax()]}); "
          f"violation {res.violation.max():.1e}")
    # the trial is not trivial: muscles do real work and reserves/residuals are engaged
    assert act_ref.max() > 0.3 and np.abs(ctl_ref).max() > 1.0
    assert rms.max() < 0.005
    assert np.abs(d).max() < 0.02
    assert ctl_rms.max() < 0.01
    assert res.violation.max() < 1e-8
    assert np.all(res.status == "optimal")
