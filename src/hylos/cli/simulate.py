"""``hylos simulate SCENARIO``: run a scenario, write its log, figures and summary JSON.

Engines come from :data:`hylos.sim.scenario.ENGINES` (``kinematic``, and ``mujoco`` registered
by :mod:`hylos.sim.mujoco.scenario_engine`, a plugin the scenario module imports), so ``--engine``
accepts whatever is registered when the parser is built. ``--video`` (MP4 rendered headless)
and ``--viewer`` (interactive MuJoCo window) need the MuJoCo engine.

Outputs under ``--out``: ``log.csv`` / ``log.parquet``; ``summary.json`` (the keys of
:func:`hylos.sim.summary.summarize` plus ``tipped_over_reason`` and ``faults_active`` for every
engine, and MuJoCo's loop timing); with ``--figures`` (or the scenario's ``[outputs] figure
= true``; off by default: matplotlib and the five figures cost ~1.1 s of CPU, more than a
one-off 50 s kinematic run's own process, and a line on stderr says how to get them) the
figures ``pitch_roll.png`` (pitch and roll against the ground's equivalent angles, Figs. 14 and
16), ``attitude.png`` (Fig. 10), ``normal_forces.png`` (Fig. 11), ``stability_margin.png``
(Fig. 12) and ``forces_margin.png`` (both), which ``hylos figures OUT`` (:mod:`hylos.cli.figures`)
also draws later from the run's log; ``video.mp4``.
Every file is written atomically and the folder is locked and marked by a manifest
``run.json`` (:mod:`hylos.outputs`); the scenario, vehicle and terrain are checked before
``--out`` is created.
"""

from __future__ import annotations

import argparse
import os
import sys
import time
from collections.abc import Callable
from pathlib import Path

from hylos.cli.argtypes import output_folder, positive_float
from hylos.cli.figures import FIGURES, draw_figures, figures_module  # noqa: F401 - re-exported
from hylos.errors import HylosError, ScenarioError
from hylos.outputs import RunFolder, atomic_path, check_output_dir, write_json
from hylos.progress import Progress
from hylos.sim.scenario import (
    BUILTIN_SCENARIOS,
    CONTROLLER_TYPES,
    ENGINES,
    build_controller,
    load_plugins,
    load_scenario,
)


