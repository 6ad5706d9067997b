"""The on-line use of the optimiser: the anytime time budget, and the target's family hysteresis."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.control import OptimalTarget
from hylos.errors import InvalidParameterError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture.optimal import OptimizationStatus, optimal_posture
from hylos.posture.seeds import nominal_posture_vector

V = HylosClosedForm()


def test_a_spent_time_budget_returns_an_admissible_posture_and_says_so():
    terrain, yaw = slope_terrain(math.radians(25)), math.radians(90)
    # an admissible start on this terrain (one iteration from the level seed)
    start = optimal_posture(V, terrain, yaw, x0=nominal_posture_vector(V), max_iterations=1,
                            multistart=False)  # fmt: skip
    assert start.admissible
    unlimited = optimal_posture(V, terrain, yaw, x0=start.p, multistart=False)
    assert unlimited.converged
    short = optimal_posture(V, terrain, yaw, x0=start.p, multistart=False, time_budget=1e-6)
    assert short.status is OptimizationStatus.TIME_BUDGET and not short.converged
    assert "time budget" in short.message
    assert short.admissible and np.all(np.isfinite(short.p))
    assert unlimited.phi * (1 - 1e-9) <= short.phi <= start.phi * (1 + 1e-9)
    cold = optimal_posture(V, terrain, yaw, time_budget=1e-6)
    assert cold.status is OptimizationStatus.TIME_BUDGET and np.all(np.isfinite(cold.p))
    assert cold.admissible  # the best admissible start, at least
    # a warm start that the new terrain makes inadmissible: said, never a success
    moved = optimal_posture(V, slope_terrain(math.radians(31)), math.radians(61),
                            x0=optimal_posture(V, slope_terrain(math.radians(30)),
                                               math.radians(60)).p,
                            multistart=False, time_budget=1e-6)  # fmt: skip
    assert moved.status is OptimizationStatus.TIME_BUDGET
    assert moved.admissible or "within the time budget" in moved.message


def test_a_generous_time_budget_changes_nothing():
    terrain, yaw = slope_terrain(math.radians(30)), math.radians(60)
    a = optimal_posture(V, terrain, yaw)
    b = optimal_posture(V, terrain, yaw, time_budget=600.0)
    assert b.status is a.status is OptimizationStatus.CONVERGED
    assert np.array_equal(a.p, b.p) and a.phi == b.phi


@pytest.mark.parametrize("budget", [0.0, -1.0, float("nan"), True, "1 ms"])
def test_a_bad_time_budget_is_named(budget):
    with pytest.raises(InvalidParameterError, match="time_budget"):
        optimal_posture(V, slope_terrain(0.1), 0.0, time_budget=budget)
    with pytest.raises(InvalidParameterError, match="time_budget"):
        OptimalTarget(V, time_budget=budget)


@pytest.mark.parametrize("every", [0, -2, 1.5, True])
def test_a_bad_global_period_is_named(every):
    with pytest.raises(InvalidParameterError, match="global_every"):
        OptimalTarget(V, global_every=every)


LEVEL = nominal_posture_vector(V)
P_WARM = LEVEL + np.array([0.0, 0.0, 0.01, 0.0, 0.0, 0.0, 0.0])  # the family it is in
P_OTHER = LEVEL + np.array([0.3, 0.0, 0.1, 0.05, 0.05, -0.05, -0.05])  # another family


class ScriptedSolver:
    """optimal_posture's stand-in: warm solves answer P_WARM, cold ones P_OTHER."""

    def __init__(self, phi_warm, phi_other, warm_ok=True):
        self.phi_warm, self.phi_other, self.warm_ok = phi_warm, phi_other, warm_ok
        self.calls: list[dict] = []

    def __call__(self, vehicle, terrain, yaw, **kw):
        self.calls.append(kw)
        if kw["x0"] is None:
            return SimpleNamespace(p=P_OTHER, phi=self.phi_other, failed_constraint="")
        failed = "" if self.warm_ok else "FL_hip <= 50.0 deg"
        return SimpleNamespace(p=P_WARM, phi=self.phi_warm, failed_constraint=failed)


def _run(solver, ticks, **kw):
    from test_optimal_target import _flat_input

    target = OptimalTarget(V, max_rate=None, **kw)
    target._solve = solver
    outs = [target(_flat_input(0.1 * k)) for k in range(ticks)]
    return target, outs


@pytest.mark.parametrize(("ratio", "switch"), [(0.99, False), (0.975, False), (0.95, True)])
def test_the_global_solve_replaces_the_warm_family_only_beyond_the_hysteresis(ratio, switch):
    solver = ScriptedSolver(phi_warm=10.0, phi_other=10.0 * ratio)
    # tick 0 cold (P_OTHER); the scripted warm answers then stay on P_WARM
    target, outs = _run(solver, 5, global_every=2, switch_hysteresis=0.03)
    warm_calls = [c for c in solver.calls if c["x0"] is not None]
    assert all(c["multistart"] is False for c in warm_calls)  # warm solves keep their family
    cold_calls = [c for c in solver.calls if c["x0"] is None]
    assert len(cold_calls) == 1 + 2  # the first tick, then every second warm tick
    expect = P_OTHER if switch else P_WARM
    np.testing.assert_allclose(outs[2], expect)
    np.testing.assert_allclose(outs[1], P_WARM)  # not a global tick
    assert target.family_switches == {0: 2 if switch else 0}


def test_an_inadmissible_warm_answer_takes_the_global_one():
    solver = ScriptedSolver(phi_warm=5.0, phi_other=50.0, warm_ok=False)
    target, outs = _run(solver, 3)  # global_every None: only because the warm one failed
    np.testing.assert_allclose(outs[1], P_OTHER)
    assert len([c for c in solver.calls if c["x0"] is None]) == 3


def test_the_real_target_stays_in_its_family_on_a_side_slope():
    # 25/90: the level family (Phi ~5.75) and the crouched one (~5.33) both lie within a
    # 30 deg tilt box; warm-started ticks from the level family never jump without the
    # global solve, and the global solve takes the crouched one (7 % lower)
    level = optimal_posture(V, slope_terrain(math.radians(25)), math.radians(90), x0=LEVEL,
                            multistart=False)  # fmt: skip
    best = optimal_posture(V, slope_terrain(math.radians(25)), math.radians(90))
    assert best.phi < 0.95 * level.phi
