"""Reference for biomech.io: what OpenSim 4.6 reads from the repository's files, and whether
OpenSim opens the files biomech writes.

Run with the OpenSim environment (never imported by tests or the package):

    /work/osimenv/bin/python tests/reference/make_io_roundtrip.py

Outputs (tests/reference/data/):

* ``io_opensim_reads.npz``: for every .mot/.sto under data/ what ``opensim.Storage`` reads
  (labels, time, inDegrees, name, values at a subset of rows); for every .trc under data/
  and tests/fixtures/io/missing_markers.trc what ``opensim.TimeSeriesTableVec3`` reads
  (marker names, Units, DataRate, time, values at a subset of rows, in the file's units);
  for every ExternalLoads .xml what ``opensim.ExternalLoads`` reads (per force: body, frames,
  identifiers) and the force, point and torque that ``ExternalForce.get*AtTime`` returns
  at a subset of the data file's time stamps once connected to a model; and what
  ``opensim.Storage`` and ``opensim.TimeSeriesTable`` read from ``io_written_by_biomech.mot``.
* ``io_written_by_biomech.mot``: a table written by ``biomech.io.storage.write_storage``
  (called through the project's venv, /work/main/.venv) from seeded random values.

The script asserts that OpenSim reads back the written values exactly (bit for bit), the
labels, the name and the inDegrees flag, and records the result in README.md.
"""
from __future__ import annotations

import json
import subprocess
import tempfile
from pathlib import Path

import numpy as np
import opensim as osim

REPO = Path(__file__).resolve().parents[2]
DATA = REPO / "data"
OUT = Path(__file__).resolve().parent / "data"
FIXTURES = REPO / "tests" / "fixtures" / "io"
VENV_PYTHON = REPO / ".venv" / "bin" / "python"
SEED = 20240620
N_SUBSET = 40  # rows sampled per file (evenly spaced, first and last included)

EXTERNAL_LOADS = {  # xml -> model providing the bodies the forces act on
    "data/gait2392/subject01_walk1_grf.xml": "data/gait2392/subject01_simbody.osim",
    "data/gait10dof18musc/subject01_walk_grf.xml": "data/gait10dof18musc/subject01.osim",
    "data/hamner/External_Loads.xml": "data/hamner/subject02_scaled.osim",
    "data/c3d-sprinter/JA1Gait35_external_forces.xml": "data/gait2392/subject01_simbody.osim",
    "tests/reference/data/DJ1_external_loads.xml":
        "data/opencap-dropjump/LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim",
    "data/opencap-dropjump/DJ1_external_loads.xml":
        "data/opencap-dropjump/LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim",
    "data/opencap-dropjump/DJ2_external_loads.xml":
        "data/opencap-dropjump/LaiArnoldModified2017_poly_withArms_weldHand_scaled.osim",
}


def subset(n: int) -> np.ndarray:
    return np.unique(np.linspace(0, n - 1, min(n, N_SUBSET)).round().astype(int))


def array_str(a: osim.ArrayStr) -> list[str]:
    return [a.get(i) for i in range(a.getSize())]


def array_double(a: osim.ArrayDouble) -> np.ndarray:
    return np.array([a.get(i) for i in range(a.getSize())])


def vec3(v) -> list[float]:
    return [v.get(0), v.get(1), v.get(2)]


def storage_read(path: Path) -> dict:
    s = osim.Storage(str(path))
    labels = array_str(s.getColumnLabels())
    t = osim.ArrayDouble()
    s.getTimeColumn(t)
    time = array_double(t)
    rows = subset(s.getSize())
    values = np.array([array_double(s.getStateVector(int(i)).getData()) for i in rows])
    return {"labels": labels, "time": time, "rows": rows, "values": values,
            "in_degrees": bool(s.isInDegrees()), "name": s.getName()}


