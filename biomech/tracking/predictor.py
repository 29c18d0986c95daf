"""OpenSim CMC's actuator-force predictor: the tendon forces muscles reach at the end of a
control interval from constant excitations, and the excitations that reach given forces.

Each muscle's activation and tendon states are integrated over the interval alone, its MTU
moving along a cubic between its lengths and lengthening speeds at the interval's ends
(:func:`hermite_path`): activations in closed form for OpenSim's first-order model
(:func:`biomech.muscle.activation.held_first_order_activation`), tendon states by the two-stage,
second-order, L-stable SDIRK scheme (:class:`MusclePredictor`); every excitation row and muscle
at once. :func:`predict_on_grid` evaluates a grid of excitations (the reachable force range and
a bracket for each target), :func:`solve_excitations` is the root solve (OpenSim's 4e-3 N).
"""
from __future__ import annotations

import numpy as np

from biomech.muscle.activation import activation_models, held_first_order_activation

#: The tolerance of the excitation root solve, as OpenSim's CMC (N).
ROOT_TOLERANCE = 4.0e-3


def hermite_path(path, f: float, h: float):
    """MTU lengths and lengthening speeds (nm,) at the fraction f of an interval of h s, on the
    cubic Hermite curve through ``path`` = (l0, v0, l1, v1) (lengths and speeds at both ends):
    length and speed consistent with each other, exact for a cubic motion."""
    l0, v0, l1, v1 = path
    f2, f3 = f * f, f * f * f
    l = (2 * f3 - 3 * f2 + 1) * l0 + (f3 - 2 * f2 + f) * h * v0 + (3 * f2 - 2 * f3) * l1 + (f3 - f2) * h * v1
    v = ((6 * f2 - 6 * f) * l0 + (6 * f2 - 6 * f) * -l1) / h + (3 * f2 - 4 * f + 1) * v0 + (3 * f2 - 2 * f) * v1
    return l, v


#: The diagonal coefficient of the two-stage, second-order, L-stable SDIRK scheme (Alexander 1977).
SDIRK_GAMMA = 1.0 - np.sqrt(0.5)


class MusclePredictor:
    """Tendon forces at the end of an interval from constant excitations (OpenSim's CMC actuator
    predictor): each muscle's activation and tendon states alone, the MTU moving along a cubic
    between its lengths and speeds at the interval's ends (:func:`hermite_path`), in ``n_sub``
    steps (at least; none longer than ``max_step`` s) of the two-stage, second-order, L-stable
    singly diagonally implicit Runge-Kutta scheme (:data:`SDIRK_GAMMA`); every stage solved per muscle by Newton iterations with
    finite-difference derivatives, all excitation rows and muscles at once."""

    def __init__(self, muscles, n_sub: int = 3, max_step: float | None = 0.01 / 3):
        self.m = muscles
        self.n_sub = n_sub
        #: longer windows (the initial 0.03 s) take more steps: none longer than this (s)
        self.max_step = max_step
        self.st = np.asarray(muscles.stateful, dtype=int)
        #: every muscle on OpenSim's first-order activation: activations in closed form
        self.exact_activation = bool(np.all(activation_models(muscles.p, muscles.activation_model) == "first_order"))

    def forces(self, path, a0, s0, u, h):
        """Tendon forces (k, nm) at t + h for k excitation rows u (k, nm) from activations a0 and
        tendon states s0 (nm,); ``path`` = (l0, v0, l1, v1): MTU lengths and lengthening speeds
        (nm,) at t and t + h."""
        return self.integrate(path, a0, s0, u, h)[0]

    def integrate(self, path, a0, s0, u, h):
        """(F, a, s) at t + h: tendon forces, activations and tendon states (k rows each) from
        the excitation rows u (k, nm), as :meth:`forces`."""
        k = u.shape[0]
        a = np.tile(a0, (k, 1))
        s = np.tile(s0, (k, 1))
        n_sub = max(self.n_sub, int(np.ceil(h / self.max_step - 1e-9))) if self.max_step else self.n_sub
        dt = h / n_sub
        g = SDIRK_GAMMA
        exact = self.exact_activation
        p = self.m.p
        # the closed-form activations at every stage time at once (one call: the per-call
        # overhead, not the elements, dominates for the few rows of a root-solve iteration)
        stage_times = np.array([[(j + g) * dt, (j + 1.0) * dt] for j in range(n_sub)]).reshape(-1, 1, 1)
        a_stages = held_first_order_activation(p, a0, u, stage_times) if exact else [None] * (2 * n_sub)
        for j in range(n_sub):
            # stage 1 at t + g dt, stage 2 at the step's end; f(Y1) = (Y1 - y) / (g dt)
            l, v = hermite_path(path, (j + g) / n_sub, h)
            a1, s1 = self._stage(l, v, a, s, a, s, u, g * dt, a_stages[2 * j])
            ab = a + (1.0 - g) / g * (a1 - a)
            sb = s + (1.0 - g) / g * (s1 - s)
            l, v = hermite_path(path, (j + 1.0) / n_sub, h)
            a, s = self._stage(l, v, ab, sb, a1, s1, u, g * dt, a_stages[2 * j + 1])
        l1, v1 = path[2], path[3]
        F = self.m.tendon_forces(np.broadcast_to(l1, (k, l1.size)), np.broadcast_to(v1, (k, v1.size)), a, s)
        return F, a, s

    def _stage(self, l, v, a_base, s_base, a_guess, s_guess, u, gh, a_exact=None):
        """One implicit stage ``Y = base + gh f(Y)``: the activation first (it does not depend on
        the tendon state; ``a_exact`` when known in closed form, else ``NEWTON`` Newton
        iterations), then the tendon states at that activation (``NEWTON`` iterations; the step
        limited to 0.1 F0)."""
        m, st = self.m, self.st
        k, nm = a_base.shape
        if a_exact is not None:
            a1 = a_exact
        else:
            ha = 1e-7
            a1 = a_guess.copy()
            U2 = np.concatenate([u, u])
            for _ in range(self.NEWTON):
                ra = m.activation_rate(np.concatenate([a1, a1 + ha]), U2)
                r = a1 - a_base - gh * ra[:k]
                dr = 1.0 - gh * (ra[k:] - ra[:k]) / ha
                a1 = np.clip(a1 - r / np.where(dr < 0.1, 0.1, dr), 0.0, 1.0)
        if st.size == 0:
            return a1, s_base
        L = np.broadcast_to(l, (2 * k, nm))
        V = np.broadcast_to(v, (2 * k, nm))
        A = np.concatenate([a1, a1])
        s1 = s_guess
        # (np.maximum/np.minimum rather than np.where and np.clip: the same values, fewer numpy
        # calls; with the few rows of a root-solve iteration the calls, not the elements, cost)
        for _ in range(self.NEWTON):
            hs = 1e-7 * np.maximum(1e-2, np.abs(s1))
            _, D = m.evaluate(L, V, A, np.concatenate([s1, s1 + hs]))
            r = s1 - s_base - gh * D[:k]
            dr = np.maximum(1.0 - gh * (D[k:] - D[:k]) / hs, 0.1)  # keep the iteration moving toward the root
            s1 = np.maximum(s1 - np.minimum(np.maximum(r / dr, -0.1), 0.1), 0.0)
        return a1, s1

    NEWTON = 2


