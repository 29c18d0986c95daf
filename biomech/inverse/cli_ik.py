"""``biomech inverse-kinematics``: marker-based IK written as OpenSim's ``_ik.mot``."""
from __future__ import annotations

from pathlib import Path

import numpy as np


def _run(a):
    from biomech.inverse.kinematics import inverse_kinematics  # deferred: a command imports only what it runs (CLI start-up time)
    from biomech.io.ik_setup import read_ik_setup  # deferred: a command imports only what it runs (CLI start-up time)
    from biomech.io.trc import read_trc  # deferred: a command imports only what it runs (CLI start-up time)
    from biomech.tools.load import load_model  # deferred: a command imports only what it runs (CLI start-up time)

    setup = read_ik_setup(a.setup) if a.setup else None
    model_path = a.model or (setup.model_file if setup is not None else None)
    if model_path is None:
        from biomech.errors import DataError  # deferred: a command imports only what it runs (CLI start-up time)
        raise DataError("inverse-kinematics: give --model (or a setup file that names one)")
    markers_path = a.markers or (setup.marker_file if setup is not None else None)
    model = load_model(model_path, muscles=False)
    table = read_trc(markers_path)
    res = inverse_kinematics(model, table, setup, t0=a.t0, t1=a.t1)
    name = Path(markers_path).stem
    mot, errors = res.write(a.out, name)
    print(f"wrote {mot} and {errors}")
    print(f"{res.time.size} frames; marker RMS error median {1e3 * float(np.nanmedian(res.marker_error_rms)):.2f} mm, "
          f"largest marker error {1e3 * float(np.nanmax(res.marker_error_max)):.2f} mm")


def register(subparsers) -> None:
    p = subparsers.add_parser("inverse-kinematics", help="joint angles from markers (OpenSim InverseKinematicsTool)")
    p.add_argument("--model", default=None)
    p.add_argument("--markers", default=None)
    p.add_argument("--setup", default=None, help="OpenSim IK setup XML (marker weights, coordinate tasks)")
    p.add_argument("--t0", type=float, default=None)
    p.add_argument("--t1", type=float, default=None)
    p.add_argument("--out", required=True)
    p.set_defaults(func=_run)
