import math

import numpy as np
import pytest

from hylos.analysis import nominal_on_slope
from hylos.errors import InvalidParameterError, WheelsOffGroundError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.posture import place_on_terrain
from hylos.terrain import PlaneTerrain

rng = np.random.default_rng(21)


def test_nominal_on_slope_attitude_is_exact_and_eq29_roll_holds():
    v = HylosClosedForm()
    for _ in range(30):
        eta = rng.uniform(0, math.radians(50))
        th = rng.uniform(-math.pi, math.pi)
        q, pose, terrain = nominal_on_slope(v, eta, th)
        # Eq. (29) roll
        assert pose.roll == pytest.approx(math.asin(math.sin(th) * math.sin(eta)), abs=1e-9)
        # exact pitch for the Z-Y-X angles: the elevation of the x axis
        assert pose.pitch == pytest.approx(math.atan(math.cos(th) * math.tan(eta)), abs=1e-9)
        # platform z axis parallel to the terrain normal
        np.testing.assert_allclose(pose.rotation[:, 2], terrain.normal([0.0, 0.0]), atol=1e-9)


def test_eq29_printed_pitch_is_only_exact_on_the_axes():
    v = HylosClosedForm()
    eta = math.radians(30)
    for th, exact in [(0.0, True), (math.pi / 2, True), (math.radians(45), False)]:
        _, pose, _ = nominal_on_slope(v, eta, th)
        printed = math.asin(math.cos(th) * math.sin(eta))
        assert (abs(pose.pitch - printed) < 1e-9) == exact


def test_all_wheels_touch_after_placement_on_random_planes():
    v = HylosClosedForm()
    from hylos.kinetostatics import contact_geometry

    for _ in range(20):
        t = PlaneTerrain(rng.uniform(0, 0.8), rng.uniform(-3, 3), rng.uniform(-1, 1))
        xy, yaw = rng.uniform(-2, 2, 2), rng.uniform(-3, 3)
        pose = place_on_terrain(v, v.q_nominal, t, xy, yaw)
        c = contact_geometry(pose.position, pose.rotation, v.chain(v.q_nominal), v.wheel_radius, t)
        np.testing.assert_allclose(c.gap, 0, atol=1e-9)
        np.testing.assert_allclose(pose.position[:2], xy)


def test_wheels_that_cannot_all_touch_are_reported():
    v = HylosClosedForm()
    q = v.q_nominal.copy()
    q[0, 1] = -math.radians(70)  # front-left knee bent: that wheel is 7 cm higher than the others
    with pytest.raises(WheelsOffGroundError, match="FL"):
        place_on_terrain(v, q, PlaneTerrain(0.1))


def test_bad_slopes():
    v = HylosClosedForm()
    with pytest.raises(InvalidParameterError, match=r"\[0, 90\)"):
        nominal_on_slope(v, math.radians(90), 0.0)
    with pytest.raises(InvalidParameterError, match="finite"):
        nominal_on_slope(v, float("nan"), 0.0)
    with pytest.raises(InvalidParameterError, match="heading"):
        nominal_on_slope(v, 0.1, float("inf"))


@pytest.mark.parametrize("seed", [1, 3, 7])
def test_rest_on_rough_ground_leans_on_three_wheels_none_below(seed):
    """A rigid vehicle on rough ground cannot have all four wheels down: rest_on_terrain leaves
    none below the ground and at least three on it (it is then dropped by the dynamic engine);
    where all can touch it is place_on_terrain's pose."""
    from hylos.posture.placement import rest_on_terrain
    from hylos.terrain.generators import random_rough

    v = HylosClosedForm()
    terrain = random_rough(seed, extent=((-1.0, 1.0), (-1.0, 1.0)), rms=0.02)
    with pytest.raises(WheelsOffGroundError):
        place_on_terrain(v, v.q_nominal, terrain, (0.1, -0.2), 0.3)
    pose, gaps = rest_on_terrain(v, v.q_nominal, terrain, (0.1, -0.2), 0.3)
    from hylos.kinetostatics import contact_geometry

    g = contact_geometry(pose.position, pose.rotation, v.chain(v.q_nominal), v.wheel_radius,
                         terrain).gap  # fmt: skip
    np.testing.assert_allclose(gaps, np.maximum(g, 0.0), atol=1e-12)
    assert np.min(g) > -1e-7
    assert np.sum(g < 1e-6) >= 3
    assert 1e-4 < np.max(g) < 2 * v.wheel_radius.min()
    plane = PlaneTerrain(0.2)
    pose, gaps = rest_on_terrain(v, v.q_nominal, plane, (0.0, 0.0), 0.5)
    assert np.all(gaps == 0)
    ref = place_on_terrain(v, v.q_nominal, plane, (0.0, 0.0), 0.5)
    np.testing.assert_array_equal(pose.position, ref.position)


def test_rest_refuses_a_wheel_far_off_the_ground():
    from hylos.posture.placement import rest_on_terrain

    v = HylosClosedForm()
    q = v.q_nominal.copy()
    q[0, 1] = -math.radians(70)  # 7 cm higher: that leg, not the ground, keeps it off
    with pytest.raises(WheelsOffGroundError, match="FL"):
        rest_on_terrain(v, q, PlaneTerrain(0.1))
