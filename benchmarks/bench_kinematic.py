"""Benchmark: the kinematic engine per vehicle and terrain type, compiled against NumPy.

Run ``python benchmarks/bench_kinematic.py [--out DIR] [--quick]``. Prints a table and writes
``bench_kinematic.json`` under DIR (default out/bench).

Rows: vehicle (Hylos' closed form, the built-in quadruped, Hylos on the MuJoCo backend, and a
zoo vehicle: examples/vehicles/rover6.urdf, else the first file there that loads) x terrain
type (a 10 deg plane, the two-slope profile of paper-exp-slopes, a rough heightmap of 201 x 101
nodes at 5 cm, 2 cm RMS: rougher grids pitch the small quadruped over in the kinematic engine)
x controller (rigid posture; sub-optimal posture control with load balancing). One run of
each, 0.01 s step, controller at 10 Hz, criteria logged at 20 Hz (included), warm (compiled
kernels loaded before timing): real-time factor (simulated s per wall s) and cost per
wheel-step (wall time / (steps x wheels)) of the compiled path (hylos.sim.kinematic_jit and
the controller's compiled kernels, hylos.control.jit / jit_tree) and of the NumPy reference
(``sim._compiled = None``, ``PostureController(fast=False)``), in the same process, and their
ratio.
The NumPy runs are shorter (their cost per step is what is compared).
"""

from __future__ import annotations

import argparse
import math
import time
from pathlib import Path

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
    out = [("hylos", HylosClosedForm()), ("quadruped", get_vehicle("quadruped"))]
    out.append(("hylos (MuJoCo backend)", get_vehicle("hylos", backend="mujoco")))
    zoo = Path(__file__).resolve().parent.parent / "examples" / "vehicles"
    files = sorted(zoo.glob("*")) if zoo.is_dir() else []
    files.sort(key=lambda p: p.name != "rover6.urdf")  # the zoo's ROS rover first
    for path in files:
        if path.suffix not in (".xml", ".urdf"):
            continue
        try:
            out.append((f"zoo {path.name}", get_vehicle(str(path))))
            break
        except Exception as exc:  # noqa: BLE001 - a file the loader refuses is not benchmarked
            print(f"(zoo vehicle {path.name} not benchmarked: {exc})")
    return out


def terrains() -> list[tuple[str, object]]:
    rough = random_rough(7, extent=((-1.0, 9.0), (-2.5, 2.5)), cell=0.05, rms=0.02)
    return [
        ("plane 10 deg", PlaneTerrain(math.radians(10.0), 0.3)),
        ("profile two slopes", two_slopes()),
        (f"heightmap {rough.shape[1]}x{rough.shape[0]} 5 cm", rough),
    ]


def timed_run(sim: KinematicSimulator, duration: float) -> float:
    t0 = time.perf_counter()
    sim.run(duration, [0.15, 0.0, 0.0], xy=(0.0, 0.0), yaw=0.1, heading_gain=1.0)
    return time.perf_counter() - t0


def row(label, terrain_label, mode, v, ter, duration, ref_duration) -> dict:
    def simulator(compiled: bool) -> KinematicSimulator:
        # the reference: the NumPy step loop and the controller's reference functions
        sim = KinematicSimulator(v, ter, PostureController(v, mode=mode, fast=compiled))
        if not compiled:
            sim._compiled = None
        return sim

    fast, ref = simulator(True), simulator(False)
    timed_run(fast, 0.2)  # warm-up: loads (or compiles) the kernels
    timed_run(ref, 0.2)
    wall = timed_run(fast, duration)
    wall_ref = timed_run(ref, ref_duration)
    wheel_steps = v.n_legs * duration / STEP
    us = 1e6 * wall / wheel_steps
    us_ref = 1e6 * wall_ref / (v.n_legs * ref_duration / STEP)
    return {
        "vehicle": label,
        "terrain": terrain_label,
        "controller": "rigid" if mode == "none" else "sub-optimal + load balancing",
        "compiled": fast._compiled is not None,
        "wheels": v.n_legs,
        "x_real_time": duration / wall,
        "us_per_wheel_step": us,
        "numpy_x_real_time": ref_duration / wall_ref,
        "numpy_us_per_wheel_step": us_ref,
        "speedup_vs_numpy": us_ref / us,
    }


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    args = ap.parse_args(argv)
    duration, ref_duration = (5.0, 1.0) if args.quick else (20.0, 3.0)
    rows = []
    head = f"{'vehicle':24s} {'terrain':26s} {'controller':12s}"
    head += f" {'x real time':>12s} {'us/wheel-step':>14s} {'NumPy x rt':>11s} {'ratio':>7s}"
    print(head)
    for label, v in vehicles():
        for t_label, ter in terrains():
            for mode in ("none", "posture"):
                try:
                    r = row(label, t_label, mode, v, ter, duration, ref_duration)
                except Exception as exc:  # noqa: BLE001 - a run that fails is a row that says so
                    print(f"{label:24s} {t_label:26s} {mode:12s} failed: {exc}", flush=True)
                    rows.append({"vehicle": label, "terrain": t_label, "failed": str(exc)})
                    continue
                rows.append(r)
                print(
                    f"{label:24s} {t_label:26s} {r['controller'][:12]:12s}"
                    f" {r['x_real_time']:12.1f} {r['us_per_wheel_step']:14.2f}"
                    f" {r['numpy_x_real_time']:11.1f} {r['speedup_vs_numpy']:7.1f}"
                    + ("" if r["compiled"] else "  (not compiled)"),
                    flush=True,
                )
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    setup = {"step_s": STEP, "duration_s": duration, "numpy_duration_s": ref_duration}
    print(f"written {write(out, 'bench_kinematic', rows, {'setup': setup})}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
