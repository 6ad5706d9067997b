"""The starts of :func:`hylos.posture.optimal.optimal_posture` (multistart, scouting, restarts).

The screening grid's best admissible postures (:func:`screened_seeds`), the sort key of solver
runs (:func:`run_score`), one run's record (:class:`Run`) and the budgets of the multistart
(module docstring of :mod:`hylos.posture.optimal`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from hylos.posture.optimal_result import OptimizationStatus
from hylos.posture.seeds import SAME_SEED, nominal_posture_vector, screen_postures
from hylos.posture.vector import PITCH, ROLL, Z_G

FEASIBILITY = 1e-6  #: [rad, m] largest constraint violation accepted at an SLSQP optimum

RESTARTS = 2  #: fresh restarts of the solver from a non-stationary answer
#: iterations of each start before the best ones continue (exact-gradient problems)
SCOUT_ITERATIONS = 12
#: scouts (best first) that continue to convergence
SCOUTS_CONTINUED = 2
#: screened candidates (:func:`hylos.posture.seeds.screen_postures`) kept as starts
SCREENED_STARTS = 2
#: (attitude, height) pairs of the first screening stage refined wheel by wheel
SCREEN_REFINE = 3


def run_score(at, admissible, run) -> tuple:
    """Sort key of runs: admissible first, then Phi (or the violation)."""
    r = at(run.x)
    ok = admissible(run.x)
    unfinished = run.status is not OptimizationStatus.CONVERGED  # ties: the converged run
    phi = float(f"{r['phi']:.10g}") if ok else violation(r["g"], 0)  # ties to 1e-10
    return (not ok, phi, unfinished)


def screened_seeds(prob, seeds, ok_seeds, lo, hi) -> list[tuple[str, np.ndarray]]:
    """The SCREENED_STARTS admissible postures of lowest Phi of a two-stage screen
    (:func:`~hylos.posture.seeds.screen_postures`): at the terrain, level and sub-optimal
    attitudes, all wheelbases scaled alike; then every per-wheel choice of scales at the
    SCREEN_REFINE best (attitude, height) pairs. Each start is farther than SAME_SEED from the
    ones kept (ties: the first in the grid)."""
    named = dict(seeds)
    attitudes = [(0.0, 0.0)]
    if "nominal" in named:
        roll, pitch = float(named["nominal"][ROLL]), float(named["nominal"][PITCH])
        attitudes = [(roll, pitch), (0.0, 0.0), (0.0, pitch)]
    level = nominal_posture_vector(prob.vehicle, prob.contact_model)

    def ranked(P):
        phi, g = prob.values(P)
        phi = np.where(np.isfinite(phi) & (np.min(g, axis=1) >= FEASIBILITY), phi, np.inf)
        order = np.argsort(phi, kind="stable")
        return P[order], phi[order]

    P1, phi1 = ranked(screen_postures(level, attitudes, lo, hi))
    pairs: list[tuple[float, float, float]] = []
    for p, phi in zip(P1, phi1, strict=True):
        key = (float(p[ROLL]), float(p[PITCH]), float(p[Z_G]))
        if np.isfinite(phi) and key not in pairs and len(pairs) < SCREEN_REFINE:
            pairs.append(key)
    P2 = [P1]
    for roll, pitch, z_g in pairs:
        base = level.copy()
        base[Z_G] = z_g
        P2.append(screen_postures(base, [(roll, pitch)], lo, hi, per_wheel=True, z_scales=(1.0,)))
    P, phi = ranked(np.concatenate(P2, axis=0))
    out: list[tuple[str, np.ndarray]] = []
    taken = [p for _, p in ok_seeds]
    for p, value in zip(P, phi, strict=True):
        if not np.isfinite(value) or len(out) >= SCREENED_STARTS:
            break
        if all(np.max(np.abs(p - other)) > SAME_SEED for other in taken):
            out.append((f"screen {len(out) + 1}", p))
            taken.append(p)
    return out


class OutOfTime(Exception):
    """Raised inside a solver run when the time budget is spent (caught by solve_from)."""


@dataclass(frozen=True)
class Run:
    """One solver run: the seed's name, its answer, status, message and iterations."""

    seed: str
    x: np.ndarray
    status: OptimizationStatus
    message: str
    iterations: int


def strict(prob, p: np.ndarray) -> bool:
    """p is admissible (every constraint within FEASIBILITY, Phi finite)."""
    phi, g = prob.values(p[None])
    return bool(np.isfinite(phi[0]) and violation(g[0], 0) <= FEASIBILITY)


def violation(g: np.ndarray, n_bounds: int = 0) -> float:
    """The largest violation max(0, -min g) of the constraints g >= 0 (0 for no constraint)."""
    return float(max(0.0, -float(np.min(g)))) if g.size else 0.0
