"""A fused fast path of the tendon-force state derivative for whole muscle sets.

:class:`CompliantDerivative` computes what :func:`biomech.muscle.tendon.compliant_tendon`
(or, with ``tendon='damped'``, :func:`~biomech.muscle.tendon.damped_tendon`) returns as its
first output, dF~/dt [1/s], for muscles of one curve family ('thelen2003' undamped, or
'degroote2016'), more than ten times faster: every per-muscle constant (geometry clamps, curve
constants, stiffness factors) is computed once from the parameters, the curves are written
out branch-free with few numpy calls on preallocated buffers (rows of independent quantities
stacked so that one call computes them together), and no result object is built. It is meant
for right-hand sides evaluated many thousand times (forward simulation, the in-silico
dynamometer). The generic functions stay the reference: the tests hold the two equal to
1e-12 of the terms' size.

Same physics as ``compliant_tendon`` (see :mod:`biomech.muscle.tendon`): activation clamped
to [minimum_activation, 1]; tendon stiffness taken at ``STIFFNESS_FLOOR_FORCE`` below it;
Thelen's negative state as a slack tendon; the fixed-width pennation model with its clamps;
a fiber held at its minimum length does not shorten; DeGroote's damping left out of the
velocity solve (OpenSim's explicit mode). One difference of no practical consequence: a fiber
within 1e-15 (relative) of its minimum length counts as clamped.

Inputs are 1-D arrays of shape (nm,) (l_MT [m], v_MT [m/s], activation, normalized tendon
force); the result is a new (nm,) array.
"""
from __future__ import annotations

import math

import numpy as np

from biomech.errors import ModelError, SolverError
from biomech.muscle import curves_degroote2016 as dg
from biomech.muscle import curves_thelen2003 as th
from biomech.muscle.curves_millard2012 import kernels
from biomech.muscle.geometry import minimum_fiber_length, pennation_minimum_fiber_length
from biomech.muscle.tendon import STIFFNESS_FLOOR_FORCE, damped_beta, linear_force_velocity_fit

__all__ = ["CompliantDerivative", "FAST_FAMILIES", "FAST_TENDONS"]

#: Curve families with a fused path.
FAST_FAMILIES = ("thelen2003", "degroote2016", "millard2012")
#: Tendon formulations with a fused path (the tendon-force-state ones with a closed-form velocity).
FAST_TENDONS = ("compliant", "damped")
_EPS = float(np.finfo(float).eps)


def _family(p, curves) -> str | None:
    if not isinstance(curves, str):
        return None
    fam = np.asarray(p.family)
    if p.n_muscles == 0 or not np.all(fam == fam[0]):
        return None
    family = str(fam[0])
    if family not in FAST_FAMILIES or curves not in ("native", family):
        return None
    damped = (np.asarray(p.use_fiber_damping, bool)
              & (np.nan_to_num(np.asarray(p.fiber_damping, float)) > 0))
    if family == "thelen2003" and np.any(damped):
        return None
    return family


class FiberGeometry:
    """The fixed-width pennation model of :mod:`biomech.muscle.geometry` with its per-muscle
    constants computed once: ``geometry(l_at)`` -> (fiber length m, clamped, cos alpha) from the
    fiber length along the tendon (..., nm), equal to ``fiber_length_from_along_tendon`` and
    ``cos(pennation_angle)``."""

    def __init__(self, p):
        self.w = np.asarray(p.fiber_width, float)
        mx = np.asarray(p.maximum_pennation_angle, float)
        self.lmin_pen = pennation_minimum_fiber_length(p)
        with np.errstate(invalid="ignore"):
            self.lmin_at = np.where(np.isfinite(mx), self.lmin_pen * np.cos(mx), -np.inf)
            self.sin_mx = np.where(np.isfinite(mx), np.sin(mx), np.inf)
        self.cos_mx = np.where(np.isfinite(mx), np.cos(mx), 1.0)
        self.has_max = np.isfinite(mx)
        self.lmin = minimum_fiber_length(p)
        self.pennated = np.asarray(p.pennation_at_optimal, float) > _EPS

    def __call__(self, l_at):
        w = self.w
        l = np.where(l_at >= self.lmin_at, np.sqrt(w * w + l_at * l_at), self.lmin_pen)
        clamped = l <= self.lmin
        l = np.maximum(l, self.lmin)
        s = w / l
        free_cos = np.sqrt(np.maximum(1.0 - s * s, 0.0))
        held = ~((l > self.lmin_pen) & (s < self.sin_mx)) & self.has_max
        cos = np.where(held, self.cos_mx, free_cos)
        return l, clamped, np.where(self.pennated, cos, 1.0)


