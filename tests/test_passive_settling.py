"""Passive joints settle in the kinematic engine (issue 11): rocker6 (examples/vehicles) and an
oscillating-axle vehicle written here cross a ramp set at an angle, so the left and right
wheels meet it at different times. Their passive angles move, every wheel stays on the ground,
the logged contact forces hold every passive joint at zero torque (Eq. 9 with tau_passive = 0),
and the kinematic and MuJoCo engines agree on the static loads. Before, the kinematic engine
held passive joints at their nominal values (wheels lifted) and its loads ignored them."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.contact import contact_geometry
from hylos.kinetostatics.statics import GRAVITY, generalized_gravity, joint_torques
from hylos.kinetostatics.velocity import leg_jacobians
from hylos.sim.scenario import ENGINES, load_scenario, run_kinematic

ZOO = Path(__file__).parent.parent / "examples" / "vehicles"
#: [fraction of the weight] kinematic vs MuJoCo normal loads at rest (measured 0.003 on rocker6)
LOAD_AGREEMENT = 0.02
#: [rad] kinematic vs MuJoCo passive angles at rest (measured 0.002 on rocker6)
ANGLE_AGREEMENT = 0.01


def write_axle4(folder: Path) -> Path:
    """A 4-wheeler whose front axle swings about x on a passive hinge (an oscillating axle:
    the "differential" class); rear wheels on the chassis. 14 kg chassis, 1.5 kg axle, 0.7 kg
    wheels (18.3 kg); wheel radius 0.1 m, track 0.5 m, wheelbase 0.6 m; friction 0.8 in the
    file. The sidecar lists the shared axle in both front legs."""

    def wheel(name: str, pos: str) -> str:
        return (
            f'<body name="{name}" pos="{pos}"><inertial pos="0 0 0" mass="0.7" '
            'diaginertia="0.002 0.0035 0.002"/>'
            f'<joint name="{name}" axis="0 1 0" damping="0.001"/>'
            '<geom type="cylinder" size="0.1 0.03" zaxis="0 1 0" contype="1" conaffinity="0"/>'
            "</body>"
        )

    xml = "\n".join(
        [
            '<mujoco model="axle4">',
            '<compiler angle="radian" autolimits="true" inertiafromgeom="false"/>',
            '<default><joint armature="0.01" damping="0.2"/>',
            '<geom condim="3" friction="0.8 0.005 0.0001"/></default>',
            "<worldbody>",
            '<geom name="ground" type="plane" size="0 0 0.05" contype="1" conaffinity="1"/>',
            '<body name="chassis" pos="0 0 0.3"><freejoint name="root"/>',
            '<inertial pos="0 0 0" mass="14" diaginertia="0.2 0.5 0.6"/>',
            '<geom type="box" size="0.35 0.2 0.05" contype="1" conaffinity="0"/>',
            wheel("RL_wheel", "-0.3 0.25 -0.2"),
            wheel("RR_wheel", "-0.3 -0.25 -0.2"),
            '<body name="axle" pos="0.3 0 -0.1">',
            '<inertial pos="0 0 0" mass="1.5" diaginertia="0.03 0.002 0.03"/>',
            '<joint name="front_axle" axis="1 0 0" range="-0.4 0.4"/>',
            wheel("FL_wheel", "0 0.25 -0.1"),
            wheel("FR_wheel", "0 -0.25 -0.1"),
            "</body></body></worldbody></mujoco>",
        ]
    )
    (folder / "axle4.xml").write_text(xml)
    legs = [
        ("FL", '["front_axle", "FL_wheel"]', '["passive", "wheel"]'),
        ("FR", '["front_axle", "FR_wheel"]', '["passive", "wheel"]'),
        ("RL", '["RL_wheel"]', '["wheel"]'),
        ("RR", '["RR_wheel"]', '["wheel"]'),
    ]
    side = ['name = "axle4"', 'platform = "chassis"']
    for name, joints, roles in legs:
        side += ["[[legs]]", f'name = "{name}"', f"joints = {joints}", f"roles = {roles}"]
    (folder / "axle4.hylos.toml").write_text("\n".join(side) + "\n")
    return folder / "axle4.xml"


def scenario(folder: Path, vehicle: Path, speed: float, duration: float, start_x: float) -> Path:
    """A ramp of 14 deg between s = 0.2 and 0.6 m whose profile axis is 25 deg off the
    heading: the wheels of each side meet it at different places."""
    path = folder / f"{vehicle.stem}_ramp_{speed:g}.toml"
    path.write_text(
        f'name = "{vehicle.stem}-ramp"\nduration = {duration}\n'
        f'[vehicle]\nname = "{vehicle.as_posix()}"\n'
        '[terrain]\ntype = "profile"\nbreakpoints = [0.2, 0.6]\nslopes_deg = [0.0, 14.0, 0.0]\n'
        "blend = 0.05\nazimuth_deg = 25.0\n"
        f"[motion]\nspeed = {speed}\nheading_deg = 0.0\nstart = [{start_x}, 0.0]\n"
        '[controller]\ntype = "none"\n[sim]\nengine = "kinematic"\n'
    )
    return path


@pytest.fixture(scope="module")
def vehicles(tmp_path_factory) -> dict[str, Path]:
    folder = tmp_path_factory.mktemp("passive")
    return {"rocker6": ZOO / "rocker6.xml", "axle4": write_axle4(folder), "_dir": folder}


def _passive_torques(vehicle, log, terrain) -> np.ndarray:
    """(S, n_passive) torques of the passive joints from the *logged* forces (Eq. 9) [N m]."""
    out = []
    for i in range(len(log["time"])):
        R = platform_to_world(log["yaw"][i], log["pitch"][i], log["roll"][i])
        chain = vehicle.chain(log["q"][i])
        contact = contact_geometry(log["position"][i], R, chain, vehicle.wheel_radius, terrain)
        tau = joint_torques(
            leg_jacobians(contact, chain),
            log["force"][i],
            generalized_gravity(chain, R),
            vehicle.shared_slots,
        )
        out.append([tau[g[0]] for g in vehicle.passive_groups])
    return np.array(out)


@pytest.mark.parametrize("name", ["rocker6", "axle4"])
def test_passive_joints_settle_and_carry_no_torque(vehicles, name):
    sc = load_scenario(scenario(vehicles["_dir"], vehicles[name], 0.1, 8.0, -0.6))
    vehicle, terrain = sc.build_vehicle(), sc.build_terrain()
    log = run_kinematic(sc)
    q = log["q"]
    angles = np.array([q[:, g[0][0], g[0][1]] for g in vehicle.passive_groups]).T
    assert np.ptp(angles, axis=0).max() > 0.05  # they move (were held at nominal)
    assert np.all(log["in_contact"])  # every wheel on the ground (the ramp lifted some)
    assert np.max(np.abs(log["gap"])) < 2e-3  # within the tyre's contact tolerance
    weight = vehicle.total_mass * GRAVITY
    tau = _passive_torques(vehicle, log, terrain)
    assert np.max(np.abs(tau)) < 1e-6 * weight  # [N m]: zero torque at the passive joints
    for g in vehicle.passive_groups:  # every slot of a shared joint has the same value
        vals = np.array([q[:, leg, slot] for leg, slot in g])
        assert np.ptp(vals, axis=0).max() < 1e-12


@pytest.mark.parametrize("name", ["rocker6", "axle4"])
def test_kinematic_and_mujoco_agree_on_the_static_loads(vehicles, name):
    """At rest with the front wheels on the skewed ramp (speed 0, 3 s of MuJoCo)."""
    sc = load_scenario(scenario(vehicles["_dir"], vehicles[name], 0.0, 3.0, 0.1))
    vehicle = sc.build_vehicle()
    kin = run_kinematic(sc)
    mj = ENGINES["mujoco"](sc.with_overrides(engine="mujoco"))
    weight = vehicle.total_mass * GRAVITY
    f_kin = kin["force"][-1][:, 2]
    f_mj = mj["force"][-20:].mean(axis=0)[:, 2]
    assert np.all(kin["in_contact"][-1]) and np.all(mj["in_contact"][-1])
    assert np.max(np.abs(f_kin - f_mj)) < LOAD_AGREEMENT * weight
    assert abs(f_kin.sum() - f_mj.sum()) < LOAD_AGREEMENT * weight
    for g in vehicle.passive_groups:
        leg, slot = g[0]
        assert kin["q"][-1][leg, slot] == pytest.approx(mj["q"][-1][leg, slot], abs=ANGLE_AGREEMENT)
    moved = [abs(kin["q"][-1][g[0]] - vehicle.q_nominal[g[0]]) for g in vehicle.passive_groups]
    assert max(moved) > math.radians(2.0)  # the ramp did move a passive joint
