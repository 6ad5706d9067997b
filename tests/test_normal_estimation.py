"""The rolling contact-normal estimator (hylos.control.normal_estimation)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.control.normal_estimation import RollingNormalEstimator
from hylos.errors import InvalidParameterError
from hylos.model.registry import get_vehicle


def _tilt(n: np.ndarray, about: np.ndarray, angle: float) -> np.ndarray:
    """n rotated by angle about the unit axis (Rodrigues)."""
    k = about / np.linalg.norm(about)
    return (
        n * math.cos(angle)
        + np.cross(k, n) * math.sin(angle)
        + k * np.dot(k, n) * (1 - math.cos(angle))
    )


def _drive(vehicle, estimator, prior, speed=0.1, ticks=30, dt=0.1):
    """Feed ticks of straight rolling on the platform's own plane (legs still): the true normal
    is the platform's z; returns the last estimate and its observed flags."""
    q0 = vehicle.q_nominal.astype(float).copy()
    chain = vehicle.chain(q0)
    a = chain.wheel_axis
    m = -np.array([0.0, 0.0, 1.0])
    direction = np.cross(m, a) @ np.array([1.0, 0.0, 0.0])  # +1: positive spin rolls forward
    slot = estimator.wheel_slot
    out = None
    for k in range(ticks):
        q = q0.copy()
        q[np.arange(len(slot)), slot] += k * dt * speed / vehicle.wheel_radius * direction
        out = estimator.update(k * dt, 0.0, 0.0, q, vehicle.chain(q), prior)
    return out, estimator.last_observed


def _crest_readings(vehicle, slope_deg=12.0, speed=0.1, dt=0.1, ticks=12):
    """Exact rolling readings (time, pitch, q, true normals in the platform frame) of the rigid
    nominal posture driving forward with its front wheels on a slope of ``slope_deg`` starting
    at x = 0 and its rear wheels on the flat before it (a 2-D crest; legs still)."""
    from scipy.optimize import brentq

    alpha = math.radians(slope_deg)
    r = float(np.broadcast_to(vehicle.wheel_radius, (vehicle.n_legs,))[0])
    q0 = vehicle.q_nominal.astype(float).copy()
    c = vehicle.chain(q0).wheel_center
    front = c[:, 0] > 0
    gap = float(c[front, 0].mean() - c[~front, 0].mean())
    slot = RollingNormalEstimator.for_vehicle(vehicle).wheel_slot
    a = vehicle.chain(q0).wheel_axis
    direction = np.cross(-np.array([0.0, 0.0, 1.0]), a) @ np.array([1.0, 0.0, 0.0])

    def pose(x_rear):  # body pitch (nose down > 0) with the rear centre at (x_rear, r)
        def miss(theta):
            xf = x_rear + gap * math.cos(theta)
            zf = r - gap * math.sin(theta)
            return zf - (math.tan(alpha) * xf + r / math.cos(alpha))

        theta = brentq(miss, -0.8, 0.8)
        return theta, x_rear + gap * math.cos(theta)

    x_rear0 = -0.05 - gap  # front contact already on the slope, rear on the flat
    theta0, xf0 = pose(x_rear0)
    out = []
    for k in range(ticks):
        x_rear = x_rear0 + k * dt * speed
        theta, xf = pose(x_rear)
        s_rear, s_front = x_rear - x_rear0, (xf - xf0) / math.cos(alpha)
        q = q0.copy()
        travel = np.where(front, s_front, s_rear)
        # the wheel's absolute spin is the joint's plus the platform's pitch about its axle
        q[np.arange(vehicle.n_legs), slot] += travel / r * direction - (theta - theta0) * a[:, 1]
        Ry = np.array(
            [
                [math.cos(theta), 0, math.sin(theta)],
                [0, 1, 0],
                [-math.sin(theta), 0, math.cos(theta)],
            ]
        )
        n_world = np.where(
            front[:, None], [-math.sin(alpha), 0.0, math.cos(alpha)], [0.0, 0.0, 1.0]
        )
        out.append((k * dt, theta, q, n_world @ Ry))  # platform frame: R^t n
    return out


def _angles_deg(n, truth):
    return np.degrees(np.arccos(np.clip(np.sum(n * truth, axis=-1), -1.0, 1.0)))


