"""``biomech inverse-kinematics``: marker-based IK written as OpenSim's ``_ik.mot``."""
from __future__ import annotations

from pathlib import Path

from biomech.errors import DataError


def _run(a):
    import numpy as np  # paid when the command runs

    from biomech.io.ik_setup import read_ik_setup  # paid when the command runs
    from biomech.tools.inverse_kinematics import inverse_kinematics  # paid when the command runs
    from biomech.tools.load import load_model  # paid when the command runs

    setup = read_ik_setup(a.setup) if a.setup else None
    model_path = a.model or (setup.model_file if setup is not None else None)
    if model_path is None:
        raise DataError("inverse-kinematics: give --model (or a setup file that names one)")
    markers_path = a.markers or (setup.marker_file if setup is not None else None)
    model = load_model(model_path, muscles=False)
    res = inverse_kinematics(model, markers_path, setup, t0=a.t0, t1=a.t1)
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
