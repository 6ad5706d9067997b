"""Loading vehicles from files, the registry, the quadruped and the mobility index."""

from __future__ import annotations

import math
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hylos.errors import InvalidParameterError, ModelFileError, UnknownRobotError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.loader import load_vehicle_file, sidecar_path
from hylos.model.mobility import kutzbach_gruebler, mobility_index
from hylos.model.mujoco_vehicle import MujocoVehicle
from hylos.model.registry import builtin_robot_names, get_vehicle, vehicle_mjcf
from hylos.model.vehicle import INERT, POSTURE, WHEEL

QUADRUPED = resources.files("hylos.model.data").joinpath("quadruped.xml")

GEOMETRY = ("wheel_center", "wheel_axis", "wheel_rotation", "joint_axis", "joint_anchor")
GEOMETRY += ("subtree_com", "subtree_mass", "com")


def small_mjcf(legs: dict[str, list[str]], platform: str = "platform") -> str:
    """A tiny vehicle: per leg a chain of y-hinges (0.1 m apart) ending in a wheel body."""
    out = []
    for k, (leg, joints) in enumerate(legs.items()):
        x, y = (0.2 if k < 2 else -0.2), (0.15 if k % 2 == 0 else -0.15)
        opening, closing = f'<body name="{leg}_base" pos="{x} {y} 0">', "</body>"
        for n, joint in enumerate(joints):
            name = f"{leg}_b{n}" if not joint.endswith("_wheel") else f"{leg}_wheelbody"
            opening += (
                f'<body name="{name}" pos="0 0 -0.1"><joint name="{joint}" axis="0 1 0" '
                'range="-1 1"/><geom type="cylinder" size="0.05 0.01" zaxis="0 1 0" mass="0.1"/>'
            )
            closing += "</body>"
        out.append(opening + closing)
    return (
        '<mujoco model="small"><compiler angle="radian"/><worldbody>'
        f'<body name="{platform}"><freejoint/>'
        '<geom type="box" size="0.2 0.15 0.05" mass="5"/>'
        + "".join(out)
        + "</body></worldbody></mujoco>"
    )


FOUR_LEGS = {leg: [f"{leg}_hip", f"{leg}_wheel"] for leg in ("FL", "FR", "RL", "RR")}


def write(path: Path, text: str) -> Path:
    path.write_text(text)
    return path


# --- registry ---------------------------------------------------------------------------------
def test_builtin_names() -> None:
    assert builtin_robot_names() == ["hylos", "quadruped"]


def test_get_vehicle_backends() -> None:
    assert isinstance(get_vehicle("hylos"), HylosClosedForm)
    assert isinstance(get_vehicle("Hylos", backend="mujoco"), MujocoVehicle)
    assert get_vehicle("quadruped").backend == "mujoco"
    with pytest.raises(InvalidParameterError, match="closed-form, mujoco"):
        get_vehicle("hylos", backend="pybullet")


def test_unknown_robot_lists_builtins_and_mentions_files() -> None:
    with pytest.raises(UnknownRobotError) as info:
        get_vehicle("hylos2")
    message = str(info.value)
    assert "'hylos2'" in message and "hylos, quadruped" in message
    assert "MJCF (.xml), URDF (.urdf)" in message and ".toml" in message
    with pytest.raises(UnknownRobotError, match="built-in robots are"):
        vehicle_mjcf("no/such/file.xml")


def test_vehicle_mjcf_compiles_back() -> None:
    for name in builtin_robot_names():
        model = mujoco.MjModel.from_xml_string(vehicle_mjcf(name))
        assert model.nu == 16


def test_exported_hylos_round_trips_through_a_file(tmp_path: Path) -> None:
    """hylos MJCF -> file -> naming rules + keyframe: the same geometry as the closed form."""
    path = write(tmp_path / "hylos_export.xml", vehicle_mjcf("hylos"))
    loaded = get_vehicle(str(path))
    closed = get_vehicle("hylos")
    assert isinstance(loaded, MujocoVehicle)
    assert loaded.leg_names == closed.leg_names and loaded.joint_names == closed.joint_names
    assert np.array_equal(loaded.joint_roles, closed.joint_roles)
    assert np.allclose(loaded.q_nominal, closed.q_nominal)
    assert np.allclose(loaded.wheel_radius, closed.wheel_radius)
    assert loaded.support_cycle == closed.support_cycle
    assert loaded.friction == pytest.approx(closed.friction)
    rng = np.random.default_rng(1)
    lo = np.where(np.isfinite(closed.q_lower), closed.q_lower, -5)
    hi = np.where(np.isfinite(closed.q_upper), closed.q_upper, 5)
    q = rng.uniform(lo, hi, size=(50, 4, 4))
    a, b = loaded.chain(q), closed.chain(q)
    for field in GEOMETRY:
        assert np.allclose(getattr(a, field), getattr(b, field), atol=1e-9), field
    # and the text exported from the loaded vehicle is the file itself
    assert vehicle_mjcf(path) == path.read_text()


