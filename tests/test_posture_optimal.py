"""The optimal posture p* = argmin Phi (Eq. 12, 13): optimality, robustness, bad input."""

from __future__ import annotations

import dataclasses
import math

import numpy as np
import pytest
from scipy.optimize import nnls

from hylos.analysis import evaluate, nominal_on_slope, slope_terrain
from hylos.errors import InvalidParameterError, UnreachablePostureError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture.inverse import posture_to_configuration
from hylos.posture.optimal import (
    THETA_FLOOR,
    IterationRecord,
    OptimizationStatus,
    _floor_inverse_square,
    criteria_terms,
    default_clearance,
    optimal_posture,
)
from hylos.posture.slope_map import suboptimal_on_slope

V = HylosClosedForm()
CLEARANCE = default_clearance(V)


def phi_of(p, terrain, yaw, k_s=1.0, k_rho=1.0):
    """Phi at posture p, the independent way: inverse model + the full analysis.evaluate."""
    sol = posture_to_configuration(V, p, terrain, (0, 0), yaw, check_limits=False)
    # finite differences step across the workspace bounds: limits are g(p), not evaluate's
    ev = evaluate(
        V,
        sol.q,
        sol.pose.position,
        sol.pose.rotation,
        terrain,
        k_s=k_s,
        k_rho=k_rho,
        allow_outside_limits=True,
    )
    return float(ev.phi)


def limits_of(p, terrain, yaw):
    """Workspace constraints g(p) >= 0 [rad, m]: joint margins and hip clearances."""
    sol = posture_to_configuration(V, p, terrain, (0, 0), yaw, check_limits=False)
    qf = sol.q[:, :2]
    hips = sol.pose.position + (sol.pose.rotation @ V.chain(sol.q).joint_anchor[:, 0, :].T).T
    ground = hips[:, 2] - terrain.height(hips)
    return np.concatenate(
        [
            (qf - V.q_lower[:, :2]).ravel(),
            (V.q_upper[:, :2] - qf).ravel(),
            ground - CLEARANCE,
        ]
    )


def fd(f, p, h=1e-5):
    out = []
    for k in range(p.size):
        e = np.zeros_like(p)
        e[k] = h
        out.append((np.asarray(f(p + e)) - np.asarray(f(p - e))) / (2 * h))
    return np.array(out).T


def random_slopes(n, seed, max_deg=40.0):
    rng = np.random.default_rng(seed)
    return [(rng.uniform(0, math.radians(max_deg)), rng.uniform(0, 2 * np.pi)) for _ in range(n)]


def test_optimum_is_never_worse_than_suboptimal_or_nominal():
    worse = []
    n_sub = 0
    for eta, th in random_slopes(200, seed=10):
        terrain = slope_terrain(eta)
        res = optimal_posture(V, terrain, th)
        assert np.all(np.isfinite(res.p)) and res.max_violation <= 1e-6
        assert math.isfinite(res.phi)
        q, pose, _ = nominal_on_slope(V, eta, th)
        phi_nom = float(evaluate(V, q, pose.position, pose.rotation, terrain).phi)
        if res.phi > phi_nom * (1 + 1e-9):
            worse.append(("nominal", eta, th, res.phi, phi_nom))
        try:
            sol, _ = suboptimal_on_slope(V, eta, th)
        except UnreachablePostureError:
            continue
        n_sub += 1
        phi_sub = float(evaluate(V, sol.q, sol.pose.position, sol.pose.rotation, terrain).phi)
        if res.phi > phi_sub * (1 + 1e-9):
            worse.append(("suboptimal", eta, th, res.phi, phi_sub))
    assert not worse
    assert n_sub > 50  # the comparison with the sub-optimal posture really happened


def test_gradient_vanishes_where_no_bound_is_active():
    # traction only (K_s = 0): the optimum is interior; Phi's gradient, by central differences
    # through the inverse model and analysis.evaluate (not the solver's kernel), vanishes there
    checked = 0
    for eta, th in random_slopes(12, seed=11, max_deg=30):
        terrain = slope_terrain(eta)
        res = optimal_posture(V, terrain, th, k_s=0.0)
        if res.active:
            continue
        assert res.converged
        g = fd(lambda p, t=terrain, y=th: phi_of(p, t, y, k_s=0.0), res.p)
        assert np.max(np.abs(g)) < 1e-4, (eta, th, g)
        # and it is a minimum: nearby postures are not better
        rng = np.random.default_rng(0)
        for _ in range(5):
            d = rng.normal(size=res.p.size) * 1e-3
            assert phi_of(res.p + d, terrain, th, k_s=0.0) >= res.phi - 1e-10
        checked += 1
    assert checked >= 6


