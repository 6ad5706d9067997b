"""Sidecar ``[nominal]`` / ``[speed_limits]`` tables keyed by joint name (legs from the naming
rules kept): hylos.model.sidecar_joints."""

from __future__ import annotations

import json

import numpy as np
import pytest

from hylos.cli.main import main
from hylos.errors import ModelFileError
from hylos.model.loader import load_vehicle_file
from test_unseen_vehicle import LEGS, write_urdf

_ROS = {"FL": "left_front", "FR": "right_front", "RL": "left_rear", "RR": "right_rear"}


@pytest.fixture()
def urdf(tmp_path):
    return write_urdf(tmp_path / "unseen4.urdf")


def _sidecar(urdf, text: str):
    urdf.with_name("unseen4.hylos.toml").write_text(text)


def test_nominal_and_speed_tables_set_only_the_joints_they_name(urdf):
    plain = load_vehicle_file(urdf)
    _sidecar(
        urdf,
        "[nominal]\nleft_front_knee_joint = 0.3\nright_rear_hip_joint = -0.2\n"
        '[speed_limits]\nleft_front_knee_joint = 0.4\nright_rear_wheel_joint = "inf"\n',
    )
    v = load_vehicle_file(urdf)
    legs, joints = list(v.leg_names), [list(j) for j in v.joint_names]
    expected = plain.q_nominal.copy()
    fl, rr = legs.index("FL"), legs.index("RR")
    expected[fl, joints[fl].index("left_front_knee_joint")] = 0.3
    expected[rr, joints[rr].index("right_rear_hip_joint")] = -0.2
    np.testing.assert_array_equal(v.q_nominal, expected)
    speed = plain.qdot_max.copy()
    speed[fl, joints[fl].index("left_front_knee_joint")] = 0.4
    speed[rr, joints[rr].index("right_rear_wheel_joint")] = np.inf
    np.testing.assert_array_equal(v.qdot_max, speed)
    assert v.leg_names == plain.leg_names  # the naming rules still found the legs


@pytest.mark.parametrize(
    "text, message",
    [
        ("[nominal]\nleft_front_elbow = 0.1\n", "not a joint of the legs"),
        ('[nominal]\nleft_front_knee_joint = "bent"\n', "expected a number"),
        ("[speed_limits]\nleft_front_knee_joint = -1.0\n", "must be > 0"),
        ("nominal = [0.1, 0.2]\n", "must be a table of joint = value"),
        ("[nominal]\nleft_front_knee_joint = 5.0\n", "outside"),
    ],
)
def test_bad_tables_are_refused_with_the_reason(urdf, text, message):
    _sidecar(urdf, text)
    with pytest.raises(ModelFileError, match=message):
        load_vehicle_file(urdf)


def test_a_joint_given_twice_is_refused(tmp_path):
    urdf = write_urdf(tmp_path / "unseen4.urdf")
    legs = ""
    for ros, name in (("left_front", "FL"), ("right_front", "FR"), ("left_rear", "RL")):
        legs += (
            f'[[legs]]\nname = "{name}"\njoints = ["{ros}_hip_joint", "{ros}_knee_joint", '
            f'"{ros}_wheel_joint"]\n'
        )
    legs += (
        '[[legs]]\nname = "RR"\njoints = ["right_rear_hip_joint", "right_rear_knee_joint", '
        '"right_rear_wheel_joint"]\nnominal = [0.0, 0.1, 0.0]\n'
    )
    _sidecar(urdf, legs + "[nominal]\nright_rear_knee_joint = 0.2\n")
    with pytest.raises(ModelFileError, match="give each joint one value"):
        load_vehicle_file(urdf)


def test_the_cli_uses_the_table(urdf, capsys):
    knees = "".join(f"{leg}_knee_joint = 0.3\n" for leg in LEGS)
    _sidecar(urdf, "[nominal]\n" + knees)
    assert main(["analyze", "--robot", str(urdf), "--json"]) == 0
    report = json.loads(capsys.readouterr().out)
    assert all(report["joints"][leg][f"{ros}_knee_joint_rad"] == 0.3 for leg, ros in _ROS.items())
    _sidecar(urdf, "[nominal]\nleft_front_elbow = 0.1\n")
    assert main(["analyze", "--robot", str(urdf)]) == 2
    assert "not a joint of the legs" in capsys.readouterr().err
