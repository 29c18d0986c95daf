"""What is evaluated outside a function's knots or a coordinate's range, against OpenSim 4.6
(tests/reference/make_out_of_range.py): SimmSpline, NaturalCubicSpline (which OpenSim 4.6 reads
as a SimmSpline) and PiecewiseLinearFunction extrapolation with first and second derivatives;
and every muscle's length and moment arms of two models posed with the hip, knee and ankle past
their ranges (the knee's joint functions, MovingPathPoints with their coordinate clamped to the
range for the location, ConditionalPathPoints, all at once)."""
import numpy as np
import pytest
from conftest import ROOT, load, reference

import biomech as bm
from biomech.spec.functions import NaturalCubicSpline, PiecewiseLinear, SimmSpline


@pytest.fixture(scope="module")
def ref():
    return reference("out_of_range.npz")


@pytest.mark.parametrize("name, cls", [("SimmSpline", SimmSpline), ("NaturalCubicSpline", NaturalCubicSpline),
                                       ("PiecewiseLinearFunction", PiecewiseLinear)])
def test_functions_past_their_knots_are_opensims(ref, name, cls):
    x, xq = ref["knots_x"], ref["query"]
    f = cls(x, ref["knots_y"])
    theirs = ref[name]
    outside = (xq < x[0]) | (xq > x[-1])
    assert outside.sum() > 20
    np.testing.assert_allclose(f.value(xq), theirs[:, 0], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(f.d1(xq), theirs[:, 1], rtol=1e-11, atol=1e-11)
    if name != "PiecewiseLinearFunction":
        # OpenSim's SimmSpline: 2 c_k at a knot, 0 outside (linear extrapolation)
        np.testing.assert_allclose(f.d2(xq), theirs[:, 2], rtol=1e-10, atol=1e-10)
    if name == "NaturalCubicSpline":
        assert str(ref["NaturalCubicSpline_class"]) == "SimmSpline"


def _gait10dof18musc():
    return bm.load_model(ROOT / "data" / "gait10dof18musc" / "gait10dof18musc.osim")


@pytest.mark.parametrize("case", ["gait10dof", "gait2392"])
def test_muscle_paths_with_coordinates_past_their_ranges_are_opensims(ref, case):
    model = load("gait2392") if case == "gait2392" else _gait10dof18musc()
    assert list(model.muscles.names) == list(ref[f"{case}_muscles"])
    coords = [str(c) for c in ref["coords"]]
    ranges = ref[f"{case}_ranges"]
    q = np.tile(model.default_q(), (len(ref["poses"]), 1))
    for c, name in enumerate(coords):
        q[:, model.coord_index(name)] = ref["poses"][:, c]
    past = (ref["poses"] < ranges[:, 0]) | (ref["poses"] > ranges[:, 1])
    assert past.any(axis=1).sum() >= 6 and past[:, 1].sum() >= 4  # the knee past its range in 4 poses
    geo = bm.muscle_geometry(model, model.apply_couplers(q) if model.couplers else q)
    np.testing.assert_allclose(geo.lengths, ref[f"{case}_lengths"], rtol=0, atol=1e-9)
    arms = np.stack([geo.moment_arms[..., model.coord_index(n)] for n in coords], axis=-1)
    np.testing.assert_allclose(arms, ref[f"{case}_moment_arms"], rtol=0, atol=1e-7)
