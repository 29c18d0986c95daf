"""The EMG tool: a trial's EMG read, processed, mapped onto the model, compared with each
formulation's activations, used to inform static optimization and to drive the muscles.

:func:`emg_analysis` takes paths or objects and writes, into ``out_dir``:

- ``<name>_emg_envelopes.sto``: the normalised envelopes at the analysis frames (time, one column
  per channel), ``<name>_emg_onoff.sto`` (1 on, 0 off, per channel) and ``<name>_emg_map.json``
  (channel -> the model muscles it stands for);
- ``<name>_emg_comparison.csv``: per formulation and mapped muscle the correlation, RMS difference
  and on/off timing agreement (:mod:`biomech.emg.comparison`) over the frames the formulation did
  not flag (their number in the last column);
- with ``informed=True``, per formulation the EMG-informed solution's comparison rows
  (formulation ``<tendon>+emg``) and its activations ``<name>_<tendon>_emg_informed_activation.sto``;
- with ``driven=True``, ``<name>_emg_driven_moments.sto`` (EMG-driven and inverse-dynamics moments
  on the coordinates the mapped muscles span) and ``<name>_emg_driven.json`` (gains, calibration
  window, RMS and share of the ID moment explained per coordinate).
"""
from __future__ import annotations

import json
from dataclasses import dataclass, field, replace
from pathlib import Path

import numpy as np

from biomech.emg.comparison import CSV_HEADER, compare_emg, excitation_targets
from biomech.emg.driven import calibrate_gains, emg_driven
from biomech.emg.processing import EMGProcessing, onsets, process_emg
from biomech.errors import DataError
from biomech.inverse.so_frames import prepare_frames
from biomech.inverse.static_optimization import static_optimization
from biomech.io.emg import EMGMap, read_emg, read_emg_map
from biomech.io.storage import write_storage
from biomech.tools import inputs

__all__ = ["EMGAnalysis", "emg_analysis", "load_emg"]

FORMULATIONS = ("rigid", "fully-activated", "compliant")


@dataclass
class EMGAnalysis:
    """What :func:`emg_analysis` computed: ``processed`` (ProcessedEMG), ``emg_map`` (EMGMap),
    ``time`` (n,) analysis frames, ``envelopes`` (n, n_channels) there, ``solutions``
    (formulation -> StaticOptimizationResult), ``comparisons`` (label -> EMGComparison),
    ``driven`` (EMGDrivenResult or None), ``paths`` (what was written)."""

    processed: object
    emg_map: EMGMap
    time: np.ndarray
    envelopes: np.ndarray
    solutions: dict = field(default_factory=dict)
    comparisons: dict = field(default_factory=dict)
    driven: object = None
    calibration: dict = field(default_factory=dict)
    paths: list = field(default_factory=list)

    def summary(self) -> dict:
        """Plain JSON values: per formulation the mean and per-muscle agreement, and the EMG-driven
        agreement per coordinate (what ``biomech analyze`` puts in summary.json)."""
        out = {"channels": list(self.processed.labels), "normalize": self.processed.settings.normalize,
               "formulations": {}}
        for label, c in self.comparisons.items():
            out["formulations"][label] = {
                "mean_correlation": c.mean("correlation"), "mean_rms": c.mean("rms"),
                "mean_timing_agreement": c.mean("timing_agreement"),
                "muscles": [dict(channel=r.channel, muscle=r.muscle, correlation=r.correlation, rms=r.rms,
                                 timing_agreement=r.timing_agreement, frames=r.n_frames) for r in c.rows]}
        if self.driven is not None:
            out["driven"] = {"tendon": self.driven.tendon, "gains": self.driven.gains,
                             "calibration_window": self.calibration.get("window"),
                             "coordinates": [dict(coordinate=a.coordinate, rms_Nm=a.rms, explained=a.explained,
                                                  peak_id_Nm=a.peak_id) for a in self.driven.agreement()]}
        return out


def load_emg(emg, emg_map, processing: EMGProcessing | dict | None = None):
    """(ProcessedEMG, EMGMap) from an EMG file (or EMGRecording) and a map file (or EMGMap):
    only the mapped channels, the map's time convention and offset, the map's [processing]
    overridden by ``processing``."""
    emap = read_emg_map(emg_map) if isinstance(emg_map, (str, Path)) else emg_map
    rec = read_emg(emg, list(emap.channels), start_at_zero=emap.start_at_zero) \
        if isinstance(emg, (str, Path)) else emg.select(list(emap.channels))
    if emap.time_offset:
        rec = replace(rec, time=rec.time + emap.time_offset)
    settings = dict(emap.processing)
    if isinstance(processing, EMGProcessing):
        settings = processing.__dict__
    elif processing:
        settings.update(processing)
    unknown = set(settings) - set(EMGProcessing.__dataclass_fields__)
    if unknown:
        raise DataError(f"{emap.source}: unknown EMG processing setting(s) {', '.join(sorted(unknown))} "
                        f"(expected {', '.join(EMGProcessing.__dataclass_fields__)})")
    if isinstance(settings.get("band"), list):
        settings["band"] = tuple(settings["band"])
    return process_emg(rec, EMGProcessing(**settings)), emap


def _solve(model, formulation, coordinates, loads, common, tracking=None, weight=1.0):
    return static_optimization(model, coordinates, loads, **common, tendon=formulation, tracking=tracking,
                               tracking_weight=weight)


