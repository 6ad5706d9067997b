"""The naming rules read legs and roles from the joint names ROS and MuJoCo files use."""

from __future__ import annotations

import pytest

from hylos.model.naming import leg_and_role
from hylos.model.registry import get_vehicle

CASES = [
    ("front_left_wheel_joint", ("FL", "wheel")),
    ("left_front_hip_joint", ("FL", "posture")),
    ("rear_right_steer_joint", ("RR", "steering")),
    ("FL_hip", ("FL", "posture")),
    ("fl_wheel_joint", ("FL", "wheel")),
    ("LF_HAA", ("LF", "posture")),  # ANYmal
    ("LH_WHEEL", ("LH", "wheel")),
    # the position later in the name (Leo rover, other ROS packages)
    ("wheel_front_left_joint", ("FL", "wheel")),
    ("wheel_mid_right_joint", ("MR", "wheel")),
    ("wheel_FL_joint", ("FL", "wheel")),
    ("wheel_rr", ("RR", "wheel")),
    ("knee_lf", ("LF", "posture")),
    ("base_to_wheel_fl", ("FL", "wheel")),
]


@pytest.mark.parametrize(("joint", "expected"), CASES)
def test_leg_and_role_from_a_name(joint, expected):
    assert leg_and_role(joint) == expected


def test_a_skid_steer_named_wheel_position_joint_loads_without_sidecar(tmp_path):
    """Six wheels named ``wheel_<end>_<side>_joint`` straight on the chassis (before: "leg
    wheel has no wheel joint by the naming rules")."""
    ends = {"front": 0.35, "mid": 0.0, "rear": -0.35}
    sides = {"left": 0.28, "right": -0.28}
    bodies = "".join(
        f"""<body name="wheel_{e}_{s}_link" pos="{x} {y} -0.05">
          <inertial pos="0 0 0" mass="1.2" diaginertia="0.004 0.007 0.004"/>
          <joint name="wheel_{e}_{s}_joint" axis="0 1 0"/>
          <geom type="cylinder" size="0.11 0.04" zaxis="0 1 0"/>
        </body>"""
        for e, x in ends.items()
        for s, y in sides.items()
    )
    path = tmp_path / "skid6.xml"
    path.write_text(
        f"""<mujoco model="skid6"><worldbody><body name="chassis" pos="0 0 0.3"><freejoint/>
        <inertial pos="0 0 0.05" mass="40" diaginertia="0.6 1.2 1.5"/>{bodies}
        </body></worldbody></mujoco>"""
    )
    vehicle = get_vehicle(str(path))
    assert sorted(vehicle.leg_names) == ["FL", "FR", "ML", "MR", "RL", "RR"]
    assert vehicle.role_mask("wheel").sum() == 6
    assert vehicle.role_mask("posture").sum() == 0
