"""A DeGrooteFregly2016Muscle version of the gait2392 subject model, converted by OpenSim 4.6.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimvenv/bin/python tests/reference/make_degroote_model.py

Reads ``data/gait2392/subject01_simbody.osim`` (Thelen2003Muscle), replaces every muscle with
``DeGrooteFregly2016Muscle::replaceMuscles(model, allowUnsupportedMuscles=False)`` (OpenSim
copies max isometric force, optimal fiber length, tendon slack length, pennation at optimal,
max contraction velocity, the activation time constants and the path; the DeGroote curve
properties keep their defaults), and writes ``data/gait2392/subject01_degroote2016.osim``.
Then checks the written file loads and that every muscle is a DeGrooteFregly2016Muscle.
"""
from __future__ import annotations

from pathlib import Path

import opensim as osim

REPO = Path(__file__).resolve().parents[2]
SOURCE = REPO / "data" / "gait2392" / "subject01_simbody.osim"
TARGET = REPO / "data" / "gait2392" / "subject01_degroote2016.osim"


def main() -> None:
    model = osim.Model(str(SOURCE))
    model.initSystem()
    osim.DeGrooteFregly2016Muscle.replaceMuscles(model, False)
    model.setName("subject01_degroote2016")
    model.finalizeConnections()
    model.initSystem()
    model.printToXML(str(TARGET))
    back = osim.Model(str(TARGET))
    back.initSystem()
    ms = back.getMuscles()
    kinds = {ms.get(i).getConcreteClassName() for i in range(ms.getSize())}
    assert kinds == {"DeGrooteFregly2016Muscle"}, kinds
    print(f"{TARGET.relative_to(REPO)}: {ms.getSize()} muscles, {kinds}; OpenSim {osim.GetVersionAndDate()}")


if __name__ == "__main__":
    main()