def test_kkt_conditions_at_bounds():
    # default weights: bounds are active; grad Phi = sum lambda_j grad g_j with lambda_j >= 0
    for eta, th in random_slopes(8, seed=12, max_deg=30):
        terrain = slope_terrain(eta)
        res = optimal_posture(V, terrain, th)
        assert res.converged
        g = limits_of(res.p, terrain, th)
        active = np.nonzero(g < 1e-6)[0]
        assert active.size == len(res.active)
        grad = fd(lambda p, t=terrain, y=th: phi_of(p, t, y), res.p)
        G = fd(lambda p, t=terrain, y=th: limits_of(p, t, y), res.p)[active]
        lam, resid = nnls(G.T, grad)
        assert resid < 1e-4 * max(1.0, np.linalg.norm(grad)), (eta, th, resid)


def test_warm_start_and_callback():
    terrain = slope_terrain(math.radians(20))
    cold = optimal_posture(V, terrain, 0.7)
    seen: list[IterationRecord] = []
    warm = optimal_posture(
        V, slope_terrain(math.radians(21)), 0.7, x0=cold.p, callback=seen.append,
        record_history=True,
    )  # fmt: skip
    assert warm.converged
    assert warm.iterations < cold.iterations
    assert len(seen) == warm.iterations == len(warm.history)
    assert all(isinstance(r, IterationRecord) for r in seen)
    assert [r.iteration for r in seen] == list(range(1, warm.iterations + 1))
    # the same slope: the warm start is already optimal
    again = optimal_posture(V, terrain, 0.7, x0=cold.p)
    assert again.iterations <= 2 and np.isclose(again.phi, cold.phi, rtol=1e-9)


def test_result_is_frozen():
    res = optimal_posture(V, slope_terrain(0.2), 0.3)
    with pytest.raises(dataclasses.FrozenInstanceError):
        res.phi = 0.0
    with pytest.raises(ValueError):
        res.p[0] = 1.0
    assert res.to_dict()["status"] == "converged"


def test_not_converged_is_said_and_posture_stays_finite():
    terrain = slope_terrain(math.radians(25))
    res = optimal_posture(V, terrain, 1.0, max_iterations=1)
    assert res.status is OptimizationStatus.MAX_ITERATIONS and not res.converged
    assert np.all(np.isfinite(res.p)) and np.all(np.isfinite(res.q))
    full = optimal_posture(V, terrain, 1.0)
    assert full.phi <= res.phi


def test_impossible_request_is_infeasible_not_nan():
    # hips 2 m above the ground cannot be reached with 0.4 m legs
    res = optimal_posture(V, slope_terrain(0.1), 0.0, clearance=2.0)
    assert res.status is OptimizationStatus.INFEASIBLE
    assert "no admissible posture" in res.message
    assert np.all(np.isfinite(res.p))


def test_cg_runs_and_does_not_lose_to_its_start():
    terrain = slope_terrain(math.radians(15))
    cg = optimal_posture(V, terrain, 0.4, method="cg", max_iterations=60)
    q, pose, _ = nominal_on_slope(V, math.radians(15), 0.4)
    phi_nom = float(evaluate(V, q, pose.position, pose.rotation, terrain).phi)
    assert np.all(np.isfinite(cg.p)) and cg.phi <= phi_nom
    assert cg.max_violation <= 1e-4


def test_criteria_kernel_agrees_with_evaluate():
    rng = np.random.default_rng(13)
    for _ in range(10):
        eta, th = rng.uniform(0, 0.5), rng.uniform(0, 2 * np.pi)
        q, pose, terrain = nominal_on_slope(V, eta, th)
        q = q + np.c_[rng.uniform(-0.2, 0.2, (4, 2)), np.zeros((4, 2))]
        for lump in (False, True):
            # perturbed legs lift wheels off the plane: both paths compute the same algebra
            a = evaluate(
                V, q, pose.position, pose.rotation, terrain, lump_mass=lump, allow_off_ground=True
            )
            b = criteria_terms(V, q, pose.position, pose.rotation, terrain, lump_mass=lump)
            assert np.allclose(a.forces, b.forces, atol=1e-10)
            assert np.allclose(a.theta, b.theta, atol=1e-12)
            assert np.isclose(a.phi, b.phi, rtol=1e-12) or (np.isinf(a.phi) and np.isinf(b.phi))


