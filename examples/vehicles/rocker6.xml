<mujoco model="rocker6">
  <!-- rocker6: a six-wheeled rocker-bogie rover for hylos (examples/vehicles/README.md).
       Each side: a rocker (passive hinge about y) on the body carries the front wheel (with
       steering) and a bogie (passive hinge about y) that carries the middle and the rear wheel
       (the rear one steered). Wheels radius 0.1 m. There is no differential bar (hylos would
       accept one as a joint equality between the rockers): the body hangs on the rocker axle through its own centre of mass,
       so it balances at any pitch; the statics hold the four passive joints at zero torque.
       Legs, roles and the shared passive joints are listed in the sidecar rocker6.hylos.toml.
       Zero pose = nominal stance (all six wheel centres 0.25 m below the axle).
       Masses [kg]: body 15, per side rocker 1.2, bogie 0.8, steer forks 0.2, wheels 0.8;
       total 24.6. -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default>
    <geom condim="3" friction="0.7 0.005 0.0001"/>
    <joint armature="0.01" damping="0.2"/>
    <default class="robot"><geom contype="1" conaffinity="0" rgba="0.3 0.3 0.32 1"/></default>
  </default>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="-0.3 0.2 -1"/>
    <geom name="ground" type="plane" size="0 0 0.05" rgba="0.4 0.42 0.45 1" contype="1" conaffinity="1"/>
    <body name="body" pos="0 0 0.35">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="15" diaginertia="0.228125 0.640625 0.8125"/>
      <geom class="robot" type="box" size="0.35 0.2 0.075" rgba="0.8 0.8 0.75 1"/>
      <body name="left_rocker" pos="0 0.27 0">
        <inertial pos="0.05 0 -0.08" mass="1.2" diaginertia="0.01 0.01 0.002"/>
        <joint name="left_rocker" axis="0 1 0" range="-0.6 0.6"/>
        <geom class="robot" type="capsule" size="0.015" fromto="0.35 0 -0.15 0 0 0"/>
        <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 -0.15 0 -0.12"/>
        <body name="FL_fork" pos="0.35 0 -0.15">
          <inertial pos="0 0 -0.03" mass="0.2" diaginertia="0.0002 0.0002 0.0002"/>
          <joint name="FL_steer" axis="0 0 1" range="-1.0 1.0"/>
          <body name="FL_wheel" pos="0 0.05 -0.1">
            <inertial pos="0 0 0" mass="0.8" diaginertia="0.00224 0.004 0.00224"/>
            <joint name="FL_wheel" axis="0 1 0" damping="0.001"/>
            <geom class="robot" type="cylinder" size="0.1 0.03" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          </body>
        </body>
        <body name="left_bogie" pos="-0.15 0 -0.12">
          <inertial pos="0 0 -0.05" mass="0.8" diaginertia="0.005 0.005 0.001"/>
          <joint name="left_bogie" axis="0 1 0" range="-0.6 0.6"/>
          <geom class="robot" type="capsule" size="0.015" fromto="0.15 0 -0.13 -0.2 0 -0.08"/>
          <body name="ML_wheel" pos="0.15 0.05 -0.13">
            <inertial pos="0 0 0" mass="0.8" diaginertia="0.00224 0.004 0.00224"/>
            <joint name="ML_wheel" axis="0 1 0" damping="0.001"/>
            <geom class="robot" type="cylinder" size="0.1 0.03" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          </body>
          <body name="RL_fork" pos="-0.2 0 -0.08">
            <inertial pos="0 0 -0.02" mass="0.2" diaginertia="0.0002 0.0002 0.0002"/>
            <joint name="RL_steer" axis="0 0 1" range="-1.0 1.0"/>
            <body name="RL_wheel" pos="0 0.05 -0.05">
              <inertial pos="0 0 0" mass="0.8" diaginertia="0.00224 0.004 0.00224"/>
              <joint name="RL_wheel" axis="0 1 0" damping="0.001"/>
              <geom class="robot" type="cylinder" size="0.1 0.03" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
            </body>
          </body>
        </body>
      </body>
      <body name="right_rocker" pos="0 -0.27 0">
        <inertial pos="0.05 0 -0.08" mass="1.2" diaginertia="0.01 0.01 0.002"/>
        <joint name="right_rocker" axis="0 1 0" range="-0.6 0.6"/>
        <geom class="robot" type="capsule" size="0.015" fromto="0.35 0 -0.15 0 0 0"/>
        <geom class="robot" type="capsule" size="0.015" fromto="0 0 0 -0.15 0 -0.12"/>
        <body name="FR_fork" pos="0.35 0 -0.15">
          <inertial pos="0 0 -0.03" mass="0.2" diaginertia="0.0002 0.0002 0.0002"/>
          <joint name="FR_steer" axis="0 0 1" range="-1.0 1.0"/>
          <body name="FR_wheel" pos="0 -0.05 -0.1">
            <inertial pos="0 0 0" mass="0.8" diaginertia="0.00224 0.004 0.00224"/>
            <joint name="FR_wheel" axis="0 1 0" damping="0.001"/>
            <geom class="robot" type="cylinder" size="0.1 0.03" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          </body>
        </body>
        <body name="right_bogie" pos="-0.15 0 -0.12">
          <inertial pos="0 0 -0.05" mass="0.8" diaginertia="0.005 0.005 0.001"/>
          <joint name="right_bogie" axis="0 1 0" range="-0.6 0.6"/>
          <geom class="robot" type="capsule" size="0.015" fromto="0.15 0 -0.13 -0.2 0 -0.08"/>
          <body name="MR_wheel" pos="0.15 -0.05 -0.13">
            <inertial pos="0 0 0" mass="0.8" diaginertia="0.00224 0.004 0.00224"/>
            <joint name="MR_wheel" axis="0 1 0" damping="0.001"/>
            <geom class="robot" type="cylinder" size="0.1 0.03" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          </body>
          <body name="RR_fork" pos="-0.2 0 -0.08">
            <inertial pos="0 0 -0.02" mass="0.2" diaginertia="0.0002 0.0002 0.0002"/>
            <joint name="RR_steer" axis="0 0 1" range="-1.0 1.0"/>
            <body name="RR_wheel" pos="0 -0.05 -0.05">
              <inertial pos="0 0 0" mass="0.8" diaginertia="0.00224 0.004 0.00224"/>
              <joint name="RR_wheel" axis="0 1 0" damping="0.001"/>
              <geom class="robot" type="cylinder" size="0.1 0.03" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
            </body>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
