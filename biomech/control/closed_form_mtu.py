"""The closed-form MTU compiled for control loops: its derivative and exact control-affine terms.

:class:`ClosedFormMTU` is built once from the parameters of nm muscles. It evaluates what
:func:`biomech.control.affine.closed_form_affine` and :func:`biomech.muscle.tendon.damped_tendon`
compute, the control-affine terms (f, g) of dF~/dt = f + g u and the derivative at an
activation, with every per-muscle constant precomputed, so that a controller step costs
microseconds:

- Thelen2003 muscles (gait2392 and the bundled lowerlimb43 are all Thelen) take a fused path
  written once over a small operations table: with one muscle and ``scalar=True`` (the default
  for nm = 1) the inputs are Python floats and the math runs on :mod:`math` (no numpy call
  overhead); otherwise on (nm,) numpy arrays. The tests hold both to the generic functions
  to 1e-12.
- Other families fall back to :func:`~biomech.control.affine.closed_form_affine` (numpy only).

Conventions: l_MT [m], v_MT [m/s] (lengthening positive), F~ = tendon force / F0, a the
activation; derivatives in 1/s. See :mod:`biomech.control.affine` for the input
u = a f_L (c1 v~ + c0) and its maps to and from the activation.
"""
from __future__ import annotations

import math
from typing import NamedTuple

import numpy as np

from biomech.control.affine import closed_form_affine
from biomech.errors import ModelError, SolverError
from biomech.muscle import curves_thelen2003 as th
from biomech.muscle.geometry import minimum_fiber_length, pennation_minimum_fiber_length
from biomech.muscle.tendon import STIFFNESS_FLOOR_FORCE, damped_beta, linear_force_velocity_fit

__all__ = ["ClosedFormMTU", "AffineTerms"]


class AffineTerms(NamedTuple):
    """Control-affine terms of the closed-form MTU at one state (floats or (nm,) arrays).

    ``drift`` f, ``gain`` g, ``hold`` k~T v_MT / l_s [1/s]; ``at_min`` (fiber at its minimum
    length); ``fl`` (f_L of the velocity law) and ``net`` N = F~/cos(alpha) - f_PE.
    """

    drift: object
    gain: object
    hold: object
    at_min: object
    fl: object
    net: object


def _where_scalar(c, x, y):
    return x if c else y


class _ScalarOps:
    """The few elementwise operations the controllers use, on Python floats."""

    maximum = staticmethod(max)
    minimum = staticmethod(min)
    where = staticmethod(_where_scalar)
    logical_and = staticmethod(lambda x, y: x and y)

    @staticmethod
    def clip(x, lo, hi):
        return lo if x < lo else (hi if x > hi else x)


class _ArrayOps:
    """The same operations on numpy arrays."""

    maximum = staticmethod(np.maximum)
    minimum = staticmethod(np.minimum)
    where = staticmethod(np.where)
    logical_and = staticmethod(np.logical_and)
    clip = staticmethod(np.clip)


SCALAR_OPS = _ScalarOps()
ARRAY_OPS = _ArrayOps()


def _fused_ok(p, curves) -> bool:
    fam = np.asarray(p.family)
    if p.n_muscles == 0 or not np.all(fam == "thelen2003"):
        return False
    if curves not in ("native", "thelen2003"):
        return False
    mx = np.asarray(p.maximum_pennation_angle, float)
    return bool(np.all(np.isfinite(mx)))


