"""The muscles of a forward simulation: tendon forces, tendon-force state derivatives and
activation rates, for the right-hand side.

Each muscle has an activation state and, unless its tendon is rigid, one tendon-force state:

- ``compliant``: the normalized tendon force F~ = F_T / F0 (what OpenSim's elastic-tendon
  muscles integrate, up to the change of variable from fiber length); for Millard muscles with
  fiber damping the tendon length instead, s = k_iso (l_T / l_s - 1) (see
  :class:`_DampedMillardGroup`: exact through slack, no stiffness floor);
- ``fully-activated``: the thesis' F~max, the tendon force at full activation; the tendon
  force is then a A + P (see :func:`biomech.muscle.tendon.fully_activated_tendon`);
- ``rigid``: no tendon state; F_T from the MTU length and speed.

The physics is :mod:`biomech.muscle.tendon` and :mod:`biomech.muscle.activation`. For speed,
the compliant and rigid formulations of undamped muscles are evaluated here with the
per-muscle constants of the fiber geometry (and of Thelen's curves,
:func:`biomech.muscle.curves_thelen2003.constants` and its kernels) computed once and the
family's curve functions called directly, one call per family (``tendon.py`` recomputes the
constants and dispatches per call: ~0.4 ms for 92 muscles against ~0.07 ms here). The tests check
the two paths agree to round-off. Damped Millard muscles use the fused kernels of
:mod:`biomech.muscle.millard_damped` and :mod:`biomech.muscle.bezier_polynomial` (~0.3 ms for 18
muscles against ~9 ms through ``tendon.py``'s nested Newton); fully-activated muscles go
through ``tendon.py`` itself. Two additions of this layer, both documented below:
the continuation of the state below zero for a slack tendon (:data:`SLACK_CONTINUATION`) and
the fade of shortening at the minimum fiber length (:data:`MIN_LENGTH_TRANSITION`).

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
from biomech.muscle import curves_thelen2003 as th
from biomech.muscle.geometry import pennation_angle
from biomech.muscle.activation import activation_models
from biomech.muscle import curves_millard2012 as cm
from biomech.muscle.bezier_polynomial import BezierPolynomials
from biomech.muscle.millard_damped import damped_fiber_velocity

FORMULATIONS = ("rigid", "compliant", "fully-activated")
#: Width (in optimal fiber lengths) over which a compliant muscle's shortening velocity fades to 0
#: as its fiber approaches the minimum length. OpenSim holds the fiber (v_M = 0) exactly at the
#: minimum length; with the tendon force as state that hard switch lies across the state space,
#: and a fiber pressed against its minimum chatters between the two sides (a sliding mode that
#: stalls implicit integrators). The fade makes the right-hand side continuous; it changes the
#: dynamics only within this band above the minimum length while the fiber shortens. 0 restores
#: the hard switch of :func:`biomech.muscle.tendon.compliant_tendon`.
MIN_LENGTH_TRANSITION = 1e-4
#: Longest fiber (in optimal lengths) the compliant kernel evaluates; see Group.compliant.
MAX_FIBER_LENGTH = 5.0
#: Families whose tendon force is zero for a slack tendon. For these the compliant state is
#: continued below zero: s < 0 means a slack tendon of strain s / k_T0 (k_T0 the normalized
#: stiffness at STIFFNESS_FLOOR_FORCE), carrying zero force. OpenSim's fiber-length state keeps
#: the slack the same way (the fiber must shorten to take it up before force builds); without the
#: continuation a force state forgets it and the force would rebuild at once.
SLACK_CONTINUATION = ("thelen2003", "millard2012")
#: Normalized tendon force below which dF~/dt takes the stiffness at this force (the muscle
#: layer's STIFFNESS_FLOOR_FORCE is 1e-3). Below the floor the rate is not the chain rule of the
#: state's map to tendon length, so each slack-to-taut crossing shifts the fiber length: on the
#: gait10dof hanging leg (Millard tendons, toe slope ~0 at zero force) 1e-3 left the ankle 0.19 deg
#: (max) off OpenSim's converged trajectory, 1e-6 0.02 deg. Damped Millard muscles no longer use
#: it (their state is the tendon length, and the same case converges to OpenSim's trajectory:
#: 8e-5 deg max at rtol 1e-7); it remains for the force states of the other compliant muscles.
TENDON_STIFFNESS_FLOOR = 1e-6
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

    def __init__(self, p, idx, formulation, lean, family, sidx, transition=0.0):
        self.idx = np.asarray(idx, dtype=int)
        self.transition = float(transition)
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
        #: tendon curves that are zero for a slack tendon get the state's continuation below zero
        self.slack_continuation = lean and formulation == "compliant" and family in SLACK_CONTINUATION
        self.thelen = th.constants(q) if lean and family == "thelen2003" else None
        # products the kernels below would otherwise form on every call (the same bits)
        self.w2 = self.w * self.w
        self.l_max = MAX_FIBER_LENGTH * self.lopt
        self.transition_width = self.transition * self.lopt
        self.any_max, self.all_max = bool(self.has_max.any()), bool(self.has_max.all())
        self.all_pennated = bool(self.pennated.all())
        self.cos_mx = np.where(self.has_max, np.cos(np.where(self.has_max, mx, 0.0)), 1.0)

    # ---------------------------------------------------------------- fiber geometry
    def _fiber(self, lat):
        """Fiber length, clamped flag and cos(pennation) from the along-tendon length."""
        # (np.minimum/np.maximum in place of np.clip and the flags computed once: the kernels are
        # called with one or a few rows, where numpy's per-call overhead is most of the cost)
        l = np.where(lat >= self.lmin_at, np.sqrt(self.w2 + lat * lat), self.lmin_pen)
        clamped = l <= self.lmin
        l = np.maximum(l, self.lmin)
        # cos(asin(s)) as sqrt(1 - s^2) (s in [0, 1]; within an ulp, and ~6x cheaper than asin
        # and cos on the many rows of the CMC predictor)
        with np.errstate(invalid="ignore", divide="ignore"):
            s = np.minimum(self.w / l, 1.0)
            cos = np.sqrt(1.0 - s * s)
        if self.any_max:
            held = np.where((l > self.lmin_pen) & (s < self.sin_mx), cos, self.cos_mx)
            cos = held if self.all_max else np.where(self.has_max, held, cos)
        if not self.all_pennated:
            cos = np.where(self.pennated, cos, 1.0)
        return l, clamped, cos

    def compliant(self, l_mt, v_mt, a, ft, details: bool = False):
        """dF~/dt and F_T for the tendon state ft (lean path; undamped). With ``details`` also
        a dict of fiber quantities (fiber_length, fiber_velocity, normalized_fiber_length,
        pennation_angle, active/passive fiber force, tendon_force)."""
        c = self.curves
        a = np.minimum(np.maximum(a, self.amin), 1.0)
        floor = TENDON_STIFFNESS_FLOOR
        low = ft < floor
        thc = self.thelen
        if thc is not None:
            x_t, dl = th.tendon_strain_of_force(thc, np.maximum(ft, floor))
            l_tn = 1.0 + x_t
        else:
            l_tn, dl = c.tendon_force_length_inverse(np.maximum(ft, floor), self.p)
        k_t = 1.0 / dl
        if low.any():  # below the floor force: the length at ft itself, the stiffness at the floor
            # (Thelen: tendon_force_length_inverse is 1 + this strain, without recomputing the constants)
            l_low = 1.0 + th.tendon_strain_of_force(thc, ft)[0] if thc is not None else \
                c.tendon_force_length_inverse(ft, self.p)[0]
            l_tn = np.where(low, l_low, l_tn)
            if self.slack_continuation:  # (a state below zero is below the floor: only here)
                # below zero the state is the slack strain times the stiffness at the floor force
                l_tn = np.where(ft < 0.0, 1.0 + ft * dl, l_tn)
        force_n = np.maximum(ft, 0.0) if self.slack_continuation else ft
        l_t = self.lts * l_tn
        l_m, clamped, cos = self._fiber(l_mt - l_t)
        # a guard for the trial states of Newton iterations (a fiber several times its optimal
        # length, where the passive curves overflow); never reached by a physical state
        l_m = np.minimum(l_m, self.l_max)
        ln = l_m / self.lopt
        if thc is not None:
            fl, fpe = th.force_length_values(thc, ln)
            fl_v = fl
        else:
            fl, _ = c.active_force_length(ln, self.p)
            fpe, _ = c.passive_force_length(ln, self.p)
            fl_v = np.maximum(fl, self.fl_floor)
        with np.errstate(divide="ignore", invalid="ignore"):
            fv_req = (force_n / cos - fpe) / (a * fl_v)
        if thc is not None:
            vn = (0.25 + 0.75 * a) * th.velocity_of_force_velocity(thc, fv_req)
        else:
            vn, _ = c.force_velocity_inverse(fv_req, self.p, a)
        if clamped.any():  # (the masks below are skipped where they change nothing: fewer numpy calls)
            vn = np.where(clamped & (vn <= 0.0), 0.0, vn)
        if self.transition > 0:
            # shortening fades out over the last `transition` l_opt above the minimum fiber length
            # (see MIN_LENGTH_TRANSITION); xi = 1 everywhere leaves vn as it is
            r = (l_m - self.lmin) / self.transition_width
            if not (r >= 1.0).all():
                xi = np.minimum(np.maximum(r, 0.0), 1.0)
                vn = np.where(vn < 0.0, vn * xi * xi * (3.0 - 2.0 * xi), vn)
        dft = k_t * (v_mt - vn * self.vmax / cos) / self.lts
        force = self.force_of_state(ft)
        if not details:
            return dft, force
        fv = np.where(clamped & (vn == 0.0), 1.0, fv_req)
        return dft, force, dict(fiber_length=l_m, fiber_velocity=vn * self.vmax, normalized_fiber_length=ln,
                                pennation_angle=np.arccos(np.clip(cos, -1.0, 1.0)),
                                active_fiber_force=self.f0 * a * fl * fv, passive_fiber_force=self.f0 * fpe,
                                tendon_force=force)

    def force_of_state(self, ft):
        """F_T [N] of the (lean, undamped) compliant tendon state ft: F0 ft, zero for the
        continuation below zero of a slack tendon (what :meth:`compliant` returns as force)."""
        return self.f0 * (np.maximum(ft, 0.0) if self.slack_continuation else ft) * self.applies

    def state_from_fiber_length(self, l_mt, l_m):
        """Tendon state of a compliant muscle with fiber length l_m [m] at MTU length l_mt:
        f_T(l_T / l_s) with l_T = l_mt - l_m cos(alpha); for a slack tendon (l_T < l_s, OpenSim's
        fiber-length state carries that slack) the continuation below zero."""
        l_t = l_mt - l_m * np.cos(pennation_angle(self.p, l_m))
        ft, _ = self.curves.tendon_force_length(l_t / self.lts, self.p)
        if self.slack_continuation:
            _, d0 = self.curves.tendon_force_length_inverse(np.full(np.shape(ft), TENDON_STIFFNESS_FLOOR), self.p)
            ft = np.where(l_t < self.lts, (l_t / self.lts - 1.0) / d0, ft)
        return ft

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


class _DampedMillardGroup(_Group):
    """Compliant Millard (2012) muscles with fiber damping, their tendon length as state.

    The state is s = k_iso (l_T / l_s - 1), the tendon strain scaled by the tendon curve's
    stiffness at one normalized force (``fse_stiffness_at_one_norm_force``), so that it has the
    scale of a normalized force. ds/dt = k_iso (v_MT - v_M / cos alpha) / l_s is the exact
    rate of the tendon length, slack or taut, as OpenSim's fiber-length state (l_T = l_MT -
    l_M cos alpha): no stiffness floor, no continuation below slack. The fiber velocity solves
    Millard's damped balance (:func:`biomech.muscle.millard_damped.damped_fiber_velocity`);
    the curves are evaluated exactly in the power basis
    (:class:`biomech.muscle.bezier_polynomial.BezierPolynomials`). A fiber at its minimum
    length does not shorten (OpenSim's clamp; no fade)."""

    def __init__(self, p, idx, sidx):
        super().__init__(p, idx, "compliant", True, "millard2012", sidx, transition=0.0)
        q = self.p
        self.slack_continuation = False
        self.k_state = np.asarray(q.fse_stiffness_at_one_norm_force, float)
        self.tendon_curve = BezierPolynomials([cm.tendon_force_length_curve(q)])
        self.force_length = BezierPolynomials([cm.active_force_length_curve(q), cm.fiber_force_length_curve(q)])
        self.fv_curve = BezierPolynomials([cm.force_velocity_curve(q)])
        self._start = None  # (segment, u) of the last single-state solve: the next one's start

    def compliant(self, l_mt, v_mt, a, s, details: bool = False):
        """ds/dt and F_T for the tendon-length state s (details as :meth:`_Group.compliant`)."""
        a = np.clip(a, self.amin, 1.0)
        ltn = 1.0 + s / self.k_state
        ft, _ = self.tendon_curve(ltn, "tendon force-length curve", derivative=False)
        l_m, clamped, cos = self._fiber(l_mt - self.lts * ltn)
        l_m = np.minimum(l_m, MAX_FIBER_LENGTH * self.lopt)  # the trial states of Newton iterations
        ln = l_m / self.lopt
        n = self.idx.size
        y, _ = self.force_length(np.concatenate([ln, ln], axis=-1), "fiber force-length curves", derivative=False)
        fl, fpe = y[..., :n], y[..., n:]
        vn, fv, ok, start = damped_fiber_velocity(self.fv_curve, a * fl, fpe, self.beta, ft / cos, self._start)
        if not ok.all():
            bad = np.flatnonzero(~ok.reshape(-1, n).all(axis=0))
            raise SolverError("damped Millard fiber velocity did not converge for "
                              f"{[str(self.p.names[i]) for i in bad[:8]]}")
        if vn.ndim == 1:
            self._start = start
        held = clamped & (vn <= 0.0)
        vn = np.where(held, 0.0, vn)
        ds = self.k_state * (v_mt - vn * self.vmax / cos) / self.lts
        force = self.f0 * ft * self.applies
        if not details:
            return ds, force
        fv = np.where(held, 1.0, fv)
        return ds, force, dict(fiber_length=l_m, fiber_velocity=vn * self.vmax, normalized_fiber_length=ln,
                               pennation_angle=np.arccos(np.clip(cos, -1.0, 1.0)),
                               active_fiber_force=self.f0 * a * fl * fv,
                               passive_fiber_force=self.f0 * (fpe + self.beta * vn), tendon_force=force)

    def state_from_fiber_length(self, l_mt, l_m):
        """s = k_iso (l_T / l_s - 1) with l_T = l_mt - l_m cos(alpha) (slack or taut)."""
        l_t = l_mt - l_m * np.cos(pennation_angle(self.p, l_m))
        return self.k_state * (l_t / self.lts - 1.0)

    def state_from_tendon_force(self, ft):
        """The state of a tendon carrying normalized force ft >= 0 (0, the slack length, for
        ft <= 0)."""
        l_tn, _ = self.curves.tendon_force_length_inverse(np.asarray(ft, float), self.p)
        return self.k_state * (l_tn - 1.0)


class MuscleDynamics:
    """Tendon forces, tendon-state derivatives and activation rates of the model's muscles.

    ``tendon``: 'native' (default; OpenSim's ``ignore_tendon_compliance`` decides rigid or
    compliant), 'compliant', 'rigid', 'fully-activated', or one name per muscle.
    ``activation_model``: as :func:`biomech.muscle.activation.activation_derivative`.
    ``min_length_transition``: see :data:`MIN_LENGTH_TRANSITION` (lean compliant path).
    """

    def __init__(self, params, tendon="native", activation_model: str = "native",
                 min_length_transition: float = MIN_LENGTH_TRANSITION):
        p = params
        self.p = p
        self.nm = p.n_muscles
        self.names = tuple(str(n) for n in p.names)
        self.formulation = _formulations(p, tendon)
        self.stateful = np.flatnonzero(self.formulation != "rigid")
        self.rigid_mask = self.formulation == "rigid"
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
                    if idx.size and form == "compliant" and f == "millard2012" and not lean:
                        self.groups.append(_DampedMillardGroup(p, idx, slot[idx]))
                    elif idx.size:
                        self.groups.append(_Group(p, idx, form, lean, f, slot[idx] if form != "rigid" else None,
                                                  min_length_transition))
        self._act = self._activation_kernel()
        g0 = self.groups[0] if len(self.groups) == 1 else None
        self._single = g0 if (g0 is not None and g0.lean and g0.idx.size == self.nm
                              and np.array_equal(g0.idx, np.arange(self.nm))
                              and (g0.sidx is None or np.array_equal(g0.sidx, np.arange(self.ns)))) else None

    # ------------------------------------------------------------------ activation
    def _activation_kernel(self):
        which = activation_models(self.p, self.activation_model)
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
                    d, res = mtu.compliant_tendon(g.p, lm, vm, am, sg, floor=TENDON_STIFFNESS_FLOOR)
                    fo = res.tendon_force * g.applies
            else:
                d, res = mtu.fully_activated_tendon(g.p, lm, vm, am, sg)
                fo = res.tendon_force * g.applies
            force[..., g.idx] = fo
            ds[..., g.sidx] = d
        return self._check(force, ds)

    def tendon_forces(self, l_mt, v_mt, a, s) -> np.ndarray:
        """The tendon forces F_T (..., nm) [N] of :meth:`evaluate` alone: for one lean undamped
        compliant group (the tendon force is the state) without the fiber kinematics."""
        g = self._single
        if g is None or g.formulation != "compliant" or isinstance(g, _DampedMillardGroup):
            return self.evaluate(l_mt, v_mt, a, s)[0]
        s = np.asarray(s, dtype=float)
        force = g.force_of_state(np.broadcast_to(s, np.shape(l_mt)[:-1] + (self.ns,)))
        if not np.isfinite(force).all():
            self._check(force, np.zeros(0))
        return force

    def _check(self, force, ds):
        if not (np.isfinite(force).all() and np.isfinite(ds).all()):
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
        for g in self.groups:
            if isinstance(g, _DampedMillardGroup):
                s[g.sidx] = g.state_from_tendon_force(s[g.sidx])
        return s

    def states_from_fiber_length(self, l_mt, l_m) -> np.ndarray:
        """Tendon states (ns,) of the compliant muscles from fiber lengths l_m (nm,) [m] at MTU
        lengths l_mt (nm,) (OpenSim's fiber-length states; NaN where l_m is NaN or the muscle is
        not compliant)."""
        out = np.full(self.ns, np.nan)
        l_mt, l_m = np.asarray(l_mt, float), np.asarray(l_m, float)
        for g in self.groups:
            if g.formulation != "compliant":
                continue
            given = np.isfinite(l_m[g.idx])
            if g.lean:
                val = g.state_from_fiber_length(l_mt[g.idx], np.where(given, l_m[g.idx], g.lopt))
            else:
                lm = np.where(given, l_m[g.idx], g.lopt)
                l_t = l_mt[g.idx] - lm * np.cos(pennation_angle(g.p, lm))
                curves = get_curves("native")
                val = curves.tendon_force_length(l_t / g.lts, g.p)[0]
                # a slack tendon: the continuation of the state below zero that
                # biomech.muscle.tendon._fiber_state reads back (l_t = l_t(0) + l_s F~ / k~0)
                slack = mtu.slack_extension(curves, g.p) & (l_t < g.lts)
                if np.any(slack):
                    l_t0, k_t0 = mtu.tendon_from_state(curves, g.p, np.zeros(g.idx.size), TENDON_STIFFNESS_FLOOR)
                    val = np.where(slack, k_t0 * (l_t - l_t0) / g.lts, val)
            out[g.sidx] = np.where(given, val, np.nan)  # the curves map NaN to 0: keep "not given"
        return out

    def details(self, l_mt, v_mt, a, s):
        """Fiber and tendon quantities of every muscle at (n, nm) inputs (for results, not for
        the right-hand side): a dict of (n, nm) arrays ``tendon_force``, ``fiber_length``,
        ``fiber_velocity``, ``normalized_fiber_length``, ``pennation_angle``,
        ``active_fiber_force``, ``passive_fiber_force``."""
        keys = ("tendon_force", "fiber_length", "fiber_velocity", "normalized_fiber_length", "pennation_angle",
                "active_fiber_force", "passive_fiber_force")
        out = {k: np.full(np.shape(l_mt), np.nan) for k in keys}
        for g in self.groups:
            m = g.idx
            lm, vm, am = l_mt[..., m], v_mt[..., m], a[..., m]
            if g.formulation == "compliant" and g.lean:
                _, _, d = g.compliant(lm, vm, am, s[..., g.sidx], details=True)
                for k in keys:
                    out[k][..., m] = d[k]
                continue
            if g.formulation == "rigid":
                res = mtu.rigid_tendon(g.p, lm, vm, am)
                ft = res.tendon_force
            elif g.formulation == "compliant":
                _, res = mtu.compliant_tendon(g.p, lm, vm, am, s[..., g.sidx], floor=TENDON_STIFFNESS_FLOOR)
                ft = res.tendon_force
            else:
                _, fa = mtu.fully_activated_tendon(g.p, lm, vm, am, s[..., g.sidx])
                res, ft = fa.at_full_activation, fa.tendon_force
            out["tendon_force"][..., m] = ft * g.applies
            for k in keys[1:]:
                out[k][..., m] = getattr(res, k)
        return out
