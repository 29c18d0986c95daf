"""The command line (issue #19): every command refuses the same bad option values with the same
words as the Python functions, an --out that cannot be created is a message (never an
OSError traceback), exit codes tell the truth (0 ok, 3 flagged, 2 error, 130 Ctrl-C), and
``report --out dir/`` writes into the folder."""
from __future__ import annotations

import os
import signal
import subprocess
import sys

import pytest

import biomech.validate as validate
from biomech.cli import main
from conftest import DATA, ROOT

MODEL = str(DATA / "gait2392/subject01_simbody.osim")
WALK = str(DATA / "gait2392/subject01_walk1_ik.mot")
GRF = str(DATA / "gait2392/subject01_walk1_grf.xml")
TRC = str(DATA / "gait2392/subject01_walk1.trc")
DJ_IK = str(DATA / "opencap-dropjump/DJ1_ik.mot")
C3D = str(DATA / "c3d-sprinter/JA1Gait35.c3d")
WIN = ["--t0", "0.6", "--t1", "0.66"]


def _args(command, out, coords=WALK):
    """A valid command line of each command that takes coordinates."""
    return {
        "inverse-dynamics": ["inverse-dynamics", "--model", MODEL, "--coordinates", coords, "--external-loads", GRF,
                             "--out", out, *WIN],
        "muscle-analysis": ["muscle-analysis", "--model", MODEL, "--coordinates", coords, "--out", out, *WIN],
        "static-optimization": ["static-optimization", "--model", MODEL, "--coordinates", coords, "--external-loads",
                                GRF, "--reserves", "100", "--out", out, *WIN],
        "analyze": ["analyze", "--model", MODEL, "--coordinates", coords, "--external-loads", GRF, "--tendon",
                    "rigid", "--reserves", "100", "--no-report", "--no-muscle-analysis", "--out", out, *WIN],
        "kinematics": ["kinematics", "--model", MODEL, "--coordinates", coords, "--out", out],
    }[command]


def _run(argv, capsys):
    try:
        rc = main(argv)
    except SystemExit as exc:  # argparse refuses a value while parsing
        rc = exc.code
    cap = capsys.readouterr()
    assert "Traceback" not in cap.err
    return rc, cap.out, cap.err


LOWPASS = ["inverse-dynamics", "muscle-analysis", "static-optimization", "analyze"]


@pytest.mark.parametrize("command", LOWPASS)
@pytest.mark.parametrize("value", ["0", "nan", "-6", "inf"])
def test_every_command_refuses_a_bad_lowpass_with_the_python_words(command, value, tmp_path, capsys):
    rc, _, err = _run(_args(command, str(tmp_path / "o")) + ["--lowpass", value], capsys)
    assert rc == 2
    assert f"lowpass = {float(value)!r}: {validate.EXPECT['lowpass']}" in err, err
    assert not (tmp_path / "o").exists() or not [p for p in (tmp_path / "o").rglob("*") if p.suffix == ".sto"]


@pytest.mark.parametrize("command", ["static-optimization", "analyze"])
@pytest.mark.parametrize("value", ["nan", "-1", "inf"])
def test_every_command_refuses_bad_reserves_with_the_python_words(command, value, tmp_path, capsys):
    argv = [a if a != "100" else value for a in _args(command, str(tmp_path / "o"))]
    rc, _, err = _run(argv, capsys)
    assert rc == 2 and f"reserves = {float(value)!r}: {validate.EXPECT['reserves']}" in err, err


@pytest.mark.parametrize("command", LOWPASS + ["kinematics"])
def test_every_command_refuses_another_models_coordinates(command, tmp_path, capsys):
    argv = [a for a in _args(command, str(tmp_path / "o"), coords=DJ_IK) if a not in WIN]
    rc, _, err = _run(argv, capsys)
    assert rc == 2 and "DJ1_ik.mot: column(s)" in err and "is the file from another model?" in err, err


OUT_COMMANDS = {
    "kinematics": lambda out: _args("kinematics", out),
    "inverse-dynamics": lambda out: _args("inverse-dynamics", out),
    "muscle-analysis": lambda out: _args("muscle-analysis", out),
    "static-optimization": lambda out: _args("static-optimization", out),
    "analyze": lambda out: _args("analyze", out),
    "inverse-kinematics": lambda out: ["inverse-kinematics", "--model", MODEL, "--markers", TRC, "--t0", "0.6",
                                       "--t1", "0.62", "--out", out],
    "c3d-convert": lambda out: ["c3d-convert", C3D, "--out", out],
    "convert": lambda out: ["convert", MODEL, "--out", out],
    "report": lambda out: ["report", str(DATA), "--out", out + "/r.html"],
}


