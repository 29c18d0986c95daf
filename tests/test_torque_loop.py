"""The torque-driven tracking loop (RRA) against the general one, and its control-affine terms
against the forward model's right-hand side: identities, on the gait2392 walk (developed on),
gait10dof18musc with its own loads and reserves, and the Lai-Arnold model with coordinate
couplers (the general coordinate map), neither of which it was built on."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from biomech.forward.controls import Controls
from biomech.forward.dynamics import ForwardModel
from biomech.forward.torque_driven import TorqueDrivenDynamics
from biomech.forward.torque_stages import GeneralStages, LeanTorqueStages, torque_stages
from biomech.io.cmc_setup import read_control_constraints, read_control_steps, read_tracking_tasks
from biomech.io.external_loads import read_external_loads
from biomech.io.storage import read_storage
from biomech.model.actuators import reserve_actuators
from biomech.tools.load import load_model, read_actuators
from biomech.tracking import torque_loop
from biomech.tracking.cmc import Tracker
from biomech.tracking.kinematics import desired_kinematics

ROOT = Path(__file__).resolve().parents[1]
GAIT = ROOT / "data" / "gait2392"
G10 = ROOT / "data" / "gait10dof18musc"
LAI = ROOT / "data" / "opencap-dropjump" / "LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim"


def _cases():
    skel = load_model(GAIT / "subject01_simbody.osim", muscles=False)
    yield "gait2392", skel, read_actuators(GAIT / "gait2392_RRA_Actuators.xml", skel), \
        read_external_loads(GAIT / "subject01_walk1_grf.xml"), 0.8
    g10 = load_model(G10 / "subject01.osim", muscles=False)
    yield "gait10dof18musc", g10, reserve_actuators(g10, 50.0), read_external_loads(G10 / "subject01_walk_grf.xml"), 0.8
    lai = load_model(LAI, muscles=False)
    yield "Lai-Arnold (couplers)", lai, reserve_actuators(lai, 30.0), None, 0.0


@pytest.mark.parametrize("case", list(_cases()), ids=lambda c: c[0])
def test_control_affine_terms_reproduce_the_forward_model(case):
    """M_z^-1 F [1, c] is the forward model's wdot at random states and controls (to round-off)."""
    name, model, acts, loads, t = case
    fm = ForwardModel(model, None, external_loads=loads, actuators=acts, muscles=False, model_forces=False)
    assert TorqueDrivenDynamics.supports(fm)
    dyn = TorqueDrivenDynamics(fm)
    if name.startswith("Lai"):
        assert not dyn._lean  # the couplers take the general coordinate map
    rng = np.random.default_rng(3)
    nz = fm.nz
    x0 = fm.initial_state(model.default_q(), np.zeros(model.nq))
    W = dyn.load_wrenches(np.array([t]))
    for _ in range(4):
        x = x0 + rng.normal(scale=0.2, size=x0.size)
        c = rng.normal(size=acts.n)
        fm.set_controls(Controls.constant(list(acts.names), c))
        wdot = fm(t, x)[nz:]
        Mz, F = dyn.terms(x, None if W is None else W[0], t)
        u = np.concatenate([[1.0], c])
        mine = np.linalg.solve(Mz, F @ u)
        assert np.abs(mine - wdot).max() <= 1e-9 * (1.0 + np.abs(wdot).max()), name
        Mz2, f = dyn.generalized_force(x, u, None if W is None else W[0], t)  # the plant's one-column form
        assert np.array_equal(Mz2, Mz)
        assert np.abs(f - F @ u).max() <= 1e-12 * (1.0 + np.abs(F).max()), name


