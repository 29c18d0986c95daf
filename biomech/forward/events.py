"""Stop events for forward simulations: callables ``event(t, x) -> float`` whose zero crossing
ends (``terminal``) or marks a simulation, as ``scipy.integrate.solve_ivp`` takes them (and the
fixed-step integrators of :mod:`biomech.forward.integrate`).

- :func:`body_height`: a point of a body reaching a height above the ground origin, measured
  along ``-gravity`` (e.g. the pelvis dropping to 0.5 m, a heel reaching the floor);
- :func:`contact_force`: the total contact force along ``-gravity`` crossing a threshold
  (take-off: falling through a few newtons; touch-down: rising through it).
"""
from __future__ import annotations

import numpy as np
import pinocchio as pin


def _up(model) -> np.ndarray:
    g = np.asarray(model.gravity, dtype=float)
    n = np.linalg.norm(g)
    return -g / n if n > 0 else np.array([0.0, 1.0, 0.0])


def body_height(fm, body: str, height: float = 0.0, point=(0.0, 0.0, 0.0), *, direction: float = -1.0,
                terminal: bool = True):
    """Event: height [m] of ``point`` (body frame, m) of ``body`` above ground along
    ``-gravity``, minus ``height``. ``direction`` -1 fires when it falls through."""
    model = fm.model
    fid = int(model.body_frame_ids[model.body_index(body)])
    up = _up(model)
    p = np.asarray(point, dtype=float)
    data = fm.pm.createData()
    L = fm.layout

    def event(t, x):
        cs = fm.coords.state(x[L.z], np.zeros(L.nz))
        pin.framesForwardKinematics(fm.pm, data, cs.q_pin)
        return float(up @ data.oMf[fid].act(p)) - height

    event.terminal = terminal
    event.direction = direction
    event.__name__ = f"height_of_{body}"
    return event


def contact_force(fm, threshold: float = 1.0, *, direction: float = -1.0, terminal: bool = True):
    """Event: total force of the model's contacts on their sphere bodies along ``-gravity`` [N],
    minus ``threshold``. ``direction`` -1 fires at take-off, +1 at touch-down."""
    up = _up(fm.model)
    if fm.contact.empty:
        raise ValueError("the model has no contact forces (HuntCrossleyForce, SmoothSphereHalfSpaceForce)")

    def event(t, x):
        F = fm.evaluate(t, x).contact_force
        return float((F @ up).sum()) - threshold

    event.terminal = terminal
    event.direction = direction
    event.__name__ = "contact_force"
    return event
