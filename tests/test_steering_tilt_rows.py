"""The optimiser's steering-tilt rows (posture/steering_tilt.py, posture/optimal_problem.py).

On vehicles whose steering moves the wheel's contact (steered knee legs, casters) the optimum
of session 12 folded the knees until the steering axes lay 80 deg from the ground normal, and
the guard (its rule: max(60 deg, the rigid posture's tilt)) refused it: the on-line optimal
target kept the rigid posture (unseen aks4: 141 of 151 ticks). With the rows the optimiser
keeps every axis within the guard's limit less STEER_TILT_SLACK; vehicles whose steering does
not move the contact get no row and the same answers.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hylos.control.controller import PostureController, SensorReading
from hylos.control.ground_plane import plane_of_normal
from hylos.control.targets import FixedTarget
from hylos.geometry.rotations import platform_to_world
from hylos.model.registry import get_vehicle
from hylos.posture import optimal_problem
from hylos.posture.optimal import optimal_posture
from hylos.posture.optimal_problem import PostureProblem, default_clearance
from hylos.posture.steering_tilt import (
    STEER_TILT_MAX,
    STEER_TILT_SLACK,
    steering_slots,
    steering_tilts,
    tilt_limits,
    tilt_rows,
)

ROOT = Path(__file__).resolve().parents[1]
ZOO = ROOT / "examples" / "vehicles"
QUAD_STEER = str(ZOO / "quad_steer.xml")
SHANK_STEER = str(ROOT / "tests" / "data" / "shank_steer4.xml")
MARGIN = (math.radians(10.0), 0.01)  # the on-line target's joint margin


def _side_slope(deg: float):
    a = math.radians(deg)
    normal = np.array([0.0, -math.sin(a), math.cos(a)])
    return plane_of_normal(normal), normal


def _tilts(v, q, p, normal) -> np.ndarray:
    legs, slots = steering_slots(v)
    R = platform_to_world(0.0, float(p[1]), float(p[0]))
    return steering_tilts(v.chain(q).joint_axis, legs, slots, R, normal)


def test_tilt_rows_are_the_angle_to_the_limit_to_first_order() -> None:
    limit = np.array([STEER_TILT_MAX, math.radians(75.0)])
    for tilt in (0.0, 0.5, 1.0, 1.5):
        c = np.cos(np.full(2, tilt))
        rows = tilt_rows(c, limit)
        assert np.all((rows >= 0) == (tilt <= limit))
        assert np.allclose(tilt_rows(-c, limit), rows)  # the axis' sign does not matter
    h = 1e-4
    near = tilt_rows(np.cos(limit - h), limit)
    np.testing.assert_allclose(near, h, rtol=1e-3)
    # the guard's limit: 60 deg, or the rigid posture's own tilt beyond it
    np.testing.assert_array_equal(tilt_limits(np.array([0.2, 1.3])), [STEER_TILT_MAX, 1.3])


@pytest.mark.parametrize("name", ["hylos", "quadruped", str(ZOO / "rover6.urdf")])
def test_vehicles_whose_steering_does_not_move_the_contact_get_no_row(name, monkeypatch):
    """Hylos (steering axis through the contact, closed form), the quadruped (no steering),
    rover6 (axes through the contacts): the problem and the optimum are those without rows."""
    v = get_vehicle(name)
    plane, _ = _side_slope(12.0)
    args = (v, plane, np.zeros(2), 0.0, 1.0, 1.0, "exact", "force-angle", False)
    prob = PostureProblem(*args, default_clearance(v))
    assert prob.steer_rows is None
    with_rows = optimal_posture(v, plane, 0.0, joint_margin=MARGIN)
    monkeypatch.setattr(optimal_problem, "STEER_TILT_ROWS", False)
    without = optimal_posture(v, plane, 0.0, joint_margin=MARGIN)
    np.testing.assert_array_equal(with_rows.p, without.p)
    assert with_rows.phi == without.phi


@pytest.mark.parametrize("name", [QUAD_STEER, SHANK_STEER], ids=["quad_steer", "shank_steer4"])
def test_the_optimum_keeps_the_steering_axes_within_the_guards_limit(name) -> None:
    """quad_steer on a 12 deg side slope: the rear axes of the optimum were 80.4 deg from the
    ground normal (the guard refused it); now within 60 deg - slack, and the guard follows it.
    shank_steer4's optimum is within too and sits at the edge of its legs' reach: the guard
    realises it higher (its clearance adapted, hylos.posture.suboptimal_reach), which tilts
    the FR axis 3 deg further (with a 1 deg slack: 62 deg, refused); the slack covers it."""
    v = get_vehicle(name)
    plane, normal = _side_slope(12.0)
    res = optimal_posture(v, plane, 0.0, joint_margin=MARGIN)
    assert res.admissible
    prob = PostureProblem(
        v, plane, np.zeros(2), 0.0, 1.0, 1.0, "exact", "force-angle", False, default_clearance(v)
    )  # fmt: skip
    rows = prob.steer_rows
    assert rows is not None and len(rows.names) == len(steering_slots(v)[0])
    assert prob.constraint_names()[-len(rows.names) :] == rows.names
    tilts = _tilts(v, res.q, res.p, normal)
    assert np.all(tilts <= rows.limits + 1e-6), np.degrees(tilts)
    ctl = PostureController(v, target=FixedTarget(res.p))
    ctl.step(SensorReading(pitch=0.0, roll=math.radians(12.0), q=v.q_nominal, time=0.0),
             np.array([0.1, 0.0, 0.0]))  # fmt: skip
    guard = ctl.target
    assert guard.guarded_ticks == 0, guard.last_reason


def test_without_the_rows_the_optimum_lays_quad_steers_axes_down(monkeypatch) -> None:
    """The rows are what keeps the axes up: without them quad_steer's optimum is the
    session-12 one (rear axes beyond the guard's limit, a higher m_s)."""
    v = get_vehicle(QUAD_STEER)
    plane, normal = _side_slope(12.0)
    res = optimal_posture(v, plane, 0.0, joint_margin=MARGIN)
    monkeypatch.setattr(optimal_problem, "STEER_TILT_ROWS", False)
    bare = optimal_posture(v, plane, 0.0, joint_margin=MARGIN)
    assert np.max(_tilts(v, bare.q, bare.p, normal)) > STEER_TILT_MAX + STEER_TILT_SLACK
    assert bare.phi < res.phi  # the rows cost Phi: they are active


def test_the_guard_follows_the_online_optimal_target_on_quad_steer() -> None:
    """--controller optimal on quad_steer (kinematic, 12 deg side slope, 4 s): session 12's
    guard refused the optimum on 46 of 101 ticks of a 10 s run (a rear axis 88 deg from the
    normal), m_s ended at the rigid 0.304; now no tick is refused and m_s rises to 0.50
    without ever falling below the rigid run's."""
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = load_scenario(ZOO / "quad_steer.toml").with_overrides(duration=4.0)
    rigid = np.asarray(run_kinematic(sc.with_overrides(controller="none"))["margin"])
    log = run_kinematic(sc.with_overrides(controller="optimal"))
    margin = np.asarray(log["margin"])
    assert log.meta["guarded_ticks"] == 0, log.meta["guard_reason"]
    assert margin.min() >= rigid.min() - 3e-3
    assert margin[-1] > rigid[-1] + 0.1
