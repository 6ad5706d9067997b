<mujoco model="quadruped">
  <!-- A wheeled quadruped, the second built-in vehicle of hylos (about 20 kg).
       Legs FL, FR, RL, RR; each: hip abduction (about x), hip flexion (about y), knee (about y),
       then a driven wheel (about y). No steering joint: it turns by skid steering.
       Read by the naming rules of docs/vehicle-files.md (no sidecar): platform = body
       "platform", leg joints "<LEG>_<name>", wheel joints end in "_wheel"; the wheel radius
       comes from the cylinder geoms, the nominal posture from the keyframe "nominal"
       (flexion 0.6 rad, knee -1.2 rad: each wheel straight below its hip, 0.33 m below the
       platform), the friction from the tyre geoms.
       Zero pose: legs straight down. Positive flexion swings the foot backward (rotation about
       +y), so at the nominal posture the knees point backward.
       Masses [kg]: platform 14 (box 0.6 x 0.3 x 0.1 m), per leg hip 0.4, thigh 0.6,
       shank 0.3, wheel 0.2; total 20. Explicit inertials (solid box / rods / discs).
       Collision: robot geoms contype=1 conaffinity=0 touch the ground but not each other. -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.35 0.38 0.42" rgb2="0.45 0.48 0.52"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="body" rgba="0.20 0.45 0.70 1"/>
    <material name="link" rgba="0.30 0.30 0.32 1"/>
    <material name="tyre" rgba="0.10 0.10 0.10 1"/>
  </asset>

  <default>
    <geom condim="3" friction="0.9 0.005 0.0001"/>
    <joint type="hinge" armature="0.01" damping="0.05"/>
    <default class="robot">
      <geom contype="1" conaffinity="0" material="link"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" material="link"/>
    </default>
    <default class="abduct">
      <joint axis="1 0 0" range="-0.5 0.5"/>
    </default>
    <default class="flex">
      <joint axis="0 1 0" range="-1.0 2.0"/>
    </default>
    <default class="knee">
      <joint axis="0 1 0" range="-2.4 -0.1"/>
    </default>
    <default class="wheel">
      <joint axis="0 1 0" damping="0.001"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="-0.3 0.2 -1" diffuse="0.8 0.8 0.8"/>
    <geom name="ground" type="plane" size="0 0 0.05" material="grid" contype="1" conaffinity="1"/>
    <body name="platform">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="14" diaginertia="0.116667 0.431667 0.525"/>
      <geom name="platform_geom" class="robot" type="box" size="0.3 0.15 0.05" material="body"/>
      <!-- leg FL: abduction (x) - flexion (y) - knee (y) - wheel (y) -->
      <body name="FL_hip" pos="0.25 0.12 0">
        <inertial pos="0 0.03 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <joint name="FL_abduct" class="abduct"/>
        <geom class="visual" type="sphere" size="0.035"/>
        <body name="FL_thigh" pos="0 0.06 0">
          <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.00206 0.00206 0.00012"/>
          <joint name="FL_flex" class="flex"/>
          <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="FL_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.001016875 0.001016875 3.375e-05"/>
            <joint name="FL_knee" class="knee"/>
            <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.2"/>
            <body name="FL_wheel" pos="0 0.035 -0.2">
              <inertial pos="0 0 0" mass="0.2" diaginertia="0.000206667 0.00036 0.000206667"/>
              <joint name="FL_wheel" class="wheel"/>
              <geom name="FL_tyre" class="robot" type="cylinder" size="0.06 0.02" zaxis="0 1 0"
                    material="tyre"/>
            </body>
          </body>
        </body>
      </body>
      <!-- leg FR: abduction (x) - flexion (y) - knee (y) - wheel (y) -->
      <body name="FR_hip" pos="0.25 -0.12 0">
        <inertial pos="0 -0.03 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <joint name="FR_abduct" class="abduct"/>
        <geom class="visual" type="sphere" size="0.035"/>
        <body name="FR_thigh" pos="0 -0.06 0">
          <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.00206 0.00206 0.00012"/>
          <joint name="FR_flex" class="flex"/>
          <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="FR_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.001016875 0.001016875 3.375e-05"/>
            <joint name="FR_knee" class="knee"/>
            <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.2"/>
            <body name="FR_wheel" pos="0 -0.035 -0.2">
              <inertial pos="0 0 0" mass="0.2" diaginertia="0.000206667 0.00036 0.000206667"/>
              <joint name="FR_wheel" class="wheel"/>
              <geom name="FR_tyre" class="robot" type="cylinder" size="0.06 0.02" zaxis="0 1 0"
                    material="tyre"/>
            </body>
          </body>
        </body>
      </body>
      <!-- leg RL: abduction (x) - flexion (y) - knee (y) - wheel (y) -->
      <body name="RL_hip" pos="-0.25 0.12 0">
        <inertial pos="0 0.03 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <joint name="RL_abduct" class="abduct"/>
        <geom class="visual" type="sphere" size="0.035"/>
        <body name="RL_thigh" pos="0 0.06 0">
          <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.00206 0.00206 0.00012"/>
          <joint name="RL_flex" class="flex"/>
          <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="RL_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.001016875 0.001016875 3.375e-05"/>
            <joint name="RL_knee" class="knee"/>
            <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.2"/>
            <body name="RL_wheel" pos="0 0.035 -0.2">
              <inertial pos="0 0 0" mass="0.2" diaginertia="0.000206667 0.00036 0.000206667"/>
              <joint name="RL_wheel" class="wheel"/>
              <geom name="RL_tyre" class="robot" type="cylinder" size="0.06 0.02" zaxis="0 1 0"
                    material="tyre"/>
            </body>
          </body>
        </body>
      </body>
      <!-- leg RR: abduction (x) - flexion (y) - knee (y) - wheel (y) -->
      <body name="RR_hip" pos="-0.25 -0.12 0">
        <inertial pos="0 -0.03 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <joint name="RR_abduct" class="abduct"/>
        <geom class="visual" type="sphere" size="0.035"/>
        <body name="RR_thigh" pos="0 -0.06 0">
          <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.00206 0.00206 0.00012"/>
          <joint name="RR_flex" class="flex"/>
          <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="RR_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.001016875 0.001016875 3.375e-05"/>
            <joint name="RR_knee" class="knee"/>
            <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.2"/>
            <body name="RR_wheel" pos="0 -0.035 -0.2">
              <inertial pos="0 0 0" mass="0.2" diaginertia="0.000206667 0.00036 0.000206667"/>
              <joint name="RR_wheel" class="wheel"/>
              <geom name="RR_tyre" class="robot" type="cylinder" size="0.06 0.02" zaxis="0 1 0"
                    material="tyre"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>

  <actuator>
    <velocity name="FL_abduct_act" joint="FL_abduct" kv="100" ctrlrange="-1 1"/>
    <velocity name="FL_flex_act" joint="FL_flex" kv="100" ctrlrange="-1 1"/>
    <velocity name="FL_knee_act" joint="FL_knee" kv="100" ctrlrange="-1 1"/>
    <velocity name="FL_wheel_act" joint="FL_wheel" kv="2" ctrlrange="-20 20"/>
    <velocity name="FR_abduct_act" joint="FR_abduct" kv="100" ctrlrange="-1 1"/>
    <velocity name="FR_flex_act" joint="FR_flex" kv="100" ctrlrange="-1 1"/>
    <velocity name="FR_knee_act" joint="FR_knee" kv="100" ctrlrange="-1 1"/>
    <velocity name="FR_wheel_act" joint="FR_wheel" kv="2" ctrlrange="-20 20"/>
    <velocity name="RL_abduct_act" joint="RL_abduct" kv="100" ctrlrange="-1 1"/>
    <velocity name="RL_flex_act" joint="RL_flex" kv="100" ctrlrange="-1 1"/>
    <velocity name="RL_knee_act" joint="RL_knee" kv="100" ctrlrange="-1 1"/>
    <velocity name="RL_wheel_act" joint="RL_wheel" kv="2" ctrlrange="-20 20"/>
    <velocity name="RR_abduct_act" joint="RR_abduct" kv="100" ctrlrange="-1 1"/>
    <velocity name="RR_flex_act" joint="RR_flex" kv="100" ctrlrange="-1 1"/>
    <velocity name="RR_knee_act" joint="RR_knee" kv="100" ctrlrange="-1 1"/>
    <velocity name="RR_wheel_act" joint="RR_wheel" kv="2" ctrlrange="-20 20"/>
  </actuator>

  <keyframe>
    <!-- platform origin 0.4 cos(0.6) + 0.06 = 0.390134 m above the ground: wheels touching -->
    <key name="nominal"
         qpos="0 0 0.390134 1 0 0 0  0 0.6 -1.2 0  0 0.6 -1.2 0  0 0.6 -1.2 0  0 0.6 -1.2 0"/>
  </keyframe>
</mujoco>
