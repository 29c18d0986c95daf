"""Forward simulation files: controls read as OpenSim's ControlLinear, states with OpenSim's names
written and read back, the ``forward`` command, and clear import errors."""
import argparse
import warnings

import numpy as np
import pytest

from biomech.errors import DataError, ModelError
from biomech.cli.forward import register
from biomech.forward.controls import ControlMap, Controls, excitations_from_activations
from biomech.tools.forward import read_controls
from biomech.forward.dynamics import ForwardModel
from biomech.tools.forward import simulate
from biomech.forward.state import initial_values_from_table
from biomech.io.storage import read_storage, write_storage
from conftest import DATA, REF, load

CONTROLS = REF / "forward_gait2392_controls.sto"
INITIAL = REF / "forward_gait2392_initial_states.sto"
PELVIS = ["pelvis_tilt", "pelvis_list", "pelvis_rotation", "pelvis_tx", "pelvis_ty", "pelvis_tz"]


def run_cli(argv):
    p = argparse.ArgumentParser(prog="biomech")
    register(p.add_subparsers(dest="command", required=True))
    args = p.parse_args(argv)
    return args.func(args)


def test_controls_are_linear_and_extrapolate_like_control_linear(tmp_path):
    t = np.array([0.0, 0.1, 0.3])
    u = np.array([[0.1, 0.5], [0.3, 0.5], [0.2, 0.9]])
    write_storage(tmp_path / "c_controls.sto", t, ["soleus_r", "/forceset/tib_ant_r"], u)
    c = read_controls(tmp_path / "c_controls.sto")
    assert c.names == ("soleus_r", "tib_ant_r")
    np.testing.assert_allclose(c(0.05), [0.2, 0.5])
    np.testing.assert_allclose(c(0.2), [0.25, 0.7])
    np.testing.assert_allclose(c(0.4), [0.15, 1.1])  # linear beyond the last node, as ControlLinear
    np.testing.assert_allclose(c(-0.1), [-0.1, 0.5])
    model = load("gait2392")
    with pytest.warns(UserWarning, match="no controls for 90"):
        cm = ControlMap(c, model.muscles.names, ())
    e, _ = cm(0.2)
    assert e[model.muscles.index("soleus_r")] == 0.25 and e[model.muscles.index("glut_med1_r")] == 0.0
    # at many times at once: the values of one call per time, to the bit (steps, ramps, extrapolation)
    steps = Controls(("soleus_r", "tib_ant_r"), np.array([0.0, 0.1, 0.1, 0.3]),
                     np.array([[0.1, 0.5], [0.3, 0.5], [0.7, 0.2], [0.2, 0.9]]))
    times = np.array([-0.1, 0.0, 0.05, 0.1, 0.2, 0.3, 0.45])
    for controls in (c, steps, Controls(("soleus_r",), function=lambda t: np.array([np.sin(t)]))):
        with pytest.warns(UserWarning, match="no controls for"):
            cm = ControlMap(controls, model.muscles.names, ("tib_ant_r", "reserve"))
        E, A = cm.at_times(times)
        for k, tk in enumerate(times.tolist()):
            e, a = cm(tk)
            assert np.array_equal(E[k], e) and np.array_equal(A[k], a)
    write_storage(tmp_path / "bad.sto", t, ["soleus_r", "not_a_muscle"], u)
    with pytest.raises(DataError, match="not_a_muscle"):
        ControlMap(read_controls(tmp_path / "bad.sto"), model.muscles.names, ())


def test_excitations_reproduce_activations():
    """Excitations from activations, then activation dynamics forward: back to the activations."""
    model = load("gait2392")
    p = model.muscles.params
    t = np.linspace(0.0, 0.2, 101)
    act = 0.3 + 0.2 * np.sin(2 * np.pi * 3 * t[:, None] + np.arange(model.nm)[None, :])
    ctrl = excitations_from_activations(p, t, act)
    res = simulate(model, ctrl, dict(activation=act[0]), t0=0.0, t1=0.2, tendon="rigid", locked=list(model.coord_names),
                   method="RK45", rtol=1e-8, atol=1e-10, t_eval=t)
    assert res.layout.nz == 0
    assert np.abs(res.activation - act).max() < 2e-3


def test_states_file_round_trip(tmp_path):
    """The states written (OpenSim names, fiber lengths for Thelen muscles) restart the simulation
    where it ended."""
    model = load("gait2392")
    res = simulate(model, CONTROLS, INITIAL, t0=0.0, t1=0.05, locked=PELVIS, t_eval=[0.0, 0.05])
    written = res.write(tmp_path, "run")
    paths = res.write_files(tmp_path, "run")
    assert written == list(paths.values()) and all(p.is_file() for p in written)
    table = read_storage(paths["states"])
    assert "/jointset/knee_r/knee_angle_r/value" in table.labels
    assert "/forceset/soleus_r/activation" in table.labels and "/forceset/soleus_r/fiber_length" in table.labels
    q, v, act, lm, _ = initial_values_from_table(model, table, 0.05)
    fm = ForwardModel(model, read_controls(CONTROLS), q_fixed=q, locked=PELVIS)
    x = fm.initial_state(q, v, act, fiber_length=lm)
    np.testing.assert_allclose(x, res.x[-1], rtol=1e-9, atol=1e-9)
    kin = read_storage(paths["q"])
    assert kin.in_degrees
    np.testing.assert_allclose(kin.column("knee_angle_r"), np.rad2deg(res.column("knee_angle_r")))
    forces = read_storage(paths["forces"])
    np.testing.assert_allclose(forces.column("soleus_r"), res.tendon_force[:, model.muscles.index("soleus_r")])


