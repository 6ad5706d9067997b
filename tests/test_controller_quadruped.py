"""Posture control of the built-in quadruped (hip abduction): it must not do worse than rigid."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hylos.control.controller import PostureController, SensorReading
from hylos.control.guard import GUARD_REACHED_MARGIN_TOLERANCE
from hylos.model.registry import get_vehicle
from hylos.model.vehicle import POSTURE
from hylos.sim.scenario import load_scenario, run_kinematic

SCENARIO = Path(__file__).parent / "data" / "quadruped_side_slope.toml"


def test_quadruped_side_slope_with_posture_control_is_not_worse_than_rigid():
    # tipped at 9.45-11.3 s: the downhill legs' abduction drifted to its limit (Eq. 22 leaves
    # the wheels' lateral motion to the minimum-norm solution); then m_s fell to 0.12 rad
    # against rigid's 0.29: the track hold ignored the minimum-norm rates' own lateral rate
    import math

    from hylos.analysis import evaluate, nominal_on_slope

    sc = load_scenario(SCENARIO)
    assert sc.controller == "suboptimal" and sc.duration >= 20.0
    log = run_kinematic(sc)
    margin = np.asarray(log.channels["margin"])
    quad = get_vehicle("quadruped")
    q, pose, terrain = nominal_on_slope(quad, math.radians(15.0), math.radians(90.0))
    rigid = float(evaluate(quad, q, pose.position, pose.rotation, terrain).margin)
    assert margin.min() >= rigid - 0.01, (float(margin.min()), rigid)
    assert margin[-1] > rigid  # the level body's larger margin is reached and kept
    assert not np.any(np.asarray(log.channels["joint_limited"])[-20:])
    from hylos.sim.summary import summarize

    summary = summarize(log)
    assert summary["guarded_ticks"] is not None  # the guard ran (and says how often it acted)


@pytest.mark.parametrize("fast", [True, False])
def test_the_commanded_lateral_wheel_rate_is_the_track_holds(fast):
    # on the nominal track the wheels must not be driven sideways while the body levels
    # (the hold used to add -K err to the minimum-norm rates' own lateral rate: the uphill
    # wheels were pushed outwards at ~0.3 m/s)
    quad = get_vehicle("quadruped")
    ctl = PostureController(quad, fast=fast, guard=False)
    q = quad.q_nominal.copy()
    cmd = ctl.step(SensorReading(pitch=0.0, roll=-0.26, q=q), [0.15, 0.0, 0.0])
    assert np.max(np.abs(cmd.p_error[:1])) > 0.2  # it is levelling: legs move
    h = 1e-6
    qdot = np.where(quad.role_mask(POSTURE), cmd.qdot, 0.0)
    y0 = quad.chain(q).wheel_center[:, 1]
    ydot = (quad.chain(q + h * qdot).wheel_center[:, 1] - y0) / h
    assert np.max(np.abs(ydot)) < 1e-4, ydot
    assert np.max(np.abs(qdot)) > 0.1


def test_lateral_drift_is_corrected_in_the_null_space():
    quad = get_vehicle("quadruped")
    ctl = PostureController(quad)
    q = quad.q_nominal.copy()
    q[:, 0] = -0.2  # every leg abducted the same way: wheels shifted sideways
    cmd = ctl.step(SensorReading(pitch=0.0, roll=0.0, q=q), [0.0, 0.0, 0.0])
    # the abduction rates bring the wheels back towards their nominal lateral positions
    assert np.all(cmd.qdot[:, 0] > 0), cmd.qdot[:, 0]


def _bad_target_step(guard):
    from hylos.control import FixedTarget

    quad = get_vehicle("quadruped")
    x = 0.05  # wheels drawn in under the body: a short wheelbase on a 15 deg climb
    bad = FixedTarget(np.array([0.0, 0.26, -0.36, x, x, -x, -x]))
    ctl = PostureController(quad, target=bad, guard=guard)
    reading = SensorReading(pitch=0.26, roll=0.0, q=quad.q_nominal.copy())
    return ctl, ctl.step(reading, [0.0, 0.0, 0.0])


def test_the_guard_keeps_the_rigid_posture_when_the_target_is_worse():
    import pytest

    with pytest.warns(RuntimeWarning, match="keeps the rigid posture"):
        ctl, cmd = _bad_target_step(guard=None)  # on by default for this vehicle
    assert ctl.target.guarded_ticks == 1 and ctl.target.ticks == 1
    assert "m_s" in ctl.target.last_reason or "rho_max" in ctl.target.last_reason
    # the rigid posture asked for: the measured one (legs at nominal), so no posture motion
    assert np.allclose(cmd.p_target, cmd.p, atol=1e-6)
    # without the guard the bad target is followed
    ctl, cmd = _bad_target_step(guard=False)
    assert np.allclose(cmd.p_target[3:], [0.05, 0.05, -0.05, -0.05])


def test_the_guard_lets_a_better_target_through():
    quad = get_vehicle("quadruped")
    ctl = PostureController(quad)  # sub-optimal target, guarded
    q = quad.q_nominal.copy()
    cmd = ctl.step(SensorReading(pitch=0.0, roll=-0.26, q=q), [0.0, 0.0, 0.0])
    assert ctl.target.guarded_ticks == 0 and ctl.target.ticks == 1
    assert abs(cmd.p_target[0]) < 1e-12  # the level body of the sub-optimal posture


def test_the_guard_reverts_to_rigid_when_the_reached_posture_is_worse():
    # a good target (the sub-optimal posture on the level) followed into a bad configuration:
    # the wheels drawn in under the body (flexion swung back, knees bent); the reached posture's
    # margin is lower than the rigid one's, so the run goes back to rigid and stays there
    quad = get_vehicle("quadruped")
    ctl = PostureController(quad)  # guarded
    bad = quad.q_nominal.copy()
    bad[:2, 1] += 0.5  # front legs: positive flexion swings the wheels back, under the body
    bad[2:, 1] -= 0.5  # rear legs: forward
    rigid_p = ctl.step(SensorReading(pitch=0.0, roll=0.0, q=quad.q_nominal.copy()), [0, 0, 0]).p
    assert ctl.target.reverted == {}
    with pytest.warns(RuntimeWarning, match="reached posture"):
        cmd = ctl.step(SensorReading(pitch=0.0, roll=0.0, q=bad), [0.0, 0.0, 0.0])
    assert "reached posture m_s" in ctl.target.last_reason
    assert set(ctl.target.reverted) == {0} and ctl.target.guarded_ticks == 1
    np.testing.assert_allclose(cmd.p_target, rigid_p, atol=1e-9)  # the rigid posture's p
    # latched: back at the nominal configuration the target stays the rigid posture
    cmd = ctl.step(SensorReading(pitch=0.0, roll=-0.26, q=quad.q_nominal.copy()), [0, 0, 0])
    assert ctl.target.guarded_ticks == 2
    np.testing.assert_allclose(cmd.p_target, cmd.p, atol=1e-6)  # rigid: what it measures
    ctl.reset()
    assert ctl.target.reverted == {} and ctl.target.guarded_ticks == 0


def test_the_guard_judges_the_reached_posture_against_the_rigid_one_as_realised():
    # compliant servos (a user's own, on MuJoCo) sag under the load before the controller acts:
    # all hips abducted 0.06 rad at the first tick, m_s 0.025 rad below the placed nominal.
    # That is the rigid posture as realised, not the controller's doing: no revert, the target
    # is adopted; a reached posture worse than that realised rigid one still reverts.
    quad = get_vehicle("quadruped")
    ctl = PostureController(quad)  # guarded sub-optimal target
    sagged = quad.q_nominal.copy()
    sagged[:, 0] += 0.06
    cmd = ctl.step(SensorReading(pitch=0.0, roll=0.0, q=sagged), [0.0, 0.0, 0.0])
    dm, drho = ctl.target.rigid_shortfall[0]
    assert dm > GUARD_REACHED_MARGIN_TOLERANCE  # the old check reverted here, at t = 0
    assert ctl.target.reverted == {} and ctl.target.guarded_ticks == 0
    assert 0 in ctl.target.adopted
    cmd = ctl.step(SensorReading(pitch=0.0, roll=0.0, q=sagged), [0.0, 0.0, 0.0])
    assert ctl.target.reverted == {} and ctl.target.rigid_shortfall[0] == (dm, drho)
    bad = sagged.copy()
    bad[:2, 1] += 0.5  # the wheels drawn in under the body: worse than the realised rigid
    bad[2:, 1] -= 0.5
    with pytest.warns(RuntimeWarning, match="reached posture m_s"):
        cmd = ctl.step(SensorReading(pitch=0.0, roll=0.0, q=bad), [0.0, 0.0, 0.0])
    assert set(ctl.target.reverted) == {0}
    assert np.isfinite(cmd.p_target).all()
    ctl.reset()
    assert ctl.target.rigid_shortfall == {} and ctl.target.adopted == set()