def test_toml_path_gives_hylos_with_those_parameters(tmp_path: Path) -> None:
    path = write(tmp_path / "long.toml", 'name = "long-hylos"\n[geometry]\nl_1 = 0.25\n')
    closed = get_vehicle(str(path))
    mj = get_vehicle(str(path), backend="mujoco")
    assert isinstance(closed, HylosClosedForm) and closed.params.l_1 == 0.25
    assert closed.name == mj.name == "long-hylos"
    g_c, g_m = closed.chain(closed.q_nominal), mj.chain(closed.q_nominal)
    assert g_c.wheel_center[0, 0] == pytest.approx(0.35)
    assert np.allclose(g_c.wheel_center, g_m.wheel_center, atol=1e-12)
    assert "0.25" in vehicle_mjcf(path)


# --- quadruped ---------------------------------------------------------------------------------
def test_quadruped_loads_with_a_valid_stance() -> None:
    quad = get_vehicle("quadruped")
    assert quad.n_legs == 4 and quad.leg_names == ("FL", "FR", "RL", "RR")
    assert quad.joint_names[0] == ("FL_abduct", "FL_flex", "FL_knee", "FL_wheel")
    assert np.all(quad.joint_roles == np.array([POSTURE, POSTURE, POSTURE, WHEEL]))
    assert quad.total_mass == pytest.approx(20.0)
    assert np.allclose(quad.wheel_radius, 0.06)
    assert quad.friction == pytest.approx(0.9)
    geo = quad.chain(quad.q_nominal)
    hips = np.array([quad.model.body(f"{leg}_hip").pos for leg in quad.leg_names])
    # wheels straight below the hips (fore-aft) and well below the platform (bottom at -0.05 m)
    assert np.allclose(geo.wheel_center[:, 0], hips[:, 0], atol=1e-9)
    assert np.all(geo.wheel_center[:, 2] < -0.3)
    assert np.all(geo.wheel_center[:, 2] - quad.wheel_radius < -0.05 - 0.2)
    # the wheels are outboard of the hips, left wheels left, right wheels right
    assert np.all(np.sign(geo.wheel_center[:, 1]) == np.sign(hips[:, 1]))
    # the COM projects inside the support rectangle
    assert np.all(np.abs(geo.com[:2]) < np.abs(geo.wheel_center[0, :2]))
    # nominal posture well inside the joint limits (at least 0.4 rad from each limit)
    posture = quad.joint_roles == POSTURE
    margin = np.minimum(quad.q_nominal - quad.q_lower, quad.q_upper - quad.q_nominal)
    assert np.all(margin[posture] >= 0.4)
    assert quad.support_cycle == (0, 2, 3, 1)  # FL -> RL -> RR -> FR, counter-clockwise


def test_quadruped_mobility_index() -> None:
    """Hand count: 4 legs x (abduction, flexion, knee, wheel) = 16 hinges, 4 contacts.

    b = platform + 16 link bodies + ground = 18; j = 16 hinges + 4 contacts = 20;
    sum f = 16 x 1 + 4 x 3 = 28; m = 28 - 6 (20 - 18 + 1) = 10 (same count as Hylos, whose
    steering hinge plays the role of the quadruped's abduction hinge in the count).
    """
    result = mobility_index(get_vehicle("quadruped"))
    assert (result.m, result.b, result.j, result.sum_f) == (10, 18, 20, 28)


def test_hylos_mobility_is_10() -> None:
    for backend in ("closed-form", "mujoco"):
        result = mobility_index(get_vehicle("hylos", backend=backend))
        assert (result.m, result.b, result.j, result.sum_f) == (10, 18, 20, 28)
    assert kutzbach_gruebler(28, 20, 18) == 10


