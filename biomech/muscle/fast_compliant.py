"""A fused fast path of the compliant tendon-force derivative for whole muscle sets.

:class:`CompliantDerivative` computes exactly what :func:`biomech.muscle.tendon.compliant_tendon`
returns as its first output, dF~/dt [1/s], for muscles of one curve family ('thelen2003' or
'degroote2016', undamped), in a fraction of the time: every per-muscle constant (geometry
clamps, curve constants, stiffness factors) is computed once from the parameters, the curves
are written out branch-free with a minimal number of numpy calls on preallocated buffers, and
no result object is built. It is meant for right-hand sides evaluated many thousand times
(forward simulation, the in-silico dynamometer). The generic function stays the reference:
the tests hold the two equal to 1e-12.

Same physics as ``compliant_tendon`` (see :mod:`biomech.muscle.tendon`): activation clamped
to [minimum_activation, 1]; tendon stiffness taken at ``STIFFNESS_FLOOR_FORCE`` below it;
Thelen's negative state as a slack tendon; the fixed-width pennation model with its clamps;
a fiber held at its minimum length does not shorten; DeGroote's damping left out of the
velocity solve (OpenSim's explicit mode).

Inputs are 1-D arrays of shape (nm,) (l_MT [m], v_MT [m/s], activation, normalized tendon
force); the result is a new (nm,) array.
"""
from __future__ import annotations

import math

import numpy as np

from biomech.errors import ModelError, SolverError
from biomech.muscle import curves_degroote2016 as dg
from biomech.muscle import curves_thelen2003 as th
from biomech.muscle.geometry import minimum_fiber_length, pennation_minimum_fiber_length
from biomech.muscle.tendon import STIFFNESS_FLOOR_FORCE

__all__ = ["CompliantDerivative", "FAST_FAMILIES"]

#: Curve families with a fused path.
FAST_FAMILIES = ("thelen2003", "degroote2016")


def _family(p, curves) -> str | None:
    fam = np.asarray(p.family)
    if p.n_muscles == 0 or not np.all(fam == fam[0]):
        return None
    family = str(fam[0])
    if family not in FAST_FAMILIES or curves not in ("native", family):
        return None
    damped = np.asarray(p.use_fiber_damping, bool) & (np.nan_to_num(np.asarray(p.fiber_damping, float)) > 0)
    if family == "thelen2003" and np.any(damped):
        return None
    return family


