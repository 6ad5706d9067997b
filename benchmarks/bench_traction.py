"""Benchmark: traction-optimal contact forces (min max rho_i, Clarabel) against Eq. (13).

Baseline in the same process: ``evaluate(..., forces="min-norm")`` of the same batch. The
traction-optimal distribution loops over the batch calling Clarabel (a few cone programs per
posture), so its cost is per posture, not amortised by the batch. Second baseline: the same
without the plane's known optimum (``parallel_normals_bound``: one cone program instead of the
Dinkelbach steps and the last one), as before it existed.
"""

from __future__ import annotations

import math

import numpy as np
from _common import best_time, parse_out, table, write

import hylos.kinetostatics.traction_optimal as traction_module
from hylos.analysis import evaluate, slope_terrain
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.registry import get_vehicle
from hylos.posture import place_on_terrain


def placed_batch(vehicle, n):
    """The nominal posture at n headings on a 25 deg slope."""
    terrain = slope_terrain(math.radians(25.0))
    q = np.broadcast_to(vehicle.q_nominal, (n,) + vehicle.q_nominal.shape).copy()
    headings = np.linspace(0.0, 2 * math.pi, n, endpoint=False)
    pose = place_on_terrain(vehicle, q, terrain, np.zeros((n, 2)), headings)
    return q, pose.position, pose.rotation, terrain


def main() -> None:
    out = parse_out(__doc__)
    rows = []
    for name, vehicle in (("hylos", HylosClosedForm()), ("quadruped", get_vehicle("quadruped"))):
        n = 200
        q, pos, R, terrain = placed_batch(vehicle, n)
        args = (vehicle, q, pos, R, terrain)
        t_mn = best_time(lambda args=args: evaluate(*args), repeat=3)
        t_to = best_time(lambda args=args: evaluate(*args, forces="traction-optimal"), repeat=3)
        bound = traction_module.parallel_normals_bound
        traction_module.parallel_normals_bound = lambda Lt, w: None  # the iteration alone
        try:
            t_it = best_time(lambda args=args: evaluate(*args, forces="traction-optimal"), repeat=3)
        finally:
            traction_module.parallel_normals_bound = bound
        ev = evaluate(vehicle, q, pos, R, terrain, forces="traction-optimal")
        err = float(np.max(np.abs(np.max(ev.rho, axis=-1) - math.tan(math.radians(25.0)))))
        rows.append(
            {
                "vehicle": name,
                "n": n,
                "min_norm_per_s": n / t_mn,
                "traction_optimal_per_s": n / t_to,
                "iteration_only_per_s": n / t_it,
                "bound_speedup": t_it / t_to,
                "ratio": t_mn / t_to,
                "max_error_vs_tan": err,
            }
        )
    print("Traction-optimal forces vs minimum-norm forces, one batch of 200 postures (one core)")
    print(
        table(
            rows,
            [
                ("vehicle", "vehicle", "s"),
                ("n", "postures", "d"),
                ("min_norm_per_s", "min-norm / s", ",.0f"),
                ("traction_optimal_per_s", "traction-opt / s", ",.0f"),
                ("iteration_only_per_s", "no bound / s", ",.0f"),
                ("bound_speedup", "x bound", ".2f"),
                ("ratio", "speed / min-norm", ".4f"),
                ("max_error_vs_tan", "|rho - tan| max", ".1e"),
            ],
        )
    )
    print("wrote", write(out, "traction", rows, {}))


if __name__ == "__main__":
    main()
