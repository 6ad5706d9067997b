"""The posture controller (Eq. 24): decay at the rate K_p sets, limits, bad sensors."""

import math

import numpy as np
import pytest

from hylos.control.controller import (
    FixedTarget,
    PostureController,
    SensorReading,
    SuboptimalTarget,
    average_plane_normal,
    nominal_posture,
)
from hylos.errors import InvalidParameterError, SensorError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.params import HylosParams
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain import PlaneTerrain

VEHICLE = HylosClosedForm()


def reading(pitch=0.0, roll=0.0, q=None, normals=None):
    return SensorReading(
        pitch=np.asarray(pitch),
        roll=np.asarray(roll),
        q=VEHICLE.q_nominal if q is None else q,
        normals=normals,
    )


def test_nominal_posture_and_suboptimal_target():
    xn, zg = nominal_posture(VEHICLE)
    np.testing.assert_allclose(xn, [0.3, 0.3, -0.3, -0.3], atol=1e-12)  # +-(l_x + l_1)
    assert zg == pytest.approx(-0.25)  # -(l_2 + r_w)
    t = SuboptimalTarget.for_vehicle(VEHICLE, pitch=0.2)
    c = PostureController(VEHICLE, target=t)
    cmd = c.step(reading(), [0, 0, 0])
    # Eq. (28) by hand: x_n / cos(psi) - z_g tan(psi)
    expect = np.array([0.3, 0.3, -0.3, -0.3]) / math.cos(0.2) + 0.25 * math.tan(0.2)
    np.testing.assert_allclose(cmd.p_target[3:], expect)
    assert cmd.p_target[0] == 0 and cmd.p_target[1] == 0.2