def add_simulate_parser(subparsers: argparse._SubParsersAction) -> None:
    """Register ``simulate`` on the main parser's subcommands."""
    load_plugins()
    p = subparsers.add_parser(
        "simulate",
        help="simulate a scenario (log, figures, summary JSON, optional video)",
        description=(
            "Run a scenario: a built-in name ("
            + ", ".join(BUILTIN_SCENARIOS)
            + ") or a scenario TOML file. Writes log.csv (and log.parquet if asked) and "
            "summary.json under --out; with --figures (or the scenario's [outputs] figure = "
            "true) also pitch_roll.png, attitude.png, normal_forces.png, "
            "stability_margin.png and forces_margin.png (`hylos figures OUT` draws them later "
            "from the log); video.mp4 with --video."
        ),
    )
    p.add_argument("scenario", metavar="SCENARIO", help="built-in scenario name or TOML path")
    p.add_argument(
        "--set",
        action="append",
        default=None,
        dest="settings",
        metavar="KEY=VALUE",
        help="override a scenario key by its dotted path, checked like the file "
        "(repeatable): motion.heading_deg=90, controller.type=none, terrain.slope_deg=20, "
        "vehicle.l_1=0.25 (Hylos dimensions); the flags below apply after it",
    )
    p.add_argument(
        "--engine",
        default=None,
        help="simulation engine (default: the scenario's); available: "
        + ", ".join(sorted(ENGINES)),
    )
    p.add_argument(
        "--controller",
        choices=CONTROLLER_TYPES,
        default=None,
        help="posture controller (default: the scenario's); 'none' is the rigid nominal posture",
    )
    p.add_argument("--duration", type=positive_float, default=None, help="simulated time [s]")
    p.add_argument(
        "--out",
        default="out/simulate",
        type=output_folder,
        help="output directory (default: %(default)s)",
    )
    p.add_argument(
        "--format",
        action="append",
        choices=("csv", "parquet"),
        default=None,
        help="log format (repeat for several; default: the scenario's, csv)",
    )
    drawing = p.add_mutually_exclusive_group()
    drawing.add_argument(
        "--figures",
        action="store_true",
        help="draw the five figures at the end of the run (~1 s more; default: the "
        "scenario's [outputs] figure, false unless set; `hylos figures OUT` draws them later "
        "from the run's log)",
    )
    drawing.add_argument(
        "--no-figure", action="store_true", help="no figures, even if the scenario asks for them"
    )
    p.add_argument(
        "--video",
        action="store_true",
        help="MuJoCo engine: render an MP4 headless to OUT/video.mp4 (size and rate from "
        "[mujoco.video], default 640x480 at 25 fps, tracking camera, overlay of time, "
        "pitch, roll and m_s)",
    )
    p.add_argument(
        "--viewer",
        action="store_true",
        help="MuJoCo engine: watch the run in MuJoCo's interactive viewer (needs a display)",
    )
    p.add_argument(
        "--rerun",
        metavar="FILE.rrd",
        type=rrd_file,
        default=None,
        help="also write the run as a Rerun recording (platform pose, wheel contacts and "
        "forces, attitude, loads, m_s, commands; open it with `rerun FILE.rrd`; needs "
        "pip install 'hylos[rerun]')",
    )
    p.add_argument("--no-progress", action="store_true", help="no progress bar on stderr")
    p.set_defaults(func=run_simulate)


def rrd_file(text: str) -> str:
    """A Rerun recording path: ends in .rrd, is not a folder, its folder exists."""
    path = Path(text)
    if path.suffix != ".rrd":
        raise argparse.ArgumentTypeError(f"{text!r}: a Rerun recording name ends in .rrd")
    if path.is_dir():
        raise argparse.ArgumentTypeError(f"{text!r} is a folder; give a file name ending in .rrd")
    if not path.resolve().parent.is_dir():
        raise argparse.ArgumentTypeError(
            f"{text!r}: its folder {str(path.parent)!r} does not exist; create it first"
        )
    return text


def _viewer_progress(viewer, sim, inner: Callable[[float, float], None] | None):
    """Progress callback that also syncs the viewer and paces the run at real time."""
    wall0 = time.perf_counter()

    def call(t: float, total: float) -> None:
        if inner is not None:
            inner(t, total)
        if not viewer.is_running():
            raise KeyboardInterrupt
        viewer.sync()
        lag = t - (time.perf_counter() - wall0)
        if lag > 0:
            time.sleep(lag)

    return call