def trc_read(path: Path) -> dict:
    table = osim.TimeSeriesTableVec3(str(path))
    flat_table = table.flatten()  # keep a reference: getMatrix() is a view into it
    flat = flat_table.getMatrix().to_numpy()
    rows = subset(table.getNumRows())
    return {"labels": list(table.getColumnLabels()), "time": np.array(table.getIndependentColumn()),
            "rows": rows, "values": flat[rows],
            "units": table.getTableMetaDataAsString("Units"),
            "rate": float(table.getTableMetaDataAsString("DataRate"))}


def external_loads_read(xml: Path, model_path: Path) -> dict:
    loads = osim.ExternalLoads(str(xml), True)
    datafile = Path(loads.getDataFileName())
    datafile = datafile if datafile.is_absolute() else xml.parent / datafile
    storage = osim.Storage(str(datafile))
    model = osim.Model(str(model_path))
    names, meta = [], []
    for i in range(loads.getSize()):
        force = loads.get(i).clone()
        force.setDataSource(storage)
        model.addForce(force)
        names.append(force.getName())
    model.initSystem()
    t = osim.ArrayDouble()
    storage.getTimeColumn(t)
    time = array_double(t)
    rows = subset(time.size)
    f_all, p_all, m_all = [], [], []
    for name in names:
        force = osim.ExternalForce.safeDownCast(model.getForceSet().get(name))
        meta.append({"name": name, "applied_to_body": force.getAppliedToBodyName(),
                     "force_expressed_in_body": force.getForceExpressedInBodyName(),
                     "point_expressed_in_body": force.getPointExpressedInBodyName(),
                     "force_identifier": force.getForceIdentifier(),
                     "point_identifier": force.getPointIdentifier(),
                     "torque_identifier": force.getTorqueIdentifier()})
        f_all.append([vec3(force.getForceAtTime(float(time[i]))) for i in rows])
        p_all.append([vec3(force.getPointAtTime(float(time[i]))) for i in rows])
        m_all.append([vec3(force.getTorqueAtTime(float(time[i]))) for i in rows])
    return {"forces": json.dumps(meta), "datafile": str(datafile.resolve().relative_to(REPO)),
            "time": time, "rows": rows, "force": np.array(f_all), "point": np.array(p_all),
            "torque": np.array(m_all)}


def roundtrip_values() -> tuple[np.ndarray, list[str], np.ndarray]:
    """Seeded values covering the cases a writer can get wrong: many digits, tiny and huge
    magnitudes, negative zero, integers, exact binary fractions, irregular time."""
    rng = np.random.default_rng(SEED)
    n = 30
    time = np.cumsum(rng.uniform(0.001, 0.02, n)) + 0.1
    labels = ["pelvis_tilt", "pelvis_tx", "knee_angle_r", "ground_force_vx", "tiny", "huge",
              "/jointset/hip_r/hip_flexion_r/value"]
    data = np.column_stack([
        rng.uniform(-90, 90, n), rng.normal(size=n), rng.uniform(-120, 0, n),
        rng.normal(scale=800, size=n), rng.normal(scale=1e-13, size=n),
        rng.normal(scale=1e15, size=n), rng.uniform(-1, 1, n) / 3])
    data[0, 3] = -0.0
    data[1, 3] = 2.0 ** -30
    data[2, 3] = 123456789.0
    return time, labels, data


def write_with_biomech(path: Path, time: np.ndarray, labels: list[str], data: np.ndarray,
                       in_degrees: bool, header: dict) -> None:
    with tempfile.TemporaryDirectory() as tmp:
        src = Path(tmp) / "values.npz"
        np.savez(src, time=time, data=data)
        code = (
            "import json, sys, numpy as np\n"
            f"sys.path.insert(0, {str(REPO)!r})\n"
            "from biomech.io.storage import write_storage\n"
            f"v = np.load({str(src)!r})\n"
            f"write_storage({str(path)!r}, v['time'], json.loads({json.dumps(labels)!r}), "
            f"v['data'], name='biomech roundtrip', in_degrees={in_degrees}, "
            f"header=json.loads({json.dumps(header)!r}))\n")
        subprocess.run([str(VENV_PYTHON), "-c", code], check=True)