@pytest.mark.parametrize("command", list(OUT_COMMANDS))
def test_an_out_that_cannot_be_created_is_a_message(command, tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    rc, _, err = _run(OUT_COMMANDS[command](str(blocker / "sub")), capsys)
    assert rc == 2 and f"biomech {command}: error: " in err and "a_file" in err, err


def test_batch_out_that_cannot_be_created_is_a_message(tmp_path, capsys):
    blocker = tmp_path / "a_file"
    blocker.write_text("x")
    manifest = tmp_path / "s.toml"
    manifest.write_text(f'[[trial]]\nname = "t"\nmodel = "{MODEL}"\ncoordinates = "{WALK}"\n')
    rc, _, err = _run(["batch", str(manifest), "--out", str(blocker / "sub"), "--workers", "0", "--quiet"], capsys)
    assert rc == 2 and "biomech batch: error: " in err and "cannot create the results folder" in err, err


def test_static_optimization_exit_codes_tell_flagged_frames(tmp_path, capsys):
    """Without reserves the walk's frames are not all feasible: exit 3 (flagged), --strict 2;
    with strong reserves every frame is optimal: exit 0."""
    base = ["static-optimization", "--model", MODEL, "--coordinates", WALK, "--external-loads", GRF, *WIN]
    rc, _, err = _run(base + ["--out", str(tmp_path / "a")], capsys)
    assert rc == 3 and "frames flagged" in err and "exit code 3" in err
    rc, _, err = _run(base + ["--out", str(tmp_path / "b"), "--strict"], capsys)
    assert rc == 2 and "exit code 2" in err
    rc, _, err = _run(base + ["--reserves", "1000", "--out", str(tmp_path / "c")], capsys)
    assert rc == 0, err


def test_report_out_folder_semantics(tmp_path, capsys):
    trial = tmp_path / "trial"
    rc, _, err = _run(_args("analyze", str(trial)), capsys)
    assert rc in (0, 3), err
    rc, out, err = _run(["report", str(trial), "--out", str(tmp_path / "new_dir") + "/"], capsys)
    assert rc == 0 and (tmp_path / "new_dir" / "report.html").is_file(), err
    (tmp_path / "existing").mkdir()
    rc, out, err = _run(["report", str(trial), "--out", str(tmp_path / "existing")], capsys)
    # the report inside the folder, with its data folder (a CSV of every plotted curve, issue 22)
    assert rc == 0 and sorted(os.listdir(tmp_path / "existing")) == ["report.html", "report_data"], err
    rc, out, err = _run(["report", str(trial), "--out", str(tmp_path / "plain.html")], capsys)
    assert rc == 0 and (tmp_path / "plain.html").is_file()


def test_ctrl_c_is_a_message_not_a_traceback(tmp_path):
    """Ctrl-C during an analyze: a message, exit 130, and the staged run leaves nothing behind."""
    env = {**os.environ, "PYTHONPATH": str(ROOT)}
    out = tmp_path / "walk"
    argv = [sys.executable, "-m", "biomech.cli", "analyze", "--model", MODEL, "--coordinates", WALK,
            "--external-loads", GRF, "--reserves", "100", "--t0", "0.5", "--t1", "2.0", "--no-report",
            "--out", str(out)]
    # a terminal's Ctrl-C reaches a process whose SIGINT is at its default; a test run started in
    # the background (nohup, `cmd &` without job control) inherits SIGINT ignored, which Python
    # keeps (and so would biomech: a user's `nohup biomech ... &` means it): reset it for the child
    proc = subprocess.Popen(argv, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, env=env,
                            preexec_fn=lambda: signal.signal(signal.SIGINT, signal.SIG_DFL))
    # until the run is under way: the progress line of rigid static optimization, with the two
    # tendon formulations (about 2 s) still to come (the whole analyze now takes ~3 s: waiting for a
    # file let the run finish before the signal)
    seen = []
    for line in proc.stderr:
        seen.append(line)
        if "static optimization (rigid)" in line:
            break
    proc.send_signal(signal.SIGINT)
    _, rest = proc.communicate(timeout=60)
    err = "".join(seen) + rest
    assert proc.returncode == 130, err
    assert "biomech analyze: interrupted: stopped by SIGINT (Ctrl-C)" in err and "Traceback" not in err
    assert sorted(p.name for p in out.iterdir()) == [".biomech.lock"]
