import numpy as np
from scipy.linalg import expm

from hylos.geometry import (
    euler_rate_matrix,
    platform_to_world,
    rotation_matrix_a1,
    rpy_from_matrix,
    skew,
    skew_paper,
)

rng = np.random.default_rng(1)


def test_skew_is_the_cross_product_and_the_paper_S_is_its_negative():
    u, v = rng.normal(size=(2, 50, 3))
    np.testing.assert_allclose(skew(u) @ v[..., None], np.cross(u, v)[..., None], atol=1e-14)
    # paper slip 1: the printed S(u) gives S(u) v = v x u
    np.testing.assert_allclose(skew_paper(u) @ v[..., None], np.cross(v, u)[..., None], atol=1e-14)


def test_a1_is_the_transpose_of_platform_to_world():
    yaw, pitch, roll = rng.uniform(-np.pi, np.pi, size=(3, 100))
    pitch = pitch / 2
    R = platform_to_world(yaw, pitch, roll)
    np.testing.assert_allclose(rotation_matrix_a1(yaw, pitch, roll), np.swapaxes(R, -1, -2))
    # and R is Rz Ry Rx built from elementary rotations
    for k in range(5):
        Rz = expm(skew([0, 0, yaw[k]]))
        Ry = expm(skew([0, pitch[k], 0]))
        Rx = expm(skew([roll[k], 0, 0]))
        np.testing.assert_allclose(R[k], Rz @ Ry @ Rx, atol=1e-12)


def test_rep103_signs():
    # positive pitch is nose-down: the x axis gets a negative world z component
    assert platform_to_world(0.0, 0.2, 0.0)[2, 0] < 0
    # positive roll lifts the left side: the y axis gets a positive world z component
    assert platform_to_world(0.0, 0.0, 0.2)[2, 1] > 0


def test_rpy_round_trip():
    yaw = rng.uniform(-3, 3, 200)
    pitch = rng.uniform(-1.5, 1.5, 200)
    roll = rng.uniform(-3, 3, 200)
    back = rpy_from_matrix(platform_to_world(yaw, pitch, roll))
    np.testing.assert_allclose(back, (yaw, pitch, roll), atol=1e-10)


def test_euler_rate_matrix_a2_against_finite_differences():
    """omega (platform frame) from R^T dR/dt must equal E(pitch, roll) @ (roll', pitch', yaw')."""
    h = 1e-6
    for _ in range(200):
        ang = rng.uniform(-1.2, 1.2, 3)  # yaw, pitch, roll
        rate = rng.normal(size=3)  # yaw', pitch', roll'
        Rp = platform_to_world(*(ang + h * rate))
        Rm = platform_to_world(*(ang - h * rate))
        R = platform_to_world(*ang)
        W = R.T @ (Rp - Rm) / (2 * h)
        omega = np.array([W[2, 1], W[0, 2], W[1, 0]])
        E = euler_rate_matrix(ang[1], ang[2])
        np.testing.assert_allclose(E @ rate[::-1], omega, atol=1e-8)
