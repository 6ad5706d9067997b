"""A vehicle the repo has never seen, written the way a user would (a ROS URDF generated here,
not one of examples/vehicles/): four wheel-legs with hip and knee pitch hinges, names
``left_front_hip_joint`` ..., REP-105 frames, no sidecar. It goes through analyze, optimize,
the sub-optimal posture and a controlled kinematic run like the zoo."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hylos.analysis import evaluate, nominal_on_slope
from hylos.kinetostatics.statics import GRAVITY
from hylos.model.registry import get_vehicle

LEGS = {"left_front": (0.25, 0.18), "right_front": (0.25, -0.18)}
LEGS |= {"left_rear": (-0.25, 0.18), "right_rear": (-0.25, -0.18)}


def _inertial(mass: float, z: float = 0.0) -> str:
    i = mass * 0.002
    return (
        f'<inertial><origin xyz="0 0 {z}"/><mass value="{mass}"/><inertia ixx="{i}" iyy="{i}" '
        f'izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def write_urdf(path: Path) -> Path:
    """Bent legs at the zero pose (the URDF's nominal): knee 0.1 m ahead of the hip, wheel
    0.1 m behind the knee; 15 kg body, 23 kg in all; wheel radius 0.08 m; no friction given."""
    out = ['<?xml version="1.0"?>', '<robot name="unseen4">', '<link name="base_footprint"/>']
    out.append(
        f'<link name="base_link">{_inertial(15.0)}'
        '<collision><geometry><box size="0.6 0.36 0.1"/></geometry></collision></link>'
    )
    out.append(
        '<joint name="base_footprint_joint" type="fixed"><parent link="base_footprint"/>'
        '<child link="base_link"/><origin xyz="0 0 0.33"/></joint>'
    )
    for leg, (x, y) in LEGS.items():
        out += [
            f'<link name="{leg}_thigh_link">{_inertial(0.8, -0.1)}</link>',
            f'<joint name="{leg}_hip_joint" type="revolute"><parent link="base_link"/>'
            f'<child link="{leg}_thigh_link"/><origin xyz="{x} {y} -0.05"/><axis xyz="0 1 0"/>'
            '<limit lower="-1.0" upper="1.0" effort="60" velocity="1.0"/></joint>',
            f'<link name="{leg}_shank_link">{_inertial(0.5, -0.08)}</link>',
            f'<joint name="{leg}_knee_joint" type="revolute"><parent link="{leg}_thigh_link"/>'
            f'<child link="{leg}_shank_link"/><origin xyz="0.1 0 -0.17"/><axis xyz="0 1 0"/>'
            '<limit lower="-1.2" upper="1.2" effort="60" velocity="1.0"/></joint>',
            f'<link name="{leg}_wheel_link">{_inertial(0.7)}<collision>'
            '<origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.08" '
            'length="0.05"/></geometry></collision></link>',
            f'<joint name="{leg}_wheel_joint" type="continuous"><parent link="{leg}_shank_link"/>'
            f'<child link="{leg}_wheel_link"/><origin xyz="-0.1 0 -0.14"/><axis xyz="0 1 0"/>'
            '<limit effort="20" velocity="10"/></joint>',
        ]
    out.append("</robot>")
    path.write_text("\n".join(out))
    return path


@pytest.fixture(scope="module")
def urdf(tmp_path_factory) -> Path:
    return write_urdf(tmp_path_factory.mktemp("unseen") / "unseen4.urdf")


def test_legs_roles_and_friction_are_found_without_a_sidecar(urdf):
    v = get_vehicle(urdf)
    assert v.n_legs == 4 and v.total_mass == pytest.approx(23.0)
    assert set(v.leg_names) == {"FL", "FR", "RL", "RR"}
    assert v.friction == pytest.approx(0.8) and v.friction_source == "default"


@pytest.mark.parametrize("slope_deg,heading_deg", [(0.0, 0.0), (15.0, 90.0), (20.0, 30.0)])
def test_analyze_balances_the_weight(urdf, slope_deg, heading_deg):
    v = get_vehicle(urdf)
    q, pose, terrain = nominal_on_slope(v, math.radians(slope_deg), math.radians(heading_deg))
    ev = evaluate(v, q, pose.position, pose.rotation, terrain)
    weight = ev.mass * GRAVITY
    forces = np.einsum("...nij,...ni->...nj", ev.contact.frame_world, ev.forces)
    assert np.allclose(forces.sum(axis=0), [0.0, 0.0, weight], atol=1e-6 * weight)


def test_suboptimal_and_optimal_postures_are_no_worse_than_nominal(urdf, capsys):
    import json

    from hylos.cli.main import main

    margins = {}
    argv = ["analyze", "--robot", str(urdf), "--slope", "15", "--heading", "90"]
    for posture in ("nominal", "suboptimal", "optimal"):
        assert main([*argv, "--posture", posture, "--json"]) == 0
        out = json.loads(capsys.readouterr().out)
        margins[posture] = out["stability_margin_rad"]
    assert margins["suboptimal"] >= margins["nominal"]
    assert margins["optimal"] >= margins["nominal"]
    # the optimiser keeps the knees above the ground too (their anchors hang below the hips:
    # hylos.posture.ground_check.joint_clearances); the hips-only optimum put one 0.046 m
    # through it and was refused (exit 3)
    assert out.get("buried_joints") in (None, [])


def test_controlled_run_is_no_worse_than_rigid(urdf, tmp_path):
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = tmp_path / "unseen4.toml"
    sc.write_text(
        f'name = "unseen4"\nduration = 3.0\n[vehicle]\nname = "{urdf.as_posix()}"\n'
        '[terrain]\ntype = "plane"\nslope_deg = 15.0\n[motion]\nspeed = 0.1\n'
        'heading_deg = 90.0\n[controller]\ntype = "suboptimal"\n[sim]\nengine = "kinematic"\n'
    )
    scenario = load_scenario(sc)
    rigid = run_kinematic(scenario.with_overrides(controller="none"))
    ctrl = run_kinematic(scenario)
    assert np.min(ctrl["margin"]) >= np.min(rigid["margin"]) - 1e-6
    assert np.mean(ctrl["margin"]) > np.mean(rigid["margin"]) + 0.05  # it levels the body
