"""Signals in pool worker processes (the campaign runner's and the slope map's pools).

A forked worker inherits the driver's handlers, among them the CLI's SIGTERM handler that
raises :class:`hylos.cli.main.Terminated`: inside a ``concurrent.futures`` task that
exception is sent back as the task's result and the worker goes on with the next one, so a
driver that terminates its workers could not stop them.
"""

from __future__ import annotations


def worker_signals() -> None:
    """A pool's ``initializer``: Ctrl-C is the driver's (it ends the workers), SIGTERM kills."""
    import signal

    signal.signal(signal.SIGINT, signal.SIG_IGN)
    signal.signal(signal.SIGTERM, signal.SIG_DFL)
