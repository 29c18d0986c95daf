"""``biomech`` command line: the OpenSim tools, faster.

One module per command group, registered explicitly in :data:`COMMAND_GROUPS`. Building the
parser imports only argparse and :mod:`biomech.options` (``biomech --help`` and ``--version``
in about 0.1 s); each command imports the library it needs when it runs (its ``run``
functions import :mod:`biomech.tools` and friends inside, for that reason).

- :mod:`~biomech.cli.analyses`: kinematics, inverse-dynamics, muscle-analysis, static-optimization
- :mod:`~biomech.cli.inverse_kinematics`, :mod:`~biomech.cli.scale`, :mod:`~biomech.cli.convert`,
  :mod:`~biomech.cli.c3d`, :mod:`~biomech.cli.forward`, :mod:`~biomech.cli.mtu`,
  :mod:`~biomech.cli.check_paths`, :mod:`~biomech.cli.tracking` (track, rra)
- :mod:`~biomech.cli.session`: analyze, batch, report
"""
from __future__ import annotations

import argparse
import signal
import sys
import warnings

from biomech.cli import (analyses, c3d, check_paths, convert, forward, inverse_kinematics, mtu, scale,
                         session, tracking)
from biomech.errors import EXIT_ERROR, EXIT_INTERRUPTED_BASE, BiomechError, Interrupted
from biomech.version import __version__

#: the command groups, in the order ``biomech --help`` lists them; each has ``register(subparsers)``
COMMAND_GROUPS = (analyses, check_paths, c3d, convert, mtu, forward, tracking, inverse_kinematics, session, scale)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="biomech", description="Muscle-driven movement analysis on OpenSim models.")
    p.add_argument("--version", action="version", version=f"biomech {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for group in COMMAND_GROUPS:
        group.register(sub)
    return p


def main(argv=None) -> int:
    """Run ``biomech`` with ``argv`` (default: sys.argv[1:]); returns the exit status (README
    "Exit codes": 0 ok, 3 completed with flagged frames or trials, 2 error, 128 + signal when
    stopped by Ctrl-C or SIGTERM)."""
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        args = build_parser().parse_args(argv)
        return run_command(args.func, args, args.command)


def run_command(func, args, command: str) -> int:
    """Run a command's function and turn every outcome into a message and an exit code: its
    own code (0 ok, 3 flagged), 2 for a biomech error or a file that cannot be written, 128 +
    signal for Ctrl-C / SIGTERM. No traceback for any of them."""
    try:
        rc = func(args)
    except BiomechError as exc:
        print(f"biomech {command}: error: {exc}", file=sys.stderr)
        return EXIT_ERROR
    except OSError as exc:  # a file or folder that cannot be read or written (permissions, disk full, ...)
        where = f"{exc.filename}: " if exc.filename else ""
        print(f"biomech {command}: error: {where}{exc.strerror or exc}", file=sys.stderr)
        return EXIT_ERROR
    except KeyboardInterrupt as exc:
        signum = getattr(exc, "signal", signal.SIGINT)
        detail = str(exc) if isinstance(exc, Interrupted) else "stopped by SIGINT (Ctrl-C)"
        print(f"biomech {command}: interrupted: {detail}", file=sys.stderr)
        return EXIT_INTERRUPTED_BASE + int(signum)
    return int(rc or 0)

if __name__ == "__main__":
    sys.exit(main())
