"""Closed-loop tendon-force control: the cost of one loop tick (controller plus closed-form
MTU plant over one 1 ms period, two ROS2 substeps), for the soleus alone (Python floats) and
for the 43 muscles of the right leg of gait2392 at once ((43,) arrays). No OpenSim
equivalent: absolute times, against the issue's targets (at most 20 us per muscle-step, so a
1 kHz loop over a leg's 43 muscles fits in real time)."""
from __future__ import annotations

import numpy as np

from common import our_model
from harness import Entry

ORDER = 60

DT = 1e-3
TRUNK = ("ercspn", "intobl", "extobl")


def _tick_one(build):
    from biomech.control import ClosedFormMTU, MTUPlant
    model = our_model()
    i = model.muscles.index("soleus_r")
    p = model.muscles.params.select([i])
    import biomech as bm
    l = float(bm.muscle_geometry(model, np.array(model.default_q(), float)).lengths[i])
    ctl = build(ClosedFormMTU(p), dt=DT)           # scalar: floats
    plant = MTUPlant(p, "damped", scalar=True)
    f0 = plant.f0
    target = 0.3 * f0
    plant.reset(0.3, 0.3)
    ctl.reset(activation=0.3)
    L, V = (l,) * (plant.substeps + 1), (0.0,) * (plant.substeps + 1)
    h = DT / plant.substeps

    def tick():
        u = ctl(l, 0.0, plant.force * f0, target, 0.0)
        plant.step(u, L, V, h)
    return tick, plant, target


def _tick_leg(build):
    import biomech as bm
    from biomech.control import ClosedFormMTU, MTUPlant
    model = our_model()
    names = [n for n in model.muscles.names if n.endswith("_r") and not n.startswith(TRUNK)]
    idx = [model.muscles.index(n) for n in names]
    p = model.muscles.params.select(idx)
    l = bm.muscle_geometry(model, np.array(model.default_q(), float)).lengths[idx]
    v = np.zeros(len(idx))
    a = np.full(len(idx), 0.3)
    plant = MTUPlant(p, "damped")
    lo, hi = np.zeros_like(a), np.full_like(a, 2.0)       # isometric force at a = 0.3: a feasible target
    for _ in range(200):
        mid = 0.5 * (lo + hi)
        grow = plant.force_rate(l, v, a, mid) > 0
        lo, hi = np.where(grow, mid, lo), np.where(grow, hi, mid)
    F = 0.5 * (lo + hi)
    ctl = build(ClosedFormMTU(p), dt=DT)
    plant.reset(F, a)
    ctl.reset(activation=a)
    f0 = plant.f0
    target = F * f0
    L, V = np.stack([l] * (plant.substeps + 1)), np.stack([v] * (plant.substeps + 1))
    h = DT / plant.substeps

    def tick():
        u = ctl(l, v, plant.force * f0, target, v)
        plant.step(u, L, V, h)
    return tick, plant, target, len(idx)


def entries(quick: bool = False) -> list[Entry]:
    from biomech.control import feedback_linearization, pi_feedforward
    out = []
    for label, build in (("feedback linearization", feedback_linearization), ("PI + feed-forward", pi_feedforward)):
        tick, _, _ = _tick_one(build)
        out.append(Entry(
            name=f"force-control tick, soleus, {label}", ours=tick, unit="step", target_s=20e-6,
            group="control",
            notes="one 1 kHz loop tick on Python floats: controller (closed-form MTU terms, law, "
                  "saturation, anti-windup) + closed-form plant over 1 ms (2 ROS2 substeps)"))
        tick43, _, _, n = _tick_leg(build)
        out.append(Entry(
            name=f"force-control tick, {n} leg muscles, {label}", ours=tick43, unit="muscle-step",
            ours_units=n, target_s=20e-6, group="control",
            notes=f"the same tick for the {n} right-leg muscles of gait2392 as ({n},) arrays; "
                  "time per muscle (x 43 = one 1 kHz tick; real time needs < 1 ms)"))
    return out