def run_simulate(args: argparse.Namespace) -> int:
    """Handler of ``hylos simulate``; user errors raise HylosError subclasses."""
    from hylos.sim.scenario_overrides import settings_from_args

    sc = load_scenario(args.scenario, settings_from_args(getattr(args, "settings", None) or ()))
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
    video = bool(getattr(args, "video", False))
    viewer = bool(getattr(args, "viewer", False))
    if (video or viewer) and sc.engine != "mujoco":
        flag = "--video" if video else "--viewer"
        raise HylosError(
            f"{flag} needs the MuJoCo engine; the scenario runs on {sc.engine!r}: add "
            "--engine mujoco"
        )
    if viewer:
        from hylos.sim.mujoco.viewer import display_available

        if not display_available():
            raise HylosError(
                "--viewer needs a display, and none is available (DISPLAY and WAYLAND_DISPLAY "
                "are unset); run without --viewer, or use --video to render an MP4 headless"
            )
    if "parquet" in sc.formats:
        _require_pyarrow()
    if getattr(args, "rerun", None):
        from hylos.rerun_export import require_rerun

        require_rerun()  # refused before the run
    check_output_dir(args.out)
    prepared = _prepare(sc)  # vehicle, terrain, controller: refused before --out is created
    figures = FIGURES if wants_figures(sc, args) else ()
    # every name a run may write, so a previous run's files never pass for this one's
    names = [f"log.{fmt}" for fmt in ("csv", "parquet")] + [name for _, name in FIGURES]
    names += ["video.mp4", "summary.json"]
    with RunFolder(args.out, getattr(args, "argv", ()), names) as run:
        args.process_times = True  # this process is the run's: summary.json says its time
        summary = _run_and_write(sc, run.path, prepared, video, viewer, figures, args)
        valid = summary.get("valid", True)
        run.complete("complete" if valid else "invalid", None if valid else summary_reason(summary))
    if not valid:
        # the run went to its end but what it shows is not a vehicle on its wheels
        print(
            f"hylos: error: {sc.name}: the run is not valid ({summary_reason(summary)}); its "
            f"outputs in {run.path} are marked invalid (run.json, summary.json valid = false)",
            file=sys.stderr,
        )
        return 3
    tipped = f"tipped over ({summary['tipped_over_reason']})" if summary["tipped_over"] else "held"
    print(
        f"{sc.name} [{sc.engine}, controller {sc.controller}]: {summary['simulated_time_s']:.1f} s "
        f"simulated in {summary['wall_time_s']:.2f} s{_process_note(summary)}; max pitch/roll "
        "error "
        f"{summary['pitch_error_max_deg']:.2f} / {summary['roll_error_max_deg']:.2f} deg; m_s "
        f"mean {summary['margin_mean_rad']:.3f} min {summary['margin_min_rad']:.3f} rad; "
        f"{tipped}; outputs in {run.path}"
    )
    for note in (*transient_notes(summary), *summary.get("notes", ())):
        print(f"  {note}")  # start-up transient, course; what the engine chose (friction...)
    if not figures and not getattr(args, "no_figure", False):
        print(FIGURES_NOTE.format(out=run.path), file=sys.stderr)
    return 0


#: the stderr line of a run that drew no figures (and was not told --no-figure)
FIGURES_NOTE = (
    "hylos: no figures drawn (they cost ~1 s): add --figures, or draw them from this run's "
    "log: hylos figures {out}"
)


def wants_figures(sc, args: argparse.Namespace) -> bool:
    """Figures drawn: ``--figures``, else the scenario's ``[outputs] figure`` (default false)
    unless ``--no-figure``."""
    if getattr(args, "figures", False):
        return True
    return bool(sc.figure) and not getattr(args, "no_figure", False)


def _process_note(summary: dict) -> str:
    """`` (N x real time; kernels loaded in K s; whole process P s, M x)``: the simulation's
    own speed, the kernels' loading or compiling during the run (not in the simulation's
    time), the whole process's time and speed."""
    rtf = summary.get("real_time_factor")
    if rtf is None:
        return ""
    text = f" ({rtf:.3g} x real time"
    kernels = summary.get("kernel_time_s") or 0.0
    if kernels >= 0.005:
        how = "compiled" if (summary.get("compile_time_s") or 0.0) > 0 else "loaded"
        text += f"; kernels {how} in {kernels:.2f} s"
    age, prtf = summary.get("process_time_s"), summary.get("process_real_time_factor")
    if age is not None and prtf is not None:
        text += f"; whole process {age:.2f} s, {prtf:.3g} x"
    return text + ")"


