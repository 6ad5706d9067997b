"""``hylos figures RUN``: draw a finished ``hylos simulate`` run's five figures from its log.

``hylos simulate`` draws its figures only when asked (``--figures``, or the scenario's
``[outputs] figure = true``): matplotlib's import and the five figures cost ~1.1 s of CPU, more
than a one-off 50 s kinematic run itself. This command draws them later from the run's folder:
``log.csv`` (else ``log.parquet``) and ``summary.json`` (title, leg names, what drove the run),
the same figures :func:`draw_figures` draws at the end of a run (:data:`FIGURES`). They are
written into RUN (each atomically), the folder locked meanwhile and the figures added to its
manifest (:func:`hylos.outputs.add_to_run`).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from hylos.errors import HylosError

#: (figure function name in hylos.report.timeseries_figures, file name)
FIGURES = (
    ("plot_pitch_roll", "pitch_roll.png"),
    ("plot_attitude", "attitude.png"),
    ("plot_normal_forces", "normal_forces.png"),
    ("plot_margin", "stability_margin.png"),
    ("plot_forces_margin", "forces_margin.png"),
)
#: the log's one-column channels the figures read
_PLAIN = ("time", "pitch", "roll", "ground_pitch", "ground_roll", "margin")


def add_figures_parser(subparsers: argparse._SubParsersAction) -> None:
    p = subparsers.add_parser(
        "figures",
        help="draw a finished simulate run's figures from its log",
        description="Draw the five figures of a finished `hylos simulate` run (pitch_roll.png, "
        "attitude.png, normal_forces.png, stability_margin.png, forces_margin.png) from its "
        "log (log.csv, else log.parquet) and summary.json, into the run's folder. `hylos "
        "simulate --figures` draws the same at the end of the run.",
    )
    p.add_argument("run", metavar="RUN", help="the output folder of a finished hylos simulate")
    p.set_defaults(func=run_figures)


def run_figures(args: argparse.Namespace) -> int:
    from hylos.outputs import add_to_run

    folder = Path(args.run)
    if not folder.is_dir():
        raise HylosError(f"{args.run!r} is not a folder: give the --out folder of a simulate run")
    with add_to_run(folder, [name for _, name in FIGURES], what="RUN") as run:
        summary = _summary(run)
        log = log_from_folder(run, summary)
        paths = draw_figures(log, run, summary.get("title") or _title(summary))
    print(f"{len(paths)} figures of {run} drawn: " + ", ".join(p.name for p in paths))
    return 0


def draw_figures(log, out: Path, title: str, figures=FIGURES) -> list[Path]:
    """Draw ``figures`` of ``log`` into ``out``; the paths written."""
    tf = figures_module()
    return [getattr(tf, fn)(log, out / name, title=title) for fn, name in figures]


def figures_module():
    """:mod:`hylos.report.timeseries_figures`, matplotlib imported without the property lists
    it writes into the docstring of each of its artist classes' ``set`` (``matplotlib.artist.
    kwdoc``, ~0.1 s of CPU of a one-off run; a ``hylos`` process never shows them). Only when
    matplotlib's artists are not loaded yet; the rest of matplotlib as usual."""
    if "matplotlib.figure" not in sys.modules:
        import matplotlib.artist

        if callable(getattr(matplotlib.artist, "kwdoc", None)):
            matplotlib.artist.kwdoc = lambda artist: ""
    from hylos.report import timeseries_figures

    return timeseries_figures


def _title(summary: dict) -> str:
    scenario, engine = summary.get("scenario"), summary.get("engine")
    return f"{scenario}: {engine}, controller {summary.get('controller')}"


def _summary(folder: Path) -> dict:
    try:
        summary = json.loads((folder / "summary.json").read_text(encoding="utf-8"))
    except (OSError, ValueError) as exc:
        raise HylosError(
            f"{folder}: no readable summary.json ({exc}): is it the folder of a finished "
            "hylos simulate run?"
        ) from None
    if not isinstance(summary, dict):
        raise HylosError(f"{folder}/summary.json is not a simulate run's summary")
    return summary


def _columns(folder: Path) -> dict:
    """The log's flat columns (name -> 1-D float array): log.csv, else log.parquet."""
    import numpy as np

    csv, parquet = folder / "log.csv", folder / "log.parquet"
    if csv.is_file():
        with csv.open(encoding="utf-8") as fh:
            names = fh.readline().strip().split(",")
            data = np.loadtxt(fh, delimiter=",", ndmin=2)
        if data.shape[1:] != (len(names),):
            raise HylosError(f"{csv}: {data.shape[1]} values a row for {len(names)} columns")
        return {n: data[:, i] for i, n in enumerate(names)}
    if parquet.is_file():
        try:
            import pyarrow.parquet as pq
        except ImportError:
            raise HylosError(
                f"{folder} has its log as Parquet only: reading it needs pyarrow "
                "(pip install 'hylos[parquet]')"
            ) from None
        table = pq.read_table(parquet)
        return {n: np.asarray(table.column(n), dtype=float) for n in table.column_names}
    raise HylosError(f"{folder}: no log.csv or log.parquet (a finished hylos simulate run's log)")


def log_from_folder(folder: Path, summary: dict):
    """The :class:`~hylos.sim.log.SimLog` the figures need, from a run's written log: the
    channels of :data:`_PLAIN`, ``force`` (T, n, 3) from the ``force_<leg>_<axis>`` columns
    (legs in the log's order), ``p_target`` from the ``p_target_*`` columns, and the
    summary's scenario, controller and target as the log's metadata."""
    import numpy as np

    from hylos.sim.log import SimLog

    try:
        cols = _columns(folder)
    except ValueError as exc:  # a malformed CSV
        raise HylosError(f"{folder}: the log cannot be read ({exc})") from None
    missing = [n for n in _PLAIN if n not in cols]
    force = [n for n in cols if n.startswith("force_")]
    target = [n for n in cols if n.startswith("p_target_")]
    if missing or not force or len(force) % 3 or not target:
        absent = missing + [n for n, c in (("force_*", force), ("p_target_*", target)) if not c]
        raise HylosError(
            f"{folder}: the log lacks the figures' channels ({', '.join(absent) or 'force_*'})"
        )
    legs = list(dict.fromkeys(n[len("force_") :].rsplit("_", 1)[0] for n in force))
    channels = {n: cols[n] for n in _PLAIN}
    channels["force"] = np.stack([cols[n] for n in force], axis=-1).reshape(-1, len(legs), 3)
    channels["p_target"] = np.stack([cols[n] for n in target], axis=-1)
    meta = {
        "scenario": summary.get("scenario"),
        "engine": summary.get("engine"),
        "controller_mode": summary.get("controller"),
        "target": summary.get("target"),
        "leg_names": legs,
    }
    return SimLog(channels=channels, labels={}, meta=meta)
