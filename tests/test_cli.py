"""The command line writes OpenSim's files; bad input is a one-line error and exit code 2."""
import subprocess
import sys

import numpy as np

from biomech.cli import main
from biomech.io.storage import read_storage
from conftest import DATA, REF

MODEL = str(DATA / "gait2392/subject01_simbody.osim")
WALK = str(DATA / "gait2392/subject01_walk1_ik.mot")
GRF = str(DATA / "gait2392/subject01_walk1_grf.xml")


def test_kinematics_matches_opensim_body_kinematics(tmp_path):
    assert main(["kinematics", "--model", MODEL, "--coordinates", WALK, "--out", str(tmp_path)]) == 0
    ours = read_storage(tmp_path / "subject01_walk1_BodyKinematics_pos_global.sto")
    ref = read_storage(REF / "gait2392_walk_BodyKinematics_pos_global.sto")
    assert ours.labels == ref.labels
    np.testing.assert_allclose(ours.time, ref.time)
    assert np.abs(ours.data - ref.data).max() < 1e-6  # m and degrees; the file prints 8 decimals


def test_kinematics_origins(tmp_path):
    assert main(["kinematics", "--model", MODEL, "--coordinates", WALK, "--out", str(tmp_path), "--point", "origin"]) == 0
    t = read_storage(tmp_path / "subject01_walk1_BodyKinematics_pos_global.sto")
    assert "pelvis_X" in t.labels and "center_of_mass_X" not in t.labels


def test_inverse_dynamics_command(tmp_path, capsys):
    rc = main(["inverse-dynamics", "--model", MODEL, "--coordinates", WALK, "--external-loads", GRF,
               "--t0", "0.5", "--t1", "2.0", "--lowpass", "6", "--out", str(tmp_path)])
    assert rc == 0
    ours = read_storage(tmp_path / "subject01_walk1_id.sto")
    ref = read_storage(REF / "id_gait2392_walk.sto")
    for lab in ref.labels:
        assert np.abs(ours.column(lab) - ref.column(lab)).max() < 1e-6
    assert "residual force peak" in capsys.readouterr().out


def test_muscle_analysis_command(tmp_path):
    rc = main(["muscle-analysis", "--model", MODEL, "--coordinates", WALK, "--out", str(tmp_path), "--t0", "0.5",
               "--t1", "1.0"])
    assert rc == 0
    L = read_storage(tmp_path / "subject01_walk1_MuscleAnalysis_Length.sto")
    R = read_storage(tmp_path / "subject01_walk1_MuscleAnalysis_MomentArm_knee_angle_r.sto")
    assert L.labels[0] == "glut_med1_r" and L.data.shape[1] == 92
    assert np.all(R.column("vas_int_r") > 0.01)  # knee extensor: positive moment arm on knee_angle (flexion negative)


def test_bad_input_is_an_error_message_not_a_traceback(tmp_path):
    bad = tmp_path / "broken.mot"
    bad.write_text("garbage\nendheader\ntime\tx\n0\tnot-a-number\n")
    r = subprocess.run([sys.executable, "-m", "biomech.cli", "inverse-dynamics", "--model", MODEL, "--coordinates",
                        str(bad), "--out", str(tmp_path)], capture_output=True, text=True)
    assert r.returncode == 2
    assert "broken.mot" in r.stderr and "Traceback" not in r.stderr


def test_static_optimization_command(tmp_path, capsys):
    rc = main(["static-optimization", "--model", MODEL, "--coordinates", WALK, "--external-loads", GRF,
               "--actuators", str(DATA / "gait2392/gait2392_SO_Residual_Actuators.xml"),
               "--t0", "0.5", "--t1", "1.0", "--lowpass", "6", "--out", str(tmp_path)])
    assert rc == 0
    act = read_storage(tmp_path / "subject01_walk1_StaticOptimization_activation.sto")
    ref = read_storage(REF / "so_gait2392_walk_activation.sto")
    n = act.time.size
    assert np.sqrt(np.mean((act.column("soleus_r") - ref.column("soleus_r")[:n]) ** 2)) < 0.005
    assert "0 flagged" in capsys.readouterr().out


def test_c3d_convert_command(tmp_path):
    import pytest
    pytest.importorskip("ezc3d")
    rc = main(["c3d-convert", str(DATA / "c3d-sprinter/JA1Gait35.c3d"), "--out", str(tmp_path),
               "--rotation", "y-forward-z-up", "--grf-rate", "marker"])
    assert rc == 0
    from biomech.io.external_loads import read_external_loads
    loads = read_external_loads(tmp_path / "JA1Gait35_external_loads.xml")
    assert {f.applied_to_body for f in loads.forces} == {"calcn_r", "calcn_l"}


def test_inverse_kinematics_command(tmp_path):
    setup = DATA / "gait2392/subject01_Setup_IK.xml"
    rc = main(["inverse-kinematics", "--model", MODEL, "--markers", str(DATA / "gait2392/subject01_walk1.trc"),
               "--setup", str(setup), "--t0", "1.0", "--t1", "1.1", "--out", str(tmp_path)])
    assert rc == 0
    ik = read_storage(tmp_path / "subject01_walk1_ik.mot")
    ref = read_storage(REF / "ik_gait2392_walk.mot")
    k = np.searchsorted(ref.time, ik.time[0] - 1e-9)
    assert ik.in_degrees and abs(ik.column("knee_angle_r")[0] - ref.column("knee_angle_r")[k]) < 0.2
