"""Running a campaign into a folder: plan, resume, distribute, collect, write the table.

``DIR`` (``--out``) is a run folder of :mod:`hylos.outputs` (locked, ``run.json`` manifest,
atomic files) holding ``campaign.json`` (the plan: every variant's id, settings and single
command), ``results.csv``, ``results.parquet``, the figures, and ``runs/<id>/`` per variant
(its own run folder, plus ``row.json``: its row, written when it finished).

Resume: a variant whose ``runs/<id>/row.json`` exists is not run again (ids are hashes of what
defines the run, :mod:`hylos.campaign.spec`), so a rerun of a finished campaign runs nothing,
and a changed campaign file runs only its new variants (said in one line); rows of variants
no longer planned leave the table (their folders stay). Ctrl-C: the finished rows stay (each
``row.json`` is written as soon as its variant ends); the table of the rows so far is written
and the folder marked interrupted.

Distribution: a local process pool (:func:`run_pool`, ``workers`` processes) or Ray
(:mod:`hylos.campaign.ray_runner`). Results never depend on it: a variant's seed and id come
from its settings only.
"""

from __future__ import annotations

import json
import os
import time
from collections.abc import Callable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

from hylos._workers import worker_signals
from hylos.campaign.results import make_row, write_csv, write_parquet
from hylos.campaign.spec import Campaign, Variant
from hylos.errors import CampaignError
from hylos.outputs import RunFolder, write_json

PLAN_NAME = "campaign.json"
RESULTS_CSV = "results.csv"
RESULTS_PARQUET = "results.parquet"
ROW_NAME = "row.json"
RUNS = "runs"
FINISHED = ("ok", "invalid", "failed")


@dataclass
class Outcome:
    """What a campaign run did: rows (plan order) and counts."""

    rows: list[dict[str, Any]]
    already_done: int
    ran: int
    counts: dict[str, int]
    wall_time_s: float
    files: list[Path] = field(default_factory=list)
    notes: list[str] = field(default_factory=list)
    interrupted: bool = False

    @property
    def all_ok(self) -> bool:
        return all(r["status"] == "ok" for r in self.rows)


def default_workers() -> int:
    """The cores this process may use."""
    try:
        return max(1, len(os.sched_getaffinity(0)))
    except (AttributeError, OSError):  # pragma: no cover - not Linux
        return max(1, os.cpu_count() or 1)


def task_of(campaign: Campaign, variant: Variant, out: Path, ship: bool = False) -> dict:
    return {
        "id": variant.id,
        "study": campaign.study,
        "base_data": campaign.base_data,
        "base_source": campaign.base_source,
        "settings": variant.settings,
        "out": str(out / RUNS / variant.id),
        "command": campaign.command(variant),
        "ship": ship,
    }


