"""Static optimization of the gait2392 walking trial (0.5-2.0 s, 6 Hz, residual actuators,
rigid tendon, passive excluded) against OpenSim's AnalyzeTool + StaticOptimization, geometry
and inverse dynamics included on both sides (as tests/reference/make_static_optimization.py)."""
from __future__ import annotations

import tempfile
from pathlib import Path

from common import GAIT2392, WALK_GRF, WALK_IK, our_model
from harness import DATA, Entry, opensim

ACTUATORS = DATA / "gait2392" / "gait2392_SO_Residual_Actuators.xml"
T0, T1, LOWPASS_HZ = 0.5, 2.0, 6.0
ORDER = 50
_KEEP_ALIVE: list = []


def entries(quick: bool = False) -> list[Entry]:
    from biomech.tools.static_optimization import static_optimization

    model = our_model()
    tmp = tempfile.TemporaryDirectory(prefix="biomech-bench-so-")
    out = Path(tmp.name)

    def ours():
        return static_optimization(model, str(WALK_IK), str(WALK_GRF), actuators=str(ACTUATORS), t0=T0, t1=T1,
                                   lowpass=LOWPASS_HZ, solver="daqp")

    def ours_compliant():
        return static_optimization(model, str(WALK_IK), str(WALK_GRF), actuators=str(ACTUATORS), t0=T0,
                                   t1=T1, lowpass=LOWPASS_HZ, reserves=10.0, tendon="compliant")

    def ours_fully_activated():
        return static_optimization(model, str(WALK_IK), str(WALK_GRF), actuators=str(ACTUATORS), t0=T0,
                                   t1=T1, lowpass=LOWPASS_HZ, reserves=10.0, tendon="fully-activated")

    theirs = None
    osim = opensim()
    if osim is not None:
        # the same tool setup as tests/reference/make_static_optimization.py, written once
        tool = osim.AnalyzeTool()
        tool.setName("bench")
        tool.setModelFilename(str(GAIT2392))
        tool.setReplaceForceSet(False)
        files = osim.ArrayStr()
        files.append(str(ACTUATORS))
        tool.setForceSetFiles(files)
        tool.setExternalLoadsFileName(str(WALK_GRF))
        tool.setCoordinatesFileName(str(WALK_IK))
        tool.setLowpassCutoffFrequency(LOWPASS_HZ)
        tool.setInitialTime(T0)
        tool.setFinalTime(T1)
        tool.setSolveForEquilibrium(False)
        tool.setResultsDir(str(out))
        so = osim.StaticOptimization()
        so.setName("StaticOptimization")
        so.setStartTime(T0)
        so.setEndTime(T1)
        so.setStepInterval(1)
        so.setUseModelForceSet(True)
        so.setActivationExponent(2)
        so.setUseMusclePhysiology(True)
        so.setConvergenceCriterion(1e-4)
        so.setMaxIterations(100)
        tool.getAnalysisSet().cloneAndAppend(so)
        setup = out / "setup_so.xml"
        tool.printToXML(str(setup))

        def theirs():
            t = osim.AnalyzeTool(str(setup))  # loads the model and force set, as a user's run does
            if not t.run():
                raise RuntimeError("AnalyzeTool.run() returned false")

    _KEEP_ALIVE.append(tmp)
    note = ("91 frames, walking trial 0.5-2.0 s, coordinates low-pass 6 Hz, `gait2392_SO_Residual_Actuators.xml`. "
            "Ours includes reading the files, filtering and splines, inverse dynamics, muscle geometry and one "
            "QP per frame (daqp), model in memory. OpenSim: `AnalyzeTool(setup)` + `run()` with StaticOptimization "
            "(IPOPT, convergence 1e-4), loading its model and force set (about 0.05 s of its 7 s). ")
    return [
        Entry(name="static optimization: walking trial, rigid tendon (OpenSim parity)", unit="call", ours=ours,
              opensim=theirs, target_ratio=100.0, repeats=5, opensim_repeats=1,
              notes=note + "**The >= 100x target is judged on this row.**"),
        Entry(name="static optimization: walking trial, fully-activated tendon (thesis)", unit="call",
              ours=ours_fully_activated, opensim=None, repeats=3,
              notes=note + "Tendon compliance through the fully activated tendon force state (BDF along the "
                           "trial), then one QP per frame; reserves 10 N m on every coordinate. OpenSim has no "
                           "equivalent."),
        Entry(name="static optimization: walking trial, compliant tendon per frame", unit="call",
              ours=ours_compliant, opensim=None, target_s=1.0, repeats=3,
              notes=note + "Compliant tendon state carried frame to frame (BDF2 per frame, tendon forces as "
                           "unknowns, Newton steps on a closed-form a(F), activation-dynamics bounds, DAQP called "
                           "directly); reserves 10 N m. No OpenSim equivalent (MocoInverse solves a whole-trial "
                           "NLP). Target: under 1 s for the 91 frames."),
    ]
