"""Benchmark: posture controller step time and kinematic simulation speed.

Run ``python benchmarks/bench_control.py [--out DIR] [--quick] [--batches B1,B2,...]``. Prints a
table and writes ``bench_control.json`` under DIR (default out/bench).

Measured:
- controller step (10 Hz tick: normal estimate, Eq. 24, Eq. 27, Eq. 22/23, limits) for Hylos
  with the closed-form kinematics, with the generic steering solver, and on the MuJoCo backend
  (the generic Jacobian path) when available; each with the fused per-tick path (default,
  ``hylos.control.fast``) and the general reference functions (``fast=False``); the goal is
  <= 0.3 ms (15 % of the ~2.2 ms of MuJoCo physics per 0.1 s control period);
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
    """Best of ``rounds`` mean times over ``repeat`` calls [s] (robust to a loaded machine)."""
    fn()  # warm-up
    best = math.inf
    for _ in range(rounds):
        t0 = time.perf_counter()
        for _ in range(repeat):
            fn()
        best = min(best, (time.perf_counter() - t0) / repeat)
    return best


def controller_rows(repeat: int) -> list[dict]:
    rows = []
    vehicles = [("hylos closed-form", HylosClosedForm())]
    try:
        from hylos.model.registry import get_vehicle

        vehicles.append(("hylos mujoco (generic)", get_vehicle("hylos", backend="mujoco")))
    except Exception as exc:  # noqa: BLE001 - optional backend
        print(f"(mujoco backend not benchmarked: {exc})")
    rng = np.random.default_rng(0)
    for label, v in vehicles:
        q = v.q_nominal.copy()
        q[:, 1] += rng.uniform(-0.2, 0.2, v.n_legs) * (v.joint_roles[:, 1] == "posture")
        reading = SensorReading(np.array(0.1), np.array(-0.05), q)
        loads = SensorReading(
            np.array(0.1), np.array(-0.05), q, wheel_forces=np.array([40.0, 20.0, 18.0, 38.0])
        )
        cases = [("auto", True, reading, ""), ("auto", False, reading, ", reference (fast=False)")]
        cases.append(("auto", True, loads, ", with wheel loads (twist term)"))
        if v.backend == "closed-form":  # other backends always use the generic steering
            cases.append(("generic", True, reading, ", generic steering"))
        for steering, fast, r, suffix in cases:
            c = PostureController(v, steering=steering, fast=fast)
            dt = time_call(lambda c=c, r=r: c.step(r, [0.15, 0.0, 0.0]), repeat)
            rows.append({"what": f"controller step, {label}{suffix}", "ms": 1e3 * dt})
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
    args = ap.parse_args(argv)
    duration = 10.0 if args.quick else 36.0
    batches = args.batches or ([1, 64, 256] if args.quick else [1, 16, 64, 256, 1024])
    if any(b < 1 for b in batches):
        ap.error(f"--batches: batch sizes must be >= 1, got {batches}")
    rows = controller_rows(50 if args.quick else 200) + sim_rows(duration, batches)
    print(f"{'benchmark':78s} {'result':>22s}")
    for r in rows:
        if "ms" in r:
            print(f"{r['what']:78s} {r['ms']:14.3f} ms/step")
        else:
            print(f"{r['what']:78s} {r['x_real_time']:10.1f} x real time")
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
