"""ProfileTerrain / two_slopes: C1 profile, normals from the gradient, the fixed geometry."""

import math

import numpy as np
import pytest

from hylos.errors import InvalidParameterError
from hylos.terrain.base import normal_from_gradient
from hylos.terrain.profile import TWO_SLOPES_DEFAULTS, ProfileTerrain, two_slopes


def test_slope_is_the_derivative_of_height_everywhere():
    ter = ProfileTerrain([0.5, 1.5, 2.0], [0.0, -0.4, 0.3, 0.0], blend=[0.2, 0.1, 0.1], h0=0.2)
    s = np.random.default_rng(1).uniform(-1.0, 3.0, 400)
    h = 1e-6
    fd = (ter.profile_height(s + h) - ter.profile_height(s - h)) / (2 * h)
    np.testing.assert_allclose(ter.profile_slope(s), fd, atol=1e-6)


def test_normal_matches_finite_difference_gradient_along_any_azimuth():
    ter = ProfileTerrain([0.0, 1.0], [0.2, -0.5, 0.1], blend=0.3, azimuth=0.7)
    xy = np.random.default_rng(2).uniform(-1, 2, (200, 2))
    h = 1e-6
    gx = (ter.height(xy + [h, 0]) - ter.height(xy - [h, 0])) / (2 * h)
    gy = (ter.height(xy + [0, h]) - ter.height(xy - [0, h])) / (2 * h)
    np.testing.assert_allclose(ter.normal(xy), normal_from_gradient(gx, gy), atol=1e-6)
    np.testing.assert_allclose(np.linalg.norm(ter.normal(xy), axis=-1), 1.0, atol=1e-12)


def test_normals_are_continuous_across_the_blends():
    ter = two_slopes()
    x = np.linspace(-0.5, 5.0, 200001)  # 27.5 um spacing
    n = ter.normal(np.column_stack([x, np.zeros_like(x)]))
    jump = np.max(np.linalg.norm(np.diff(n, axis=0), axis=-1))
    assert jump < 1e-4  # C1: the normal changes by O(spacing / blend radius)
    sharp = ProfileTerrain([1.0], [0.0, -0.5], blend=0.0)
    ns = sharp.normal(np.column_stack([x, np.zeros_like(x)]))
    assert np.max(np.linalg.norm(np.diff(ns, axis=0), axis=-1)) > 0.4  # the control case


def test_two_slopes_geometry_away_from_the_blends():
    d = TWO_SLOPES_DEFAULTS
    ter = two_slopes()
    b, k1 = d["blend"], d["run_up"]
    k2 = k1 + d["length_1"]
    s1 = np.linspace(k1 + b, k2 - b, 50)
    s2 = np.linspace(k2 + b, k2 + d["length_2"] - b, 50)
    t18, t34 = math.tan(math.radians(18)), math.tan(math.radians(34))
    np.testing.assert_allclose(ter.inclination(np.column_stack([s1, 0 * s1])), math.radians(18))
    np.testing.assert_allclose(ter.inclination(np.column_stack([s2, 0 * s2])), math.radians(34))
    # heights of the straight pieces, extended to the (blended) corners by hand
    np.testing.assert_allclose(ter.profile_height(s1), -t18 * (s1 - k1), atol=1e-12)
    np.testing.assert_allclose(
        ter.profile_height(s2), -t18 * d["length_1"] - t34 * (s2 - k2), atol=1e-12
    )
    assert ter.profile_height(-3.0) == 0.0
    # descends along +x: the normal leans towards +x (downhill_azimuth 0, as slope_terrain)
    assert ter.normal([k1 + 0.5, 3.0])[0] > 0
    assert ter.height([k1 + 0.5, 3.0]) == ter.height([k1 + 0.5, -7.0])  # no variation across


def test_bad_profiles_raise_named_errors():
    with pytest.raises(InvalidParameterError, match="slopes"):
        ProfileTerrain([0.0, 1.0], [0.0, 0.1])
    with pytest.raises(InvalidParameterError, match="overlap"):
        ProfileTerrain([0.0, 0.3], [0.0, 0.1, 0.2], blend=0.2)
    with pytest.raises(InvalidParameterError, match="increasing"):
        ProfileTerrain([1.0, 0.5], [0.0, 0.1, 0.2])
    with pytest.raises(InvalidParameterError, match="first_deg"):
        two_slopes(first_deg=95.0)