@pytest.mark.parametrize("name", ["hylos", "quadruped"])
def test_rolling_finds_how_each_wheels_ground_departs_from_the_mean(name):
    """Front wheels on 12 deg, rear wheels flat. The average plane of the contact points gives
    every wheel one normal (errors 10.7 and 1.3 deg); rolling recovers the 12 deg between the
    front and rear grounds exactly, while the common inclination, which wheel speeds cannot
    see, stays the prior's (mean error no worse than the prior's)."""
    from hylos.control.ground_plane import average_plane_normal

    v = get_vehicle(name)
    est = RollingNormalEstimator.for_vehicle(v, time_constant=0.0)
    for t, pitch, q, truth in _crest_readings(v):
        chain = v.chain(q)
        prior = average_plane_normal(chain, v.wheel_radius)
        normals = est.update(t, pitch, 0.0, q, chain, prior)
    assert est.last_observed.all()
    front = chain.wheel_center[:, 0] > 0
    relative = _angles_deg(normals[front].mean(0), normals[~front].mean(0))
    assert relative == pytest.approx(12.0, abs=0.05)
    prior_err = _angles_deg(np.broadcast_to(prior, truth.shape), truth)
    err = _angles_deg(normals, truth)
    assert prior_err.max() - prior_err.min() > 5.0  # the prior misses the crest
    assert err.max() - err.min() < 0.5  # the estimate's error is the common part only
    assert err.mean() <= prior_err.mean() + 1e-9


def test_on_a_plane_the_estimate_is_the_prior():
    """Rolling on one plane adds nothing: the average plane is already right."""
    v = get_vehicle("hylos")
    est = RollingNormalEstimator.for_vehicle(v, time_constant=0.0)
    normals, observed = _drive(v, est, np.array([0.0, 0.0, 1.0]))
    assert observed.all()
    np.testing.assert_allclose(normals, np.broadcast_to([0.0, 0.0, 1.0], normals.shape), atol=1e-9)


def test_sideways_tilt_is_not_observable_and_stays_the_priors():
    v = get_vehicle("hylos")
    est = RollingNormalEstimator.for_vehicle(v, time_constant=0.0)
    prior = _tilt(np.array([0.0, 0.0, 1.0]), np.array([1.0, 0.0, 0.0]), math.radians(5))
    normals, observed = _drive(v, est, prior)
    assert observed.all()
    np.testing.assert_allclose(normals, np.broadcast_to(prior, normals.shape), atol=1e-9)


def test_a_still_vehicle_keeps_the_prior_and_the_filter_smooths():
    v = get_vehicle("hylos")
    est = RollingNormalEstimator.for_vehicle(v, time_constant=0.3)
    prior = _tilt(np.array([0.0, 0.0, 1.0]), np.array([0.0, 1.0, 0.0]), math.radians(8))
    normals, observed = _drive(v, est, prior, speed=0.0)
    assert not observed.any()
    np.testing.assert_allclose(normals, np.broadcast_to(prior, normals.shape), atol=1e-12)
    # rolling over a crest: the filtered estimate approaches the unfiltered one
    from hylos.control.ground_plane import average_plane_normal

    raw = RollingNormalEstimator.for_vehicle(v, time_constant=0.0)
    smooth = RollingNormalEstimator.for_vehicle(v, time_constant=0.3)
    gaps = []
    for t, pitch, q, _ in _crest_readings(v, ticks=30):
        chain = v.chain(q)
        prior = average_plane_normal(chain, v.wheel_radius)
        a = raw.update(t, pitch, 0.0, q, chain, prior)
        b = smooth.update(t, pitch, 0.0, q, chain, prior)
        gaps.append(float(_angles_deg(a, b).max()))
    # a first-order lag: large at the start, then a small steady lag behind a moving estimate
    assert gaps[1] > 2.0 and gaps[-1] < 0.2 * gaps[1] and abs(gaps[-1] - gaps[-5]) < 0.01


def test_bad_options_are_refused():
    v = get_vehicle("hylos")
    with pytest.raises(InvalidParameterError, match="time_constant"):
        RollingNormalEstimator.for_vehicle(v, time_constant=float("nan"))
    with pytest.raises(InvalidParameterError, match="min_speed"):
        RollingNormalEstimator.for_vehicle(v, min_speed=0.0)
