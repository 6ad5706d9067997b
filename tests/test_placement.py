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
