"""Global quality of the optimal posture: within 1 % of a global search (issue 14 item 2).

The reference is computed here, independently of the optimiser: scipy's differential evolution
and a polish, over the posture vector p, scored by the project's own ``analysis.evaluate``
through the closed-form inverse model (joint limits, hip clearance, theta_i > 0 and f_n > 0
checked on the evaluated configuration).
"""

from __future__ import annotations

import math

import numpy as np
import pytest
from scipy.optimize import differential_evolution, minimize

from hylos.analysis import evaluate, slope_terrain
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture.inverse import hylos_plane_ik
from hylos.posture.optimal import default_clearance, default_posture_bounds, optimal_posture

V = HylosClosedForm()
CLEARANCE = default_clearance(V)
WEIGHT = V.total_mass * 9.81


def reference_terms(P, terrain, yaw):
    """(Phi, g) of a batch of postures P (B, 7) by analysis.evaluate; g >= 0 admissible."""
    P = np.atleast_2d(P)
    ik = hylos_plane_ik(V, P, terrain.normal(np.zeros(2)), terrain.height(np.zeros(2)), (0, 0), yaw)
    reach = 1.0 - np.abs(ik.cos_knee)  # inside the two-link reach
    q = ik.q
    # beyond the reach (cos_knee clipped) a wheel floats: refused by the reach row of g
    ev = evaluate(
        V, q, ik.position, ik.rotation, terrain, allow_outside_limits=True, allow_off_ground=True
    )
    hips = ik.position[:, None, :] + np.einsum(
        "bij,nj->bni", ik.rotation, V.chain(V.q_nominal).joint_anchor[:, 0, :]
    )
    ground = hips[..., 2] - terrain.height(hips)
    g = np.concatenate(
        [
            (q[..., :2] - V.q_lower[:, :2]).reshape(len(P), -1),
            (V.q_upper[:, :2] - q[..., :2]).reshape(len(P), -1),
            reach,
            ground - CLEARANCE,
            ev.theta - 1e-3,
            ev.forces[..., 2] / WEIGHT - 1e-4 / 4,
        ],
        axis=-1,
    )
    return np.asarray(ev.phi, dtype=float).reshape(len(P)), g


def global_reference(slope_deg, heading_deg, seeds=(0,), popsize=15, maxiter=250):
    """The lowest admissible Phi that differential evolution (+ SLSQP polish) finds."""
    terrain, yaw = slope_terrain(math.radians(slope_deg)), math.radians(heading_deg)
    lo, hi = default_posture_bounds(V)

    def penalised(X):
        phi, g = reference_terms(X.T, terrain, yaw)
        viol = -np.minimum(g.min(axis=1), 0.0)
        return np.where((viol > 0) | ~np.isfinite(phi), 1e3 + 1e3 * viol, phi)

    best_phi, best_p = np.inf, None
    for seed in seeds:
        de = differential_evolution(
            penalised, list(zip(lo, hi, strict=True)), seed=seed, popsize=popsize,
            maxiter=maxiter, tol=1e-10, polish=False, vectorized=True, updating="deferred",
        )  # fmt: skip
        if de.fun < best_phi:
            best_phi, best_p = float(de.fun), de.x
    polish = minimize(
        lambda p: reference_terms(p, terrain, yaw)[0][0],
        best_p,
        method="SLSQP",
        bounds=list(zip(lo, hi, strict=True)),
        constraints=[{"type": "ineq", "fun": lambda p: reference_terms(p, terrain, yaw)[1][0]}],
        options={"maxiter": 200, "ftol": 1e-12},
    )
    phi, g = reference_terms(polish.x, terrain, yaw)
    if np.isfinite(phi[0]) and g.min() >= -1e-9 and phi[0] < best_phi:
        best_phi = float(phi[0])
    assert best_phi < 1e3, "the global search found no admissible posture"
    return best_phi


def check_case(slope_deg, heading_deg, **kwargs):
    res = optimal_posture(V, slope_terrain(math.radians(slope_deg)), math.radians(heading_deg))
    assert res.converged and res.admissible, (res.status, res.phi, res.message)
    phi_ref, g_ref = reference_terms(res.p, slope_terrain(math.radians(slope_deg)),
                                     math.radians(heading_deg))  # fmt: skip
    assert g_ref.min() >= -1e-6  # admissible by the independent check too
    assert res.phi == pytest.approx(phi_ref[0], rel=1e-9)
    best = global_reference(slope_deg, heading_deg, **kwargs)
    assert res.phi <= 1.01 * best, (slope_deg, heading_deg, res.phi, best)


def test_side_slope_reaches_the_crouched_family():
    # 25/90: the level-body family ends at Phi 5.75, the crouched one at 5.33 (7.5 % lower; the
    # solver with the level, sub-optimal and nominal seeds alone ended at 5.75). This search
    # (seed 1, 30 x 7 members) finds the crouched one; seed 0 ends in the level family
    check_case(25, 90, seeds=(1,), popsize=30, maxiter=300)


@pytest.mark.slow
@pytest.mark.parametrize("slope_deg, heading_deg", [(30, 60), (35, 45), (40, 30), (40, 90)])
def test_issue_cases_within_one_percent_of_a_global_search(slope_deg, heading_deg):
    check_case(slope_deg, heading_deg, seeds=(0, 1, 2), popsize=30, maxiter=300)


@pytest.mark.slow
@pytest.mark.parametrize("slope_deg", [5, 15, 25, 35, 40])
@pytest.mark.parametrize("heading_deg", [0, 30, 60, 90])
def test_grid_within_one_percent_of_a_global_search(slope_deg, heading_deg):
    check_case(slope_deg, heading_deg, seeds=(0, 1), popsize=30, maxiter=300)
