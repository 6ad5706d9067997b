"""The ``hylos`` command line: ``main(argv=None)`` is the console-script entry point."""

from __future__ import annotations

import argparse
import sys
from collections.abc import Sequence

from hylos import __version__
from hylos.errors import HylosError


def build_parser() -> argparse.ArgumentParser:
    from hylos.cli.analyze import add_analyze_parser
    from hylos.cli.posture_commands import add_optimize_parser, add_slope_map_parser
    from hylos.cli.reproduce import add_reproduce_parser
    from hylos.cli.robots import add_model_parser, add_robots_parser
    from hylos.cli.simulate import add_simulate_parser

    parser = argparse.ArgumentParser(
        prog="hylos",
        description="Stability and traction of wheel-legged vehicles (Grand et al., Hylos).",
    )
    parser.add_argument("--version", action="version", version=f"hylos {__version__}")
    sub = parser.add_subparsers(dest="command", metavar="COMMAND")
    add_analyze_parser(sub)
    add_optimize_parser(sub)
    add_slope_map_parser(sub)
    add_simulate_parser(sub)
    add_reproduce_parser(sub)
    add_robots_parser(sub)
    add_model_parser(sub)
    return parser


def main(argv: Sequence[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    if not getattr(args, "func", None):
        parser.print_help()
        return 2
    try:
        return int(args.func(args) or 0)
    except HylosError as exc:
        print(f"hylos: error: {exc}", file=sys.stderr)
        return 2
    except BrokenPipeError:  # e.g. `hylos analyze --json | head`: the reader left
        import os

        os.dup2(os.open(os.devnull, os.O_WRONLY), sys.stdout.fileno())
        return 1
    except KeyboardInterrupt:
        print("hylos: interrupted", file=sys.stderr)
        return 130


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
