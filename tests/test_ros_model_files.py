"""Model files that name meshes: ROS ``package://`` URIs, relative mesh folders, mesh wheels.

A ROS description package keeps its URDF in ``PKG/urdf/`` and its meshes in ``PKG/meshes/``,
named ``package://PKG/meshes/...``; an MJCF names them relative to its ``meshdir``. Both must
load from any working directory, and a wheel whose collision shape is a mesh gets its radius
from the mesh (the largest distance of its vertices from the wheel joint's axis).
"""

from __future__ import annotations

import math
import os
import struct
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hylos.analysis import evaluate, nominal_on_slope
from hylos.errors import ModelFileError
from hylos.model.loader import load_vehicle_file

RADIUS = 0.09
LEGS = [("front_left", 0.3, 0.22), ("front_right", 0.3, -0.22)]
LEGS += [("rear_left", -0.3, 0.22), ("rear_right", -0.3, -0.22)]


def write_cylinder_stl(path: Path, radius: float, length: float, offset: float = 0.0) -> None:
    """A closed 32-sided cylinder about z (binary STL), its axis shifted by ``offset`` in x."""
    n, h = 32, length / 2
    angles = np.linspace(0.0, 2 * np.pi, n, endpoint=False)
    rim = [(offset + radius * np.cos(a), radius * np.sin(a)) for a in angles]
    tris = []
    for i in range(n):
        (x0, y0), (x1, y1) = rim[i], rim[(i + 1) % n]
        tris += [
            ((x0, y0, -h), (x1, y1, -h), (x1, y1, h)),
            ((x0, y0, -h), (x1, y1, h), (x0, y0, h)),
        ]
        tris += [((offset, 0, h), (x0, y0, h), (x1, y1, h))]
        tris += [((offset, 0, -h), (x1, y1, -h), (x0, y0, -h))]
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("wb") as f:
        f.write(b"\0" * 80 + struct.pack("<I", len(tris)))
        for tri in tris:
            f.write(struct.pack("<12fH", 0, 0, 0, *[c for v in tri for c in v], 0))


def urdf_text(wheel_collision: str) -> str:
    """A four-wheel URDF rover (REP-105 base_footprint/base_link, ROS names, hip + knee)."""

    def inertial(m: float) -> str:
        return (
            f'<inertial><mass value="{m}"/><inertia ixx="0.003" iyy="0.003" izz="0.003" '
            'ixy="0" ixz="0" iyz="0"/></inertial>'
        )

    out = [
        '<robot name="meshrover">',
        '<link name="base_footprint"/>',
        f'<link name="base_link">{inertial(15.0)}<collision><geometry><box size="0.7 0.35 0.1"/>'
        "</geometry></collision></link>",
        '<joint name="base_footprint_joint" type="fixed"><parent link="base_footprint"/>'
        '<child link="base_link"/><origin xyz="0 0 0.4"/></joint>',
    ]
    for name, x, y in LEGS:
        side = 1 if y > 0 else -1
        out += [
            f'<link name="{name}_thigh">{inertial(0.8)}</link>',
            f'<joint name="{name}_hip_joint" type="revolute"><parent link="base_link"/>'
            f'<child link="{name}_thigh"/><origin xyz="{x} {y} 0"/><axis xyz="0 1 0"/>'
            '<limit lower="-1.3" upper="1.3" effort="50" velocity="2"/></joint>',
            f'<link name="{name}_shank">{inertial(0.5)}</link>',
            f'<joint name="{name}_knee_joint" type="revolute"><parent link="{name}_thigh"/>'
            f'<child link="{name}_shank"/><origin xyz="0 0 -0.2"/><axis xyz="0 1 0"/>'
            '<limit lower="-2.3" upper="2.3" effort="50" velocity="2"/></joint>',
            f'<link name="{name}_wheel_link">{inertial(0.6)}'
            '<visual><geometry><mesh filename="package://meshrover_description/meshes/'
            'wheel_visual.dae"/></geometry></visual>'
            f'<collision><origin rpy="1.5707963267948966 0 0"/><geometry>{wheel_collision}'
            "</geometry></collision></link>",
            f'<joint name="{name}_wheel_joint" type="continuous"><parent link="{name}_shank"/>'
            f'<child link="{name}_wheel_link"/><origin xyz="0 {side * 0.04} -0.18"/>'
            '<axis xyz="0 1 0"/></joint>',
        ]
    return "\n".join(out + ["</robot>"]) + "\n"


SIDECAR = "[nominal]\n" + "".join(f"{n}_hip_joint = 0.4\n{n}_knee_joint = -0.8\n" for n, *_ in LEGS)


