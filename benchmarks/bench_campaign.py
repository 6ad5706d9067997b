"""Benchmark: a campaign on the process pool against one worker, and the per-variant overhead.

Run ``python benchmarks/bench_campaign.py [--out DIR] [--quick]``. Prints a table and writes
``bench_campaign.json`` under DIR (default out/bench).

Two campaigns, each measured in this process with one worker and then with the pool (warm:
``hylos.warmup.warm_kernels`` and a first variant run before timing, so every kernel is in the
cache and loaded):

* ``slope-map``: a design study (``study = "slope-map"``), the three postures' Fig. 8 limits
  on a coarse grid for l_y x l_1 (about a second of CPU per variant): the work a campaign is
  for, where the speed-up is measured;
* ``simulate``: 2 controllers x headings of ``paper-exp-slopes`` on the kinematic engine, each
  run a few hundredths of a second: almost nothing but overhead, where it is measured.

Rows: ``one worker`` is ``run_campaign(workers=1)`` (the variants one after the other in this
process, no pool), the baseline; ``pool`` is ``run_campaign(workers=W)``, W = the cores
available (the workers' start-up included). Speed-up = baseline wall / pool wall (goal: >= 1.7
on 2 cores); overhead per variant = (baseline wall - the sum of the variants' own run times) /
variants, with a run's own time the simulation's ``wall_time_s`` (simulate) or the map's
``compute_time_s`` (slope map): scenario loading and checks, vehicle and controller, the log,
summary and manifests, the row and the table (goal <= 0.2 s).

The machine is shared: beside each row, its load average and the speed-up the same pool
gives a pure-Python CPU burn at that moment (``machine``: 2.0 on two idle cores, less when
other processes hold the cores); ``efficiency`` = speed-up / machine speed-up.
"""

from __future__ import annotations

import argparse
import os
import shutil
import tempfile
import time
from pathlib import Path

from _common import table, write

from hylos.campaign import campaign_from_dict, run_campaign
from hylos.campaign.runner import default_workers


def simulate_campaign(n_headings: int, duration: float):
    headings = [round(360.0 * k / n_headings, 6) for k in range(n_headings)]
    return campaign_from_dict(
        {
            "scenario": "paper-exp-slopes",
            "seed": 0,
            "set": {"duration": duration, "sim.engine": "kinematic"},
            "grid": {"controller.type": ["none", "suboptimal"], "motion.heading_deg": headings},
        }
    )


def _burn(n: int) -> int:
    s = 0
    for i in range(n):
        s += i
    return s


def machine_speedup(workers: int, n: int = 3_000_000) -> float:
    """Serial time / pool time of ``workers`` pure-Python burns: what the cores give now."""
    from hylos.campaign.runner import pool_context

    t0 = time.perf_counter()
    for _ in range(workers):
        _burn(n)
    serial = time.perf_counter() - t0
    with pool_context().Pool(workers) as pool:
        t0 = time.perf_counter()
        pool.map(_burn, [n] * workers)
        parallel = time.perf_counter() - t0
    return serial / parallel


def slope_map_campaign(n_gauges: int):
    gauges = [round(0.10 + 0.15 * k / max(n_gauges - 1, 1), 6) for k in range(n_gauges)]
    return campaign_from_dict(
        {
            "study": "slope-map",
            "set": {"slope_map.resolution_deg": 4.0, "slope_map.heading_resolution_deg": 30.0},
            "grid": {"vehicle.l_y": gauges, "vehicle.l_1": [0.18, 0.22]},
        }
    )


def timed(c, folder: Path, workers: int) -> tuple[float, float]:
    """(wall [s], sum of the runs' own wall times [s]) of a fresh campaign run."""
    shutil.rmtree(folder, ignore_errors=True)
    t0 = time.perf_counter()
    outcome = run_campaign(c, folder, workers=workers)
    wall = time.perf_counter() - t0
    if not outcome.all_ok:
        bad = [r["error"] for r in outcome.rows if r["status"] != "ok"]
        raise SystemExit(f"benchmark campaign failed: {bad[:3]}")
    own = "wall_time_s" if c.study == "simulate" else "compute_time_s"
    runs = sum(float(r[own]) for r in outcome.rows)
    return wall, runs


def main() -> None:
    parser = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    parser.add_argument("--out", default="out/bench")
    parser.add_argument("--quick", action="store_true", help="fewer, shorter variants")
    args = parser.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    n_headings, duration = (4, 4.0) if args.quick else (8, 10.0)
    n_gauges = 2 if args.quick else 4
    workers = default_workers()
    tmp = Path(tempfile.mkdtemp(prefix="bench-campaign-"))
    rows = []
    try:
        # every kernel compiled and in the cache first, as make's install step does (else the
        # in-process baseline runs while the posture kernel compiles in the background, with
        # finite differences, and the pool, started later, finds it cached)
        from hylos.warmup import warm_kernels

        warm_kernels()
        timed(simulate_campaign(1, 1.0), tmp / "warm", 1)  # compiled kernels in this process
        for name, c in (
            ("slope-map", slope_map_campaign(n_gauges)),
            ("simulate", simulate_campaign(n_headings, duration)),
        ):
            load = os.getloadavg()[0]
            calibration = machine_speedup(workers)
            one_wall, one_runs = timed(c, tmp / f"{name}-one", 1)
            pool_wall, pool_runs = timed(c, tmp / f"{name}-pool", workers)
            n = len(c.variants)
            rows.append(
                {
                    "campaign": name,
                    "variants": n,
                    "one_wall_s": one_wall,
                    "pool_wall_s": pool_wall,
                    "workers": workers,
                    "speedup": one_wall / pool_wall,
                    "overhead_s": (one_wall - one_runs) / n,
                    "load": load,
                    "machine_speedup": calibration,
                    "efficiency": one_wall / pool_wall / calibration,
                }
            )
    finally:
        shutil.rmtree(tmp, ignore_errors=True)
    print(
        table(
            rows,
            [
                ("campaign", "campaign", "s"),
                ("variants", "variants", "d"),
                ("one_wall_s", "1 worker [s]", ".2f"),
                ("pool_wall_s", "pool [s]", ".2f"),
                ("workers", "pool workers", "d"),
                ("speedup", "speed-up", ".2f"),
                ("overhead_s", "overhead/var [s]", ".3f"),
                ("load", "load average", ".2f"),
                ("machine_speedup", "machine", ".2f"),
                ("efficiency", "efficiency", ".2f"),
            ],
        )
    )
    print(
        "goals: speed-up >= 1.7 on 2 cores (slope-map row), overhead per variant <= 0.2 s; the "
        "load average is that of the whole machine when the row started"
    )
    path = write(out, "bench_campaign", rows, {"simulate_duration_s": duration})
    print(f"wrote {path}")


if __name__ == "__main__":
    main()
