"""Feedback on top of the controls: OpenSim's CorrectionController.

OpenSim's ``CorrectionController`` (``OpenSim/Tools/CorrectionController.cpp``) adds, for every
coordinate that is not constrained (locked, prescribed or coupler-dependent), a coordinate
actuator of optimal force 1 whose generalized force is ``-kp (q - q_d(t)) - kv (u - u_d(t))``,
with the desired ``q_d``, ``u_d`` read from the ForwardTool's states file (the ``/value`` and
``/speed`` columns) and interpolated linearly in time (``Storage::getDataAtTime``). The
ForwardTool uses it to keep a simulation driven by CMC's controls on the measured trajectory.
"""
from __future__ import annotations


import numpy as np

from biomech.errors import DataError
from biomech.forward.state import coordinate_state_labels
from biomech.options import require_object


class CorrectionController:
    """PD correction toward a desired trajectory: ``time`` (k,), ``q`` and ``u`` (k, nq)."""

    def __init__(self, model, time, q, u, kp: float = 100.0, kv: float = 20.0, source: str = ""):
        self.time = np.asarray(time, dtype=float)
        self.q = np.asarray(q, dtype=float)
        self.u = np.asarray(u, dtype=float)
        self.kp, self.kv = float(kp), float(kv)
        self.source = source
        if self.time.size < 1 or self.q.shape != (self.time.size, model.nq) or self.u.shape != self.q.shape:
            raise DataError(f"{source or 'correction controller'}: desired trajectory must be (k,) times and "
                            f"(k, {model.nq}) coordinates and speeds")

    @classmethod
    def from_states(cls, model, states, kp: float = 100.0, kv: float = 20.0) -> "CorrectionController":
        """From a states file or Table with OpenSim's ``/jointset/<joint>/<coord>/value`` and
        ``/speed`` columns (rad, rad/s, m, m/s)."""
        table = require_object(states, "states", "biomech.tools.forward.correction_from_states")
        where = getattr(table, "path", None) or "desired states"
        values, speeds = coordinate_state_labels(model)
        missing = [v for v in values if v not in table.labels]
        if missing:
            raise DataError(f"{where}: the correction controller needs every coordinate's value and speed; "
                            f"missing {', '.join(missing[:6])}")
        q = table.columns(values)
        u = np.column_stack([table.column(s) if s in table.labels else np.zeros(table.n_rows) for s in speeds])
        return cls(model, table.time, q, u, kp, kv, source=str(where))

    def desired(self, t: float):
        """(q_d, u_d) (nq,) at time t, linear between samples, held outside them."""
        tt = self.time
        if tt.size == 1 or t <= tt[0]:
            return self.q[0], self.u[0]
        if t >= tt[-1]:
            return self.q[-1], self.u[-1]
        k = int(np.searchsorted(tt, t, side="right")) - 1
        f = (t - tt[k]) / (tt[k + 1] - tt[k])
        return self.q[k] + f * (self.q[k + 1] - self.q[k]), self.u[k] + f * (self.u[k + 1] - self.u[k])

    def generalized(self, t: float, q: np.ndarray, u: np.ndarray, free: np.ndarray) -> np.ndarray:
        """Generalized forces (nq,) on the free user coordinates (``free`` (nq,) bool)."""
        qd, ud = self.desired(t)
        return np.where(free, -self.kp * (q - qd) - self.kv * (u - ud), 0.0)