#: Excitation levels (fractions of [min, max]) at which the predictor is evaluated at once.
EXCITATION_GRID = np.linspace(0.0, 1.0, 17)
#: Iterations of the excitation root solve at most (each one batched predictor run).
ROOT_ITERATIONS = 8


def predict_on_grid(pred, path, a0, s0, u_lo, u_hi, h):
    """Excitations (g, nm) on :data:`EXCITATION_GRID` between u_lo and u_hi, plus each
    muscle's current activation a0 (where the activation dynamics switch between their
    activation and deactivation time constants: the predicted force has a kink there), sorted
    per muscle, and the predicted tendon forces (g, nm) at t + h (one batched predictor run)."""
    U = u_lo[None, :] + EXCITATION_GRID[:, None] * (u_hi - u_lo)[None, :]
    U = np.sort(np.vstack([U, np.clip(a0, u_lo, u_hi)[None, :]]), axis=0)
    return U, pred.forces(path, a0, s0, U, h)


def solve_excitations(pred, path, a0, s0, target, U, F, h, tol: float = ROOT_TOLERANCE,
                      iterations: int = ROOT_ITERATIONS):
    """Per muscle the excitation whose predicted force at t + h is ``target`` (nm,) within
    ``tol`` N (OpenSim's CMC root solve): the grid (U, F) from :func:`predict_on_grid` brackets
    the target; then safeguarded Newton steps, each predictor run evaluating every muscle at its
    current excitation and at a small step inside the bracket (the slope by finite differences),
    falling back to the bracket's regula falsi point where Newton would leave it. Targets
    outside the grid's range take its end excitations. Returns the excitations (nm,) and the
    largest remaining force error (N) of the muscles inside the range."""
    g, nm = F.shape
    cols = np.arange(nm)
    above = F >= target[None, :]
    # first grid point at or above the target (forces rise with excitation)
    j = np.clip(np.where(above.any(axis=0), above.argmax(axis=0), g - 1), 1, g - 1)
    u_a, u_b = U[j - 1, cols].copy(), U[j, cols].copy()
    f_a, f_b = F[j - 1, cols] - target, F[j, cols] - target  # f_a <= 0 <= f_b inside the range
    low, high = target <= F.min(axis=0), target >= F.max(axis=0)
    outside = low | high
    u_out = np.where(low, U[0], U[-1])
    best = np.where(np.abs(f_a) <= np.abs(f_b), u_a, u_b)
    err = np.where(outside, 0.0, np.minimum(np.abs(f_a), np.abs(f_b)))
    den = f_b - f_a
    u = np.where(den > 1e-12, u_a - f_a * (u_b - u_a) / np.where(den > 1e-12, den, 1.0), 0.5 * (u_a + u_b))
    for _ in range(iterations):
        if err.max() < tol:
            break
        live = ~outside & (err >= tol)
        u = np.where(live, u, best)
        du = 1e-4 * np.where(u_b - u > u - u_a, 1.0, -1.0) * np.maximum(u_b - u_a, 1e-3)
        f2 = pred.forces(path, a0, s0, np.vstack([u, u + du]), h) - target
        f, slope = f2[0], (f2[1] - f2[0]) / du
        better = live & (np.abs(f) < err)
        best = np.where(better, u, best)
        err = np.where(better, np.abs(f), err)
        left = live & (f < 0.0)
        right = live & (f >= 0.0)
        u_a, f_a = np.where(left, u, u_a), np.where(left, f, f_a)
        u_b, f_b = np.where(right, u, u_b), np.where(right, f, f_b)
        with np.errstate(divide="ignore", invalid="ignore"):
            newton = u - f / slope
        den = f_b - f_a
        falsi = np.where(den > 1e-12, u_a - f_a * (u_b - u_a) / np.where(den > 1e-12, den, 1.0), 0.5 * (u_a + u_b))
        inside = np.isfinite(newton) & (newton > u_a) & (newton < u_b)
        u = np.where(inside, newton, falsi)
    return np.where(outside, u_out, best), float(err.max())
