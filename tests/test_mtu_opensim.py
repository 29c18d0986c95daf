"""Isolated MTU simulations against OpenSim 4.6 forward simulations of the same muscle under
the same prescribed length and excitation (tests/reference/make_mtu_simulations.py: one-muscle
models, SimmSpline length, PiecewiseLinearFunction excitation, Manager at accuracy 1e-9).

Acceptance: tendon-force RMS error below 0.5% F0 for DeGrooteFregly2016 and Thelen2003, below
1% for Millard2012 with its default fiber damping. The fully-activated formulation runs on
the same trials and its difference from the compliant one is measured and printed
(``pytest -s``), not hidden.
"""
from __future__ import annotations

import bisect
import functools

import numpy as np
import pytest

from biomech.spec.functions import SimmSpline
from biomech.muscle import MuscleParameters, default_parameters
from biomech.muscle.simulate import PiecewiseLinear, simulate_mtu
from conftest import DATA, load, reference

FILES = {"thelen2003": "gait2392", "millard2012": DATA / "gait2392" / "gait2392_millard2012muscle.osim"}
#: acceptance: tendon-force RMS error / F0
RMS_TOL = {"thelen2003": 0.005, "degroote2016": 0.005, "millard2012": 0.01}
#: the trials simulated per class (Millard's curves cost ~3 ms per evaluation, so one trial:
#: the one with a stretch-shorten cycle at the excitation floor)
TRIALS = {"thelen2003": None, "degroote2016": None, "millard2012": ["stretch_shorten"]}
RTOL = {"thelen2003": 1e-5, "degroote2016": 1e-5, "millard2012": 1e-3}


class _Splines:
    """OpenSim SimmSplines through the same knot times, one per column, evaluated together."""

    def __init__(self, x, Y):
        s = [SimmSpline(x, Y[:, j]) for j in range(Y.shape[1])]
        self.x = list(map(float, x))
        self.y, self.b, self.c, self.d = (np.stack([getattr(k, f) for k in s], axis=1) for f in "ybcd")

    def _at(self, t):
        k = min(max(bisect.bisect_right(self.x, t) - 1, 0), len(self.x) - 2)
        return k, t - self.x[k]

    def value(self, t):
        k, dx = self._at(t)
        return self.y[k] + dx * (self.b[k] + dx * (self.c[k] + dx * self.d[k]))

    def d1(self, t):
        k, dx = self._at(t)
        return self.b[k] + dx * (2.0 * self.c[k] + 3.0 * dx * self.d[k])


def _parameters(family, d) -> MuscleParameters:
    muscles = [str(m) for m in d["muscles"]]
    if family == "degroote2016":
        parts = []
        for m in muscles:
            over = {k.split("__param_")[1]: float(d[k]) for k in d if k.startswith(f"{m}__param_")}
            parts.append(default_parameters("DeGrooteFregly2016Muscle", [m], **over))
        return MuscleParameters.concatenate(parts)
    model = load(FILES[family]) if isinstance(FILES[family], str) else _load_path(FILES[family])
    return model.muscles.params.select(muscles)


def _load_path(path):
    import warnings

    import biomech
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        return biomech.load_model(path)


@functools.lru_cache(maxsize=None)
def _simulate(family, tendon, trials=None, rtol=1e-5):
    d = reference(f"mtu_sim_{family}.npz")
    muscles = [str(m) for m in d["muscles"]]
    trials = trials or [str(t) for t in d["trials"]]
    cols = [(m, tr) for m in muscles for tr in trials]
    p = _parameters(family, d).select([muscles.index(m) for m, _ in cols])
    length = _Splines(d["length_knot_time"], np.stack([d[f"{m}__{tr}__length_knots"] for m, tr in cols], axis=1))
    exc = [PiecewiseLinear(*d[f"{m}__{tr}__excitation_knots"].T) for m, tr in cols]
    r = simulate_mtu(p, length.value, lambda t: np.array([f(t) for f in exc]), d["time"], v_mt=length.d1,
                     tendon=tendon, rtol=rtol, atol=rtol * 1e-2)
    return d, cols, p, r


@pytest.fixture(scope="module", params=["thelen2003", "degroote2016", "millard2012"])
def compliant(request):
    family = request.param
    trials = TRIALS[family] and tuple(TRIALS[family])
    return (family, *_simulate(family, "compliant", trials, RTOL[family]))


