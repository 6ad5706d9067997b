"""``hylos reproduce``: the paper's results re-computed in one run, with a report.

Steps (one progress display across all of them):

1. Fig. 8: slope maps of the rigid nominal, sub-optimal and optimal postures.
2. Figs. 9-12: the simulation on irregular asymmetric terrain at 0.30 m/s (MuJoCo), without
   posture control, with sub-optimal posture control and with on-line optimal posture control
   (the third case the paper could not run).
3. Figs. 13-14: the first experiment (two slopes, heading 38 deg, 0.15 m/s) re-enacted on both
   engines.
4. Figs. 15-16: the second experiment (asymmetric irregular terrain, heading 0, 0.08 m/s).
5. Optional (``wheel_drives=True``, ``hylos reproduce --wheel-drives``): the MuJoCo wheel
   drives compared (:mod:`hylos.report.wheel_drives`), not in the paper.
6. Optional (``normals_modes=True``, ``hylos reproduce --normals-modes``): the controller's
   contact-normal modes compared (:mod:`hylos.report.normals_modes`), not in the paper.

Every number of the report's comparison table is looked up in the results dictionary the run
computed (``results.json``), never typed in; the paper's values are quoted as text.
"""

from __future__ import annotations

import math
import platform
import sys
import time
from dataclasses import dataclass
from pathlib import Path
from typing import Any, TextIO

import numpy as np

from hylos.errors import HylosError
from hylos.outputs import write_json
from hylos.progress import Progress
from hylos.report.claims import SECTIONS, comparison_rows
from hylos.report.document import Report, Section

CONTROLLERS = ("none", "suboptimal", "optimal")


@dataclass(frozen=True)
class SimCase:
    """One simulated experiment: a built-in scenario on one engine, for several controllers."""

    key: str
    scenario: str
    engine: str
    title: str
    quick_duration: float  # [s] simulated time in --quick mode
    section: str = ""  # the report section (hylos.report.claims.SECTIONS)
    #: the paper's figure numbers of the attitude, normal-force and margin figures ("" : none)
    figures: tuple[str, str, str] = ("", "", "")


SIM_CASES = (
    SimCase(
        "sim_irregular",
        "paper-sim-irregular",
        "mujoco",
        "Irregular asymmetric terrain, 0.30 m/s, MuJoCo",
        9.0,
        "figs9_12",
        ("Fig. 10", "Fig. 11", "Fig. 12"),
    ),
    SimCase(
        "sim_irregular_kinematic",
        "paper-sim-irregular",
        "kinematic",
        "Irregular asymmetric terrain, 0.30 m/s, kinematic engine",
        9.0,
        "figs9_12",
        ("Fig. 10", "Fig. 11", "Fig. 12"),
    ),
    SimCase(
        "exp_slopes",
        "paper-exp-slopes",
        "mujoco",
        "Two slopes 18° / 34°, heading 38°, 0.15 m/s, MuJoCo",
        8.0,
        "figs13_14",
        ("Fig. 14", "", ""),
    ),
    SimCase(
        "exp_slopes_kinematic",
        "paper-exp-slopes",
        "kinematic",
        "Two slopes 18° / 34°, heading 38°, 0.15 m/s, kinematic engine",
        8.0,
        "figs13_14",
        ("Fig. 14", "", ""),
    ),
    SimCase(
        "exp_irregular",
        "paper-exp-irregular",
        "mujoco",
        "Asymmetric irregular terrain, heading 0, 0.08 m/s, MuJoCo",
        8.0,
        "figs15_16",
        ("Fig. 16", "", ""),
    ),
)


class StepProgress:
    """One bar across all steps on :class:`hylos.progress.Progress`: ``start(label)``,
    ``update(fraction of the step)``, ``finish_step()``; the label names the step (off a
    terminal: a line per step and per 10 % overall). No stream: nothing drawn."""

    def __init__(self, total: int, stream: TextIO | None = None) -> None:
        self.total = total
        self.done = 0
        self.bar = Progress(
            total, "hylos reproduce", unit="step", stream=stream, enabled=stream is not None
        )

    def start(self, label: str) -> None:
        self.bar.set_label(f"step {self.done + 1}/{self.total}: {label[:48]}")
        self.bar.set(self.done)

    def update(self, fraction: float) -> None:
        self.bar.set(self.done + min(max(fraction, 0.0), 1.0))

    def finish_step(self) -> None:
        self.done += 1
        self.bar.set(self.done)
        if self.done >= self.total:
            self.bar.close()


