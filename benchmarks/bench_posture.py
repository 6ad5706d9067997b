"""Benchmark: optimal-posture solve time (cold / warm-started) and slope-map time (Fig. 8).

Run: ``python benchmarks/bench_posture.py [--out out/bench] [--n 200] [--quick]``.

- Cold: :func:`optimal_posture` from its default start, on ``n`` random slopes (seeded;
  eta_s uniform in [0, 40] deg, theta_s uniform in [0, 360) deg).
- Warm (the on-line case, one control tick later): the terrain under the robot changed by up to
  +-1 deg in slope and heading; x0 = the previous tick's optimum. Reported for the default
  tolerance (1e-10, relative on Phi) and for the on-line setting 1e-6.
- Slope map: nominal, sub-optimal and optimal postures over 0-60 deg x 0-360 deg at
  1 x 5 deg (and coarser grids, to show how the time grows with resolution).
- ``--vehicles quadruped examples/vehicles/rover6.urdf``: each vehicle's map (grid
  ``--vehicle-grid``, default 4 x 20 deg) against the earlier map settings, same process.
- Real time (issue 14): warm solves along a drive whose slope and heading change a little each
  tick (x0 = the previous tick's answer) and cold solves at 5-40 deg x 0-90 deg, with the
  compiled SQP (:mod:`hylos.posture.sqp`), with scipy's SLSQP on the same exact gradients
  (the reference path) and with SLSQP on finite differences, same process: CPU median, p95,
  max and their ratios; also warm with a 10 ms budget.
  ``--realtime-only`` runs this part alone.
- Generic vehicles' chain (always the quadruped, plus ``--vehicles``): one batched evaluation
  of Phi with the compiled kinematic tree against MuJoCo's chain() (and, with ``--vehicles``,
  one optimal solve each way), CPU time, same process.

One core: set OMP/OPENBLAS/MKL threads to 1 before numpy is imported.
"""

from __future__ import annotations

import os

for _var in ("OMP_NUM_THREADS", "OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS"):
    os.environ.setdefault(_var, "1")

import argparse  # noqa: E402
import json  # noqa: E402
import math  # noqa: E402
import platform  # noqa: E402
import time  # noqa: E402
from pathlib import Path  # noqa: E402

import numpy as np  # noqa: E402

from hylos.analysis import slope_terrain  # noqa: E402
from hylos.model.hylos_closed_form import HylosClosedForm  # noqa: E402
from hylos.posture.optimal import (  # noqa: E402
    default_clearance,
    default_posture_bounds,
    optimal_posture,
)
from hylos.posture.slope_map import slope_map  # noqa: E402


def _stats(times: list[float]) -> dict:
    a = np.asarray(times) * 1e3
    return {
        "median_ms": float(np.median(a)),
        "p95_ms": float(np.percentile(a, 95)),
        "max_ms": float(a.max()),
        "n": int(a.size),
    }


def bench_optimizer(n: int, seed: int = 0) -> dict:
    """Cold and warm solves on ``n`` random slopes (module docstring), CPU time."""
    v = HylosClosedForm()
    bounds, clearance = default_posture_bounds(v), default_clearance(v)  # computed once, on-line
    rng = np.random.default_rng(seed)
    cold_t, warm_t, warm6_t = [], [], []
    cold_it, warm_it, warm6_it = [], [], []
    not_converged = {"cold": 0, "warm": 0, "warm_1e-6": 0}
    for _ in range(n):
        eta = rng.uniform(0, math.radians(40))
        th = rng.uniform(0, 2 * math.pi)
        t0 = time.process_time()
        cold = optimal_posture(v, slope_terrain(eta), th, bounds=bounds, clearance=clearance)
        cold_t.append(time.process_time() - t0)
        cold_it.append(cold.iterations)
        not_converged["cold"] += not cold.converged
        eta2 = min(max(eta + rng.uniform(-1, 1) * math.radians(1), 0.0), math.radians(41))
        th2 = th + rng.uniform(-1, 1) * math.radians(1)
        for tol, times, its, key in (
            (1e-10, warm_t, warm_it, "warm"),
            (1e-6, warm6_t, warm6_it, "warm_1e-6"),
        ):
            t0 = time.process_time()
            warm = optimal_posture(
                v, slope_terrain(eta2), th2, x0=cold.p, bounds=bounds, clearance=clearance,
                tolerance=tol,
            )  # fmt: skip
            times.append(time.process_time() - t0)
            its.append(warm.iterations)
            not_converged[key] += not warm.converged
    return {
        "cold": {**_stats(cold_t), "median_iterations": float(np.median(cold_it))},
        "warm": {**_stats(warm_t), "median_iterations": float(np.median(warm_it))},
        "warm_tol_1e-6": {**_stats(warm6_t), "median_iterations": float(np.median(warm6_it))},
        "not_converged": not_converged,
    }