class ClosedFormMTU:
    """The closed-form MTU (linearized f_V plus parallel damper) of nm muscles, for control.

    ``ClosedFormMTU(p, curves='native', damping=None, fit=None, scalar=None)``: arguments as
    :func:`~biomech.muscle.tendon.damped_tendon`; ``scalar`` (default: nm == 1 and the fused
    path applies) makes every method take and return Python floats.

    Attributes: ``p``, ``n_muscles``, ``names``, ``f0`` (max isometric forces [N]), ``beta``,
    ``c1``, ``c0``, ``minimum_activation`` (floats in scalar mode, else (nm,) arrays),
    ``ops`` (the operations table controllers use), ``fused`` (whether the fused path runs).
    """

    def __init__(self, p, curves: str = "native", damping=None, fit=None, scalar: bool | None = None):
        self.p = p
        self.curves = curves
        self.n_muscles = nm = p.n_muscles
        self.names = tuple(str(n) for n in p.names)
        self.fused = _fused_ok(p, curves)
        if scalar is None:
            scalar = self.fused and nm == 1
        if scalar and not (self.fused and nm == 1):
            raise ModelError("ClosedFormMTU(scalar=True) needs exactly one Thelen2003 muscle with "
                             f"curves 'native' or 'thelen2003'; got {nm} muscle(s) of families "
                             f"{sorted(set(map(str, p.family)))} and curves {curves!r}")
        self.scalar = bool(scalar)
        self.ops = SCALAR_OPS if self.scalar else ARRAY_OPS
        c1, c0 = linear_force_velocity_fit(p, curves) if fit is None else fit
        self._fit = (np.broadcast_to(np.asarray(c1, float), (nm,)).copy(),
                     np.broadcast_to(np.asarray(c0, float), (nm,)).copy())
        self._damping = damping
        beta = np.asarray(damped_beta(p, damping), float)
        amin = np.nan_to_num(np.asarray(p.minimum_activation, float), nan=0.0)
        cast = (lambda x: float(np.asarray(x, float).reshape(-1)[0])) if self.scalar else \
            (lambda x: np.broadcast_to(np.asarray(x, float), (nm,)).copy())
        self.f0 = cast(p.max_isometric_force)
        self.beta, self.c1, self.c0 = cast(beta), cast(self._fit[0]), cast(self._fit[1])
        self.minimum_activation = cast(amin)
        if self.fused:
            self._build_thelen(p)

    # -------------------------------------------------------------------------------------
    def _build_thelen(self, p):
        f = lambda name: np.asarray(getattr(p, name), dtype=float)  # noqa: E731
        C = self._thelen = th.constants(p)
        etoe, klin, A = C.etoe, C.klin, C.toe_scale
        lts, lopt = f("tendon_slack_length"), f("optimal_fiber_length")
        w = np.asarray(p.fiber_width, float)
        mx = f("maximum_pennation_angle")
        lmin_pen = pennation_minimum_fiber_length(p)
        straight = f("pennation_at_optimal") <= np.finfo(float).eps
        vmax = f("max_contraction_velocity") * lopt
        C = dict(
            lts=lts, x_lin0=etoe - th.FTOE / klin, inv_klin=1.0 / klin, toe_c=etoe / th.KTOE,
            inv_A=1.0 / A, ftoe=th.FTOE + 0 * lts, k_lin_s=klin / lts, k_toe_s=th.KTOE / (etoe * lts),
            A=A + 0 * lts, fs=STIFFNESS_FLOOR_FORCE + 0 * lts,
            # slack tendon: l_T = l_s (1 + F~/k0), k0 the stiffness at the floor force (toe)
            inv_k_s=lts * etoe / (th.KTOE * (STIFFNESS_FLOOR_FORCE + A)),
            w2=w * w, lmin_at=lmin_pen * np.cos(mx), lmin_pen=lmin_pen, lmin=minimum_fiber_length(p),
            cos_floor=np.where(straight, 1.0, np.cos(mx)), straight=straight.astype(float),
            inv_lopt=1.0 / lopt, neg_inv_ka=-1.0 / C.ka,
            kpe_e0=C.kpe_e0, inv_den_pe=1.0 / C.den_pe, vmax=vmax)
        C["vmax_beta"] = vmax / np.asarray(damped_beta(p, self._damping), float)
        if self.scalar:
            self._build_scalar({k: float(np.asarray(v, float).reshape(-1)[0]) for k, v in C.items()})
        else:
            C = {k: np.broadcast_to(np.asarray(v, float), (self.n_muscles,)).copy() for k, v in C.items()}
            C["straight"] = C["straight"] > 0.5
            self._C = C

    def _build_scalar(self, C):
        """The fused Thelen path for one muscle on Python floats (closures over the constants)."""
        # Python-float copy of curves_thelen2003's kernels: math on floats is ~20x numpy's call
        # overhead at one muscle (a 1 kHz control tick); the tests hold it equal to the array path.
        exp, log, sqrt = math.exp, math.log, math.sqrt
        lts, x_lin0, inv_klin, toe_c, inv_A = C["lts"], C["x_lin0"], C["inv_klin"], C["toe_c"], C["inv_A"]
        ftoe, k_lin_s, k_toe_s, A, fs, inv_k_s = (C["ftoe"], C["k_lin_s"], C["k_toe_s"], C["A"],
                                                  C["fs"], C["inv_k_s"])
        w2, lmin_at, lmin_pen, lmin, cos_floor = C["w2"], C["lmin_at"], C["lmin_pen"], C["lmin"], C["cos_floor"]
        straight = C["straight"] > 0.5
        inv_lopt, neg_inv_ka, kpe_e0, inv_den_pe = (C["inv_lopt"], C["neg_inv_ka"], C["kpe_e0"],
                                                    C["inv_den_pe"])
        vmax, vmax_beta = C["vmax"], C["vmax_beta"]
        amin, c1, c0, beta = self.minimum_activation, self.c1, self.c0, self.beta
        isfinite = math.isfinite

        def state(l_mt, F):
            ft = F if F > 0.0 else 0.0
            if ft > ftoe:
                x = x_lin0 + ft * inv_klin
                ks = k_lin_s
            else:
                x = toe_c * log(ft * inv_A + 1.0)
                ks = k_toe_s * ((ft if ft > fs else fs) + A)
            l_t = lts * (1.0 + x)
            if F < 0.0:
                l_t += F * inv_k_s
            lat = l_mt - l_t
            lm = sqrt(w2 + lat * lat) if lat >= lmin_at else lmin_pen
            at_min = lm <= lmin
            if lm < lmin:
                lm = lmin
            if straight:
                cos = 1.0
            else:
                cos = lat / lm
                if cos < cos_floor:
                    cos = cos_floor
            d = lm * inv_lopt - 1.0
            fl = exp(d * d * neg_inv_ka)
            net = ft / cos - ((exp(d * kpe_e0) - 1.0) * inv_den_pe if d > 0.0 else 0.0)
            return ks, cos, at_min, fl, net

        def terms(l_mt, v_mt, F):
            ks, cos, at_min, fl, net = state(l_mt, F)
            hold = ks * v_mt
            gain = ks * vmax_beta / cos
            drift = hold - gain * net
            if not isfinite(drift + gain):
                self._raise_nonfinite(drift)
            return AffineTerms(drift, gain, hold, at_min, fl, net)

        def derivative(l_mt, v_mt, a, F):
            ks, cos, at_min, fl, net = state(l_mt, F)
            afl = (amin if a < amin else (1.0 if a > 1.0 else a)) * fl
            vn = (net - afl * c0) / (afl * c1 + beta)
            if at_min and vn <= 0.0:
                vn = 0.0
            out = ks * (v_mt - vmax * vn / cos)
            if not isfinite(out):
                self._raise_nonfinite(out)
            return out

        def input_from_activation(t, a):
            afl = (amin if a < amin else (1.0 if a > 1.0 else a)) * t[4]
            return afl * (c1 * t[5] + beta * c0) / (afl * c1 + beta)

        def activation_from_input(t, u, lowest=0.0):
            fl, net = t[4], t[5]
            lo_a = amin if amin > lowest else lowest
            if lo_a > 1.0:
                lo_a = 1.0
            K = c1 * net + beta * c0
            afl = lo_a * fl
            u_lo = afl * K / (afl * c1 + beta)
            u_hi = fl * K / (fl * c1 + beta) if K > 0.0 else u_lo
            if u > u_hi:
                side, u = 1.0, u_hi
            elif u < u_lo:
                side, u = -1.0, u_lo
            else:
                side = 0.0
            if not (K > 0.0 and fl > 0.0):
                return lo_a, side
            a = beta * u / (fl * (K - c1 * u))
            return (lo_a if a < lo_a else (1.0 if a > 1.0 else a)), side

        # instance attributes shadow the array methods: no dispatch on the scalar path
        self._scalar_terms = self.terms = terms
        self._scalar_derivative = self.derivative = derivative
        self.input_from_activation = input_from_activation
        self.activation_from_input = activation_from_input

    # -------------------------------------------------------------------------------------
    def terms(self, l_mt, v_mt, normalized_tendon_force) -> AffineTerms:
        """Control-affine terms at the state (:class:`AffineTerms`)."""
        if self.scalar:
            return self._scalar_terms(l_mt, v_mt, normalized_tendon_force)
        if not self.fused:
            af = closed_form_affine(self.p, l_mt, v_mt, normalized_tendon_force, self.curves,
                                    self._damping, self._fit)
            return AffineTerms(af.drift, af.gain, af.hold_derivative, af.at_minimum_length, af.fl,
                               af.net)
        ks, cos, at_min, fl, net = self._thelen_state(l_mt, normalized_tendon_force)
        hold = ks * v_mt
        gain = ks * self._C["vmax_beta"] / cos
        drift = hold - gain * net
        if not np.isfinite(np.add.reduce(drift) + np.add.reduce(gain)):
            self._raise_nonfinite(drift + gain)
        return AffineTerms(drift, gain, hold, at_min, fl, net)

    def _thelen_state(self, l_mt, F):
        """(k~T/l_s, cos(alpha), at_min, f_L, N) of Thelen muscles, (nm,) arrays."""
        c = self._C
        where, maximum = np.where, np.maximum
        C = self._thelen
        # tendon: length (toe / linear, slack tendon continued below zero) and stiffness / l_s
        x, _ = th.tendon_strain_of_force(C, F)
        _, dx = th.tendon_strain_of_force(C, maximum(F, STIFFNESS_FLOOR_FORCE))
        ks = 1.0 / (c["lts"] * dx)
        l_t = c["lts"] * (1.0 + x) + np.minimum(F, 0.0) * c["inv_k_s"]
        # fixed-width pennation with its clamps
        lat = l_mt - l_t
        lm = where(lat >= c["lmin_at"], np.sqrt(c["w2"] + lat * lat), c["lmin_pen"])
        at_min = lm <= c["lmin"]
        lm = maximum(lm, c["lmin"])
        with np.errstate(divide="ignore", invalid="ignore"):   # straight fibers: cos = 1
            cos = where(c["straight"], 1.0, maximum(lat / lm, c["cos_floor"]))
        fl, fpe = th.force_length_values(C, lm * c["inv_lopt"])
        return ks, cos, at_min, fl, np.maximum(F, 0.0) / cos - fpe

    def _raise_nonfinite(self, x):
        if self.scalar:
            bad = list(self.names)
        else:
            bad = [self.names[k] for k in np.flatnonzero(~np.isfinite(x))[:8]]
        raise SolverError(f"ClosedFormMTU: non-finite control-affine terms for muscle(s) {bad} "
                          "(check the MTU length and the tendon force state)")

    # -------------------------------------------------------------------------------------
    def input_from_activation(self, t: AffineTerms, activation):
        """u(a) = a f_L K/(a f_L c1 + beta), a clamped to [a_min, 1] (K = c1 N + beta c0)."""
        a = self.ops.clip(activation, self.minimum_activation, 1.0)
        afl = a * t.fl
        return afl * (self.c1 * t.net + self.beta * self.c0) / (afl * self.c1 + self.beta)

    def activation_from_input(self, t: AffineTerms, u, lowest=0.0):
        """The activation in [max(a_min, lowest), 1] whose input is nearest to u: u is clipped
        to the reachable range [u(lowest), u(1)] and mapped by a(u) = beta u / (f_L (K - c1 u)).

        Where K = c1 N + beta c0 <= 0 the linearized f_V is negative at every activation (the
        fiber would shorten faster than v_max c0/c1, where the line crosses zero and the real
        curve is 0): more activation would only *push*, an artifact of the line, so the lowest
        activation is returned there. Returns ``(a, side)``: side = +1 where u was above the
        reachable range (more tendon force wanted than a = 1 gives), -1 below it, 0 inside
        (for anti-windup)."""
        o = self.ops
        lo_a = o.minimum(o.maximum(self.minimum_activation, lowest), 1.0)
        K = self.c1 * t.net + self.beta * self.c0
        u_lo = self.input_from_activation(t, lo_a)
        u_hi = o.where(K > 0.0, self.input_from_activation(t, 1.0), u_lo)
        side = o.where(u > u_hi, 1.0, o.where(u < u_lo, -1.0, 0.0))
        uc = o.minimum(o.maximum(u, u_lo), u_hi)
        den = t.fl * (K - self.c1 * uc)
        # inside the range K - c1 u >= K beta/(f_L c1 + beta) > 0
        ok = o.logical_and(K > 0.0, t.fl > 0.0)
        a = o.where(ok, self.beta * uc / o.where(ok, den, 1.0), lo_a)
        return o.clip(a, lo_a, 1.0), side

    def derivative_from_terms(self, t: AffineTerms, activation):
        """dF~/dt [1/s] at activation a from the terms: k~T v_MT/l_s + g (u - N), or the held
        fiber's k~T v_MT/l_s where the fiber is at its minimum length and u >= N."""
        u = self.input_from_activation(t, activation)
        du = u - t.net
        held = self.ops.logical_and(t.at_min, du >= 0.0)
        return self.ops.where(held, t.hold, t.hold + t.gain * du)

    def derivative(self, l_mt, v_mt, activation, normalized_tendon_force):
        """dF~/dt [1/s] (equal to ``damped_tendon(p, ...)[0]``)."""
        if self.scalar:
            return self._scalar_derivative(l_mt, v_mt, activation, normalized_tendon_force)
        if not self.fused:
            return self.derivative_from_terms(self.terms(l_mt, v_mt, normalized_tendon_force),
                                              activation)
        ks, cos, at_min, fl, net = self._thelen_state(l_mt, normalized_tendon_force)
        afl = np.clip(activation, self.minimum_activation, 1.0) * fl
        vn = (net - afl * self.c0) / (afl * self.c1 + self.beta)
        vn = np.where(at_min & (vn <= 0.0), 0.0, vn)
        out = ks * (v_mt - self._C["vmax"] * vn / cos)
        if not np.isfinite(np.add.reduce(out)):
            self._raise_nonfinite(out)
        return out