def _deg(x: float) -> float:
    return float(math.degrees(x))


def fig8_results(smap) -> dict[str, Any]:
    """Limit slopes read off the maps [deg] and the shape checks of Fig. 8."""
    out: dict[str, Any] = {
        "friction": smap.friction,
        "atan_friction_deg": _deg(math.atan(smap.friction)),
    }
    headings = np.asarray(smap.headings)
    for k, name in enumerate(smap.postures):
        entry = {}
        for crit, lim in smap.limits.items():
            row = np.asarray(lim[k])
            worst = int(np.argmin(row))
            entry[crit] = {
                "at_0_deg": _deg(smap.limit(name, crit, 0.0)),
                "at_90_deg": _deg(smap.limit(name, crit, math.pi / 2)),
                "min_deg": _deg(row.min()),
                "max_deg": _deg(row.max()),
                "worst_heading_deg": _deg(headings[worst]) % 360.0,
                "reached_on_grid": bool(np.any(smap.bounded[crit][k])),
            }
        out[name] = entry
    if "nominal" in smap.postures and "suboptimal" in smap.postures:
        i, j = smap.postures.index("nominal"), smap.postures.index("suboptimal")
        out["suboptimal_contains_nominal"] = bool(
            np.all(smap.limits["stability"][j] >= smap.limits["stability"][i] - 1e-9)
            and np.all(
                smap.limits["controllability"][j] >= smap.limits["controllability"][i] - 1e-9
            )
        )
        sub = np.asarray(smap.limits["controllability"][j])
        out["suboptimal_controllability_spread_deg"] = _deg(sub.max() - sub.min())
    return out


def run_summary(log, summary: dict) -> dict[str, Any]:
    """The numbers of one run used by the report (angles in degrees)."""
    pitch = np.degrees(np.asarray(log["pitch"], float))
    roll = np.degrees(np.asarray(log["roll"], float))
    fn = np.asarray(log["force"], float)[..., 2]
    keep = (
        "pitch_error_max_deg",
        "roll_error_max_deg",
        "margin_mean_rad",
        "margin_min_rad",
        "min_normal_over_mean",
        "min_normal_over_mean_filtered",
        "normal_std_max_N",
        "normal_std_mean_N",
        "tipped_over",
        "wheel_lift_fraction",
        "simulated_time_s",
        "distance_m",
        "settling_time_s",
        "pitch_error_max_after_settling_deg",
        "roll_error_max_after_settling_deg",
        "planned_duration_s",
        "planned_distance_m",
        "distance_fraction",
        "ended_early",
        "course_complete",
        "course_note",
    )
    out = {k: summary[k] for k in keep if k in summary}
    for k in ("tipped_over_reason", "faults_active"):
        if k in summary:
            out[k] = summary[k]
    out["max_abs_pitch_deg"] = float(np.nanmax(np.abs(pitch)))
    out["max_abs_roll_deg"] = float(np.nanmax(np.abs(roll)))
    out["normal_std_max_N"] = float(np.nanmax(np.nanstd(fn, axis=-1)))
    out["ground_pitch_max_deg"] = float(np.nanmax(np.abs(np.degrees(log["ground_pitch"]))))
    out["ground_roll_max_deg"] = float(np.nanmax(np.abs(np.degrees(log["ground_roll"]))))
    return out


def _ratio(a: float, b: float) -> float:
    return float(a / b) if b not in (0, 0.0) and math.isfinite(a) and math.isfinite(b) else math.nan


def add_ratios(case: dict[str, Any]) -> None:
    """With/without posture control ratios of the key numbers (controlled over rigid)."""
    if "none" not in case:
        return
    ratios = {}
    for ctrl in ("suboptimal", "optimal"):
        if ctrl not in case:
            continue
        ratios[ctrl] = {
            k: _ratio(case[ctrl][k], case["none"][k])
            for k in (
                "normal_std_max_N",
                "margin_mean_rad",
                "max_abs_pitch_deg",
                "max_abs_roll_deg",
            )
        }
    case["ratios"] = ratios


