"""Benchmark: posture controller step time and kinematic simulation speed.

Run ``python benchmarks/bench_control.py [--out DIR] [--quick] [--batches B1,B2,...]
[--only controller|sim]``. Prints a table and writes ``bench_control.json`` under DIR (default
out/bench).

Measured:
- controller step (10 Hz tick: normal estimate, Eq. 24, Eq. 27, Eq. 22/23, limits) for Hylos
  with the closed-form kinematics (the compiled tick, hylos.control.jit), with the generic
  steering solver, on the MuJoCo backend, for the built-in quadruped and a zoo vehicle
  (examples/vehicles/rover6.urdf; the compiled inverse velocity of hylos.control.jit_tree),
  rigid (``mode="none"``) and with posture control (the default target; for vehicles other
  than Hylos' closed form that includes the guard, which places the rigid and the measured
  posture on the ground every tick and realises the target there, hylos.control.guard_jit and
  guard_reach); each against the reference functions (``fast=False``, the reference guard) in
  the same process (``ratio``: reference time / compiled time), CPU time per tick (best of
  five rounds); the goal is <= 0.3 ms for Hylos (15 % of the ~2.2 ms of MuJoCo physics per
  0.1 s control period) and <= 0.5 ms for the tree vehicles;
- the kinematic simulator for the tree vehicles (quadruped, zoo rover6) on the same terrain,
  one run, rigid and with sub-optimal control, as a multiple of real time by CPU time;
- the kinematic simulator at a 100 Hz step on the two-slope terrain of paper-exp-slopes
  (0.15 m/s, heading 38 deg, controller at 10 Hz, criteria logged at 20 Hz), as a multiple of
  real time: one run, and B runs in lockstep (aggregate simulated seconds per wall second),
  with the posture controller's load balancing (default) and without it (``twist_gain=0``);
  ``--batches 1,256`` chooses the batch sizes.
"""

from __future__ import annotations

import argparse
import json
import math
import platform
import time
from pathlib import Path

import numpy as np

from hylos.control.controller import PostureController, SensorReading
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain.profile import two_slopes


def time_call(fn, repeat: int, rounds: int = 5) -> float:
    """Best of ``rounds`` mean CPU times over ``repeat`` calls [s] (robust to a loaded machine:
    the process's CPU time, not the wall clock)."""
    fn()  # warm-up
    best = math.inf
    for _ in range(rounds):
        t0 = time.process_time()
        for _ in range(repeat):
            fn()
        best = min(best, (time.process_time() - t0) / repeat)
    return best


def controller_vehicles() -> list[tuple[str, object]]:
    vehicles = [("hylos closed-form", HylosClosedForm())]
    try:
        from hylos.model.registry import get_vehicle

        vehicles.append(("hylos mujoco", get_vehicle("hylos", backend="mujoco")))
        vehicles.append(("quadruped", get_vehicle("quadruped")))
        zoo = Path(__file__).resolve().parent.parent / "examples" / "vehicles" / "rover6.urdf"
        vehicles.append(("zoo rover6.urdf", get_vehicle(str(zoo))))
    except Exception as exc:  # noqa: BLE001 - optional backend or file
        print(f"(MuJoCo-backed vehicles not benchmarked: {exc})")
    return vehicles


def controller_rows(repeat: int) -> list[dict]:
    rows = []
    rng = np.random.default_rng(0)
    for label, v in controller_vehicles():
        q = v.q_nominal.copy()
        posture = v.joint_roles == "posture"
        q = np.clip(q + rng.uniform(-0.05, 0.05, q.shape) * posture, v.q_lower, v.q_upper)
        reading = SensorReading(np.array(0.1), np.array(-0.05), q)
        loads = SensorReading(
            np.array(0.1), np.array(-0.05), q, wheel_forces=rng.uniform(18.0, 40.0, v.n_legs)
        )
        cases = [("auto", "none", reading, ", rigid"), ("auto", "posture", reading, "")]
        cases.append(("auto", "posture", loads, ", with wheel loads (twist term)"))
        if v.backend == "closed-form":  # other backends always use the generic steering
            cases.append(("generic", "posture", reading, ", generic steering"))
        for steering, mode, r, suffix in cases:
            times = []
            for fast in (True, False):
                c = PostureController(v, steering=steering, mode=mode, fast=fast)
                times.append(time_call(lambda c=c, r=r: c.step(r, [0.15, 0.0, 0.0]), repeat))
            rows.append(
                {
                    "what": f"controller step, {label}{suffix}",
                    "ms": 1e3 * times[0],
                    "reference_ms": 1e3 * times[1],
                    "ratio": times[1] / times[0],
                }
            )
    return rows


