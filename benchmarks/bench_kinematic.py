"""Benchmark: the kinematic engine per vehicle and terrain type, compiled against NumPy.

Run ``python benchmarks/bench_kinematic.py [--out DIR] [--quick] [--rounds N] [--vehicle NAME
...] [--terrain NAME ...]``. Prints a table and writes ``bench_kinematic.json`` under DIR
(default out/bench).

Rows: vehicle (Hylos' closed form, the built-in quadruped, Hylos on the MuJoCo backend, and two
zoo vehicles: examples/vehicles/rover6.urdf, six wheels, and slider4.xml, four wheels on lift
slides; else the first file there that loads) x terrain
type (a 10 deg plane, the two-slope profile of paper-exp-slopes, a rough heightmap of 201 x 101
nodes at 5 cm with 2 cm RMS, and the same grid scaled to +-0.23 m, the rough grid of the
comparison with the fastest open peer in issue 17; the quadruped pitches over on it) x
controller (rigid posture; sub-optimal posture control with load balancing). Per vehicle and
controller, one warm-up run per terrain (loads or compiles the kernels), then ``--rounds``
rounds that run each terrain once in turn (interleaved: a change of the machine's load
between rounds affects every terrain alike) with the compiled path (hylos.sim.kinematic_jit
and the controller's compiled kernels, hylos.control.jit / jit_tree), then one run per
terrain of the NumPy reference (``sim._compiled = None``, ``PostureController(fast=False)``)
in the same process; 0.01 s step, controller at 10 Hz, criteria logged at 20 Hz (included).
Reported: the real-time factor (simulated s per s) by wall time (median and best of the
rounds) and by the process's CPU time (best; on a shared machine, the wall time also counts
the other jobs' turns on the core), the cost per wheel-step (CPU time / (steps x wheels)),
and the ratio to the reference (CPU per step). The NumPy runs are shorter (their cost per
step is what is compared). Last, per vehicle and controller, each terrain's CPU real-time
factor over the plane's (issue 17's heightmap target: >= 0.8): the ratio of the best
rounds, and the smallest and median of the rounds' own ratios (a terrain's run over the
plane's run of the same round). The load average (1 min) before and after is printed and
written.

``--parts`` instead times the parts of the rigid runs' compiled loop (the vehicles and terrains
selected): one 20 s run's ``kinematic_jit_loop.run_full`` call is captured and called again
from copies of its inputs, as run and with the logging and/or the control ticks after the
first one cut (their periods set beyond the run), best CPU of ``--rounds`` x 3 calls each:
the steps alone, the logged rows (as run less without logging) and the control ticks with
each period's start (as run less one tick), per step; and the rest of a run (``sim.run``'s CPU
less its loop's: the set-up, the logged samples' criteria, building the log). Written as
``bench_kinematic_parts.json``.
"""

from __future__ import annotations

import argparse
import math
import os
import statistics
import time
from pathlib import Path

import numpy as np
from _common import write

from hylos.control.controller import PostureController
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.registry import get_vehicle
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain.heightfield import random_rough
from hylos.terrain.plane import PlaneTerrain
from hylos.terrain.profile import two_slopes

STEP = 0.01


def vehicles() -> list[tuple[str, object]]:
    out = [("hylos (closed form)", HylosClosedForm()), ("quadruped", get_vehicle("quadruped"))]
    out.append(("hylos (MuJoCo backend)", get_vehicle("hylos", backend="mujoco")))
    zoo = Path(__file__).resolve().parent.parent / "examples" / "vehicles"
    files = sorted(zoo.glob("*")) if zoo.is_dir() else []
    wanted = ("rover6.urdf", "slider4.xml")  # the zoo's ROS rover and its four-wheel slider
    files.sort(key=lambda p: wanted.index(p.name) if p.name in wanted else len(wanted))
    found = 0
    for path in files:
        if path.suffix not in (".xml", ".urdf") or found == 2:
            continue
        try:
            out.append((f"zoo {path.name}", get_vehicle(str(path))))
            found += 1
        except Exception as exc:  # noqa: BLE001 - a file the loader refuses is not benchmarked
            print(f"(zoo vehicle {path.name} not benchmarked: {exc})")
    return out


