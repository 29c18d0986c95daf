"""``inverse_kinematics`` from files or objects (``bm.inverse_kinematics``): reads the markers
(.trc), the IK setup and, for ``from_file`` coordinate tasks, the coordinates, and calls
:func:`biomech.inverse.kinematics.inverse_kinematics`."""
from __future__ import annotations

from biomech.inverse.kinematics import IKResult
from biomech.inverse.kinematics import inverse_kinematics as _solve
from biomech.io.ik_setup import IKSetup, IKTaskSet
from biomech.tools import inputs


def inverse_kinematics(model, markers, tasks=None, *, t0: float | None = None, t1: float | None = None,
                       coordinates=None, **options) -> IKResult:
    """Joint coordinates that best fit measured markers, frame by frame (OpenSim's IK).

    ``markers``: a .trc path or a MarkerTable; ``tasks``: an IK setup .xml path, an IKSetup,
    IKTaskSet, ``{marker: weight}`` dict or None; ``coordinates``: a motion file or Table for
    ``from_file`` coordinate tasks (default: the task set's coordinate file). ``t0``, ``t1`` s
    and the other options as :func:`biomech.inverse.kinematics.inverse_kinematics`."""
    tasks = inputs.ik_setup(tasks)
    if coordinates is None:
        task_set = tasks.tasks if isinstance(tasks, IKSetup) else tasks
        if isinstance(task_set, IKTaskSet) and task_set.coordinate_file is not None and any(
                t.value_type == "from_file" for t in task_set.applied_coordinate_tasks):
            coordinates = task_set.coordinate_file
    return _solve(model, inputs.markers(markers), tasks, t0=t0, t1=t1,
                  coordinates=None if coordinates is None else inputs.table(coordinates), **options)
