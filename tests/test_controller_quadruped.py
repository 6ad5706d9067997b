"""Posture control of the built-in quadruped (hip abduction): it must not do worse than rigid."""

from __future__ import annotations

from pathlib import Path

import numpy as np

from hylos.control.controller import PostureController, SensorReading
from hylos.model.registry import get_vehicle
from hylos.sim.scenario import load_scenario, run_kinematic

SCENARIO = Path(__file__).parent / "data" / "quadruped_side_slope.toml"


def test_quadruped_side_slope_with_posture_control_does_not_tip():
    # tipped at 9.45-11.3 s: the downhill legs' abduction drifted to its limit (Eq. 22 leaves
    # the wheels' lateral motion to the minimum-norm solution)
    sc = load_scenario(SCENARIO)
    assert sc.controller == "suboptimal" and sc.duration >= 20.0
    log = run_kinematic(sc)
    margin = np.asarray(log.channels["margin"])
    assert np.all(margin > 0), float(margin.min())
    from hylos.sim.summary import summarize

    summary = summarize(log)
    assert summary["guarded_ticks"] is not None  # the guard ran (and says how often it acted)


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
