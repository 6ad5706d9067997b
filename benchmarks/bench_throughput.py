"""Benchmark: batched evaluations per second on one core, NumPy reference vs compiled kernels.

An evaluation is one posture's contacts, minimum-norm forces (Eq. 13) and criteria (rho_i,
theta_i, m_s, Phi; Eq. 10-12): :func:`hylos.analysis.evaluate` (the NumPy reference, which also
gives L, J and the joint torques) against
:func:`hylos.kinetostatics.evaluation_jit.compiled_criteria` (chain, contacts, forces and
criteria compiled), same configurations, same process. Vehicles: Hylos (closed form), the
built-in quadruped (MJCF, compiled kinematic tree) and a zoo MJCF (examples/vehicles). Goals
(issue 14): >= 1,000,000 postures/s for Hylos, >= 200,000/s for a generic MJCF vehicle.
Batches of 20,000 postures; "faults / call" counts the compiled call's minor page faults.
"""

from __future__ import annotations

import os
import resource
import time
from pathlib import Path

import numpy as np
from _common import best_time, parse_out, table, write

from hylos.analysis import evaluate
from hylos.kinetostatics.evaluation_jit import compiled_criteria
from hylos.model.registry import get_vehicle
from hylos.posture import place_on_terrain
from hylos.terrain import PlaneTerrain

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
#: random configurations near the nominal one are not placed on the ground: evaluate is asked
#: to allow it (same arithmetic)
ANY = {"allow_off_ground": True, "allow_outside_limits": True}
GOALS = {"hylos": 1_000_000, "quadruped": 200_000, "quad_steer.xml": 200_000}


def best_cpu_time(fn, repeat: int) -> tuple[float, float]:
    """Best CPU time of one call [s] over ``repeat`` tries (this process's CPU: on a shared
    machine the wall time also counts the other processes' turns on the core), and the page
    faults per call (the kernel's time zeroing fresh pages counts in that CPU time: output
    arrays that malloc gives back to the OS between calls are faulted in again at each)."""
    best = float("inf")
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
    for _ in range(repeat):
        t0 = time.process_time()
        fn()
        best = min(best, time.process_time() - t0)
    faults = resource.getrusage(resource.RUSAGE_SELF).ru_minflt - faults
    return best, faults / repeat


def batch(vehicle, terrain, n, rng):
    pose = place_on_terrain(vehicle, vehicle.q_nominal, terrain)
    q = np.broadcast_to(vehicle.q_nominal, (n,) + vehicle.q_nominal.shape).copy()
    free = vehicle.role_mask("posture")
    q[:, free] += rng.uniform(-0.05, 0.05, size=(n, int(free.sum())))
    # a batch of configurations, each with its own pose arrays (as the optimiser's batches):
    # both paths get the same C-contiguous (n, 3) and (n, 3, 3) arrays
    pos = np.ascontiguousarray(np.broadcast_to(pose.position, (n, 3)))
    R = np.ascontiguousarray(np.broadcast_to(pose.rotation, (n, 3, 3)))
    return q, pos, R


def main() -> None:
    out = parse_out(__doc__)
    rng = np.random.default_rng(0)
    terrain = PlaneTerrain(np.radians(17.0), np.radians(30.0))
    rows = []
    load = os.getloadavg()[0]
    for name in GOALS:
        v = get_vehicle(ZOO / name if "." in name else name)
        q, pos, R = batch(v, terrain, 20_000, rng)
        t0 = time.perf_counter()
        first = compiled_criteria(v, q[:2], pos[:2], R[:2], terrain)
        first_call = time.perf_counter() - t0  # compile or cache load
        if first is None:
            print(f"{name}: compiled path unavailable (HYLOS_JIT=0 or no numba)")
            continue
        n_ref = 2_000

        def ref_call(v=v, q=q, pos=pos, R=R, n_ref=n_ref):
            return evaluate(v, q[:n_ref], pos[:n_ref], R[:n_ref], terrain, **ANY)

        def jit_call(v=v, q=q, pos=pos, R=R):
            return compiled_criteria(v, q, pos, R, terrain)

        t_ref, t_jit = best_time(ref_call, repeat=3), best_time(jit_call, repeat=7)
        (c_ref, _), (c_jit, faults) = best_cpu_time(ref_call, 3), best_cpu_time(jit_call, 7)
        ref = evaluate(v, q[:n_ref], pos[:n_ref], R[:n_ref], terrain, **ANY)
        fast = compiled_criteria(v, q[:n_ref], pos[:n_ref], R[:n_ref], terrain)
        fin = np.isfinite(ref.phi)
        rows.append(
            {
                "vehicle": name,
                "numpy_per_s": n_ref / t_ref,
                "compiled_per_s": q.shape[0] / t_jit,
                "ratio": (q.shape[0] / t_jit) / (n_ref / t_ref),
                "numpy_cpu_per_s": n_ref / c_ref,
                "compiled_cpu_per_s": q.shape[0] / c_jit,
                "goal_per_s": GOALS[name],
                "first_call_s": first_call,
                "compiled_faults_per_call": faults,
                "max_phi_diff": float(np.max(np.abs(fast.phi[fin] - ref.phi[fin]), initial=0)),
                "load_1min": load,
            }
        )
    print("Batched evaluations (contacts, Eq. 13 forces, rho, theta, m_s, Phi), one core")
    print(
        table(
            rows,
            [
                ("vehicle", "vehicle", "s"),
                ("numpy_per_s", "numpy / s", ",.0f"),
                ("compiled_per_s", "compiled / s", ",.0f"),
                ("ratio", "x numpy", ".1f"),
                ("numpy_cpu_per_s", "numpy / CPU s", ",.0f"),
                ("compiled_cpu_per_s", "compiled / CPU s", ",.0f"),
                ("goal_per_s", "goal / s", ",.0f"),
                ("first_call_s", "first call s", ".2f"),
                ("compiled_faults_per_call", "faults / call", ".0f"),
                ("max_phi_diff", "max |dPhi|", ".1e"),
            ],
        )
    )
    print(
        f"(per second of wall time and of this process's CPU time; 1-min load average "
        f"{load:.2f} on {os.cpu_count()} cores)"
    )
    print("wrote", write(out, "throughput", rows))


if __name__ == "__main__":
    main()
