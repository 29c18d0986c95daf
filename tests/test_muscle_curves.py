"""Muscle curve families against OpenSim 4.6 (reference files from
tests/reference/make_muscle_curves.py) and against identities and finite differences."""
from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from biomech.muscle import curves_degroote2016 as DG
from biomech.muscle import curves_millard2012 as MI
from biomech.muscle import curves_thelen2003 as TH
from biomech.muscle import curves_zajac1989 as ZA
from biomech.muscle import default_parameters, get_curves, MuscleParameters

REF = Path(__file__).parent / "reference" / "data"
RTOL_EXACT = 1e-9    # degroote2016, thelen2003
RTOL_BEZIER = 1e-6   # millard2012


def close(mine, ref, rtol, scale=1.0):
    """|mine - ref| <= rtol * max(|ref|, scale) everywhere; returns the worst ratio."""
    mine, ref = np.asarray(mine, float), np.asarray(ref, float)
    assert mine.shape == ref.shape
    err = np.abs(mine - ref) / np.maximum(np.abs(ref), scale)
    assert np.all(np.isfinite(mine))
    assert err.max() <= rtol, f"max relative error {err.max():.3g} at {np.unravel_index(err.argmax(), err.shape)}"
    return err.max()


def params_from_npz(data, cls, prefix="param_", rename=None, n=None):
    rename = rename or {}
    keys = [k for k in data.files if k.startswith(prefix)]
    n = n or len(data[keys[0]])
    overrides = {rename.get(k[len(prefix):], k[len(prefix):]): data[k] for k in keys}
    return default_parameters(cls, n, **overrides)


# ------------------------------------------------------------------------------------------
# OpenSim references
# ------------------------------------------------------------------------------------------
@pytest.fixture(scope="module")
def degroote():
    d = np.load(REF / "muscle_curves_degroote2016.npz")
    p = params_from_npz(d, "DeGrooteFregly2016Muscle")
    return d, p


def test_degroote_matches_opensim(degroote):
    d, p = degroote
    col = lambda x: np.asarray(x)[:, None]  # grid on axis 0, parameter sets on axis 1  # noqa: E731
    fl, dfl = DG.active_force_length(col(d["l"]), p)
    close(fl.T, d["fl"], RTOL_EXACT)
    close(dfl.T, d["dfl"], RTOL_EXACT)
    fpe, dfpe = DG.passive_force_length(col(d["l"]), p)
    close(fpe.T, d["fpe"], RTOL_EXACT)
    close(dfpe.T, d["dfpe"], RTOL_EXACT)
    fv, _ = DG.force_velocity(col(d["v"]), p)
    close(fv.T, d["fv"], RTOL_EXACT)
    v, _ = DG.force_velocity_inverse(col(d["fv_grid"]), p)
    close(v.T, d["fvinv"], RTOL_EXACT)
    ft, dft = DG.tendon_force_length(col(d["lt"]), p)
    close(ft.T, d["ft"], RTOL_EXACT)
    close(dft.T, d["dft"], RTOL_EXACT)
    lt, dlt = DG.tendon_force_length_inverse(col(d["ft_grid"]), p)
    close(lt.T, d["ltinv"], RTOL_EXACT)
    close(dlt.T, d["dltinv"], RTOL_EXACT)
    assert np.all(d["fpe"][3] == 0) and np.all(fpe[:, 3] == 0)  # ignore_passive_fiber_force


@pytest.fixture(scope="module")
def thelen():
    d = np.load(REF / "muscle_curves_thelen2003.npz")
    return d, params_from_npz(d, "Thelen2003Muscle")


def test_thelen_matches_opensim(thelen):
    d, p = thelen
    T = lambda x: np.asarray(x).T  # samples on axis 0, muscles on axis 1  # noqa: E731
    lm, lt, a = T(d["norm_fiber_length"]), T(d["norm_tendon_length"]), T(d["activation"])
    fl, dfl = TH.active_force_length(lm, p)
    close(fl, T(d["fal"]), RTOL_EXACT)
    fpe, dfpe = TH.passive_force_length(lm, p)
    close(fpe, T(d["fpe"]), RTOL_EXACT)
    assert np.any(T(d["fpe"]) > 0.05) and np.any(T(d["fpe"]) == 0)  # both branches sampled
    ft, dft = TH.tendon_force_length(lt, p)
    close(ft, T(d["fse"]), RTOL_EXACT)
    close(dft, T(d["dfse"]), RTOL_EXACT)
    # fiber stiffness (normalized): a f_V df_L/dl + df_PE/dl
    fv = T(d["fv"])
    close(a * fv * dfl + dfpe, T(d["fiber_stiffness"]), RTOL_EXACT)
    # velocity from force (calcdlceN), incl. both extrapolations
    assert np.any(fv < 0) and np.any(fv > 0.95 * p.Flen)
    v, _ = TH.force_velocity_inverse(fv, p, a)
    close(v, T(d["norm_fiber_velocity"]), RTOL_EXACT)


