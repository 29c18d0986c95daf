"""Rigid-tendon muscle forces with the exact semantics of OpenSim's static optimization.

OpenSim StaticOptimization scales each muscle's unknown by
``Muscle::calcInextensibleTendonActiveFiberForce(s, 1.0)`` (the force at full activation with a
rigid tendon, passive force excluded). The three OpenSim classes compute it differently; this
module reproduces each (OpenSim 4.6 sources named per family):

thelen2003 (Thelen2003Muscle.cpp)
    l_M = calcFiberLength(l_MT, l_s) (fixed width; the minimum length if l_MT - l_s is below
    the minimum along-tendon length); 0 unless l_M > minimum fiber length; alpha from l_M;
    v_M = v_MT cos alpha; F = F0 a f_L f_V cos alpha with a = clamp(1) = 1 and f_V from
    calcfvInv (the exact inverse of calcdlceN at a = 1, clamped at 0).
millard2012 (Millard2012EquilibriumMuscle.cpp, calcActiveFiberForceAlongTendon)
    same fiber kinematics; 0 if l_M <= the Millard minimum fiber length (which includes the
    active-force-length curve's minimum active length); f_V from the ForceVelocityCurve; and
    cos alpha evaluated at ``calcPennationAngle(l_M / l_opt)``: OpenSim passes the
    *normalized* fiber length where metres are expected, so this cosine differs from the true
    one whenever l_opt != 1 m. Kept by default (``millard_pennation_as_opensim=True``) for
    parity; pass False for the physically consistent cos alpha.
degroote2016 (DeGrooteFregly2016Muscle.cpp)
    l_T = l_s, l_M = sqrt((l_MT - l_s)^2 + w^2), cos alpha = (l_MT - l_s)/l_M,
    v_M = v_MT cos alpha; F = F0 f_L f_V -- *not* projected on the tendon. (At l_M = 0, a straight
    muscle exactly at l_MT = l_s, OpenSim returns NaN from 0/0; this returns 0.)
zajac1989 (no OpenSim class)
    F0 f_L f_V cos alpha with the unclamped fixed-width geometry.

Arrays: ``l_mt`` [m], ``v_mt`` [m/s] of shape (..., nm); results [N], same shape.
"""
from __future__ import annotations

import numpy as np

from biomech.errors import ModelError
from biomech.muscle.curves import get_curves
from biomech.muscle.geometry import fiber_length_from_along_tendon, minimum_fiber_length, pennation_angle
from biomech.muscle.tendon import broadcast_to_muscles, rigid_tendon

__all__ = ["rigid_tendon_active_force_at_full_activation", "rigid_tendon_passive_force"]


def _family_force(family, p, l_mt, v_mt, millard_pennation_as_opensim):
    c = get_curves(family)
    f0 = np.asarray(p.max_isometric_force, float)
    lopt = np.asarray(p.optimal_fiber_length, float)
    lts = np.asarray(p.tendon_slack_length, float)
    vmax = np.asarray(p.max_contraction_velocity, float) * lopt
    one = np.ones(np.shape(l_mt))
    if family == "degroote2016":
        lat = l_mt - lts
        w = p.fiber_width
        l_m = np.sqrt(lat * lat + w * w)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = lat / l_m
        fl, _ = c.active_force_length(l_m / lopt, p)
        fv, _ = c.force_velocity(v_mt * np.nan_to_num(cos, nan=1.0) / vmax, p, one)
        # a fiber of zero length (straight muscle at l_MT = l_s): OpenSim gives 0/0 = NaN; 0 here
        return np.where(l_m > 0, f0 * fl * fv, 0.0)
    if family == "zajac1989":
        lat = l_mt - lts
        w = p.fiber_width
        l_m = np.sqrt(lat * lat + w * w)
        with np.errstate(invalid="ignore", divide="ignore"):
            cos = np.where(l_m > 0, lat / l_m, 1.0)
        fl, _ = c.active_force_length(l_m / lopt, p)
        fv, _ = c.force_velocity(v_mt * cos / vmax, p, one)
        return np.where(l_m > 0, f0 * fl * fv * cos, 0.0)
    if family not in ("thelen2003", "millard2012"):
        raise ModelError(f"rigid-tendon active force: no OpenSim semantics for family {family!r} "
                         f"(muscles {list(p.names[:5])})")
    l_m, _ = fiber_length_from_along_tendon(p, l_mt - lts, clamp=False)
    cos = np.cos(pennation_angle(p, l_m))
    v_m = v_mt * cos
    fl, _ = c.active_force_length(np.maximum(l_m, minimum_fiber_length(p)) / lopt, p)
    fv, _ = c.force_velocity(v_m / vmax, p, one)
    if family == "millard2012" and millard_pennation_as_opensim:
        cos = np.cos(pennation_angle(p, l_m / lopt))
    force = f0 * fl * fv * cos
    return np.where(l_m > minimum_fiber_length(p), force, 0.0)


def rigid_tendon_active_force_at_full_activation(p, l_mt, v_mt,
                                                 millard_pennation_as_opensim: bool = True):
    """OpenSim's ``calcInextensibleTendonActiveFiberForce(s, 1.0)`` per muscle [N].

    This is the ``Fopt`` of OpenSim static optimization: muscle force = activation x this.
    Families other than thelen2003, millard2012, degroote2016 and zajac1989 raise ModelError.
    """
    l_mt, v_mt = broadcast_to_muscles(p, l_mt, v_mt)
    fam = np.asarray(p.family)
    out = np.full(l_mt.shape, np.nan)
    for name in np.unique(fam):
        mask = fam == name
        out[..., mask] = _family_force(str(name), p.select(mask), l_mt[..., mask],
                                       v_mt[..., mask], millard_pennation_as_opensim)
    return out


def rigid_tendon_passive_force(p, l_mt, v_mt=0.0, include_damping: bool = False, curves="native"):
    """Passive fiber force along the tendon with a rigid tendon [N]: F0 f_PE(l~M) cos alpha
    (plus F0 beta v~M cos alpha with ``include_damping``). OpenSim static optimization leaves
    this out; it is what a passive-inclusive optimization adds as a fixed term."""
    q = p if include_damping else p.replace(fiber_damping=np.nan)
    r = rigid_tendon(q, l_mt, v_mt, 1.0, curves=curves)
    return r.passive_fiber_force * r.cos_pennation
