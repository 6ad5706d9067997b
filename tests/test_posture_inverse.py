"""Inverse posture model p -> (q, pose), its forward map, and the sub-optimal posture (Sec. 4.4)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import evaluate, nominal_on_slope, slope_terrain
from hylos.errors import InvalidParameterError, UnreachablePostureError, WheelsOffGroundError
from hylos.kinetostatics.contact import contact_geometry
from hylos.kinetostatics.statics import GRAVITY
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.vehicle import Vehicle
from hylos.posture.inverse import configuration_to_posture, posture_to_configuration
from hylos.posture.placement import place_on_terrain
from hylos.posture.slope_map import suboptimal_on_slope
from hylos.posture.suboptimal import suboptimal_posture
from hylos.terrain.base import Terrain, normal_from_gradient
from hylos.terrain.plane import PlaneTerrain

V = HylosClosedForm()
P = V.params
XN = np.array([1.0, 1.0, -1.0, -1.0]) * P.x_nominal


class Generic(Vehicle):
    """Hylos kinematics behind the generic interface (no closed form): Newton is used."""

    backend = "test-generic"

    def __init__(self) -> None:
        for k in (
            "name", "leg_names", "joint_names", "joint_roles", "wheel_radius", "q_nominal",
            "q_lower", "q_upper", "qdot_max", "support_cycle", "friction",
        ):  # fmt: skip
            setattr(self, k, getattr(V, k))

    def chain(self, q):
        return V.chain(q)


class Bumps(Terrain):
    """A smooth non-planar terrain: h = 0.03 sin(3x) cos(2y) - 0.2 x."""

    name = "bumps"

    def height(self, xy):
        a = self._xy(xy)
        return 0.03 * np.sin(3 * a[..., 0]) * np.cos(2 * a[..., 1]) - 0.2 * a[..., 0]

    def normal(self, xy):
        a = self._xy(xy)
        hx = 0.09 * np.cos(3 * a[..., 0]) * np.cos(2 * a[..., 1]) - 0.2
        hy = -0.06 * np.sin(3 * a[..., 0]) * np.sin(2 * a[..., 1])
        return normal_from_gradient(hx, hy)


def random_posture(rng) -> np.ndarray:
    p = suboptimal_posture(XN, rng.uniform(-0.3, -0.2), rng.uniform(-0.1, 0.1))
    p[0] = rng.uniform(-0.1, 0.1)
    p[3:] += rng.uniform(-0.03, 0.03, 4)
    return p


@pytest.mark.parametrize("contact_model", ["exact", "paper"])
def test_round_trip_p_q_p(contact_model):
    rng = np.random.default_rng(1)
    worst = 0.0
    for _ in range(50):
        terrain = PlaneTerrain(rng.uniform(0, 0.35), rng.uniform(-np.pi, np.pi))
        p = random_posture(rng)
        xy, yaw = rng.uniform(-1, 1, 2), rng.uniform(-np.pi, np.pi)
        sol = posture_to_configuration(
            V, p, terrain, xy, yaw, contact_model=contact_model, check_limits=False
        )
        assert sol.method == "closed-form"
        back = configuration_to_posture(V, sol.q, sol.pose, terrain, contact_model=contact_model)
        worst = max(worst, float(np.max(np.abs(back - p))))
        # second way: re-place q on the terrain from scratch (Gauss-Newton) and read p again
        pose = place_on_terrain(V, sol.q, terrain, xy, yaw, contact_model)
        again = configuration_to_posture(V, sol.q, pose, terrain, contact_model=contact_model)
        assert np.allclose(again, p, atol=1e-9)
    assert worst < 1e-9


def test_closed_form_and_newton_agree():
    rng = np.random.default_rng(2)
    g = Generic()
    for _ in range(15):
        terrain = PlaneTerrain(rng.uniform(0, 0.3), rng.uniform(-np.pi, np.pi))
        p = random_posture(rng)
        yaw = rng.uniform(-np.pi, np.pi)
        a = posture_to_configuration(V, p, terrain, (0.2, 0.1), yaw, check_limits=False)
        b = posture_to_configuration(g, p, terrain, (0.2, 0.1), yaw, check_limits=False)
        assert b.method == "newton" and b.iterations > 0
        assert np.allclose(a.q, b.q, atol=1e-9)
        assert np.allclose(a.pose.position, b.pose.position, atol=1e-10)


def test_newton_on_a_non_planar_terrain():
    rng = np.random.default_rng(3)
    terrain = Bumps()
    for _ in range(5):
        p = random_posture(rng)
        xy, yaw = rng.uniform(-0.5, 0.5, 2), rng.uniform(-np.pi, np.pi)
        sol = posture_to_configuration(V, p, terrain, xy, yaw, check_limits=False)
        assert sol.method == "newton"
        chain = V.chain(sol.q)
        c = contact_geometry(sol.pose.position, sol.pose.rotation, chain, V.wheel_radius, terrain)
        assert np.max(np.abs(c.gap)) < 1e-10
        assert np.allclose(configuration_to_posture(V, sol.q, sol.pose, terrain), p, atol=1e-9)


def test_nominal_posture_is_recovered():
    # p of the nominal posture on flat ground is (0, 0, -(l2 + r_w), +-(l_x + l_1)) (Section 5)
    p = suboptimal_posture(XN, P.z_nominal, 0.0)
    sol = posture_to_configuration(V, p, PlaneTerrain(0.0))
    assert np.allclose(sol.q, V.q_nominal, atol=1e-12)
    assert np.isclose(sol.pose.position[2], P.l_2 + P.r_w)


def test_unreachable_and_out_of_workspace_are_named():
    p = suboptimal_posture(XN, P.z_nominal, 0.0)
    far = p.copy()
    far[3] = 0.9  # FL wheel 0.8 m ahead of its hip: beyond l_1 + l_2
    with pytest.raises(UnreachablePostureError, match=r"leg FL: .*two-link reach"):
        posture_to_configuration(V, far, PlaneTerrain(0.0))
    with pytest.raises(UnreachablePostureError, match=r"no configuration"):
        posture_to_configuration(Generic(), far, PlaneTerrain(0.0))
    # a 21 deg slope, facing downhill: within reach, but the knees leave their range
    with pytest.raises(UnreachablePostureError, match=r"leg F[LR]: joint .* outside its workspace"):
        posture_to_configuration(V, p, slope_terrain(math.radians(21)), (0, 0), 0.0)


@pytest.mark.parametrize(
    "p, match",
    [
        (np.zeros(6), "shape"),
        (np.array([0, 0, -0.25, 0.3, 0.3, -0.3, np.nan]), "finite"),
        (np.array([0, 0, 0.1, 0.3, 0.3, -0.3, -0.3]), "z_g"),
        (np.array([1.6, 0, -0.25, 0.3, 0.3, -0.3, -0.3]), "roll/pitch"),
    ],
)
def test_bad_posture_vectors(p, match):
    with pytest.raises(InvalidParameterError, match=match):
        posture_to_configuration(V, p, PlaneTerrain(0.0))


def test_bad_options():
    p = suboptimal_posture(XN, P.z_nominal, 0.0)
    with pytest.raises(InvalidParameterError, match="inverse method"):
        posture_to_configuration(V, p, PlaneTerrain(0.0), method="magic")
    with pytest.raises(InvalidParameterError, match="only for the Hylos"):
        posture_to_configuration(Generic(), p, PlaneTerrain(0.0), method="closed-form")
    with pytest.raises(InvalidParameterError, match="contact model"):
        posture_to_configuration(V, p, PlaneTerrain(0.0), contact_model="fuzzy")


def test_forward_map_refuses_wheels_in_the_air():
    q, pose, terrain = nominal_on_slope(V, 0.2, 0.3)
    lifted = type(pose)(pose.position + [0, 0, 0.01], pose.yaw, pose.pitch, pose.roll)
    with pytest.raises(WheelsOffGroundError, match="off the terrain"):
        configuration_to_posture(V, q, lifted, terrain)


# --- Section 4.4: what the sub-optimal posture achieves ---------------------------------------
# Min-norm statics (Eq. 13): minimising sum |F_i|^2 subject to sum F_i = -W and
# sum (P_i - c) x F_i = 0 gives F_i = lambda + mu x (P_i - c). If the centre of mass c lies
# straight above the centroid of the contacts, lambda = -W / n, mu = 0 satisfies both (the moment
# is (sum P_i - n c) x lambda, parallel to W): every wheel carries exactly W / n, vertically, on
# any slope. With roll 0 and Eq. (28) the contact centroid is straight below G for any pitch:
# horizontal distance of contact i is x_i cos psi + z_i sin psi, whose mean is
# (-z_g tan psi) cos psi + z_g sin psi = 0 (mean z_i = z_g by definition; Eq. 28's z_g for z_i
# only moves individual wheels), and the lateral mean is 0 when roll = 0. Hence, exactly when all
# the mass is at G (the paper's model) and approximately with the leg masses:
def _world_forces(ev):
    return np.einsum("...nji,...nj->...ni", ev.contact.frame_world, ev.forces)


def _random_suboptimal(rng, n):
    out = []
    while len(out) < n:
        eta, th = rng.uniform(0, math.radians(25)), rng.uniform(0, 2 * np.pi)
        pitch, zg = rng.uniform(-0.15, 0.15), rng.uniform(-0.28, -0.22)
        try:
            sol, terrain = suboptimal_on_slope(V, eta, th, pitch=pitch, z_g=zg)
        except UnreachablePostureError:
            continue
        out.append((eta, th, pitch, zg, sol, terrain))
    return out


def test_suboptimal_centroid_is_below_g_exactly():
    rng = np.random.default_rng(4)
    for _eta, th, _pitch, _zg, sol, terrain in _random_suboptimal(rng, 40):
        c = contact_geometry(
            sol.pose.position, sol.pose.rotation, V.chain(sol.q), V.wheel_radius, terrain
        )
        centroid = c.point_world.mean(axis=0)
        assert np.allclose(centroid[:2], sol.pose.position[:2], atol=1e-12)


def test_roll_shifts_the_centroid_by_z_g_sin_roll():
    # the reason for phi = 0: with roll phi the lateral mean of the contacts is -z_g sin(phi)
    # in the yaw frame (the wheels at y = +-l_y are symmetric, their mean height is z_g)
    p = suboptimal_posture(XN, P.z_nominal, 0.0)
    p[0] = 0.1
    sol = posture_to_configuration(V, p, PlaneTerrain(0.0))
    c = contact_geometry(sol.pose.position, sol.pose.rotation, V.chain(sol.q), V.wheel_radius,
                         PlaneTerrain(0.0))  # fmt: skip
    lateral = c.point_world.mean(axis=0)[1] - sol.pose.position[1]
    assert np.isclose(lateral, -P.z_nominal * math.sin(0.1), atol=1e-12)


def test_suboptimal_loads_are_equal_and_vertical_with_the_mass_at_g():
    rng = np.random.default_rng(5)
    weight = V.total_mass * GRAVITY
    for eta, _th, _pitch, _zg, sol, terrain in _random_suboptimal(rng, 40):
        ev = evaluate(V, sol.q, sol.pose.position, sol.pose.rotation, terrain, lump_mass=True)
        F = _world_forces(ev)
        assert np.allclose(F[:, :2], 0.0, atol=1e-9)
        assert np.allclose(F[:, 2], weight / 4, atol=1e-9)
        assert np.allclose(ev.rho, math.tan(eta), atol=1e-9)  # hence atan(f_s) everywhere


def test_suboptimal_loads_with_leg_masses_follow_the_com_offset():
    # the legs' masses move the COM by a few mm off the centroid; to first order the loads are
    # then those of a rigid support, affine in the contacts' horizontal coordinates:
    # F_z,i = a + b . (P_i - centroid)_xy with sum F_z = W and sum (P_i - centroid)_xy F_z = W e
    rng = np.random.default_rng(6)
    weight = V.total_mass * GRAVITY
    for eta, th, _pitch, _zg, sol, terrain in _random_suboptimal(rng, 30):
        ev = evaluate(V, sol.q, sol.pose.position, sol.pose.rotation, terrain)
        Fz = _world_forces(ev)[:, 2]
        pts = ev.contact.point_world
        centroid = pts.mean(axis=0)
        e = ev.com_world[:2] - centroid[:2]
        A = np.c_[np.ones(4), pts[:, :2] - centroid[:2]]
        pred = A @ np.linalg.solve(A.T @ A, weight * np.array([1.0, *e]))
        assert np.linalg.norm(e) < 5e-3
        assert np.max(np.abs(Fz - pred)) <= 0.2 * np.max(np.abs(pred - weight / 4)) + 1e-9
        assert np.max(np.abs(Fz - weight / 4)) < 0.02 * weight / 4
        qn, pn, tn = nominal_on_slope(V, eta, th)
        Fn = _world_forces(evaluate(V, qn, pn.position, pn.rotation, tn))[:, 2]
        if eta > math.radians(5):
            assert np.max(np.abs(Fz - weight / 4)) < 0.1 * np.max(np.abs(Fn - weight / 4))
