"""The ``simulate`` study: each variant is ``hylos simulate BASE --set KEY=VALUE ...``.

A variant runs exactly the code of ``hylos simulate`` (:mod:`hylos.cli.simulate`: the same
scenario loading, engine, summary and files), into its own run folder ``DIR/runs/<id>/``
(``log.csv``, ``summary.json``, ``run.json``; figures when ``[outputs] figures = true``), so
its numbers equal the single command's bit for bit (wall times aside).
"""

from __future__ import annotations

import argparse
import hashlib
from pathlib import Path
from typing import Any

from hylos.errors import CampaignError


def prepare_base(data: dict, source: str, base_dir: Path) -> tuple[str, dict, str, str]:
    """(scenario as named, its TOML table, its source name, hash of its text)."""
    from hylos.sim.scenario import BUILTIN_SCENARIOS, load_scenario_table

    name = data.get("scenario")
    if not isinstance(name, str) or not name.strip():
        raise CampaignError(
            f"{source}: scenario: missing; name a built-in scenario "
            f"({', '.join(BUILTIN_SCENARIOS)}) or a scenario TOML file"
        )
    if name not in BUILTIN_SCENARIOS:
        candidate = Path(name)
        if not candidate.is_absolute():
            candidate = base_dir / candidate
        name = str(candidate)
    table, base_source = load_scenario_table(name)
    digest = hashlib.sha256(repr(sorted_table(table)).encode()).hexdigest()[:16]
    return name, table, base_source, digest


def sorted_table(t: Any) -> Any:
    if isinstance(t, dict):
        return sorted((k, sorted_table(v)) for k, v in t.items())
    if isinstance(t, list):
        return [sorted_table(v) for v in t]
    return t


def variant_scenario(base_data: dict, base_source: str, settings: dict[str, Any]):
    """The validated :class:`~hylos.sim.scenario.Scenario` of a variant (as ``--set`` does)."""
    from hylos.errors import ScenarioError
    from hylos.sim.scenario import scenario_from_dict
    from hylos.sim.scenario_overrides import apply_settings

    try:
        return scenario_from_dict(apply_settings(base_data, settings), base_source)
    except ScenarioError as exc:
        raise ScenarioError(str(exc)) from None


#: every file a variant may write in its run folder (as ``hylos simulate``).
def variant_files() -> list[str]:
    from hylos.cli.simulate import FIGURES

    names = [f"log.{fmt}" for fmt in ("csv", "parquet")] + [name for _, name in FIGURES]
    return names + ["video.mp4", "summary.json"]


def run_variant(
    base_data: dict, base_source: str, settings: dict[str, Any], out: Path, command: list[str]
) -> dict[str, Any]:
    """Run one variant into ``out`` (a run folder) as ``hylos simulate`` would; its summary."""
    from hylos.cli import simulate as cli
    from hylos.outputs import RunFolder

    sc = variant_scenario(base_data, base_source, settings)
    if "parquet" in sc.formats:
        cli._require_pyarrow()
    prepared = cli._prepare(sc)
    figures = cli.FIGURES if sc.figure else ()
    args = argparse.Namespace(no_progress=True, no_figure=not sc.figure)
    with RunFolder(out, command, variant_files()) as run:
        summary = cli._run_and_write(sc, run.path, prepared, False, False, figures, args)
        valid = summary.get("valid", True)
        run.complete(
            "complete" if valid else "invalid", None if valid else cli.summary_reason(summary)
        )
    return summary
