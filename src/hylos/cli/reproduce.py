"""``hylos reproduce``: the paper's results in one command, with a report."""

from __future__ import annotations

import argparse
import sys

from hylos.cli.argtypes import output_folder
from hylos.outputs import RunFolder, check_output_dir


def add_reproduce_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "reproduce",
        help="re-compute the paper's results (Figs. 8-16) and write a report",
        description="Run the Fig. 8 slope maps and the paper's simulations and experiments (with "
        "and without posture control, and with on-line optimal posture control), then write "
        "report.md and a self-contained report.html under --out.",
    )
    p.add_argument(
        "--out", default="out/reproduce", type=output_folder, help="output folder [out/reproduce]"
    )
    p.add_argument(
        "--quick", action="store_true", help="coarse maps and short simulations (about a minute)"
    )
    p.add_argument(
        "--wheel-drives",
        action="store_true",
        help="also compare the MuJoCo wheel drives (speed servos, torque with min-norm and "
        "traction-optimal forces) on paper-sim-irregular and a 30 deg slope: six more runs",
    )
    p.add_argument(
        "--normals-modes",
        action="store_true",
        help="also compare the controller's contact normals (known, average plane, estimated) "
        "on paper-sim-irregular (MuJoCo), against MuJoCo's contact normals: three more runs",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress display on stderr")
    p.set_defaults(func=run_reproduce)


def run_reproduce(args: argparse.Namespace) -> int:
    from hylos.report.reproduce import main_message, output_names, reproduce

    check_output_dir(args.out)
    extras = {
        "wheel_drives": bool(getattr(args, "wheel_drives", False)),
        "normals_modes": bool(getattr(args, "normals_modes", False)),
    }
    with RunFolder(args.out, getattr(args, "argv", ()), output_names(**extras)) as run:
        results = reproduce(
            run.path,
            quick=args.quick,
            progress_stream=None if args.no_progress else sys.stderr,
            **extras,
        )
        run.complete()
    print(main_message(results))
    return 0