def test_mobility_ignores_inert_slots(tmp_path: Path) -> None:
    legs = dict(FOUR_LEGS)
    legs["FL"] = ["FL_hip", "FL_knee", "FL_wheel"]  # 3 joints: the others get an inert slot
    vehicle = load_vehicle_file(write(tmp_path / "v.xml", small_mjcf(legs)))
    assert vehicle.n_joints == 3
    assert np.sum(vehicle.joint_roles == INERT) == 3
    # b = 1 + 9 + 1 = 11, j = 9 + 4 = 13, sum f = 9 + 12 = 21, m = 21 - 6 * 3 = 3
    assert mobility_index(vehicle).m == 3


# --- sidecar and naming rules -----------------------------------------------------------------
def test_naming_rules_and_inert_padding(tmp_path: Path) -> None:
    legs = dict(FOUR_LEGS)
    legs["RR"] = ["RR_hip", "RR_knee", "RR_steer", "RR_wheel"]
    vehicle = load_vehicle_file(write(tmp_path / "v.xml", small_mjcf(legs)))
    assert vehicle.n_joints == 4
    assert list(vehicle.joint_roles[3]) == ["posture", "posture", "steering", "wheel"]
    assert list(vehicle.joint_roles[0]) == ["posture", "wheel", INERT, INERT]
    geo = vehicle.chain(vehicle.q_nominal)
    assert np.all(geo.joint_axis[0, 2:] == 0.0) and np.all(geo.subtree_mass[0, 2:] == 0.0)
    assert np.allclose(geo.joint_anchor[0, 2], geo.wheel_center[0])
    assert vehicle.q_lower[0, 2] == vehicle.q_upper[0, 2] == 0.0
    assert np.isinf(vehicle.qdot_max).all()
    # no friction in the file: the documented default 0.8, not MuJoCo's built-in 1.0 (issue 11)
    assert vehicle.name == "small" and vehicle.friction == pytest.approx(0.8)
    assert vehicle.friction_source == "default"


def test_sidecar_overrides(tmp_path: Path) -> None:
    model = write(tmp_path / "rover.xml", small_mjcf(FOUR_LEGS, platform="chassis"))
    legs = "".join(
        f"""
[[legs]]
name = "{leg}"
joints = ["{leg}_hip", "{leg}_wheel"]
roles = ["posture", "wheel"]
wheel_radius = 0.055
nominal = [0.2, 0.0]
speed_limits = [0.7, inf]
"""
        for leg in ("FL", "FR", "RL", "RR")
    )
    sidecar = sidecar_path(model)
    assert sidecar.name == "rover.hylos.toml"
    write(sidecar, f'name = "rover"\nplatform = "chassis"\nfriction = 0.6\n{legs}')
    vehicle = load_vehicle_file(model)
    assert vehicle.name == "rover" and vehicle.friction == 0.6
    assert np.allclose(vehicle.wheel_radius, 0.055)
    assert np.allclose(vehicle.q_nominal[:, 0], 0.2)
    assert np.allclose(vehicle.qdot_max[:, 0], 0.7) and np.isinf(vehicle.qdot_max[:, 1]).all()


