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
            k0 = th.KTOE * (fs + A) / etoe          # stiffness at the floor force
            one, zero = np.ones(nm), np.zeros(nm)
            af, flen, c, f0, _, s_ecc, s_con = th._fv_constants(p)
            # stacked rows: from F, [max(F, 0), max(F, fs), F] -> [1 + F/A, toe stiffness / l_s,
            # linear tendon length]
            t_lo = np.stack([zero, np.full(nm, fs), np.full(nm, -np.inf)])
            t_mul = np.stack([np.full(nm, 1.0 / A), th.KTOE / (etoe * lts), lts / klin])
            t_add = np.stack([one, th.KTOE * A / (etoe * lts), lts * (1.0 + etoe) - lts * th.FTOE / klin])
            # curves: rows [l~M - 1, (l~M - 1)^2] times [kPE/e0, -1/KshapeActive], then exp
            c_mul = np.stack([f("KshapePassive") / f("FmaxMuscleStrain"), -1.0 / f("KshapeActive")])
            # force-velocity denominators [concentric, eccentric] = d_add + d_mul f
            d_mul = np.stack([1.0 / af, -1.0 / c])
            d_add = np.stack([one, flen / c])
            cos_floor = np.where(self._straight, 1.0, self._cos_floor)
            self._consts = (
                t_lo, t_mul, t_add, lts * etoe / th.KTOE, lts, np.full(nm, th.FTOE), klin / lts,
                lts / k0, zero, self._lmin_at, np.sqrt(self._w2), self._lmin_pen, cos_floor,
                self._inv_lopt, one, c_mul, 1.0 / np.expm1(f("KshapePassive")), self._amin,
                np.asarray(f0, float), d_mul, d_add, np.asarray(s_con, float),
                np.asarray(s_ecc, float), 0.75 * self._vmax, 0.25 * self._vmax, self._lmin)
            self._bufs = (np.empty((3, nm)), np.empty((2, nm)), np.empty((2, nm)), np.empty(nm),
                          np.empty(nm), np.empty(nm), np.empty(nm), np.empty(nm), np.empty(nm),
                          np.empty(nm, bool), np.empty(nm, bool))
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
        (t_lo, t_mul, t_add, toe_c, lts, ftoe, k_lin, slack_c, zero, lmin_at, w, lmin_pen,
         cos_floor, inv_lopt, one, c_mul, inv_den_pe, amin, f0, d_mul, d_add, s_con, s_ecc,
         kv1, kv0, lmin) = self._consts
        T, X, D, lat, lm, cos, fv, ac, fc, m, m2 = self._bufs
        mul, add, sub, div, cpy = np.multiply, np.add, np.subtract, np.divide, np.copyto
        # tendon length and stiffness / l_s (Thelen toe, linear above Ftoe, slack below 0)
        np.maximum(F, t_lo, out=T)
        mul(T, t_mul, out=T)
        add(T, t_add, out=T)
        lt, ks = T[0], T[1]
        np.log(lt, out=lt)
        mul(lt, toe_c, out=lt)
        add(lt, lts, out=lt)
        np.greater(F, ftoe, out=m)
        cpy(lt, T[2], where=m)
        cpy(ks, k_lin, where=m)
        slack = np.minimum.reduce(F) < 0.0
        if slack:
            np.minimum(F, zero, out=fc)
            mul(fc, slack_c, out=fc)
            add(lt, fc, out=lt)
        # fixed-width pennation: fiber length and cos(alpha)
        sub(l_mt, lt, out=lat)
        np.less(lat, lmin_at, out=m2)
        np.maximum(lat, lmin_at, out=lat)
        np.hypot(lat, w, out=lm)
        cpy(lm, lmin_pen, where=m2)
        div(lat, lm, out=cos)
        np.fmax(cos, cos_floor, out=cos)
        # f_PE and f_L
        d = X[0]
        mul(lm, inv_lopt, out=d)
        sub(d, one, out=d)
        mul(d, d, out=X[1])
        mul(X, c_mul, out=X)
        np.exp(X, out=X)
        fpe, fl = X[0], X[1]
        sub(fpe, one, out=fpe)
        np.maximum(fpe, zero, out=fpe)
        mul(fpe, inv_den_pe, out=fpe)
        # required force-velocity multiplier (the tendon carries max(F, 0))
        div(F, cos, out=fv)
        if slack:
            np.maximum(fv, zero, out=fv)
        sub(fv, fpe, out=fv)
        np.maximum(a, amin, out=ac)
        np.minimum(ac, one, out=ac)
        mul(fl, ac, out=fl)
        div(fv, fl, out=fv)
        # Thelen's calcdlceN, branch-free: the regular branch at f_V clipped to [0, f0] plus
        # the linear extrapolation of the clipped part
        np.maximum(fv, zero, out=fc)
        np.minimum(fc, f0, out=fc)
        np.less_equal(fc, one, out=m)
        mul(fc, d_mul, out=D)
        add(D, d_add, out=D)
        cpy(D[1], D[0], where=m)
        v = X[0]
        sub(fc, one, out=v)
        div(v, D[1], out=v)
        sub(fv, fc, out=fv)
        mul(fv, np.where(m, s_con, s_ecc), out=fv)
        add(v, fv, out=v)
        mul(ac, kv1, out=ac)
        add(ac, kv0, out=ac)
        mul(v, ac, out=v)                                   # fiber velocity [m/s]
        np.less_equal(lm, lmin, out=m2)
        if m2.any():                                        # held at the minimum length
            np.less_equal(v, zero, out=m)
            np.logical_and(m, m2, out=m)
            cpy(v, zero, where=m)
        div(v, cos, out=v)
        sub(v_mt, v, out=v)
        return mul(ks, v)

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
