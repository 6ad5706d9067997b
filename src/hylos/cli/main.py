"""The ``hylos`` command line: ``main(argv=None)`` runs one (its exit status returned);
:func:`run` is the console script and ``python -m hylos`` (``main``, then :func:`exit_now`).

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


#: the commands in the order of ``hylos --help``: (module under hylos.cli, its parser adder,
#: the one-line help). Only the module of the command being run is imported (a one-off process
#: then loads no SciPy, matplotlib or MuJoCo it does not use); the help lines are the adders'
#: own (tests/test_cli_lazy.py checks they agree).
COMMANDS = {
    "analyze": (
        "analyze",
        "add_analyze_parser",
        "contact forces, traction and tip-over stability of a posture on a slope",
    ),
    "optimize": (
        "posture_commands",
        "add_optimize_parser",
        "optimal posture p* = argmin Phi (Eq. 12) on a slope, within the leg workspace",
    ),
    "slope-map": (
        "posture_commands",
        "add_slope_map_parser",
        "stability / controllability / workspace limit slopes per heading (Fig. 8)",
    ),
    "simulate": (
        "simulate",
        "add_simulate_parser",
        "simulate a scenario (log, figures, summary JSON, optional video)",
    ),
    "figures": (
        "figures",
        "add_figures_parser",
        "draw a finished simulate run's figures from its log",
    ),
    "sweep": (
        "sweep",
        "add_sweep_parser",
        "run a campaign of variants (grid, random draws, cases) on a pool or Ray",
    ),
    "reproduce": (
        "reproduce",
        "add_reproduce_parser",
        "re-compute the paper's results (Figs. 8-16) and write a report",
    ),
    "warmup": (
        "warmup",
        "add_warmup_parser",
        "compile every kernel into the cache ahead of the first run (a few minutes, once)",
    ),
    "robots": ("robots", "add_robots_parser", "list the built-in vehicles"),
    "model": ("robots", "add_model_parser", "vehicle model tools"),
}


#: the commands that may run compiled kernels
COMPILING_COMMANDS = ("analyze", "optimize", "slope-map", "simulate", "sweep", "reproduce")


def _command_of(argv: Sequence[str]) -> str | None:
    """The command word of a command line (the first argument that is not an option)."""
    for word in argv:
        if not word.startswith("-"):
            return word
    return None


def build_parser(only: str | None = None) -> argparse.ArgumentParser:
    """The full parser; with ``only`` (a command name) that command's full parser beside
    one-line stand-ins for the others (same ``hylos --help``, fewer imports)."""
    import importlib

    parser = HylosArgumentParser(
        prog="hylos",
        description="Stability and traction of wheel-legged vehicles (Grand et al., Hylos).",
    )
    parser.add_argument("--version", action="version", version=f"hylos {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    for name, (module, adder, help_line) in COMMANDS.items():
        if only is None or name == only:
            mod = importlib.import_module(f"hylos.cli.{module}")
            getattr(mod, adder)(sub)
        else:
            sub.add_parser(name, help=help_line, add_help=False)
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


def run() -> None:
    """The ``hylos`` script and ``python -m hylos``: :func:`main` on ``sys.argv``, then
    :func:`exit_now` with its status."""
    exit_now(main())


def exit_now(code: int) -> None:
    """End this process with status ``code`` once its exit handlers ran (:mod:`atexit`: the
    temporary folders, logging, child pools) and stdout / stderr are flushed, without the
    interpreter's teardown (freeing every module and numba's compiled code: ~0.13 s of CPU, a
    sixth of a one-off 50 s kinematic ``simulate``). Python's own exit instead while another
    non-daemon thread runs (Python waits for it) or without ``atexit._run_exitfuncs``."""
    import atexit
    import os

    handlers = getattr(atexit, "_run_exitfuncs", None)
    main_thread = threading.main_thread()
    running = [t for t in threading.enumerate() if t is not main_thread and not t.daemon]
    if handlers is None or any(t.is_alive() for t in running):
        sys.exit(code)
    handlers()
    for stream in (sys.stdout, sys.stderr):
        try:
            stream.flush()
        except (OSError, ValueError, AttributeError):  # closed or gone: nothing to flush
            pass
    os._exit(code)


def main(argv: Sequence[str] | None = None) -> int:
    with warnings.catch_warnings():
        warnings.showwarning = _show_warning
        return _main(argv)


def _main(argv: Sequence[str] | None) -> int:
    raw = list(sys.argv[1:] if argv is None else argv)
    command = _command_of(raw)
    parser = build_parser(only=command if command in COMMANDS else None)
    args, unknown = parser.parse_known_args(raw)
    if unknown:
        _command_parser(parser, raw).error(f"unrecognized arguments: {' '.join(unknown)}")
    if not getattr(args, "func", None):
        parser.print_help()
        return EXIT_USER_ERROR
    args.argv = ["hylos", *raw]  # recorded in the outputs' manifest (run.json)
    if command in COMPILING_COMMANDS:
        from hylos._jit import enable_compile_note, interpret_while_compiling
        from hylos.warmup import command_steps

        # a first run, at a terminal: interpreted while the kernels compile in the background
        # (this command's first)
        interpret_while_compiling(own_steps=command_steps(command, getattr(args, "engine", None)))
        if not getattr(args, "no_progress", False):
            enable_compile_note()  # one line on stderr if compiling kernels takes > 1 s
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