def test_urdf_gets_a_free_joint_and_velocity_limits(tmp_path: Path) -> None:
    links, joints = ['<link name="base"><inertial><mass value="5"/>'], []
    links[0] += '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial>'
    links[0] += '<collision><geometry><box size="0.4 0.3 0.1"/></geometry></collision></link>'
    inertia = '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/>'
    for k, leg in enumerate(("FL", "FR", "RL", "RR")):
        x, y = (0.2 if k < 2 else -0.2), (0.15 if k % 2 == 0 else -0.15)
        links.append(f'<link name="{leg}_leg"><inertial><mass value="0.3"/>{inertia}</inertial>')
        links[-1] += "</link>"
        links.append(
            f'<link name="{leg}_tyre"><inertial><mass value="0.2"/>{inertia}</inertial>'
            '<collision><origin rpy="1.5707963267948966 0 0"/><geometry>'
            '<cylinder radius="0.07" length="0.04"/></geometry></collision></link>'
        )
        joints.append(
            f'<joint name="{leg}_hip" type="revolute"><parent link="base"/>'
            f'<child link="{leg}_leg"/><origin xyz="{x} {y} 0"/><axis xyz="0 1 0"/>'
            '<limit lower="-0.8" upper="0.8" effort="20" velocity="1.5"/></joint>'
            f'<joint name="{leg}_wheel" type="continuous"><parent link="{leg}_leg"/>'
            f'<child link="{leg}_tyre"/><origin xyz="0 0 -0.25"/><axis xyz="0 1 0"/></joint>'
        )
    links.append(f'<link name="camera"><inertial><mass value="0.1"/>{inertia}</inertial></link>')
    joints.append(
        '<joint name="cam_mount" type="fixed"><parent link="base"/><child link="camera"/>'
        '<origin xyz="0.2 0 0.1"/></joint>'
    )
    path = write(tmp_path / "cart.urdf", f'<robot name="cart">{"".join(links + joints)}</robot>')
    vehicle = get_vehicle(str(path))
    assert vehicle.name == "cart" and vehicle.spec.platform == "base"
    assert vehicle.free_qpos_adr == 0
    assert vehicle.model.body("camera").id > 0  # fusestatic off: fixed-joint bodies are kept
    assert np.allclose(vehicle.wheel_radius, 0.07)
    assert np.allclose(vehicle.qdot_max[:, 0], 1.5) and np.isinf(vehicle.qdot_max[:, 1]).all()
    assert np.allclose(vehicle.q_upper[:, 0], 0.8)
    geo = vehicle.chain(vehicle.q_nominal)
    assert np.allclose(geo.wheel_center[:, 2], -0.25)
    assert geo.mass == pytest.approx(5 + 4 * 0.5 + 0.1)
    mujoco.MjModel.from_xml_string(vehicle_mjcf(path))  # exported MJCF compiles


# --- bad files ----------------------------------------------------------------------------------
def test_missing_file(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="does not exist"):
        load_vehicle_file(tmp_path / "nothing.xml")


def test_malformed_xml(tmp_path: Path) -> None:
    path = write(tmp_path / "bad.xml", "<mujoco><worldbody><body name='a'></worldbody></mujoco>")
    with pytest.raises(ModelFileError, match="malformed XML"):
        load_vehicle_file(path)
    urdf = write(tmp_path / "bad.urdf", "<robot name='x'><link name='a'>")
    with pytest.raises(ModelFileError, match="malformed XML"):
        load_vehicle_file(urdf)


def test_not_a_mujoco_model(tmp_path: Path) -> None:
    path = write(tmp_path / "html.xml", "<html><body/></html>")
    with pytest.raises(ModelFileError, match="not a valid MJCF model"):
        load_vehicle_file(path)


def test_unknown_extension(tmp_path: Path) -> None:
    path = write(tmp_path / "robot.sdf", "<sdf/>")
    with pytest.raises(ModelFileError, match="expected .xml"):
        load_vehicle_file(path)


def test_leg_without_wheel_joint(tmp_path: Path) -> None:
    legs = dict(FOUR_LEGS)
    legs["RL"] = ["RL_hip", "RL_knee"]
    path = write(tmp_path / "nowheel.xml", small_mjcf(legs))
    with pytest.raises(ModelFileError, match="leg RL has no wheel joint.*RL_hip, RL_knee"):
        load_vehicle_file(path)


def test_leg_without_posture_joint_is_accepted(tmp_path: Path) -> None:
    # issue 11: a wheel straight on the platform (skid-steer, rigid rover) is a valid leg
    legs = dict(FOUR_LEGS)
    legs["FR"] = ["FR_wheel"]
    path = write(tmp_path / "noposture.xml", small_mjcf(legs))
    vehicle = load_vehicle_file(path)
    fr = vehicle.leg_names.index("FR")
    assert vehicle.joint_roles[fr, 0] == WHEEL and set(vehicle.joint_roles[fr, 1:]) == {INERT}
    assert int(np.sum(vehicle.joint_roles[fr] == POSTURE)) == 0


def test_joint_breaking_the_naming_rule(tmp_path: Path) -> None:
    legs = dict(FOUR_LEGS)
    legs["FL"] = ["hip", "FL_wheel"]
    path = write(tmp_path / "names.xml", small_mjcf(legs))
    with pytest.raises(ModelFileError, match="'hip' .*naming rule"):
        load_vehicle_file(path)


