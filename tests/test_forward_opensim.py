"""Forward simulation against OpenSim 4.6's ForwardTool (tests/reference/make_forward.py):
gait2392 with its pelvis locked, 92 Thelen muscles with compliant tendons, sinusoidal excitations,
0.5 s, from the same initial state file and controls file."""
import numpy as np
import pytest

from biomech.tools.forward import simulate
from biomech.forward.state import initial_values_from_table
from biomech.io.storage import read_storage
from conftest import REF, load, reference

CONTROLS = REF / "forward_gait2392_controls.sto"
INITIAL = REF / "forward_gait2392_initial_states.sto"
COORD_RMS_DEG = 0.5
FORCE_RMS_F0 = 0.02


@pytest.fixture(scope="module")
def ref():
    return reference("forward_gait2392.npz")


@pytest.fixture(scope="module")
def ours(ref):
    model = load("gait2392")
    return simulate(model, CONTROLS, INITIAL, t0=0.0, t1=0.5, locked=list(ref["locked"]), rtol=1e-4, atol=1e-5,
                    t_eval=ref["time"])


def test_initial_state_matches_opensim(ref):
    """The states file's fiber lengths become the same tendon forces OpenSim computes from them."""
    model = load("gait2392")
    q, v, act, lm, _ = initial_values_from_table(model, read_storage(INITIAL), 0.0)
    np.testing.assert_allclose(q, ref["q"][0], atol=1e-12)
    np.testing.assert_allclose(act, ref["activation"][0], atol=1e-12)
    np.testing.assert_allclose(lm, ref["fiber_length"][0], atol=1e-12)


def test_coordinates_and_tendon_forces_match_opensim(ref, ours):
    model = load("gait2392")
    assert tuple(ref["coord_names"]) == model.coord_names and tuple(ref["muscle_names"]) == model.muscles.names
    np.testing.assert_allclose(ours.time, ref["time"], atol=0)
    rms = np.rad2deg(np.sqrt(np.mean((ours.q - ref["q"]) ** 2, axis=0)))
    moved = np.rad2deg(np.ptp(ref["q"], axis=0))
    f_rms = np.sqrt(np.mean((ours.tendon_force - ref["tendon_force"]) ** 2, axis=0)) / ref["max_isometric_force"]
    worst = np.argsort(-rms)[:3]
    print("coordinate RMS (deg): " + ", ".join(f"{model.coord_names[i]} {rms[i]:.4f} (range {moved[i]:.0f})"
                                               for i in worst))
    print(f"tendon force RMS: max {100 * f_rms.max():.3f}% F0 ({model.muscles.names[int(np.argmax(f_rms))]}), "
          f"mean {100 * f_rms.mean():.4f}% F0")
    assert moved.max() > 45.0  # the legs really move
    assert rms.max() < COORD_RMS_DEG
    assert f_rms.max() < FORCE_RMS_F0
    np.testing.assert_allclose(ours.activation, ref["activation"], atol=1e-3)
    np.testing.assert_allclose(ours.fiber_length, ref["fiber_length"], atol=2e-3)


def test_semi_implicit_fixed_step_converges_to_bdf(ref):
    """The real-time integrator is first order: halving the step halves its error against a tight
    BDF solution (Jacobian refreshed every step)."""
    model = load("gait2392")
    kw = dict(t0=0.0, t1=0.1, locked=list(ref["locked"]), t_eval=np.linspace(0.0, 0.1, 11))
    exact = simulate(model, CONTROLS, INITIAL, rtol=1e-6, atol=1e-7, **kw)
    err = []
    for h in (1e-3, 5e-4):
        fixed = simulate(model, CONTROLS, INITIAL, method="semi-implicit", step=h, jacobian_interval=1, **kw)
        err.append(np.abs(np.rad2deg(fixed.q - exact.q)).max())
    print(f"semi-implicit Euler, max coordinate error over 0.1 s: h = 1 ms {err[0]:.3f} deg, "
          f"0.5 ms {err[1]:.3f} deg")
    assert err[0] < 10.0  # the toes accelerate at ~7000 rad/s^2 from rest in this case
    assert 1.6 < err[0] / err[1] < 2.4
