"""Inverse velocity model (Eqs. 16-23): forward-model residual, pure rolling, Eq. 19, D, C."""

import numpy as np
import pytest

from hylos.control.inverse_velocity import (
    coupling_matrix,
    generic_steering_angle,
    hylos_steering_angle,
    inverse_velocity,
    platform_contacts,
    posture_inverse_velocity,
    selection_matrices,
)
from hylos.errors import SingularConfigurationError
from hylos.geometry.rotations import euler_rate_matrix, platform_to_world
from hylos.kinetostatics import leg_jacobians, locomotion_matrices
from hylos.model.hylos_closed_form import HylosClosedForm

VEHICLE = HylosClosedForm()


def random_case(rng):
    q = VEHICLE.q_nominal.copy()
    q[:, 0] = rng.uniform(-0.6, 0.6, 4)
    q[:, 1] = -np.pi / 2 + rng.uniform(-0.6, 0.6, 4)
    q[:, 2] = rng.uniform(-0.5, 0.5, 4)
    q[:, 3] = rng.uniform(-3, 3, 4)
    n = rng.normal(size=(4, 3)) * [0.3, 0.3, 0.0] + [0, 0, 1.0]
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    v_p = rng.normal(size=6) * [0.2, 0.2, 0.05, 0.2, 0.2, 0.3]
    v_p[0] += 0.3  # mostly forward
    xdot = rng.normal(size=4) * 0.03
    return q, n, v_p, xdot


def wheel_material_point(q, r_platform):
    """The coordinates, in the wheel body, of the wheel's material point at r_platform."""
    ch = VEHICLE.chain(q)
    return np.einsum("nji,nj->ni", ch.wheel_rotation, r_platform - ch.wheel_center)


def world_point(q, position, R, body_pt):
    ch = VEHICLE.chain(q)
    local = ch.wheel_center + np.einsum("nij,nj->ni", ch.wheel_rotation, body_pt)
    return position + local @ R.T


def rotvec(w):
    """exp([w]x) (Rodrigues)."""
    th = np.linalg.norm(w)
    if th < 1e-15:
        return np.eye(3)
    k = w / th
    K = np.array([[0, -k[2], k[1]], [k[2], 0, -k[0]], [-k[1], k[0], 0]])
    return np.eye(3) + np.sin(th) * K + (1 - np.cos(th)) * K @ K


@pytest.mark.parametrize("method", ["closed-form", "generic"])
def test_forward_model_residual_and_eq19(method):
    rng = np.random.default_rng(4)
    for _ in range(25):
        q, n, v_p, xdot = random_case(rng)
        res = inverse_velocity(VEHICLE, q, v_p, xdot, n, steering=method)
        ch = VEHICLE.chain(res.q)
        c = platform_contacts(ch, VEHICLE.wheel_radius, n)
        L, J = locomotion_matrices(c), leg_jacobians(c, ch)
        resid = np.einsum("nij,j->ni", L, v_p) - np.einsum("nij,nj->ni", J, res.qdot)
        assert np.max(np.abs(resid)) <= 1e-9  # L v_p = J qdot, Eq. (7)
        # Eq. (19) checked independently: velocity of P from the posture joints by finite
        # differences of the wheel's material point, projected on the wheel axis
        h = 1e-6
        body = wheel_material_point(res.q, c.r)
        dq = np.where(VEHICLE.role_mask("posture"), res.qdot, 0.0)
        ch_p, ch_m = VEHICLE.chain(res.q + h * dq), VEHICLE.chain(res.q - h * dq)
        p_p = ch_p.wheel_center + np.einsum("nij,nj->ni", ch_p.wheel_rotation, body)
        p_m = ch_m.wheel_center + np.einsum("nij,nj->ni", ch_m.wheel_rotation, body)
        v_leg = (p_p - p_m) / (2 * h)
        v_prime = v_p[:3] + np.cross(v_p[3:], c.r) + v_leg
        assert np.max(np.abs(np.sum(ch.wheel_axis * v_prime, axis=-1))) <= 1e-8
        assert np.max(res.eq19_residual) <= 1e-9


