"""``hylos sweep CAMPAIGN.toml --out DIR [--workers N] [--ray [ADDRESS]]``: run a campaign.

Every variant is validated before ``DIR`` is created; then the variants not yet done in
``DIR`` run on a local process pool (``--workers``, default: the cores) or on Ray, with one
progress bar (done, failed, running, ETA) on stderr and a summary line on stdout. Exit status
0 when every variant is ok, 3 when some failed or are not valid (their rows say why), 2 for a
bad campaign, 130 on Ctrl-C (the finished rows stay; rerun to go on).
"""

from __future__ import annotations

import argparse
import sys

from hylos.cli.argtypes import output_folder


def _workers(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"{text!r} is not a whole number") from None
    if not 1 <= value <= 1024:
        raise argparse.ArgumentTypeError(f"{value}: need 1 to 1024 workers")
    return value


def add_sweep_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``sweep`` on the main parser's subcommands."""
    p = subparsers.add_parser(
        "sweep",
        help="run a campaign of variants (grid, random draws, cases) on a pool or Ray",
        description=(
            "Run every variant of a campaign file (a base scenario and the keys to sweep, "
            "docs/campaigns.md) and write DIR/results.csv and DIR/results.parquet, one row "
            "per variant; each variant's own outputs go to DIR/runs/<id>/. A rerun into the "
            "same DIR skips the variants already done."
        ),
    )
    p.add_argument("campaign", metavar="CAMPAIGN", help="campaign TOML file")
    p.add_argument(
        "--out",
        required=True,
        type=output_folder,
        metavar="DIR",
        help="campaign folder (resumed if it exists)",
    )
    p.add_argument(
        "--workers",
        type=_workers,
        default=None,
        help="parallel workers (default: the cores available); 1 runs in this process",
    )
    p.add_argument(
        "--ray",
        nargs="?",
        const="",
        default=None,
        metavar="ADDRESS",
        help="run on Ray: a local Ray instance started for the run, or the cluster at "
        "ADDRESS (ray://HOST:10001, HOST:6379 or auto); needs pip install 'hylos[ray]'",
    )
    p.add_argument(
        "--plot",
        action="append",
        default=None,
        metavar="METRIC",
        help="draw METRIC (a results.csv column) against the swept keys into DIR/METRIC.png "
        "(repeatable; adds to the campaign's [plot] metrics)",
    )
    p.add_argument(
        "--retry-failed", action="store_true", help="run again the variants that failed before"
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run_sweep)


def run_sweep(args: argparse.Namespace) -> int:
    from hylos.campaign.figures import check_plot
    from hylos.campaign.runner import default_workers, run_campaign
    from hylos.campaign.spec import load_campaign
    from hylos.outputs import check_output_dir
    from hylos.progress import Progress

    campaign = load_campaign(args.campaign)  # every variant checked: nothing created before
    check_plot(campaign, args.plot)
    check_output_dir(args.out)
    use_ray = args.ray is not None
    address = args.ray or None
    workers = args.workers or default_workers()
    if use_ray:
        from hylos.campaign.ray_runner import _import_ray

        _import_ray()  # refused before anything is created when Ray is not installed
    bar = Progress(
        len(campaign.variants), campaign.name, unit="variant", enabled=not args.no_progress
    )
    try:
        outcome = run_campaign(
            campaign,
            args.out,
            workers=workers,
            ray_address=address,
            use_ray=use_ray,
            retry_failed=args.retry_failed,
            command=getattr(args, "argv", ()),
            progress=bar,
            note=lambda line: print(line, file=sys.stderr),
            plot_metrics=args.plot,
        )
    finally:
        bar.close()
    where = "Ray " + (address or "(local)") if use_ray else f"{workers} worker(s)"
    c = outcome.counts
    print(
        f"{campaign.name}: {len(outcome.rows)} variants ({outcome.ran} run now on {where}, "
        f"{outcome.already_done} already done): {c['ok']} ok, {c['failed']} failed, "
        f"{c['invalid']} not valid; {outcome.wall_time_s:.1f} s; results in "
        + ", ".join(str(f) for f in outcome.files)
    )
    for line in outcome.notes:
        print(f"  {line}")
    if not outcome.all_ok:
        bad = c["failed"] + c["invalid"]
        print(
            f"hylos: error: {campaign.name}: {bad} of {len(outcome.rows)} variants failed or are "
            f"not valid; their rows in {args.out}/results.csv say why (status, error)",
            file=sys.stderr,
        )
        return 3
    return 0
