"""``biomech batch`` stopped by SIGTERM or SIGINT mid-run (issue #19): a message and exit code
128 + signal instead of a traceback, no worker left running (checked by PID), no partial file
under a final name, and a rerun that finishes the rest and skips what is done."""
from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest

from biomech.io.storage import read_storage
from conftest import DATA, ROOT

OSIM = DATA / "gait2392/subject01_simbody.osim"
WALK = DATA / "gait2392/subject01_walk1_ik.mot"
GRF = DATA / "gait2392/subject01_walk1_grf.xml"
N_TRIALS = 5


def _manifest(tmp_path: Path) -> Path:
    lines = ['name = "kill"', "[defaults]", f'model = "{OSIM}"', f'coordinates = "{WALK}"',
             f'external_loads = "{GRF}"', 'tendon = ["rigid"]', "reserves = 100.0", "muscle_analysis = false"]
    for k in range(N_TRIALS):
        t0 = 0.6 + 0.1 * k
        lines += ["[[trial]]", f'name = "t{k}"', f"time_window = [{t0:.2f}, {t0 + 0.15:.2f}]"]
    p = tmp_path / "kill.toml"
    p.write_text("\n".join(lines) + "\n")
    return p


def _children(pid: int) -> set[int]:
    """Every live descendant of ``pid`` (from /proc)."""
    parents = {}
    for d in Path("/proc").iterdir():
        if d.name.isdigit():
            try:
                stat = (d / "stat").read_text()
            except OSError:
                continue
            parents[int(d.name)] = int(stat.rsplit(")", 1)[1].split()[1])
    out, todo = set(), [pid]
    while todo:
        p = todo.pop()
        kids = {c for c, pp in parents.items() if pp == p}
        out |= kids
        todo += list(kids)
    return out


def _alive(pid: int) -> bool:
    try:
        stat = Path(f"/proc/{pid}/stat").read_text()
    except OSError:
        return False
    return stat.rsplit(")", 1)[1].split()[0] != "Z"


def _batch(manifest, out, *extra):
    return [sys.executable, "-m", "biomech.cli", "batch", str(manifest), "--out", str(out), "--workers", "2",
            "--quiet", "--no-report", *extra]


def _done(out: Path) -> list[str]:
    return sorted(p.parent.name for p in out.glob("t*/summary.json"))


def _check_no_partial_file(out: Path) -> None:
    """Every file under a final name is complete: .sto files parse to their declared rows,
    JSON files parse; only hidden temporaries or staging folders may be incomplete."""
    for p in out.rglob("*"):
        if not p.is_file() or any(part.startswith(".") for part in p.relative_to(out).parts):
            continue
        if p.suffix == ".sto":
            t = read_storage(p)
            assert t.data.shape[0] == int(t.header.get("nRows", t.data.shape[0])), p
        elif p.suffix == ".json":
            json.loads(p.read_text())


@pytest.mark.parametrize("signum", [signal.SIGTERM, signal.SIGINT])
def test_batch_stopped_mid_run_leaves_no_worker_and_resumes(tmp_path, signum):
    manifest = _manifest(tmp_path)
    out = tmp_path / "res"
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    proc = subprocess.Popen(_batch(manifest, out), stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True,
                            env=env, start_new_session=True)
    workers: set[int] = set()
    deadline = time.monotonic() + 240
    try:
        while time.monotonic() < deadline and proc.poll() is None:
            workers |= _children(proc.pid)
            if _done(out) and len(_done(out)) < N_TRIALS and len(workers) >= 2:
                break
            time.sleep(0.1)
        assert proc.poll() is None, f"the batch finished before it could be stopped: {proc.communicate()}"
        assert 1 <= len(_done(out)) < N_TRIALS
        workers |= _children(proc.pid)
        if signum == signal.SIGINT:  # Ctrl-C reaches the whole foreground process group
            os.killpg(proc.pid, signal.SIGINT)
        else:
            proc.send_signal(signum)
        stdout, stderr = proc.communicate(timeout=60)
    finally:
        if proc.poll() is None:
            os.killpg(proc.pid, signal.SIGKILL)
    assert proc.returncode == 128 + signum, (proc.returncode, stderr)
    assert "Traceback" not in stderr, stderr
    name = signal.Signals(signum).name
    assert f"biomech batch: interrupted: stopped by {name}" in stderr and "Rerun the same command" in stderr
    time.sleep(0.5)
    assert workers and not [p for p in workers if _alive(p)], "workers left running"
    _check_no_partial_file(out)
    done = _done(out)

    rerun = subprocess.run(_batch(manifest, out), capture_output=True, text=True, env=env, timeout=400)
    assert rerun.returncode == 0, rerun.stderr
    records = {r["name"]: r["status"] for r in json.loads((out / "session_summary.json").read_text())["trials"]}
    assert {n for n, s in records.items() if s == "skipped"} == set(done)
    assert {n for n, s in records.items() if s == "ok"} == {f"t{k}" for k in range(N_TRIALS)} - set(done)
    assert not list(out.glob("t*/.staging-*")) and not list(out.glob("t*/.*.tmp"))
