"""Conventions of model files written for other tools: a MuJoCo Menagerie-style ``home``
keyframe is the nominal posture, and a file's own floor is replaced by the scenario's terrain.

The vehicle is the built-in quadruped's MJCF, edited as a user's file would differ (a ``home``
keyframe instead of ``nominal``; the ground plane named ``floor``).
"""

from __future__ import annotations

import json
from importlib import resources
from pathlib import Path

import numpy as np
import pytest

from hylos.cli.main import main
from hylos.errors import ModelFileError
from hylos.model.registry import get_vehicle


def _quadruped_text() -> str:
    text = resources.files("hylos.model.data").joinpath("quadruped.xml").read_text()
    return text.replace('<mujoco model="quadruped">', '<mujoco model="user_quadruped">')


def _write(tmp_path: Path, text: str, name: str = "user_quadruped.xml") -> Path:
    path = tmp_path / name
    path.write_text(text)
    return path


def test_a_home_keyframe_is_the_nominal_posture(tmp_path, capsys):
    reference = get_vehicle("quadruped", backend="mujoco")
    text = _quadruped_text().replace('<key name="nominal"', '<key name="home"')
    vehicle = get_vehicle(str(_write(tmp_path, text)), backend="mujoco")
    np.testing.assert_allclose(vehicle.q_nominal, reference.q_nominal, atol=1e-12)
    assert np.any(np.abs(vehicle.q_nominal) > 0.1)  # not the zero pose
    assert vehicle.nominal_source == "keyframe 'home'"
    code = main(["analyze", "--robot", str(tmp_path / "user_quadruped.xml"), "--slope", "10"])
    assert code == 0
    assert "nominal posture from keyframe 'home'" in capsys.readouterr().out


def test_a_nominal_keyframe_wins_over_home(tmp_path):
    text = _quadruped_text()
    home = '  <key name="home" qpos="0 0 0.5 1 0 0 0' + " 0" * 16 + '"/>\n  </keyframe>'
    text = text.replace("</keyframe>", home)
    vehicle = get_vehicle(str(_write(tmp_path, text)), backend="mujoco")
    reference = get_vehicle("quadruped", backend="mujoco")
    np.testing.assert_allclose(vehicle.q_nominal, reference.q_nominal, atol=1e-12)
    assert vehicle.nominal_source == "keyframe 'nominal'"


def test_without_keyframe_the_zero_pose_is_said(tmp_path):
    """The quadruped's knees cannot be straight: its zero pose is refused, naming the fix."""
    text = _quadruped_text()
    start, end = text.index("<keyframe>"), text.index("</keyframe>") + len("</keyframe>")
    with pytest.raises(ModelFileError, match=r"zero pose \(qpos0\).*'home'"):
        get_vehicle(str(_write(tmp_path, text[:start] + text[end:])), backend="mujoco")


@pytest.mark.parametrize("slope_deg", [15.0])
def test_a_files_own_floor_is_replaced_by_the_terrain(tmp_path, capsys, slope_deg):
    """A flat ``floor`` left in the file would cut through a sloped terrain: the vehicle would
    start inside it (before the fix it tipped over at t = 0)."""
    text = _quadruped_text().replace('<geom name="ground"', '<geom name="floor"')
    robot = _write(tmp_path, text)
    scenario = tmp_path / "floor.toml"
    scenario.write_text(
        f"""name = "floor"
duration = 0.5
[vehicle]
name = "{robot.as_posix()}"
[terrain]
type = "plane"
slope_deg = {slope_deg}
[motion]
speed = 0.1
heading_deg = 90.0
[controller]
type = "none"
[sim]
engine = "mujoco"
"""
    )
    out = tmp_path / "out"
    code = main(["simulate", str(scenario), "--out", str(out), "--no-figure", "--no-progress"])
    printed = capsys.readouterr().out
    assert code == 0, printed
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tipped_over"] is False
    assert summary["margin_min_rad"] > 0.1
    assert "'floor' removed" in printed


def test_a_keyframe_written_without_floating_base_keeps_its_joint_values(tmp_path):
    """A file whose platform has no joint (hylos adds the free joint "root") and whose keyframe
    lists only the leg joints: MuJoCo pads such a keyframe with zeros at the end, which shifted
    every joint value by seven (the nominal hip read from another joint, silently)."""
    reference = get_vehicle("quadruped", backend="mujoco")
    text = _quadruped_text().replace('<freejoint name="root"/>', "")
    text = text.replace('qpos="0 0 0.390134 1 0 0 0  ', 'qpos="')
    assert '<freejoint name="root"/>' not in text and 'qpos="0 0.6 -1.2 0' in text
    vehicle = get_vehicle(str(_write(tmp_path, text)), backend="mujoco")
    np.testing.assert_allclose(vehicle.q_nominal, reference.q_nominal, atol=1e-12)
    assert vehicle.nominal_source == "keyframe 'nominal'"
    # the platform's keyframe pose is the body's own (the file gives it no pose)
    key_qpos = vehicle.model.key_qpos[0]
    body = vehicle.model.body("platform")
    np.testing.assert_allclose(key_qpos[:3], body.pos, atol=1e-12)
    np.testing.assert_allclose(key_qpos[3:7], body.quat, atol=1e-12)


def test_radian_ranges_in_a_degree_mjcf_are_pointed_at(tmp_path):
    """MJCF reads hinge ranges in degrees unless <compiler angle="radian"/>: ranges written in
    radians are then 57 x too narrow and the nominal posture falls outside them."""
    text = _quadruped_text().replace('angle="radian" ', "")
    with pytest.raises(ModelFileError, match=r"outside its range.*angle=\"radian\""):
        get_vehicle(str(_write(tmp_path, text)), backend="mujoco")
