"""Muscle paths over wrap surfaces (OpenSim ``PathWrapSet``): lengths and unit-tension forces,
vectorized over muscles and frames.

A path with one wrap object is handled by :mod:`biomech.path.wrap_single` (a correction of
its straight path: the wrapped segment's length and forces), a path with several by
:mod:`biomech.path.wrap_chains` (OpenSim's repeated sweeps run to their fixed point, with the
forces through the chain of wraps). The surfaces are :mod:`biomech.path.wrap_cylinder`,
:mod:`biomech.path.wrap_sphere` and :mod:`biomech.path.wrap_ellipsoid`, as OpenSim 4.6 wraps
them, with their derivatives (written out for cylinders, :mod:`biomech.path.wrap_jet` for
spheres and ellipsoids), so moment arms include the tangent points' motion (OpenSim's
constructions are not shortest paths) and are exactly ``-dl/dq``.

Deliberate differences from OpenSim 4.6, each documented where it is made: the ellipsoid's
arc is its exact length (OpenSim sums ~1 mm chords) and its tangent points are exact (OpenSim
stops an iteration at a 1e-4 residual); a sphere's far-side arc is positive (OpenSim stores it
negative); several wrap objects are iterated to their fixed point (OpenSim stops within
0.5 mm of length change, after at most 8 sweeps).
"""
from __future__ import annotations

import numpy as np

from biomech.path.wrap_chains import WrapChains
from biomech.path.wrap_instances import WrapInstances
from biomech.path.wrap_single import SingleWraps


class WrapEngine:
    """The wrapped paths of a model. ``paths``: every muscle's path spec (those without wraps
    are skipped); ``point_start[m]``: index of path m's first point in the flattened point
    arrays; ``body_slot``: body name -> body slot (0 = ground).

    Instances (one per (path, PathWrap)) are numbered single-wrap paths first, then paths with
    several; ``inst_muscle``, ``inst_body`` give each one's path and wrap body slot.
    """

    def __init__(self, paths, point_start, body_slot):
        single = [m for m, p in enumerate(paths) if len(p.wraps) == 1]
        multi = [m for m, p in enumerate(paths) if len(p.wraps) >= 2]
        self.muscles = np.array(single + multi, dtype=int)
        self.nw = self.muscles.size
        self.Ws = WrapInstances(paths, single, body_slot)
        self.Wc = WrapInstances(paths, multi, body_slot)
        self.single = SingleWraps(self.Ws, np.arange(self.Ws.n), point_start)
        self.chains = WrapChains(self.Wc, paths, multi, point_start)
        self.ni = self.Ws.n + self.Wc.n
        self.inst_muscle = np.concatenate([self.Ws.muscle, self.Wc.muscle]).astype(int)
        self.inst_body = np.concatenate([self.Ws.body, self.Wc.body]).astype(int)
        self.inst_names = tuple(paths[m].wraps[j].wrap_object for m, j in
                                zip(self.inst_muscle, np.concatenate([self.Ws.pos, self.Wc.pos]).astype(int)))

    def evaluate(self, R, p, pg, succ, valid, active, lengths, forces):
        """Apply every wrap at n frames, in place on the straight paths' ``lengths`` (nm, n)
        and point ``forces`` (P, n, 3).

        R (nbs, n, 3, 3), p (nbs, n, 3): body slot poses; pg (P, n, 3): path points; succ
        (P, n) or None and valid (P, n): each point's successor on its path (see
        :class:`~biomech.path.wrap_single.SingleWraps`); active (n, P) or None (all active).

        Returns the unit-tension wrench on each instance's wrap body (ni, n, 6) (force, moment
        about the ground origin) and seg (ni, n) int: where each instance wraps (the index of the
        path point before its tangent points), -1 where it does not.
        """
        n = pg.shape[1]
        wrench = np.zeros((self.ni, n, 6))
        on = np.full((self.ni, n), -1)
        if self.Ws.n:
            Rw, ow = self.Ws.frames(R, p)
            on[:self.Ws.n] = self.single.evaluate(Rw, ow, pg, succ, valid, lengths, forces, wrench[:self.Ws.n])
        if self.Wc.n:
            Rw, ow = self.Wc.frames(R, p)
            act = active if active is not None else np.ones((n, pg.shape[0]), dtype=bool)
            wl, pf, wc, onc = self.chains.evaluate(Rw, ow, pg, act)
            lengths[self.chains.muscles] = wl
            forces[self.chains.pt_global] = pf
            wrench[self.Ws.n:] = wc
            on[self.Ws.n:] = onc
        return wrench, on
