"""``inverse_dynamics`` from files or objects (``bm.inverse_dynamics``): reads the coordinates and
the external loads (only the GRF rows the frames need) and calls
:func:`biomech.inverse.dynamics.inverse_dynamics`."""
from __future__ import annotations

from biomech.inverse.dynamics import InverseDynamicsResult
from biomech.inverse.dynamics import inverse_dynamics as _solve
from biomech.tools import inputs


def inverse_dynamics(model, coordinates, external_loads=None, *, t0: float | None = None, t1: float | None = None,
                     lowpass: float | None = None, differentiator: str = "quintic",
                     simbody_compat: bool = False) -> InverseDynamicsResult:
    """Inverse dynamics of a trial, as OpenSim's InverseDynamicsTool runs it.

    ``coordinates``: a .mot/.sto path or a Table; ``external_loads``: an ExternalLoads .xml path,
    an ExternalLoads or None; ``lowpass`` Hz (None: no filter); other arguments as
    :func:`biomech.inverse.dynamics.inverse_dynamics`."""
    table = inputs.table(coordinates)
    loads = None
    if external_loads is not None:
        # only the rows the frames need (the spline's end effects do not reach them)
        loads = inputs.external_loads(external_loads, window=inputs.frame_window(table, t0, t1))
    return _solve(model, table, loads, t0=t0, t1=t1, lowpass=lowpass, differentiator=differentiator,
                  simbody_compat=simbody_compat)
