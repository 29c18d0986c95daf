"""check-paths finds the conditional-path-point switches, at the angles the model defines."""
import numpy as np

from biomech.path.continuity import check_paths
from biomech.spec.paths import CONDITIONAL_TOLERANCE
from conftest import load


def test_jumps_are_located_at_conditional_point_switches():
    model = load("gait2392")
    jumps = check_paths(model, coordinates=["knee_angle_r", "hip_flexion_r"])
    assert len(jumps) >= 8
    specs = {m.name: m for m in model.muscles.specs}
    for j in jumps:
        switches = [b + s * CONDITIONAL_TOLERANCE for p in specs[j.muscle].points
                    if p.kind == "conditional" and p.coordinate == j.coordinate
                    for b, s in ((p.range[0], -1), (p.range[1], 1))]
        assert switches, f"{j.muscle} has no conditional point on {j.coordinate}"
        assert min(abs(np.array(switches) - j.at)) < 1e-6, (j, switches)
        assert abs(j.length_jump) > 1e-5 or abs(j.moment_arm_jump) > 1e-3


def test_smooth_model_has_no_jumps():
    """gait10dof's vasti use moving points (smooth); only its conditional points may jump."""
    model = load("gait10dof")
    jumps = check_paths(model, coordinates=["ankle_angle_r"])
    assert jumps == []
