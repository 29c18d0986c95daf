"""Forward dynamics: the state-space model of a muscle-driven simulation and its integration.

``simulate`` (:mod:`biomech.forward.simulation`) is the front door; :class:`ForwardModel`
(:mod:`biomech.forward.dynamics`) the ODE ``xdot = f(t, x)`` with its Jacobian; the state layout is
documented in :mod:`biomech.forward.state`.
"""
from biomech.forward.controllers import CorrectionController
from biomech.forward.controls import Controls, excitations_from_activations
from biomech.forward.dynamics import ForwardModel
from biomech.forward.events import body_height, contact_force
from biomech.forward.integrate import integrate
from biomech.forward.results import SimulationResult
from biomech.forward.simulation import coordinates_at, simulate

__all__ = ["simulate", "integrate", "ForwardModel", "SimulationResult", "Controls",
           "excitations_from_activations", "CorrectionController", "body_height", "contact_force", "coordinates_at"]
