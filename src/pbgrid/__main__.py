"""``python -m pbgrid``: the same command line as the ``pbgrid`` console script."""

import sys

from .cli import main

if __name__ == "__main__":
    sys.exit(main())