def drive_terrains(n_ticks: int, seed: int = 0) -> list[tuple[float, float]]:
    """(slope, heading) [rad] of a drive: both change a little each tick (slope 5-40 deg,
    up to 0.3 deg per tick; heading up to 1 deg per tick), seeded."""
    rng = np.random.default_rng(seed)
    eta, th = math.radians(20.0), 0.0
    out = []
    for _ in range(n_ticks):
        eta = min(
            max(eta + math.radians(rng.uniform(-0.3, 0.3)), math.radians(5)), math.radians(40)
        )
        th += math.radians(rng.uniform(-1.0, 1.0))
        out.append((eta, th))
    return out


#: the solver paths of the real-time set: (label, exact gradients, compiled SQP)
REALTIME_PATHS = (
    ("compiled_sqp", True, True),
    ("slsqp", True, False),
    ("finite_differences", False, False),
)


def bench_realtime(n_ticks: int, n_cold: int, budget_s: float | None = None, paths=None) -> dict:
    """Warm solves along :func:`drive_terrains` (x0 = the previous tick's answer) and cold
    solves at random slopes, for each of ``paths`` (default :data:`REALTIME_PATHS`: the
    compiled SQP, scipy's SLSQP with the same exact gradients, SLSQP with finite differences),
    in this process; times [ms] and Phi of each."""
    import hylos.posture.local_solvers as local
    import hylos.posture.optimal_problem as problem

    v = HylosClosedForm()
    bounds, clearance = default_posture_bounds(v), default_clearance(v)
    drive = drive_terrains(n_ticks)
    rng = np.random.default_rng(1)
    colds = [(rng.uniform(math.radians(5), math.radians(40)), rng.uniform(0, math.pi / 2))
             for _ in range(n_cold)]  # fmt: skip
    out: dict = {}
    optimal_posture(v, slope_terrain(0.3), 0.3)  # loads the compiled kernels
    for label, exact, compiled in REALTIME_PATHS if paths is None else paths:
        problem.EXACT_GRADIENTS, local.COMPILED_SQP = exact, compiled
        try:
            warm_t, warm_cpu, warm_phi, not_conv = [], [], [], 0
            p = optimal_posture(v, slope_terrain(drive[0][0]), drive[0][1]).p
            for eta, th in drive:
                t0, c0 = time.perf_counter(), time.process_time()
                res = optimal_posture(
                    v, slope_terrain(eta), th, x0=p, bounds=bounds, clearance=clearance,
                    **({} if budget_s is None else {"time_budget": budget_s}),
                )  # fmt: skip
                warm_t.append(time.perf_counter() - t0)
                warm_cpu.append(time.process_time() - c0)
                warm_phi.append(res.phi)
                not_conv += not res.converged
                p = res.p
            cold_t, cold_cpu, cold_phi = [], [], []
            for eta, th in colds:
                t0, c0 = time.perf_counter(), time.process_time()
                res = optimal_posture(v, slope_terrain(eta), th, bounds=bounds, clearance=clearance)
                cold_t.append(time.perf_counter() - t0)
                cold_cpu.append(time.process_time() - c0)
                cold_phi.append(res.phi)
        finally:
            problem.EXACT_GRADIENTS, local.COMPILED_SQP = True, True
        out[label] = {
            "warm": _stats(warm_t), "cold": _stats(cold_t), "warm_not_converged": not_conv,
            "warm_cpu": _stats(warm_cpu), "cold_cpu": _stats(cold_cpu),
            "warm_phi": warm_phi, "cold_phi": cold_phi,
        }  # fmt: skip
    if paths is not None:
        return out
    fast, ref, fd = out["compiled_sqp"], out["slsqp"], out["finite_differences"]
    stats = ("median_ms", "p95_ms", "max_ms")
    out["ratios"] = {  # the reference SLSQP path's CPU time over the compiled SQP's
        f"{case}_{stat}": ref[f"{case}_cpu"][stat] / fast[f"{case}_cpu"][stat]
        for case in ("warm", "cold") for stat in stats
    }  # fmt: skip
    out["fd_ratios"] = {  # finite differences over exact gradients, both SLSQP
        f"{case}_{stat}": fd[f"{case}_cpu"][stat] / ref[f"{case}_cpu"][stat]
        for case in ("warm", "cold") for stat in stats
    }  # fmt: skip
    rel = [abs(a - b) / b for key in ("warm_phi", "cold_phi")
           for a, b in zip(fast[key], ref[key], strict=True)]  # fmt: skip
    out["sqp_vs_slsqp_phi_max_rel"] = float(max(rel))
    out["cold_phi_lower_share"] = float(
        np.mean(np.asarray(ref["cold_phi"]) < np.asarray(fd["cold_phi"]) * (1 - 1e-6))
    )
    return out