class CompliantDerivative:
    """dF~/dt of the compliant (or damped) tendon for nm muscles, built once from their
    parameters.

    ``f = CompliantDerivative(p, curves='native')``; then ``f(l_mt, v_mt, activation, F)``
    with (nm,) arrays returns dF~/dt (nm,) [1/s], equal to
    ``compliant_tendon(p, l_mt, v_mt, activation, F, curves)[0]``. With
    ``tendon='damped'`` (and ``damping``, ``fit`` as there) it equals
    ``damped_tendon(p, l_mt, v_mt, activation, F, curves, damping, fit)[0]``.

    Supported: all muscles of family 'thelen2003' (undamped) or all 'degroote2016', with
    ``curves`` 'native' or that family (:meth:`supports` says whether a set qualifies);
    otherwise :class:`~biomech.errors.ModelError`. A call raises
    :class:`~biomech.errors.SolverError` naming the muscles when the derivative is not finite
    (f_V^-1 is singular where a f_L = 0).

    Attributes set by :func:`~biomech.muscle.simulate.simulate_mtu`: ``hold``, None (default,
    OpenSim: a fiber at its minimum length does not shorten) or a boolean mask (nm,) of the
    muscles to which that rule applies (the ``hold`` argument of ``compliant_tendon``);
    ``stop``, None or a boolean mask (nm,) of fibers whose velocity is set to 0 whatever
    their state (the tendon takes the MTU velocity).
    """

    family = ""

    def __new__(cls, p, curves: str = "native", tendon: str = "compliant", damping=None, fit=None):
        if cls is CompliantDerivative:
            family = _family(p, curves)
            if tendon not in FAST_TENDONS:
                raise ModelError(f"CompliantDerivative: tendon {tendon!r}, expected one of {FAST_TENDONS}")
            if family is None:
                raise ModelError(
                    "CompliantDerivative: needs muscles all of family 'thelen2003' (undamped) or "
                    "all 'degroote2016', with curves 'native' or that family; got families "
                    f"{sorted(set(map(str, p.family)))} and curves {curves!r} (use "
                    "biomech.muscle.compliant_tendon)")
            cls = {"thelen2003": _ThelenCompliant, "degroote2016": _DeGrooteCompliant,
                   "millard2012": _MillardCompliant}[family]
        return super().__new__(cls)

    def __init__(self, p, curves: str = "native", tendon: str = "compliant", damping=None, fit=None):
        self.tendon = tendon
        self.hold = self.stop = None
        self.damped = tendon == "damped"
        self.names = np.asarray(p.names)
        self.n_muscles = nm = p.n_muscles
        f = self._f = lambda name: np.asarray(getattr(p, name), dtype=float).copy()  # noqa: E731
        self.lts, self.lopt = f("tendon_slack_length"), f("optimal_fiber_length")
        self.amin = np.nan_to_num(f("minimum_activation"), nan=0.0)
        self.vmax = f("max_contraction_velocity") * self.lopt
        # fixed-width pennation (biomech.muscle.geometry), evaluated once
        self.w = np.asarray(p.fiber_width, dtype=float)
        mx = f("maximum_pennation_angle")
        has_max = np.isfinite(mx)
        mx0 = np.where(has_max, mx, 0.0)
        lmin_pen = pennation_minimum_fiber_length(p)
        self.lmin_at = np.where(has_max, lmin_pen * np.cos(mx0), -np.inf)
        straight = np.asarray(p.pennation_at_optimal, float) <= _EPS
        # cos(alpha) is at least cos(max pennation); 1 for a straight muscle
        self.cos_floor = np.where(straight, 1.0, np.where(has_max, np.cos(mx0), 0.0))
        lmin = minimum_fiber_length(p)
        self.any_clamp = bool(np.any(lmin > 0))
        self.lmin_tol = lmin * (1.0 + 8 * _EPS)
        self.one, self.zero = np.ones(nm), np.zeros(nm)
        # the damped closed form: v~ = (F/cos - f_PE - a f_L c0)/(a f_L c1 + beta)
        if self.damped:
            c1, c0 = linear_force_velocity_fit(p, curves) if fit is None else fit
            self.c1 = np.broadcast_to(np.asarray(c1, float), (nm,)).copy()
            self.c0 = np.broadcast_to(np.asarray(c0, float), (nm,)).copy()
            self.beta = np.asarray(damped_beta(p, damping), float).copy()
        else:
            self.c1 = self.c0 = self.beta = self.zero
        self._setup(p)

    @staticmethod
    def supports(p, curves: str = "native", tendon: str = "compliant") -> bool:
        """Whether :class:`CompliantDerivative` can be built for these muscles, curves and
        tendon formulation."""
        return tendon in FAST_TENDONS and _family(p, curves) is not None

    def _setup(self, p):  # pragma: no cover - the subclasses define it
        raise NotImplementedError

    def _fail(self, out):
        bad = [str(n) for n in self.names[~np.isfinite(out)][:8]]
        raise SolverError(f"CompliantDerivative ({self.family}): non-finite state derivative for "
                          f"muscle(s) {bad} (check activation, fiber length and tendon force; "
                          "f_V^-1 is singular where a f_L = 0)")


