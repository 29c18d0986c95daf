"""``python -m biomech.cli``: the command line."""
import sys

from biomech.cli import main

sys.exit(main())
