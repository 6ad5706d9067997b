"""Joints below the ground. The optimiser keeps the joints that hang below the hips above a
clearance (hylos.posture.ground_check.joint_clearances, rows of g): the quadruped's optimum at
15/90, which put a knee 5 cm through the ground when only the hips had one, now keeps its knees
above. A posture with a joint below the ground (here: the optimum with those rows removed) is
still found and refused by ``optimize`` / ``analyze --posture optimal`` and by the
controller's guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import nominal_on_slope, slope_terrain
from hylos.cli.main import main
from hylos.control.guard import GuardedTarget
from hylos.model.registry import get_vehicle
from hylos.posture import optimal_problem, phi_kernel
from hylos.posture.ground_check import buried_joints, buried_text, joint_clearances
from hylos.posture.optimal import default_clearance, optimal_posture
from hylos.posture.optimal_problem import PostureProblem


def _no_joint_rows(vehicle):
    """joint_clearances without rows: the optimiser as it was before them (hips only)."""
    empty = np.zeros(0, dtype=np.int64)
    return empty, empty, np.zeros(0), ()


@pytest.fixture(scope="module")
def quadruped():
    return get_vehicle("quadruped")


@pytest.fixture(scope="module")
def quadruped_optimum(quadruped):
    terrain = slope_terrain(math.radians(15.0))
    return optimal_posture(quadruped, terrain, math.radians(90.0)), terrain


@pytest.fixture(scope="module")
def hips_only_optimum(quadruped):
    """The 15/90 optimum with the hips' clearance only (the knee goes through the ground)."""
    terrain = slope_terrain(math.radians(15.0))
    with pytest.MonkeyPatch.context() as mp:
        mp.setattr(optimal_problem, "joint_clearances", _no_joint_rows)
        return optimal_posture(quadruped, terrain, math.radians(90.0)), terrain


def _anchor_heights(vehicle, res, terrain, legs, slots):
    """The anchors' heights above the terrain, recomputed from the chain (world frame)."""
    world = vehicle.chain(res.q).joint_anchor @ res.pose.rotation.T + res.pose.position
    points = world[legs, slots]
    return points[:, 2] - terrain.height(points)


def test_quadruped_optimum_keeps_its_knees_above_the_ground(
    quadruped, quadruped_optimum, hips_only_optimum
):
    legs, slots, clearance, names = joint_clearances(quadruped)
    assert names == ("FL_knee", "FR_knee", "RL_knee", "RR_knee")
    # the hips' rule: 0.4 x each knee's nominal height above flat ground (0.225 m)
    assert clearance == pytest.approx(np.full(4, 0.4 * 0.2251), abs=2e-4)
    res, terrain = quadruped_optimum
    assert res.status.value == "converged" and res.max_violation <= 1e-6
    assert math.isfinite(res.phi) and res.margin > 0
    heights = _anchor_heights(quadruped, res, terrain, legs, slots)
    assert np.all(heights >= clearance - 1e-6), heights
    assert buried_joints(quadruped, res.q, res.pose.position, res.pose.rotation, terrain) == []
    # the constraint costs Phi: never below the hips-only optimum's (a larger feasible set)
    assert res.phi > hips_only_optimum[0].phi


def test_joint_rows_are_the_last_rows_of_g_with_names(quadruped) -> None:
    prob = PostureProblem(
        quadruped, slope_terrain(math.radians(15.0)), np.zeros(2), math.radians(90.0), 1.0,
        1.0, "exact", "force-angle", False, default_clearance(quadruped),
    )  # fmt: skip
    names = prob.constraint_names()
    assert names[-4:] == prob.joint_clearance_names()
    assert names[-1].startswith("RR_knee ground clearance >= 0.09")
    p = np.array([0.0, 0.0, -0.3, 0.25, 0.25, -0.25, -0.25])
    t = prob.terms(p[None])
    assert t["g"].shape == (1, len(names))
    res = optimal_posture(quadruped, prob.terrain, prob.yaw)
    legs, slots, clearance, _ = joint_clearances(quadruped)
    heights = _anchor_heights(quadruped, res, prob.terrain, legs, slots)
    g = prob.terms(res.p[None])["g"][0]
    np.testing.assert_allclose(g[-4:], heights - clearance, atol=1e-9)


