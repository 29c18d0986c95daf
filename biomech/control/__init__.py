"""Closed-loop control of musculotendon force, designed on the closed-form MTU.

- :mod:`~biomech.control.affine`: the exact control-affine form of the closed-form MTU
  (:func:`closed_form_affine`), the local linearization of the compliant MTU
  (:func:`compliant_linearization`), the activation stage (:func:`activation_linearization`,
  :class:`ActivationDynamics`, :func:`linearize_mtu`).
- :mod:`~biomech.control.closed_form_mtu`: :class:`ClosedFormMTU`, the same model compiled
  for control loops (Python floats for one muscle, numpy arrays for many).
- :mod:`~biomech.control.controllers`: :func:`feedback_linearization` (PI outer loop) and
  :func:`pi_feedforward`, with saturation and anti-windup; :class:`ActivationStage`.
- :mod:`~biomech.control.simulate`: :func:`simulate_closed_loop` against an :class:`MTUPlant`
  ('damped' or 'compliant' with activation dynamics) along an :class:`MTUTrajectory`.
- :mod:`~biomech.control.report_section`: :func:`control_report_section` (HTML).
"""
from biomech.control.affine import (ActivationDynamics, ClosedFormAffine, CompliantLinearization,
                                    MTULinearization, activation_linearization, closed_form_affine,
                                    compliant_linearization, linearize_mtu)
from biomech.control.closed_form_mtu import AffineTerms, ClosedFormMTU
from biomech.control.controllers import (ActivationStage, ForceController, feedback_linearization,
                                         pi_feedforward)
from biomech.control.report_section import control_report_section
from biomech.control.simulate import ClosedLoopResult, MTUPlant, MTUTrajectory, simulate_closed_loop

__all__ = [
    "closed_form_affine", "ClosedFormAffine", "compliant_linearization", "CompliantLinearization",
    "activation_linearization", "ActivationDynamics", "linearize_mtu", "MTULinearization",
    "ClosedFormMTU", "AffineTerms", "feedback_linearization", "pi_feedforward", "ForceController",
    "ActivationStage", "simulate_closed_loop", "MTUPlant", "MTUTrajectory", "ClosedLoopResult",
    "control_report_section",
]
