"""Reference inverse kinematics of the JA1 spine model (three ConstantCurvatureJoints, two
ScapulothoracicJoints) from OpenSim 4.6's InverseKinematicsSolver, on frames of the sprint.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimvenv/bin/python tests/reference/make_ik_spine.py

Model data/c3d-sprinter/JA1_withspine_optimized.osim, markers data/c3d-sprinter/JA1Gait35.trc,
frames 0.348-0.372 s (the start of the first right stance, 7 frames at 250 Hz). The
trunk only, which is where the blocks are: every coordinate but the pelvis's and the lumbar,
thoracic and neck ConstantCurvatureJoints' is locked at its default, and the markers are the
setup's on the pelvis, lumbar_body, thorax and head (with its weights). One coordinate task
holds thorax_twist at its default (weight 1): the trunk markers leave one combination of the
lumbar and thoracic rotations unseen, which would make the solution non-unique. Constraint
weight infinite, accuracy 1e-10; the first frame assembled from the model's default pose, the
others tracked from the previous one, as the tool does. The trial has 6 of the 21 trunk markers
(3 on the pelvis, 3 on the thorax). (With the whole body the comparison is
not about the joints: the scapula and arm markers sit 35-200 mm from any reachable pose and the
solution moves onto coordinate bounds.)

Output tests/reference/data/ik_ja1spine.npz: ``time`` (7,), ``q`` (7, nq) rad/m in the
CoordinateSet order of ``coord_names``, ``markers`` and ``weights`` of the marker tasks,
``marker_error_rms`` (7,) m.
"""
from __future__ import annotations

import numpy as np
import opensim as osim

from make_kinematics import DATA, OUT, append_readme, opensim_version

SPRINT = DATA / "c3d-sprinter"
MODEL = SPRINT / "JA1_withspine_optimized.osim"
TRC = SPRINT / "JA1Gait35.trc"
SETUP = SPRINT / "JA1Gait35_ik_setup_withspine.xml"
T0, T1 = 0.348, 0.372
TRUNK_BODIES = ("pelvis", "lumbar_body", "thorax", "head")
TRUNK_COORDS = ("pelvis_", "lumbar_", "thorax_", "head_")
ACCURACY = 1e-10


def marker_tasks(model):
    tool = osim.InverseKinematicsTool(str(SETUP))
    tasks = tool.getIKTaskSet()
    markers = model.getMarkerSet()
    names, weights = [], []
    for i in range(tasks.getSize()):
        task = tasks.get(i)
        if not task.getApply() or osim.IKMarkerTask.safeDownCast(task) is None:
            continue
        if not markers.contains(task.getName()):
            continue
        body = markers.get(task.getName()).getParentFrameName().split("/")[-1]
        if body not in TRUNK_BODIES:
            continue
        names.append(task.getName())
        weights.append(task.getWeight())
    return names, weights


def main() -> None:
    model = osim.Model(str(MODEL))
    cs = model.getCoordinateSet()
    for i in range(cs.getSize()):
        if not cs.get(i).getName().startswith(TRUNK_COORDS):
            cs.get(i).setDefaultLocked(True)
    state = model.initSystem()
    names, weights = marker_tasks(model)
    mw = osim.SetMarkerWeights()
    for n, w in zip(names, weights):
        mw.cloneAndAppend(osim.MarkerWeight(n, w))
    crefs = osim.SimTKArrayCoordinateReference()
    ref = osim.CoordinateReference("thorax_twist", osim.Constant(cs.get("thorax_twist").getDefaultValue()))
    ref.setWeight(1.0)
    crefs.push_back(ref)
    mref = osim.MarkersReference(str(TRC), mw)
    mref.set_default_weight(0.0)  # markers of the file without a task are not tracked
    solver = osim.InverseKinematicsSolver(model, mref, crefs, float("inf"))
    solver.setAccuracy(ACCURACY)
    times = np.array(mref.getMarkerTable().getIndependentColumn())
    i0, i1 = int(np.argmin(np.abs(times - T0))), int(np.argmin(np.abs(times - T1)))
    q, rms = [], []
    for i in range(i0, i1 + 1):
        state.setTime(float(times[i]))
        if i == i0:
            solver.assemble(state)
        else:
            solver.track(state)
        q.append([cs.get(j).getValue(state) for j in range(cs.getSize())])
        err = osim.SimTKArrayDouble()
        solver.computeCurrentMarkerErrors(err)
        e = np.array([err.getElt(k) for k in range(err.size())])
        rms.append(float(np.sqrt(np.mean(np.square(e[np.isfinite(e)])))))
    coord_names = [cs.get(j).getName() for j in range(cs.getSize())]
    out = OUT / "ik_ja1spine.npz"
    np.savez_compressed(out, time=times[i0:i1 + 1], q=np.array(q), coord_names=np.array(coord_names),
                        markers=np.array(names), weights=np.array(weights, dtype=float),
                        marker_error_rms=np.array(rms))
    print(f"wrote {out}: {len(q)} frames, {len(names)} markers, marker RMS {np.round(np.array(rms) * 1e3, 2)} mm")
    append_readme("Inverse kinematics of the JA1 spine model (make_ik_spine.py)", f"""
`tests/reference/make_ik_spine.py` ({opensim_version()}, `/work/osimvenv/bin/python
tests/reference/make_ik_spine.py`). No randomness. `InverseKinematicsSolver` on
`data/c3d-sprinter/JA1_withspine_optimized.osim` (ConstantCurvatureJoint lumbar, thoracic and
neck; ScapulothoracicJoints) with `data/c3d-sprinter/JA1Gait35.trc`, frames {T0}-{T1} s
({len(q)} frames): every coordinate locked but the pelvis's and the lumbar, thoracic and neck
joints', the setup's weights of its {len(names)} markers on the pelvis, lumbar_body, thorax and
head, a coordinate task holding thorax_twist at its default (weight 1), constraint weight infinite,
accuracy {ACCURACY:g}; assemble at the first frame from the default pose, track after. Of the 21
markers the trial has 6 (LASI, RASI, SACR on the pelvis; C7, MAN, T7 on the thorax): the neck
is unseen, and the solver stops about 50 % above the cost minimum (the test says so).
Output `ik_ja1spine.npz`: time, q (rad/m, CoordinateSet order, coord_names), markers,
weights, marker_error_rms (m).
""")


if __name__ == "__main__":
    main()