def test_forward_command(tmp_path, capsys):
    argv = ["forward", "--model", str(DATA / "gait2392" / "subject01_simbody.osim"), "--controls", str(CONTROLS),
            "--initial-states", str(INITIAL), "--t0", "0", "--t1", "0.02", "--out", str(tmp_path)]
    assert run_cli(argv + sum((["--lock", c] for c in PELVIS), [])) == 0
    out = capsys.readouterr().out
    assert "real time" in out
    for suffix in ("states", "Kinematics_q", "Kinematics_u", "Actuation_force", "controls"):
        assert (tmp_path / f"forward_gait2392_{suffix}.sto").exists()
    states = read_storage(tmp_path / "forward_gait2392_states.sto")
    np.testing.assert_allclose(states.time, np.linspace(0, 0.02, 21))  # the default 1 kHz output
    assert run_cli(argv + ["--sample-rate", "250", "--name", "at250"] + sum((["--lock", c] for c in PELVIS), [])) == 0
    np.testing.assert_allclose(read_storage(tmp_path / "at250_states.sto").time, np.linspace(0, 0.02, 6))


def test_forward_command_guard_exit_codes(tmp_path, capsys):
    """A run stopped by a guard is a flagged result: exit 3 (2 with --strict), never 0."""
    argv = ["forward", "--model", str(DATA / "gait2392" / "subject01_simbody.osim"), "--controls", str(CONTROLS),
            "--initial-states", str(INITIAL), "--t0", "0", "--t1", "0.02", "--out", str(tmp_path),
            "--max-steps", "3"] + sum((["--lock", c] for c in PELVIS), [])
    assert run_cli(argv) == 3
    assert "STOPPED EARLY" in capsys.readouterr().out
    assert run_cli(argv + ["--strict", "--name", "strict"]) == 2


def test_forward_command_default_sample_rate_is_the_librarys():
    from biomech.cli import forward as cli_forward
    from biomech.forward.defaults import DEFAULT_SAMPLE_RATE
    assert cli_forward.DEFAULT_SAMPLE_RATE == DEFAULT_SAMPLE_RATE == 1000.0


def test_forward_command_from_coordinates(tmp_path):
    argv = ["forward", "--model", str(DATA / "gait2392" / "subject01_simbody.osim"), "--initial-coordinates",
            str(DATA / "gait2392" / "subject01_walk1_ik.mot"), "--at", "0.6", "--t0", "0", "--t1", "0.01",
            "--tendon", "rigid", "--name", "fromik", "--out", str(tmp_path)]
    assert run_cli(argv + sum((["--lock", c] for c in PELVIS), [])) == 0
    q = read_storage(tmp_path / "fromik_Kinematics_q.sto")
    ik = read_storage(DATA / "gait2392" / "subject01_walk1_ik.mot")
    row = int(np.argmin(np.abs(ik.time - 0.6)))
    assert abs(q.column("knee_angle_r")[0] - ik.column("knee_angle_r")[row]) < 1e-6


def _with_force(tmp_path, text):
    src = (DATA / "arm26" / "arm26.osim").read_text()
    i = src.index("<ForceSet")
    j = src.index("<objects>", i) + len("<objects>")
    path = tmp_path / "arm26_extra.osim"
    path.write_text(src[:j] + text + src[j:])
    import biomech as bm
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return bm.load_model(path)


def test_unsupported_force_is_named(tmp_path):
    model = _with_force(tmp_path, """<ExpressionBasedCoordinateForce name="elbow_spring">
        <coordinate>r_elbow_flex</coordinate><expression>-10*q</expression></ExpressionBasedCoordinateForce>""")
    with pytest.raises(ModelError, match="ExpressionBasedCoordinateForce 'elbow_spring'.*not supported"):
        ForwardModel(model)
    ForwardModel(model, model_forces=False)  # the skeleton and muscles alone are fine


def test_spring_generalized_force(tmp_path):
    """SpringGeneralizedForce: tau = -k (q - q0) - c qdot on its coordinate."""
    model = _with_force(tmp_path, """<SpringGeneralizedForce name="elbow_spring"><coordinate>r_elbow_flex</coordinate>
        <stiffness>30</stiffness><rest_length>0.5</rest_length><viscosity>2</viscosity></SpringGeneralizedForce>""")
    fm = ForwardModel(model, muscles=False)
    c = model.coord_index("r_elbow_flex")
    q, v = model.default_q(), np.zeros(model.nq)
    q[c], v[c] = 1.2, -0.7
    tau, dq, dv = fm.coord_forces.evaluate(q, v)
    assert tau[c] == pytest.approx(-30 * (1.2 - 0.5) + 2 * 0.7) and dq[c] == -30 and dv[c] == -2


def test_states_file_without_muscle_states_starts_at_equilibrium(tmp_path):
    """A states file with coordinates and activations only: the muscles start at static
    equilibrium at those activations (OpenSim's equilibrateMuscles), not at zero force."""
    model = load("gait2392")
    table = read_storage(INITIAL)
    keep = [lab for lab in table.labels if not lab.endswith("/fiber_length")]
    write_storage(tmp_path / "no_fibers.sto", table.time, keep, table.columns(keep))
    q, v, act, lm, ft = initial_values_from_table(model, read_storage(tmp_path / "no_fibers.sto"), 0.0)
    assert np.isnan(lm).all()
    fm = ForwardModel(model, q_fixed=q, locked=PELVIS)
    x = fm.initial_state(q, v, act, tendon_state=ft[fm.muscles.stateful], fiber_length=lm)
    eq = fm.muscles.equilibrium_states(fm.evaluate(0.0, x).lengths, act)
    np.testing.assert_allclose(x[fm.layout.s], eq, rtol=1e-12)
    assert x[fm.layout.s].max() > 0.1
