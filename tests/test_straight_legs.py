"""A vehicle whose legs hang straight at the zero pose (a common URDF): its nominal posture is
singular (a straight knee does not change the leg length to first order), so the inverse
posture model starts its Newton from the hinges bent (posture.newton.newton_start). Before,
Newton from the straight legs shortened them by abduction beyond its limits or stalled, and
every lower clearance was called unreachable."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.model.registry import get_vehicle
from hylos.posture.inverse import posture_to_configuration
from hylos.posture.newton import BENT_START, newton_start
from hylos.posture.slope_map import suboptimal_vector
from hylos.posture.suboptimal_reach import reachable_posture
from vehicle_files import straight_leg_urdf


@pytest.fixture(scope="module")
def vehicle(tmp_path_factory):
    path = tmp_path_factory.mktemp("straight") / "straight4.urdf"
    path.write_text(straight_leg_urdf())
    return get_vehicle(str(path))


def test_the_start_bends_only_singular_legs(vehicle):
    start = newton_start(vehicle)
    assert np.all(vehicle.q_nominal == 0.0)
    np.testing.assert_allclose(start[:, 1:3], BENT_START)  # hip and knee bent
    np.testing.assert_allclose(start[:, 0], BENT_START)  # abduction too (a posture hinge)
    for name in ("hylos", "quadruped"):
        regular = get_vehicle(name)
        np.testing.assert_array_equal(newton_start(regular), regular.q_nominal)


@pytest.mark.parametrize("dz", [0.05, 0.1])
def test_a_lower_level_posture_is_realisable(vehicle, dz):
    p = suboptimal_vector(vehicle, 0.0, None)
    p[2] += dz  # the body lower than its straight-leg clearance
    sol = posture_to_configuration(
        vehicle, p, slope_terrain(math.radians(14.0)), (0.0, 0.0), math.radians(90.0)
    )
    assert np.all(np.abs(sol.q[:, 2]) > 0.01)  # knees bent
    assert np.all(np.abs(sol.q[:, 0]) <= 0.4 + 1e-9)  # abduction within its limits


def test_the_guard_finds_a_clearance_for_the_level_body(vehicle):
    p = suboptimal_vector(vehicle, 0.0, None)
    sol = reachable_posture(
        vehicle, p, slope_terrain(math.radians(14.0)), (0.0, 0.0), math.radians(90.0)
    )
    assert sol.p[2] > p[2] + 0.02
    np.testing.assert_allclose(sol.p[:2], 0.0, atol=1e-9)