class _ThelenCompliant(CompliantDerivative):
    family = "thelen2003"

    def _setup(self, p):
        nm, lts = self.n_muscles, self.lts
        one, zero = self.one, self.zero
        fs = STIFFNESS_FLOOR_FORCE
        C = th.constants(p)
        etoe, klin, A = C.etoe, C.klin, C.toe_scale
        k0 = th.KTOE * (fs + A) / etoe               # stiffness at the floor force
        af, flen, c, f0, s_ecc, s_con = C.af, C.flen, C.c, C.f0, C.s_ecc, C.s_con
        inf = np.full(nm, np.inf)
        # six tendon rows from F: max(F, lo) * mul + add =
        # [1 + max(F,0)/A, toe stiffness / l_s at max(F, fs), linear-branch length,
        #  linear stiffness / l_s, l_s + l_s F / k0 (its min with l_s: the slack tendon), max(F, 0)]
        rows = [(zero, 1.0 / A + zero, one),
                (fs + zero, th.KTOE / (etoe * lts), th.KTOE * A / (etoe * lts)),
                (-inf, lts / klin, lts * (1.0 + etoe) - lts * th.FTOE / klin),
                (-inf, zero, klin / lts),
                (-inf, lts / k0, lts),
                (zero, one, zero)]
        t_lo, t_mul, t_add = (np.stack([np.broadcast_to(np.asarray(r[k], float), (nm,))
                                        for r in rows]) for k in range(3))
        # a straight muscle: cos(alpha) = 1 at any fiber length, also at zero length
        straight = self.cos_floor == 1.0
        lmin_at = np.where(straight, 1e-300, self.lmin_at)
        lmin_tol = np.where(straight, 1e-299, self.lmin_tol)
        self.any_clamp = bool(np.any(lmin_tol > 0))
        # curve rows [l~M - 1, (l~M - 1)^2] times [kPE/e0, -1/KshapeActive], then exp
        c_mul = np.stack([C.kpe_e0 + zero, -1.0 / C.ka + zero])
        # force-velocity denominators [concentric, eccentric] = d_add + d_mul f
        d_mul = np.stack([1.0 / af, -1.0 / c])
        d_add = np.stack([one, flen / c])
        T, X, D = np.empty((6, nm)), np.empty((2, nm)), np.empty((2, nm))
        self._fv = (np.asarray(f0, float), d_mul, d_add, np.asarray(s_con, float),
                    np.asarray(s_ecc, float), 0.75 * self.vmax, 0.25 * self.vmax)
        self._state = (
            lts, t_lo, t_mul, t_add, lts * etoe / th.KTOE, np.full(nm, th.FTOE), lmin_at,
            self.w, 1.0 / self.lopt, one, zero, c_mul, 1.0 / C.den_pe,
            self.amin, lmin_tol, self.c0, self.c1, self.beta, self.vmax,
            T, T[0], T[1], T[0:2], T[2:4], T[4], T[5], X, X[0], X[1], D, D[0], D[1],
            *(np.empty(nm) for _ in range(5)), np.empty(nm, bool), np.empty(nm, bool))

    def __call__(self, l_mt, v_mt, activation, normalized_tendon_force):
        F = normalized_tendon_force
        (lts, t_lo, t_mul, t_add, toe_c, ftoe, lmin_at, w, inv_lopt, one, zero, c_mul,
         inv_den_pe, amin, lmin_tol, c0, c1, beta, vmax,
         T, lt, ks, lt_ks, lin, lts_slack, fpos, X, fpe, fl, D, d_con, d_ecc,
         lat, lm, cos, fv, ac, m, m2) = self._state
        mul, add, sub, div, cpy = np.multiply, np.add, np.subtract, np.divide, np.copyto
        # tendon length and stiffness / l_s (toe, linear above Ftoe, slack below 0)
        np.maximum(F, t_lo, out=T)
        mul(T, t_mul, T)
        add(T, t_add, T)
        np.minimum(lts_slack, lts, out=lts_slack)
        np.log(lt, lt)
        mul(lt, toe_c, lt)
        add(lt, lts_slack, lt)
        np.greater(F, ftoe, m)
        cpy(lt_ks, lin, where=m)                            # rows [length, stiffness / l_s]
        # fixed-width pennation: fiber length and cos(alpha)
        sub(l_mt, lt, lat)
        np.maximum(lat, lmin_at, out=lat)
        np.hypot(lat, w, lm)
        div(lat, lm, cos)
        # f_PE and f_L
        mul(lm, inv_lopt, fpe)
        sub(fpe, one, fpe)
        mul(fpe, fpe, fl)
        mul(X, c_mul, X)
        np.exp(X, X)
        sub(fpe, one, fpe)
        np.maximum(fpe, zero, out=fpe)
        mul(fpe, inv_den_pe, fpe)
        # required force-velocity multiplier (the tendon carries max(F, 0))
        div(fpos, cos, fv)
        sub(fv, fpe, fv)
        np.maximum(activation, amin, out=ac)
        np.minimum(ac, one, out=ac)
        mul(fl, ac, fl)
        if self.damped:
            v = fl
            mul(fl, c0, fpe)
            sub(fv, fpe, fv)
            mul(fl, c1, fl)
            add(fl, beta, fl)
            div(fv, fl, v)
            mul(v, vmax, v)
        else:
            self._thelen_velocity(fv, fl, ac, fpe, D, d_con, d_ecc, m)
            v = fl
        np.less_equal(lm, lmin_tol, m2)
        if self.hold is not None:
            np.logical_and(m2, self.hold, m2)
        if np.count_nonzero(m2):                            # held at the minimum length
            np.less_equal(v, zero, m)
            np.logical_and(m, m2, m)
            cpy(v, zero, where=m)
        if self.stop is not None:
            cpy(v, zero, where=self.stop)
        div(v, cos, v)
        sub(v_mt, v, v)
        out = mul(ks, v)
        if not math.isfinite(np.dot(out, one)):
            self._fail(out)
        return out

    def _thelen_velocity(self, fv, fl, ac, fc, D, d_con, d_ecc, m):
        """Fiber velocity [m/s] into fl: Thelen's calcdlceN at the required f_V = fv / fl."""
        mul, add, sub, div, cpy = np.multiply, np.add, np.subtract, np.divide, np.copyto
        zero, one = self.zero, self.one
        f0, d_mul, d_add, s_con, s_ecc, kv1, kv0 = self._fv
        div(fv, fl, fv)
        # Thelen's calcdlceN, branch-free: the regular branch at f_V clipped to [0, f0] plus
        # the linear extrapolation of the clipped part
        v = fl
        np.maximum(fv, zero, out=fc)
        np.minimum(fc, f0, out=fc)
        np.less_equal(fc, one, m)                           # concentric
        mul(fc, d_mul, D)
        add(D, d_add, D)
        cpy(d_ecc, d_con, where=m)
        sub(fc, one, v)
        div(v, d_ecc, v)
        sub(fv, fc, fv)                                     # clipped part
        if np.count_nonzero(fv):
            mul(fv, np.where(m, s_con, s_ecc), fv)
            add(v, fv, v)
        mul(ac, kv1, ac)
        add(ac, kv0, ac)
        mul(v, ac, v)                                       # fiber velocity [m/s]


