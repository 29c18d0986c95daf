"""Tracking a measured motion with the forward dynamics in the loop: computed muscle control
(:mod:`~biomech.tracking.cmc`), residual reduction (:mod:`~biomech.tracking.rra`) and their desired
kinematics (:mod:`~biomech.tracking.kinematics`). It sits above inverse/ and forward/: it uses both."""
