"""Round trip on the walking trial: the compliant static-optimization solution (excitations
plus reserve/residual controls) simulated forward, open loop, with the measured ground
reaction forces, from the inverse pass's state, reproduces the IK joint angles.

Set-up (issue: within 3 degrees RMS over the first 0.3 s, and report the drift after that):
gait2392 ``subject01_simbody.osim``, ``subject01_walk1_ik.mot`` low-passed at 6 Hz as the
inverse pass does, ``gait2392_SO_Residual_Actuators.xml`` plus reserves of 10 N m on every
coordinate, compliant tendons in both passes. The initial state is the inverse pass's: q, v of
the filtered kinematics at the first frame, the solved activations and tendon forces. The
subtalar and mtp angles were held constant by the IK that made the file (their range over the
trial is below 2e-5 degree) and are locked at those values in the forward run too: the toes'
tiny inertia makes an unlocked mtp joint spin under any small torque error, which says nothing
about the solution.
"""
import numpy as np
import pytest

from biomech.forward.controls import controls_from_static_optimization
from biomech.model.actuators import reserve_actuators
from biomech.numerics.coordinates import prepare_coordinates
from biomech.tools.forward import coordinates_at, simulate
from biomech.tools.load import read_actuators
from biomech.tools.static_optimization import static_optimization
from biomech.io.storage import read_storage
from conftest import DATA, load

IK = DATA / "gait2392/subject01_walk1_ik.mot"
GRF = DATA / "gait2392/subject01_walk1_grf.xml"
HELD_BY_IK = ["subtalar_angle_r", "subtalar_angle_l", "mtp_angle_r", "mtp_angle_l"]
T0, HORIZON, REPORT = 0.6, 0.3, 0.5


@pytest.fixture(scope="module")
def round_trip():
    model = load("gait2392")
    acts = read_actuators(DATA / "gait2392/gait2392_SO_Residual_Actuators.xml", model) + reserve_actuators(model, 10.0)
    so = static_optimization(model, IK, GRF, actuators=acts, t0=T0, t1=T0 + REPORT + 0.05, lowpass=6.0,
                                       tendon="compliant")
    assert np.all(so.status != "failed")
    kin = prepare_coordinates(model, read_storage(IK), so.time[0], so.time[-1], lowpass=6.0)
    assert kin.time[0] == pytest.approx(so.time[0])
    f0 = np.asarray(model.muscles.params.max_isometric_force)
    state = dict(q=kin.q[0], v=kin.v[0], activation=so.activation[0],
                 normalized_tendon_force=so.details.tendon_force[0] / f0)
    locked = [n for n, lk in zip(model.coord_names, model.coord_locked) if lk] + HELD_BY_IK
    t_eval = np.round(np.arange(so.time[0], so.time[0] + REPORT + 1e-9, 0.01), 6)
    sim = simulate(model, controls_from_static_optimization(so, model.muscles.params), state, t0=so.time[0],
                   t1=t_eval[-1], external_loads=GRF, actuators=acts, tendon="compliant", locked=locked,
                   method="semi-implicit", step=5e-4, t_eval=t_eval)
    ik = np.array([coordinates_at(model, IK, t)[0] for t in sim.time])
    moving = np.array([i for i, (n, lk) in enumerate(zip(model.coord_names, model.coord_locked))
                       if not lk and n not in HELD_BY_IK])
    return model, sim, ik, moving


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_held_coordinates_were_constant_in_the_ik():
    table = read_storage(IK)
    for name in HELD_BY_IK:
        assert np.ptp(table.data[:, table.labels.index(name)]) < 1e-4  # degrees


def test_walking_round_trip_reproduces_the_ik_angles(round_trip):
    model, sim, ik, moving = round_trip
    rot = moving[model.coord_is_rotational[moving]]
    trans = moving[~model.coord_is_rotational[moving]]
    err_deg = np.rad2deg(sim.q - ik)
    lines = []
    for horizon in (0.1, 0.2, HORIZON, 0.4, REPORT):
        m = sim.time <= sim.time[0] + horizon + 1e-9
        lines.append(f"first {horizon:.2f} s: rotations {_rms(err_deg[m][:, rot]):.2f} deg RMS "
                     f"(max {np.abs(err_deg[m][:, rot]).max():.1f}), pelvis translations "
                     f"{1e3 * _rms((sim.q - ik)[m][:, trans]):.1f} mm RMS")
    print("\nround trip, open loop from t = %.3f s:\n  " % sim.time[0] + "\n  ".join(lines))
    first = sim.time <= sim.time[0] + HORIZON + 1e-9
    assert _rms(err_deg[first][:, rot]) < 3.0
    assert 1e3 * _rms((sim.q - ik)[first][:, trans]) < 10.0
    assert np.all(np.isfinite(sim.q))


def test_failed_frames_cannot_be_replayed():
    from types import SimpleNamespace
    from biomech.errors import DataError
    p = load("gait2392").muscles.params
    bad = SimpleNamespace(time=np.array([0.0, 0.01]), activation=np.full((2, len(p.names)), np.nan),
                          controls=np.zeros((2, 0)), muscle_names=list(p.names), actuator_names=[])
    with pytest.raises(DataError, match="NaN at 2 frame"):
        controls_from_static_optimization(bad, p)