def drive_cpu(n_ticks: int = 100, n_cold: int = 10) -> dict:
    """CPU time [ms] of warm solves along :func:`drive_terrains` and of cold solves, with the
    public API only (so that another source tree's solver runs it too, see --against)."""
    v = HylosClosedForm()
    bounds, clearance = default_posture_bounds(v), default_clearance(v)
    drive = drive_terrains(n_ticks)
    p = optimal_posture(v, slope_terrain(drive[0][0]), drive[0][1]).p
    warm, warm_phi = [], []
    for eta, th in drive:
        c0 = time.process_time()
        res = optimal_posture(v, slope_terrain(eta), th, x0=p, bounds=bounds, clearance=clearance)
        warm.append(time.process_time() - c0)
        p, _ = res.p, warm_phi.append(res.phi)
    rng = np.random.default_rng(1)
    cold, cold_phi = [], []
    for _ in range(n_cold):
        eta, th = rng.uniform(math.radians(5), math.radians(40)), rng.uniform(0, math.pi / 2)
        c0 = time.process_time()
        res = optimal_posture(v, slope_terrain(eta), th, bounds=bounds, clearance=clearance)
        cold.append(time.process_time() - c0)
        cold_phi.append(res.phi)
    return {"warm_cpu": _stats(warm), "cold_cpu": _stats(cold),
            "warm_phi_mean": float(np.mean(warm_phi)), "cold_phi": cold_phi}  # fmt: skip


def against(src_roots: list[Path], rounds: int = 2) -> list[dict]:
    """:func:`drive_cpu` in a fresh process per source tree (``ROOT/src`` first on the path),
    alternating ``rounds`` times: this tree's solver against another one (e.g. main's)."""
    import subprocess
    import sys

    here = Path(__file__).resolve().parent
    code = "import json, bench_posture as b; print(json.dumps(b.drive_cpu()))"
    out = []
    for _ in range(rounds):
        for root in src_roots:
            env = dict(os.environ, PYTHONPATH=f"{root / 'src'}{os.pathsep}{here}")
            r = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                               env=env, check=True)  # fmt: skip
            out.append({"src": str(root), **json.loads(r.stdout.strip().splitlines()[-1])})
    return out