class CompliantDerivative:
    """dF~/dt of the compliant tendon for nm muscles, built once from their parameters.

    ``CompliantDerivative(p, curves='native')``; then ``f(l_mt, v_mt, activation, F)`` with
    (nm,) arrays returns dF~/dt (nm,) [1/s], equal to
    ``compliant_tendon(p, l_mt, v_mt, activation, F, curves)[0]``.

    Supported: all muscles of family 'thelen2003' (undamped) or all 'degroote2016', with
    ``curves`` 'native' or that family (:meth:`supports` says whether a set qualifies).
    Raises :class:`~biomech.errors.ModelError` otherwise, and
    :class:`~biomech.errors.SolverError` (naming the muscles) when the derivative is not finite
    (f_V^-1 is singular where a f_L = 0).
    """

    def __init__(self, p, curves: str = "native"):
        family = _family(p, curves)
        if family is None:
            raise ModelError("CompliantDerivative: needs muscles all of family 'thelen2003' "
                             "(undamped) or all 'degroote2016', with curves 'native' or that "
                             f"family; got families {sorted(set(map(str, p.family)))} and curves "
                             f"{curves!r} (use biomech.muscle.compliant_tendon)")
        self.family = family
        self.names = np.asarray(p.names)
        nm = self.n_muscles = p.n_muscles
        f = lambda name: np.asarray(getattr(p, name), dtype=float).copy()  # noqa: E731
        lts, lopt = f("tendon_slack_length"), f("optimal_fiber_length")
        self._amin = np.nan_to_num(f("minimum_activation"), nan=0.0)
        # geometry (biomech.muscle.geometry, evaluated once)
        w = np.asarray(p.fiber_width, dtype=float)
        self._w2 = w * w
        mx = f("maximum_pennation_angle")
        has_max = np.isfinite(mx)
        lmin_pen = pennation_minimum_fiber_length(p)
        with np.errstate(invalid="ignore"):
            self._lmin_at = np.where(has_max, lmin_pen * np.cos(np.where(has_max, mx, 0.0)), -np.inf)
        self._cos_floor = np.where(has_max, np.cos(np.where(has_max, mx, 0.0)), 0.0)
        self._lmin = minimum_fiber_length(p)
        self._inv_lopt = 1.0 / lopt
        self._vmax = f("max_contraction_velocity") * lopt
        self._any_clamp = bool(np.any(self._lmin > 0))
        self._lmin_pen = lmin_pen
        self._straight = np.asarray(p.pennation_at_optimal, float) <= np.finfo(float).eps
        self._has_straight = bool(self._straight.any())
        b = lambda: np.empty(nm)  # noqa: E731
        self._b = [b() for _ in range(8)]
        self._mask = np.empty(nm, dtype=bool)
        self._mask2 = np.empty(nm, dtype=bool)
        fs = STIFFNESS_FLOOR_FORCE
        if family == "thelen2003":
            etoe, klin = th._tendon_constants(p)
            A = th.FTOE / (math.exp(th.KTOE) - 1.0)
            # tendon length: toe lts + lts etoe/3 log1p(max(F,0)/A) + lts min(F,0)/k0; linear
            # lts (1 + etoe) + lts (F - Ftoe)/klin; k0 the stiffness at the floor force
            k0 = th.KTOE * (fs + A) / etoe
            self._toe_c = lts * etoe / th.KTOE
            self._inv_A = np.full(nm, 1.0 / A)
            self._slack_c = lts / k0
            self._lin_c = lts / klin
            self._lin_off = lts * (1.0 + etoe) - lts * th.FTOE / klin
            self._lts = lts
            # stiffness / lts: toe 3 (max(F, fs) + A)/(etoe lts); linear klin / lts
            self._k_toe = th.KTOE / (etoe * lts)
            self._k_toe_off = self._k_toe * A
            self._k_lin = klin / lts
            self._ftoe = np.full(nm, th.FTOE)
            self._fs = np.full(nm, fs)
            # curves
            self._neg_inv_ka = -1.0 / f("KshapeActive")
            self._kpe_e0 = f("KshapePassive") / f("FmaxMuscleStrain")
            self._inv_den_pe = 1.0 / np.expm1(f("KshapePassive"))
            af, flen, c, f0, w0, s_ecc, s_con = th._fv_constants(p)
            self._inv_af = 1.0 / af
            self._flen_c = flen / c
            self._inv_c = 1.0 / c
            self._f0 = np.asarray(f0, float)
            self._s_con = np.asarray(s_con, float)
            self._s_ecc = np.asarray(s_ecc, float)
            self._zero = np.zeros(nm)
            self._one = np.ones(nm)
            self._call = self._thelen
        else:
            kt = dg._kt(p)
            self._dg_lt_c = lts / kt
            self._lts = lts
            self._k_c = kt / lts
            self._k_off = dg.C3 * kt / lts
            self._fs = np.full(nm, fs)
            s = f("active_force_width_scale")
            self._inv_s = 1.0 / s
            self._x_off = 1.0 - 1.0 / s
            B = dg.B
            self._b1 = B[:, 0:1] + np.zeros((3, nm))
            self._b2 = B[:, 1:2] + np.zeros((3, nm))
            self._b3 = B[:, 2:3] + np.zeros((3, nm))
            self._b4 = B[:, 3:4] + np.zeros((3, nm))
            self._b3x = np.empty((3, nm))
            self._b3y = np.empty((3, nm))
            e0 = f("passive_fiber_strain_at_one_norm_force")
            off = np.exp(dg.KPE * (dg.MIN_NORM_FIBER_LENGTH - 1.0) / e0)
            ignore = np.asarray(p.ignore_passive_fiber_force, bool)
            self._kpe_e0 = dg.KPE / e0
            self._pe_off = off
            self._inv_den_pe = np.where(ignore, 0.0, 1.0 / (np.exp(dg.KPE) - off))
            self._amax = np.ones(nm)
            self._call = self._degroote

    # -------------------------------------------------------------------------------------
    @staticmethod
    def supports(p, curves: str = "native") -> bool:
        """Whether :class:`CompliantDerivative` can be built for these muscles and curves."""
        return isinstance(curves, str) and _family(p, curves) is not None

    def __call__(self, l_mt, v_mt, activation, normalized_tendon_force):
        out = self._call(l_mt, v_mt, activation, normalized_tendon_force)
        if not math.isfinite(float(np.add.reduce(out))):
            bad = [str(n) for n in self.names[~np.isfinite(out)][:8]]
            raise SolverError(f"CompliantDerivative: non-finite state derivative for muscle(s) {bad} "
                              "(check activation, fiber length and tendon force; f_V^-1 is "
                              "singular where a f_L = 0)")
        return out

    # -------------------------------------------------------------------------------------
    def _geometry(self, l_mt, lt, t1, t2):
        """Fiber length into t1, cos(alpha) into t2 (lt: tendon length, overwritten)."""
        np.subtract(l_mt, lt, out=lt)                       # along-tendon fiber length
        if self._any_clamp:
            m = self._mask2
            np.less(lt, self._lmin_at, out=m)               # below the pennation-model minimum
            np.maximum(lt, self._lmin_at, out=lt)
        np.multiply(lt, lt, out=t1)
        np.add(t1, self._w2, out=t1)
        np.sqrt(t1, out=t1)                                 # l_M
        if self._any_clamp:
            np.copyto(t1, self._lmin_pen, where=m)
        np.abs(lt, out=t2)
        np.divide(t2, t1, out=t2)
        np.maximum(t2, self._cos_floor, out=t2)             # cos(alpha), max pennation
        if self._has_straight:
            np.copyto(t2, 1.0, where=self._straight)

    def _held(self, lm, vn):
        """A fiber at its minimum length that would shorten is held (v = 0)."""
        if self._any_clamp:
            m, m2 = self._mask, self._mask2
            np.less_equal(lm, self._lmin, out=m)
            if m.any():
                np.less_equal(vn, 0.0, out=m2)
                np.logical_and(m, m2, out=m)
                np.copyto(vn, 0.0, where=m)

    def _thelen(self, l_mt, v_mt, a, F):
        lt, ks, lm, cos, t1, t2, fv, acl = self._b
        m = self._mask
        # tendon length (toe with slack extension, or linear) and stiffness / l_s
        np.maximum(F, self._zero, out=t1)                   # tendon force carried (>= 0)
        np.multiply(t1, self._inv_A, out=lt)
        np.log1p(lt, out=lt)
        np.multiply(lt, self._toe_c, out=lt)
        np.minimum(F, self._zero, out=t2)
        np.multiply(t2, self._slack_c, out=t2)
        np.add(lt, t2, out=lt)
        np.add(lt, self._lts, out=lt)
        np.greater(F, self._ftoe, out=m)
        np.multiply(F, self._lin_c, out=t2)
        np.add(t2, self._lin_off, out=t2)
        np.copyto(lt, t2, where=m)
        np.maximum(F, self._fs, out=ks)
        np.multiply(ks, self._k_toe, out=ks)
        np.add(ks, self._k_toe_off, out=ks)
        np.copyto(ks, self._k_lin, where=m)
        # fiber geometry; t1 still holds max(F, 0)
        self._geometry(l_mt, lt, lm, cos)
        np.divide(t1, cos, out=fv)                          # fiber force / F0 along the fiber
        # curves at the normalized fiber length
        np.multiply(lm, self._inv_lopt, out=t1)
        np.subtract(t1, 1.0, out=t1)                        # l~M - 1
        np.multiply(t1, self._kpe_e0, out=t2)
        np.expm1(t2, out=t2)
        np.multiply(t2, self._inv_den_pe, out=t2)
        np.maximum(t2, 0.0, out=t2)                         # f_PE
        np.subtract(fv, t2, out=fv)
        np.multiply(t1, t1, out=t1)
        np.multiply(t1, self._neg_inv_ka, out=t1)
        np.exp(t1, out=t1)                                  # f_L
        np.maximum(a, self._amin, out=acl)
        np.minimum(acl, self._one, out=acl)
        np.multiply(t1, acl, out=t1)
        np.divide(fv, t1, out=fv)                           # required f_V
        # Thelen's calcdlceN, branch-free: the regular branch on f_V clipped to [0, f0],
        # plus the linear extrapolation of what was clipped
        np.maximum(fv, self._zero, out=t1)
        np.minimum(t1, self._f0, out=t1)
        np.less_equal(t1, 1.0, out=m)                       # concentric
        np.subtract(fv, t1, out=fv)                         # extrapolated part
        np.multiply(t1, self._inv_c, out=t2)
        np.subtract(self._flen_c, t2, out=t2)               # eccentric denominator
        np.multiply(t1, self._inv_af, out=lt)
        np.add(lt, 1.0, out=lt)                             # concentric denominator
        np.copyto(t2, lt, where=m)
        np.subtract(t1, 1.0, out=t1)
        np.divide(t1, t2, out=t1)
        np.multiply(fv, np.where(m, self._s_con, self._s_ecc), out=fv)
        np.add(t1, fv, out=t1)
        np.multiply(acl, 0.75, out=acl)
        np.add(acl, 0.25, out=acl)
        np.multiply(t1, acl, out=t1)                        # v~M
        self._held(lm, t1)
        np.multiply(t1, self._vmax, out=t1)
        np.divide(t1, cos, out=t1)
        np.subtract(v_mt, t1, out=t1)                       # tendon velocity
        return np.multiply(ks, t1)

    def _degroote(self, l_mt, v_mt, a, F):
        lt, ks, lm, cos, t1, t2, fv, acl = self._b
        # tendon: l_T = l_s + l_s/kT log1p(5 F); stiffness kT (max(F, fs) + c3) / l_s
        np.multiply(F, 1.0 / dg.C1, out=lt)
        np.log1p(lt, out=lt)
        np.multiply(lt, self._dg_lt_c, out=lt)
        np.add(lt, self._lts, out=lt)
        np.maximum(F, self._fs, out=ks)
        np.multiply(ks, self._k_c, out=ks)
        np.add(ks, self._k_off, out=ks)
        self._geometry(l_mt, lt, lm, cos)
        np.divide(F, cos, out=fv)
        np.multiply(lm, self._inv_lopt, out=t1)             # l~M
        # passive
        np.subtract(t1, 1.0, out=t2)
        np.multiply(t2, self._kpe_e0, out=t2)
        np.exp(t2, out=t2)
        np.subtract(t2, self._pe_off, out=t2)
        np.multiply(t2, self._inv_den_pe, out=t2)
        np.subtract(fv, t2, out=fv)
        # active force-length: the three terms at once, shape (3, nm)
        np.multiply(t1, self._inv_s, out=t1)
        np.add(t1, self._x_off, out=t1)                     # x
        X, Y = self._b3x, self._b3y
        np.multiply(self._b4, t1, out=Y)
        np.add(Y, self._b3, out=Y)
        np.subtract(t1, self._b2, out=X)
        np.divide(X, Y, out=X)
        np.multiply(X, X, out=X)
        np.multiply(X, -0.5, out=X)
        np.exp(X, out=X)
        np.multiply(X, self._b1, out=X)
        np.add(X[0], X[1], out=t1)
        np.add(t1, X[2], out=t1)                            # f_L
        np.maximum(a, self._amin, out=acl)
        np.minimum(acl, self._amax, out=acl)
        np.multiply(t1, acl, out=t1)
        np.divide(fv, t1, out=fv)                           # required f_V
        np.subtract(fv, dg.D4, out=fv)
        np.multiply(fv, 1.0 / dg.D1, out=fv)
        np.sinh(fv, out=fv)
        np.subtract(fv, dg.D3, out=fv)
        np.multiply(fv, 1.0 / dg.D2, out=fv)                # v~M
        self._held(lm, fv)
        np.multiply(fv, self._vmax, out=fv)
        np.divide(fv, cos, out=fv)
        np.subtract(v_mt, fv, out=fv)
        return np.multiply(ks, fv)