def ros_package(root: Path, wheel_collision: str) -> Path:
    """``root/meshrover_description/{urdf,meshes}`` as a ROS description package; the URDF."""
    pkg = root / "meshrover_description"
    write_cylinder_stl(pkg / "meshes" / "wheel.stl", RADIUS, 0.05)
    urdf = pkg / "urdf" / "meshrover.urdf"
    urdf.parent.mkdir(parents=True)
    urdf.write_text(urdf_text(wheel_collision))
    urdf.with_name("meshrover.hylos.toml").write_text(SIDECAR)
    return urdf


MESH = '<mesh filename="package://meshrover_description/meshes/wheel.stl"/>'
CYLINDER = f'<cylinder radius="{RADIUS}" length="0.05"/>'


def test_package_uri_mesh_wheels_load_like_cylinders(tmp_path: Path) -> None:
    meshed = load_vehicle_file(ros_package(tmp_path / "a", MESH))
    plain = load_vehicle_file(ros_package(tmp_path / "b", CYLINDER))
    # the 32-gon's vertices lie on the circle of radius RADIUS (float32 STL)
    assert np.allclose(meshed.wheel_radius, RADIUS, atol=1e-6)
    results = []
    for v in (meshed, plain):
        q, pose, terrain = nominal_on_slope(v, math.radians(15.0), math.radians(60.0))
        results.append(evaluate(v, q, pose.position, pose.rotation, terrain))
    assert np.allclose(results[0].forces, results[1].forces, atol=1e-4)
    assert results[0].margin == pytest.approx(results[1].margin, abs=1e-6)


def test_package_found_through_ros_package_path(tmp_path: Path, monkeypatch) -> None:
    urdf = ros_package(tmp_path / "ws", MESH)
    elsewhere = tmp_path / "elsewhere" / "meshrover.urdf"
    elsewhere.parent.mkdir()
    elsewhere.write_text(urdf.read_text())
    elsewhere.with_name("meshrover.hylos.toml").write_text(SIDECAR)
    monkeypatch.delenv("ROS_PACKAGE_PATH", raising=False)
    monkeypatch.delenv("AMENT_PREFIX_PATH", raising=False)
    with pytest.raises(ModelFileError, match="ROS package 'meshrover_description' was not found"):
        load_vehicle_file(elsewhere)
    monkeypatch.setenv("ROS_PACKAGE_PATH", str(tmp_path / "ws"))
    vehicle = load_vehicle_file(elsewhere)
    assert np.allclose(vehicle.wheel_radius, RADIUS, atol=1e-6)
    (tmp_path / "ws" / "meshrover_description" / "meshes" / "wheel.stl").unlink()
    with pytest.raises(ModelFileError, match="which has no file 'meshes/wheel.stl'"):
        load_vehicle_file(elsewhere)


def test_saved_model_compiles_from_another_directory(tmp_path: Path, monkeypatch) -> None:
    """The vehicle's XML (what the MuJoCo engine builds on) names the meshes absolutely."""
    for text in (MESH, CYLINDER):
        urdf = ros_package(tmp_path / str(len(text)), text)
        vehicle = load_vehicle_file(urdf)
        monkeypatch.chdir(tmp_path)
        model = mujoco.MjSpec.from_string(vehicle.xml).compile()
        assert model.nmesh == (1 if text is MESH else 0)


def mjcf_with_mesh_wheels(folder: Path, offset: float = 0.0) -> Path:
    write_cylinder_stl(folder / "assets" / "wheel.stl", RADIUS, 0.05, offset)
    legs = []
    for code, x, y in (("FL", 0.3, 0.2), ("FR", 0.3, -0.2), ("RL", -0.3, 0.2), ("RR", -0.3, -0.2)):
        legs.append(
            f'<body name="{code}_leg" pos="{x} {y} 0"><inertial pos="0 0 -0.1" mass="0.8" '
            f'diaginertia="0.003 0.003 0.001"/><joint name="{code}_lift" type="slide" '
            'axis="0 0 1" range="-0.1 0.1"/>'
            f'<body name="{code}_wheel_link" pos="0 0 -0.25"><inertial pos="0 0 0" mass="0.6" '
            f'diaginertia="0.002 0.003 0.002"/><joint name="{code}_wheel" axis="0 1 0"/>'
            '<geom type="mesh" mesh="wheel" euler="1.5707963 0 0"/></body></body>'
        )
    path = folder / "meshcar.xml"
    path.write_text(
        '<mujoco model="meshcar"><compiler angle="radian" meshdir="assets"/>'
        '<asset><mesh name="wheel" file="wheel.stl"/></asset><worldbody>'
        '<body name="platform" pos="0 0 0.5"><freejoint/><inertial pos="0 0 0" mass="12" '
        f'diaginertia="0.2 0.4 0.5"/><geom type="box" size="0.35 0.15 0.05"/>{"".join(legs)}'
        "</body></worldbody></mujoco>"
    )
    return path


