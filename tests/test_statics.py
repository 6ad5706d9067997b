"""Statics (Eq. 8, 9, 13) and hand-derived cases for the Hylos defaults."""

import math

import numpy as np
import pytest

from helpers import random_pose, random_q
from hylos.analysis import evaluate, nominal_on_slope
from hylos.kinetostatics import (
    GRAVITY,
    applied_wrench,
    contact_geometry,
    locomotion_matrices,
    solve_contact_forces,
    stack_locomotion,
)
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.params import HylosParams
from hylos.terrain import PlaneTerrain

P = HylosParams()
# centre of mass height below G, by hand: each leg has link 1 (0.3 kg) at z = 0, link 2
# (0.3 kg) at z = -l_2/2 and the wheel unit (0.4 kg) at z = -l_2; platform 8 kg at z = 0.
COM_Z = 4 * (0.3 * 0 + 0.3 * (-0.1) + 0.4 * (-0.2)) / 12.0
H_COM = P.l_2 + P.r_w + COM_Z  # COM height above the ground at the nominal posture


def test_residual_of_the_pseudo_inverse_solution():
    v = HylosClosedForm()
    rng = np.random.default_rng(11)
    q = random_q(v, rng, 500)
    pos, R = random_pose(rng, 500)
    # random configurations, not placed on the terrain: the statics' algebra is what is tested
    ev = evaluate(
        v, q, pos, R, PlaneTerrain(0.2, 1.0), allow_off_ground=True, allow_outside_limits=True
    )
    assert np.all(ev.residual <= 1e-9 * v.total_mass * GRAVITY)
    # second, independent check: the contact forces in world balance the weight directly
    F_world = np.einsum("bnji,bnj->bi", ev.contact.frame_world, ev.forces)
    np.testing.assert_allclose(
        F_world, np.tile([0, 0, v.total_mass * GRAVITY], (500, 1)), atol=1e-8
    )
    moments = np.cross(
        ev.contact.point_world - ev.com_world[:, None],
        np.einsum("bnji,bnj->bni", ev.contact.frame_world, ev.forces),
    ).sum(axis=1)
    np.testing.assert_allclose(moments, 0, atol=1e-8)


def test_minimum_norm_solution_matches_lstsq():
    v = HylosClosedForm()
    rng = np.random.default_rng(12)
    q = random_q(v, rng, 20)
    pos, R = random_pose(rng, 20)
    chain = v.chain(q)
    c = contact_geometry(pos, R, chain, v.wheel_radius, PlaneTerrain())
    L = stack_locomotion(locomotion_matrices(c))
    w = applied_wrench(R, chain.com, chain.mass)
    sol = solve_contact_forces(L, w)
    for k in range(20):
        ref = np.linalg.pinv(L[k].T) @ w[k]
        np.testing.assert_allclose(sol.forces[k].ravel(), ref, atol=1e-10)


def test_flat_ground_symmetric_posture_has_equal_loads_and_geometric_margins():
    v = HylosClosedForm()
    q, pose, terrain = nominal_on_slope(v, 0.0, 0.0)
    ev = evaluate(v, q, pose.position, pose.rotation, terrain)
    np.testing.assert_allclose(ev.forces[:, 2], P.mass * GRAVITY / 4, rtol=1e-12)
    np.testing.assert_allclose(ev.forces[:, :2], 0, atol=1e-10)
    np.testing.assert_allclose(ev.rho, 0, atol=1e-12)
    side = math.atan(P.l_y / H_COM)
    fore = math.atan((P.l_x + P.l_1) / H_COM)
    # axes in support-cycle order FL-RL (left), RL-RR (rear), RR-FR (right), FR-FL (front)
    np.testing.assert_allclose(ev.theta, [side, fore, side, fore], atol=1e-12)
    # the paper's lumped-mass reading puts the COM at G, l_2 + r_w above the ground
    ev_l = evaluate(v, q, pose.position, pose.rotation, terrain, lump_mass=True)
    np.testing.assert_allclose(ev_l.margin, math.atan(P.l_y / (P.l_2 + P.r_w)), atol=1e-12)


# side slope (left side uphill): the right axis RR-FR (index 2) is downhill;
# facing downhill: the front axis FR-FL (index 3) is downhill.
@pytest.mark.parametrize("heading_deg,half_base,axis", [(90.0, P.l_y, 2), (0.0, P.l_x + P.l_1, 3)])
def test_nominal_downhill_angle_is_geometric_and_vanishes_at_the_tipover_angle(
    heading_deg, half_base, axis
):
    """Rigid nominal posture, platform parallel to the slope: theta_downhill = atan(b/h) - eta."""
    v = HylosClosedForm()
    tip = math.atan(half_base / H_COM)
    for eta_deg in (5.0, 15.0, 25.0, math.degrees(tip) - 0.5, math.degrees(tip) + 0.5, 60.0):
        eta = math.radians(eta_deg)
        q, pose, terrain = nominal_on_slope(v, eta, math.radians(heading_deg))
        ev = evaluate(v, q, pose.position, pose.rotation, terrain)
        assert ev.theta[axis] == pytest.approx(tip - eta, abs=1e-9)
        assert ev.margin <= ev.theta[axis]
        assert (ev.margin > 0) == (eta < tip)
    assert ev.phi == np.inf


def test_joint_torques_by_hand_on_flat_ground():
    """Front-left hip: the ground pushes up m g / 4 at 0.2 m from the hip axis; the leg weighs
    0.3 kg at 0.1 m and 0.7 kg at 0.2 m. The actuator torque that holds it (about (0,-1,0),
    positive lifting the link) is -(m g/4 * l_1 - g (0.3 * 0.1 + 0.7 * 0.2))."""
    v = HylosClosedForm()
    q, pose, terrain = nominal_on_slope(v, 0.0, 0.0)
    ev = evaluate(v, q, pose.position, pose.rotation, terrain)
    expected_hip = -(P.mass * GRAVITY / 4 * P.l_1 - GRAVITY * (0.3 * 0.1 + 0.7 * 0.2))
    np.testing.assert_allclose(ev.torques[:, 0], expected_hip, rtol=1e-12)
    # the knee: contact force and wheel weight act along the vertical link 2: no torque
    np.testing.assert_allclose(ev.torques[:, 1], 0, atol=1e-12)
    # the wheel: tau = r_w f_t = 0 on flat ground at rest
    np.testing.assert_allclose(ev.torques[:, 3], 0, atol=1e-12)


def test_wheel_torque_is_rw_times_traction_on_a_slope():
    v = HylosClosedForm()
    q, pose, terrain = nominal_on_slope(v, math.radians(20), 0.0)
    ev = evaluate(v, q, pose.position, pose.rotation, terrain)
    np.testing.assert_allclose(ev.torques[:, 3], P.r_w * ev.forces[:, 0], atol=1e-12)
    # facing downhill the ground holds the wheels back (negative traction), equally shared by
    # the minimum-norm solution, and the sum balances m g sin(eta)
    np.testing.assert_allclose(
        ev.forces[:, 0].sum(), -P.mass * GRAVITY * math.sin(math.radians(20))
    )