def _simulate(case: SimCase, controller: str, quick: bool, out: Path):
    import hylos.sim  # noqa: F401  (registers the engines and terrains)
    from hylos.sim.scenario import ENGINES, load_scenario
    from hylos.sim.summary import summarize

    sc = load_scenario(case.scenario)
    overrides: dict[str, Any] = {"engine": case.engine, "controller": controller}
    if quick:
        overrides["duration"] = min(case.quick_duration, sc.duration)
    sc = sc.with_overrides(**overrides)
    if sc.engine not in ENGINES:
        raise HylosError(f"engine {sc.engine!r} is not available; have {', '.join(ENGINES)}")
    t0 = time.perf_counter()
    log = ENGINES[sc.engine](sc)
    wall = time.perf_counter() - t0
    folder = out / case.key / controller
    log.save(folder, ("csv",))
    summary = summarize(log, wall_time=wall)
    write_json(folder / "summary.json", summary)
    return log, summary, wall


def output_names(
    cases: tuple[SimCase, ...] = SIM_CASES,
    controllers: tuple[str, ...] = CONTROLLERS,
    wheel_drives: bool = False,
    normals_modes: bool = False,
) -> list[str]:
    """Every file :func:`reproduce` writes, relative to its folder (for hylos.outputs)."""

    names = [f"fig8/{n}" for n in ("slope_map.json", "slope_limits.csv", "slope_grid.csv")]
    names.append("figures/fig8_slope_map.png")
    for case in cases:
        for ctrl in controllers:
            names += [f"{case.key}/{ctrl}/log.csv", f"{case.key}/{ctrl}/summary.json"]
        names += [
            f"figures/{case.key}_{fig}.png" for fig in ("attitude", "normal_forces", "margin")
        ]
    for extra in _optional_sections(wheel_drives, normals_modes):
        names += extra.output_names()
    return names + ["results.json", "timings.json", "report.md", "report.html"]


def reproduce(
    out: str | Path,
    quick: bool = False,
    progress_stream: TextIO | None = sys.stderr,
    cases: tuple[SimCase, ...] = SIM_CASES,
    controllers: tuple[str, ...] = CONTROLLERS,
    wheel_drives: bool = False,
    normals_modes: bool = False,
) -> dict[str, Any]:
    """Run every step, write the figures, ``results.json`` and the report; return results.

    ``wheel_drives``: also compare the MuJoCo wheel drives (:mod:`hylos.report.wheel_drives`,
    six more runs); ``normals_modes``: also compare the controller's contact-normal modes
    (:mod:`hylos.report.normals_modes`, three more runs)."""
    from datetime import UTC, datetime

    from hylos.model.registry import get_vehicle
    from hylos.posture.slope_map import slope_map
    from hylos.report import variant_sections
    from hylos.report.comparison_figures import (
        plot_attitude_runs,
        plot_margin_runs,
        plot_normal_forces_runs,
    )
    from hylos.report.slope_map_figure import slope_map_figure

    started = datetime.now(UTC)
    out = Path(out)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    extras = _optional_sections(wheel_drives, normals_modes)
    steps = 1 + len(cases) * len(controllers)
    steps += sum(len(e.section().cases) * len(e.section().variants) for e in extras)
    progress = StepProgress(steps, progress_stream)
    timings: dict[str, float] = {}
    figures: dict[str, Path] = {}

    progress.start("Fig. 8 slope maps")
    t0 = time.perf_counter()
    vehicle = get_vehicle("hylos")
    res = math.radians(4.0 if quick else 1.0)
    hres = math.radians(15.0 if quick else 5.0)

    def map_progress(label: str, done: int, total: int) -> None:
        progress.update(done / max(total, 1))

    smap = slope_map(vehicle, resolution=res, heading_resolution=hres, progress=map_progress)
    smap.write_json(out / "fig8" / "slope_map.json")
    smap.write_csv(out / "fig8")
    figures["fig8"] = fig_dir / "fig8_slope_map.png"
    slope_map_figure(smap, figures["fig8"], dpi=200)
    timings["fig8"] = time.perf_counter() - t0
    results: dict[str, Any] = {"fig8": fig8_results(smap)}
    progress.finish_step()

    logs: dict[str, dict[str, Any]] = {}
    for case in cases:
        results[case.key] = {"scenario": case.scenario, "engine": case.engine}
        logs[case.key] = {}
        for ctrl in controllers:
            progress.start(f"{case.scenario} [{case.engine}] {ctrl}")
            log, summary, wall = _simulate(case, ctrl, quick, out)
            timings[f"{case.key}.{ctrl}"] = wall
            results[case.key][ctrl] = run_summary(log, summary)
            logs[case.key][ctrl] = log
            progress.finish_step()
        add_ratios(results[case.key])
        runs = logs[case.key]
        figures[f"{case.key}_attitude"] = plot_attitude_runs(
            runs, fig_dir / f"{case.key}_attitude.png", figure_caption(case, "attitude")
        )
        figures[f"{case.key}_forces"] = plot_normal_forces_runs(
            runs, fig_dir / f"{case.key}_normal_forces.png", figure_caption(case, "forces")
        )
        figures[f"{case.key}_margin"] = plot_margin_runs(
            runs, fig_dir / f"{case.key}_margin.png", figure_caption(case, "margin")
        )

    for extra in extras:
        results[extra.SECTION_KEY], extra_timings = variant_sections.run_section(
            extra.section(), out, quick, _StepStarter(progress)
        )
        progress.finish_step()
        timings.update(extra_timings)

    import hylos
    from hylos.report.metadata import run_metadata

    metadata = run_metadata(started)
    results["meta"] = {
        "hylos_version": hylos.__version__,
        "quick": quick,
        "python": platform.python_version(),
        "run": metadata,
    }
    write_json(out / "results.json", results)  # strict JSON: non-finite numbers as null
    write_json(out / "timings.json", timings)
    report = build_report(results, figures, quick, metadata)
    missing = report.check_provenance()
    if missing:  # a programming error: the table names numbers the run did not produce
        raise HylosError(f"report table refers to results the run did not compute: {missing}")
    md, page = report.write(out)
    results["report"] = {"markdown": str(md), "html": str(page)}
    return results


