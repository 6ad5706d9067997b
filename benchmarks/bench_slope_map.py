"""Benchmark: the default slope map (0-60 deg x 1 deg, headings every 5 deg, three postures)
of the generic vehicles, whose optimal posture map is the cost (issue 11 item 5: <= 60 s).

Baseline in the same process: the optimal posture's chains of three headings (0, 90, 150 deg,
every slope) as session 12 solved them (the start extrapolated from the two previous optima,
checked at every slope from the previous one, every slope's warm solves with the full budget:
``optimal_map.MAP_SCOUT_EVERY = 1``, ``MAP_PAST_CONTROLLABILITY = False``) against the
default (the check every other slope, short warm solves past the controllability limit), both
with forward differences in the warm solves, on the compiled pipeline; ``subset_phi_*``: how
the optimum's Phi of the new chains compares cell by cell (other paths through a rugged Phi:
other local minima, either way); ``subset_limits_max_diff_deg``: the largest difference [deg] of
the three limits of any heading.
Then the whole default map with the compiled pipeline: serial (``workers=1``, CPU
seconds of this process) and on the process pool (``workers=None``: wall seconds, and the
CPU of this process plus its reaped workers). Wall times depend on the load of the machine
(``os.getloadavg()`` is recorded). ``--quick``: the whole map of the quadruped and rover6
only, and the subset of all but quad_steer (whose three headings take ~3 min of CPU).
"""

from __future__ import annotations

import argparse
import math
import os
import resource
import time
from pathlib import Path

import numpy as np
from _common import table, write

from hylos.model.registry import get_vehicle
from hylos.posture import optimal_map
from hylos.posture.optimal import default_clearance, default_posture_bounds
from hylos.posture.optimal_map import WORKSPACE_TOLERANCE, heading_chains
from hylos.posture.slope_grid import first_crossing
from hylos.posture.slope_map import MAP_TOLERANCE, slope_map
from hylos.warmup import warm_kernels

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
VEHICLES = {
    "quadruped": "quadruped",
    "rover6": str(ZOO / "rover6.urdf"),
    "slider4": str(ZOO / "slider4.xml"),
    "quad_steer": str(ZOO / "quad_steer.xml"),
}
SUBSET_HEADINGS = (0.0, 90.0, 150.0)  # [deg]


def cpu_children() -> float:
    """CPU seconds [user + system] of this process and its reaped children."""
    own = resource.getrusage(resource.RUSAGE_SELF)
    kids = resource.getrusage(resource.RUSAGE_CHILDREN)
    return own.ru_utime + own.ru_stime + kids.ru_utime + kids.ru_stime


#: the session-12 settings of the chain (the baseline) and today's defaults
EARLIER = {"MAP_SCOUT_EVERY": 1, "MAP_PAST_CONTROLLABILITY": False}
DEFAULT = {name: getattr(optimal_map, name) for name in EARLIER}


def subset(vehicle, settings: dict) -> tuple[float, list]:
    """CPU seconds of the optimal chains of SUBSET_HEADINGS (serial) and the chains."""
    for name, value in settings.items():
        setattr(optimal_map, name, value)
    slopes = np.radians(np.arange(61.0))
    opts = dict(
        bounds=default_posture_bounds(vehicle), clearance=default_clearance(vehicle),
        tolerance=MAP_TOLERANCE,
    )  # fmt: skip
    t0 = time.process_time()
    chains = heading_chains(
        vehicle, slopes, np.radians(SUBSET_HEADINGS), vehicle.friction, opts, workers=1
    )
    return time.process_time() - t0, chains


