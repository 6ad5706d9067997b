"""``hylos reproduce``: the paper's results re-computed in one run, with a report.

Steps (one progress display across all of them):

1. Fig. 8: slope maps of the rigid nominal, sub-optimal and optimal postures.
2. Figs. 9-12: the simulation on irregular asymmetric terrain at 0.30 m/s (MuJoCo), without
   posture control, with sub-optimal posture control and with on-line optimal posture control
   (the third case the paper could not run).
3. Figs. 13-14: the first experiment (two slopes, heading 38 deg, 0.15 m/s) re-enacted on both
   engines.
4. Figs. 15-16: the second experiment (asymmetric irregular terrain, heading 0, 0.08 m/s).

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
from hylos.report.document import Comparison, Report

CONTROLLERS = ("none", "suboptimal", "optimal")


@dataclass(frozen=True)
class SimCase:
    """One simulated experiment: a built-in scenario on one engine, for several controllers."""

    key: str
    scenario: str
    engine: str
    title: str
    quick_duration: float  # [s] simulated time in --quick mode


SIM_CASES = (
    SimCase(
        "sim_irregular",
        "paper-sim-irregular",
        "mujoco",
        "Irregular asymmetric terrain, 0.30 m/s (Figs. 9-12)",
        9.0,
    ),
    SimCase(
        "sim_irregular_kinematic",
        "paper-sim-irregular",
        "kinematic",
        "Irregular asymmetric terrain, 0.30 m/s (Figs. 9-12), kinematic engine",
        9.0,
    ),
    SimCase(
        "exp_slopes",
        "paper-exp-slopes",
        "mujoco",
        "Two slopes 18 / 34 deg, heading 38 deg, 0.15 m/s (Figs. 13-14), MuJoCo",
        8.0,
    ),
    SimCase(
        "exp_slopes_kinematic",
        "paper-exp-slopes",
        "kinematic",
        "Two slopes 18 / 34 deg, heading 38 deg, 0.15 m/s (Figs. 13-14), kinematic",
        8.0,
    ),
    SimCase(
        "exp_irregular",
        "paper-exp-irregular",
        "mujoco",
        "Asymmetric irregular terrain, heading 0, 0.08 m/s (Figs. 15-16)",
        8.0,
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
    cases: tuple[SimCase, ...] = SIM_CASES, controllers: tuple[str, ...] = CONTROLLERS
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
    return names + ["results.json", "timings.json", "report.md", "report.html"]


def reproduce(
    out: str | Path,
    quick: bool = False,
    progress_stream: TextIO | None = sys.stderr,
    cases: tuple[SimCase, ...] = SIM_CASES,
    controllers: tuple[str, ...] = CONTROLLERS,
) -> dict[str, Any]:
    """Run every step, write the figures, ``results.json`` and the report; return results."""
    from hylos.model.registry import get_vehicle
    from hylos.posture.slope_map import slope_map
    from hylos.report.comparison_figures import (
        plot_attitude_runs,
        plot_margin_runs,
        plot_normal_forces_runs,
    )
    from hylos.report.slope_map_figure import slope_map_figure

    out = Path(out)
    fig_dir = out / "figures"
    fig_dir.mkdir(parents=True, exist_ok=True)
    steps = 1 + len(cases) * len(controllers)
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
    slope_map_figure(smap, figures["fig8"], dpi=80)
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
            runs, fig_dir / f"{case.key}_attitude.png", case.title
        )
        figures[f"{case.key}_forces"] = plot_normal_forces_runs(
            runs, fig_dir / f"{case.key}_normal_forces.png", case.title
        )
        figures[f"{case.key}_margin"] = plot_margin_runs(
            runs, fig_dir / f"{case.key}_margin.png", case.title
        )

    import hylos

    results["meta"] = {
        "hylos_version": hylos.__version__,
        "quick": quick,
        "python": platform.python_version(),
    }
    write_json(out / "results.json", results)  # strict JSON: non-finite numbers as null
    write_json(out / "timings.json", timings)
    report = build_report(results, figures, quick)
    missing = report.check_provenance()
    if missing:  # a programming error: the table names numbers the run did not produce
        raise HylosError(f"report table refers to results the run did not compute: {missing}")
    md, page = report.write(out)
    results["report"] = {"markdown": str(md), "html": str(page)}
    return results


def comparison_rows(results: dict[str, Any]) -> list[Comparison]:
    """The comparison table: the paper's values (text) beside keys into ``results``."""
    rows = [
        Comparison(
            "Fig. 8: nominal stability limit, worst heading [deg]",
            "smallest at theta_s = 90 deg (gauge < wheelbase)",
            ("fig8.nominal.stability.worst_heading_deg",),
            ".0f",
        ),
        Comparison(
            "Fig. 8: nominal stability limit at theta_s = 0 / 90 deg [deg]",
            "not given numerically",
            ("fig8.nominal.stability.at_0_deg", "fig8.nominal.stability.at_90_deg"),
            ".1f",
        ),
        Comparison(
            "Fig. 8: nominal controllability limit at 0 / 90 deg [deg]",
            "not given numerically; smaller across the slope",
            ("fig8.nominal.controllability.at_0_deg", "fig8.nominal.controllability.at_90_deg"),
            ".1f",
        ),
        Comparison(
            "Fig. 8: sub-optimal controllability limit min / max over headings [deg]",
            "isotropic",
            ("fig8.suboptimal.controllability.min_deg", "fig8.suboptimal.controllability.max_deg"),
            ".1f",
            "isotropic at atan(f_s); see atan f_s below",
        ),
        Comparison("atan(f_s) [deg]", "-", ("fig8.atan_friction_deg",), ".1f"),
        Comparison(
            "Fig. 8: sub-optimal domain contains the nominal one",
            "yes, far larger",
            ("fig8.suboptimal_contains_nominal",),
        ),
        Comparison(
            "Fig. 8: sub-optimal leg-workspace limit at 0 / 90 deg [deg]",
            "limits the sub-optimal domain in practice",
            ("fig8.suboptimal.workspace.at_0_deg", "fig8.suboptimal.workspace.at_90_deg"),
            ".1f",
            "our assumed leg dimensions",
        ),
    ]
    for key, engine in (("sim_irregular", "MuJoCo"), ("sim_irregular_kinematic", "kinematic")):
        sim = results.get(key, {})
        rows += _irregular_rows(sim, key, engine)
    for key, engine in (("exp_slopes", "MuJoCo"), ("exp_slopes_kinematic", "kinematic")):
        case = results.get(key, {})
        if "none" not in case:
            continue
        rows.append(
            Comparison(
                f"Two slopes ({engine}): ground pitch / roll max [deg]",
                "Fig. 14 solid curves",
                (f"{key}.none.max_abs_pitch_deg", f"{key}.none.max_abs_roll_deg"),
                ".1f",
                "rigid attitude = equivalent ground angles (Eq. 29)",
            )
        )
        for ctrl in ("suboptimal", "optimal"):
            if ctrl in case:
                rows.append(
                    Comparison(
                        f"Two slopes ({engine}), {ctrl}: max abs pitch / roll [deg]",
                        "peaks from the 10 Hz loop and leg speed limits"
                        if ctrl == "suboptimal"
                        else "not run",
                        (f"{key}.{ctrl}.max_abs_pitch_deg", f"{key}.{ctrl}.max_abs_roll_deg"),
                        ".1f",
                    )
                )
    exp2 = results.get("exp_irregular", {})
    if "none" in exp2:
        rows.append(
            Comparison(
                "Experiment 2, rigid: max pitch / roll deviation [deg]",
                "10 / 30",
                ("exp_irregular.none.max_abs_pitch_deg", "exp_irregular.none.max_abs_roll_deg"),
                ".1f",
            )
        )
        for ctrl in ("suboptimal", "optimal"):
            if ctrl in exp2:
                rows.append(
                    Comparison(
                        f"Experiment 2, {ctrl}: max pitch / roll deviation [deg]",
                        "3 / 4" if ctrl == "suboptimal" else "not run",
                        (
                            f"exp_irregular.{ctrl}.max_abs_pitch_deg",
                            f"exp_irregular.{ctrl}.max_abs_roll_deg",
                        ),
                        ".1f",
                    )
                )
    return rows


