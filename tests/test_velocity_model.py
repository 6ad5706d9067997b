"""The velocity model (Eq. 1-7) and leg Jacobians against finite differences of the kinematics."""

import numpy as np
import pytest

from helpers import contact_material_velocity_fd, random_pose, random_q
from hylos.kinetostatics import (
    contact_geometry,
    leg_jacobians,
    locomotion_matrices,
    stack_jacobian,
    stack_locomotion,
)
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.registry import get_vehicle
from hylos.terrain import PlaneTerrain

N = 500


def vehicles():
    return [HylosClosedForm(), get_vehicle("hylos", backend="mujoco"), get_vehicle("quadruped")]


@pytest.fixture(params=vehicles(), ids=lambda v: f"{v.name}-{v.backend}")
def vehicle(request):
    return request.param


def test_velocity_model_against_finite_differences(vehicle):
    """L_i v_p - J_i qdot_i = -R_i v(P_i), the contact material point's velocity (Eq. 1, 4)."""
    rng = np.random.default_rng(7)
    q = random_q(vehicle, rng, N)
    pos, R = random_pose(rng, N)
    v = rng.normal(size=(N, 3))
    omega = rng.normal(size=(N, 3))
    qdot = rng.normal(size=q.shape)
    terrain = PlaneTerrain(slope=0.3, downhill_azimuth=0.7)
    vel_w, c = contact_material_velocity_fd(vehicle, q, qdot, pos, R, v, omega, terrain)
    L = locomotion_matrices(c)
    J = leg_jacobians(c, vehicle.chain(q))
    vp = np.concatenate([v, omega], axis=-1)
    lhs = np.einsum("bnij,bj->bni", L, vp) - np.einsum("bnik,bnk->bni", J, qdot)
    expected = -np.einsum("bnij,bnj->bni", c.frame_world, vel_w)
    np.testing.assert_allclose(lhs, expected, atol=2e-7)


def test_leg_jacobian_alone_against_finite_differences(vehicle):
    rng = np.random.default_rng(8)
    q = random_q(vehicle, rng, N)
    pos, R = random_pose(rng, N)
    qdot = rng.normal(size=q.shape)
    zero = np.zeros((N, 3))
    terrain = PlaneTerrain(slope=0.1)
    vel_w, c = contact_material_velocity_fd(vehicle, q, qdot, pos, R, zero, zero, terrain)
    J = leg_jacobians(c, vehicle.chain(q))
    np.testing.assert_allclose(
        np.einsum("bnik,bnk->bni", J, qdot),
        np.einsum("bnij,bnj->bni", c.frame_world, vel_w),
        atol=2e-7,
    )


def test_wheel_column_is_minus_rw_t():
    """Eq. (18): the wheel-rate column of J_i is -r_w t_i, i.e. (-r_w, 0, 0) in R_i."""
    v = HylosClosedForm()
    rng = np.random.default_rng(3)
    q = random_q(v, rng, 50)
    pos, R = random_pose(rng, 50)
    c = contact_geometry(pos, R, v.chain(q), v.wheel_radius, PlaneTerrain(0.25))
    J = leg_jacobians(c, v.chain(q))
    expected = np.zeros((50, 4, 3))
    expected[..., 0] = -v.params.r_w
    np.testing.assert_allclose(J[..., 3], expected, atol=1e-12)


def test_stacking_matches_per_leg_blocks():
    v = HylosClosedForm()
    rng = np.random.default_rng(4)
    q = random_q(v, rng, 3)
    pos, R = random_pose(rng, 3)
    chain = v.chain(q)
    c = contact_geometry(pos, R, chain, v.wheel_radius, PlaneTerrain())
    L_legs, J_legs = locomotion_matrices(c), leg_jacobians(c, chain)
    L, J = stack_locomotion(L_legs), stack_jacobian(J_legs)
    assert L.shape == (3, 12, 6) and J.shape == (3, 12, 16)
    vp, qd = rng.normal(size=(3, 6)), rng.normal(size=(3, 4, 4))
    np.testing.assert_allclose(
        (L @ vp[..., None])[..., 0].reshape(3, 4, 3), np.einsum("bnij,bj->bni", L_legs, vp)
    )
    np.testing.assert_allclose(
        (J @ qd.reshape(3, 16, 1))[..., 0].reshape(3, 4, 3),
        np.einsum("bnik,bnk->bni", J_legs, qd),
    )