def _rms(x):
    return float(np.sqrt(np.mean(np.square(x))))


def test_inputs_are_opensims(compliant):
    """The prescribed length and speed and the excitation are the ones OpenSim simulated."""
    family, d, cols, p, r = compliant
    for k, (m, tr) in enumerate(cols):
        key = f"{m}__{tr}__"
        assert np.abs(r.mtu_length[:, k] - d[key + "mtu_length"]).max() < 1e-12
        assert np.abs(r.mtu_velocity[:, k] - d[key + "mtu_speed"]).max() < 1e-9
        assert np.abs(r.excitation[:, k] - d[key + "excitation"]).max() < 1e-12


def test_tendon_force_matches_opensim_forward_simulation(compliant):
    family, d, cols, p, r = compliant
    f0 = np.asarray(p.max_isometric_force)
    for k, (m, tr) in enumerate(cols):
        key = f"{m}__{tr}__"
        rms = _rms(r.tendon_force[:, k] - d[key + "tendon_force"]) / f0[k]
        peak = np.abs(r.tendon_force[:, k] - d[key + "tendon_force"]).max() / f0[k]
        print(f"{family} {m} {tr}: tendon force RMS error {100 * rms:.4f}% F0 (max {100 * peak:.3f}%)")
        assert rms < RMS_TOL[family], f"{m} {tr}: RMS {100 * rms:.3f}% F0"
        # the trial is demanding: forces near F0 and at the floor, both as in OpenSim
        assert d[key + "tendon_force"].max() > 0.8 * f0[k]
        assert (d[key + "excitation"] == d[f"{m}__floor"]).mean() > 0.2


def test_activation_and_fiber_match_opensim(compliant):
    family, d, cols, p, r = compliant
    lopt = np.asarray(p.optimal_fiber_length)
    vmax = np.asarray(p.max_contraction_velocity) * lopt
    tol_l = 2e-3 if family == "millard2012" else 1e-4
    for k, (m, tr) in enumerate(cols):
        key = f"{m}__{tr}__"
        # integration tolerance bound (rtol 1e-5, Millard 1e-3)
        assert np.abs(r.activation[:, k] - d[key + "activation"]).max() < (5e-3 if family == "millard2012" else 5e-4)
        assert _rms(r.fiber_length[:, k] - d[key + "fiber_length"]) / lopt[k] < tol_l
        assert _rms(r.pennation_angle[:, k] - d[key + "pennation_angle"]) < 10 * tol_l
        assert _rms(r.fiber_velocity[:, k] - d[key + "fiber_velocity"]) / vmax[k] < 50 * tol_l


@pytest.mark.parametrize("family", ["thelen2003", "degroote2016"])
def test_fully_activated_against_compliant_side_by_side(family):
    """The thesis' state (tendon force a A + P at the fully-activated tendon state) on the same
    trials as the compliant model and OpenSim. The difference is the price of making the
    force linear in activation; it is measured here and printed (not an approximation error
    to be driven to zero). Bounds from the measured values (about 1-6% F0 RMS, up to ~35%
    F0 briefly, after fast activation changes), to catch regressions."""
    d, cols, p, fa = _simulate(family, "fully-activated", None, RTOL[family])
    _, _, _, co = _simulate(family, "compliant", None, RTOL[family])
    f0 = np.asarray(p.max_isometric_force)
    print(f"\n{family}: fully-activated vs compliant tendon force (% F0); compliant vs OpenSim")
    worst = 0.0
    for k, (m, tr) in enumerate(cols):
        diff = (fa.tendon_force[:, k] - co.tendon_force[:, k]) / f0[k]
        osim = (co.tendon_force[:, k] - d[f"{m}__{tr}__tendon_force"]) / f0[k]
        print(f"  {m:9s} {tr:16s} FA-compliant RMS {100 * _rms(diff):5.2f}  max {100 * np.abs(diff).max():5.1f}"
              f"  mean {100 * diff.mean():+5.2f} | compliant-OpenSim RMS {100 * _rms(osim):.4f}")
        worst = max(worst, _rms(diff))
        assert np.all(np.isfinite(diff))
        # where the activation has been at 1 for a while the two coincide
        full = np.convolve(fa.activation[:, k] > 0.999, np.ones(50), "same") >= 50
        if full.any():
            assert np.abs(diff[full]).max() < 0.02
    assert 0.002 < worst < 0.08
