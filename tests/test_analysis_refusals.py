"""evaluate / analyze refuse configurations the statics do not describe (wheels off the ground,
joints outside their limits) unless asked, and validate their inputs."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import analyze, evaluate, nominal_on_slope
from hylos.errors import InvalidParameterError, UnreachablePostureError, WheelsOffGroundError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.registry import get_vehicle
from hylos.posture.placement import Pose

HYLOS = HylosClosedForm()


@pytest.fixture(params=["hylos", "quadruped"])
def vehicle(request):
    return HYLOS if request.param == "hylos" else get_vehicle("quadruped")


def test_straight_knees_outside_the_limits_are_refused():
    # the audit's case: beta = 0 (outside |beta + pi/2| <= 50 deg), every wheel 0.2 m above
    # the plane; analyze used to report f_n = 29.43 N per wheel and stable=True
    q, pose, terrain = nominal_on_slope(HYLOS, 0.0, 0.0)
    q = q.copy()
    q[:, 1] = 0.0
    with pytest.raises(UnreachablePostureError, match="knee"):
        analyze(HYLOS, q, pose, terrain)
    with pytest.raises(WheelsOffGroundError, match="above the terrain"):
        analyze(HYLOS, q, pose, terrain, allow_outside_limits=True)
    res = analyze(HYLOS, q, pose, terrain, allow_outside_limits=True, allow_off_ground=True)
    assert np.isfinite(res.evaluation.margin)


@pytest.mark.parametrize("lift", [0.003, -0.003, 0.2])
def test_wheels_off_or_into_the_ground_are_refused(vehicle, lift):
    q, pose, terrain = nominal_on_slope(vehicle, math.radians(15), math.radians(30))
    n = pose.rotation[:, 2]
    moved = Pose(position=pose.position + lift * n, yaw=pose.yaw, pitch=pose.pitch, roll=pose.roll)
    word = "above" if lift > 0 else "into"
    with pytest.raises(WheelsOffGroundError, match=word):
        evaluate(vehicle, q, moved.position, moved.rotation, terrain)
    # within a looser tolerance it is accepted, and the placed posture always is
    if abs(lift) < 0.01:
        evaluate(vehicle, q, moved.position, moved.rotation, terrain, contact_tolerance=0.01)
    ev = evaluate(vehicle, q, pose.position, pose.rotation, terrain)
    assert ev.residual < 1e-9 * vehicle.total_mass * 9.81


def test_batch_refusal_names_the_element():
    q, pose, terrain = nominal_on_slope(HYLOS, 0.1, 0.0)
    Q = np.broadcast_to(q, (5,) + q.shape)
    P = np.broadcast_to(pose.position, (5, 3)).copy()
    P[3, 2] += 0.05
    with pytest.raises(WheelsOffGroundError, match="batch element 3"):
        evaluate(HYLOS, Q, P, np.broadcast_to(pose.rotation, (5, 3, 3)), terrain)


@pytest.mark.parametrize(
    "kwargs, match",
    [
        ({"k_s": math.nan}, "k_s"),
        ({"k_rho": -1.0}, "k_rho"),
        ({"k_s": "1"}, "k_s"),
        ({"gravity": math.inf}, "gravity"),
        ({"external_force": [0.0, math.nan, 0.0]}, "external_force"),
        ({"external_moment": [0.0, 0.0]}, "external_moment"),
        ({"contact_tolerance": 0.0}, "contact_tolerance"),
    ],
)
def test_bad_parameters_are_named(kwargs, match):
    q, pose, terrain = nominal_on_slope(HYLOS, 0.2, 0.5)
    with pytest.raises(InvalidParameterError, match=match):
        evaluate(HYLOS, q, pose.position, pose.rotation, terrain, **kwargs)


@pytest.mark.parametrize(
    "position, rotation, match",
    [
        ([0.0, 0.0], np.eye(3), "position has shape"),
        ([0.0, 0.0, math.nan], np.eye(3), "position contains NaN"),
        ([0.0, 0.0, 0.25], np.eye(2), "R_world_platform has shape"),
        ([0.0, 0.0, 0.25], "identity", "R_world_platform: need an array"),
    ],
)
def test_bad_pose_arrays_are_named(position, rotation, match):
    with pytest.raises(InvalidParameterError, match=match):
        evaluate(HYLOS, HYLOS.q_nominal, position, rotation, nominal_on_slope(HYLOS, 0, 0)[2])


@pytest.mark.parametrize("heading", [1e300, -1e10, 100.0])
def test_absurd_headings_are_refused(heading):
    # heading 1e300 rad used to be "converged" by the optimiser; a float that large has no angle
    with pytest.raises(InvalidParameterError, match="heading"):
        nominal_on_slope(HYLOS, 0.2, heading)


def test_headings_within_ten_turns_agree_modulo_a_turn():
    a = nominal_on_slope(HYLOS, 0.3, 0.4)[1]
    b = nominal_on_slope(HYLOS, 0.3, 0.4 + 6 * math.pi)[1]
    np.testing.assert_allclose(a.rotation, b.rotation, atol=1e-12)
