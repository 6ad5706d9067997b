<mujoco model="quad_steer">
  <!-- quad_steer: a four-wheeled walking-wheel vehicle for hylos (examples/vehicles/README.md).
       Legs FL, FR, RL, RR; each: hip abduction (about x), hip flexion (about y), knee (about y),
       steering (about the steer body's z, vertical at the nominal posture), wheel (about y,
       radius 0.06 m). Read by the naming rules (no sidecar): "<LEG>_<name>", "*_steer",
       "*_wheel". Nominal posture: keyframe "nominal" (flexion 0.6, knee -1.2: each wheel below
       its hip). The file has its own actuators (position servos on abduction, flexion, knee and
       steering, velocity servos on the wheels) and sets the tyre friction (0.9).
       Masses [kg]: platform 14, per leg hip 0.4, thigh 0.6, shank 0.3, steer 0.15, wheel 0.2;
       total 20.6. -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default>
    <geom condim="3" friction="0.9 0.005 0.0001"/>
    <joint armature="0.01" damping="0.05"/>
    <default class="robot"><geom contype="1" conaffinity="0" rgba="0.3 0.3 0.32 1"/></default>
    <default class="visual"><geom contype="0" conaffinity="0" group="1"/></default>
  </default>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="-0.3 0.2 -1"/>
    <geom name="ground" type="plane" size="0 0 0.05" rgba="0.4 0.42 0.45 1" contype="1" conaffinity="1"/>
    <body name="platform" pos="0 0 0.45">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="14" diaginertia="0.116667 0.431667 0.525"/>
      <geom class="robot" type="box" size="0.3 0.15 0.05" rgba="0.2 0.45 0.7 1"/>
      <body name="FL_hip" pos="0.25 0.12 0">
        <inertial pos="0 0.03 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <joint name="FL_abduct" axis="1 0 0" range="-0.5 0.5"/>
        <geom class="visual" type="sphere" size="0.035"/>
        <body name="FL_thigh" pos="0 0.06 0">
          <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.00206 0.00206 0.00012"/>
          <joint name="FL_flex" axis="0 1 0" range="-1.0 2.0"/>
          <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="FL_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.001016875 0.001016875 3.375e-05"/>
            <joint name="FL_knee" axis="0 1 0" range="-2.4 -0.1"/>
            <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.2"/>
            <body name="FL_fork" pos="0 0 -0.2" euler="0 0.6 0">
              <inertial pos="0 0 -0.02" mass="0.15" diaginertia="0.0001 0.0001 0.0001"/>
              <joint name="FL_steer" axis="0 0 1" range="-1.0 1.0"/>
              <geom class="visual" type="box" size="0.02 0.02 0.02" pos="0 0 -0.02"/>
              <body name="FL_wheel" pos="0 0.035 -0.04">
                <inertial pos="0 0 0" mass="0.2" diaginertia="0.000206667 0.00036 0.000206667"/>
                <joint name="FL_wheel" axis="0 1 0" damping="0.001"/>
                <geom name="FL_tyre" class="robot" type="cylinder" size="0.06 0.02" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.25 -0.12 0">
        <inertial pos="0 -0.03 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <joint name="FR_abduct" axis="1 0 0" range="-0.5 0.5"/>
        <geom class="visual" type="sphere" size="0.035"/>
        <body name="FR_thigh" pos="0 -0.06 0">
          <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.00206 0.00206 0.00012"/>
          <joint name="FR_flex" axis="0 1 0" range="-1.0 2.0"/>
          <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="FR_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.001016875 0.001016875 3.375e-05"/>
            <joint name="FR_knee" axis="0 1 0" range="-2.4 -0.1"/>
            <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.2"/>
            <body name="FR_fork" pos="0 0 -0.2" euler="0 0.6 0">
              <inertial pos="0 0 -0.02" mass="0.15" diaginertia="0.0001 0.0001 0.0001"/>
              <joint name="FR_steer" axis="0 0 1" range="-1.0 1.0"/>
              <geom class="visual" type="box" size="0.02 0.02 0.02" pos="0 0 -0.02"/>
              <body name="FR_wheel" pos="0 -0.035 -0.04">
                <inertial pos="0 0 0" mass="0.2" diaginertia="0.000206667 0.00036 0.000206667"/>
                <joint name="FR_wheel" axis="0 1 0" damping="0.001"/>
                <geom name="FR_tyre" class="robot" type="cylinder" size="0.06 0.02" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.25 0.12 0">
        <inertial pos="0 0.03 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <joint name="RL_abduct" axis="1 0 0" range="-0.5 0.5"/>
        <geom class="visual" type="sphere" size="0.035"/>
        <body name="RL_thigh" pos="0 0.06 0">
          <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.00206 0.00206 0.00012"/>
          <joint name="RL_flex" axis="0 1 0" range="-1.0 2.0"/>
          <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="RL_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.001016875 0.001016875 3.375e-05"/>
            <joint name="RL_knee" axis="0 1 0" range="-2.4 -0.1"/>
            <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.2"/>
            <body name="RL_fork" pos="0 0 -0.2" euler="0 0.6 0">
              <inertial pos="0 0 -0.02" mass="0.15" diaginertia="0.0001 0.0001 0.0001"/>
              <joint name="RL_steer" axis="0 0 1" range="-1.0 1.0"/>
              <geom class="visual" type="box" size="0.02 0.02 0.02" pos="0 0 -0.02"/>
              <body name="RL_wheel" pos="0 0.035 -0.04">
                <inertial pos="0 0 0" mass="0.2" diaginertia="0.000206667 0.00036 0.000206667"/>
                <joint name="RL_wheel" axis="0 1 0" damping="0.001"/>
                <geom name="RL_tyre" class="robot" type="cylinder" size="0.06 0.02" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.25 -0.12 0">
        <inertial pos="0 -0.03 0" mass="0.4" diaginertia="0.0004 0.0004 0.0004"/>
        <joint name="RR_abduct" axis="1 0 0" range="-0.5 0.5"/>
        <geom class="visual" type="sphere" size="0.035"/>
        <body name="RR_thigh" pos="0 -0.06 0">
          <inertial pos="0 0 -0.1" mass="0.6" diaginertia="0.00206 0.00206 0.00012"/>
          <joint name="RR_flex" axis="0 1 0" range="-1.0 2.0"/>
          <geom class="robot" type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="RR_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.1" mass="0.3" diaginertia="0.001016875 0.001016875 3.375e-05"/>
            <joint name="RR_knee" axis="0 1 0" range="-2.4 -0.1"/>
            <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 0 0 -0.2"/>
            <body name="RR_fork" pos="0 0 -0.2" euler="0 0.6 0">
              <inertial pos="0 0 -0.02" mass="0.15" diaginertia="0.0001 0.0001 0.0001"/>
              <joint name="RR_steer" axis="0 0 1" range="-1.0 1.0"/>
              <geom class="visual" type="box" size="0.02 0.02 0.02" pos="0 0 -0.02"/>
              <body name="RR_wheel" pos="0 -0.035 -0.04">
                <inertial pos="0 0 0" mass="0.2" diaginertia="0.000206667 0.00036 0.000206667"/>
                <joint name="RR_wheel" axis="0 1 0" damping="0.001"/>
                <geom name="RR_tyre" class="robot" type="cylinder" size="0.06 0.02" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <actuator>
    <position name="FL_abduct_servo" joint="FL_abduct" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="FL_flex_servo" joint="FL_flex" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="FL_knee_servo" joint="FL_knee" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="FL_steer_servo" joint="FL_steer" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <velocity name="FL_wheel_motor" joint="FL_wheel" kv="2" ctrlrange="-20 20"/>
    <position name="FR_abduct_servo" joint="FR_abduct" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="FR_flex_servo" joint="FR_flex" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="FR_knee_servo" joint="FR_knee" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="FR_steer_servo" joint="FR_steer" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <velocity name="FR_wheel_motor" joint="FR_wheel" kv="2" ctrlrange="-20 20"/>
    <position name="RL_abduct_servo" joint="RL_abduct" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="RL_flex_servo" joint="RL_flex" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="RL_knee_servo" joint="RL_knee" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="RL_steer_servo" joint="RL_steer" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <velocity name="RL_wheel_motor" joint="RL_wheel" kv="2" ctrlrange="-20 20"/>
    <position name="RR_abduct_servo" joint="RR_abduct" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="RR_flex_servo" joint="RR_flex" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="RR_knee_servo" joint="RR_knee" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <position name="RR_steer_servo" joint="RR_steer" kp="300" kv="10" ctrlrange="-2.4 2.4"/>
    <velocity name="RR_wheel_motor" joint="RR_wheel" kv="2" ctrlrange="-20 20"/>
  </actuator>
  <keyframe>
    <key name="nominal" qpos="0 0 0.45 1 0 0 0 0 0.6 -1.2 0 0 0 0.6 -1.2 0 0 0 0.6 -1.2 0 0 0 0.6 -1.2 0 0"/>
  </keyframe>
</mujoco>