def transient_notes(summary: dict) -> list[str]:
    """The lines on the start-up transient and the course (:mod:`hylos.sim.summary`)."""
    t_s = summary.get("settling_time_s")
    band = summary.get("settling_band_deg")
    guarded, judged = summary.get("guarded_ticks"), summary.get("target_ticks")
    if summary.get("controller") == "none":
        lines = []  # the rigid posture does not follow a target: no transient to settle
    elif guarded and judged and guarded >= judged:
        # every tick kept the rigid posture: its attitude "errors" are against the rigid one
        lines = [
            f"posture target never adopted: the guard kept the rigid posture on all {judged} "
            f"controller ticks ({summary.get('guard_reason')})"
        ]
    elif t_s is None:
        lines = [f"attitude errors never settled within {band:g} deg of the target p*"]
    else:
        lines = [
            f"settled within {band:g} deg at t = {t_s:.2f} s; from then on max pitch/roll error "
            f"{summary['pitch_error_max_after_settling_deg']:.2f} / "
            f"{summary['roll_error_max_after_settling_deg']:.2f} deg"
        ]
    rest = summary.get("rest_check")
    if rest and rest["negative_samples"] > rest["tipped_samples"]:
        lines.append(
            f"m_s < 0 at {rest['negative_samples']} logged sample(s), "
            f"{rest['negative_samples'] - rest['tipped_samples']} of them resting on another "
            f"tripod with m_s >= 0 (re-rested m_s min {rest['margin_rested_min_rad']:.3f} rad): "
            "the quasi-static support's resolution on this ground, not a tip-over"
        )
    if guarded and judged and guarded < judged:
        lines.append(
            f"the guard kept the rigid posture on {guarded} of {judged} controller ticks "
            f"(last reason: {summary.get('guard_reason')})"
        )
    slowed = summary.get("margin_ticks")
    if slowed and judged:  # hylos.control.steering_margin
        lines.append(
            f"the steering look-ahead slowed the posture on {slowed} of {judged} controller ticks "
            "(the commanded steering would have cost stability margin one period ahead)"
        )
    if summary.get("course_note") and not summary.get("course_complete", True):
        lines.append(f"course not covered: {summary['course_note']}")
    return lines


def _require_pyarrow() -> None:
    try:
        import pyarrow  # noqa: F401
    except ImportError:
        raise HylosError(
            "the Parquet log format needs pyarrow: pip install 'hylos[parquet]' (or pyarrow), "
            "or use --format csv"
        ) from None


def _prepare(sc):
    """Build what the run needs before any output exists: MuJoCo's model (vehicle, terrain,
    controller) or, for other engines, the vehicle and terrain (checked, then rebuilt)."""
    if sc.engine == "mujoco":
        os.environ.setdefault("MUJOCO_GL", "egl")
        from hylos.sim.mujoco.scenario_engine import build_mujoco_simulation

        return build_mujoco_simulation(sc)
    build_controller(sc, sc.build_vehicle())
    sc.build_terrain()
    return None


def _run_and_write(sc, out: Path, prepared, video: bool, viewer: bool, figures, args) -> dict:
    """Run the scenario and write its outputs into ``out`` (each file atomically)."""
    from hylos._jit import compile_seconds, load_seconds

    bar = None if getattr(args, "no_progress", False) else Progress(sc.duration, sc.name, "s")
    k0 = compile_seconds() + load_seconds()
    t0 = time.perf_counter()
    try:
        if sc.engine == "mujoco":
            log = _run_mujoco(sc, out, video, viewer, bar, prepared)
        else:
            log = ENGINES[sc.engine](sc)
        if bar is not None:
            bar(float(log.time[-1]), sc.duration)  # 100 % only when the run went to the end
    finally:
        if bar is not None:
            bar.close()
    wall = time.perf_counter() - t0
    # the simulation itself: without the kernels loaded (or compiled) during the run
    kernels = min(max(compile_seconds() + load_seconds() - k0, 0.0), wall)
    from hylos.sim.summary import summarize

    paths = log.save(out, sc.formats)
    if getattr(args, "rerun", None):
        from hylos.rerun_export import write_recording

        with atomic_path(args.rerun) as tmp:
            write_recording(log, tmp, terrain=sc.build_terrain())
    summary = summarize(log, wall_time=wall - kernels)
    summary["kernel_time_s"] = kernels
    summary.update(run_outcome(log))
    summary["scenario_file"] = sc.source
    summary["outputs"] = [str(p) for p in paths]
    if video:
        summary["outputs"].append(str(out / "video.mp4"))
    summary["title"] = f"{sc.name}: {sc.engine}, controller {sc.controller}"  # the figures'
    if figures:
        summary["outputs"] += [str(p) for p in draw_figures(log, out, summary["title"], figures)]
    if getattr(args, "rerun", None):
        summary["outputs"].append(str(args.rerun))
    summary["outputs"].append(str(out / "summary.json"))
    if getattr(args, "process_times", False):  # a hylos simulate process (not a campaign's)
        summary.update(process_times(summary.get("simulated_time_s")))
    write_json(out / "summary.json", summary)  # strict JSON: non-finite numbers as null
    return summary


