import math

import numpy as np
import pytest

from hylos.criteria import objective, stability_margin, tipover_angles, traction_ratios
from hylos.errors import InvalidParameterError

SQUARE = np.array([[1.0, 1.0, 0.0], [1.0, -1.0, 0.0], [-1.0, 1.0, 0.0], [-1.0, -1.0, 0.0]])
CYCLE = (0, 2, 3, 1)  # FL -> RL -> RR -> FR, counter-clockwise seen from above
G = np.array([0.0, 0.0, -1.0])


def test_centred_com_gives_atan_of_half_width_over_height():
    th = tipover_angles(SQUARE, [0, 0, 2.0], G, CYCLE)
    np.testing.assert_allclose(th, math.atan(1 / 2.0))


def test_com_outside_the_support_polygon_is_negative():
    th = tipover_angles(SQUARE, [0, -1.5, 1.0], G, CYCLE)  # beyond the right side RR-FR
    right = 2
    assert th[right] == pytest.approx(-math.atan(0.5 / 1.0))
    assert stability_margin(th) < 0
    assert all(th[k] > 0 for k in (0, 1, 3))


def test_tilted_force_reduces_the_margin_by_the_tilt():
    tilt = 0.2  # force leaning towards the right (-y)
    f = np.array([0.0, -math.sin(tilt), -math.cos(tilt)])
    th = tipover_angles(SQUARE, [0, 0, 1.0], f, CYCLE)
    assert th[2] == pytest.approx(math.atan(1.0) - tilt)
    assert th[0] == pytest.approx(math.atan(1.0) + tilt)


def test_moment_about_the_axis_acts_like_a_force_shift():
    """Right axis RR -> FR (a = +x), COM at (0, 0, 1), unit weight, moment 0.3 about +x (it
    rolls the vehicle towards its right side). By hand: l = (0, -1, -1), the equivalent force
    f* = f + (l/|l| x (n.a)a)/|l| = (0, -0.15, -0.85), theta = angle(f*, l)."""
    th0 = tipover_angles(SQUARE, [0, 0, 1.0], G, CYCLE, net_moment=[0, 0, 0])
    th = tipover_angles(SQUARE, [0, 0, 1.0], G, CYCLE, net_moment=[0.3, 0, 0])
    np.testing.assert_allclose(th0, math.atan(1.0))
    expected = math.acos(1.0 / (math.hypot(0.15, 0.85) * math.sqrt(2.0)))
    assert th[2] == pytest.approx(expected, abs=1e-12)
    assert th[0] > th0[0]  # and the left axis gains margin


def test_axis_centre_variant_matches_force_angle_when_centred_and_differs_otherwise():
    th_pr = tipover_angles(SQUARE, [0, 0, 2.0], G, CYCLE)
    th_paper = tipover_angles(SQUARE, [0, 0, 2.0], G, CYCLE, method="axis-centre")
    np.testing.assert_allclose(th_pr, th_paper)
    off = [0.5, 0.0, 2.0]  # shifted forward: the axis centres are no longer the feet of l_i
    a = tipover_angles(SQUARE, off, G, CYCLE)
    b = tipover_angles(SQUARE, off, G, CYCLE, method="axis-centre")
    # left axis FL -> RL: perpendicular (0, 1, -2) vs line to the axis centre (-0.5, 1, -2)
    assert a[0] == pytest.approx(math.atan(1 / 2), abs=1e-12)
    assert b[0] == pytest.approx(math.acos(2 / math.sqrt(0.25 + 1 + 4)), abs=1e-12)
    with pytest.raises(InvalidParameterError, match="force-angle"):
        tipover_angles(SQUARE, off, G, CYCLE, method="bogus")


def test_traction_ratio_and_lifted_wheels():
    f = np.array([[3.0, 4.0, 10.0], [0.0, 0.0, 5.0], [1.0, 0.0, 0.0], [1.0, 0.0, -2.0]])
    rho = traction_ratios(f)
    np.testing.assert_allclose(rho[:2], [0.5, 0.0])
    assert np.isinf(rho[2]) and np.isinf(rho[3])


def test_objective_eq12_and_inadmissible_postures():
    theta = np.array([0.5, 1.0, 0.5, 1.0])
    rho = np.array([0.1, 0.2, 0.1, 0.2])
    expected = sum(1 / t**2 for t in theta) + 2 * sum(r**2 for r in rho)
    assert objective(theta, rho, k_s=1.0, k_rho=2.0) == pytest.approx(expected)
    assert objective(np.array([0.5, 0.0, 0.5, 1.0]), rho) == np.inf
    assert objective(np.array([0.5, -0.1, 0.5, 1.0]), rho) == np.inf
    assert objective(theta, np.array([0.1, np.inf, 0.1, 0.1])) == np.inf
