"""Inverse dynamics of the gait2392 walking trial (0.5-2.0 s, 6 Hz low-pass, quintic splines,
ground reaction forces) against OpenSim's InverseDynamicsTool with the same settings (as in
tests/reference/make_inverse_dynamics.py)."""
from __future__ import annotations

import tempfile
from pathlib import Path

from common import GAIT2392, WALK_GRF, WALK_IK, our_model
from harness import Entry, max_abs, opensim

T0, T1, LOWPASS_HZ = 0.5, 2.0, 6.0
OUT_NAME = "id.sto"
_KEEP_ALIVE: list = []

ORDER = 30  # position in the results table (run.py sorts modules by ORDER)


def entries(quick: bool = False) -> list[Entry]:
    import biomech as bm
    from biomech.io.storage import read_storage

    osim = opensim()
    tmp = tempfile.TemporaryDirectory(prefix="biomech-bench-id-")
    out = Path(tmp.name)
    model_path, coords, loads = str(GAIT2392), str(WALK_IK), str(WALK_GRF)
    model = our_model()
    last = {}
    # every call, on both sides, writes a new file: rewriting an existing one costs a disk
    # flush on ext4 (its truncate heuristic), which would time the file system, not the tools
    serial = iter(range(10 ** 9))

    def ours_preloaded():
        res = bm.inverse_dynamics(model, coords, loads, t0=T0, t1=T1, lowpass=LOWPASS_HZ)
        res.write(out, f"ours_{next(serial)}")
        last["ours"] = res
        return res

    def ours_with_load():
        res = bm.inverse_dynamics(bm.load_model(model_path), coords, loads, t0=T0, t1=T1, lowpass=LOWPASS_HZ)
        res.write(out, f"ours_{next(serial)}")
        return res

    theirs_preloaded = theirs_with_load = check = None
    if osim is not None:
        osim_model = osim.Model(model_path)

        def run_tool(preloaded: bool) -> None:
            # a fresh tool per run: the tool pads and filters its coordinate Storage in place
            tool = osim.InverseDynamicsTool()
            tool.setName("bench")
            if preloaded:
                tool.setModel(osim_model)
            else:
                tool.setModelFileName(model_path)
            tool.setCoordinatesFileName(coords)
            tool.setExternalLoadsFileName(loads)
            tool.setLowpassCutoffFrequency(LOWPASS_HZ)
            tool.setStartTime(T0)
            tool.setEndTime(T1)
            excluded = osim.ArrayStr()
            excluded.append("Muscles")
            tool.setExcludedForces(excluded)
            tool.setResultsDir(str(out))
            name = f"{next(serial)}_{OUT_NAME}"
            tool.setOutputGenForceFileName(name)
            if not tool.run():
                raise RuntimeError("InverseDynamicsTool.run() returned false")
            return out / name

        def theirs_preloaded():
            run_tool(True)

        def theirs_with_load():
            run_tool(False)

        def check():
            res = ours_preloaded()
            table = read_storage(run_tool(True))
            cols = [table.labels.index(lab) for lab in res.labels]
            return (f"{res.tau.shape[0]} frames × {res.tau.shape[1]} generalized forces, largest difference to the "
                    f"tool's output {max_abs(res.tau, table.data[:, cols]):.1e} (N·m, N)")

    common = ("Settings: time range 0.5–2.0 s (91 frames), coordinates low-pass 6 Hz, quintic splines, "
              "`subject01_walk1_grf.xml`, muscles excluded. Ours: `biomech.inverse_dynamics(model, ik_path, "
              "grf_xml_path, t0=0.5, t1=2.0, lowpass=6.0)` (reads the two files, pads and filters, splines, "
              "samples the loads, RNEA per frame, residuals) and `InverseDynamicsResult.write` of the .sto, since "
              "the tool writes one too. OpenSim: a fresh `InverseDynamicsTool` with the same settings, `run()` "
              "(writes `id.sto` to a temporary folder). Each call on either side writes a new file (rewriting one "
              "costs an ext4 flush that would time the file system, not the tools).")
    preloaded = Entry(
        name="inverse dynamics: walking trial, 91 frames, model in memory", unit="call",
        ours=ours_preloaded, opensim=theirs_preloaded, check=check, target_ratio=30.0,
        notes=common + " Model already loaded on both sides: ours passes the `Model`; OpenSim `tool.setModel(model)` "
                       "(run() still calls `initSystem()` on it, since it adds the external loads to the model). "
                       "**The ≥ 30× target is judged on this row.**")
    with_load = Entry(
        name="inverse dynamics: walking trial, 91 frames, including model load", unit="call",
        ours=ours_with_load, opensim=theirs_with_load,
        notes=common + " Including loading the model from the .osim file: ours `biomech.load_model` inside the "
                       "call; OpenSim `tool.setModelFileName(path)`, so run() loads it (its default).")
    _KEEP_ALIVE.append(tmp)  # the folder lives until the interpreter exits
    return [preloaded, with_load]
