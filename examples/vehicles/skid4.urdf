<?xml version="1.0"?>
<!-- skid4: a four-wheeled skid-steer rover with no posture joints (no legs to move), for
     hylos (examples/vehicles/README.md). REP-105 frames: base_footprint -> base_link (the
     platform); ROS joint names <front|rear>_<left|right>_wheel_joint (continuous, about y,
     radius 0.08 m), read without a sidecar. Stability and traction analysis, slope maps and
     rigid simulation apply; posture optimisation and posture control are refused (nothing to
     move). Masses [kg]: base_link 10, wheels 0.6 each; total 12.4. No friction in URDF: the
     documented default 0.8. -->
<robot name="skid4">
  <link name="base_footprint">
  </link>
  <link name="base_link">
    <inertial><origin xyz="0.02 0 0.02"/><mass value="10.0"/><inertia ixx="0.12" iyy="0.220333" izz="0.316333" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><geometry><box size="0.5 0.36 0.12"/></geometry></collision>
  </link>
  <joint name="base_footprint_joint" type="fixed">
    <parent link="base_footprint"/><child link="base_link"/>
    <origin xyz="0 0 0.11"/>
  </joint>
  <link name="front_left_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.6"/><inertia ixx="0.001085" iyy="0.00192" izz="0.001085" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.08" length="0.05"/></geometry></collision>
  </link>
  <joint name="front_left_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="front_left_wheel_link"/>
    <origin xyz="0.2 0.22 -0.03"/>
    <axis xyz="0 1 0"/>
    <limit effort="10" velocity="12.0"/>
  </joint>
  <link name="front_right_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.6"/><inertia ixx="0.001085" iyy="0.00192" izz="0.001085" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.08" length="0.05"/></geometry></collision>
  </link>
  <joint name="front_right_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="front_right_wheel_link"/>
    <origin xyz="0.2 -0.22 -0.03"/>
    <axis xyz="0 1 0"/>
    <limit effort="10" velocity="12.0"/>
  </joint>
  <link name="rear_left_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.6"/><inertia ixx="0.001085" iyy="0.00192" izz="0.001085" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.08" length="0.05"/></geometry></collision>
  </link>
  <joint name="rear_left_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="rear_left_wheel_link"/>
    <origin xyz="-0.2 0.22 -0.03"/>
    <axis xyz="0 1 0"/>
    <limit effort="10" velocity="12.0"/>
  </joint>
  <link name="rear_right_wheel_link">
    <inertial><origin xyz="0 0 0"/><mass value="0.6"/><inertia ixx="0.001085" iyy="0.00192" izz="0.001085" ixy="0" ixz="0" iyz="0"/></inertial>
    <collision><origin rpy="1.5707963267948966 0 0"/><geometry><cylinder radius="0.08" length="0.05"/></geometry></collision>
  </link>
  <joint name="rear_right_wheel_joint" type="continuous">
    <parent link="base_link"/><child link="rear_right_wheel_link"/>
    <origin xyz="-0.2 -0.22 -0.03"/>
    <axis xyz="0 1 0"/>
    <limit effort="10" velocity="12.0"/>
  </joint>
</robot>