def _print_realtime(realtime: dict, budget: dict, ticks: int) -> None:
    n_cold = realtime["compiled_sqp"]["cold"]["n"]
    print(f"real-time optimal posture (Hylos closed form): {ticks} warm ticks along a drive, "
          f"{n_cold} cold solves; same process, CPU time")  # fmt: skip
    print(f"{'case (CPU ms)':<34s} {'median':>8s} {'p95':>8s} {'max':>8s}  (wall median / max)")
    labels = (("compiled_sqp", "compiled SQP"), ("slsqp", "SLSQP, exact gradients"),
              ("finite_differences", "SLSQP, finite differences"))  # fmt: skip
    for key, label in labels:
        for case in ("warm", "cold"):
            st, cpu = realtime[key][case], realtime[key][case + "_cpu"]
            name = f"{label}, {case}"
            print(f"{name:<34s} {cpu['median_ms']:8.2f} {cpu['p95_ms']:8.2f} {cpu['max_ms']:8.2f}"
                  f"  ({st['median_ms']:.2f} / {st['max_ms']:.2f})")  # fmt: skip
    st, cpu = budget["warm"], budget["warm_cpu"]
    name = "compiled SQP, warm, 10 ms budget"
    print(f"{name:<34s} {cpu['median_ms']:8.2f} {cpu['p95_ms']:8.2f} {cpu['max_ms']:8.2f}"
          f"  ({st['median_ms']:.2f} / {st['max_ms']:.2f})")  # fmt: skip
    for key, text in (("ratios", "SLSQP / compiled SQP"), ("fd_ratios", "FD / exact (SLSQP)")):
        r = realtime[key]
        vals = [r[f"{c}_{s}"] for c in ("warm", "cold") for s in ("median_ms", "p95_ms", "max_ms")]
        print(
            text
            + ": warm median x{:.1f}, p95 x{:.1f}, max x{:.1f}; cold median x{:.1f}, "
            "p95 x{:.1f}, max x{:.1f}".format(*vals)
        )
    print(
        f"warm not converged: compiled SQP {realtime['compiled_sqp']['warm_not_converged']}, "
        f"SLSQP {realtime['slsqp']['warm_not_converged']}, FD "
        f"{realtime['finite_differences']['warm_not_converged']}; largest relative Phi "
        f"difference compiled SQP vs SLSQP {realtime['sqp_vs_slsqp_phi_max_rel']:.1e}"
    )
    print()


def bench_slope_map(grids: list[tuple[float, float]]) -> list[dict]:
    v = HylosClosedForm()
    out = []
    for res_deg, head_deg in grids:
        t0 = time.perf_counter()
        m = slope_map(
            v, resolution=math.radians(res_deg), heading_resolution=math.radians(head_deg)
        )
        total = time.perf_counter() - t0
        out.append(
            {
                "resolution_deg": res_deg,
                "heading_resolution_deg": head_deg,
                "grid_points": int(m.slopes.size * m.headings.size),
                "total_s": total,
                "per_posture_s": m.compute_time,
            }
        )
    return out


def _timed_map(vehicle, **kwargs) -> tuple[dict, object]:
    t0, c0 = time.perf_counter(), time.process_time()
    m = slope_map(vehicle, **kwargs)
    wall, cpu = time.perf_counter() - t0, time.process_time() - c0
    return {"wall_s": wall, "cpu_s": cpu, "per_posture_s": m.compute_time}, m


def bench_vehicle_maps(names: list[str], res_deg: float, head_deg: float) -> list[dict]:
    """The slope map of each vehicle at (res_deg x head_deg) with the map settings (mirror
    found geometrically, warm starts kept when admissible, chains stopped once every limit is
    known) and with the earlier ones (every heading, seeds after every stalled warm start,
    every slope), in the same process; the limits of both compared."""
    from hylos.model.registry import get_vehicle

    grid = {"resolution": math.radians(res_deg), "heading_resolution": math.radians(head_deg)}
    out = []
    for name in names:
        v = get_vehicle(name)
        new, m_new = _timed_map(v, **grid)
        old, m_old = _timed_map(
            v, mirror=False, stop_early=False, optimizer_options={"multistart": None}, **grid
        )
        diff = {
            crit: float(np.degrees(np.max(np.abs(m_new.limits[crit] - m_old.limits[crit]))))
            for crit in m_new.limits
        }
        out.append(
            {
                "vehicle": v.name,
                "grid_deg": [res_deg, head_deg],
                "map": new,
                "baseline": old,
                "speedup_wall": old["wall_s"] / new["wall_s"],
                "max_limit_change_deg": diff,
            }
        )
    return out


