"""Activation from tendon force for muscles whose force-velocity curve does not depend on
activation (Millard2012 with or without damping, DeGrooteFregly2016), fused.

The compliant per-frame problem (:mod:`biomech.inverse.so_compliant`) fixes
the discretized tendon dynamics ``dF~/dt = c0 F~ + c1`` of the frame; the tendon force then
gives the tendon length and velocity, hence the fiber length, pennation and velocity, and the
fiber force balance ``a f_L f_V(v~) + f_PE + beta v~ = F~ / cos(alpha)`` gives the activation in
closed form, ``a = (F~/cos - f_PE - beta v~) / (f_L f_V(v~))`` (f_L floored at 1e-6, f_V at
1e-3, as :func:`~biomech.inverse.so_tendon_dynamics.activation_for_tendon_force`,
which it equals: tested). beta is the fiber damping of muscles with ``use_fiber_damping``.

The curves are each family's compiled kernels: Millard's tables
(:func:`biomech.muscle.curves_millard2012.kernels`), DeGroote's closed forms
(:mod:`biomech.muscle.curves_degroote2016`). ``ev = FiberActivation(p)``;
``ev.frame(l_mt, v_mt, c0, c1)``; ``ev(F)`` for F (..., nm) -> activation (..., nm);
``ev.fiber(F)`` -> (fiber length m, cos, f_L, f_PE, v~); ``ev.slack_at_minimum_length()`` -> the
muscles of the frame whose tendon is slack with the fiber at its minimum length (no a(F) there).
"""
from __future__ import annotations

import numpy as np

from biomech.muscle import curves_degroote2016 as dg
from biomech.muscle.curves_millard2012 import stacked_tables
from biomech.muscle.fast_compliant import FiberGeometry
from biomech.muscle.tendon import STIFFNESS_FLOOR_FORCE

__all__ = ["FiberActivation"]

FAMILIES = ("millard2012", "degroote2016")


def _first(stacked):
    """The one table of a :class:`StackedTables` as ``x -> (value, derivative)``."""
    return lambda x: stacked(x)[0]


