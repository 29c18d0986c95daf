"""The forward state vector: one documented layout, its OpenSim names, and initial states.

Layout of ``x`` (``n = 2 nz + ns + nm``)::

    x = [ z (nz)  free coordinates      rad or m        (the model's coordinates that are
                                                          neither locked nor coupler-dependent)
          w (nz)  their speeds          rad/s or m/s
          s (ns)  tendon-force states   (normalized)     one per muscle with a non-rigid tendon:
                                                          F_T / F0 ('compliant') or the
                                                          fully-activated tendon force / F0;
                                                          damped Millard (compliant): the
                                                          tendon length, k_iso (l_T / l_s - 1)
          a (nm)  activations           (0..1)           every muscle, model order ]

OpenSim names the same quantities ``/jointset/<joint>/<coord>/value`` and ``/speed``,
``/forceset/<muscle>/activation`` and, for its fiber-length muscles (Thelen, Millard),
``/forceset/<muscle>/fiber_length``; DeGroote's tendon state is
``/forceset/<muscle>/normalized_tendon_force``. :func:`state_labels` gives these names;
initial states are read back from them (fiber lengths converted to tendon forces through the
muscle's tendon curve) by :func:`initial_state_from_table`.
"""
from __future__ import annotations

import warnings
from dataclasses import dataclass

import numpy as np

from biomech.errors import DataError


@dataclass(frozen=True)
class StateLayout:
    """Sizes (``nz``, ``ns``, ``nm``, ``n``) and slices (``z``, ``w``, ``s``, ``a``) of the state
    vector (see the module docstring)."""

    coord_names: tuple  # free coordinates
    muscle_names: tuple
    stateful: np.ndarray  # (ns,) muscle index of each tendon state
    tendon_formulation: tuple  # (ns,) 'compliant' | 'fully-activated'

    def __post_init__(self):
        nz, ns, nm = len(self.coord_names), int(np.asarray(self.stateful).size), len(self.muscle_names)
        for key, value in dict(nz=nz, ns=ns, nm=nm, n=2 * nz + ns + nm, z=slice(0, nz), w=slice(nz, 2 * nz),
                               s=slice(2 * nz, 2 * nz + ns), a=slice(2 * nz + ns, 2 * nz + ns + nm)).items():
            object.__setattr__(self, key, value)

    def split(self, x: np.ndarray):
        """(z, w, s, a) views of x (..., n)."""
        return x[..., self.z], x[..., self.w], x[..., self.s], x[..., self.a]

    def pack(self, z, w, s, a) -> np.ndarray:
        return np.concatenate([np.atleast_1d(z), np.atleast_1d(w), np.atleast_1d(s), np.atleast_1d(a)], axis=-1)


def coordinate_state_labels(model) -> tuple[list[str], list[str]]:
    """OpenSim 4 state names of every coordinate's value and speed (model order)."""
    values = [f"/jointset/{j}/{c}/value" for c, j in zip(model.coord_names, model.coord_joint)]
    speeds = [f"/jointset/{j}/{c}/speed" for c, j in zip(model.coord_names, model.coord_joint)]
    return values, speeds


def tendon_state_name(muscle_class: str) -> str:
    """OpenSim's name of a muscle class's tendon/fiber state."""
    return "normalized_tendon_force" if muscle_class == "DeGrooteFregly2016Muscle" else "fiber_length"


def state_labels(model, muscle_classes) -> list[str]:
    """Column labels of a states file: every coordinate's value and speed, then per muscle
    its activation and its tendon state (fiber length or normalized tendon force by class)."""
    values, speeds = coordinate_state_labels(model)
    labels = []
    for v, s in zip(values, speeds):
        labels += [v, s]
    names = model.muscles.names if model.muscles is not None else ()
    for m, cls in zip(names, muscle_classes):
        labels += [f"/forceset/{m}/activation", f"/forceset/{m}/{tendon_state_name(str(cls))}"]
    return labels


def _lookup(table, *labels):
    for lab in labels:
        if lab in table.labels:
            return table.labels.index(lab)
    return None


def row_at(table, t0: float) -> int:
    """OpenSim ForwardTool: the last row at or before t0 (no interpolation); the first row if
    t0 precedes the file."""
    k = int(np.searchsorted(table.time, t0 + 1e-12, side="right")) - 1
    return max(k, 0)


def initial_values_from_table(model, table, t0: float):
    """Coordinates (nq,), speeds (nq,), activations (nm,) and per-muscle tendon quantities
    from one row of a states table (NaN where the file has no column): returns
    ``(q, v, activation, fiber_length, normalized_tendon_force)``."""
    k = row_at(table, t0)
    row = table.data[k]
    where = getattr(table, "path", None) or "the states file"
    values, speeds = coordinate_state_labels(model)
    q = np.full(model.nq, np.nan)
    v = np.full(model.nq, np.nan)
    for c, name in enumerate(model.coord_names):
        i = _lookup(table, values[c], name)
        if i is not None:
            q[c] = row[i]
            if table.in_degrees and model.coord_motion[c] == "rotational":
                q[c] = np.deg2rad(q[c])
        j = _lookup(table, speeds[c], f"{name}_u", f"{name}_speed")
        if j is not None:
            v[c] = row[j]
            if table.in_degrees and model.coord_motion[c] == "rotational":
                v[c] = np.deg2rad(v[c])
    missing = [n for n, x in zip(model.coord_names, q) if not np.isfinite(x)]
    if missing:
        warnings.warn(f"{where}: no value for coordinate(s) {', '.join(missing)}; using the model's defaults",
                      stacklevel=3)
        q = np.where(np.isfinite(q), q, model.coord_default)
    v = model.cmap.rates_from_opensim_speeds(q, np.where(np.isfinite(v), v, 0.0))  # OpenSim's u -> dq/dt
    nm = model.nm
    act = np.full(nm, np.nan)
    lm = np.full(nm, np.nan)
    ft = np.full(nm, np.nan)
    names = model.muscles.names if model.muscles is not None else ()
    for m, name in enumerate(names):
        i = _lookup(table, f"/forceset/{name}/activation", f"{name}.activation", f"{name}/activation")
        if i is not None:
            act[m] = row[i]
        i = _lookup(table, f"/forceset/{name}/fiber_length", f"{name}.fiber_length", f"{name}/fiber_length")
        if i is not None:
            lm[m] = row[i]
        i = _lookup(table, f"/forceset/{name}/normalized_tendon_force", f"{name}/normalized_tendon_force",
                    f"/forceset/{name}/fully_activated_tendon_force")  # the state biomech writes for that tendon
        if i is not None:
            ft[m] = row[i]
    if not np.all(np.isfinite(q)):
        raise DataError(f"{where}: non-finite coordinate values at t = {table.time[k]} s")
    return model.apply_couplers(q), v, act, lm, ft