class _DeGrooteCompliant(CompliantDerivative):
    family = "degroote2016"

    def _setup(self, p):
        f, nm, lts = self._f, self.n_muscles, self.lts
        kt = dg._kt(p)
        # tendon: l_T = l_s + l_s/kT log1p(F/c1); stiffness / l_s = kT (max(F, fs) + c3) / l_s
        self.inv_c1 = np.full(nm, 1.0 / dg.C1)
        self.lt_c = lts / kt
        self.fs = np.full(nm, STIFFNESS_FLOOR_FORCE)
        self.k_c, self.k_off = kt / lts, dg.C3 * kt / lts
        self.inv_lopt = 1.0 / self.lopt
        s = f("active_force_width_scale")
        self.inv_s, self.x_off = 1.0 / s, 1.0 - 1.0 / s
        B = dg.B[:, :, None] + np.zeros((3, 4, nm))
        self.b1, self.b2, self.b3, self.b4 = B[:, 0], B[:, 1], B[:, 2], B[:, 3]
        e0 = f("passive_fiber_strain_at_one_norm_force")
        off = np.exp(dg.KPE * (dg.MIN_NORM_FIBER_LENGTH - 1.0) / e0)
        ignore = np.asarray(p.ignore_passive_fiber_force, bool)
        self.kpe_e0, self.pe_off = dg.KPE / e0, off
        self.inv_den_pe = np.where(ignore, 0.0, 1.0 / (np.exp(dg.KPE) - off))
        self.d4 = np.full(nm, dg.D4)
        self.inv_d1 = np.full(nm, 1.0 / dg.D1)
        self.d3 = np.full(nm, dg.D3)
        self.inv_d2 = np.full(nm, 1.0 / dg.D2)
        self.m_half = np.full((3, nm), -0.5)
        X = np.empty((3, nm))
        self._bufs = (X, X[0], X[1], X[2], np.empty((3, nm)),
                      *(np.empty(nm) for _ in range(8)), np.empty(nm, bool), np.empty(nm, bool))

    def __call__(self, l_mt, v_mt, activation, normalized_tendon_force):
        F = normalized_tendon_force
        X, X0, X1, X2, Y, lt, ks, lat, lm, cos, x, fv, ac, m, m2 = self._bufs
        mul, add, sub, div = np.multiply, np.add, np.subtract, np.divide
        mul(F, self.inv_c1, out=lt)
        np.log1p(lt, out=lt)
        mul(lt, self.lt_c, out=lt)
        add(lt, self.lts, out=lt)
        np.maximum(F, self.fs, out=ks)
        mul(ks, self.k_c, out=ks)
        add(ks, self.k_off, out=ks)
        sub(l_mt, lt, out=lat)
        np.hypot(lat, self.w, out=lm)
        np.abs(lat, out=cos)
        div(cos, lm, out=cos)
        np.fmax(cos, self.cos_floor, out=cos)
        mul(lm, self.inv_lopt, out=x)                       # l~M
        # passive
        sub(x, self.one, out=fv)
        mul(fv, self.kpe_e0, out=fv)
        np.exp(fv, out=fv)
        sub(fv, self.pe_off, out=fv)
        mul(fv, self.inv_den_pe, out=fv)                    # f_PE
        div(F, cos, out=lt)
        sub(lt, fv, out=fv)                                 # f_V a f_L
        # active force-length: the three terms at once, shape (3, nm)
        mul(x, self.inv_s, out=x)
        add(x, self.x_off, out=x)
        mul(self.b4, x, out=Y)
        add(Y, self.b3, out=Y)
        sub(x, self.b2, out=X)
        div(X, Y, out=X)
        mul(X, X, out=X)
        mul(X, self.m_half, out=X)
        np.exp(X, out=X)
        mul(X, self.b1, out=X)
        add(X0, X1, out=x)
        add(x, X2, out=x)                                   # f_L
        np.maximum(activation, self.amin, out=ac)
        np.minimum(ac, self.one, out=ac)
        mul(x, ac, out=x)
        if self.damped:
            mul(x, self.c0, out=lt)
            sub(fv, lt, out=fv)
            mul(x, self.c1, out=x)
            add(x, self.beta, out=x)
            div(fv, x, out=fv)                              # v~M
        else:
            div(fv, x, out=fv)                              # required f_V
            sub(fv, self.d4, out=fv)
            mul(fv, self.inv_d1, out=fv)
            np.sinh(fv, out=fv)
            sub(fv, self.d3, out=fv)
            mul(fv, self.inv_d2, out=fv)                    # v~M
        mul(fv, self.vmax, out=fv)
        if self.any_clamp:
            np.less_equal(lm, self.lmin_tol, out=m2)
            if self.hold is not None:
                np.logical_and(m2, self.hold, out=m2)
            if np.count_nonzero(m2):
                np.less_equal(fv, self.zero, out=m)
                np.logical_and(m, m2, out=m)
                np.copyto(fv, self.zero, where=m)
        if self.stop is not None:
            np.copyto(fv, self.zero, where=self.stop)
        div(fv, cos, out=fv)
        sub(v_mt, fv, out=fv)
        out = mul(ks, fv)
        if not math.isfinite(np.dot(out, self.one)):
            self._fail(out)
        return out