def test_unknown_platform_in_sidecar(tmp_path: Path) -> None:
    model = write(tmp_path / "v.xml", small_mjcf(FOUR_LEGS))
    write(tmp_path / "v.hylos.toml", 'platform = "chassis"\n')
    with pytest.raises(ModelFileError, match="platform body 'chassis' not found; bodies are: .*"):
        load_vehicle_file(model)


def test_sidecar_unknown_joint_key_and_radius(tmp_path: Path) -> None:
    model = write(tmp_path / "v.xml", small_mjcf(FOUR_LEGS))
    side = tmp_path / "side.toml"
    write(
        side, '[[legs]]\nname = "FL"\njoints = ["FL_hip", "FL_whee"]\nroles = ["posture", "wheel"]'
    )
    with pytest.raises(ModelFileError, match="joint 'FL_whee' \\(leg FL\\) not found; joints are"):
        load_vehicle_file(model, sidecar=side)
    write(side, 'platfrom = "platform"\n')
    with pytest.raises(ModelFileError, match="unknown key.*platfrom.*allowed keys"):
        load_vehicle_file(model, sidecar=side)
    legs = "".join(
        f'[[legs]]\nname = "{leg}"\njoints = ["{leg}_hip", "{leg}_wheel"]\nwheel_radius = 0.0\n'
        for leg in ("FL", "FR", "RL", "RR")
    )
    write(side, legs)
    with pytest.raises(ModelFileError, match="wheel_radius = 0.0; must be > 0"):
        load_vehicle_file(model, sidecar=side)
    with pytest.raises(ModelFileError, match="sidecar file .* does not exist"):
        load_vehicle_file(model, sidecar=tmp_path / "missing.toml")


def test_wheel_without_radius_geom(tmp_path: Path) -> None:
    xml = small_mjcf(FOUR_LEGS).replace(
        'type="cylinder" size="0.05 0.01" zaxis="0 1 0"', 'type="box" size="0.05 0.01 0.05"'
    )
    path = write(tmp_path / "boxwheel.xml", xml)
    with pytest.raises(ModelFileError, match="no cylinder, sphere or mesh geom"):
        load_vehicle_file(path)


def test_nominal_outside_limits(tmp_path: Path) -> None:
    xml = small_mjcf(FOUR_LEGS).replace(
        "</worldbody>",
        "</worldbody><keyframe>"
        "<key name='nominal' qpos='0 0 0 1 0 0 0 2 0 0 0 0 0 0 0'/></keyframe>",
    )
    path = write(tmp_path / "outside.xml", xml)
    with pytest.raises(ModelFileError, match="FL_hip.*keyframe 'nominal'.*outside its range"):
        load_vehicle_file(path)


def test_quadruped_file_is_packaged() -> None:
    with resources.as_file(QUADRUPED) as path:
        assert path.suffix == ".xml" and load_vehicle_file(path).n_legs == 4
    assert math.isclose(get_vehicle("quadruped").q_nominal[0, 1], 0.6)


# --- conventions (issue 11) and file reliability (issue 12) -----------------------------------
def ros_urdf(joint_names: dict[str, tuple[str, str]], footprint: bool = True) -> str:
    """A 4-wheel URDF: base_footprint -> base_link, per leg (hip name, wheel name)."""
    inertia = '<inertia ixx="1e-3" iyy="1e-3" izz="1e-3" ixy="0" ixz="0" iyz="0"/>'
    links = [
        '<link name="base_link"><inertial><mass value="5"/>'
        '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>'
    ]
    joints = []
    if footprint:
        links.append('<link name="base_footprint"/>')
        joints.append(
            '<joint name="base_footprint_joint" type="fixed"><parent link="base_footprint"/>'
            '<child link="base_link"/><origin xyz="0 0 0.3"/></joint>'
        )
    for k, (leg, (hip, wheel)) in enumerate(joint_names.items()):
        x, y = (0.2 if k < 2 else -0.2), (0.15 if k % 2 == 0 else -0.15)
        links.append(
            f'<link name="{leg}_leg"><inertial><mass value="0.3"/>{inertia}</inertial></link>'
        )
        links.append(
            f'<link name="{leg}_tyre"><inertial><mass value="0.2"/>{inertia}</inertial>'
            '<collision><origin rpy="1.5707963267948966 0 0"/><geometry>'
            '<cylinder radius="0.07" length="0.04"/></geometry></collision></link>'
        )
        joints.append(
            f'<joint name="{hip}" type="revolute"><parent link="base_link"/>'
            f'<child link="{leg}_leg"/><origin xyz="{x} {y} 0"/><axis xyz="0 1 0"/>'
            '<limit lower="-0.8" upper="0.8" effort="20" velocity="1.5"/></joint>'
            f'<joint name="{wheel}" type="continuous"><parent link="{leg}_leg"/>'
            f'<child link="{leg}_tyre"/><origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/></joint>'
        )
    return f'<robot name="ros">{"".join(links + joints)}</robot>'


