"""Fused kernel of Millard's damped fiber-velocity balance (calcDampedNormFiberVelocity).

With fiber damping beta the fiber velocity v~ (normalized by v_max) of a Millard (2012) muscle
solves

    a f_L f_V(v~) + f_PE + beta v~ = F~_T / cos(alpha)

(:func:`biomech.muscle.tendon._compliant_velocity_law` solves it by a Newton iteration whose every
step inverts the Bezier force-velocity curve by its own Newton). f_V is a segmented quintic
Bezier, v~ = X(u), f_V = Y(u) on each segment, so on a segment the balance is one quintic in the
Bezier parameter u, c(u) = a f_L Y(u) + beta X(u) + f_PE - target, non-decreasing in u. The
segment is found from the balance at the curve's knots (it is monotone in v~), outside the
curve's domain the balance is linear (the linear extension of f_V) and solved in closed form,
and inside a safeguarded Newton iteration on the quintic converges in a few steps. No nested
iteration; every muscle and sample at once.

Arrays (..., nm); ``fv`` a :class:`~biomech.muscle.bezier_polynomial.BezierPolynomials` of
the nm force-velocity curves.
"""
from __future__ import annotations

import numpy as np

from biomech.muscle.bezier_polynomial import BezierPolynomials, horner_value, solve_monotone_quintic

_EPS = float(np.finfo(float).eps)
#: Residual (normalized force) the damped balance is solved to, relative to max(1, |target|).
BALANCE_TOLERANCE = 1e3 * _EPS


def damped_fiber_velocity(fv: BezierPolynomials, afl, fpe, beta, target, start=None, max_iter: int = 60):
    """Normalized fiber velocity v~ with afl f_V(v~) + fpe + beta v~ = target.

    ``afl`` = a f_L (>= 0), ``fpe``, ``target`` = F~_T / cos(alpha): (..., nm); ``beta`` (nm,)
    > 0 (the balance is then strictly increasing in v~). ``start``: None or ``(segment, u)`` of
    an earlier solution (broadcasting with the inputs), the starting value where the segment
    is the same (otherwise the balance interpolated linearly between the segment's knots).

    Returns ``(v~, f_V(v~), converged, (segment, u))``; ``converged`` is False where the
    iteration did not reach :data:`BALANCE_TOLERANCE` (callers raise; nothing is silently NaN)."""
    afl, fpe, target = np.broadcast_arrays(*(np.asarray(y, float) for y in (afl, fpe, target)))
    beta = np.asarray(beta, float)
    xk, yk = fv.knots, fv.knot_values                                   # (nm, nseg + 1)
    nseg = fv.nseg
    rhs = target - fpe
    gk = afl[..., None] * yk + beta[..., None] * xk                     # balance - fpe at the knots
    seg = np.zeros(target.shape, dtype=np.intp)
    for j in range(1, nseg):
        seg += rhs >= gk[..., j]
    g = seg + fv.base
    below, above = rhs < gk[..., 0], rhs > gk[..., nseg]
    cx, cy = fv.coefficients(g, "x"), fv.coefficients(g, "y")
    c = afl * cy + beta * cx                                            # (6, ..., nm)
    c[0] -= rhs
    r0 = c[0]                                       # the residual at u = 0 and u = 1 (< 0 <= r1)
    r1 = np.add.reduce(c, axis=0)
    u0 = r0 / (r0 - r1)                             # r1 > r0: X and Y increase along a segment
    if start is not None:
        u0 = np.where(start[0] == g, start[1], u0)
    tol = BALANCE_TOLERANCE * np.maximum(1.0, np.abs(target))
    inside = ~(below | above)
    u, ok = solve_monotone_quintic(c, u0, np.where(inside, tol, np.inf), max_iter)
    v = horner_value(cx, u)
    f = horner_value(cy, u)
    if below.any() or above.any():
        # the linear extension: afl (b + s (v - a)) + beta v = rhs
        a_end = np.where(below, fv.a0, fv.a1)
        b_end = np.where(below, fv.b0, fv.b1)
        s_end = np.where(below, fv.slope0, fv.slope1)
        v_out = (rhs - afl * (b_end - s_end * a_end)) / (afl * s_end + beta)
        v = np.where(inside, v, v_out)
        f = np.where(inside, f, b_end + s_end * (v_out - a_end))
    return v, f, ok, (g, u)