def test_closed_form_and_generic_steering_agree():
    rng = np.random.default_rng(5)
    for _ in range(20):
        q, n, v_p, xdot = random_case(rng)
        a = inverse_velocity(VEHICLE, q, v_p, xdot, n, steering="closed-form")
        b = inverse_velocity(VEHICLE, q, v_p, xdot, n, steering="generic")
        np.testing.assert_allclose(a.steering, b.steering, atol=1e-9)
        np.testing.assert_allclose(a.qdot, b.qdot, atol=1e-9)


def test_pure_rolling_by_finite_differences_of_world_positions():
    """Move platform and joints by +-h along the command: the wheel's material point at each
    contact stays put in the world (zero velocity, Eq. 2)."""
    rng = np.random.default_rng(6)
    for _ in range(10):
        q, n, v_p, xdot = random_case(rng)
        res = inverse_velocity(VEHICLE, q, v_p, xdot, n)
        c = res.contact
        body = wheel_material_point(res.q, c.r)
        pos0 = np.array([0.3, -0.2, 0.5])
        R0 = platform_to_world(0.4, 0.1, -0.2)
        h = 1e-5

        def at(sign):
            pos = pos0 + sign * h * (R0 @ v_p[:3])
            R = R0 @ rotvec(sign * h * v_p[3:])  # omega in platform coordinates
            return world_point(res.q + sign * h * res.qdot, pos, R, body)

        vel = (at(+1) - at(-1)) / (2 * h)
        speed = np.linalg.norm(v_p[:3]) + 0.3 * np.linalg.norm(v_p[3:])
        assert np.max(np.abs(vel)) <= 1e-7 * max(speed, 1.0)
        # and the wheel does turn: the material point is not simply fixed to the platform
        assert np.max(np.abs(res.qdot[:, 3])) > 0.1


def test_wheelbase_rates_are_reproduced():
    """x_i of Appendix B is the wheel centre's x: its rate plus the contact drift is xdot."""
    rng = np.random.default_rng(7)
    for _ in range(10):
        q, n, v_p, xdot = random_case(rng)
        res = inverse_velocity(VEHICLE, q, v_p, xdot, n)
        h = 1e-6
        cx = (
            VEHICLE.chain(res.q + h * res.qdot).wheel_center[:, 0]
            - VEHICLE.chain(res.q - h * res.qdot).wheel_center[:, 0]
        ) / (2 * h)
        d = VEHICLE.chain(res.q).wheel_center - res.contact.r
        np.testing.assert_allclose(cx + np.cross(v_p[3:], d)[:, 0], xdot, atol=1e-8)


def test_steering_sign_turns_left_for_leftward_motion():
    # nominal leg, contact velocity forward and to the left -> positive (left) steering
    g = hylos_steering_angle(np.zeros(4), np.full(4, -np.pi / 2), np.tile([1.0, 0.5, 0], (4, 1)))
    np.testing.assert_allclose(g, np.arctan(0.5))
    # the paper's printed Eq. (23) gives the opposite sign for the front legs (its B-5)
    paper = np.arctan(0.5 / (1.0 * np.sin(-np.pi / 2) - 0.0))
    assert paper < 0 < g[0]
    # generic solver: rotating sigma = y about mu = z by gamma, orthogonal to v'
    gg = generic_steering_angle([0, 1.0, 0], [0, 0, 1.0], [1.0, 0.5, 0], 0.0)
    np.testing.assert_allclose(gg, np.arctan(0.5))


