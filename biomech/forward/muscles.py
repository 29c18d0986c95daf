"""The muscles of a forward simulation: tendon forces, tendon-force state derivatives and
activation rates, for the right-hand side.

Each muscle has an activation state and, unless its tendon is rigid, one tendon-force state:

- ``compliant``: the normalized tendon force F~ = F_T / F0 (what OpenSim's elastic-tendon
  muscles integrate, up to the change of variable from fiber length);
- ``fully-activated``: the thesis' F~max, the tendon force at full activation; the tendon
  force is then a A + P (see :func:`biomech.muscle.tendon.fully_activated_tendon`);
- ``rigid``: no tendon state; F_T from the MTU length and speed.

The physics is :mod:`biomech.muscle.tendon` and :mod:`biomech.muscle.activation`. For speed,
the compliant and rigid formulations of undamped muscles are evaluated here with the
per-muscle constants of the fiber geometry computed once and the family's curve functions
called directly, one call per family (``tendon.py`` recomputes the geometry constants and
dispatches per call, which costs ~0.4 ms for 92 muscles; this costs ~0.1 ms). The tests check
the two paths agree to round-off. Damped (Millard with fiber damping) and fully-activated
muscles go through ``tendon.py`` itself.

Arrays: ``l_mt``, ``v_mt``, ``a`` (..., nm); tendon states ``s`` (..., ns) with ``ns`` the
number of muscles that have one (``stateful`` indexes them); forces in N.
"""
from __future__ import annotations

import numpy as np

from biomech.errors import ModelError, SolverError
from biomech.muscle import tendon as mtu
from biomech.muscle.activation import activation_derivative
from biomech.muscle.curves import get_curves
from biomech.muscle.geometry import minimum_fiber_length, pennation_minimum_fiber_length

FORMULATIONS = ("rigid", "compliant", "fully-activated")
_EPS = float(np.finfo(float).eps)


def _formulations(p, tendon) -> np.ndarray:
    """Per-muscle formulation names from ``tendon``: one of FORMULATIONS, 'native' (OpenSim's
    ``ignore_tendon_compliance``: rigid if set, else compliant), or a sequence (nm,)."""
    nm = p.n_muscles
    if isinstance(tendon, str):
        if tendon == "native":
            return np.where(np.asarray(p.ignore_tendon_compliance, bool), "rigid", "compliant").astype(object)
        if tendon not in FORMULATIONS:
            raise ModelError(f"tendon formulation {tendon!r}: expected one of {', '.join(FORMULATIONS)} or 'native'")
        return np.full(nm, tendon, dtype=object)
    out = np.asarray(list(tendon), dtype=object)
    if out.shape != (nm,) or not set(out) <= set(FORMULATIONS):
        raise ModelError(f"tendon formulations: expected {nm} entries from {', '.join(FORMULATIONS)}")
    return out


class _Group:
    """Muscles of one (formulation, family) evaluated together; ``idx`` into the muscle axis,
    ``sidx`` into the tendon-state axis (or None)."""

    def __init__(self, p, idx, formulation, lean, family, sidx):
        self.idx = np.asarray(idx, dtype=int)
        self.sidx = sidx
        self.formulation = formulation
        self.lean = lean
        self.p = p.select(self.idx)
        q = self.p
        self.curves = get_curves(family if lean else "native")
        self.f0 = np.asarray(q.max_isometric_force, float)
        self.lopt = np.asarray(q.optimal_fiber_length, float)
        self.lts = np.asarray(q.tendon_slack_length, float)
        self.vmax = np.asarray(q.max_contraction_velocity, float) * self.lopt
        self.amin = np.nan_to_num(np.asarray(q.minimum_activation, float), nan=0.0)
        self.beta = np.nan_to_num(np.asarray(q.fiber_damping, float), nan=0.0)
        # fixed-width pennation constants (biomech.muscle.geometry, evaluated once)
        self.w = q.fiber_width
        mx = np.asarray(q.maximum_pennation_angle, float)
        self.mx = mx
        self.has_max = np.isfinite(mx)
        self.sin_mx = np.where(self.has_max, np.sin(np.where(self.has_max, mx, 0.0)), np.inf)
        self.lmin_pen = pennation_minimum_fiber_length(q)
        with np.errstate(invalid="ignore"):
            self.lmin_at = np.where(self.has_max, self.lmin_pen * np.cos(np.where(self.has_max, mx, 0.0)), -np.inf)
        self.lmin = minimum_fiber_length(q)
        self.pennated = np.asarray(q.pennation_at_optimal, float) > _EPS
        self.fl_floor = 0.1 if family == "zajac1989" else 0.0
        self.applies = np.asarray(q.applies_force, bool)

    # ---------------------------------------------------------------- fiber geometry
    def _fiber(self, lat):
        """Fiber length, clamped flag and cos(pennation) from the along-tendon length."""
        l = np.where(lat >= self.lmin_at, np.sqrt(self.w * self.w + lat * lat), self.lmin_pen)
        clamped = l <= self.lmin
        l = np.maximum(l, self.lmin)
        s = self.w / l
        with np.errstate(invalid="ignore"):
            free = np.arcsin(np.clip(s, -1.0, 1.0))
        alpha = np.where(self.has_max, np.where((l > self.lmin_pen) & (s < self.sin_mx), free, self.mx), free)
        alpha = np.where(self.pennated, alpha, 0.0)
        return l, clamped, np.cos(alpha)

    def compliant(self, l_mt, v_mt, a, ft):
        """dF~/dt and F_T for the normalized tendon force ft (lean path; undamped)."""
        c = self.curves
        a = np.clip(a, self.amin, 1.0)
        both, dboth = c.tendon_force_length_inverse(np.stack([ft, np.maximum(ft, mtu.STIFFNESS_FLOOR_FORCE)]), self.p)
        l_t = self.lts * both[0]
        k_t = 1.0 / dboth[1]
        l_m, clamped, cos = self._fiber(l_mt - l_t)
        ln = l_m / self.lopt
        fl, _ = c.active_force_length(ln, self.p)
        fpe, _ = c.passive_force_length(ln, self.p)
        fl_v = np.maximum(fl, self.fl_floor)
        with np.errstate(divide="ignore", invalid="ignore"):
            fv_req = (ft / cos - fpe) / (a * fl_v)
        vn, _ = c.force_velocity_inverse(fv_req, self.p, a)
        vn = np.where(clamped & (vn <= 0.0), 0.0, vn)
        dft = k_t * (v_mt - vn * self.vmax / cos) / self.lts
        return dft, self.f0 * ft * self.applies

    def rigid(self, l_mt, v_mt, a):
        """F_T of an inextensible tendon (lean path)."""
        c = self.curves
        a = np.clip(a, self.amin, 1.0)
        l_m, clamped, cos = self._fiber(l_mt - self.lts)
        ln = l_m / self.lopt
        vn = np.where(clamped, 0.0, v_mt * cos / self.vmax)
        fl, _ = c.active_force_length(ln, self.p)
        fpe, _ = c.passive_force_length(ln, self.p)
        fv, _ = c.force_velocity(vn, self.p, a)
        fv = np.where(clamped, 1.0, fv)
        return self.f0 * (a * fl * fv + fpe + self.beta * vn) * cos * self.applies