class _MillardCompliant(CompliantDerivative):
    """Millard2012 (with or without fiber damping) on the compiled curve tables of
    :func:`biomech.muscle.curves_millard2012.kernels`: the damped muscles solve
    a f_L f_V(v~) + f_PE + beta v~ = F~/cos by safeguarded Newton (the balance is strictly
    increasing in v~), the undamped ones invert f_V with the fvInvCurve."""

    family = "millard2012"

    def _setup(self, p):
        self.k = kernels(p)
        self.geometry = FiberGeometry(p)
        beta = np.nan_to_num(np.asarray(p.fiber_damping, float), nan=0.0)
        self.muscle_damped = np.asarray(p.use_fiber_damping, bool) & (beta > 0)
        self.muscle_beta = np.where(self.muscle_damped, beta, 0.0)
        self.any_damped = bool(np.any(self.muscle_damped))
        self._v_last = None

    def fiber(self, F):
        """Tendon length m, stiffness / l_s, fiber length m, clamped, cos, f_L, f_PE at state F
        (a negative state is a slack tendon, as :func:`biomech.muscle.tendon._fiber_state`)."""
        lts = self.lts
        fpos = np.maximum(F, 0.0)
        l_tn, _ = self.k.tendon_length(fpos)
        _, dl_df = self.k.tendon_length(np.maximum(fpos, STIFFNESS_FLOOR_FORCE))
        l_t = lts * l_tn + np.where(F < 0.0, lts * F * dl_df, 0.0)
        l_m, clamped, cos = self.geometry(self._l_mt - l_t)
        x = l_m / self.lopt
        fl, _ = self.k.fl(x)
        fpe, _ = self.k.fpe(x)
        return l_t, 1.0 / (dl_df * lts), l_m, clamped, cos, fl, fpe, fpos

    def velocity(self, a, fl, fpe, target):
        """Normalized fiber velocity from the force balance (undamped: fvInvCurve; damped:
        bracketed Newton on the damped balance, as Millard's calcDampedNormFiberVelocity)."""
        with np.errstate(divide="ignore", invalid="ignore"):
            fv_req = (target - fpe) / (a * fl)
        vn, _ = self.k.fv_inverse(np.where(np.isfinite(fv_req), fv_req, 0.0))
        if not self.any_damped:
            return np.where(np.isfinite(fv_req), vn, np.nan)
        d, beta = self.muscle_damped, self.muscle_beta
        afl = a * fl
        last = self._v_last
        if last is not None and last.shape == np.shape(target):
            v = last.copy()  # warm start: successive calls (an integrator's) are at nearby states
        else:
            guess_fv = (target - fpe) / (np.maximum(a, 0.01) * np.maximum(fl, 0.01))
            v, _ = self.k.fv_inverse(guess_fv)
            v = np.clip(v, -1.0, 1.0)
        lo = np.full(np.shape(v), -np.inf)
        hi = np.full(np.shape(v), np.inf)
        tol = 1e-13 * np.maximum(1.0, np.abs(target))
        done = ~np.broadcast_to(d, np.shape(v))
        for _ in range(60):
            fv, dfv = self.k.fv(v)
            r = afl * fv + fpe + beta * v - target
            done = done | (np.abs(r) <= tol)
            if np.all(done):
                break
            lo = np.where(r < 0, v, lo)
            hi = np.where(r > 0, v, hi)
            with np.errstate(divide="ignore", invalid="ignore"):
                vn_ = v - r / (afl * dfv + beta)
            bad = ~np.isfinite(vn_) | (vn_ <= lo) | (vn_ >= hi)
            bracketed = np.isfinite(lo) & np.isfinite(hi)
            with np.errstate(invalid="ignore"):
                fallback = np.where(bracketed, 0.5 * (lo + hi), v - np.sign(r) * np.maximum(1.0, 2.0 * np.abs(v)))
            v = np.where(done, v, np.where(bad, fallback, vn_))
            if np.all(done | (hi - lo <= 1e-15 * np.maximum(1.0, np.abs(v)))):
                break
        self._v_last = np.where(np.isfinite(v), v, 0.0)
        return np.where(d, v, vn)

    def __call__(self, l_mt, v_mt, activation, normalized_tendon_force):
        F = np.asarray(normalized_tendon_force, dtype=float)
        self._l_mt = l_mt
        a = np.minimum(np.maximum(activation, self.amin), 1.0)
        _, k_ls, _, clamped, cos, fl, fpe, fpos = self.fiber(F)
        if self.damped:  # the closed-form damped MTU (linearized f_V)
            vn = (fpos / cos - fpe - a * fl * self.c0) / (a * fl * self.c1 + self.beta)
        else:
            vn = self.velocity(a, fl, fpe, fpos / cos)
        held = clamped & (vn <= 0.0)
        if self.hold is not None:
            held = held & self.hold
        if self.stop is not None:
            held = held | self.stop
        vn = np.where(held, 0.0, vn)
        out = k_ls * (v_mt - vn * self.vmax / cos)
        if not math.isfinite(float(np.sum(out))):
            self._fail(out)
        return out

