"""``hylos simulate SCENARIO``: run a scenario, write its log, figures and summary JSON.

Engines come from :data:`hylos.sim.scenario.ENGINES` (``kinematic`` here; the MuJoCo module
registers ``mujoco`` with :func:`hylos.sim.scenario.register_engine`), so ``--engine`` accepts
whatever is registered when the parser is built.
"""

from __future__ import annotations

import argparse
import json
import time
from pathlib import Path

from hylos.cli.argtypes import positive_float
from hylos.errors import ScenarioError
from hylos.sim.scenario import BUILTIN_SCENARIOS, CONTROLLER_TYPES, ENGINES, load_scenario


def add_simulate_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``simulate`` on the main parser's subcommands."""
    p = subparsers.add_parser(
        "simulate",
        help="simulate a scenario (log, pitch/roll figure, summary JSON)",
        description=(
            "Run a scenario: a built-in name ("
            + ", ".join(BUILTIN_SCENARIOS)
            + ") or a scenario TOML file. Writes log.csv (and log.parquet if asked), "
            "pitch_roll.png, forces_margin.png and summary.json under --out."
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML path")
    p.add_argument(
        "--engine",
        default=None,
        help="simulation engine (default: the scenario's, 'kinematic'); available: "
        + ", ".join(sorted(ENGINES)),
    )
    p.add_argument(
        "--controller",
        choices=CONTROLLER_TYPES,
        default=None,
        help="posture controller (default: the scenario's); 'none' is the rigid nominal posture",
    )
    p.add_argument("--duration", type=positive_float, default=None, help="simulated time [s]")
    p.add_argument("--out", default="out/simulate", help="output directory (default: %(default)s)")
    p.add_argument(
        "--format",
        action="append",
        choices=("csv", "parquet"),
        default=None,
        help="log format (repeat for several; default: the scenario's, csv)",
    )
    p.add_argument("--no-figure", action="store_true", help="do not draw the figures")
    p.set_defaults(func=run_simulate)


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``hylos simulate``; user errors raise HylosError subclasses."""
    sc = load_scenario(args.scenario)
    overrides = {}
    if args.engine is not None:
        if args.engine not in ENGINES:
            raise ScenarioError(
                f"engine {args.engine!r} unknown; choose one of {', '.join(sorted(ENGINES))}"
            )
        overrides["engine"] = args.engine
    if args.controller is not None:
        overrides["controller"] = args.controller
    if args.duration is not None:
        overrides["duration"] = float(args.duration)
    if args.format:
        overrides["formats"] = tuple(args.format)
    if overrides:
        sc = sc.with_overrides(**overrides)
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    t0 = time.perf_counter()
    log = ENGINES[sc.engine](sc)
    wall = time.perf_counter() - t0
    from hylos.sim.summary import summarize

    paths = log.save(out, sc.formats)
    summary = summarize(log, wall_time=wall)
    summary["scenario_file"] = sc.source
    summary["outputs"] = [str(p) for p in paths]
    if sc.figure and not args.no_figure:
        from hylos.report.timeseries_figures import plot_forces_margin, plot_pitch_roll

        title = f"{sc.name}: {sc.engine}, controller {sc.controller}"
        summary["outputs"].append(str(plot_pitch_roll(log, out / "pitch_roll.png", title=title)))
        summary["outputs"].append(
            str(plot_forces_margin(log, out / "forces_margin.png", title=title))
        )
    (out / "summary.json").write_text(json.dumps(summary, indent=2) + "\n")
    print(
        f"{sc.name} [{sc.engine}, controller {sc.controller}]: {summary['simulated_time_s']:.1f} s "
        f"simulated in {wall:.2f} s; max pitch/roll error {summary['pitch_error_max_deg']:.2f} / "
        f"{summary['roll_error_max_deg']:.2f} deg; m_s mean {summary['margin_mean_rad']:.3f} "
        f"min {summary['margin_min_rad']:.3f} rad; outputs in {out}"
    )
    return 0