def bench_generic_chain(names: list[str], solve: bool) -> list[dict]:
    """One evaluation of Phi's batch (the inverse model of 15 postures, as a central-difference
    gradient asks, then their criteria) with the compiled kinematic tree
    (hylos.posture.fast_chain) against the vehicle's MuJoCo chain() it replaced, same process;
    with ``solve``, one optimal_posture solve (15 deg, heading 90 deg) each way too."""
    from hylos.model.registry import get_vehicle
    from hylos.posture.fast_chain import posture_chain
    from hylos.posture.optimal import PostureProblem

    out = []
    for name in names:
        v = get_vehicle(name)
        fast = posture_chain(v)
        terrain = slope_terrain(math.radians(15.0))
        bounds, clearance = default_posture_bounds(v), default_clearance(v)
        row = {"vehicle": v.name, "compiled": fast is not v.chain}
        for label, chain in (("compiled", fast), ("mujoco", v.chain)):
            v.__dict__["_posture_chain"] = chain
            prob = PostureProblem(
                v, terrain, np.zeros(2), math.radians(90.0), 1.0, 1.0, "exact", "force-angle",
                False, clearance,
            )  # fmt: skip
            p0 = optimal_posture(v, slope_terrain(0.0), 0.0, bounds=bounds, clearance=clearance,
                                 max_iterations=1).p  # fmt: skip
            prob.with_gradient(p0)  # the warm start, then time
            t0 = time.process_time()
            reps = 5
            for _ in range(reps):
                prob.with_gradient(p0)
            row[f"{label}_evaluation_ms"] = 1e3 * (time.process_time() - t0) / reps
            if solve:
                t0 = time.process_time()
                res = optimal_posture(
                    v, terrain, math.radians(90.0), bounds=bounds, clearance=clearance,
                    tolerance=1e-6,
                )  # fmt: skip
                row[f"{label}_solve_cpu_s"] = time.process_time() - t0
                row[f"{label}_solve_phi"] = res.phi
        v.__dict__["_posture_chain"] = fast
        row["evaluation_speedup"] = row["mujoco_evaluation_ms"] / row["compiled_evaluation_ms"]
        if solve:
            row["solve_speedup"] = row["mujoco_solve_cpu_s"] / row["compiled_solve_cpu_s"]
        out.append(row)
    return out


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", type=Path, default=Path("out/bench"))
    ap.add_argument("--n", type=int, default=200, help="random slopes for the solver timing")
    ap.add_argument("--quick", action="store_true", help="n = 20 and coarse maps only")
    ap.add_argument(
        "--vehicles",
        nargs="*",
        default=[],
        help="also time these vehicles' maps (names or model files) against the earlier settings",
    )
    ap.add_argument(
        "--vehicle-grid", type=float, nargs=2, default=(4.0, 20.0), metavar=("SLOPE", "HEADING")
    )
    ap.add_argument("--ticks", type=int, default=200, help="warm ticks of the real-time drive")
    ap.add_argument("--realtime-only", action="store_true", help="only the real-time section")
    ap.add_argument(
        "--against", type=Path, default=None, metavar="ROOT",
        help="also run the drive with the solver of another source tree ROOT (ROOT/src), "
        "alternating processes, CPU time",
    )  # fmt: skip
    args = ap.parse_args(argv)
    n = 20 if args.quick else args.n
    ticks = 50 if args.quick else args.ticks
    realtime = bench_realtime(ticks, max(ticks // 10, 5))
    budget = bench_realtime(ticks, 1, budget_s=0.010, paths=[REALTIME_PATHS[0]])["compiled_sqp"]
    _print_realtime(realtime, budget, ticks)
    compared = []
    if args.against is not None:
        mine = Path(__file__).resolve().parents[1]
        compared = against([args.against.resolve(), mine])
        for r in compared:
            w, c = r["warm_cpu"], r["cold_cpu"]
            print(f"{r['src']}: CPU ms warm {w['median_ms']:.2f} / {w['p95_ms']:.2f} / "
                  f"{w['max_ms']:.2f}, cold {c['median_ms']:.2f} / {c['p95_ms']:.2f} / "
                  f"{c['max_ms']:.2f} (median / p95 / max); warm mean Phi "
                  f"{r['warm_phi_mean']:.4f}")  # fmt: skip
    if args.realtime_only:
        args.out.mkdir(parents=True, exist_ok=True)
        path = args.out / "bench_posture_realtime.json"
        path.write_text(json.dumps({"machine": platform.platform(), "realtime": realtime,
                                    "warm_budget_10ms": budget, "against": compared},
                                   indent=2))  # fmt: skip
        print(f"\nwrote {path}")
        return 0
    grids = [(4.0, 20.0), (2.0, 10.0)] + ([] if args.quick else [(1.0, 5.0)])

    opt = bench_optimizer(n)
    maps = bench_slope_map(grids)

    print(f"optimal posture (Hylos closed form, default solver), {n} random slopes, one core, CPU")
    print(f"{'case':<22s} {'median ms':>10s} {'p95 ms':>10s} {'max ms':>10s} {'iters':>7s}")
    for key, label in (
        ("cold", "cold start"),
        ("warm", "warm, tol 1e-10"),
        ("warm_tol_1e-6", "warm, tol 1e-6"),
    ):
        s = opt[key]
        print(
            f"{label:<22s} {s['median_ms']:10.2f} {s['p95_ms']:10.2f} {s['max_ms']:10.2f} "
            f"{s['median_iterations']:7.1f}"
        )
    print(f"not converged: {opt['not_converged']}")
    print()
    print("slope map, 0-60 deg x 0-360 deg, postures nominal + suboptimal + optimal")
    print(
        f"{'grid':<12s} {'points':>7s} {'total s':>9s} {'nominal':>9s} {'subopt':>9s} "
        f"{'optimal':>9s}"
    )
    for r in maps:
        t = r["per_posture_s"]
        grid = f"{r['resolution_deg']:g} x {r['heading_resolution_deg']:g}"
        print(
            f"{grid:<12s} {r['grid_points']:7d} {r['total_s']:9.2f} {t['nominal']:9.3f} "
            f"{t['suboptimal']:9.3f} {t['optimal']:9.2f}"
        )
    chains = bench_generic_chain(["quadruped", *args.vehicles], solve=bool(args.vehicles))
    print()
    print("generic vehicles: compiled kinematic tree vs MuJoCo chain() in the posture solvers")
    for r in chains:
        line = (
            f"{r['vehicle']}: one evaluation of Phi (15 postures) {r['compiled_evaluation_ms']:.1f}"
            f" ms vs {r['mujoco_evaluation_ms']:.1f} ms CPU: x{r['evaluation_speedup']:.1f}"
        )
        if "solve_speedup" in r:
            line += (
                f"; a solve {r['compiled_solve_cpu_s']:.2f} s vs {r['mujoco_solve_cpu_s']:.2f} s"
                f" CPU: x{r['solve_speedup']:.1f}"
            )
        print(line)
    vehicle_maps = bench_vehicle_maps(args.vehicles, *args.vehicle_grid)
    for r in vehicle_maps:
        print(
            f"{r['vehicle']} map {r['grid_deg'][0]:g} x {r['grid_deg'][1]:g} deg: "
            f"{r['map']['wall_s']:.1f} s wall ({r['map']['cpu_s']:.1f} s CPU), earlier settings "
            f"{r['baseline']['wall_s']:.1f} s: x{r['speedup_wall']:.2f}; largest limit change "
            + ", ".join(f"{c} {d:.3g} deg" for c, d in r["max_limit_change_deg"].items())
        )
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "bench_posture.json"
    path.write_text(
        json.dumps(
            {
                "machine": platform.platform(),
                "python": platform.python_version(),
                "optimizer": opt,
                "slope_map": maps,
                "vehicle_maps": vehicle_maps,
                "generic_chain": chains,
                "realtime": realtime,
                "warm_budget_10ms": budget,
                "goals": {"warm_ms": 5.0, "slope_map_1x5_s": 30.0},
            },
            indent=2,
        )
    )
    print(f"\nwrote {path}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
