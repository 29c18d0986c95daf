"""The single-abscissa path of the piecewise cubics (SimmSpline, NaturalCubicSpline) gives the
same bits as the array path: inside, at and just beyond the knots, and outside (extrapolation)."""
import numpy as np
import pytest

from biomech.spec.functions import NaturalCubicSpline, SimmSpline


@pytest.mark.parametrize("cls", [SimmSpline, NaturalCubicSpline])
def test_single_abscissa_equals_the_array_path(cls):
    rng = np.random.default_rng(3)
    x = np.sort(rng.uniform(-2.0, 2.0, 9))
    f = cls(x, rng.normal(size=9))
    xs = np.concatenate([rng.uniform(-3.0, 3.0, 500), x, x + 1e-13, x - 1e-13, x + 1e-7])
    many = [f.value(xs), f.d1(xs), f.d2(xs)]
    for i, xq in enumerate(xs):
        for shape_of in (lambda v: v, lambda v: np.array(v), lambda v: np.array([v])):
            one = [f.value(shape_of(xq)), f.d1(shape_of(xq)), f.d2(shape_of(xq))]
            assert all(np.shape(o) == np.shape(shape_of(xq)) for o in one)
            assert [float(np.ravel(o)[0]) for o in one] == [m[i] for m in many]
        v, d1, d2 = f.value_d1_d2(np.array([xq]))
        assert (v[0], d1[0], d2[0]) == (many[0][i], many[1][i], many[2][i])
