"""``python -m seqcvx``: the command line of :mod:`seqcvx.cli`."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
