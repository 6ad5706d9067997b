"""The Newton-inverse vehicles' gradients by forward differences (m + 1 postures instead of
the 2 m + 1 of central ones: optimal_posture's ``forward_differences``, a slope map's warm
solves, optimal_map.MAP_WARM_FORWARD): the same derivatives to their accuracy, and the
optimal posture's chains of a slope map no worse than with central differences everywhere
(the earlier path) on a coarse grid."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.model.registry import get_vehicle
from hylos.posture import optimal_map
from hylos.posture.optimal import default_clearance, default_posture_bounds, optimal_posture
from hylos.posture.optimal_map import heading_chains
from hylos.posture.optimal_problem import PostureProblem
from hylos.posture.seeds import nominal_posture_vector
from hylos.posture.slope_map import MAP_TOLERANCE

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
NEWTON_VEHICLES = ["quadruped", str(ZOO / "rover6.urdf"), str(ZOO / "slider4.xml")]


def _problem(vehicle, forward, slope=15.0, heading=60.0):
    return PostureProblem(
        vehicle, slope_terrain(math.radians(slope)), np.zeros(2), math.radians(heading), 1.0,
        1.0, "exact", "force-angle", False, default_clearance(vehicle),
        forward_differences=forward,
    )  # fmt: skip


@pytest.mark.parametrize("name", [*NEWTON_VEHICLES, str(ZOO / "quad_steer.xml")])
def test_forward_differences_equal_central_ones_to_their_accuracy(name):
    """|forward - central| <= 2e-3 of the largest entry (measured: <= 7e-4, the quadruped's
    knee-limit rows; 1.5e-6 for rover6 and slider4) at postures around the nominal one."""
    v = get_vehicle(name)
    rng = np.random.default_rng(3)
    p0 = nominal_posture_vector(v)
    scale = np.r_[0.03, 0.03, 0.01, np.full(v.n_legs, 0.03)]
    compared = 0
    for p in p0 + rng.normal(0.0, 1.0, (6, p0.size)) * scale:
        central = _problem(v, False)
        forward = _problem(v, True)
        assert not central.forward_differences and forward.forward_differences
        assert forward.difference_postures(p).shape == (p.size + 1, p.size)
        assert central.difference_postures(p).shape == (2 * p.size + 1, p.size)
        a, b = central.with_gradient(p), forward.with_gradient(p)
        np.testing.assert_array_equal(b["phi"], a["phi"])  # the values are not differences
        np.testing.assert_array_equal(b["g"], a["g"])
        if not math.isfinite(a["phi"]):
            continue
        compared += 1
        for key in ("log_grad", "gjac"):
            scale_k = np.max(np.abs(a[key]))
            assert np.max(np.abs(b[key] - a[key])) <= 2e-3 * scale_k, key
    assert compared >= 3


def test_hylos_closed_form_keeps_central_differences():
    assert not _problem(get_vehicle("hylos"), True).forward_differences


def _chains(vehicle, forward, monkeypatch):
    monkeypatch.setattr(optimal_map, "MAP_WARM_FORWARD", forward)
    opts = dict(
        bounds=default_posture_bounds(vehicle), clearance=default_clearance(vehicle),
        tolerance=MAP_TOLERANCE,
    )  # fmt: skip
    slopes = np.radians(np.arange(0.0, 41.0, 10.0))
    headings = np.radians([60.0, 120.0])
    chains = heading_chains(
        vehicle, slopes, headings, vehicle.friction, opts, workers=1, stop_early=False
    )
    return np.array([c.phi for c in chains])


@pytest.mark.skipif(os.environ.get("HYLOS_JIT", "1").strip() == "0", reason="slow uncompiled")
@pytest.mark.parametrize("name", NEWTON_VEHICLES)
def test_optimal_chains_with_forward_differences_are_no_worse(name, monkeypatch):
    """Every cell admissible where central differences everywhere found an admissible
    optimum; rover6 and slider4 (one optimum per cell) reach the same Phi to 1e-6; the
    quadruped's Phi has many local minima (a chain lands in another one when its path
    changes, either way: measured on this grid 0.96-1.05 x, on the default one's headings
    90-180 deg up to 1.3 x and down to 0.8 x), so per cell within 25 % and on average (mean
    log ratio) within 2 %."""
    v = get_vehicle(name)
    central = _chains(v, False, monkeypatch)
    forward = _chains(v, True, monkeypatch)
    ok = np.isfinite(central)
    assert ok.sum() >= 8
    assert np.all(np.isfinite(forward[ok]))
    ratio = forward[ok] / central[ok]
    if name == "quadruped":
        assert np.max(ratio) <= 1.25
        assert np.mean(np.log(ratio)) <= 0.02
    else:
        np.testing.assert_allclose(forward[ok], central[ok], rtol=1e-6)


def test_the_best_admissible_posture_keeps_the_record_it_was_admissible_with():
    """The Newton inverse's answer at a posture depends on its start (the problem's warm
    start, moved by every evaluation): re-evaluated at the end of a solve, the best admissible
    posture it had evaluated came out with a rear knee 0.022 rad beyond its limit (another
    branch of the leg), and the quadruped's cell 40 deg / 120 deg of a map had no admissible
    optimum (a cold solve with forward differences). The result now keeps that posture's own
    evaluation."""
    v = get_vehicle("quadruped")
    res = optimal_posture(
        v, slope_terrain(math.radians(40.0)), math.radians(120.0),
        bounds=default_posture_bounds(v), clearance=default_clearance(v),
        tolerance=MAP_TOLERANCE, forward_differences=True,
    )  # fmt: skip
    assert res.admissible and res.max_violation == 0.0, res.failed_constraint
    assert np.all(res.q <= v.q_upper) and np.all(res.q >= v.q_lower)


def test_the_answer_keeps_the_configuration_its_record_was_evaluated_with():
    """A warm solve (a map's, from the previous slope's optimum) whose last point was not
    admissible returns the best admissible posture it evaluated; its joints, tip-over angles
    and forces were then computed again by the Newton inverse from another warm start, which
    landed on another branch of a leg: q 0.040 rad outside the joint limits and m_s 0.5210
    instead of 0.5202, in a result reported admissible (the quadruped's map at 100 deg / 34
    deg). They now come from the evaluation the answer was judged by."""
    from hylos.criteria.objective import objective
    from hylos.posture.optimal_map import limit_margin

    v = get_vehicle("quadruped")
    x0 = [0.5661239396831758, -0.11229404458987677, -0.13087764385499237, 0.3764312554642454,
          0.5355943110017524, -0.643162425498429, -0.6431624254984913]  # fmt: skip
    res = optimal_posture(
        v, slope_terrain(math.radians(34.0)), math.radians(100.0), x0=x0, multistart=False,
        bounds=default_posture_bounds(v), clearance=default_clearance(v),
        tolerance=MAP_TOLERANCE, forward_differences=True,
    )  # fmt: skip
    assert res.admissible and res.max_violation <= 1e-6
    # within the optimiser's feasibility tolerance of the limits (the bug was 0.040 rad; the
    # solver's path, hence its last digits, changes with the rounding of any row of g)
    assert limit_margin(v, np.asarray(res.q)) >= -1e-6
    np.testing.assert_allclose(objective(res.theta, res.rho, 1.0, 1.0), res.phi, rtol=1e-9)
