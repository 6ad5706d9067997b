"""The sub-optimal target of a vehicle with little leg extension reserve (a URDF written here:
hip and knee pitch legs bent at their nominal, fl_* names, sidecar nominal): levelled at the
nominal clearance its downhill legs cannot reach the ground on a 12-15 deg side slope, so the
controller's guard refused the target at every tick ('not realisable'); levelled at the nearest
clearance that the legs reach, it exists, it has more margin than the rigid posture, and the
controller follows it. (The slope map's sub-optimal posture keeps the paper's nominal
clearance: its workspace limit is that of Section 5. analyze's takes the nominal clearance where
the legs reach it and the controller's clearance elsewhere, and says so.)"""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hylos.errors import UnreachablePostureError
from hylos.model.registry import get_vehicle

LEGS = {"fl": (0.27, 0.19), "fr": (0.27, -0.19), "rl": (-0.27, 0.19), "rr": (-0.27, -0.19)}


def _inertial(mass: float, z: float = 0.0) -> str:
    i = 0.002 * mass
    return (
        f'<inertial><mass value="{mass}"/><origin xyz="0 0 {z}"/><inertia ixx="{i}" iyy="{i}" '
        f'izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'
    )


def write_vehicle(folder: Path) -> Path:
    """13 kg body, thigh 0.15 m, shank 0.13 m, wheel radius 0.065 m (19.0 kg in all); nominal
    hip 0.5 rad, knee -1.0 rad (from the sidecar): 0.03 m of extension reserve."""
    out = ['<?xml version="1.0"?>', '<robot name="kneel4">', '<link name="base_footprint"/>']
    out += [
        '<joint name="base_footprint_joint" type="fixed"><parent link="base_footprint"/>'
        '<child link="base_link"/><origin xyz="0 0 0.3"/></joint>',
        f'<link name="base_link">{_inertial(13.0)}</link>',
    ]
    for leg, (x, y) in LEGS.items():
        out += [
            f'<joint name="{leg}_hip_joint" type="revolute"><parent link="base_link"/>'
            f'<child link="{leg}_thigh"/><origin xyz="{x} {y} 0"/><axis xyz="0 1 0"/>'
            '<limit lower="-1.2" upper="1.2" effort="40" velocity="2"/></joint>',
            f'<link name="{leg}_thigh">{_inertial(0.6, -0.07)}</link>',
            f'<joint name="{leg}_knee_joint" type="revolute"><parent link="{leg}_thigh"/>'
            f'<child link="{leg}_shank"/><origin xyz="0 0 -0.15"/><axis xyz="0 1 0"/>'
            '<limit lower="-2.0" upper="0.3" effort="40" velocity="2"/></joint>',
            f'<link name="{leg}_shank">{_inertial(0.4, -0.06)}</link>',
            f'<joint name="{leg}_wheel_joint" type="continuous"><parent link="{leg}_shank"/>'
            f'<child link="{leg}_wheel"/><origin xyz="0 0 -0.13"/><axis xyz="0 1 0"/>'
            '<limit effort="10" velocity="20"/></joint>',
            f'<link name="{leg}_wheel">{_inertial(0.5)}<collision><origin rpy="1.5708 0 0"/>'
            '<geometry><cylinder radius="0.065" length="0.05"/></geometry></collision></link>',
        ]
    out.append("</robot>")
    (folder / "kneel4.urdf").write_text("\n".join(out))
    side = ["friction = 0.8"]
    for leg in LEGS:
        joints = f'["{leg}_hip_joint", "{leg}_knee_joint", "{leg}_wheel_joint"]'
        side += ["[[legs]]", f'name = "{leg.upper()}"', f"joints = {joints}"]
        side += ["nominal = [0.5, -1.0, 0.0]"]
    (folder / "kneel4.hylos.toml").write_text("\n".join(side) + "\n")
    return folder / "kneel4.urdf"


@pytest.fixture(scope="module")
def urdf(tmp_path_factory) -> Path:
    return write_vehicle(tmp_path_factory.mktemp("kneel"))


