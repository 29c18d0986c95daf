"""``python -m biomech``: the command line (:mod:`biomech.cli`)."""
import sys

from biomech.cli import main

if __name__ == "__main__":
    sys.exit(main())
