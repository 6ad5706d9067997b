<mujoco model="shank_steer4">
  <!-- A test vehicle with steered knee legs (tests only, tests/test_steered_knees.py): 4 legs
       FL, FR, RL, RR; each a hip abduction (about x), hip flexion and knee (about y), a
       steering joint whose axis runs along the shank (tilted 23 deg from the platform normal
       at the nominal posture: flexion 0.4, knee -0.8; range +-1.1 rad) carrying the wheel on
       that axis (radius 0.07 m). Read by the naming rules; no actuators (the MuJoCo engine
       adds its own). Masses [kg]: platform 16, per leg 0.5 + 0.8 + 0.5 + 0.2 + 0.5. -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default><geom condim="3" friction="0.9 0.005 0.0001"/><joint armature="0.01" damping="0.5"/></default>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="platform" pos="0 0 0.6">
      <freejoint name="root"/>
      <inertial pos="0 0 0.02" mass="16.0" diaginertia="0.25 0.55 0.7"/>
      <geom type="box" size="0.36 0.13 0.05"/>
      <body name="FL_hip" pos="0.3 0.15 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
        <joint name="FL_abduct" axis="1 0 0" range="-0.5 0.5"/>
        <body name="FL_thigh" pos="0 0.05 0">
          <inertial pos="0 0 -0.1" mass="0.8" diaginertia="0.003 0.003 0.0004"/>
          <joint name="FL_flex" axis="0 1 0" range="-1.3 1.6"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="FL_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.08" mass="0.5" diaginertia="0.0015 0.0015 0.0002"/>
            <joint name="FL_knee" axis="0 1 0" range="-2.3 -0.05"/>
            <geom type="capsule" size="0.015" fromto="0 0 0 0 0 -0.18"/>
            <body name="FL_fork" pos="0 0 -0.18" euler="0 0 0">
              <inertial pos="0 0 -0.02" mass="0.2" diaginertia="0.0003 0.0003 0.0003"/>
              <joint name="FL_steer" axis="0 0 1" range="-1.1 1.1"/>
              <body name="FL_wheel" pos="0 0 -0.035">
                <inertial pos="0 0 0" mass="0.5" diaginertia="0.0007 0.0012 0.0007"/>
                <joint name="FL_wheel" axis="0 1 0" damping="0.001"/>
                <geom name="FL_tyre" type="cylinder" size="0.07 0.025" zaxis="0 1 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="FR_hip" pos="0.3 -0.15 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
        <joint name="FR_abduct" axis="1 0 0" range="-0.5 0.5"/>
        <body name="FR_thigh" pos="0 -0.05 0">
          <inertial pos="0 0 -0.1" mass="0.8" diaginertia="0.003 0.003 0.0004"/>
          <joint name="FR_flex" axis="0 1 0" range="-1.3 1.6"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="FR_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.08" mass="0.5" diaginertia="0.0015 0.0015 0.0002"/>
            <joint name="FR_knee" axis="0 1 0" range="-2.3 -0.05"/>
            <geom type="capsule" size="0.015" fromto="0 0 0 0 0 -0.18"/>
            <body name="FR_fork" pos="0 0 -0.18" euler="0 0 0">
              <inertial pos="0 0 -0.02" mass="0.2" diaginertia="0.0003 0.0003 0.0003"/>
              <joint name="FR_steer" axis="0 0 1" range="-1.1 1.1"/>
              <body name="FR_wheel" pos="0 0 -0.035">
                <inertial pos="0 0 0" mass="0.5" diaginertia="0.0007 0.0012 0.0007"/>
                <joint name="FR_wheel" axis="0 1 0" damping="0.001"/>
                <geom name="FR_tyre" type="cylinder" size="0.07 0.025" zaxis="0 1 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="RL_hip" pos="-0.3 0.15 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
        <joint name="RL_abduct" axis="1 0 0" range="-0.5 0.5"/>
        <body name="RL_thigh" pos="0 0.05 0">
          <inertial pos="0 0 -0.1" mass="0.8" diaginertia="0.003 0.003 0.0004"/>
          <joint name="RL_flex" axis="0 1 0" range="-1.3 1.6"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="RL_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.08" mass="0.5" diaginertia="0.0015 0.0015 0.0002"/>
            <joint name="RL_knee" axis="0 1 0" range="-2.3 -0.05"/>
            <geom type="capsule" size="0.015" fromto="0 0 0 0 0 -0.18"/>
            <body name="RL_fork" pos="0 0 -0.18" euler="0 0 0">
              <inertial pos="0 0 -0.02" mass="0.2" diaginertia="0.0003 0.0003 0.0003"/>
              <joint name="RL_steer" axis="0 0 1" range="-1.1 1.1"/>
              <body name="RL_wheel" pos="0 0 -0.035">
                <inertial pos="0 0 0" mass="0.5" diaginertia="0.0007 0.0012 0.0007"/>
                <joint name="RL_wheel" axis="0 1 0" damping="0.001"/>
                <geom name="RL_tyre" type="cylinder" size="0.07 0.025" zaxis="0 1 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
      <body name="RR_hip" pos="-0.3 -0.15 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.001 0.001 0.001"/>
        <joint name="RR_abduct" axis="1 0 0" range="-0.5 0.5"/>
        <body name="RR_thigh" pos="0 -0.05 0">
          <inertial pos="0 0 -0.1" mass="0.8" diaginertia="0.003 0.003 0.0004"/>
          <joint name="RR_flex" axis="0 1 0" range="-1.3 1.6"/>
          <geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.2"/>
          <body name="RR_shank" pos="0 0 -0.2">
            <inertial pos="0 0 -0.08" mass="0.5" diaginertia="0.0015 0.0015 0.0002"/>
            <joint name="RR_knee" axis="0 1 0" range="-2.3 -0.05"/>
            <geom type="capsule" size="0.015" fromto="0 0 0 0 0 -0.18"/>
            <body name="RR_fork" pos="0 0 -0.18" euler="0 0 0">
              <inertial pos="0 0 -0.02" mass="0.2" diaginertia="0.0003 0.0003 0.0003"/>
              <joint name="RR_steer" axis="0 0 1" range="-1.1 1.1"/>
              <body name="RR_wheel" pos="0 0 -0.035">
                <inertial pos="0 0 0" mass="0.5" diaginertia="0.0007 0.0012 0.0007"/>
                <joint name="RR_wheel" axis="0 1 0" damping="0.001"/>
                <geom name="RR_tyre" type="cylinder" size="0.07 0.025" zaxis="0 1 0"/>
              </body>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
  <keyframe><key name="nominal" qpos="0 0 0.6 1 0 0 0 0 0.4 -0.8 0 0 0 0.4 -0.8 0 0 0 0.4 -0.8 0 0 0 0.4 -0.8 0 0"/></keyframe>
</mujoco>
