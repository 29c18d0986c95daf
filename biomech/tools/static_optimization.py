"""``static_optimization`` from files or objects (``bm.static_optimization``): reads the
coordinates, external loads and actuators and calls the front door
:func:`biomech.inverse.static_optimization.static_optimization` (formulation by ``tendon=``)."""
from __future__ import annotations

import warnings

from biomech.errors import DataError
from biomech.inverse.static_optimization import StaticOptimizationResult
from biomech.inverse.static_optimization import static_optimization as _solve
from biomech.tools import inputs


def static_optimization(model, coordinates, external_loads=None, *, actuators=None, tendon: str = "rigid",
                        **options) -> StaticOptimizationResult:
    """Static optimization of a trial: ``tendon`` 'rigid' (OpenSim's), 'fully-activated' or
    'compliant'. ``coordinates``: a .mot/.sto path or Table; ``external_loads``: an ExternalLoads
    .xml path or object; ``actuators``: a force-set .xml path or ActuatorSet. Other options as
    the formulation takes them (:mod:`biomech.inverse.static_optimization`)."""
    return _solve(model, inputs.table(coordinates), inputs.external_loads(external_loads),
                  actuators=inputs.actuators(actuators, model), tendon=tendon, **options)


def compliant_static_optimization(model, coordinates, external_loads=None, *, tendon: str = "compliant",
                                  **options) -> StaticOptimizationResult:
    """Deprecated: ``static_optimization(..., tendon='compliant' | 'fully-activated')``."""
    warnings.warn("compliant_static_optimization is deprecated: use static_optimization(..., tendon=...)",
                  DeprecationWarning, stacklevel=2)
    if tendon not in ("compliant", "fully-activated"):
        raise DataError(f"tendon must be 'compliant' or 'fully-activated', got {tendon!r}")
    return static_optimization(model, coordinates, external_loads, tendon=tendon, **options)