def process_times(simulated: float | None) -> dict:
    """The whole process beside the run (``wall_time_s`` / ``real_time_factor``: the
    simulation itself, without ``kernel_time_s``, the kernels loaded or compiled during the
    run): ``process_time_s`` [s] since the process started (imports, kernel loading or
    compiling, the run, the log and figures written), ``process_real_time_factor`` and
    ``compile_time_s`` (compiling kernels in this process; 0 when all came from the cache)."""
    from hylos._jit import compile_seconds, process_age_s

    age = process_age_s()
    ok = age is not None and age > 0 and simulated is not None
    return {
        "process_time_s": age,
        "process_real_time_factor": simulated / age if ok else None,
        "compile_time_s": compile_seconds(),
    }


def summary_reason(summary: dict) -> str:
    """Why the run ended (the tip-over or safety monitor's reason)."""
    return str(summary.get("tipped_over_reason", "completed"))


def run_outcome(log) -> dict:
    """Engine-independent outcome keys: ``tipped_over``, ``tipped_over_reason``,
    ``faults_active`` (MuJoCo's ``summary_extra`` when present; for the kinematic engine,
    which has no tip-over dynamics, a negative m_s is reported with its first time)."""
    extra = dict(log.meta.get("summary_extra", {}))
    if "tipped_over_reason" not in extra:
        import numpy as np

        margin = np.asarray(log["margin"])
        neg = np.flatnonzero(margin < 0)
        rest = log.meta.get("rest_check")  # a four-wheeler's negative samples re-rested
        if rest is not None and not rest["tipped_samples"]:
            neg = neg[:0]  # each rests on a tripod with m_s >= 0 (hylos.sim.rest_check)
        if len(neg):
            t = float(log.time[neg[0]] if rest is None else rest["first_tipped_time_s"])
            extra["tipped_over"] = True
            extra["tipped_over_reason"] = (
                f"stability margin m_s < 0 from t = {t:.2f} s (quasi-static engine: the run "
                "went on)"
            )
        else:
            extra["tipped_over"] = False
            extra["tipped_over_reason"] = "completed"
    extra.setdefault("faults_active", [])
    extra.setdefault("valid", True)
    return extra


def _run_mujoco(sc, out: Path, video: bool, viewer: bool, bar, prepared):
    from hylos.sim.mujoco.scenario_engine import video_config

    options = prepared[2]
    if not video:
        return _run_mujoco_with(sc, None, viewer, bar, prepared)
    # the MP4 is written while the run goes: under a temporary name, renamed at the end
    with atomic_path(out / "video.mp4") as tmp:
        return _run_mujoco_with(sc, video_config(sc, tmp, options), viewer, bar, prepared)


def _run_mujoco_with(sc, vcfg, viewer: bool, bar, prepared):
    from hylos.sim.mujoco.scenario_engine import run_mujoco
    from hylos.sim.mujoco.viewer import open_viewer

    sim = prepared[0]
    if not viewer:
        return run_mujoco(sc, video=vcfg, progress=bar, prepared=prepared)
    handle = open_viewer(sim)
    try:
        progress = _viewer_progress(handle, sim, bar)
        return run_mujoco(sc, video=vcfg, progress=progress, prepared=prepared)
    finally:
        handle.close()