def test_mjcf_mesh_folder_and_mesh_wheel_radius(tmp_path: Path, monkeypatch) -> None:
    vehicle = load_vehicle_file(mjcf_with_mesh_wheels(tmp_path))
    assert np.allclose(vehicle.wheel_radius, RADIUS, atol=1e-6)
    monkeypatch.chdir(Path(os.sep))
    assert mujoco.MjSpec.from_string(vehicle.xml).compile().nmesh == 1


def test_a_mesh_off_the_wheel_axis_is_refused(tmp_path: Path) -> None:
    with pytest.raises(ModelFileError, match="not a wheel centred on the wheel joint's axis"):
        load_vehicle_file(mjcf_with_mesh_wheels(tmp_path, offset=0.03))


def gazebo_tags(mu1: str, mu2: str, links: list[str]) -> str:
    return "".join(
        f'<gazebo reference="{link}"><mu1>{mu1}</mu1><mu2>{mu2}</mu2><kp>1e6</kp></gazebo>'
        for link in links
    )


WHEEL_LINKS = [f"{name}_wheel_link" for name, *_ in LEGS]


def test_urdf_friction_from_gazebo_mu(tmp_path: Path) -> None:
    """A URDF's friction is Gazebo's <mu1>/<mu2> of the wheel links (the smallest), stated as
    the model file's; without them the documented default 0.8; a sidecar value wins."""
    urdf = ros_package(tmp_path, CYLINDER)
    plain = urdf.read_text()
    assert load_vehicle_file(urdf).friction_source == "default"
    tags = gazebo_tags("1.1", "1.05", WHEEL_LINKS[:3]) + gazebo_tags("1.2", "1.2", WHEEL_LINKS[3:])
    tags += '<gazebo reference="base_link"><mu1>0.1</mu1></gazebo>'  # not a wheel: ignored
    urdf.write_text(plain.replace("</robot>", tags + "</robot>"))
    vehicle = load_vehicle_file(urdf)
    assert vehicle.friction == pytest.approx(1.05)
    assert vehicle.friction_source.startswith("model file")
    sidecar = urdf.with_name("meshrover.hylos.toml")
    sidecar.write_text("friction = 0.7\n" + SIDECAR)
    assert load_vehicle_file(urdf).friction == pytest.approx(0.7)
    sidecar.write_text(SIDECAR)
    urdf.write_text(plain.replace("</robot>", gazebo_tags("-1", "1", WHEEL_LINKS) + "</robot>"))
    with pytest.raises(ModelFileError, match="mu1.*finite number >= 0"):
        load_vehicle_file(urdf)


XACRO = "http://www.ros.org/wiki/xacro"


@pytest.mark.parametrize(
    "edit",
    [
        lambda t: t.replace(
            '<robot name="meshrover">',
            f'<robot name="meshrover" xmlns:xacro="{XACRO}">'
            '<xacro:property name="r" value="0.09"/>',
        ),
        lambda t: t.replace('radius="0.09"', 'radius="${wheel_radius}"'),
    ],
    ids=["xacro-element", "xacro-expression"],
)
def test_unexpanded_xacro_is_refused_with_the_command_to_expand_it(tmp_path: Path, edit) -> None:
    """A URDF that still holds xacro would load without the parts its macros make."""
    urdf = ros_package(tmp_path, CYLINDER)
    urdf.write_text(edit(urdf.read_text()))
    with pytest.raises(ModelFileError, match="unexpanded xacro.*xacro meshrover.urdf >"):
        load_vehicle_file(urdf)


def test_a_xacro_file_given_as_robot_says_to_expand_it(tmp_path: Path) -> None:
    from hylos.errors import UnknownRobotError
    from hylos.model.registry import get_vehicle

    path = tmp_path / "rover.urdf.xacro"
    path.write_text(urdf_text(CYLINDER))
    with pytest.raises(UnknownRobotError, match="xacro file: expand it.*rover.urdf"):
        get_vehicle(path)


def test_expanded_xacro_output_loads(tmp_path: Path) -> None:
    """xacro's output keeps the namespace declaration on <robot>: that alone is fine."""
    urdf = ros_package(tmp_path, CYLINDER)
    urdf.write_text(
        urdf.read_text().replace(
            '<robot name="meshrover">', f'<robot name="meshrover" xmlns:xacro="{XACRO}">'
        )
    )
    assert load_vehicle_file(urdf).n_legs == 4