class MuscleDynamics:
    """Tendon forces, tendon-state derivatives and activation rates of the model's muscles.

    ``tendon``: 'native' (default; OpenSim's ``ignore_tendon_compliance`` decides rigid or
    compliant), 'compliant', 'rigid', 'fully-activated', or one name per muscle.
    ``activation_model``: as :func:`biomech.muscle.activation.activation_derivative`.
    """

    def __init__(self, params, tendon="native", activation_model: str = "native"):
        p = params
        self.p = p
        self.nm = p.n_muscles
        self.names = tuple(str(n) for n in p.names)
        self.formulation = _formulations(p, tendon)
        self.stateful = np.flatnonzero(self.formulation != "rigid")
        self.ns = self.stateful.size
        slot = np.full(self.nm, -1, dtype=int)
        slot[self.stateful] = np.arange(self.ns)
        self.state_slot = slot
        self.activation_model = activation_model
        fam = np.asarray(p.family).astype(str)
        damped = np.asarray(p.use_fiber_damping, bool) & (np.nan_to_num(np.asarray(p.fiber_damping, float)) > 0)
        lean_families = {"thelen2003", "degroote2016", "millard2012", "zajac1989"}
        self.groups = []
        for form in FORMULATIONS:
            for f in np.unique(fam):
                mask = (self.formulation == form) & (fam == f)
                if form == "fully-activated" or f not in lean_families:
                    parts = ((False, mask),)
                elif form == "compliant":
                    parts = ((True, mask & ~damped), (False, mask & damped))
                else:
                    parts = ((True, mask),)
                for lean, sub in parts:
                    idx = np.flatnonzero(sub)
                    if idx.size:
                        self.groups.append(_Group(p, idx, form, lean, f, slot[idx] if form != "rigid" else None))
        self._act = self._activation_kernel()
        g0 = self.groups[0] if len(self.groups) == 1 else None
        self._single = g0 if (g0 is not None and g0.lean and g0.idx.size == self.nm
                              and np.array_equal(g0.idx, np.arange(self.nm))
                              and (g0.sidx is None or np.array_equal(g0.sidx, np.arange(self.ns)))) else None

    # ------------------------------------------------------------------ activation
    def _activation_kernel(self):
        from biomech.muscle.activation import _models
        which = _models(self.p, self.activation_model)
        if np.all(which == "first_order"):
            amin = np.nan_to_num(np.asarray(self.p.minimum_activation, float), nan=0.0)
            ta = np.asarray(self.p.activation_time_constant, float)
            td = np.asarray(self.p.deactivation_time_constant, float)

            def first_order(a, u):
                ac = np.clip(a, amin, 1.0)
                z = 0.5 + 1.5 * ac
                return (u - ac) / np.where(u > ac, ta * z, td / z)
            return first_order
        return lambda a, u: activation_derivative(self.p, a, u, self.activation_model)

    def activation_rate(self, a: np.ndarray, u: np.ndarray) -> np.ndarray:
        """da/dt (..., nm) [1/s] for activation a and excitation u."""
        return self._act(a, u)

    # ------------------------------------------------------------------ tendon
    def evaluate(self, l_mt, v_mt, a, s):
        """Tendon forces F_T (..., nm) [N] and tendon-state derivatives (..., ns) [1/s].

        Inputs broadcast on the leading axes (the Jacobian evaluates several perturbed copies
        in one call)."""
        l_mt, v_mt, a, s = (np.asarray(y, dtype=float) for y in (l_mt, v_mt, a, s))
        if not (l_mt.shape == v_mt.shape == a.shape and s.shape == l_mt.shape[:-1] + (self.ns,)):
            shape = np.broadcast_shapes(l_mt.shape, v_mt.shape, a.shape, s.shape[:-1] + (self.nm,))
            l_mt, v_mt, a = (np.broadcast_to(y, shape) for y in (l_mt, v_mt, a))
            s = np.broadcast_to(s, shape[:-1] + (self.ns,))
        shape = l_mt.shape
        if self._single is not None:  # one group holding every muscle in order: no scatter
            g = self._single
            if g.formulation == "rigid":
                return self._check(g.rigid(l_mt, v_mt, a), np.empty(shape[:-1] + (0,)))
            return self._check(*g.compliant(l_mt, v_mt, a, s)[::-1])
        force = np.empty(shape)
        ds = np.empty(shape[:-1] + (self.ns,))
        for g in self.groups:
            lm, vm, am = l_mt[..., g.idx], v_mt[..., g.idx], a[..., g.idx]
            if g.formulation == "rigid":
                if g.lean:
                    force[..., g.idx] = g.rigid(lm, vm, am)
                else:
                    force[..., g.idx] = mtu.rigid_tendon(g.p, lm, vm, am).tendon_force * g.applies
                continue
            sg = s[..., g.sidx]
            if g.formulation == "compliant":
                if g.lean:
                    d, fo = g.compliant(lm, vm, am, sg)
                else:
                    d, res = mtu.compliant_tendon(g.p, lm, vm, am, sg)
                    fo = res.tendon_force * g.applies
            else:
                d, res = mtu.fully_activated_tendon(g.p, lm, vm, am, sg)
                fo = res.tendon_force * g.applies
            force[..., g.idx] = fo
            ds[..., g.sidx] = d
        return self._check(force, ds)

    def _check(self, force, ds):
        if not (np.all(np.isfinite(force)) and np.all(np.isfinite(ds))):
            bad = ~np.isfinite(force).reshape(-1, self.nm).all(axis=0)
            if self.ns:
                bad[self.stateful] |= ~np.isfinite(ds).reshape(-1, self.ns).all(axis=0)
            names = [self.names[i] for i in np.flatnonzero(bad)[:8]]
            raise SolverError(f"muscle dynamics: non-finite tendon force or state derivative for {names}")
        return force, ds

    def equilibrium_states(self, l_mt, a) -> np.ndarray:
        """Tendon states (ns,) at static equilibrium (zero fiber velocity) for MTU lengths
        (nm,) and activations (nm,) (OpenSim's equilibrateMuscles at rest)."""
        s = np.empty(self.ns)
        for form in ("compliant", "fully-activated"):
            m = np.flatnonzero(self.formulation == form)
            if m.size:
                s[self.state_slot[m]] = mtu.static_equilibrium_tendon_force(
                    self.p.select(m), np.asarray(l_mt)[m], np.asarray(a)[m], formulation=form)
        return s

    def details(self, l_mt, v_mt, a, s):
        """Fiber and tendon quantities of every muscle at (n, nm) inputs, through
        :mod:`biomech.muscle.tendon` (for results, not for the right-hand side): a dict of
        (n, nm) arrays ``tendon_force``, ``fiber_length``, ``fiber_velocity``,
        ``normalized_fiber_length``, ``pennation_angle``, ``active_fiber_force``,
        ``passive_fiber_force``."""
        keys = ("tendon_force", "fiber_length", "fiber_velocity", "normalized_fiber_length", "pennation_angle",
                "active_fiber_force", "passive_fiber_force")
        out = {k: np.full(np.shape(l_mt), np.nan) for k in keys}
        for form in FORMULATIONS:
            m = np.flatnonzero(self.formulation == form)
            if not m.size:
                continue
            q = self.p.select(m)
            lm, vm, am = l_mt[..., m], v_mt[..., m], a[..., m]
            if form == "rigid":
                res = mtu.rigid_tendon(q, lm, vm, am)
                ft = res.tendon_force
            elif form == "compliant":
                _, res = mtu.compliant_tendon(q, lm, vm, am, s[..., self.state_slot[m]])
                ft = res.tendon_force
            else:
                _, fa = mtu.fully_activated_tendon(q, lm, vm, am, s[..., self.state_slot[m]])
                res, ft = fa.at_full_activation, fa.tendon_force
            applies = np.asarray(q.applies_force, bool)
            out["tendon_force"][..., m] = ft * applies
            for k in keys[1:]:
                out[k][..., m] = getattr(res, k)
        return out