@pytest.fixture(scope="module")
def millard():
    d = np.load(REF / "muscle_curves_millard2012.npz")
    n = len(d["afl"])
    base = default_parameters("Millard2012EquilibriumMuscle", n)
    # free curve objects: OpenSim's muscle-level adjustments do not apply, so set raw values
    fields = {k[len("param_"):]: d[k] for k in d.files
              if k.startswith("param_") and not k.startswith("param_fvinv_")}
    p = base.replace(**fields)
    inv = {k[len("param_fvinv_"):]: d[k] for k in d.files if k.startswith("param_fvinv_")}
    return d, p, inv


def test_millard_matches_opensim(millard):
    d, p, inv = millard
    col = lambda x: np.asarray(x)[:, None]  # noqa: E731
    for fn, grid, key in ((MI.active_force_length, "l", "afl"), (MI.force_velocity, "v", "fv"),
                          (MI.passive_force_length, "l", "fpe"), (MI.tendon_force_length, "lt", "fse")):
        y, dy = fn(col(d[grid]), p)
        close(y.T, d[key], RTOL_BEZIER)
        close(dy.T, d["d" + key], RTOL_BEZIER)
    q = p.replace(**{f"fv_{k}": v for k, v in inv.items() if "slope_at_vmax" not in k})
    curve = MI.force_velocity_inverse_curve(q, inv["concentric_slope_at_vmax"],
                                            inv["eccentric_slope_at_vmax"])
    y, dy = curve(col(d["fv_grid"]))
    close(y.T, d["fvinv"], RTOL_BEZIER)
    close(dy.T, d["dfvinv"], RTOL_BEZIER)


def test_millard_optional_properties_match_opensim(millard):
    """Parser-computed defaults of empty optional curve properties equal OpenSim's in-use values."""
    d, _, _ = millard
    p = default_parameters("Millard2012EquilibriumMuscle", 1)
    for key in ("fpe_stiffness_at_low_force", "fpe_stiffness_at_one_norm_force", "fpe_curviness",
                "fse_stiffness_at_one_norm_force", "fse_norm_force_at_toe_end", "fse_curviness"):
        assert getattr(p, key)[0] == pytest.approx(d["param_" + key][0], rel=1e-15)


# ------------------------------------------------------------------------------------------
# identities and finite differences, for every family
# ------------------------------------------------------------------------------------------
def family_params():
    th = default_parameters("Thelen2003Muscle", 2, KshapeActive=[0.45, 0.3], Flen=[1.4, 1.8],
                            Af=[0.25, 0.3], FmaxTendonStrain=[0.04, 0.06])
    dg = default_parameters("DeGrooteFregly2016Muscle", 2, active_force_width_scale=[1.0, 1.4],
                            tendon_strain_at_one_norm_force=[0.049, 0.1])
    # undamped compliant Millard muscles: OpenSim sets the slopes at vmax so that the
    # force-velocity curve and the fvInvCurve are inverses of each other
    mi = default_parameters("Millard2012EquilibriumMuscle", 2, fiber_damping=[0.0, 0.0],
                            fv_concentric_slope_near_vmax=[0.25, 0.3],
                            fv_max_eccentric_velocity_force_multiplier=[1.4, 1.6])
    return {"thelen2003": th, "degroote2016": dg, "millard2012": mi, "zajac1989": dg}


FAMILIES = ["thelen2003", "degroote2016", "millard2012", "zajac1989"]


