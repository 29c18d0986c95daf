"""Musculotendon state derivatives of the 92 gait2392 muscles against OpenSim.

The operation: given the MTU lengths and speeds, activations and tendon states of all 92
muscles, the time derivative of the tendon state (what an integrator asks for at every
evaluation). Ours: dF~/dt of the compliant tendon, the fused
:class:`biomech.muscle.fast_compliant.CompliantDerivative` and the generic
:func:`biomech.muscle.compliant_tendon`. OpenSim's Thelen2003Muscle integrates fiber length
instead, so its equivalent is the fiber velocity d(l_M)/dt: per muscle, ``setFiberLength``
(which invalidates that muscle's length, velocity and dynamics caches, as a new state does)
and ``getFiberVelocity`` (which recomputes fiber and tendon length, pennation, the force-length
curves, tendon force and Thelen's calcdlceN: the same work as our dF~/dt). Path lengths and
speeds are not part of it on either side (OpenSim's paths stay realized at Velocity; ours are
inputs).
"""
from __future__ import annotations

import timeit

import numpy as np

from common import GAIT2392, our_model, walk_q
from harness import Entry, opensim, require_file

ORDER = 25  # after the muscle geometry rows
FRAME = 100          # walking-trial row giving the pose and (finite-difference) speeds
ACTIVATION = 0.3     # every muscle; the fibers start at OpenSim's equilibrium for it


class _OpenSimMuscles:
    """gait2392 in OpenSim at one walking pose with speeds, muscles at equilibrium."""

    def __init__(self, osim, names, q, u):
        self.model = osim.Model(str(require_file(GAIT2392)))
        self.state = self.model.initSystem()
        cs = self.model.getCoordinateSet()
        coords = {cs.get(i).getName(): cs.get(i) for i in range(cs.getSize())}
        ours = our_model()
        for name, qk, uk in zip(ours.coord_names, q.tolist(), u.tolist()):
            c = coords[name]
            if c.getLocked(self.state):
                c.setLocked(self.state, False)
            c.setValue(self.state, qk, False)
            c.setSpeedValue(self.state, uk)
        ms = self.model.getMuscles()
        by_name = {ms.get(i).getName(): ms.get(i) for i in range(ms.getSize())}
        self.muscles = [osim.Thelen2003Muscle.safeDownCast(by_name[n]) for n in names]
        for m in self.muscles:
            m.setActivation(self.state, ACTIVATION)
        self.model.equilibrateMuscles(self.state)
        self.model.realizeDynamics(self.state)
        s = self.state
        self.fiber_length = [m.getFiberLength(s) for m in self.muscles]
        self.inputs = dict(
            l_mt=np.array([m.getLength(s) for m in self.muscles]),
            v_mt=np.array([m.getLengtheningSpeed(s) for m in self.muscles]),
            activation=np.array([m.getActivation(s) for m in self.muscles]),
            F=np.array([m.getTendonForce(s) / m.getMaxIsometricForce() for m in self.muscles]))
        self.pairs = list(zip(self.muscles, self.fiber_length))

    def fiber_velocities(self):
        """The timed operation: a new fiber-length state for each muscle and its fiber velocity."""
        s = self.state
        return [(m.setFiberLength(s, lm), m.getFiberVelocity(s))[1] for m, lm in self.pairs]

    def tendon_force_rates(self):
        """dF~/dt from OpenSim (tendon stiffness x tendon velocity / F0), for the check."""
        s = self.state
        self.fiber_velocities()
        self.model.realizeDynamics(s)
        return np.array([m.getTendonStiffness(s) * m.getTendonVelocity(s) / m.getMaxIsometricForce()
                         for m in self.muscles]), np.array(self.fiber_velocities())