def emg_analysis(model, coordinates, external_loads, emg, emg_map, out_dir, name: str, *, t0=None, t1=None,
                 lowpass=6.0, actuators=None, reserves: float | None = None,
                 formulations=("rigid", "compliant"), processing=None, informed: bool = False,
                 informed_weight: float = 1.0, driven: bool = True, driven_tendon: str = "rigid",
                 calibration_window=None, solutions: dict | None = None) -> EMGAnalysis:
    """EMG of a trial against the model (module docstring). ``model`` is a Model; the trial's
    coordinates and loads are paths or tables. ``calibration_window`` (t0, t1): fit the
    EMG-driven gains there (a different window or cycle than [t0, t1], as CEINMS calibrates on
    other trials); None runs with unit gains. ``solutions``: formulation -> StaticOptimizationResult
    already solved on this trial (as ``biomech analyze`` has them): compared instead of solving
    ``formulations`` again."""
    unknown = [f for f in formulations if f not in FORMULATIONS]
    if unknown:
        raise DataError(f"unknown formulation(s) {', '.join(unknown)} (expected {', '.join(FORMULATIONS)})")
    pe, emap = load_emg(emg, emg_map, processing)
    resolved = emap.resolve(model.muscles.names)
    table = inputs.table(coordinates)
    loads = inputs.external_loads(external_loads)
    out = Path(out_dir)
    out.mkdir(parents=True, exist_ok=True)
    common = dict(actuators=inputs.actuators(actuators, model), reserves=reserves, t0=t0, t1=t1, lowpass=lowpass)
    result = EMGAnalysis(pe, emap, np.zeros(0), np.zeros((0, len(pe.labels))))
    s = pe.settings
    solved = dict(solutions) if solutions is not None else {}
    for f in (solved if solutions is not None else formulations):
        so = solved[f] if f in solved else _solve(model, f, table, loads, common)
        result.solutions[f] = so
        if not result.time.size:
            result.time = so.time
            result.envelopes = pe.at(so.time)
        result.comparisons[f] = compare_emg(f, so.time, result.envelopes, pe.labels, resolved, so.activation,
                                            model.muscles.names, threshold=s.onset_threshold,
                                            min_duration=s.onset_min_duration, valid=~so.flagged)
        if informed:
            def tracking(t):
                return excitation_targets(pe.at(t), pe.labels, resolved, model.nm)
            inf = _solve(model, f, table, loads, common, tracking, informed_weight)
            result.solutions[f + "+emg"] = inf
            result.comparisons[f + "+emg"] = compare_emg(
                f + "+emg", inf.time, result.envelopes, pe.labels, resolved, inf.activation, model.muscles.names,
                threshold=s.onset_threshold, min_duration=s.onset_min_duration, valid=~inf.flagged)
            p = out / f"{name}_{f}_emg_informed_activation.sto"
            write_storage(p, inf.time, list(model.muscles.names), inf.activation, name="EMG-informed activation")
            result.paths.append(p)
    if driven:
        result.driven, result.calibration = _driven(model, table, loads, pe, resolved, t0, t1, lowpass,
                                                    driven_tendon, calibration_window)
    result.paths += _write(result, model, resolved, out, name)
    return result


def _driven(model, table, loads, pe, resolved, t0, t1, lowpass, tendon, window):
    gains, info = None, {"window": None}
    if window is not None:
        c0, c1 = (float(x) for x in window)
        cal = prepare_frames(model, table, loads, None, None, c0, c1, lowpass)
        gains = calibrate_gains(model, cal, pe.at(cal.kinematics.time), pe.labels, resolved, tendon=tendon)
        info = {"window": [c0, c1]}
    frames = prepare_frames(model, table, loads, None, None, t0, t1, lowpass)
    res = emg_driven(model, frames, pe.at(frames.kinematics.time), pe.labels, resolved, gains=gains, tendon=tendon)
    return res, info


def _write(result: EMGAnalysis, model, resolved, out: Path, name: str) -> list:
    pe, t = result.processed, result.time
    paths = []
    p = out / f"{name}_emg_envelopes.sto"
    write_storage(p, t, pe.labels, result.envelopes, name="EMG envelopes",
                  header={"normalization": pe.settings.normalize,
                          "electromechanical_delay": repr(pe.settings.electromechanical_delay)})
    paths.append(p)
    on = onsets(result.envelopes, t, pe.settings.onset_threshold, pe.settings.onset_min_duration)
    p = out / f"{name}_emg_onoff.sto"
    write_storage(p, t, pe.labels, on.astype(float), name="EMG on/off")
    paths.append(p)
    p = out / f"{name}_emg_map.json"
    p.write_text(json.dumps({ch: [model.muscles.names[i] for i in idx] for ch, idx in resolved.items()}, indent=1))
    paths.append(p)
    p = out / f"{name}_emg_comparison.csv"
    lines = [CSV_HEADER] + [line for cmp in result.comparisons.values() for line in cmp.csv_lines(header=False)]
    p.write_text("\n".join(lines) + "\n")
    paths.append(p)
    d = result.driven
    if d is not None:
        cols = [d.coord_names.index(c) for c in d.spanned]
        labels = [f"{c}_emg" for c in d.spanned] + [f"{c}_id" for c in d.spanned]
        p = out / f"{name}_emg_driven_moments.sto"
        write_storage(p, d.time, labels, np.hstack([d.moments[:, cols], d.id_moments[:, cols]]),
                      name="EMG-driven moments", header={"tendon": d.tendon})
        paths.append(p)
        p = out / f"{name}_emg_driven.json"
        p.write_text(json.dumps({
            "tendon": d.tendon, "gains": d.gains, "calibration_window": result.calibration.get("window"),
            "coordinates": [{"coordinate": a.coordinate, "rms_Nm": a.rms, "explained": a.explained,
                             "peak_id_Nm": a.peak_id} for a in d.agreement()]}, indent=1))
        paths.append(p)
    return paths