def _irregular_rows(sim: dict[str, Any], key: str, engine: str) -> list[Comparison]:
    """Rows of the simulation on irregular terrain (Figs. 9-12) for one engine."""
    rows = []
    if "none" in sim:
        rows += [
            Comparison(
                f"Irregular terrain ({engine}): tips over without posture control",
                "yes",
                (f"{key}.none.tipped_over",),
            ),
            Comparison(
                f"Irregular terrain ({engine}): share of time a wheel is off the ground, rigid",
                "wheels leave the ground",
                (f"{key}.none.wheel_lift_fraction",),
                ".2f",
            ),
        ]
    for ctrl, label in (("suboptimal", "sub-optimal"), ("optimal", "optimal")):
        if ctrl not in sim:
            continue
        p = f"{key}.{ctrl}"
        sub = ctrl == "suboptimal"
        rows += [
            Comparison(
                f"Irregular terrain ({engine}), {label} control: tips over",
                "no",
                (f"{p}.tipped_over",),
            ),
            Comparison(
                f"Irregular terrain ({engine}), {label}: max roll error [deg]",
                "< 1" if sub else "not run",
                (f"{p}.roll_error_max_deg",),
                ".2f",
            ),
            Comparison(
                f"Irregular terrain ({engine}), {label} / rigid: normal-force std max [N]",
                "16 / 42" if sub else "not run",
                (f"{p}.normal_std_max_N", f"{key}.none.normal_std_max_N"),
                ".1f",
            ),
            Comparison(
                f"Irregular terrain ({engine}), {label}: min normal force / mean, raw / "
                "0.2 s average",
                "> 0.5" if sub else "not run",
                (f"{p}.min_normal_over_mean", f"{p}.min_normal_over_mean_filtered"),
                ".2f",
            ),
            Comparison(
                f"Irregular terrain ({engine}), {label}: share of time a wheel is off the ground",
                "0 (all wheels kept in contact)" if sub else "not run",
                (f"{p}.wheel_lift_fraction",),
                ".2f",
            ),
            Comparison(
                f"Irregular terrain ({engine}), {label} / rigid: m_s mean [rad]",
                "0.6 / 0.15" if sub else "not run",
                (f"{p}.margin_mean_rad", f"{key}.none.margin_mean_rad"),
                ".2f",
            ),
            Comparison(
                f"Irregular terrain ({engine}), {label} / rigid: m_s min [rad]",
                "0.5 / 0 (tip-over)" if sub else "not run",
                (f"{p}.margin_min_rad", f"{key}.none.margin_min_rad"),
                ".2f",
            ),
            Comparison(
                f"Irregular terrain ({engine}), {label}: normal-force std max over rigid",
                "0.38 (16/42)" if sub else "not run",
                (f"{key}.ratios.{ctrl}.normal_std_max_N",),
                ".2f",
            ),
        ]
    return rows


