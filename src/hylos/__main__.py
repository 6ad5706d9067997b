"""``python -m hylos``: the same command line as the ``hylos`` script (:mod:`hylos.cli.main`)."""

from hylos.cli.main import run

if __name__ == "__main__":
    run()
