<mujoco model="slide_rover">
  <!-- A test vehicle whose legs have a slide (tests only): 4 legs FL, FR, RL, RR; each a hip
       flexion hinge (about y), a lift slide (axis -z of the thigh, +0.08 m extends the leg,
       limits -0.08 / +0.08 m) and a driven wheel (radius 0.07 m). Read by the naming rules.
       Masses [kg]: platform 16, per leg 0.8 + 0.4 + 0.3; total 22. Nominal: flexion 0,
       lift 0 (wheels 0.33 m below the platform). -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <asset>
    <material name="body" rgba="0.6 0.45 0.2 1"/>
    <material name="link" rgba="0.30 0.30 0.32 1"/>
    <material name="tyre" rgba="0.10 0.10 0.10 1"/>
  </asset>
  <default>
    <geom condim="3" friction="0.9 0.005 0.0001"/>
    <joint armature="0.01" damping="0.05"/>
    <default class="robot">
      <geom contype="1" conaffinity="0" material="link"/>
    </default>
    <default class="flex">
      <joint type="hinge" axis="0 1 0" range="-0.6 0.6"/>
    </default>
    <default class="lift">
      <joint type="slide" axis="0 0 -1" range="-0.08 0.08"/>
    </default>
    <default class="wheel">
      <joint type="hinge" axis="0 1 0" damping="0.001"/>
    </default>
  </default>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 0.05" contype="1" conaffinity="1"/>
    <body name="platform">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="16" diaginertia="0.15 0.5 0.6"/>
      <geom name="platform_geom" class="robot" type="box" size="0.3 0.16 0.05" material="body"/>
      <!-- leg FL: flexion (y) - lift slide (along -z of the thigh) - wheel (y) -->
      <body name="FL_hip" pos="0.25 0.15 0">
        <inertial pos="0 0 -0.1" mass="0.8" diaginertia="0.003 0.003 0.0002"/>
        <joint name="FL_flex" class="flex"/>
        <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
        <body name="FL_slider" pos="0 0 -0.2">
          <inertial pos="0 0 -0.03" mass="0.4" diaginertia="0.0005 0.0005 0.0001"/>
          <joint name="FL_lift" class="lift"/>
          <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.06"/>
          <body name="FL_wheel" pos="0 0.035 -0.06">
            <inertial pos="0 0 0" mass="0.3" diaginertia="0.0003 0.0005 0.0003"/>
            <joint name="FL_wheel" class="wheel"/>
            <geom name="FL_tyre" class="robot" type="cylinder" size="0.07 0.025" zaxis="0 1 0"
                  material="tyre"/>
          </body>
        </body>
      </body>
      <!-- leg FR: flexion (y) - lift slide (along -z of the thigh) - wheel (y) -->
      <body name="FR_hip" pos="0.25 -0.15 0">
        <inertial pos="0 0 -0.1" mass="0.8" diaginertia="0.003 0.003 0.0002"/>
        <joint name="FR_flex" class="flex"/>
        <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
        <body name="FR_slider" pos="0 0 -0.2">
          <inertial pos="0 0 -0.03" mass="0.4" diaginertia="0.0005 0.0005 0.0001"/>
          <joint name="FR_lift" class="lift"/>
          <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.06"/>
          <body name="FR_wheel" pos="0 -0.035 -0.06">
            <inertial pos="0 0 0" mass="0.3" diaginertia="0.0003 0.0005 0.0003"/>
            <joint name="FR_wheel" class="wheel"/>
            <geom name="FR_tyre" class="robot" type="cylinder" size="0.07 0.025" zaxis="0 1 0"
                  material="tyre"/>
          </body>
        </body>
      </body>
      <!-- leg RL: flexion (y) - lift slide (along -z of the thigh) - wheel (y) -->
      <body name="RL_hip" pos="-0.25 0.15 0">
        <inertial pos="0 0 -0.1" mass="0.8" diaginertia="0.003 0.003 0.0002"/>
        <joint name="RL_flex" class="flex"/>
        <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
        <body name="RL_slider" pos="0 0 -0.2">
          <inertial pos="0 0 -0.03" mass="0.4" diaginertia="0.0005 0.0005 0.0001"/>
          <joint name="RL_lift" class="lift"/>
          <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.06"/>
          <body name="RL_wheel" pos="0 0.035 -0.06">
            <inertial pos="0 0 0" mass="0.3" diaginertia="0.0003 0.0005 0.0003"/>
            <joint name="RL_wheel" class="wheel"/>
            <geom name="RL_tyre" class="robot" type="cylinder" size="0.07 0.025" zaxis="0 1 0"
                  material="tyre"/>
          </body>
        </body>
      </body>
      <!-- leg RR: flexion (y) - lift slide (along -z of the thigh) - wheel (y) -->
      <body name="RR_hip" pos="-0.25 -0.15 0">
        <inertial pos="0 0 -0.1" mass="0.8" diaginertia="0.003 0.003 0.0002"/>
        <joint name="RR_flex" class="flex"/>
        <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
        <body name="RR_slider" pos="0 0 -0.2">
          <inertial pos="0 0 -0.03" mass="0.4" diaginertia="0.0005 0.0005 0.0001"/>
          <joint name="RR_lift" class="lift"/>
          <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.06"/>
          <body name="RR_wheel" pos="0 -0.035 -0.06">
            <inertial pos="0 0 0" mass="0.3" diaginertia="0.0003 0.0005 0.0003"/>
            <joint name="RR_wheel" class="wheel"/>
            <geom name="RR_tyre" class="robot" type="cylinder" size="0.07 0.025" zaxis="0 1 0"
                  material="tyre"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <velocity name="FL_flex_act" joint="FL_flex" kv="100" ctrlrange="-1 1"/>
    <velocity name="FL_lift_act" joint="FL_lift" kv="400" ctrlrange="-0.2 0.2"/>
    <velocity name="FL_wheel_act" joint="FL_wheel" kv="2" ctrlrange="-20 20"/>
    <velocity name="FR_flex_act" joint="FR_flex" kv="100" ctrlrange="-1 1"/>
    <velocity name="FR_lift_act" joint="FR_lift" kv="400" ctrlrange="-0.2 0.2"/>
    <velocity name="FR_wheel_act" joint="FR_wheel" kv="2" ctrlrange="-20 20"/>
    <velocity name="RL_flex_act" joint="RL_flex" kv="100" ctrlrange="-1 1"/>
    <velocity name="RL_lift_act" joint="RL_lift" kv="400" ctrlrange="-0.2 0.2"/>
    <velocity name="RL_wheel_act" joint="RL_wheel" kv="2" ctrlrange="-20 20"/>
    <velocity name="RR_flex_act" joint="RR_flex" kv="100" ctrlrange="-1 1"/>
    <velocity name="RR_lift_act" joint="RR_lift" kv="400" ctrlrange="-0.2 0.2"/>
    <velocity name="RR_wheel_act" joint="RR_wheel" kv="2" ctrlrange="-20 20"/>
  </actuator>
  <keyframe>
    <key name="nominal" qpos="0 0 0.3300 1 0 0 0  0 0 0  0 0 0  0 0 0  0 0 0"/>
  </keyframe>
</mujoco>