OPTIMAL_NOTE = "the Phi-optimal posture does not aim at a level platform"

DIFFERENCES = (
    "Why our numbers differ from the paper's: the paper gives its terrains only as pictures; ours "
    "are defined in code (hylos.terrain.profile.two_slopes; hylos.terrain.heightfield."
    "asymmetric_undulations for the simulation, designed so that the rigid posture tips over "
    "while the height differences stay within the legs' stroke and speed limits at 0.30 m/s; "
    "asymmetric_irregular for experiment 2) and kept fixed from one version to the next. "
    "Hylos' platform half-length and half-gauge, masses and actuator limits are our assumptions "
    "(src/hylos/model/data/hylos.toml). The paper's simulator [7] and its wheel-ground model are "
    "not available; ours is MuJoCo with rigid contacts (and a quasi-static kinematic engine). "
    "The stability margin is Papadopoulos & Rey's force-angle measure with the true centre of "
    "mass. The on-line optimal posture control is a case the paper could not run."
)


def build_report(results: dict[str, Any], figures: dict[str, Path], quick: bool) -> Report:
    title = "hylos: the paper's results reproduced" + (" (quick run)" if quick else "")
    report = Report(title=title, results=results, comparisons=comparison_rows(results))
    report.paragraph(DIFFERENCES)
    if quick:
        report.paragraph(
            "This is a --quick run: coarse maps and shortened simulations; run "
            "`hylos reproduce` without --quick for the full results."
        )
    report.heading("Fig. 8: stability and controllability limits on slopes")
    report.figure(figures["fig8"], "Limit slope against heading for the three postures")
    for case in SIM_CASES:
        if f"{case.key}_attitude" not in figures:
            continue
        report.heading(case.title)
        report.figure(figures[f"{case.key}_attitude"], f"{case.title}: pitch and roll")
        report.figure(figures[f"{case.key}_forces"], f"{case.title}: normal forces")
        report.figure(figures[f"{case.key}_margin"], f"{case.title}: stability margin")
    return report


def main_message(results: dict[str, Any]) -> str:
    rep = results["report"]
    return f"report: {rep['html']}\n        {rep['markdown']}"