def test_floor_extension_is_exact_above_and_smooth_at_the_floor():
    x = np.array([THETA_FLOOR, 2 * THETA_FLOOR, 0.5])
    assert np.allclose(_floor_inverse_square(x, THETA_FLOOR), 1 / x**2)
    h = 1e-9
    below = _floor_inverse_square(np.array([THETA_FLOOR - h]), THETA_FLOOR)[0]
    above = _floor_inverse_square(np.array([THETA_FLOOR + h]), THETA_FLOOR)[0]
    slope = (above - below) / (2 * h)
    assert np.isclose(slope, -2 / THETA_FLOOR**3, rtol=1e-4)
    assert np.isfinite(_floor_inverse_square(np.array([-1.0]), THETA_FLOOR)).all()


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"method": "newton"}, "method"),
        ({"k_s": -1.0}, "k_s"),
        ({"k_s": 0.0, "k_rho": 0.0}, "both 0"),
        ({"friction": float("nan")}, "friction"),
        ({"x0": np.zeros(5)}, "shape"),
        ({"x0": np.array([0, 0, -0.25, 0.3, 0.3, -0.3, np.inf])}, "finite"),
        ({"x0": np.array([0, 0, -0.25, 5.0, 0.3, -0.3, -0.3])}, "outside the bounds"),
        ({"bounds": (np.zeros(7), np.zeros(7))}, "lower < upper"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"clearance": float("nan")}, "clearance"),
    ],
)
def test_bad_input_is_named(kwargs, match):
    with pytest.raises(InvalidParameterError, match=match):
        optimal_posture(V, slope_terrain(0.1), 0.0, **kwargs)


def test_near_flat_ground_reaches_the_level_family():
    # SciPy 1.17's SLSQP stopped at Phi 4.22 (KKT residual 4.3) from the best single seed here,
    # and reported success; the level body gives 3.04 on this almost flat ground
    eta, th = 0.0014802305914912448, 3.402132231646454
    terrain = slope_terrain(eta)
    res = optimal_posture(V, terrain, th)
    assert res.converged and res.admissible and res.kkt_residual < 1e-3
    level = optimal_posture(V, slope_terrain(0.0), 0.0)
    assert res.phi <= level.phi * (1 + 1e-3)


def test_a_false_convergence_claim_is_caught(monkeypatch):
    import hylos.posture.optimal as opt

    def lazy_solver(at, start, lo, hi, max_iterations, tolerance, on_iteration):
        return start.copy(), OptimizationStatus.CONVERGED, "pretends", 0

    monkeypatch.setattr(opt, "_slsqp", lazy_solver)
    monkeypatch.setattr(opt._local, "COMPILED_SQP", False)  # the stub is the local solver
    terrain = slope_terrain(math.radians(20))
    start = optimal_posture(V, terrain, 0.5, max_iterations=1, multistart=False).p
    res = optimal_posture(V, terrain, 0.5, x0=start, multistart=False)
    assert res.status is OptimizationStatus.STALLED and not res.converged
    assert res.kkt_residual > 1e-3 and "not stationary" in res.message
    assert res.admissible  # still an admissible posture, said to be not optimal


def test_cold_start_runs_from_every_seed_and_keeps_the_best():
    terrain = slope_terrain(math.radians(25))
    res = optimal_posture(V, terrain, math.radians(70))
    from hylos.posture.optimal import default_posture_bounds
    from hylos.posture.seeds import posture_seeds

    lo, hi = default_posture_bounds(V)
    seeds = posture_seeds(V, terrain, np.zeros(2), math.radians(70), "exact", lo, hi)
    names = [s for s, _ in seeds]
    assert names == ["level", "suboptimal", "nominal", "crouched", "crouched level"]
    screened = {"screen 1", "screen 2"}
    started = {s.removesuffix(" (continued)") for s in res.starts}
    assert len(res.starts) >= 2 and started <= set(names) | screened
    for name, p in seeds:
        single = optimal_posture(V, terrain, math.radians(70), x0=p, multistart=False)
        if single.admissible:
            assert res.phi <= single.phi * (1 + 1e-9), name


def test_infeasible_result_names_the_failed_constraint():
    res = optimal_posture(V, slope_terrain(0.1), 0.0, clearance=2.0)
    assert not res.admissible
    assert "hip clearance >= 2.000 m" in res.failed_constraint
    assert res.to_dict()["failed_constraint"] == res.failed_constraint


def test_an_admissible_start_is_kept_when_every_run_ends_outside(monkeypatch):
    import hylos.posture.optimal as opt

    def wandering_solver(at, start, lo, hi, max_iterations, tolerance, on_iteration):
        x = start.copy()
        x[2] = hi[2]  # the platform pushed up to the box: hips far above reach
        return x, OptimizationStatus.STALLED, "wandered off", 3

    monkeypatch.setattr(opt, "_slsqp", wandering_solver)
    monkeypatch.setattr(opt._local, "COMPILED_SQP", False)  # the stub is the local solver
    monkeypatch.setattr(opt, "_strict", lambda prob, p: True if p[2] < -0.2 else False)
    res = optimal_posture(V, slope_terrain(math.radians(10)), 0.3)
    assert res.admissible and res.max_violation <= 1e-6
    assert res.status is OptimizationStatus.STALLED and "kept the best admissible start" in (
        res.message
    )