def tree_sim_rows(duration: float) -> list[dict]:
    """One kinematic run of each tree vehicle on the two slopes, rigid and sub-optimal, warm:
    x real time by CPU time."""
    import warnings

    rows = []
    for label, v in controller_vehicles():
        if label not in ("quadruped", "zoo rover6.urdf"):
            continue
        for mode in ("none", "posture"):
            sim = KinematicSimulator(v, two_slopes(), PostureController(v, mode=mode))
            with warnings.catch_warnings():
                warnings.simplefilter("ignore", RuntimeWarning)  # the guard says when it acts
                sim.run(0.3, [0.15, 0.0, 0.0], yaw=math.radians(38.0))  # warm-up
                t0 = time.process_time()
                sim.run(duration, [0.15, 0.0, 0.0], yaw=math.radians(38.0))
                cpu = time.process_time() - t0
            rows.append(
                {
                    "what": f"kinematic sim 100 Hz, two slopes, {label}, controller {mode}",
                    "batch": 1,
                    "simulated_s": duration,
                    "cpu_s": cpu,
                    "x_real_time": duration / cpu,
                }
            )
    return rows


def sim_rows(duration: float, batches: list[int]) -> list[dict]:
    v = HylosClosedForm()
    ter = two_slopes()
    rows = []
    for mode, twist in (("posture", None), ("posture", 0.0), ("none", None)):
        for B in batches:
            kw = {} if twist is None else {"twist_gain": twist}
            c = PostureController(v, mode=mode, **kw)
            sim = KinematicSimulator(v, ter, c)
            xy = np.zeros((B, 2))
            xy[:, 1] = np.arange(B) * 0.05
            # warm-up: the first run in a process loads the compiled kernels (~0.1-0.3 s, once)
            sim.run_batch(0.2, [0.15, 0.0, 0.0], xy, np.full(B, math.radians(38.0)))
            t0 = time.perf_counter()
            sim.run_batch(
                duration, [0.15, 0.0, 0.0], xy, np.full(B, math.radians(38.0)), heading_gain=1.0
            )
            wall = time.perf_counter() - t0
            rows.append(
                {
                    "what": f"kinematic sim 100 Hz, two slopes, controller {mode}"
                    + (", no twist term" if twist == 0.0 else "")
                    + f", batch {B}",
                    "batch": B,
                    "simulated_s": duration * B,
                    "wall_s": wall,
                    "x_real_time": duration * B / wall,
                    "step_us_per_run": 1e6 * wall / (B * duration / 0.01),
                }
            )
    return rows


def main(argv=None) -> int:
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--out", default="out/bench")
    ap.add_argument("--quick", action="store_true", help="shorter runs")
    ap.add_argument(
        "--batches",
        type=lambda text: [int(b) for b in text.split(",")],
        default=None,
        help="comma-separated batch sizes of the sim rows (default 1,16,64,256,1024; "
        "--quick: 1,64,256)",
    )
    ap.add_argument(
        "--only",
        choices=("controller", "sim"),
        default=None,
        help="only the controller-step rows and the tree vehicles' runs, or only Hylos' sim rows",
    )
    args = ap.parse_args(argv)
    duration = 10.0 if args.quick else 36.0
    batches = args.batches or ([1, 64, 256] if args.quick else [1, 16, 64, 256, 1024])
    if any(b < 1 for b in batches):
        ap.error(f"--batches: batch sizes must be >= 1, got {batches}")
    rows = []
    if args.only != "sim":
        rows += controller_rows(50 if args.quick else 200) + tree_sim_rows(duration / 2)
    if args.only != "controller":
        rows += sim_rows(duration, batches)
    print(f"{'benchmark':64s} {'result':>22s} {'reference':>12s} {'ratio':>6s}")
    for r in rows:
        if "ms" in r:
            print(
                f"{r['what']:64s} {r['ms']:14.3f} ms/step {r['reference_ms']:9.3f} ms"
                f" {r['ratio']:6.1f}"
            )
        else:
            print(f"{r['what']:64s} {r['x_real_time']:10.1f} x real time")
    out = Path(args.out)
    out.mkdir(parents=True, exist_ok=True)
    info = {
        "python": platform.python_version(),
        "machine": platform.machine(),
        "numpy": np.__version__,
        "goal_x_real_time": 1000.0,
    }
    (out / "bench_control.json").write_text(json.dumps({"info": info, "rows": rows}, indent=2))
    print(f"written {out / 'bench_control.json'}")
    return 0


if __name__ == "__main__":
    raise SystemExit(main())