def finished_row(out: Path, variant: Variant, retry_failed: bool) -> dict[str, Any] | None:
    """The saved row of ``variant`` if it finished in an earlier run (else None)."""
    path = out / RUNS / variant.id / ROW_NAME
    try:
        row = json.loads(path.read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    if not isinstance(row, dict) or row.get("id") != variant.id:
        return None
    if row.get("status") not in FINISHED or (retry_failed and row["status"] != "ok"):
        return None
    row["variant"] = variant.index  # its place in this plan
    return row


def previous_plan(out: Path) -> dict[str, Any] | None:
    try:
        data = json.loads((out / PLAN_NAME).read_text(encoding="utf-8"))
    except (OSError, ValueError):
        return None
    return data if isinstance(data, dict) else None


def plan_dict(campaign: Campaign) -> dict[str, Any]:
    return {
        "name": campaign.name,
        "campaign_file": campaign.source,
        "campaign_hash": campaign.text_hash,
        "study": campaign.study,
        "scenario": campaign.base,
        "seed": campaign.seed,
        "swept_keys": list(campaign.swept_keys),
        "variants": [
            {
                "variant": v.index,
                "id": v.id,
                "swept": v.swept,
                "settings": v.settings,
                "seed": v.seed,
                "command": campaign.command(v),
            }
            for v in campaign.variants
        ],
    }


def resume_note(campaign: Campaign, out: Path, done: int, prev: dict | None) -> str | None:
    """One line on what an earlier run into ``out`` (its plan ``prev``) left, None for a fresh
    folder."""
    total = len(campaign.variants)
    if prev is None and done == 0:
        return None
    if prev is not None and prev.get("campaign_hash") != campaign.text_hash:
        return (
            f"{out}: the campaign changed since the last run into this folder: re-planned, "
            f"{done} of {total} variants already done, {total - done} to run"
        )
    return f"{out}: resuming: {done} of {total} variants already done, {total - done} to run"


Runner = Callable[[list[dict]], Iterator[dict]]


def run_campaign(
    campaign: Campaign,
    out: str | Path,
    *,
    workers: int | None = None,
    ray_address: str | None = None,
    use_ray: bool = False,
    retry_failed: bool = False,
    command: list[str] | None = None,
    progress=None,
    note: Callable[[str], None] | None = None,
    plot_metrics: list[str] | None = None,
    ship: bool | None = None,
) -> Outcome:
    """Run the variants of ``campaign`` not yet done in ``out``; write the table.

    ``progress``: a :class:`hylos.progress.Progress`-like object (``set_postfix``, ``update``,
    ``set``) or None. ``note(line)`` receives the resume line and notes. ``ship`` (Ray only;
    default: True for a cluster at an address): the workers send their files back instead of
    writing into ``out`` themselves.
    """
    from hylos.campaign import figures as campaign_figures

    t0 = time.perf_counter()
    workers = default_workers() if workers is None else int(workers)
    if workers < 1:
        raise CampaignError(f"--workers {workers}: need at least 1")
    out_names = [PLAN_NAME, RESULTS_CSV, RESULTS_PARQUET]
    out_names += campaign_figures.figure_names(campaign, plot_metrics)
    prev = previous_plan(Path(out))  # read before the folder sets the old files aside
    with RunFolder(out, command or (), out_names) as folder:
        path = folder.path
        rows: dict[str, dict[str, Any]] = {}
        for v in campaign.variants:
            row = finished_row(path, v, retry_failed)
            if row is not None:
                rows[v.id] = row
        line = resume_note(campaign, path, len(rows), prev)
        if line and note:
            note(line)
        write_json(path / PLAN_NAME, plan_dict(campaign))
        todo = [v for v in campaign.variants if v.id not in rows]
        by_id = {v.id: v for v in todo}
        counts = {"ok": 0, "invalid": 0, "failed": 0, "running": 0}
        if progress is not None:
            progress.set(0, len(todo))
        interrupted = False
        ran = 0
        if use_ray:
            from hylos.campaign.ray_runner import run_on_ray

            ship = ray_address is not None if ship is None else ship
            tasks = [task_of(campaign, v, path, ship) for v in todo]
            stream = run_on_ray(tasks, ray_address, workers)
        else:
            tasks = [task_of(campaign, v, path) for v in todo]
            stream = run_pool(tasks, workers)
        try:
            for event in stream:
                if event.get("event") == "running":
                    counts["running"] = event["running"]
                    _show(progress, counts)
                    continue
                variant = by_id[event["id"]]
                if event["status"] == "interrupted":
                    raise KeyboardInterrupt
                if event.get("files") is not None:
                    _write_shipped(path / RUNS / variant.id, event)
                row = make_row(variant, event)
                # a variant that failed before its run began has no folder yet
                (path / RUNS / variant.id).mkdir(parents=True, exist_ok=True)
                write_json(path / RUNS / variant.id / ROW_NAME, row)
                rows[variant.id] = row
                counts[event["status"]] += 1
                ran += 1
                _show(progress, counts)
                if progress is not None:
                    progress.update(1)
        except KeyboardInterrupt:
            interrupted = True
            raise
        finally:
            ordered = [rows[v.id] for v in campaign.variants if v.id in rows]
            files = [write_csv(path / RESULTS_CSV, ordered, campaign.swept_keys)]
            notes = []
            pq = write_parquet(path / RESULTS_PARQUET, ordered, campaign.swept_keys)
            if pq is None:
                notes.append("results.parquet not written: pyarrow is not installed")
            else:
                files.append(pq)
            if not interrupted:
                made, fig_notes = campaign_figures.draw(campaign, ordered, path, plot_metrics)
                files += made
                notes += fig_notes
        total_counts = {k: 0 for k in FINISHED}
        for row in ordered:
            total_counts[row["status"]] = total_counts.get(row["status"], 0) + 1
        bad = total_counts["failed"] + total_counts["invalid"]
        folder.complete("complete", None if not bad else f"{bad} of {len(ordered)} variants not ok")
    return Outcome(
        rows=ordered,
        already_done=len(campaign.variants) - len(todo),
        ran=ran,
        counts=total_counts,
        wall_time_s=time.perf_counter() - t0,
        files=files,
        notes=notes,
        interrupted=interrupted,
    )


def _show(progress, counts: dict[str, int]) -> None:
    if progress is None:
        return
    text = f"ok {counts['ok']}, failed {counts['failed'] + counts['invalid']}"
    progress.set_postfix(f"{text}, running {counts['running']}")


def _write_shipped(folder: Path, event: dict[str, Any]) -> None:
    """Write the files a remote worker sent back (its folder's paths mapped onto ours)."""
    from hylos.outputs import atomic_open

    folder.mkdir(parents=True, exist_ok=True)
    remote = event.get("worker_out", "")
    for name, data in event["files"].items():
        target = folder / name
        if ".." in Path(name).parts or Path(name).is_absolute():
            continue
        target.parent.mkdir(parents=True, exist_ok=True)
        if remote and name.endswith(".json"):
            text = data.decode("utf-8").replace(json.dumps(remote)[1:-1], str(folder))
            data = text.encode("utf-8")
        with atomic_open(target, "wb") as fh:
            fh.write(data)
    summary = event.get("summary") or {}
    if remote and isinstance(summary.get("outputs"), list):
        summary["outputs"] = [str(p).replace(remote, str(folder)) for p in summary["outputs"]]


def pool_context():
    """Forked workers on Linux (they start with the modules the driver loaded while planning,
    no import and no second start-up: measured in benchmarks/bench_campaign.py), spawned
    elsewhere."""
    import multiprocessing
    import sys

    return multiprocessing.get_context("fork" if sys.platform == "linux" else "spawn")


def run_pool(tasks: list[dict], workers: int) -> Iterator[dict]:
    """Run ``tasks`` on a pool of ``workers`` processes (one: in this process); yields each
    answer as it comes and ``{"event": "running", "running": k}`` updates."""
    from hylos.campaign.worker import execute

    if not tasks:
        return
    if workers == 1:
        for task in tasks:
            yield {"event": "running", "running": 1}
            yield execute(task)
        return
    import concurrent.futures as cf

    pool = cf.ProcessPoolExecutor(
        max_workers=min(workers, len(tasks)), mp_context=pool_context(), initializer=worker_signals
    )
    try:
        pending = {pool.submit(execute, task) for task in tasks}
        while pending:
            yield {"event": "running", "running": min(workers, len(pending))}
            done, pending = cf.wait(pending, return_when=cf.FIRST_COMPLETED)
            for future in done:
                yield future.result()
    except BaseException:
        for proc in list(getattr(pool, "_processes", {}).values()):
            proc.terminate()  # our own workers: a Ctrl-C or a SIGTERM ends them too
        pool.shutdown(wait=False, cancel_futures=True)
        raise
    pool.shutdown(wait=True)