@pytest.mark.parametrize("name", ["hylos", "examples/vehicles/rover6.urdf"])
def test_no_rows_where_the_hips_and_wheels_hold_the_joints(name) -> None:
    """Hylos' knees are level with the hips (folding up) and its steering anchors at the wheel
    centres; rover6's joints are stacked on the hip - wheel segment: no new rows, so Hylos'
    g keeps the compiled kernel's layout (phi_kernel unchanged) and its answers."""
    v = get_vehicle(name)
    assert joint_clearances(v)[3] == ()
    prob = PostureProblem(
        v, slope_terrain(math.radians(20.0)), np.zeros(2), math.radians(60.0), 1.0, 1.0,
        "exact", "force-angle", False, default_clearance(v),
    )  # fmt: skip
    assert "clearance >= " not in " ".join(prob.constraint_names()[-v.n_legs :])
    if name == "hylos":
        assert len(prob.constraint_names()) == phi_kernel.N_G


def test_quad_steer_knees_and_steering_anchors_get_rows() -> None:
    v = get_vehicle("examples/vehicles/quad_steer.xml")
    names = joint_clearances(v)[3]
    assert sorted(names) == sorted(f"{leg}_{j}" for leg in v.leg_names for j in ("knee", "steer"))


def test_knee_through_the_ground_is_found(quadruped, hips_only_optimum) -> None:
    res, terrain = hips_only_optimum
    buried = buried_joints(quadruped, res.q, res.pose.position, res.pose.rotation, terrain)
    assert buried, "the hips-only 15/90 optimum was expected to bury a knee"
    names = [name for name, _ in buried]
    assert all(name.endswith("_knee") for name in names)
    # the depth is the knee anchor's height below the plane, recomputed here independently
    geo = quadruped.chain(res.q)
    world = geo.joint_anchor @ res.pose.rotation.T + res.pose.position
    knees = [
        quadruped.joint_names[i].index(f"{leg}_knee") for i, leg in enumerate(quadruped.leg_names)
    ]
    heights = np.array([world[i, k, 2] - terrain.height(world[i, k]) for i, k in enumerate(knees)])
    assert buried[0][1] == pytest.approx(-heights.min(), abs=1e-12)
    assert "below the ground" in buried_text(buried)


@pytest.mark.parametrize("name", ["hylos", "quadruped", "examples/vehicles/rover6.urdf"])
def test_nominal_postures_bury_nothing(name) -> None:
    v = get_vehicle(name)
    for slope, heading in ((0.0, 0.0), (20.0, 90.0), (30.0, 45.0)):
        q, pose, terrain = nominal_on_slope(v, math.radians(slope), math.radians(heading))
        assert buried_joints(v, q, pose.position, pose.rotation, terrain) == []


def test_hylos_optimum_buries_nothing() -> None:
    v = get_vehicle("hylos")
    terrain = slope_terrain(math.radians(25.0))
    res = optimal_posture(v, terrain, math.radians(90.0))
    assert buried_joints(v, res.q, res.pose.position, res.pose.rotation, terrain) == []


def test_optimize_accepts_the_quadruped_at_15_90(capsys) -> None:
    """Was refused (exit 3, a knee 0.05 m below the ground) before the joints' clearance."""
    code = main(["optimize", "--robot", "quadruped", "--slope", "15", "--heading", "90"])
    out, err = capsys.readouterr()
    assert code == 0, err
    assert "below the ground" not in out + err and "NOT ADMISSIBLE" not in out


def test_optimize_refuses_a_posture_with_a_knee_in_the_ground(capsys, monkeypatch) -> None:
    monkeypatch.setattr(optimal_problem, "joint_clearances", _no_joint_rows)
    code = main(["optimize", "--robot", "quadruped", "--slope", "15", "--heading", "90"])
    out, err = capsys.readouterr()
    assert code == 3
    assert "NOT ADMISSIBLE" in out
    assert err.count("hylos: error:") == 1 and "below the ground" in err
    code = main(["analyze", "--robot", "quadruped", "--slope", "15", "--heading", "90",
                 "--posture", "optimal"])  # fmt: skip
    assert code == 3 and "below the ground" in capsys.readouterr().err


def test_guard_keeps_the_rigid_posture_instead_of_a_buried_target(quadruped, hips_only_optimum):
    """The guard realises the target on the ground plane of the contacts; a realised target
    with a knee below that plane is not followed (the rigid posture is kept, reason given)."""
    res, terrain = hips_only_optimum
    q, pose, _ = nominal_on_slope(quadruped, math.radians(15.0), math.radians(90.0))
    guard = GuardedTarget(target=None, vehicle=quadruped)
    contacts = quadruped.chain(q).wheel_center  # platform frame; the guard fits a plane
    contacts = contacts - np.array([0.0, 0.0, float(quadruped.wheel_radius[0])])
    pitch, roll = 0.0, math.radians(15.0)
    p_use, reason, _ = guard._judge(res.p, q, contacts, pitch, roll, 0)
    assert "below the ground" in reason
    assert not np.allclose(p_use, res.p)
