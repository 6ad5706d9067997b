"""Optional report sections that compare variants of a scenario (not in the paper): every case
is run once per variant (a set of dotted scenario settings, as ``hylos simulate --set``), each
run's summary kept, and the section's table rows look the numbers up in those results.

A section is data (:class:`VariantSection`); :mod:`hylos.report.wheel_drives` (the MuJoCo wheel
drives) and :mod:`hylos.report.normals_modes` (the controller's contact normals) are two.
"""

from __future__ import annotations

import time
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from hylos.report.document import Comparison


@dataclass(frozen=True)
class VariantSection:
    """What an optional section runs and shows.

    key : results key and output folder; title : the section's heading.
    cases : (case key, scenario - a built-in name or a scenario table -, title, simulated time
        of ``--quick`` [s]).
    variants : (variant key, dotted settings, label).
    keep : summary keys kept per run; quantities : the table's rows, (text, summary key, format).
    paper : the "paper" column of every row (what the paper has instead).
    """

    key: str
    title: str
    cases: tuple[tuple[str, str | dict, str, float], ...]
    variants: tuple[tuple[str, dict[str, Any], str], ...]
    keep: tuple[str, ...]
    quantities: tuple[tuple[str, str, str], ...]
    paper: str


def output_names(section: VariantSection) -> list[str]:
    """The files the section's runs write, relative to the report's folder."""
    return [
        f"{section.key}/{case}/{variant}/{name}"
        for case, *_ in section.cases
        for variant, *_ in section.variants
        for name in ("log.csv", "summary.json")
    ]


def _scenario(source: str | dict, settings: dict[str, Any], duration: float | None):
    from hylos.sim.scenario import load_scenario, scenario_from_dict
    from hylos.sim.scenario_overrides import apply_settings

    settings = dict(settings)
    if duration is not None:
        settings["duration"] = duration
    if isinstance(source, str):
        return load_scenario(source, settings)
    return scenario_from_dict(apply_settings(source, settings), f"<report: {source['name']}>")


def run_section(
    section: VariantSection, out: Path, quick: bool, step: Callable[[str], None] | None = None
) -> tuple[dict[str, Any], dict[str, float]]:
    """Run every case with every variant on the scenario's engine; (results, wall times [s]).
    ``step(label)`` is called before each run (progress)."""
    import hylos.sim  # noqa: F401  (registers the engines and terrains)
    from hylos.outputs import write_json
    from hylos.sim.scenario import ENGINES
    from hylos.sim.summary import summarize

    results: dict[str, Any] = {}
    timings: dict[str, float] = {}
    for case, source, title, quick_duration in section.cases:
        results[case] = {"title": title}
        for variant, settings, label in section.variants:
            if step is not None:
                step(f"{section.key}: {case} {label}")
            sc = _scenario(source, settings, quick_duration if quick else None)
            t0 = time.perf_counter()
            log = ENGINES[sc.engine](sc)
            wall = time.perf_counter() - t0
            summary = summarize(log, wall_time=wall)
            for k, v in log.meta.get("summary_extra", {}).items():  # the engine's own keys
                summary.setdefault(k, v)
            folder = out / section.key / case / variant
            log.save(folder, ("csv",))
            write_json(folder / "summary.json", summary)
            results[case][variant] = {k: summary.get(k) for k in section.keep}
            timings[f"{section.key}.{case}.{variant}"] = wall
    return results, timings


def comparison_rows(section: VariantSection) -> list[Comparison]:
    """The section's rows: per case, each quantity for every variant, "not in the paper"."""
    rows = []
    labels = " / ".join(label for *_, label in section.variants)
    for case, _source, title, _q in section.cases:
        for text, key, fmt in section.quantities:
            rows.append(
                Comparison(
                    f"{title}: {text}; {labels}",
                    section.paper,
                    tuple(f"{section.key}.{case}.{v}.{key}" for v, *_ in section.variants),
                    fmt,
                    section=section.key,
                )
            )
    return rows