def test_singular_leg_raises_or_damps_never_nan():
    q = VEHICLE.q_nominal.copy()
    q[0, 0], q[0, 1] = -1.2, 0.0  # FL stretched: hip, knee and contact on one line ...
    d2 = np.array([np.cos(-1.2), 0.0, np.sin(-1.2)])
    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    n[0] = -d2  # ... when the normal is along the leg
    v_p = np.array([0.2, 0, 0.01, 0, 0.05, 0])
    with pytest.raises(SingularConfigurationError, match="leg FL"):
        inverse_velocity(VEHICLE, q, v_p, np.zeros(4), n)
    res = inverse_velocity(VEHICLE, q, v_p, np.zeros(4), n, singular="damped")
    assert np.all(np.isfinite(res.qdot)) and np.all(np.isfinite(res.steering))
    assert res.damped.tolist() == [True, False, False, False]


def test_coupling_and_selection_matrices():
    rng = np.random.default_rng(8)
    pitch, roll = 0.3, -0.2
    D = coupling_matrix(pitch, roll)
    np.testing.assert_array_equal(D[:3, :3], np.eye(3))
    np.testing.assert_allclose(D[3:, 3:], euler_rate_matrix(pitch, roll))
    # A-2 checked against the derivative of R = Rz Ry Rx: [w]x = R^T dR/dt
    rates = rng.normal(size=3)  # roll, pitch, yaw rates
    h = 1e-6
    ang = np.array([0.5, pitch, roll])  # yaw, pitch, roll
    dang = np.array([rates[2], rates[1], rates[0]])
    Rp, Rm = platform_to_world(*(ang + h * dang)), platform_to_world(*(ang - h * dang))
    W = platform_to_world(*ang).T @ (Rp - Rm) / (2 * h)
    w = np.array([W[2, 1], W[0, 2], W[1, 0]])
    np.testing.assert_allclose(D[3:, 3:] @ rates, w, atol=1e-8)
    C_p, C_t, C_x = selection_matrices(4)
    pdot = np.arange(1.0, 8.0)
    vt = np.array([10.0, 20.0, 30.0])
    op = C_p @ pdot + C_t @ vt
    np.testing.assert_array_equal(op, [10, 20, -3, 1, 2, 30])
    np.testing.assert_array_equal(C_x @ pdot, [4, 5, 6, 7])


@pytest.mark.parametrize("zg_model", ["exact", "paper"])
def test_posture_rates_give_the_asked_zg_rate(zg_model):
    """'exact' makes the mean contact height move at z_g_dot; 'paper' (Eq. 26) is off by the
    rolling of the contacts when the ground is not parallel to the platform."""
    q = VEHICLE.q_nominal.copy()
    n = np.tile([np.sin(0.3), 0.0, np.cos(0.3)], (4, 1))  # ground pitched 0.3 rad
    pdot = np.array([0.02, -0.03, 0.01, 0.0, 0.0, 0.0, 0.0])
    res = posture_inverse_velocity(
        VEHICLE, q, pdot, [0.15, 0.0, 0.0], 0.1, 0.05, n, zg_model=zg_model
    )
    h = 1e-6
    zc = lambda qq: VEHICLE.chain(qq).wheel_center[:, 2].mean()  # noqa: E731
    d = VEHICLE.chain(res.q).wheel_center - res.contact.r
    zg_rate = (zc(res.q + h * res.qdot) - zc(res.q - h * res.qdot)) / (2 * h)
    err = abs(zg_rate + np.cross(res.v_p[3:], d)[:, 2].mean() - pdot[2])
    if zg_model == "exact":
        assert err < 1e-9
    else:
        # Eq. 26 ignores the rolling of the contacts over ground pitched against the platform:
        # about v_x tan(0.3) = 0.046 m/s of unmodelled contact motion
        assert err == pytest.approx(0.15 * np.tan(0.3), rel=0.1)