def entries(quick: bool = False) -> list[Entry]:
    from biomech.muscle import compliant_tendon
    from biomech.muscle.fast_compliant import CompliantDerivative

    model = our_model()
    p = model.muscles.params
    names = list(model.muscles.names)
    osim = opensim()
    q = walk_q()
    dt = 0.01  # the trial's sample interval
    u = (q[FRAME + 1] - q[FRAME - 1]) / (2 * dt)
    side = _OpenSimMuscles(osim, names, q[FRAME], u) if osim is not None else None
    if side is not None:
        x = side.inputs
    else:  # same kind of state without OpenSim: equilibrium tendon forces at the trial pose
        import biomech as bm
        from biomech.muscle import static_equilibrium_tendon_force
        geo = bm.muscle_geometry(model, q[FRAME])
        a = np.full(p.n_muscles, ACTIVATION)
        x = dict(l_mt=np.asarray(geo.lengths, float), v_mt=np.zeros(p.n_muscles), activation=a,
                 F=static_equilibrium_tendon_force(p, geo.lengths, a))
    l_mt, v_mt, a, F = x["l_mt"], x["v_mt"], x["activation"], x["F"]
    fast = CompliantDerivative(p)

    def check():
        rate_os, vel_os = side.tendon_force_rates()
        rate, res = compliant_tendon(p, l_mt, v_mt, a, F)
        f = fast(l_mt, v_mt, a, F)
        return (f"largest difference over the 92 muscles: dF~/dt fused vs generic "
                f"{np.abs(f - rate).max():.1e} 1/s; generic vs OpenSim (tendon stiffness x tendon "
                f"velocity / F0) {np.abs(rate - rate_os).max():.1e} 1/s (largest |dF~/dt| "
                f"{np.abs(rate_os).max():.2g} 1/s); fiber velocity vs OpenSim "
                f"{np.abs(res.fiber_velocity - vel_os).max():.1e} m/s")

    overhead = ""
    if side is not None:
        ms = side.muscles
        n = 200
        t = min(timeit.repeat(lambda: [mm.getMaxIsometricForce() for mm in ms], number=n, repeat=5)) / n
        overhead = (f" For scale: 92 calls of a trivial getter (`getMaxIsometricForce`) through the "
                    f"Python bindings take {1e6 * t:.0f} µs here, so about "
                    f"{2e6 * t:.0f} µs of OpenSim's time per evaluation is binding overhead of the "
                    "184 calls; the rest is its C++ muscle code.")
    osim_notes = ("OpenSim (Thelen2003Muscle, gait2392 at walking-trial row "
                  f"{FRAME} with finite-difference speeds, activation {ACTIVATION}, fibers at "
                  "`equilibrateMuscles`): for each of the 92 muscles `setFiberLength(state, l_M)` "
                  "then `getFiberVelocity(state)` (its state derivative)." + overhead)
    common_notes = ("Inputs: OpenSim's path lengths and speeds, activations and tendon forces / F0 "
                    "at that state. " if side is not None else
                    "Inputs: our path lengths at that pose, zero speeds, static-equilibrium tendon forces. ")
    fused = Entry(
        name="compliant tendon-state derivative: 92 gait2392 muscles, fused", unit="call",
        ours=lambda: fast(l_mt, v_mt, a, F),
        opensim=side.fiber_velocities if side is not None else None,
        check=check if side is not None else None, target_s=20e-6,
        notes=("Ours: `CompliantDerivative(params)(l_mt, v_mt, a, F)` → dF~/dt (92,), the fused "
               "Thelen path of `biomech.muscle.fast_compliant` (constants built once; equal to "
               "`compliant_tendon` to 1e-12). " + common_notes + osim_notes))
    generic = Entry(
        name="compliant tendon-state derivative: 92 gait2392 muscles, generic", unit="call",
        ours=lambda: compliant_tendon(p, l_mt, v_mt, a, F),
        opensim=side.fiber_velocities if side is not None else None,
        notes=("Ours: `biomech.muscle.compliant_tendon(p, l_mt, v_mt, a, F)` → dF~/dt and the full "
               "MuscleTendonResult (fiber length, velocity, pennation, forces, every curve value). "
               "OpenSim as in the row above. No target of its own."))
    return [fused, generic]