@pytest.mark.parametrize("case", list(_cases()), ids=lambda c: c[0])
def test_stage_evaluator_solves_the_control_affine_terms(case):
    """The loop's stage evaluator (the lean one with its buffers on gait2392 and gait10dof18musc,
    the general one on Lai-Arnold's couplers) gives M_z^-1 F with its rows in a given order and
    M_z^-1 F [1, c] (to round-off), state after state (nothing left over from the last call)."""
    name, model, acts, loads, t = case
    fm = ForwardModel(model, None, external_loads=loads, actuators=acts, muscles=False, model_forces=False)
    dyn = TorqueDrivenDynamics(fm)
    rng = np.random.default_rng(7)
    order = rng.permutation(fm.nz)
    stages = torque_stages(fm, order)
    assert isinstance(stages, GeneralStages if name.startswith("Lai") else LeanTorqueStages), name
    x0 = fm.initial_state(model.default_q(), np.zeros(model.nq))
    W, table = dyn.load_wrenches(np.array([t])), stages.wrench_table(np.array([t]))
    W, Wt = (None, None) if W is None else (W[0], table[0])
    for _ in range(4):
        x = x0 + rng.normal(scale=0.2, size=x0.size)
        c = rng.normal(size=acts.n)
        Mz, F = dyn.terms(x, W, t)
        Y = np.linalg.solve(Mz, F)
        scale = 1.0 + np.abs(Y).max()
        assert np.abs(stages.solved_terms(x, Wt, t) - Y[order]).max() <= 1e-10 * scale, name
        wdot = Y @ np.concatenate([[1.0], c])
        out = np.full(fm.nz, np.nan)
        got = stages.accelerations(x, stages.controls_vector(c), Wt, t, out=out)
        assert got is out or np.shares_memory(got, out)
        assert np.abs(out - wdot).max() <= 1e-10 * (1.0 + np.abs(wdot).max()), name
        assert np.abs(stages.accelerations(x, stages.controls_vector(c), Wt, t) - wdot).max() \
            <= 1e-10 * (1.0 + np.abs(wdot).max()), name
        # no wrench row given: the loads at t, as TorqueDrivenDynamics evaluates them
        assert np.abs(stages.accelerations(x, stages.controls_vector(c), None, t) - wdot).max() \
            <= 1e-10 * (1.0 + np.abs(wdot).max()), name


@pytest.fixture(scope="module")
def rra_setup():
    skel = load_model(GAIT / "subject01_simbody.osim", muscles=False)
    kin = desired_kinematics(skel, read_storage(GAIT / "subject01_walk1_ik.mot"), lowpass=6.0)
    constraints = GAIT / "gait2392_RRA_ControlConstraints.xml"
    return dict(model=skel, kinematics=kin, external_loads=read_external_loads(GAIT / "subject01_walk1_grf.xml"),
                tasks=read_tracking_tasks(GAIT / "gait2392_RRA_Tasks.xml"),
                actuators=read_actuators(GAIT / "gait2392_RRA_Actuators.xml", skel),
                bounds=read_control_constraints(constraints), steps=read_control_steps(constraints))


@pytest.mark.parametrize("variant", ["heun", "heun, two steps per interval", "rk4, two steps per interval",
                                     "tight MZ bound", "no lumbar tasks"])
def test_torque_driven_loop_reproduces_the_general_loop(rra_setup, variant):
    """The precomputed loop and Tracker.control/advance one by one give the same run (30
    intervals of 1 ms): Heun's plant, Heun and RK4 in two steps per interval, and residual bounds tight
    enough that the closed-form QP solution leaves them and daqp takes over."""
    s = dict(rra_setup)
    model, kin, loads = s.pop("model"), s.pop("kinematics"), s.pop("external_loads")
    options = dict(interval=0.001, target="slow", muscles=False, method="heun", **s)
    if "two steps" in variant:
        options.update(method=variant.split(",")[0], step=0.0005)
    if variant == "tight MZ bound":
        options["bounds"] = dict(options["bounds"], MZ=(-0.05, 0.05), MX=(-0.1, 0.2))  # MX: bounds not symmetric
    if variant.startswith("no tasks"):  # the QP's rows are a subset of the coordinates (no reordering)
        options["tasks"] = tuple(tk for tk in options["tasks"] if not tk.coordinate.startswith("lumbar"))
    runs = []
    for fast in (True, False):
        tracker = Tracker(model, kin, loads, fast_loop=fast, **options)
        assert torque_loop.supports(tracker)
        runs.append(tracker.run(0.5, 0.53))
    a, b = runs
    assert a.status.tolist() == b.status.tolist() and not a.flagged.any()
    assert np.abs(a.simulation.x - b.simulation.x).max() < 1e-10
    assert np.abs(a.actuator_controls - b.actuator_controls).max() < 1e-8
    assert np.abs(a.violation - b.violation).max() < 1e-6
    if variant == "tight MZ bound":  # the bound is active: the QP fallback was exercised
        i = list(b.simulation.actuator_names).index("MZ")
        assert np.isclose(np.abs(b.actuator_controls[:, i]).max(), 0.05)