def test_zero_error_gives_zero_posture_rates_and_straight_wheels():
    c = PostureController(VEHICLE)
    cmd = c.step(reading(), [0.2, 0.0, 0.0])
    np.testing.assert_allclose(cmd.p_error, 0.0, atol=1e-12)
    np.testing.assert_allclose(cmd.qdot[:, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(cmd.steering, 0.0, atol=1e-12)
    # pure rolling at 0.2 m/s: spin omega about sigma = +y moves the bottom point P = C - r_w z
    # at omega y x (-r_w z) = -r_w omega x, which must cancel the platform's +0.2 x: omega = v/r_w
    np.testing.assert_allclose(cmd.qdot[:, 3], 0.2 / 0.05, rtol=1e-9)


def test_average_plane_normal_recovers_a_tilted_ground():
    """Wheels on a plane tilted in the platform frame: the fitted normal is that plane's."""
    q = VEHICLE.q_nominal.copy()
    q[:2, 1] += 0.3  # front knees: front contacts higher -> ground tilted
    chain = VEHICLE.chain(q)
    n = average_plane_normal(chain, VEHICLE.wheel_radius, iterations=4)
    c = chain.wheel_center  # the four centres are coplanar here (left/right symmetric)
    plane_n = np.cross(c[1] - c[2], c[0] - c[3])
    plane_n = plane_n / np.linalg.norm(plane_n) * np.sign(plane_n[2])
    np.testing.assert_allclose(n, plane_n, atol=1e-9)


def test_nan_sensor_refuses_or_holds():
    c = PostureController(VEHICLE)
    with pytest.raises(SensorError, match="NaN"):
        c.step(reading(pitch=np.nan), [0.1, 0, 0])
    q = VEHICLE.q_nominal.copy()
    q[1, 0] = np.nan
    with pytest.raises(SensorError):
        c.step(reading(q=q), [0.1, 0, 0])
    h = PostureController(VEHICLE, on_bad_sensor="hold")
    first = h.step(reading(pitch=0.1), [0.1, 0, 0])
    held = h.step(reading(pitch=np.nan), [0.1, 0, 0])
    assert bool(held.held)
    assert np.all(np.isfinite(held.qdot)) and np.all(held.qdot == 0.0)
    np.testing.assert_array_equal(held.steering, first.steering)
    # a batch: only the bad run holds
    hb = PostureController(VEHICLE, on_bad_sensor="hold")
    qb = np.stack([VEHICLE.q_nominal, VEHICLE.q_nominal])
    out = hb.step(SensorReading(np.array([0.1, np.nan]), np.zeros(2), qb), [0.1, 0, 0])
    assert out.held.tolist() == [False, True]
    assert np.any(out.qdot[0] != 0) and np.all(out.qdot[1] == 0)


def test_bad_options_are_named():
    with pytest.raises(InvalidParameterError, match="average-plane"):
        PostureController(VEHICLE, normals="lidar")
    with pytest.raises(InvalidParameterError, match="K_p"):
        PostureController(VEHICLE, gains=[1.0, 2.0])
    with pytest.raises(InvalidParameterError, match="reading.normals"):
        PostureController(VEHICLE, normals="known").step(reading(), [0, 0, 0])


def test_speed_limits_scale_the_whole_command_keeping_its_direction():
    big = PostureController(
        VEHICLE, target=FixedTarget(np.r_[0.4, -0.3, -0.2, 0.3, 0.3, -0.3, -0.3])
    )
    fast_vehicle = HylosClosedForm(HylosParams(leg_speed=1e3, wheel_speed=1e4, steering_speed=1e3))
    free = PostureController(fast_vehicle, target=big.target)
    r = reading()
    a = big.step(r, [0.15, 0, 0])
    b = free.step(r, [0.15, 0, 0])
    assert bool(a.speed_saturated) and not bool(b.speed_saturated)
    assert np.all(np.abs(a.qdot) <= VEHICLE.qdot_max + 1e-12)
    mask = np.abs(b.qdot) > 1e-9
    ratio = a.qdot[mask] / b.qdot[mask]
    np.testing.assert_allclose(ratio, float(a.scale), rtol=1e-9)  # one factor for all
    assert np.max(np.abs(a.qdot) / VEHICLE.qdot_max) == pytest.approx(1.0)


def test_joint_limits_are_not_passed_within_a_period():
    limited = []
    for side in ("upper", "lower"):
        for zg in (-0.10, -0.39):  # fold or stretch the legs
            q = VEHICLE.q_nominal.copy()
            q[:, 1] = (
                VEHICLE.q_upper[:, 1] - 0.01 if side == "upper" else VEHICLE.q_lower[:, 1] + 0.01
            )

            def target(inp, zg=zg):  # any callable is a PostureTarget: keep x_i, move z_g
                out = inp.p.copy()
                out[2] = zg
                return out

            c = PostureController(VEHICLE, target=target)
            cmd = c.step(reading(q=q), [0.1, 0, 0])
            nxt = q + cmd.qdot * c.period
            assert np.all(nxt <= VEHICLE.q_upper + 1e-12)
            assert np.all(nxt >= VEHICLE.q_lower - 1e-12)
            limited.append(bool(np.any(cmd.joint_limited)))
    assert any(limited) and not all(limited)


def fit_rate(t, e):
    good = np.abs(e) > 1e-4 * np.abs(e).max()
    return -np.polyfit(t[good], np.log(np.abs(e[good])), 1)[0]


def test_posture_error_decays_at_the_rate_kp_sets_on_a_slope():
    """Start rigid-nominal on a 6 deg slope (pitch and roll errors of a few degrees), drive at
    0.1 m/s: each component's error decays as exp(-K t) (fitted exponent within 10%)."""
    gains = np.array([0.6, 0.9, 1.0, 1.0, 1.0, 1.0, 1.0])
    c = PostureController(VEHICLE, gains=gains, normals="average-plane")
    sim = KinematicSimulator(VEHICLE, PlaneTerrain(math.radians(6.0)), c)
    log = sim.run(4.0, [0.1, 0.0, 0.0], yaw=0.6)
    err = log["p_target"] - log["p"]
    t = log.time
    assert not np.any(log["speed_saturated"])
    for k in (0, 1):  # roll, pitch
        assert abs(err[0, k]) > math.radians(2)
        sel = (t > 0.3) & (t < 4.0)
        rate = fit_rate(t[sel], err[sel, k])
        assert rate == pytest.approx(gains[k], rel=0.10), (k, rate)


def test_decay_after_saturation_and_limits_never_exceeded():
    gains = 1.0
    c = PostureController(VEHICLE, gains=gains)
    sim = KinematicSimulator(VEHICLE, PlaneTerrain(math.radians(22.0)), c)
    log = sim.run(6.0, [0.1, 0.0, 0.0], yaw=0.3)
    sat = log["speed_saturated"]
    assert sat[0] and not sat[-1]  # saturated at first, then not
    q, qd = log["q"], log["qdot"]
    assert np.all(np.abs(qd) <= VEHICLE.qdot_max + 1e-9)
    assert np.all(q <= VEHICLE.q_upper + 1e-9) and np.all(q >= VEHICLE.q_lower - 1e-9)
    t = log.time
    end = t[np.flatnonzero(sat).max()] + 0.2
    sel = (t > end) & (t < end + 2.0)
    err = (log["p_target"] - log["p"])[:, 1]
    assert fit_rate(t[sel], err[sel]) == pytest.approx(1.0, rel=0.10)