@pytest.mark.parametrize("family", FAMILIES)
def test_force_velocity_inverse_identity(family):
    c, p = get_curves(family), family_params()[family]
    for a in (1.0, 0.3):
        # within Thelen's activation-scaled v_max (k = 0.25 + 0.75 a), beyond which f_V = 0
        v = (0.25 + 0.75 * a) * np.linspace(-0.85, 0.85, 341)[:, None] + np.zeros(2)
        f, _ = c.force_velocity(v, p, a)
        v2, _ = c.force_velocity_inverse(f, p, a)
        np.testing.assert_allclose(v2, v, rtol=0, atol=1e-10)
        f3, _ = c.force_velocity(v2, p, a)
        np.testing.assert_allclose(f3, f, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("family", FAMILIES)
def test_tendon_inverse_identity(family):
    c, p = get_curves(family), family_params()[family]
    f = np.linspace(0.001, 2.0, 400)[:, None] + np.zeros(2)
    l, dl = c.tendon_force_length_inverse(f, p)
    f2, df = c.tendon_force_length(l, p)
    np.testing.assert_allclose(f2, f, rtol=1e-11, atol=1e-12)
    np.testing.assert_allclose(dl * df, 1.0, rtol=1e-9)


@pytest.mark.parametrize("family", ["thelen2003", "millard2012", "zajac1989"])
def test_slack_tendon_and_fiber_carry_no_force(family):
    c, p = get_curves(family), family_params()[family]
    ft, dft = c.tendon_force_length(np.linspace(0.8, 1.0, 50)[:, None] + np.zeros(2), p)
    assert np.all(ft == 0) and np.all(dft == 0)
    # passive fiber: zero up to its slack length (1 for Thelen/zajac, 1 + e0 for Millard)
    slack = 1.0 + (p.fpe_strain_at_zero_force if family == "millard2012" else 0.0)
    l = slack - np.linspace(0.0, 0.5, 50)[:, None]
    fpe, dfpe = c.passive_force_length(l, p)
    assert np.all(fpe == 0) and np.all(dfpe == 0)
    assert np.all(c.passive_force_length(slack + 0.1 + np.zeros(2), p)[0] > 0)


def test_degroote_passive_zero_at_its_offset_point():
    p = family_params()["degroote2016"]
    f, _ = DG.passive_force_length(np.full(2, 0.2), p)
    np.testing.assert_allclose(f, 0.0, atol=1e-16)
    f, _ = DG.passive_force_length(1.0 + p.passive_fiber_strain_at_one_norm_force, p)
    np.testing.assert_allclose(f, 1.0, rtol=1e-14)


def _fd_check(fn, x, h=1e-6, rtol=2e-6, atol=1e-7):
    y, dy = fn(x)
    yp, _ = fn(x + h)
    ym, _ = fn(x - h)
    fd = (yp - ym) / (2 * h)
    np.testing.assert_allclose(dy, fd, rtol=rtol, atol=atol * np.maximum(1, np.abs(fd).max()))


def _away(x, kinks, margin=1e-4):
    """Drop grid points within ``margin`` of the curve's kinks (per-muscle kinks allowed)."""
    keep = np.ones(x.shape[0], dtype=bool)
    for k in kinks:
        keep &= np.all(np.abs(x - np.asarray(k)) > margin, axis=1)
    return x[keep]


@pytest.mark.parametrize("family", FAMILIES)
def test_derivatives_match_finite_differences(family):
    c, p = get_curves(family), family_params()[family]
    z = np.zeros(2)
    l = np.linspace(0.3, 1.9, 401)[:, None] + z
    v = np.linspace(-1.1, 1.1, 401)[:, None] + z
    lt = np.linspace(0.99, 1.12, 401)[:, None] + z
    f = np.linspace(0.02, 1.7, 401)[:, None] + z
    ft = np.linspace(0.005, 2.0, 401)[:, None] + z
    kinks_l, kinks_v, kinks_lt, kinks_f, kinks_ft = [], [], [1.0], [], []
    if family == "thelen2003":
        C = TH.constants(p)
        etoe, f0, w0 = C.etoe, C.f0, C.w0
        kinks_l, kinks_lt = [1.0], [1.0, 1.0 + etoe]
        kinks_v = [0.0, 0.25 + 0.75 * w0 * 0 - 1.0, w0, -1.0]   # a = 1: v = w
        kinks_f, kinks_ft = [0.0, 1.0, f0], [TH.FTOE]
    if family == "zajac1989":
        kinks_l = [1.0, ZA.PE_END]
        kinks_lt = [1.0, 1.0 + ZA.T_STRAIN_SWITCH]
        kinks_ft = [ZA.T_FSWITCH]
    if family == "millard2012":
        kinks_l = [p.fpe_strain_at_zero_force + 1.0, p.afl_min_norm_active_fiber_length,
                   p.afl_max_norm_active_fiber_length]
        kinks_v = [-1.0, 1.0]
        kinks_lt = [1.0]
    _fd_check(lambda x: c.active_force_length(x, p), _away(l, kinks_l))
    _fd_check(lambda x: c.passive_force_length(x, p), _away(l, kinks_l))
    _fd_check(lambda x: c.force_velocity(x, p, 1.0), _away(v, kinks_v))
    _fd_check(lambda x: c.force_velocity_inverse(x, p, 1.0), _away(f, kinks_f))
    _fd_check(lambda x: c.tendon_force_length(x, p), _away(lt, kinks_lt))
    _fd_check(lambda x: c.tendon_force_length_inverse(x, p), _away(ft, kinks_ft))


def test_thelen_force_velocity_is_activation_dependent():
    p = family_params()["thelen2003"]
    v1, _ = TH.force_velocity_inverse(0.5 + np.zeros(2), p, 1.0)
    v2, _ = TH.force_velocity_inverse(0.5 + np.zeros(2), p, 0.2)
    np.testing.assert_allclose(v2, v1 * (0.25 + 0.75 * 0.2), rtol=1e-15)
    f, df = TH.force_velocity(np.full(2, -2.0), p, 1.0)  # beyond vmax: OpenSim's max(0, fv)
    assert np.all(f == 0) and np.all(df == 0)


def test_zajac_seed_formulas():
    p = family_params()["zajac1989"]
    # the seed's inverse tendon curve, verbatim, below the switch
    F = np.linspace(0.0, 0.3086, 50)[:, None] + np.zeros(2)
    l, _ = ZA.tendon_force_length_inverse(F, p)
    np.testing.assert_allclose(l, 1 + np.log(F / 0.10377 + 1) / 91, rtol=1e-15)
    F = np.linspace(0.31, 2.0, 50)[:, None] + np.zeros(2)
    l, _ = ZA.tendon_force_length_inverse(F, p)
    np.testing.assert_allclose(l, 1 + (F + 0.26029) / 37.526, rtol=3e-6)  # offset decision
    x = np.linspace(1.0, 1.6, 30)[:, None] + np.zeros(2)
    np.testing.assert_allclose(ZA.passive_force_length(x, p)[0], 8 * (x - 1) ** 3, rtol=1e-14)
    assert np.all(ZA.passive_force_length(np.full(2, 1.7), p)[0] == 2.0)
    z = 2.25 * (x - 0.95)
    np.testing.assert_allclose(ZA.active_force_length(x, p)[0], np.exp(-z ** 4 - z ** 2 / 4), rtol=1e-14)
    fv = np.linspace(0.01, 1.8, 40)[:, None] + np.zeros(2)
    np.testing.assert_allclose(ZA.force_velocity_inverse(fv, p)[0], 0.18 * np.log(fv) + 0.04, rtol=1e-14)
    # continuity of the decided pieces
    e = ZA.T_STRAIN_SWITCH
    lo, _ = ZA.tendon_force_length(1 + e - 1e-12 + np.zeros(2), p)
    hi, _ = ZA.tendon_force_length(1 + e + 1e-12 + np.zeros(2), p)
    np.testing.assert_allclose(lo, hi, atol=1e-9)


def test_native_dispatch_equals_each_family():
    fp = family_params()
    p = MuscleParameters.concatenate([fp["thelen2003"], fp["degroote2016"], fp["millard2012"]])
    l = np.linspace(0.5, 1.5, 7)[:, None] + np.zeros(6)
    y, dy = get_curves("native").active_force_length(l, p)
    for k, fam in enumerate(["thelen2003", "degroote2016", "millard2012"]):
        yy, dd = get_curves(fam).active_force_length(l[:, 2 * k:2 * k + 2], fp[fam])
        np.testing.assert_array_equal(y[:, 2 * k:2 * k + 2], yy)
        np.testing.assert_array_equal(dy[:, 2 * k:2 * k + 2], dd)
