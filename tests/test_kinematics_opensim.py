"""Body and marker kinematics, masses and inertias against OpenSim 4.6 (tests/reference/make_kinematics.py)."""
import numpy as np
import pytest

from biomech.model.kinematics import body_poses, marker_positions
from conftest import load, reference

CASES = ["gait2392", "gait10dof", "hamner", "laiarnold", "arm26"]


@pytest.mark.parametrize("name", CASES)
def test_body_poses_match_opensim(name):
    model = load(name, muscles=False)
    ref = reference(f"kinematics_{name}.npz")
    assert tuple(ref["coord_names"]) == model.coord_names
    assert tuple(ref["body_names"]) == model.body_names
    assert ref["q"].shape[0] >= 50
    pos, rot = body_poses(model, ref["q"])
    assert np.abs(pos - ref["body_pos"]).max() < 1e-6
    # orientation error as the angle of R_ref^T R
    rel = np.einsum("nbji,nbjk->nbik", ref["body_rot"], rot)
    angle = np.arccos(np.clip((np.trace(rel, axis1=-2, axis2=-1) - 1) / 2, -1, 1))
    assert angle.max() < 1e-6


@pytest.mark.parametrize("name", CASES)
def test_markers_match_opensim(name):
    model = load(name, muscles=False)
    ref = reference(f"kinematics_{name}.npz")
    assert tuple(ref["marker_names"]) == model.marker_names
    if len(model.marker_names):
        assert np.abs(marker_positions(model, ref["q"]) - ref["marker_pos"]).max() < 1e-6


@pytest.mark.parametrize("name", CASES)
def test_mass_properties_carried_exactly(name):
    model = load(name, muscles=False)
    ref = reference(f"kinematics_{name}.npz")
    assert model.total_mass == pytest.approx(float(ref["total_mass"]), rel=1e-12, abs=1e-12)
    for b, body in enumerate(model.spec.bodies):
        assert body.mass == pytest.approx(ref["body_mass"][b], abs=1e-12)
        np.testing.assert_allclose(body.com, ref["body_com"][b], atol=1e-12)
        I = body.inertia
        np.testing.assert_allclose([I[0, 0], I[1, 1], I[2, 2], I[0, 1], I[0, 2], I[1, 2]], ref["body_inertia"][b],
                                   atol=1e-12)
    # and Pinocchio carries the same total mass
    assert sum(model.pin.inertias[j].mass for j in range(model.pin.njoints)) == pytest.approx(model.total_mass)
    np.testing.assert_allclose(model.gravity, ref["gravity"], atol=1e-12)
