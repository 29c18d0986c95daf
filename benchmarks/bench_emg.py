"""EMG on the JA1 sprint (data/c3d-sprinter, JA1_optimized.osim: 80 Millard muscles, 11 mapped EMG
channels): EMG-informed static optimization against plain static optimization per frame, and the
EMG-driven pass against real time. No OpenSim equivalent (CEINMS is a separate tool)."""
from __future__ import annotations

from harness import DATA, Entry

SPRINT = DATA / "c3d-sprinter"
T0, T1, LOWPASS_HZ = 0.352, 0.812, 6.0   # the first right gait cycle
ORDER = 60


def entries(quick: bool = False) -> list[Entry]:
    import biomech as bm
    from biomech.emg.comparison import excitation_targets
    from biomech.emg.driven import emg_driven
    from biomech.inverse.so_frames import prepare_frames
    from biomech.inverse.static_optimization import static_optimization
    from biomech.io.external_loads import read_external_loads
    from biomech.io.storage import read_storage
    from biomech.tools.emg import load_emg

    model = bm.load_model(SPRINT / "JA1_optimized.osim")
    table = read_storage(SPRINT / "JA1Gait35_ik.mot")
    loads = read_external_loads(SPRINT / "JA1Gait35_external_forces.xml")
    pe, emap = load_emg(SPRINT / "JA1Gait35.c3d", SPRINT / "JA1Gait35_emg_map.toml")
    resolved = emap.resolve(model.muscles.names)
    frames = prepare_frames(model, table, loads, None, None, T0, T1, LOWPASS_HZ)
    n = frames.kinematics.time.size

    def tracking(t):
        return excitation_targets(pe.at(t), pe.labels, resolved, model.nm)

    def plain():
        return static_optimization(model, table, loads, reserves=10.0, t0=T0, t1=T1, lowpass=LOWPASS_HZ)

    def informed():
        return static_optimization(model, table, loads, reserves=10.0, t0=T0, t1=T1, lowpass=LOWPASS_HZ,
                                   tracking=tracking, tracking_weight=1.0)

    def driven():
        envelopes = load_emg(SPRINT / "JA1Gait35.c3d", emap)[0].at(frames.kinematics.time)
        return emg_driven(model, frames, envelopes, pe.labels, resolved, tendon="rigid")

    note = (f"JA1 sprint, first right gait cycle {T0}-{T1} s ({n} frames at 250 Hz), residuals and 10 N m "
            "reserves, daqp. ")
    return [
        Entry(name="static optimization: JA1 sprint cycle, rigid tendon", unit="frame", ours=plain, ours_units=n,
              repeats=3, notes=note + "Files already read; ID, geometry and one QP per frame."),
        Entry(name="EMG-informed static optimization: JA1 sprint cycle, rigid tendon", unit="frame", ours=informed,
              ours_units=n, repeats=3,
              notes=note + "The same, with the tracking term w (a - e)^2 on the 16 mapped muscles (w = 1). "
                           "Target: at most 1.5x the plain row per frame."),
        Entry(name="EMG-driven pass: JA1 sprint cycle, rigid tendon", unit="call", ours=driven,
              target_s=T1 - T0, repeats=5,
              notes=f"EMG read from the C3D and processed (band-pass, rectify, 6 Hz envelope), activation "
                    f"dynamics of the 16 mapped muscles, rigid-tendon forces, joint moments; geometry and ID "
                    f"prepared once. Target: faster than real time ({T1 - T0:.2f} s of motion)."),
    ]