def test_nominal_clearance_is_out_of_reach_and_another_is_not(urdf):
    from hylos.analysis import slope_terrain
    from hylos.posture.inverse import posture_to_configuration
    from hylos.posture.slope_map import suboptimal_vector
    from hylos.posture.suboptimal_reach import reachable_posture

    v = get_vehicle(urdf)
    terrain = slope_terrain(math.radians(15.0))
    p = suboptimal_vector(v, 0.0, None)
    with pytest.raises(UnreachablePostureError):
        posture_to_configuration(v, p, terrain, (0.0, 0.0), math.radians(90.0))
    sol = reachable_posture(v, p, terrain, (0.0, 0.0), math.radians(90.0))
    assert sol.p[2] != pytest.approx(p[2], abs=1e-3)  # another clearance
    assert np.allclose(sol.p[:2], 0.0, atol=1e-12)  # still level
    assert np.allclose(sol.p[3:], p[3:], atol=1e-9)  # and the Eq. (28) wheelbases
    # the nearest: 1 mm closer to the nominal clearance is out of reach
    closer = sol.p.copy()
    closer[2] += math.copysign(1.5e-3, p[2] - sol.p[2])
    with pytest.raises(UnreachablePostureError):
        posture_to_configuration(v, closer, terrain, (0.0, 0.0), math.radians(90.0))


def test_the_reachable_posture_beats_nominal(urdf):
    from hylos.analysis import evaluate, nominal_on_slope, slope_terrain
    from hylos.posture.slope_map import suboptimal_vector
    from hylos.posture.suboptimal_reach import reachable_posture

    v = get_vehicle(urdf)
    slope, heading = math.radians(15.0), math.radians(90.0)
    terrain = slope_terrain(slope)
    sol = reachable_posture(v, suboptimal_vector(v, 0.0, None), terrain, (0.0, 0.0), heading)
    ev = evaluate(v, sol.q, sol.pose.position, sol.pose.rotation, terrain)
    q, pose, _ = nominal_on_slope(v, slope, heading)
    nominal = evaluate(v, q, pose.position, pose.rotation, terrain)
    assert float(ev.margin) > float(nominal.margin)
    assert np.max(ev.rho) < np.max(nominal.rho)


def test_hylos_keeps_its_nominal_clearance():
    """Where the nominal clearance is reachable nothing changes (Hylos, Section 5's -0.25 m)."""
    from hylos.analysis import slope_terrain
    from hylos.posture.slope_map import suboptimal_vector
    from hylos.posture.suboptimal_reach import reachable_posture

    v = get_vehicle("hylos")
    p = suboptimal_vector(v, 0.0, None)
    sol = reachable_posture(v, p, slope_terrain(math.radians(15.0)), (0.0, 0.0), math.pi / 2)
    assert sol.p[2] == pytest.approx(-0.25, abs=1e-12) and p[2] == pytest.approx(-0.25)


def test_controlled_run_levels_at_the_reachable_clearance(urdf, tmp_path):
    """12 deg side slope: the guard used to refuse the target at every tick ('not
    realisable'); it now follows it at the clearance the legs reach, no worse than rigid."""
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = tmp_path / "kneel4.toml"
    sc.write_text(
        f'name = "kneel4"\nduration = 4.0\n[vehicle]\nname = "{urdf.as_posix()}"\n'
        '[terrain]\ntype = "plane"\nslope_deg = 12.0\n[motion]\nspeed = 0.1\n'
        'heading_deg = 90.0\n[controller]\ntype = "suboptimal"\n[sim]\nengine = "kinematic"\n'
    )
    scenario = load_scenario(sc)
    rigid = run_kinematic(scenario.with_overrides(controller="none"))
    ctrl = run_kinematic(scenario)
    assert ctrl.meta["guarded_ticks"] <= 2
    assert np.min(ctrl["margin"]) >= np.min(rigid["margin"]) - 1e-6
    assert np.max(ctrl["rho"]) <= np.max(rigid["rho"]) + 1e-6
    assert abs(math.degrees(ctrl["roll"][-1])) < 2.0 < abs(math.degrees(rigid["roll"][-1]))


def test_analyze_takes_the_controllers_clearance_where_the_nominal_is_out_of_reach(
    urdf, capsys
) -> None:
    """`analyze --posture suboptimal` refused (exit 3, 'no configuration realises this posture')
    where the controller's guard levels the vehicle at a clearance its legs reach; it now
    analyses that posture, says so on stderr, and its margin is above the rigid posture's."""
    from hylos.cli.main import main

    base = ["analyze", "--robot", str(urdf), "--slope", "14", "--heading", "90", "--json"]
    assert main(base) == 0
    rigid = json.loads(capsys.readouterr().out)
    assert main(base + ["--posture", "suboptimal"]) == 0
    captured = capsys.readouterr()
    levelled = json.loads(captured.out)
    assert "outside the legs' workspace here; clearance adapted to z_g =" in captured.err
    assert abs(levelled["pose"]["roll_deg"]) < 1e-6  # level body (Section 5)
    assert levelled["stability_margin_rad"] > rigid["stability_margin_rad"]