ROS_NAMES = {
    "a": ("front_left_hip_joint", "front_left_wheel_joint"),
    "b": ("right_front_hip_joint", "right_front_wheel_joint"),
    "c": ("rl_hip_joint", "rl_wheel_joint"),
    "d": ("rear_right_hip", "rear_right_wheel"),
}


def test_ros_names_and_rep105_frames_without_sidecar(tmp_path: Path) -> None:
    v = load_vehicle_file(write(tmp_path / "ros.urdf", ros_urdf(ROS_NAMES)))
    assert v.leg_names == ("FL", "FR", "RL", "RR")
    assert v.platform_body_name == "base_link"  # REP-105, not the top-level base_footprint
    assert [list(r[:2]) for r in v.joint_roles] == [[POSTURE, WHEEL]] * 4
    assert v.total_mass == pytest.approx(5 + 4 * 0.5)
    assert (v.friction, v.friction_source) == (0.8, "default")  # URDF has none: not MuJoCo's 1.0
    assert not v.has_actuators


def test_naming_error_names_the_sidecar_with_an_example(tmp_path: Path) -> None:
    names = dict(ROS_NAMES)
    names["a"] = ("hip_one", "spin_one")
    path = write(tmp_path / "odd.urdf", ros_urdf(names))
    with pytest.raises(ModelFileError) as err:
        load_vehicle_file(path)
    msg = str(err.value)
    assert "odd.hylos.toml" in msg and "[[legs]]" in msg and "roles" in msg and "\n" not in msg


def test_mass_outside_the_platform_is_refused(tmp_path: Path) -> None:
    text = ros_urdf(ROS_NAMES).replace(
        '<link name="base_footprint"/>',
        '<link name="base_footprint"><inertial><mass value="2"/>'
        '<inertia ixx="0.1" iyy="0.1" izz="0.1" ixy="0" ixz="0" iyz="0"/></inertial></link>',
    )
    with pytest.raises(ModelFileError, match="base_footprint .*outside the platform"):
        load_vehicle_file(write(tmp_path / "heavy.urdf", text))


def test_friction_sources(tmp_path: Path) -> None:
    base = small_mjcf(FOUR_LEGS)
    assert load_vehicle_file(write(tmp_path / "a.xml", base)).friction_source == "default"
    given = base.replace('<compiler angle="radian"/>', '<compiler angle="radian"/><default>'
                         '<geom friction="0.6 0.005 0.0001"/></default>')  # fmt: skip
    v = load_vehicle_file(write(tmp_path / "b.xml", given))
    assert (v.friction, v.friction_source) == (pytest.approx(0.6), "model file")
    write(tmp_path / "b.hylos.toml", "friction = 0.5\n")
    v = load_vehicle_file(tmp_path / "b.xml")
    assert (v.friction, v.friction_source) == (0.5, "sidecar")


@pytest.mark.parametrize(
    "old,new,element",
    [
        ('<body name="FL_base" pos="0.2 0.15 0">', '<body name="FL_base" pos="nan 0.15 0">',
         "<body name='FL_base'> has pos='nan 0.15 0'"),
        ('size="0.2 0.15 0.05" mass="5"', 'size="0.2 0.15 0.05" mass="nan"',
         "<geom> of <body name='platform'> has mass='nan'"),
        ('<joint name="FL_hip" axis="0 1 0" range="-1 1"/>',
         '<joint name="FL_hip" axis="0 1 0" range="-1 inf"/>',
         "<joint name='FL_hip'> has range='-1 inf'"),
    ],
)  # fmt: skip
def test_non_finite_numbers_in_mjcf_are_one_line_errors(tmp_path, old, new, element) -> None:
    text = small_mjcf(FOUR_LEGS)
    assert old in text
    path = write(tmp_path / "nan.xml", text.replace(old, new, 1))
    with pytest.raises(ModelFileError) as err:
        load_vehicle_file(path)
    msg = str(err.value)
    assert "nan.xml" in msg and "\n" not in msg
    assert element in msg


