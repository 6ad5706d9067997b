"""Benchmark: one full kinetostatic analysis (contacts, L, statics, criteria), single and batched.

Baselines in the same process: the single-posture call (to show the batch speed-up) and, for the
MuJoCo backend, the closed-form backend (ratio).
"""

from __future__ import annotations

import numpy as np
from _common import best_time, parse_out, table, write

from hylos.analysis import evaluate
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture import place_on_terrain
from hylos.terrain import PlaneTerrain

#: the random batches are joint configurations at one pose, not placed on the ground: evaluate
#: refuses those by default (the statics hold for wheels on the ground), so the throughput is
#: measured with the checks off (same arithmetic)
ANY = {"allow_off_ground": True, "allow_outside_limits": True}


def batch(vehicle, n, rng):
    q = np.broadcast_to(vehicle.q_nominal, (n,) + vehicle.q_nominal.shape).copy()
    q[..., :2] += rng.uniform(-0.2, 0.2, size=q[..., :2].shape)
    pos = np.zeros((n, 3))
    R = np.broadcast_to(np.eye(3), (n, 3, 3))
    return q, pos, R


def main() -> None:
    out = parse_out(__doc__)
    rng = np.random.default_rng(0)
    terrain = PlaneTerrain(0.3)
    rows = []
    cf = HylosClosedForm()
    pose = place_on_terrain(cf, cf.q_nominal, terrain)
    t_single = best_time(
        lambda: evaluate(cf, cf.q_nominal, pose.position, pose.rotation, terrain),
        repeat=5,
        number=200,
    )
    rows.append(
        {
            "case": "closed-form single",
            "n": 1,
            "s_per_call": t_single,
            "postures_per_s": 1 / t_single,
        }
    )
    for n in (1_000, 10_000, 50_000):
        q, pos, R = batch(cf, n, rng)
        t = best_time(lambda q=q, pos=pos, R=R: evaluate(cf, q, pos, R, terrain, **ANY), repeat=3)
        rows.append(
            {
                "case": "closed-form batch",
                "n": n,
                "s_per_call": t,
                "postures_per_s": n / t,
                "speedup_vs_single": (n / t) * t_single,
            }
        )
    try:
        from hylos.model.registry import get_vehicle

        mj = get_vehicle("hylos", backend="mujoco")
        t_mj = best_time(
            lambda: evaluate(mj, mj.q_nominal, pose.position, pose.rotation, terrain),
            repeat=3,
            number=50,
        )
        rows.append(
            {
                "case": "mujoco single",
                "n": 1,
                "s_per_call": t_mj,
                "postures_per_s": 1 / t_mj,
                "ratio_to_closed_form": t_single / t_mj,
            }
        )
        q, pos, R = batch(mj, 1000, rng)
        t = best_time(lambda: evaluate(mj, q, pos, R, terrain, **ANY), repeat=2)
        q2, pos2, R2 = batch(cf, 1000, rng)
        t_cf = best_time(lambda: evaluate(cf, q2, pos2, R2, terrain, **ANY), repeat=3)
        rows.append(
            {
                "case": "mujoco batch",
                "n": 1000,
                "s_per_call": t,
                "postures_per_s": 1000 / t,
                "ratio_to_closed_form": t_cf / t,
            }
        )
    except ImportError as exc:  # pragma: no cover
        print(f"(MuJoCo backend unavailable: {exc})")
    print("Full analysis: contacts, L and J, statics, criteria (one core)")
    print(
        table(
            rows,
            [
                ("case", "case", "s"),
                ("n", "postures", "d"),
                ("s_per_call", "s / call", ".3e"),
                ("postures_per_s", "postures / s", ",.0f"),
                ("speedup_vs_single", "x single", ".0f"),
                ("ratio_to_closed_form", "speed / closed", ".4f"),
            ],
        )
    )
    print("wrote", write(out, "analysis", rows, {"goal_postures_per_s_batched": 100_000}))


if __name__ == "__main__":
    main()
