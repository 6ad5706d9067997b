"""Benchmark: CPU per tick of the posture controller's guard, the compiled judge against the
Python ``GuardedTarget._judge`` (its compiled placements, clearance search and criteria).

Each vehicle drives 3 s on the kinematic engine (sub-optimal target, 10 deg plane and a
heightmap); the recorded target inputs are then replayed, interleaved, through
``GuardedTarget`` with the compiled judge (:mod:`hylos.control.guard_judge_jit`, what
``fast=True`` runs) and without it (the same decisions, tests/test_guard_judge_jit.py), and
through the kernel alone (called from Python: its dispatch included). CPU time
(``time.process_time``) per tick, three rounds. Then whole 20 s posture runs (the default
controller) with and without the compiled judge.
"""

from __future__ import annotations

import math
import time
import warnings
from pathlib import Path

import numpy as np
from _common import parse_out, table, write

from hylos.control import guard_judge as gj
from hylos.control.controller import PostureController
from hylos.control.guard import GuardedTarget
from hylos.control.targets import SuboptimalTarget
from hylos.model.registry import get_vehicle
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain.generators import random_rough
from hylos.terrain.plane import PlaneTerrain

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
ROUNDS = 3


def _inputs(v, terrain) -> list:
    """The target inputs of a 3 s drive (a pass-through target records them)."""
    guard, inputs = GuardedTarget(v, SuboptimalTarget.for_vehicle(v)), []

    def target(inp):
        inputs.append(inp)
        return guard(inp)

    KinematicSimulator(v, terrain, PostureController(v, target=target, guard=False)).run(
        3.0, [0.15, 0.0, 0.0]
    )
    return inputs


def _row(name: str, label: str, v, terrain) -> dict:
    inputs = _inputs(v, terrain)
    judged = GuardedTarget(v, SuboptimalTarget.for_vehicle(v))
    python = GuardedTarget(v, SuboptimalTarget.for_vehicle(v))
    gj.compiled_judge(python)
    python.__dict__["_compiled_judge"] = (python.__dict__["_compiled_judge"][0], None)
    consts, kernel = gj.judge_constants(judged), gj.compiled_judge_kernel()
    p_out, q_out = np.empty(v.n_legs + 3), np.empty(v.q_nominal.shape)
    info, state = np.empty(gj.INFO_SIZE), np.zeros(gj.STATE_SIZE)
    cpu = {"judge": 0.0, "python": 0.0, "kernel": 0.0}
    for _ in range(ROUNDS):
        for inp in inputs:
            t0 = time.process_time()
            judged(inp)
            t1 = time.process_time()
            python(inp)
            cpu["judge"] += t1 - t0
            cpu["python"] += time.process_time() - t1
            p_star = np.ravel(judged.target(inp))
            q = np.ascontiguousarray(inp.q.reshape(v.q_nominal.shape))
            r = np.ascontiguousarray(inp.contact.r.reshape(-1, 3))
            pitch, roll = float(np.ravel(inp.pitch)[0]), float(np.ravel(inp.roll)[0])
            state[:] = 0.0
            t0 = time.process_time()
            kernel(p_star, q, r, pitch, roll, state, consts, p_out, q_out, info)
            cpu["kernel"] += time.process_time() - t0
    ticks = ROUNDS * len(inputs)
    ms = {key: 1e3 * value / ticks for key, value in cpu.items()}
    return {
        "vehicle": name, "terrain": label, "ticks": len(inputs),
        "guarded": judged.guarded_ticks // ROUNDS, "judge_ms": ms["judge"],
        "python_ms": ms["python"], "kernel_ms": ms["kernel"],
        "speed_up": ms["python"] / ms["judge"],
    }  # fmt: skip


def _runs(name: str, label: str, v, terrain) -> dict:
    """CPU [s] of a 20 s posture run (the default PostureController: guarded sub-optimal
    target) with and without the compiled judge, best of two interleaved rounds."""
    compiled_judge = gj.compiled_judge
    cpu = {True: math.inf, False: math.inf}
    try:
        for _ in range(2):
            for on in (True, False):  # off: GuardedTarget finds no compiled judge
                gj.compiled_judge = compiled_judge if on else (lambda guard: None)
                sim = KinematicSimulator(v, terrain, PostureController(v))
                t0 = time.process_time()
                sim.run(20.0, [0.15, 0.0, 0.0])
                cpu[on] = min(cpu[on], time.process_time() - t0)
    finally:
        gj.compiled_judge = compiled_judge
    return {
        "vehicle": name, "terrain": label, "judge_s": cpu[True], "python_s": cpu[False],
        "judge_rt": 20.0 / cpu[True], "python_rt": 20.0 / cpu[False],
    }  # fmt: skip


def main() -> None:
    out = parse_out(__doc__)
    if gj.compiled_judge_kernel() is None:
        print("no compiled judge (HYLOS_JIT=0): nothing to compare")
        return
    rows, runs = [], []
    terrains = {
        "plane 10 deg": PlaneTerrain(math.radians(10.0)),
        "heightmap": random_rough(2, extent=((-1.0, 5.0), (-1.5, 1.5)), rms=0.015),
    }
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for name in ("quadruped", str(ZOO / "slider4.xml")):
            v = get_vehicle(name)
            for label, terrain in terrains.items():
                rows.append(_row(Path(name).stem, label, v, terrain))
                runs.append(_runs(Path(name).stem, label, v, terrain))
    print(
        table(
            rows,
            [
                ("vehicle", "vehicle", "s"),
                ("terrain", "terrain", "s"),
                ("ticks", "ticks", "d"),
                ("guarded", "guarded", "d"),
                ("judge_ms", "judged ms/tick", ".3f"),
                ("python_ms", "Python ms/tick", ".3f"),
                ("kernel_ms", "kernel ms/tick", ".3f"),
                ("speed_up", "x", ".1f"),
            ],
        )  # fmt: skip
    )
    print("\n20 s posture runs, CPU [s] and x real time (best of two):")
    print(
        table(
            runs,
            [
                ("vehicle", "vehicle", "s"),
                ("terrain", "terrain", "s"),
                ("judge_s", "judged s", ".3f"),
                ("python_s", "Python s", ".3f"),
                ("judge_rt", "judged x rt", ".0f"),
                ("python_rt", "Python x rt", ".0f"),
            ],
        )  # fmt: skip
    )
    print("wrote", write(out, "guard", rows, {"runs": runs}))


if __name__ == "__main__":
    main()