@pytest.mark.parametrize("attr", ['xyz="nan 0.15 0"', 'xyz="0.2 inf 0"'])
def test_non_finite_urdf_origin(tmp_path: Path, attr: str) -> None:
    text = ros_urdf(ROS_NAMES).replace('xyz="0.2 0.15 0"', attr, 1)
    with pytest.raises(ModelFileError) as err:
        load_vehicle_file(write(tmp_path / "nan.urdf", text))
    assert "nan.urdf" in str(err.value) and "\n" not in str(err.value)


@pytest.mark.parametrize("value", ["nan", "-1", "fast"])
def test_bad_urdf_velocity_limit(tmp_path: Path, value: str) -> None:
    text = ros_urdf(ROS_NAMES).replace('velocity="1.5"', f'velocity="{value}"', 1)
    pattern = f"front_left_hip_joint'>?( has <limit|>? has) velocity='{value}'"
    with pytest.raises(ModelFileError, match=pattern):
        load_vehicle_file(write(tmp_path / "v.urdf", text))


def test_non_utf8_files(tmp_path: Path) -> None:
    good = small_mjcf(FOUR_LEGS)
    bad = tmp_path / "latin.xml"
    bad.write_bytes(good.replace('model="small"', 'model="sm\xe4ll"').encode("latin-1"))
    with pytest.raises(ModelFileError, match="latin.xml: not UTF-8"):
        load_vehicle_file(bad)
    model = write(tmp_path / "ok.xml", good)
    (tmp_path / "ok.hylos.toml").write_bytes(b'name = "r\xe4d"\n')
    with pytest.raises(ModelFileError, match="ok.hylos.toml: not UTF-8"):
        load_vehicle_file(model)


def test_equality_constraints_are_refused(tmp_path: Path) -> None:
    text = small_mjcf(FOUR_LEGS).replace(
        "</worldbody>", '</worldbody><equality><joint joint1="FL_hip" joint2="FR_hip"/></equality>'
    )
    with pytest.raises(ModelFileError, match="equality constraint.*'FL_hip' and 'FR_hip'"):
        load_vehicle_file(write(tmp_path / "loop.xml", text))


def test_shared_joints_must_be_passive(tmp_path: Path) -> None:
    path = write(tmp_path / "s.xml", small_mjcf(FOUR_LEGS))
    legs = "".join(
        f'[[legs]]\nname = "{leg}"\njoints = ["FL_hip", "{leg}_wheel"]\n' for leg in ("FL", "FR")
    )
    write(tmp_path / "s.hylos.toml", legs)
    with pytest.raises(ModelFileError, match="only passive joints"):
        load_vehicle_file(path)


@pytest.mark.parametrize(
    "extra, match",
    [
        ("speed_limits = []", "speed_limits has 0 entries for 2 joints"),
        ("nominal = [0.1]", "nominal has 1 entries for 2 joints"),
        ('roles = ["posture", "wheel", "wheel"]', "roles has 3 entries for 2 joints"),
    ],
)
def test_sidecar_lists_of_the_wrong_length_are_named(tmp_path: Path, extra, match) -> None:
    # speed_limits = [] used to raise a bare IndexError (found by the fuzz suite)
    model = write(tmp_path / "v.xml", small_mjcf(FOUR_LEGS))
    legs = "".join(
        f'[[legs]]\nname = "{leg}"\njoints = ["{leg}_hip", "{leg}_wheel"]\n{extra}\n'
        for leg in ("FL", "FR", "RL", "RR")
    )
    side = write(tmp_path / "side.toml", legs)
    with pytest.raises(ModelFileError, match=match):
        load_vehicle_file(model, sidecar=side)
    write(side, '[[legs]]\nname = "FL"\njoints = []\n')
    with pytest.raises(ModelFileError, match="joints is empty"):
        load_vehicle_file(model, sidecar=side)