@pytest.mark.parametrize("zg_model", ["exact", "paper"])
def test_normal_rate_moves_each_contact_along_its_normal_and_nothing_else(zg_model):
    """With the load-balancing input s_i, the forward model (Eq. 4, built independently from
    hylos.kinetostatics) gives J_i qdot_i - L_i v_p = R_i (wheel point velocity) = (0, *, s_i):
    no rolling slip along t, normal velocity s_i; the wheelbase rows still hold."""
    rng = np.random.default_rng(21)
    for _ in range(20):
        q, n, _, _ = random_case(rng)
        pdot = rng.normal(size=7) * [0.05, 0.05, 0.01, 0.01, 0.01, 0.01, 0.01]
        s = rng.normal(size=4) * 0.02
        res = posture_inverse_velocity(
            VEHICLE,
            q,
            pdot,
            [0.2, 0.0, 0.05],
            0.1,
            -0.1,
            n,
            zg_model=zg_model,
            normal_rate=s,
            iterations=40,
        )
        c = res.contact
        J = leg_jacobians(c, VEHICLE.chain(res.q))
        L = locomotion_matrices(c)
        slip = np.einsum("nik,nk->ni", J, res.qdot) - L @ res.v_p
        np.testing.assert_allclose(slip[:, 0], 0.0, atol=1e-9)
        np.testing.assert_allclose(slip[:, 2], s, atol=1e-9)
        # without s the same call gives a different command only through N_i s_i
        plain = posture_inverse_velocity(
            VEHICLE, q, pdot, [0.2, 0.0, 0.05], 0.1, -0.1, n, zg_model=zg_model, iterations=40
        )
        assert not np.allclose(plain.qdot, res.qdot)


def test_bad_normal_rate_is_named():
    from hylos.errors import InvalidParameterError

    n = np.tile([0.0, 0.0, 1.0], (4, 1))
    with pytest.raises(InvalidParameterError, match="normal_rate"):
        posture_inverse_velocity(
            VEHICLE, VEHICLE.q_nominal, np.zeros(7), [0.1, 0, 0], 0, 0, n,
            normal_rate=[0.0, np.nan, 0.0, 0.0],
        )  # fmt: skip


def test_steering_compensation_keeps_a_caster_wheels_contact_and_wheelbase():
    # quad_steer (examples/vehicles): the steering axis is tilted 0.6 rad and offset from the
    # wheel, so turning it alone moves the wheel (it lifted wheels in the kinematic engine)
    from pathlib import Path

    from hylos.control.inverse_velocity import reduced_matrices
    from hylos.control.leg_corrections import steering_compensation
    from hylos.model.registry import get_vehicle
    from hylos.model.vehicle import STEERING

    zoo = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
    v = get_vehicle(zoo / "quad_steer.xml")
    steer = v.role_mask(STEERING)
    q = v.q_nominal.copy()
    up = np.tile([0.0, 0.0, 1.0], (v.n_legs, 1))
    chain = v.chain(q)
    contact = platform_contacts(chain, v.wheel_radius, up)
    J_star = reduced_matrices(v, chain, contact)[0]
    rate = np.array([0.5, -0.3, 0.2, 0.4])  # steering rates [rad/s]
    dq = steering_compensation(chain, contact, J_star, steer, rate)
    assert np.all(dq[steer] == 0.0)
    h = 1e-6

    def moved(extra):
        qq = q + h * (np.where(steer, rate[:, None], 0.0) + extra)
        moved_chain = v.chain(qq)
        c = platform_contacts(moved_chain, v.wheel_radius, up)
        dx = moved_chain.wheel_center[:, 0] - chain.wheel_center[:, 0]
        return (c.r[:, 2] - contact.r[:, 2]) / h, dx / h

    dz0, dx0 = moved(0.0)
    assert np.max(np.abs(dz0)) > 1e-3 or np.max(np.abs(dx0)) > 1e-3  # steering alone moves it
    dz, dx = moved(dq)
    np.testing.assert_allclose(dz, 0.0, atol=1e-5)  # contact height (n row) kept
    np.testing.assert_allclose(dx, 0.0, atol=1e-5)  # wheelbase (x row) kept
