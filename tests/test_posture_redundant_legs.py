"""Legs with more posture joints than p fixes (the quadruped's abduction): the inverse posture
model resolves the redundancy (nominal track), so the sub-optimal posture is never narrower."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import evaluate, nominal_on_slope, slope_terrain
from hylos.errors import UnreachablePostureError
from hylos.model.registry import get_vehicle
from hylos.posture.inverse import newton_inverse
from hylos.posture.slope_map import suboptimal_on_slope

QUAD = get_vehicle("quadruped")


def margin_of(q, pose, terrain):
    return float(evaluate(QUAD, q, pose.position, pose.rotation, terrain).margin)


def test_issue_case_suboptimal_margin_not_below_nominal():
    # was 10.2 deg (sub-optimal) against 16.4 deg (nominal): the downhill legs abducted inwards
    eta, th = math.radians(15), math.radians(90)
    sol, terrain = suboptimal_on_slope(QUAD, eta, th)
    q, pose, _ = nominal_on_slope(QUAD, eta, th)
    assert margin_of(sol.q, sol.pose, terrain) >= margin_of(q, pose, terrain)
    y_nom = QUAD.chain(QUAD.q_nominal).wheel_center[:, 1]
    assert np.allclose(QUAD.chain(sol.q).wheel_center[:, 1], y_nom, atol=1e-9)


@pytest.mark.parametrize("eta_deg", [5.0, 10.0, 15.0])
@pytest.mark.parametrize("heading_deg", [0.0, 30.0, 60.0, 90.0, 135.0, 180.0])
def test_suboptimal_never_narrower_than_nominal(eta_deg, heading_deg):
    eta, th = math.radians(eta_deg), math.radians(heading_deg)
    try:
        sol, terrain = suboptimal_on_slope(QUAD, eta, th)
    except UnreachablePostureError:
        pytest.skip("outside the leg workspace")
    q, pose, _ = nominal_on_slope(QUAD, eta, th)
    assert margin_of(sol.q, sol.pose, terrain) >= margin_of(q, pose, terrain) - 1e-9


def test_the_answer_does_not_depend_on_the_start():
    terrain = slope_terrain(math.radians(12))
    sol, _ = suboptimal_on_slope(QUAD, math.radians(12), 1.0)
    p = np.array([0.0, 0.0, -0.36, 0.25, 0.25, -0.25, -0.25])
    starts = [QUAD.q_nominal, sol.q, QUAD.q_nominal + 0.15 * np.array([1, 0.3, -0.5, 0])]
    answers = []
    for q0 in starts:
        q, _, _, res, _ = newton_inverse(QUAD, p, terrain, (0.0, 0.0), 1.0, q0=np.array(q0))
        assert res < 1e-9
        answers.append(q)
    for q in answers[1:]:
        assert np.allclose(q, answers[0], atol=1e-7)


@pytest.mark.parametrize("heading_deg", [30.0, 90.0, 150.0])
@pytest.mark.parametrize("eta_deg", [15.0, 30.0])
def test_inverse_is_mirror_equivariant(eta_deg, heading_deg):
    # issue 11 item 3: at 30 deg the downhill legs stretch straight (a singular optimum of the
    # track task) and the heading and its mirror ended 1e-3 rad apart (rho_max 0.660 vs 0.634)
    from hylos.model.symmetry import joint_signs, mirror_pairs
    from hylos.posture.slope_map import suboptimal_vector

    sigma = np.array(mirror_pairs(QUAD))
    sign = joint_signs(QUAD, sigma)
    terrain = slope_terrain(math.radians(eta_deg))
    p = suboptimal_vector(QUAD)
    th = math.radians(heading_deg)
    q, pos, _, res, _ = newton_inverse(QUAD, p, terrain, (0.0, 0.0), th)
    q_m, pos_m, _, res_m, _ = newton_inverse(QUAD, p, terrain, (0.0, 0.0), -th)
    assert abs(res - res_m) < 1e-12  # (a heading whose sub-optimal posture is out of reach too)
    assert np.allclose(sign[sigma] * q_m[sigma], q, atol=1e-12)
    assert abs(pos[2] - pos_m[2]) < 1e-12


def test_compiled_chain_equals_mujoco():
    from hylos.posture.fast_chain import posture_chain

    chain = posture_chain(QUAD)
    q = QUAD.q_nominal + np.random.default_rng(3).uniform(-0.4, 0.4, (6, 4, 4))
    fast, ref = chain(q), QUAD.chain(q)
    for field in ("wheel_center", "wheel_axis", "joint_axis", "joint_anchor", "com"):
        assert np.allclose(getattr(fast, field), getattr(ref, field), atol=1e-12), field
    assert fast.mass == pytest.approx(ref.mass, rel=1e-12)


def test_optimal_posture_on_a_gentle_side_slope_is_admissible():
    # was 'NOT ADMISSIBLE: RR_knee <= -5.7 deg' (violation 1.6 rad): the inverse model's warm
    # start came from a trial posture with a knee bent the other way, and every later
    # evaluation followed it onto that branch; the slope map stopped at its first slope
    from hylos.posture.optimal import default_clearance, default_posture_bounds, optimal_posture

    res = optimal_posture(
        QUAD, slope_terrain(math.radians(1.0)), math.radians(90.0), tolerance=1e-6,
        bounds=default_posture_bounds(QUAD), clearance=default_clearance(QUAD),
    )  # fmt: skip
    assert res.admissible, res.message
    assert np.all(res.q <= QUAD.q_upper + 1e-6) and np.all(res.q >= QUAD.q_lower - 1e-6)