def figure_caption(case: SimCase, kind: str) -> str:
    """The caption (and figure title) of one of a case's figures, with the paper's figure
    number: ``kind`` is "attitude", "forces" or "margin"."""
    what = {
        "attitude": "pitch and roll",
        "forces": "normal force of each wheel",
        "margin": "stability margin m_s",
    }[kind]
    number = case.figures[("attitude", "forces", "margin").index(kind)]
    label = number if number else "Not in the paper"
    return f"{label}: {what}; {case.title}"


def build_report(
    results: dict[str, Any],
    figures: dict[str, Path],
    quick: bool,
    metadata: dict[str, str] | None = None,
) -> Report:
    """The report: verdict summary, run metadata, one section per paper figure."""
    from hylos.report.reading_notes import DIFFERENCES, NOTES, VERDICT_RULES

    title = "hylos: the paper's results reproduced" + (" (quick run)" if quick else "")
    intro = [VERDICT_RULES, DIFFERENCES]
    if quick:
        intro.append(
            "This is a --quick run: coarse maps and shortened simulations (verdicts on partial "
            "runs); run `hylos reproduce` without --quick for the full results."
        )
    report = Report(
        title=title,
        results=results,
        comparisons=comparison_rows(results),
        metadata=dict(metadata or {}),
        intro=intro,
    )
    for key, heading in SECTIONS.items():
        section = Section(heading, key, notes=NOTES[key](results))
        if key == "fig8" and "fig8" in figures:
            section.figures.append(
                (figures["fig8"], "Fig. 8: limit slope η_s against heading θ_s, three postures")
            )
        for case in SIM_CASES:
            if case.section != key or f"{case.key}_attitude" not in figures:
                continue
            for kind in ("attitude", "forces", "margin"):
                section.figures.append((figures[f"{case.key}_{kind}"], figure_caption(case, kind)))
        report.sections.append(section)
    for extra in _optional_sections(True, True):  # the optional comparisons that ran
        if extra.SECTION_KEY in results:
            report.comparisons.extend(extra.comparison_rows())
            report.sections.append(
                Section(extra.SECTION_TITLE, extra.SECTION_KEY, notes=extra.notes(results))
            )
    return report


class _StepStarter:
    """``step(label)`` for a section's runs: finishes the previous step, starts the next."""

    def __init__(self, progress) -> None:
        self.progress = progress
        self.started = 0

    def __call__(self, label: str) -> None:
        if self.started:
            self.progress.finish_step()
        self.started += 1
        self.progress.start(label)


def _optional_sections(wheel_drives: bool, normals_modes: bool) -> list:
    """The modules of the optional sections asked for (each has ``section()``,
    ``output_names()``, ``comparison_rows()``, ``notes(results)``, ``SECTION_KEY`` and
    ``SECTION_TITLE``)."""
    from hylos.report import normals_modes as nm
    from hylos.report import wheel_drives as wd

    return [m for on, m in ((wheel_drives, wd), (normals_modes, nm)) if on]


def main_message(results: dict[str, Any]) -> str:
    rep = results["report"]
    return f"report: {rep['html']}\n        {rep['markdown']}"
