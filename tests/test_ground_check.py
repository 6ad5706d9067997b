"""Joints below the ground: the optimal posture of a leg whose knee folds down can put the knee
through the ground (the optimiser keeps only the hips above a clearance); such a posture is
refused by ``optimize`` / ``analyze --posture optimal`` and by the controller's guard."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import nominal_on_slope, slope_terrain
from hylos.cli.main import main
from hylos.control.guard import GuardedTarget
from hylos.model.registry import get_vehicle
from hylos.posture.ground_check import buried_joints, buried_text
from hylos.posture.optimal import optimal_posture


@pytest.fixture(scope="module")
def quadruped():
    return get_vehicle("quadruped")


@pytest.fixture(scope="module")
def quadruped_optimum(quadruped):
    terrain = slope_terrain(math.radians(15.0))
    return optimal_posture(quadruped, terrain, math.radians(90.0)), terrain


def test_knee_through_the_ground_is_found(quadruped, quadruped_optimum) -> None:
    res, terrain = quadruped_optimum
    buried = buried_joints(quadruped, res.q, res.pose.position, res.pose.rotation, terrain)
    assert buried, "the quadruped's 15/90 optimum was expected to bury a knee"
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


def test_optimize_refuses_a_posture_with_a_knee_in_the_ground(capsys) -> None:
    code = main(["optimize", "--robot", "quadruped", "--slope", "15", "--heading", "90"])
    out, err = capsys.readouterr()
    assert code == 3
    assert "NOT ADMISSIBLE" in out
    assert err.count("hylos: error:") == 1 and "below the ground" in err
    code = main(["analyze", "--robot", "quadruped", "--slope", "15", "--heading", "90",
                 "--posture", "optimal"])  # fmt: skip
    assert code == 3 and "below the ground" in capsys.readouterr().err


def test_guard_keeps_the_rigid_posture_instead_of_a_buried_target(quadruped, quadruped_optimum):
    """The guard realises the target on the ground plane of the contacts; a realised target
    with a knee below that plane is not followed (the rigid posture is kept, reason given)."""
    res, terrain = quadruped_optimum
    q, pose, _ = nominal_on_slope(quadruped, math.radians(15.0), math.radians(90.0))
    guard = GuardedTarget(target=None, vehicle=quadruped)
    contacts = quadruped.chain(q).wheel_center  # platform frame; the guard fits a plane
    contacts = contacts - np.array([0.0, 0.0, float(quadruped.wheel_radius[0])])
    pitch, roll = 0.0, math.radians(15.0)
    p_use, reason, _ = guard._judge(res.p, q, contacts, pitch, roll, 0)
    assert "below the ground" in reason
    assert not np.allclose(p_use, res.p)