class FiberActivation:
    """a(F~) of one frame for a Millard or DeGroote muscle set (see the module docstring)."""

    def __init__(self, p):
        f = lambda name: np.asarray(getattr(p, name), dtype=float)  # noqa: E731
        self.family = str(np.asarray(p.family)[0])
        self.p = p
        self.lts, self.lopt = f("tendon_slack_length"), f("optimal_fiber_length")
        self.vmax = f("max_contraction_velocity") * self.lopt
        self.geometry = FiberGeometry(p)
        self.beta = np.where(np.asarray(p.use_fiber_damping, bool), np.nan_to_num(f("fiber_damping"), nan=0.0), 0.0)
        if self.family == "millard2012":
            # the compiled tables (curves_millard2012.kernels) with fewer numpy calls, shared
            # between muscle sets; f_L and f_PE in one pass
            fl_fpe = stacked_tables(p, "fl", "fpe")
            self._fl_fpe = fl_fpe
            self._fl, self._fpe = (lambda x: fl_fpe(x)[0]), (lambda x: fl_fpe(x)[1])  # noqa: E731
            self._tendon_table = _first(stacked_tables(p, "tendon"))
            self._tendon = self._millard_tendon
            self._fv = _first(stacked_tables(p, "fv"))
        else:
            kt = dg._kt(p)
            self._kt, self._inv_kt = kt, 1.0 / kt
            self._fl = lambda x: dg.active_force_length(x, p)  # noqa: E731
            self._fpe = lambda x: dg.passive_force_length(x, p)  # noqa: E731
            self._fv = lambda v: dg.force_velocity(v, p)  # noqa: E731
            self._tendon = self._degroote_tendon
        # the tendon compliance below the stiffness floor: that of the floor force, once
        self._dl_floor = self._tendon(np.full(p.n_muscles, STIFFNESS_FLOOR_FORCE))[1]
        self.amin = np.nan_to_num(f("minimum_activation"), nan=0.0)

    @staticmethod
    def supports(p, curves="native") -> bool:
        fam = np.asarray(p.family)
        return (isinstance(curves, str) and p.n_muscles > 0 and str(fam[0]) in FAMILIES
                and curves in ("native", str(fam[0])) and bool(np.all(fam == fam[0])))

    def _millard_tendon(self, force):
        """(l~T, d l~T/dF~) as :meth:`MillardKernels.tendon_length`: slack length and infinite
        slope at F~ <= 0."""
        f = np.asarray(force, dtype=float)
        l, dl = self._tendon_table(np.maximum(f, 0.0))
        return l, np.where(f <= 0.0, np.inf, dl)

    def _degroote_tendon(self, force):
        with np.errstate(divide="ignore", invalid="ignore"):
            return (np.log((force + dg.C3) / dg.C1) * self._inv_kt + dg.C2,
                    self._inv_kt / (force + dg.C3))

    def frame(self, l_mt, v_mt, c0, c1):
        self.l_mt, self.v_mt = np.asarray(l_mt, float), np.asarray(v_mt, float)
        self.c0, self.c1 = float(c0), np.asarray(c1, float)
        return self

    def fiber(self, F):
        """Fiber length (m), cos pennation, f_L, f_PE and normalized fiber velocity at force F."""
        F = np.asarray(F, dtype=float)
        if self.family == "millard2012":  # (the table at max(F, 0): tendon_length without its inf slope)
            l_tn, dl = self._tendon_table(np.maximum(F, 0.0))
        else:
            l_tn, dl = self._tendon(F)
        dl = np.where(F < STIFFNESS_FLOOR_FORCE, self._dl_floor, dl)
        l_m, _, cos = self.geometry(self.l_mt - self.lts * l_tn)
        x = l_m / self.lopt
        if self.family == "millard2012":
            (fl, _), (fpe, _) = self._fl_fpe(x)
        else:
            fl, _ = self._fl(x)
            fpe, _ = self._fpe(x)
        v_t = self.lts * dl * (self.c0 * F + self.c1)
        vn = cos * (self.v_mt - v_t) / self.vmax
        return l_m, cos, fl, fpe, vn

    def slack_at_minimum_length(self):
        """(nm,) bool, for the frame set by :meth:`frame`: the muscles whose MTU is not longer than
        the slack tendon plus the fiber at its minimum length (along the tendon). Any tendon force
        above 0 would need a fiber shorter than its clamp, so the tendon is slack (F~ = 0) and the
        fiber sits at its minimum length: OpenSim's clamped state (Millard2012EquilibriumMuscle::
        isFiberStateClamped: fiber velocity 0, the tendon takes the MTU velocity, no fiber force),
        where the activation does not set the force. a(F) is not defined there (with Millard's
        f_L = 0 at the minimum active length it divides by the floor of f_L)."""
        return self.geometry(self.l_mt - self.lts)[1]

    def static_equilibrium(self, l_mt, activation, lower=0.0, upper=5.0, tol=1e-12, max_iter=200):
        """Normalized tendon force (nm,) at which tendon and fiber balance with zero fiber
        velocity, F~ = (a f_L f_V(0) + f_PE) cos(alpha), at MTU length ``l_mt`` (m): the
        bisection of :func:`biomech.muscle.tendon.static_equilibrium_tendon_force` (compliant
        formulation, activation clamped to [minimum_activation, 1]) on the compiled curves."""
        l_mt = np.asarray(l_mt, float)
        a = np.clip(np.asarray(activation, float), self.amin, 1.0)
        fv0 = self._fv(np.zeros_like(a))[0]

        def residual(ft):
            l_tn, _ = self._tendon(ft)
            l_m, _, cos = self.geometry(l_mt - self.lts * l_tn)
            x = l_m / self.lopt
            return ft - (a * self._fl(x)[0] * fv0 + self._fpe(x)[0]) * cos

        lo, hi = np.full(a.shape, float(lower)), np.full(a.shape, float(upper))
        r_lo, r_hi = residual(lo), residual(hi)
        for _ in range(max_iter):
            mid = 0.5 * (lo + hi)
            left = residual(mid) > 0
            hi, lo = np.where(left, mid, hi), np.where(left, lo, mid)
            if np.all(hi - lo <= tol):
                break
        return np.where(r_lo >= 0, lower, np.where(r_hi <= 0, upper, 0.5 * (lo + hi)))

    def __call__(self, F):
        _, cos, fl, fpe, vn = self.fiber(F)
        fv, _ = self._fv(vn)
        return (F / cos - fpe - self.beta * vn) / (np.maximum(fl, 1e-6) * np.maximum(fv, 1e-3))