def terrains() -> list[tuple[str, object]]:
    extent, cell = ((-1.0, 9.0), (-2.5, 2.5)), 0.05
    rough = random_rough(7, extent=extent, cell=cell, rms=0.02)
    scale = 0.23 / float(np.max(np.abs(rough.heights)))  # the same surface at +-0.23 m
    rougher = random_rough(7, extent=extent, cell=cell, rms=0.02 * scale)
    grid = f"{rough.shape[1]}x{rough.shape[0]} 5 cm"
    return [
        ("plane 10 deg", PlaneTerrain(math.radians(10.0), 0.3)),
        ("profile two slopes", two_slopes()),
        (f"heightmap {grid} 2 cm rms", rough),
        (f"heightmap {grid} +-0.23 m", rougher),
    ]


def timed_run(sim: KinematicSimulator, duration: float) -> tuple[float, float]:
    """(wall, CPU) seconds of one run."""
    t0, c0 = time.perf_counter(), time.process_time()
    sim.run(duration, [0.15, 0.0, 0.0], xy=(0.0, 0.0), yaw=0.1, heading_gain=1.0)
    return time.perf_counter() - t0, time.process_time() - c0


def rows_interleaved(label, mode, v, ters, duration, ref_duration, rounds) -> list[dict]:
    """The rows of one vehicle and controller over the terrains ``ters`` [(label, terrain)]:
    ``rounds`` rounds of one compiled run per terrain in turn, then one NumPy run each."""

    def simulator(ter, compiled: bool) -> KinematicSimulator:
        # the reference: the NumPy step loop and the controller's reference functions
        sim = KinematicSimulator(v, ter, PostureController(v, mode=mode, fast=compiled))
        if not compiled:
            sim._compiled = None
        return sim

    fast = [simulator(ter, True) for _, ter in ters]
    for sim in fast:
        timed_run(sim, 0.2)  # warm-up: loads (or compiles) the kernels
    runs = [[timed_run(sim, duration) for sim in fast] for _ in range(rounds)]
    steps = duration / STEP
    out = []
    for t, (t_label, ter) in enumerate(ters):
        ref = simulator(ter, False)
        timed_run(ref, 0.2)
        wall_ref, cpu_ref = timed_run(ref, ref_duration)
        walls = sorted(r[t][0] for r in runs)
        cpus = [r[t][1] for r in runs]
        us = 1e6 * min(cpus) / (v.n_legs * steps)
        us_ref = 1e6 * cpu_ref / (v.n_legs * ref_duration / STEP)
        out.append(
            {
                "vehicle": label,
                "terrain": t_label,
                "controller": "rigid" if mode == "none" else "sub-optimal + load balancing",
                "compiled": fast[t]._compiled is not None,
                "wheels": v.n_legs,
                "x_real_time": duration / walls[len(walls) // 2],
                "x_real_time_best": duration / walls[0],
                "x_real_time_cpu": duration / min(cpus),
                "cpu_s_rounds": cpus,
                "us_per_wheel_step": us,
                "numpy_x_real_time": ref_duration / wall_ref,
                "numpy_x_real_time_cpu": ref_duration / cpu_ref,
                "numpy_us_per_wheel_step": us_ref,
                "speedup_vs_numpy": us_ref / us,
            }
        )
    return out


def _copied(x):
    """A deep copy of run_full's inputs (arrays, tuples of arrays, scalars)."""
    if isinstance(x, np.ndarray):
        return x.copy()
    if isinstance(x, tuple):
        return tuple(_copied(y) for y in x)
    return x


def loop_parts(label, v, t_label, ter, duration, rounds) -> dict:
    """The ``--parts`` row of a rigid run of ``v`` on ``ter`` (module docstring)."""
    import inspect

    sim = KinematicSimulator(v, ter, PostureController(v, mode="none", fast=True))
    timed_run(sim, 0.2)
    kernels = sim._compiled[2] if sim._compiled is not None else {}
    if "run_full" not in kernels:
        return {"vehicle": label, "terrain": t_label, "failed": "no compiled loop"}
    run_full = kernels["run_full"]
    names = list(inspect.signature(run_full.py_func).parameters)
    i_ce, i_le = names.index("control_every"), names.index("log_every")
    captured = []

    def capture(*args):
        captured.append(_copied(args))
        return run_full(*args)

    kernels["run_full"] = capture
    try:
        timed_run(sim, duration)
    finally:
        kernels["run_full"] = run_full
    args = captured[-1]
    cpu_run = min(timed_run(sim, duration)[1] for _ in range(rounds))
    far = 10**9  # a period beyond the run: no logged row / no tick after the first
    variants = {
        "as run": (args[i_ce], args[i_le]),
        "no logging": (args[i_ce], far),
        "one tick": (far, args[i_le]),
        "steps": (far, far),
    }
    cpu = {}
    for name, (ce, le) in variants.items():
        best = math.inf
        for _ in range(3 * rounds):
            a = list(_copied(args))
            a[i_ce], a[i_le] = ce, le
            c0 = time.process_time()
            status = run_full(*a)[0]
            best = min(best, time.process_time() - c0)
            if status != 0:
                return {"vehicle": label, "terrain": t_label, "failed": f"status {status}"}
        cpu[name] = best
    steps = duration / STEP
    us = {name: 1e6 * c / steps for name, c in cpu.items()}
    return {
        "vehicle": label,
        "terrain": t_label,
        "us_per_step_loop": us["as run"],
        "us_per_step_steps": us["steps"],
        "us_per_step_logged_rows": us["as run"] - us["no logging"],
        "us_per_step_ticks": us["as run"] - us["one tick"],
        "us_per_step_outside_loop": 1e6 * (cpu_run - cpu["as run"]) / steps,
        "us_per_step_run": 1e6 * cpu_run / steps,
    }


def main_parts(args, ters, wanted) -> int:
    """``--parts`` (module docstring)."""
    load_before = os.getloadavg()[0]
    print(f"load average (1 min) before: {load_before:.1f}")
    print("rigid, CPU us per step: run = loop + outside; loop = steps + logged rows + ticks")
    head = f"{'vehicle':22s} {'terrain':30s} {'run':>6s} {'loop':>6s} {'steps':>6s}"
    print(head + f" {'rows':>6s} {'ticks':>6s} {'outside':>7s}")
    rows = []
    for label, v in vehicles():
        if not wanted(label, args.vehicle):
            continue
        for t_label, ter in ters:
            r = loop_parts(label, v, t_label, ter, 20.0, max(args.rounds, 1))
            rows.append(r)
            if "failed" in r:
                print(f"{label:22s} {t_label:30s} failed: {r['failed']}", flush=True)
                continue
            print(
                f"{label:22s} {t_label:30s} {r['us_per_step_run']:6.2f}"
                f" {r['us_per_step_loop']:6.2f} {r['us_per_step_steps']:6.2f}"
                f" {r['us_per_step_logged_rows']:6.2f} {r['us_per_step_ticks']:6.2f}"
                f" {r['us_per_step_outside_loop']:7.2f}",
                flush=True,
            )
    load_after = os.getloadavg()[0]
    print(f"load average (1 min) after: {load_after:.1f}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    setup = {"step_s": STEP, "duration_s": 20.0, "rounds": args.rounds}
    setup |= {"load_before": load_before, "load_after": load_after}
    print(f"written {write(out, 'bench_kinematic_parts', rows, {'setup': setup})}")
    return 0


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument(
        "--rounds", "--repeat", type=int, default=5, help="interleaved rounds of compiled runs"
    )
    ap.add_argument("--vehicle", action="append", help="only vehicles whose label has this")
    ap.add_argument("--terrain", action="append", help="only terrains whose label has this")
    ap.add_argument(
        "--parts", action="store_true", help="time the parts of the rigid runs' compiled loop"
    )
    args = ap.parse_args(argv)
    duration, ref_duration = (5.0, 1.0) if args.quick else (20.0, 3.0)

    def wanted(label: str, keys: list[str] | None) -> bool:
        return keys is None or any(k in label for k in keys)

    if args.parts:
        return main_parts(args, [t for t in terrains() if wanted(t[0], args.terrain)], wanted)
    load_before = os.getloadavg()[0]
    print(f"load average (1 min) before: {load_before:.1f}")
    rows = []
    head = f"{'vehicle':22s} {'terrain':30s} {'controller':11s} {'x rt wall (best)':>17s}"
    head += f" {'x rt CPU':>9s} {'us/wheel-step':>14s} {'NumPy x rt CPU':>15s} {'ratio':>7s}"
    print(head)
    ters = [(t, ter) for t, ter in terrains() if wanted(t, args.terrain)]
    for label, v in vehicles():
        if not wanted(label, args.vehicle) or not ters:
            continue
        for mode in ("none", "posture"):
            try:
                group = rows_interleaved(
                    label, mode, v, ters, duration, ref_duration, max(args.rounds, 1)
                )
            except Exception as exc:  # noqa: BLE001 - a run that fails is a row that says so
                print(f"{label:22s} {mode:11s} failed: {exc}", flush=True)
                rows.append({"vehicle": label, "controller": mode, "failed": str(exc)})
                continue
            rows += group
            for r in group:
                wall = f"{r['x_real_time']:.0f} ({r['x_real_time_best']:.0f})"
                print(
                    f"{label:22s} {r['terrain']:30s} {r['controller'][:11]:11s} {wall:>17s}"
                    f" {r['x_real_time_cpu']:9.0f} {r['us_per_wheel_step']:14.2f}"
                    f" {r['numpy_x_real_time_cpu']:15.1f} {r['speedup_vs_numpy']:7.1f}"
                    + ("" if r["compiled"] else "  (not compiled)"),
                    flush=True,
                )
    print("\nCPU real-time factor over the plane's (same vehicle and controller, interleaved):")
    print(f"{'':65s} {'best':>5s} {'min':>5s} {'median':>6s} (of the rounds)")
    for r in rows:
        plane = [
            p for p in rows
            if p["vehicle"] == r["vehicle"] and p.get("controller") == r.get("controller")
            and p["terrain"].startswith("plane") and "x_real_time_cpu" in p
        ]  # fmt: skip
        if "x_real_time_cpu" in r and plane and not r["terrain"].startswith("plane"):
            p = plane[0]
            r["ratio_to_plane_cpu"] = r["x_real_time_cpu"] / p["x_real_time_cpu"]
            per = [a / b for a, b in zip(p["cpu_s_rounds"], r["cpu_s_rounds"], strict=True)]
            r["ratio_to_plane_rounds"] = per
            print(
                f"{r['vehicle']:22s} {r['terrain']:30s} {r['controller'][:11]:11s}"
                f" {r['ratio_to_plane_cpu']:5.2f} {min(per):5.2f} {statistics.median(per):6.2f}"
            )
    load_after = os.getloadavg()[0]
    print(f"load average (1 min) after: {load_after:.1f}")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    setup = {"step_s": STEP, "duration_s": duration, "numpy_duration_s": ref_duration}
    setup |= {"rounds": args.rounds, "load_before": load_before, "load_after": load_after}
    print(f"written {write(out, 'bench_kinematic', rows, {'setup': setup})}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
