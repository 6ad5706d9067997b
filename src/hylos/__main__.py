"""``python -m hylos``: the same command line as the ``hylos`` script (:mod:`hylos.cli.main`)."""

import sys

from hylos.cli.main import main

if __name__ == "__main__":
    sys.exit(main())