def check_roundtrip(out: dict) -> list[str]:
    time, labels, data = roundtrip_values()
    header = {"DataType": "double", "comment": "written by biomech.io.storage.write_storage"}
    notes = []
    for in_degrees, path in ((True, OUT / "io_written_by_biomech.mot"),
                             (False, Path(tempfile.mkdtemp()) / "io_written_rad.sto")):
        write_with_biomech(path, time, labels, data, in_degrees, header)
        s = storage_read(path)
        storage = osim.Storage(str(path))  # keep a reference: state vectors are views
        s_values = np.array([array_double(storage.getStateVector(i).getData())
                             for i in range(time.size)])
        assert s["labels"] == ["time"] + labels, s["labels"]
        assert s["name"] == "biomech roundtrip", s["name"]
        assert s["in_degrees"] is in_degrees, (s["in_degrees"], in_degrees)
        assert np.array_equal(s["time"], time), "Storage time differs"
        assert np.array_equal(s_values, data), "Storage values differ"
        tst = osim.TimeSeriesTable(str(path))
        t_values = tst.getMatrix().to_numpy()
        assert list(tst.getColumnLabels()) == labels
        assert np.array_equal(np.array(tst.getIndependentColumn()), time)
        assert np.array_equal(t_values, data), "TimeSeriesTable values differ"
        assert tst.getTableMetaDataAsString("inDegrees") == ("yes" if in_degrees else "no")
        kept = "committed" if path.parent == OUT else "temporary"
        notes.append(f"`{path.name}` ({kept}, inDegrees={'yes' if in_degrees else 'no'}): Storage and "
                     f"TimeSeriesTable read {time.size} rows x {len(labels)} columns bit-identical "
                     f"(`np.array_equal`), labels, name and inDegrees as written: PASSED")
        if in_degrees:
            out.update(roundtrip_time=time, roundtrip_labels=np.array(labels),
                       roundtrip_storage_values=s_values, roundtrip_table_values=t_values,
                       roundtrip_in_degrees=s["in_degrees"], roundtrip_name=s["name"])
    # NaN: write one NaN cell and see who reads it.
    nan_data = data.copy()
    nan_data[3, 1] = np.nan
    path = Path(tempfile.mkdtemp()) / "io_written_nan.sto"
    write_with_biomech(path, time, labels, nan_data, False, {})
    tst = osim.TimeSeriesTable(str(path))
    assert np.array_equal(tst.getMatrix().to_numpy(), nan_data, equal_nan=True)
    notes.append("`io_written_nan.sto` (temporary), one NaN cell (written `NaN`): TimeSeriesTable reads it as NaN, all other "
                 "values bit-identical: PASSED")
    storage = osim.Storage(str(path))
    rows_read = storage.getSize()
    row3 = array_double(storage.getStateVector(3).getData()) if rows_read > 3 else None
    storage_ok = rows_read == time.size and row3 is not None and np.isnan(row3[0])
    notes.append(f"same file, legacy `opensim.Storage` (used by the ID/SO tools): reads "
                 f"{rows_read} of {time.size} rows"
                 + ("" if storage_ok else "; it does not parse NaN (known limitation, so "
                    "write_storage warns when it writes NaN)"))
    out["roundtrip_nan_storage_rows"] = rows_read
    return notes


def append_readme(title: str, body: str) -> None:
    """Replace (or append) this script's own section of tests/reference/data/README.md."""
    readme = OUT / "README.md"
    text = readme.read_text() if readme.exists() else "# Reference data\n"
    start, end = f"<!-- BEGIN {title} -->", f"<!-- END {title} -->"
    block = f"{start}\n## {title}\n\n{body.strip()}\n{end}\n"
    if start in text and end in text:
        pre, post = text.split(start)[0], text.split(end, 1)[1].lstrip("\n")
        text = pre + block + ("\n" + post if post else "")
    else:
        text = text.rstrip("\n") + "\n\n" + block
    readme.write_text(text)


