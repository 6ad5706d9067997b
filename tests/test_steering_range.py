"""Posture rates slowed to what a limited steering range can follow (control/steering_range.py).

The zoo's quad_steer (steering +-1 rad) levelling from a 12 deg side slope: at low speed the
wheel lines of Eq. (19) are nearly lateral and their nearest roots mirrored left/right; clipped,
the wheels were dragged sideways at -1, +1, -1, +1 and MuJoCo's yaw went 0.094 rad off.
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hylos.control.controller import SensorReading
from hylos.control.steering_angles import reachable_line
from hylos.control.steering_range import SLIP_TOL, posture_scale, range_slip
from hylos.sim.summary import summarize

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
ROLL = math.radians(12.0)


def test_range_slip_is_the_least_side_slip_within_the_range() -> None:
    sigma = np.array([[0.0, 1.0, 0.0]] * 3)
    mu = np.array([[0.0, 0.0, 1.0]] * 3)
    # sigma(d) = y cos d - x sin d: a lateral line is out of +-1 rad, a diagonal one is in
    v = np.array([[0.0, -0.18, 0.0], [0.1, -0.1, 0.0], [0.0, -0.18, 0.0]])
    lo = np.array([-1.0, -1.0, -2.0])
    hi = np.array([1.0, 1.0, 2.0])
    slip = range_slip(sigma, mu, v, np.zeros(3), lo, hi)
    np.testing.assert_allclose(slip, [0.18 * math.cos(1.0), 0.0, 0.0], atol=1e-12)
    # sigma is the axis at the current angle: from 0.5 rad, [-1, 1] is d in [-1.5, 0.5]
    s2 = range_slip(sigma[:1], mu[:1], v[:1], np.array([0.5]), lo[:1], hi[:1])
    np.testing.assert_allclose(s2, [0.18 * math.cos(1.5)], atol=1e-12)


def test_reachable_line_takes_the_root_nearest_the_range() -> None:
    # roots pi apart (orthogonal axes): 1.45 (0.45 beyond +1) or 1.45 - pi (0.69 beyond -1)
    line, beyond = reachable_line([1.45, 1.45, 0.3, 2.0], -1.0, 1.0, [True, False, True, True])
    np.testing.assert_allclose(line, [1.0, 1.0, 0.3, -1.0])
    np.testing.assert_allclose(beyond, [0.45, 0.45, 0.0, math.pi - 3.0], atol=1e-12)


def test_posture_scale_is_the_largest_factor_within_the_slip_tolerance() -> None:
    per_leg = np.array([0.5, 0.1])
    own = np.array([0.0, 0.002])  # the trajectory's own slip is not the posture's doing

    def slip_of(s):
        return np.asarray(s)[..., None] * per_leg + own

    s = posture_scale(slip_of, ())
    assert SLIP_TOL / 0.5 - 2.0**-23 <= s <= SLIP_TOL / 0.5  # bisection: the feasible side
    assert posture_scale(lambda s: np.zeros(np.shape(s) + (2,)), ()) == 1.0
    both = posture_scale(lambda s: np.asarray(s)[..., None] * per_leg * [[1.0], [0.01]], (2,))
    np.testing.assert_allclose(both, [SLIP_TOL / 0.5, SLIP_TOL / 0.005], atol=2.0**-22)


@pytest.fixture(scope="module")
def quad_steer():
    from hylos.sim.scenario import load_scenario

    sc = load_scenario(ZOO / "quad_steer.toml")
    return sc, sc.build_vehicle()


def _command(sc, vehicle, v_t, roll=ROLL, batch=None):
    from hylos.sim.scenario import build_controller

    ctl = build_controller(sc, vehicle)
    q = vehicle.q_nominal if batch is None else np.stack([vehicle.q_nominal] * batch)
    reading = SensorReading(pitch=np.zeros(np.shape(roll)), roll=np.asarray(roll), q=q, time=0.0)
    return ctl, ctl.step(reading, np.asarray(v_t, dtype=float))


def test_levelling_at_rest_neither_steers_nor_slips(quad_steer) -> None:
    sc, vehicle = quad_steer
    ctl, cmd = _command(sc, vehicle, [0.0, 0.0, 0.0])
    # was -1, +1, -1, +1 (the steering limits), the wheels then dragged sideways
    np.testing.assert_allclose(cmd.steering, 0.0, atol=1e-9)
    assert ctl.range_ticks == 1
    full = ctl.K[0] * ROLL  # the roll rate Eq. (24) asks [rad/s]
    assert 0.0 < abs(cmd.pdot[0]) < 0.05 * full  # (almost) no levelling without side slip


@pytest.mark.parametrize("speed", [0.02, 0.1])
def test_levelling_while_driving_steers_every_wheel_alike_within_range(quad_steer, speed) -> None:
    sc, vehicle = quad_steer
    ctl, cmd = _command(sc, vehicle, [speed, 0.0, 0.0])
    steer = np.asarray(cmd.steering)
    assert np.all(steer < 0.0)  # was -1, +1, -1, +1 at 0.02 m/s (MuJoCo's speed ramp)
    assert not np.any(cmd.steering_limited)  # Eq. (19) is met within the range
    assert np.all(np.abs(steer) <= 1.0)
    full = ctl.K[0] * ROLL
    assert 0.0 < abs(cmd.pdot[0]) < full  # slowed, not stopped


def test_lines_within_range_leave_the_command_as_it_was(quad_steer) -> None:
    sc, vehicle = quad_steer
    # 0.5 deg: the lines stay within one period's turn (1 rad/s) of straight ahead too (at
    # 1 deg they are 0.15 rad off, beyond the 0.1 rad a wheel whose steering moves its
    # contact may turn in a period: slowed since steering_range's turn limit)
    roll = math.radians(0.5)
    ctl, cmd = _command(sc, vehicle, [0.1, 0.0, 0.0], roll=roll)
    assert ctl.range_ticks == 0
    np.testing.assert_allclose(cmd.pdot[0], -ctl.K[0] * roll, rtol=1e-12)


def test_a_batch_is_slowed_per_run(quad_steer) -> None:
    sc, vehicle = quad_steer
    rolls = np.array([ROLL, math.radians(1.0)])
    _, both = _command(sc, vehicle, [0.02, 0.0, 0.0], roll=rolls, batch=2)
    for i, roll in enumerate(rolls):
        _, one = _command(sc, vehicle, [0.02, 0.0, 0.0], roll=roll)
        np.testing.assert_allclose(both.steering[i], one.steering, atol=1e-9)
        np.testing.assert_allclose(both.qdot[i], one.qdot, atol=1e-9)


def _opposite_ticks(steering: np.ndarray) -> int:
    """Ticks whose commanded angles reach beyond 0.3 rad on both sides (the flip pattern)."""
    return int(np.sum((steering.max(axis=1) > 0.3) & (steering.min(axis=1) < -0.3)))


def test_both_engines_steer_alike_and_mujoco_holds_the_heading(quad_steer) -> None:
    pytest.importorskip("mujoco")
    from hylos.sim.scenario import ENGINES, run_kinematic

    sc, _ = quad_steer
    runs = {
        "mujoco": ENGINES["mujoco"](sc.with_overrides(engine="mujoco", duration=3.0)),
        "kinematic": run_kinematic(sc.with_overrides(duration=3.0)),
    }
    signs = {}
    for name, log in runs.items():
        steering = np.asarray(log["steering_cmd"])
        assert _opposite_ticks(steering) == 0, name  # MuJoCo's was 16 ticks (0.05-0.8 s)
        early = np.asarray(log["time"]) < 1.5
        signs[name] = np.sign(steering[early].mean(axis=0))
    np.testing.assert_array_equal(signs["mujoco"], signs["kinematic"])
    yaw = np.asarray(runs["mujoco"]["yaw"])
    assert np.max(np.abs(yaw - yaw[0])) < 0.03  # was 0.094 rad at 1 s (5.4 deg)
    # each run says how many ticks its posture was slowed for the steering range
    for name, log in runs.items():
        assert log.meta["range_ticks"] > 0, name
        assert summarize(log)["range_ticks"] == log.meta["range_ticks"]


def test_a_run_without_steering_limits_counts_no_range_ticks() -> None:
    """rover6's steered legs follow their lines within range on its scenario's slope."""
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = load_scenario(Path(__file__).parents[1] / "examples" / "vehicles" / "rover6.toml")
    log = run_kinematic(sc.with_overrides(duration=2.0))
    assert log.meta["range_ticks"] == 0
    assert summarize(log)["range_ticks"] == 0
