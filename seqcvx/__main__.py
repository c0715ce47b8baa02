"""``python -m seqcvx``: the command line of :mod:`seqcvx.cli.main`."""

import sys

from .cli.main import main

if __name__ == "__main__":
    sys.exit(main())
