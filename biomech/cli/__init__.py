"""``biomech`` command line: the OpenSim tools, faster.

One module per command group, registered explicitly in :data:`COMMAND_GROUPS`. Building the
parser imports only argparse and :mod:`biomech.options` (``biomech --help`` and ``--version``
in about 0.1 s); each command imports the library it needs when it runs (its ``run``
functions import :mod:`biomech.tools` and friends inside, for that reason).

- :mod:`~biomech.cli.analyses`: kinematics, inverse-dynamics, muscle-analysis, static-optimization
- :mod:`~biomech.cli.inverse_kinematics`, :mod:`~biomech.cli.scale`, :mod:`~biomech.cli.convert`,
  :mod:`~biomech.cli.c3d`, :mod:`~biomech.cli.forward`, :mod:`~biomech.cli.mtu`,
  :mod:`~biomech.cli.check_paths`
- :mod:`~biomech.cli.session`: analyze, batch, report
"""
from __future__ import annotations

import argparse
import sys
import warnings

from biomech.cli import (analyses, c3d, check_paths, convert, forward, inverse_kinematics, mtu, scale,
                         session)
from biomech.errors import BiomechError
from biomech.version import __version__

#: the command groups, in the order ``biomech --help`` lists them; each has ``register(subparsers)``
COMMAND_GROUPS = (analyses, check_paths, c3d, convert, mtu, forward, inverse_kinematics, session, scale)


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(prog="biomech", description="Muscle-driven movement analysis on OpenSim models.")
    p.add_argument("--version", action="version", version=f"biomech {__version__}")
    sub = p.add_subparsers(dest="command", required=True)
    for group in COMMAND_GROUPS:
        group.register(sub)
    return p


def main(argv=None) -> int:
    """Run ``biomech`` with ``argv`` (default: sys.argv[1:]); returns the exit status
    (0 ok, 1 completed with flagged frames or trials where the command says so, 2 error)."""
    with warnings.catch_warnings():
        warnings.simplefilter("default")
        args = build_parser().parse_args(argv)
        try:
            rc = args.func(args)
        except BiomechError as exc:
            print(f"biomech {args.command}: error: {exc}", file=sys.stderr)
            return 2
    return int(rc or 0)


if __name__ == "__main__":
    sys.exit(main())
