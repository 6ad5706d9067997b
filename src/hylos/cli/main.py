"""The ``hylos`` command line: ``main(argv=None)`` is the console-script entry point.

The error boundary (README, "Errors and exit status"): a user error is one line
``hylos: error: ...`` on stderr and exit status 2 — bad flags (argparse), every
:class:`~hylos.errors.HylosError`, an OS error (the message names the path), running out of
memory, a file that is not UTF-8 or not valid TOML. Ctrl-C exits 130 and SIGTERM 143 (outputs
already written stay, marked interrupted: see :mod:`hylos.outputs`). Any other exception is a
bug in hylos: its traceback is printed, then one line ``hylos: internal error: ...`` asking for
a report, exit 1.
"""

from __future__ import annotations

import argparse
import contextlib
import signal
import sys
import threading
import tomllib
import traceback
import warnings
from collections.abc import Sequence
from pathlib import Path

from hylos import __version__
from hylos.errors import HylosError

#: Exit statuses.
EXIT_USER_ERROR = 2
EXIT_INTERNAL_ERROR = 1
EXIT_INTERRUPTED = 130
EXIT_TERMINATED = 143  # 128 + SIGTERM


class Terminated(KeyboardInterrupt):
    """SIGTERM during a command: handled like Ctrl-C, so that outputs are left marked."""


def _raise_terminated(signum, frame):
    raise Terminated


@contextlib.contextmanager
def _sigterm_as_interrupt():
    """While a command runs (main thread only), SIGTERM raises :class:`Terminated`."""
    if threading.current_thread() is not threading.main_thread():
        yield
        return
    previous = signal.signal(signal.SIGTERM, _raise_terminated)
    try:
        yield
    finally:
        signal.signal(signal.SIGTERM, previous)


class HylosArgumentParser(argparse.ArgumentParser):
    """argparse with one-line errors: ``hylos: error: <prog>: <message> (see ... --help)``."""

    def error(self, message: str):  # type: ignore[override]
        where = "" if self.prog == "hylos" else f"{self.prog}: "
        self.exit(
            EXIT_USER_ERROR,
            f"hylos: error: {where}{message} (see '{self.prog} --help')\n",
        )


def _command_parser(parser: argparse.ArgumentParser, raw: Sequence[str]):
    """The parser of the (sub)command named in ``raw`` (``hylos model export-mjcf ...`` ->
    that subcommand's), so an unknown argument is reported with the command it was given to."""
    for token in raw:
        subs = [a for a in parser._actions if isinstance(a, argparse._SubParsersAction)]
        if not subs or token not in subs[0].choices:
            if token.startswith("-") or not subs:
                continue
            break
        parser = subs[0].choices[token]
    return parser


def build_parser() -> argparse.ArgumentParser:
    from hylos.cli.analyze import add_analyze_parser
    from hylos.cli.posture_commands import add_optimize_parser, add_slope_map_parser
    from hylos.cli.reproduce import add_reproduce_parser
    from hylos.cli.robots import add_model_parser, add_robots_parser
    from hylos.cli.simulate import add_simulate_parser
    from hylos.cli.sweep import add_sweep_parser

    parser = HylosArgumentParser(
        prog="hylos",
        description="Stability and traction of wheel-legged vehicles (Grand et al., Hylos).",
    )
    parser.add_argument("--version", action="version", version=f"hylos {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    add_analyze_parser(sub)
    add_optimize_parser(sub)
    add_slope_map_parser(sub)
    add_simulate_parser(sub)
    add_sweep_parser(sub)
    add_reproduce_parser(sub)
    add_robots_parser(sub)
    add_model_parser(sub)
    return parser


def _one_line(text: str) -> str:
    return " ".join(str(text).split())


def os_error_message(exc: OSError) -> str:
    """``'PATH': reason`` (and the second path of a rename) for an OSError."""
    reason = exc.strerror or _one_line(str(exc)) or type(exc).__name__
    paths = [p for p in (exc.filename, getattr(exc, "filename2", None)) if p is not None]
    if not paths:
        return f"{reason} (OS error)"
    shown = " -> ".join(repr(p if isinstance(p, str) else str(p)) for p in paths)
    return f"{shown}: {reason}"


def user_error_message(exc: BaseException) -> str | None:
    """The one-line message of an exception that is the user's (or the machine's), else None."""
    if isinstance(exc, HylosError):
        return _one_line(str(exc)) or type(exc).__name__
    if isinstance(exc, OSError):
        return os_error_message(exc)
    if isinstance(exc, MemoryError):
        return (
            "out of memory: the request needs more memory than this machine has; use a coarser "
            "resolution or a shorter duration"
        )
    if isinstance(exc, UnicodeDecodeError):
        return f"a file is not UTF-8 text ({exc.reason} at byte {exc.start}); save it as UTF-8"
    if isinstance(exc, tomllib.TOMLDecodeError):
        return f"invalid TOML: {_one_line(str(exc))}"
    return None


_PACKAGE_DIR = Path(__file__).resolve().parents[1]


def _show_warning(message, category, filename, lineno, file=None, line=None) -> None:
    """hylos's own warnings as one line ``hylos: warning: ...`` on stderr (no source line: they
    are addressed to the user); other packages' warnings in Python's default format."""
    stream = sys.stderr if file is None else file
    try:
        ours = Path(filename).resolve().is_relative_to(_PACKAGE_DIR)
    except (OSError, ValueError):
        ours = False
    if ours:
        text = f"hylos: warning: {_one_line(str(message))}\n"
    else:
        text = warnings.formatwarning(message, category, filename, lineno, line)
    try:
        stream.write(text)
    except OSError:  # stderr gone: nothing to tell
        pass


def main(argv: Sequence[str] | None = None) -> int:
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    parser = build_parser()
    raw = list(sys.argv[1:] if argv is None else argv)
    args, unknown = parser.parse_known_args(raw)
    if unknown:
        _command_parser(parser, raw).error(f"unrecognized arguments: {' '.join(unknown)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USER_ERROR
    args.argv = ["hylos", *raw]  # recorded in the outputs' manifest (run.json)
    try:
        with _sigterm_as_interrupt():
            return int(args.func(args) or 0)
    except BrokenPipeError:  # e.g. `hylos analyze --json | head`: the reader left
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except KeyboardInterrupt as exc:
        if isinstance(exc, Terminated):
            print("hylos: terminated", file=sys.stderr)
            return EXIT_TERMINATED
        print("hylos: interrupted", file=sys.stderr)
        return EXIT_INTERRUPTED
    except Exception as exc:  # the CLI boundary: see the module docstring
        message = user_error_message(exc)
        if message is not None:
            print(f"hylos: error: {message}", file=sys.stderr)
            return EXIT_USER_ERROR
        traceback.print_exc()
        print(
            f"hylos: internal error: {type(exc).__name__}: {_one_line(str(exc))} -- this is a "
            "bug in hylos; please report it with the command and the traceback above",
            file=sys.stderr,
        )
        return EXIT_INTERNAL_ERROR


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
