"""Inverse dynamics of lab trials against OpenSim 4.6's InverseDynamicsTool
(tests/reference/make_inverse_dynamics.py; 6 Hz low-pass, muscles excluded)."""
import numpy as np
import pytest

import biomech as bm
from biomech.io.storage import read_storage
from conftest import DATA, REF, load

CASES = {
    # name: (model, coordinates, external loads, t0, t1, reference, tolerance N m / N RMS)
    "gait2392_walk": ("gait2392", DATA / "gait2392/subject01_walk1_ik.mot", DATA / "gait2392/subject01_walk1_grf.xml",
                      0.5, 2.0, "id_gait2392_walk.sto", 1e-6),
    "hamner_run": ("hamner", DATA / "hamner/subject02_running_ik.mot", DATA / "hamner/External_Loads.xml",
                   None, None, "id_hamner_run.sto", 1e-6),
    "gait10dof_walk": ("gait10dof", DATA / "gait10dof18musc/reference/IK/subject01_walk_IK.mot",
                       DATA / "gait10dof18musc/subject01_walk_grf.xml", None, None, "id_gait10dof_walk.sto", 1e-6),
    # The walker knee couples three rotations to one coordinate; OpenSim (Simbody's FunctionBased
    # mobilizer) approximates its velocity terms. With simbody_compat=True we reproduce that
    # approximation; test_walker_knee_difference_is_simbodys_hdot quantifies the exact physics.
    "laiarnold_DJ1": ("laiarnold", DATA / "opencap-dropjump/DJ1_ik.mot", REF / "DJ1_external_loads.xml",
                      None, None, "id_laiarnold_DJ1.sto", 1e-6),
    "laiarnold_DJ2": ("laiarnold", DATA / "opencap-dropjump/DJ2_ik.mot", REF / "DJ2_external_loads.xml",
                      None, None, "id_laiarnold_DJ2.sto", 1e-6),
}


@pytest.mark.parametrize("case", list(CASES))
def test_inverse_dynamics_matches_opensim(case):
    name, coords, loads, t0, t1, ref_file, tol = CASES[case]
    model = load(name, muscles=False)
    res = bm.inverse_dynamics(model, coords, loads, t0=t0, t1=t1, lowpass=6.0, simbody_compat=True)
    ref = read_storage(REF / ref_file)
    assert res.time.size == ref.time.size
    assert np.abs(res.time - ref.time).max() < 1e-7  # same frames, including OpenSim's resampling
    rms = {lab: float(np.sqrt(np.mean((ref.column(lab) - res.tau[:, i]) ** 2))) for i, lab in enumerate(res.labels)}
    worst = max(rms, key=rms.get)
    print(f"{case}: worst RMS difference {rms[worst]:.2e} ({worst})")
    assert rms[worst] < tol


def test_shipped_opensim_output_is_a_second_check():
    """The InverseDynamicsOutput.sto shipped with gait2392 (setup: 0.4-1.6 s, 6 Hz, muscles excluded)
    was made from an older IK file, so it only agrees to about a newton-metre; we compare the frames
    both cover (0.5-1.6 s) and bound the difference."""
    model = load("gait2392", muscles=False)
    res = bm.inverse_dynamics(model, DATA / "gait2392/subject01_walk1_ik.mot", DATA / "gait2392/subject01_walk1_grf.xml",
                              t0=0.5, t1=1.6, lowpass=6.0)
    ref = read_storage(DATA / "gait2392/reference/ResultsInverseDynamics/InverseDynamicsOutput.sto")
    worst = 0.0
    for i, lab in enumerate(res.labels):
        theirs = np.interp(res.time, ref.time, ref.column(lab))
        worst = max(worst, float(np.sqrt(np.mean((theirs - res.tau[:, i]) ** 2))))
    print(f"shipped InverseDynamicsOutput.sto: worst RMS difference {worst:.3f}")
    assert worst < 2.0


def test_residuals_are_reported():
    model = load("gait2392", muscles=False)
    res = bm.inverse_dynamics(model, DATA / "gait2392/subject01_walk1_ik.mot", DATA / "gait2392/subject01_walk1_grf.xml",
                              t0=0.5, t1=2.0, lowpass=6.0)
    s = res.residual_summary()
    assert s["root_body"] == "pelvis"
    # the root joint's translational generalized forces are the residual force (ground axes)
    ix = [model.coord_index(c) for c in ("pelvis_tx", "pelvis_ty", "pelvis_tz")]
    np.testing.assert_allclose(res.residual_force, res.tau[:, ix], atol=1e-9)
    assert 0 < s["force_peak_pct_bw"] < 100


@pytest.mark.parametrize("trial", ["DJ1", "DJ2"])
def test_walker_knee_difference_is_simbodys_hdot(trial):
    """Exact dynamics differ from OpenSim only through Simbody's Wdot approximation: with it
    we agree to 1e-6 (above); without it the drop-jump landing differs by about a newton."""
    model = load("laiarnold", muscles=False)
    args = (DATA / f"opencap-dropjump/{trial}_ik.mot", REF / f"{trial}_external_loads.xml")
    exact = bm.inverse_dynamics(model, *args, lowpass=6.0)
    compat = bm.inverse_dynamics(model, *args, lowpass=6.0, simbody_compat=True)
    diff = np.sqrt(np.mean((exact.tau - compat.tau) ** 2, axis=0))
    print(f"{trial}: exact vs Simbody-approximate RMS difference, worst {diff.max():.3f} "
          f"({exact.labels[int(diff.argmax())]})")
    assert 0.01 < diff.max() < 2.0
    # coordinates away from the knees are untouched by the approximation only through the chain
    assert diff[model.coord_index("lumbar_extension")] < 1e-9
