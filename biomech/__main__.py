"""``python -m biomech``: the command line (:mod:`biomech.cli`)."""
import sys

from biomech.cli import main

sys.exit(main())