def limits_difference(a: list, b: list, friction: float) -> float:
    """The largest difference [deg] between the stability, controllability and workspace limits
    of chains a and b, over their headings (0: the same limits)."""
    slopes = np.radians(np.arange(61.0))
    return max(
        math.degrees(
            float(np.max(np.abs(first_crossing(slopes, va)[0] - first_crossing(slopes, vb)[0])))
        )
        for ca, cb in zip(a, b, strict=True)
        for va, vb in (
            (ca.margin, cb.margin),
            (friction - ca.rho_max, friction - cb.rho_max),
            (ca.workspace + WORKSPACE_TOLERANCE, cb.workspace + WORKSPACE_TOLERANCE),
        )
    )


def phi_ratios(a: list, b: list) -> dict:
    """Phi of chains b over a where both are admissible: the largest, smallest and mean log
    ratio, and the cells admissible in a but not in b."""
    pa, pb = np.concatenate([c.phi for c in a]), np.concatenate([c.phi for c in b])
    ok = np.isfinite(pa) & np.isfinite(pb)
    r = pb[ok] / pa[ok]
    lost = int(np.sum(np.isfinite(pa) & ~np.isfinite(pb)))
    return dict(
        subset_phi_max_ratio=float(r.max()), subset_phi_min_ratio=float(r.min()),
        subset_phi_mean_log=float(np.mean(np.log(r))), subset_cells_lost=lost,
    )  # fmt: skip


def main() -> None:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/bench", help="folder for the JSON results")
    ap.add_argument("--quick", action="store_true", help="whole maps of quadruped, rover6 only")
    args = ap.parse_args()
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    warm_kernels()  # every kernel compiled (or loaded) before timing
    rows = []
    for name, spec in VEHICLES.items():
        if args.quick and name == "quad_steer":
            continue
        vehicle = get_vehicle(spec)
        row: dict = {"vehicle": name, "load_start": os.getloadavg()[0]}
        t_earlier, ref = subset(vehicle, EARLIER)
        t_default, fast = subset(vehicle, DEFAULT)
        row.update(subset_earlier_cpu_s=t_earlier, subset_default_cpu_s=t_default)
        row.update(subset_ratio=t_earlier / t_default, **phi_ratios(ref, fast))
        row["subset_limits_max_diff_deg"] = limits_difference(ref, fast, vehicle.friction)
        if not args.quick or name in ("quadruped", "rover6"):
            t0 = time.process_time()
            serial = slope_map(vehicle, workers=1)
            row["map_serial_cpu_s"] = time.process_time() - t0
            row["map_optimal_cpu_s"] = serial.compute_time["optimal"]
            c0, w0 = cpu_children(), time.perf_counter()
            pool = slope_map(vehicle)
            row["map_pool_wall_s"] = time.perf_counter() - w0
            row["map_pool_cpu_s"] = cpu_children() - c0
            row["map_pool_same"] = all(
                np.array_equal(serial.limits[c], pool.limits[c], equal_nan=True)
                for c in serial.limits
            )
            lim = serial.limits["controllability"][serial.postures.index("optimal")]
            row["optimal_controllability_min_deg"] = math.degrees(float(np.min(lim)))
        row["load_end"] = os.getloadavg()[0]
        rows.append(row)
        print(row, flush=True)
    print(
        table(
            rows,
            [
                ("vehicle", "vehicle", "s"),
                ("subset_earlier_cpu_s", "3 headings session 12", ".2f"),
                ("subset_default_cpu_s", "3 headings now", ".2f"),
                ("subset_ratio", "ratio", ".2f"),
                ("subset_phi_max_ratio", "Phi ratio max", ".3f"),
                ("subset_phi_mean_log", "mean log", ".4f"),
                ("subset_limits_max_diff_deg", "limits max diff deg", ".2g"),
                ("map_serial_cpu_s", "map CPU serial", ".1f"),
                ("map_pool_wall_s", "map wall pool", ".1f"),
                ("map_pool_cpu_s", "map CPU pool", ".1f"),
                ("load_end", "load", ".1f"),
            ],
        )
    )
    print("wrote", write(out, "slope_map", rows))


if __name__ == "__main__":
    main()
