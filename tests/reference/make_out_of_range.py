"""What OpenSim 4.6 evaluates outside a function's knots or a coordinate's range.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimvenv/bin/python tests/reference/make_out_of_range.py

Writes ``tests/reference/data/out_of_range.npz``:

* ``SimmSpline``, ``NaturalCubicSpline``, ``PiecewiseLinearFunction`` on random knots (seed
  ``SEED``), value and first and second derivatives (``calcValue``, ``calcDerivative``) at
  abscissae from one knot span below the first knot to one above the last, the knots included;
* for ``gait10dof`` (data/gait10dof18musc/gait10dof18musc.osim) and ``gait2392``
  (data/gait2392/subject01_simbody.osim): poses with the right knee, hip and ankle beyond their
  ranges (``Coordinate.setValue(..., enforceConstraints=False)``, no clamping), every muscle's
  length (``getLength``) and its moment arm about each of those coordinates
  (``computeMomentArm``): this covers the knee's SimmSpline joint functions, the MovingPathPoints
  (OpenSim clamps their coordinate to its range for the location) and the ConditionalPathPoints.
"""
from __future__ import annotations

import tempfile
from pathlib import Path

import numpy as np
import opensim as osim
from make_kinematics import DATA, OUT, append_readme, opensim_version

SEED = 20261223
N_KNOTS = 9
N_QUERY = 61
MODELS = {"gait10dof": DATA / "gait10dof18musc" / "gait10dof18musc.osim",
          "gait2392": DATA / "gait2392" / "subject01_simbody.osim"}
COORDS = ("hip_flexion_r", "knee_angle_r", "ankle_angle_r")
#: poses (hip, knee, ankle) [rad]; ranges: hip [-2.09, 2.09] (gait10dof) / [-0.52, 2.09] (gait2392),
#: knee [-2.09, 0.17], ankle [-1.57, 1.57] / [-0.70, 0.52]
POSES = np.array([[0.3, 0.6, 0.1], [0.3, 1.2, 0.1], [0.3, -2.5, 0.1], [0.3, -3.0, 0.1],
                  [2.4, -0.5, 0.1], [-0.9, -0.5, 0.1], [0.3, -0.5, 1.0], [0.3, -0.5, -1.8],
                  [2.5, 0.8, -1.0]])


def _filled(f, x, y):
    for xi, yi in zip(x, y):
        f.addPoint(float(xi), float(yi))
    return f


def functions(out: dict) -> None:
    rng = np.random.default_rng(SEED)
    x = np.cumsum(rng.uniform(0.2, 1.0, N_KNOTS)) - 2.0
    y = rng.normal(0.0, 1.0, N_KNOTS)
    span = x[-1] - x[0]
    xq = np.unique(np.concatenate([np.linspace(x[0] - 0.3 * span, x[-1] + 0.3 * span, N_QUERY), x]))
    out["knots_x"], out["knots_y"], out["query"] = x, y, xq
    def natural(x, y):  # not wrapped in Python: read from XML as a model file would have it
        text = " ".join(repr(float(v)) for v in x), " ".join(repr(float(v)) for v in y)
        with tempfile.TemporaryDirectory() as tmp:
            path = Path(tmp) / "f.xml"
            path.write_text('<?xml version="1.0" encoding="UTF-8" ?>\n<OpenSimDocument Version="40000">'
                            f'<NaturalCubicSpline name="f"><x>{text[0]}</x><y>{text[1]}</y></NaturalCubicSpline>'
                            "</OpenSimDocument>\n")
            f = osim.Function.safeDownCast(osim.OpenSimObject.makeObjectFromFile(str(path)))
        out["NaturalCubicSpline_class"] = f.getConcreteClassName()  # OpenSim 4.6: SimmSpline (an alias)
        return f

    makers = {"SimmSpline": lambda: _filled(osim.SimmSpline(), x, y), "NaturalCubicSpline": lambda: natural(x, y),
              "PiecewiseLinearFunction": lambda: _filled(osim.PiecewiseLinearFunction(), x, y)}
    for name, make in makers.items():
        f = make()
        vals = np.empty((xq.size, 3))
        for i, xi in enumerate(xq):
            v = osim.Vector(1, float(xi))
            vals[i, 0] = f.calcValue(v)
            vals[i, 1] = f.calcDerivative(osim.StdVectorInt([0]), v)
            vals[i, 2] = f.calcDerivative(osim.StdVectorInt([0, 0]), v) if name != "PiecewiseLinearFunction" \
                else np.nan
        out[name] = vals


def paths(out: dict, case: str) -> None:
    model = osim.Model(str(MODELS[case]))
    state = model.initSystem()
    cs = model.getCoordinateSet()
    muscles = model.getMuscles()
    nm = muscles.getSize()
    lengths = np.empty((len(POSES), nm))
    arms = np.empty((len(POSES), nm, len(COORDS)))
    for k, pose in enumerate(POSES):
        for name, value in zip(COORDS, pose):
            cs.get(name).setValue(state, float(value), False)
        model.realizePosition(state)
        for m in range(nm):
            mus = muscles.get(m)
            lengths[k, m] = mus.getLength(state)
            for c, name in enumerate(COORDS):
                arms[k, m, c] = mus.getGeometryPath().computeMomentArm(state, cs.get(name))
    ranges = np.array([[cs.get(n).getRangeMin(), cs.get(n).getRangeMax()] for n in COORDS])
    out[f"{case}_muscles"] = np.array([muscles.get(m).getName() for m in range(nm)])
    out[f"{case}_lengths"], out[f"{case}_moment_arms"], out[f"{case}_ranges"] = lengths, arms, ranges


def main() -> None:
    out = dict(poses=POSES, coords=np.array(COORDS), seed=SEED)
    functions(out)
    for case in MODELS:
        paths(out, case)
    np.savez_compressed(OUT / "out_of_range.npz", **out)
    append_readme("Functions and paths outside their ranges (make_out_of_range.py)", f"""
Tool: OpenSim {opensim_version()} (Python bindings). Script: `tests/reference/make_out_of_range.py`
(`/work/osimvenv/bin/python tests/reference/make_out_of_range.py`). Seed {SEED} (`numpy.random.default_rng`).

`out_of_range.npz`: `SimmSpline`, `NaturalCubicSpline`, `PiecewiseLinearFunction` on {N_KNOTS} random knots
(`knots_x`, `knots_y`), (value, d1, d2) at `query` (`NaturalCubicSpline` read from XML: OpenSim 4.6 makes it a `SimmSpline`, `NaturalCubicSpline_class`) (30 % of the knot span beyond each end, knots included;
d2 NaN for the piecewise linear function); for `gait10dof` (data/gait10dof18musc/gait10dof18musc.osim) and
`gait2392` (data/gait2392/subject01_simbody.osim), at the {len(POSES)} `poses` of (`coords`) beyond their ranges
(`<case>_ranges`), set with `Coordinate.setValue(state, v, false)` on the default pose: every muscle's
`getLength` (`<case>_lengths`) and `GeometryPath.computeMomentArm` about each coordinate (`<case>_moment_arms`).
""")


if __name__ == "__main__":
    main()
