<?xml version="1.0"?>
<!-- rover6: a ROS-style six-wheeled rover for hylos (examples/vehicles/README.md).
     REP-105 frames: base_footprint (massless, on the ground) -> fixed -> base_link (the
     platform, 0.31 m above the footprint). REP-103 axes: x forward, y left, z up.
     Legs front/middle/rear x left/right, named as ROS packages do
     (<front|middle|rear>_<left|right>_<part>_joint); hylos reads legs and roles from these names
     without a sidecar (docs/vehicle-files.md): per leg a hip hinge about x (range +-0.35 rad),
     a lift slide along z (range +-0.08 m), steering (about z) on the front and rear legs only,
     and the wheel (continuous, about y, radius 0.1 m). The zero pose (URDF has no keyframe) is
     the nominal stance: every wheel 0.21 m below base_link.
     Masses [kg]: base_link 20, per leg hip 0.5, lift 0.8, steer 0.3, wheel 1.0; total 35.0.
     No friction in URDF: hylos uses its documented default 0.8 (and says so). -->
<robot name="rover6">
  <link name="base_footprint">
  </link>
  <link name="base_link">
    <inertial><origin xyz="0 0 0"/><mass value="20.0"/><inertia ixx="0.440667" iyy="1.09067" izz="1.48333" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="0.8 0.5 0.12"/></geometry></collision>
  </link>
  <joint name="base_footprint_joint" type="fixed">
    <parent link="base_footprint"/><child link="base_link"/>
    <origin xyz="0 0 0.31"/>
  </joint>
  <link name="front_left_hip_link">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.5"/><inertia ixx="0.000416667" iyy="0.000416667" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="front_left_hip_joint" type="revolute">
    <parent link="base_link"/><child link="front_left_hip_link"/>
    <origin xyz="0.3 0.25 -0.06"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="80" velocity="0.5"/>
  </joint>
  <link name="front_left_lift_link">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.8"/><inertia ixx="0.00160667" iyy="0.00160667" izz="0.000213333" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.05"/><geometry><box size="0.04 0.04 0.1"/></geometry></collision>
  </link>
  <joint name="front_left_lift_joint" type="prismatic">
    <parent link="front_left_hip_link"/><child link="front_left_lift_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.08" upper="0.08" effort="300" velocity="0.05"/>
  </joint>
  <link name="front_left_steer_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.000125" iyy="0.000125" izz="0.000125" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="front_left_steer_joint" type="revolute">
    <parent link="front_left_lift_link"/><child link="front_left_steer_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="20" velocity="1.0"/>
  </joint>
  <link name="front_left_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="0.0028" iyy="0.005" izz="0.0028" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.1" length="0.06"/></geometry></collision>
  </link>
  <joint name="front_left_wheel_joint" type="continuous">
    <parent link="front_left_steer_link"/><child link="front_left_wheel_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 1 0"/>
    <limit effort="30" velocity="10.0"/>
  </joint>
  <link name="front_right_hip_link">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.5"/><inertia ixx="0.000416667" iyy="0.000416667" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="front_right_hip_joint" type="revolute">
    <parent link="base_link"/><child link="front_right_hip_link"/>
    <origin xyz="0.3 -0.25 -0.06"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="80" velocity="0.5"/>
  </joint>
  <link name="front_right_lift_link">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.8"/><inertia ixx="0.00160667" iyy="0.00160667" izz="0.000213333" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.05"/><geometry><box size="0.04 0.04 0.1"/></geometry></collision>
  </link>
  <joint name="front_right_lift_joint" type="prismatic">
    <parent link="front_right_hip_link"/><child link="front_right_lift_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.08" upper="0.08" effort="300" velocity="0.05"/>
  </joint>
  <link name="front_right_steer_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.000125" iyy="0.000125" izz="0.000125" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="front_right_steer_joint" type="revolute">
    <parent link="front_right_lift_link"/><child link="front_right_steer_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="20" velocity="1.0"/>
  </joint>
  <link name="front_right_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="0.0028" iyy="0.005" izz="0.0028" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.1" length="0.06"/></geometry></collision>
  </link>
  <joint name="front_right_wheel_joint" type="continuous">
    <parent link="front_right_steer_link"/><child link="front_right_wheel_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 1 0"/>
    <limit effort="30" velocity="10.0"/>
  </joint>
  <link name="middle_left_hip_link">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.5"/><inertia ixx="0.000416667" iyy="0.000416667" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="middle_left_hip_joint" type="revolute">
    <parent link="base_link"/><child link="middle_left_hip_link"/>
    <origin xyz="0.0 0.25 -0.06"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="80" velocity="0.5"/>
  </joint>
  <link name="middle_left_lift_link">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.8"/><inertia ixx="0.00160667" iyy="0.00160667" izz="0.000213333" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.05"/><geometry><box size="0.04 0.04 0.1"/></geometry></collision>
  </link>
  <joint name="middle_left_lift_joint" type="prismatic">
    <parent link="middle_left_hip_link"/><child link="middle_left_lift_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.08" upper="0.08" effort="300" velocity="0.05"/>
  </joint>
  <link name="middle_left_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="0.0028" iyy="0.005" izz="0.0028" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.1" length="0.06"/></geometry></collision>
  </link>
  <joint name="middle_left_wheel_joint" type="continuous">
    <parent link="middle_left_lift_link"/><child link="middle_left_wheel_link"/>
    <origin xyz="0 0 -0.1"/>
    <axis xyz="0 1 0"/>
    <limit effort="30" velocity="10.0"/>
  </joint>
  <link name="middle_right_hip_link">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.5"/><inertia ixx="0.000416667" iyy="0.000416667" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="middle_right_hip_joint" type="revolute">
    <parent link="base_link"/><child link="middle_right_hip_link"/>
    <origin xyz="0.0 -0.25 -0.06"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="80" velocity="0.5"/>
  </joint>
  <link name="middle_right_lift_link">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.8"/><inertia ixx="0.00160667" iyy="0.00160667" izz="0.000213333" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.05"/><geometry><box size="0.04 0.04 0.1"/></geometry></collision>
  </link>
  <joint name="middle_right_lift_joint" type="prismatic">
    <parent link="middle_right_hip_link"/><child link="middle_right_lift_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.08" upper="0.08" effort="300" velocity="0.05"/>
  </joint>
  <link name="middle_right_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="0.0028" iyy="0.005" izz="0.0028" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.1" length="0.06"/></geometry></collision>
  </link>
  <joint name="middle_right_wheel_joint" type="continuous">
    <parent link="middle_right_lift_link"/><child link="middle_right_wheel_link"/>
    <origin xyz="0 0 -0.1"/>
    <axis xyz="0 1 0"/>
    <limit effort="30" velocity="10.0"/>
  </joint>
  <link name="rear_left_hip_link">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.5"/><inertia ixx="0.000416667" iyy="0.000416667" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="rear_left_hip_joint" type="revolute">
    <parent link="base_link"/><child link="rear_left_hip_link"/>
    <origin xyz="-0.3 0.25 -0.06"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="80" velocity="0.5"/>
  </joint>
  <link name="rear_left_lift_link">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.8"/><inertia ixx="0.00160667" iyy="0.00160667" izz="0.000213333" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.05"/><geometry><box size="0.04 0.04 0.1"/></geometry></collision>
  </link>
  <joint name="rear_left_lift_joint" type="prismatic">
    <parent link="rear_left_hip_link"/><child link="rear_left_lift_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.08" upper="0.08" effort="300" velocity="0.05"/>
  </joint>
  <link name="rear_left_steer_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.000125" iyy="0.000125" izz="0.000125" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="rear_left_steer_joint" type="revolute">
    <parent link="rear_left_lift_link"/><child link="rear_left_steer_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="20" velocity="1.0"/>
  </joint>
  <link name="rear_left_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="0.0028" iyy="0.005" izz="0.0028" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.1" length="0.06"/></geometry></collision>
  </link>
  <joint name="rear_left_wheel_joint" type="continuous">
    <parent link="rear_left_steer_link"/><child link="rear_left_wheel_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 1 0"/>
    <limit effort="30" velocity="10.0"/>
  </joint>
  <link name="rear_right_hip_link">
    <inertial><origin xyz="0 0 -0.02"/><mass value="0.5"/><inertia ixx="0.000416667" iyy="0.000416667" izz="0.0003" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="rear_right_hip_joint" type="revolute">
    <parent link="base_link"/><child link="rear_right_hip_link"/>
    <origin xyz="-0.3 -0.25 -0.06"/>
    <axis xyz="1 0 0"/>
    <limit lower="-0.35" upper="0.35" effort="80" velocity="0.5"/>
  </joint>
  <link name="rear_right_lift_link">
    <inertial><origin xyz="0 0 -0.05"/><mass value="0.8"/><inertia ixx="0.00160667" iyy="0.00160667" izz="0.000213333" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin xyz="0 0 -0.05"/><geometry><box size="0.04 0.04 0.1"/></geometry></collision>
  </link>
  <joint name="rear_right_lift_joint" type="prismatic">
    <parent link="rear_right_hip_link"/><child link="rear_right_lift_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-0.08" upper="0.08" effort="300" velocity="0.05"/>
  </joint>
  <link name="rear_right_steer_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.3"/><inertia ixx="0.000125" iyy="0.000125" izz="0.000125" ixy="0" ixz="0" iyz="0"/></inertial>
  </link>
  <joint name="rear_right_steer_joint" type="revolute">
    <parent link="rear_right_lift_link"/><child link="rear_right_steer_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 0 1"/>
    <limit lower="-1.0" upper="1.0" effort="20" velocity="1.0"/>
  </joint>
  <link name="rear_right_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="1.0"/><inertia ixx="0.0028" iyy="0.005" izz="0.0028" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.1" length="0.06"/></geometry></collision>
  </link>
  <joint name="rear_right_wheel_joint" type="continuous">
    <parent link="rear_right_steer_link"/><child link="rear_right_wheel_link"/>
    <origin xyz="0 0 -0.05"/>
    <axis xyz="0 1 0"/>
    <limit effort="30" velocity="10.0"/>
  </joint>
</robot>