def main() -> None:
    out: dict = {}
    storage_files = sorted(p for p in DATA.rglob("*") if p.suffix.lower() in (".mot", ".sto"))
    out["storage_files"] = np.array([str(p.relative_to(REPO)) for p in storage_files])
    for k, p in enumerate(storage_files):
        for key, value in storage_read(p).items():
            out[f"storage{k}_{key}"] = np.array(value)
    trc_files = sorted(DATA.rglob("*.trc")) + [FIXTURES / "missing_markers.trc"]
    out["trc_files"] = np.array([str(p.relative_to(REPO)) for p in trc_files])
    for k, p in enumerate(trc_files):
        for key, value in trc_read(p).items():
            out[f"trc{k}_{key}"] = np.array(value)
    out["loads_files"] = np.array(list(EXTERNAL_LOADS))
    for k, (xml, model) in enumerate(EXTERNAL_LOADS.items()):
        for key, value in external_loads_read(REPO / xml, REPO / model).items():
            out[f"loads{k}_{key}"] = np.array(value)
    notes = check_roundtrip(out)
    np.savez_compressed(OUT / "io_opensim_reads.npz", **out)
    size_kb = (OUT / "io_opensim_reads.npz").stat().st_size / 1024

    body = f"""
Tool: OpenSim {osim.GetVersionAndDate()} Python bindings. Script:
`tests/reference/make_io_roundtrip.py` (`/work/osimenv/bin/python tests/reference/make_io_roundtrip.py`).
Seed {SEED} (`numpy.random.default_rng`) for the written table; nothing else is random.

`io_opensim_reads.npz` ({size_kb:.0f} kB), what OpenSim reads, for the readers of `biomech.io`:

- `storage_files`: every .mot/.sto under data/ ({len(storage_files)}); per file `storage<k>_labels`
  (with `time`), `_time` (all rows), `_rows` ({N_SUBSET} evenly spaced row indices), `_values`
  (those rows, data columns), `_in_degrees` (`Storage.isInDegrees`: old-style files without a
  `version` key are assumed in degrees), `_name`. `opensim.Storage` trusts the data over a wrong
  `datarows` (hamner grf: header 901, 601 rows read).
- `trc_files`: every .trc under data/ plus `tests/fixtures/io/missing_markers.trc` (empty cells for
  missing markers, Units cm, trailing tab); per file `trc<k>_labels`, `_time`, `_rows`, `_values`
  (rows, 3 x markers flattened X, Y, Z, in the file's units: the adapter does not convert),
  `_units`, `_rate`. Empty cells read as NaN.
- `loads_files`: the ExternalLoads xml files of data/ and tests/reference/data/DJ1_external_loads.xml;
  per file `loads<k>_forces` (JSON: name, applied_to_body, force/point_expressed_in_body,
  force/point/torque_identifier), `_datafile`, `_time`, `_rows`, `_force`, `_point`, `_torque`
  (n_forces, rows, 3): `ExternalForce.getForceAtTime` / `getPointAtTime` / `getTorqueAtTime`
  after `setDataSource(Storage(datafile))`, `model.addForce`, `initSystem` (models: gait2392
  subject01_simbody for gait2392 and c3d-sprinter, gait10dof18musc subject01, hamner subject02_scaled,
  LaiArnold for DJ1). OpenSim evaluates its spline of the data at the sample times.

Round trip (`biomech.io.storage.write_storage` -> OpenSim), seeded values with many digits,
magnitudes 1e-13 to 1e15, -0.0, 2^-30, an integer, irregular time; 7 columns including an
OpenSim 4 state path label:

{chr(10).join('- ' + n for n in notes)}

`roundtrip_*` arrays hold what OpenSim read from `io_written_by_biomech.mot` (committed).
"""
    append_readme("File I/O (make_io_roundtrip.py)", body)
    print("\n".join(notes))
    print(f"wrote {OUT / 'io_opensim_reads.npz'} ({size_kb:.0f} kB)")


if __name__ == "__main__":
    main()
