"""Start-up cost of the command line and of a batch worker (a fresh interpreter each call):

- ``biomech --help`` and ``biomech --version`` (``python -m biomech``): the parser only;
- each command group's imports when it runs (``biomech.cli.<group>``'s library modules,
  imported in a fresh interpreter, without the work itself);
- a batch worker's start-up: the spawned interpreter imports ``biomech.pipeline.batch`` to
  unpickle its task (``run_trial_task``).

No OpenSim counterpart: absolute numbers (OpenSim's ``opensim-cmd`` loads the whole library).
The interpreter's own start (``python -c pass``) is timed too, to read the rest against.
"""
from __future__ import annotations

import subprocess
import sys
from pathlib import Path

ORDER = 95
REPO = Path(__file__).resolve().parent.parent

#: what each command group imports when its command runs (the function-level imports of biomech/cli/*.py)
COMMAND_IMPORTS = {
    "inverse-dynamics (cli.analyses)": "biomech.tools.analyses",
    "inverse-kinematics": "biomech.tools.inverse_kinematics, biomech.io.ik_setup, biomech.tools.load",
    "forward": "biomech.tools.forward, biomech.tools.load",
    "mtu-simulate": "biomech.tools.mtu",
    "convert": "biomech.tools.convert, biomech.tools.load",
    "analyze / batch (pipeline)": "biomech.pipeline.analyze, biomech.pipeline.batch",
    "report": "biomech.report",
}


def _python(*args: str):
    env = {"PYTHONPATH": str(REPO), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}

    def run():
        r = subprocess.run([sys.executable, *args], cwd=REPO, env=env, capture_output=True, text=True)
        if r.returncode != 0:
            raise RuntimeError(f"{' '.join(args)}: {r.stderr[-500:]}")
    return run


def entries(quick: bool = False):
    from harness import Entry
    reps = 3 if quick else 7
    out = [Entry(name="interpreter start (python -c pass)", ours=_python("-c", "pass"), repeats=reps,
                 notes="the floor every command pays"),
           Entry(name="biomech --help", ours=_python("-m", "biomech", "--help"), repeats=reps, target_s=0.5,
                 notes="`python -m biomech --help` in a fresh interpreter: the parser of every command, no library"),
           Entry(name="biomech --version", ours=_python("-m", "biomech", "--version"), repeats=reps, target_s=0.5,
                 notes="`python -m biomech --version` in a fresh interpreter")]
    for label, modules in COMMAND_IMPORTS.items():
        out.append(Entry(name=f"command imports: {label}", ours=_python("-c", f"import {modules}"), repeats=reps,
                         notes=f"a fresh interpreter importing {modules} (what the command imports before its work)"))
    out.append(Entry(name="batch worker start-up imports", ours=_python("-c", "import biomech.pipeline.batch"),
                     repeats=reps, notes="what a spawned worker imports to unpickle run_trial_task"))
    return out


def cpu_seconds(args, tree: Path = REPO, n: int = 5) -> float:
    """Median CPU seconds (user + system) of a fresh interpreter running ``args`` from ``tree``:
    on a loaded shared machine the CPU time still says what the start-up costs."""
    import os
    import statistics

    env = {"PYTHONPATH": str(tree), "PATH": "/usr/bin:/bin", "OMP_NUM_THREADS": "1", "OPENBLAS_NUM_THREADS": "1"}
    out = []
    for _ in range(n):
        before = os.times()
        subprocess.run([sys.executable, *args], cwd=tree, env=env, capture_output=True, check=True)
        after = os.times()
        out.append((after.children_user - before.children_user) + (after.children_system - before.children_system))
    return statistics.median(out)


def main(argv=None) -> int:
    """``python benchmarks/bench_startup.py [--before TREE]``: CPU seconds of each start-up, here
    and (with ``--before``) in another checkout (e.g. the tree before the cli/ package)."""
    import argparse
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--before", type=Path, help="another checkout to compare with")
    ap.add_argument("-n", type=int, default=5)
    a = ap.parse_args(argv)
    rows = [("interpreter start", ["-c", "pass"]), ("biomech --help", ["-m", "biomech.cli", "--help"]),
            ("biomech --version", ["-m", "biomech.cli", "--version"])]
    rows += [(f"command imports: {k}", ["-c", f"import {v}"]) for k, v in COMMAND_IMPORTS.items()]
    rows += [("batch worker start-up imports", ["-c", "import biomech.pipeline.batch"])]
    print("| start-up | CPU s" + (" before | CPU s after |" if a.before else " |"))
    print("|---|---|" + ("---|" if a.before else ""))
    floor = None
    for label, args in rows:
        now = cpu_seconds(args, REPO, a.n)
        if a.before:
            try:
                then = f"{cpu_seconds(args, a.before, a.n):.2f}"
            except subprocess.CalledProcessError:  # the module is new: before, every command imported the facade
                if floor is None:
                    floor = cpu_seconds(["-c", "import biomech.cli, biomech"], a.before, a.n)
                then = f">= {floor:.2f} (the whole facade)"
            print(f"| {label} | {then} | {now:.2f} |")
        else:
            print(f"| {label} | {now:.2f} |")
    return 0


if __name__ == "__main__":
    sys.exit(main())
