<mujoco model="slider4">
  <!-- slider4: a slide-leg rover for hylos (examples/vehicles/README.md). Each leg is two
       prismatic joints, a track slide along x (range +-0.08 m) then a lift slide along z
       (range +-0.06 m), then the wheel (about y, radius 0.08 m). The joint names follow no
       hylos naming rule (sl_a_x, sl_a_z, spin_a ...): the sidecar slider4.hylos.toml maps them
       to legs and roles and sets the friction. Zero pose = nominal stance.
       Masses [kg]: platform 12, per leg carriage 0.5, strut 0.7, wheel 0.4; total 18.4. -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default>
    <joint armature="0.01" damping="0.5"/>
    <default class="robot"><geom contype="1" conaffinity="0" rgba="0.3 0.3 0.32 1"/></default>
  </default>
  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="-0.3 0.2 -1"/>
    <geom name="ground" type="plane" size="0 0 0.05" rgba="0.4 0.42 0.45 1" contype="1" conaffinity="1"/>
    <body name="chassis" pos="0 0 0.3">
      <inertial pos="0 0 0.02" mass="12" diaginertia="0.17 0.37 0.52"/>
      <geom class="robot" type="box" size="0.3 0.2 0.05" rgba="0.7 0.5 0.2 1"/>
      <body name="carriage_a" pos="0.25 0.25 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
        <joint name="sl_a_x" type="slide" axis="1 0 0" range="-0.08 0.08"/>
        <body name="strut_a" pos="0 0 -0.05">
          <inertial pos="0 0 -0.05" mass="0.7" diaginertia="0.001 0.001 0.0002"/>
          <joint name="sl_a_z" type="slide" axis="0 0 1" range="-0.06 0.06"/>
          <geom class="robot" type="box" size="0.02 0.02 0.05" pos="0 0 -0.05"/>
          <body name="wheel_a" pos="0 0 -0.12">
            <inertial pos="0 0 0" mass="0.4" diaginertia="0.000723333 0.00128 0.000723333"/>
            <joint name="spin_a" axis="0 1 0" damping="0.001"/>
            <geom class="robot" type="cylinder" size="0.08 0.025" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          </body>
        </body>
      </body>
      <body name="carriage_b" pos="0.25 -0.25 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
        <joint name="sl_b_x" type="slide" axis="1 0 0" range="-0.08 0.08"/>
        <body name="strut_b" pos="0 0 -0.05">
          <inertial pos="0 0 -0.05" mass="0.7" diaginertia="0.001 0.001 0.0002"/>
          <joint name="sl_b_z" type="slide" axis="0 0 1" range="-0.06 0.06"/>
          <geom class="robot" type="box" size="0.02 0.02 0.05" pos="0 0 -0.05"/>
          <body name="wheel_b" pos="0 0 -0.12">
            <inertial pos="0 0 0" mass="0.4" diaginertia="0.000723333 0.00128 0.000723333"/>
            <joint name="spin_b" axis="0 1 0" damping="0.001"/>
            <geom class="robot" type="cylinder" size="0.08 0.025" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          </body>
        </body>
      </body>
      <body name="carriage_c" pos="-0.25 0.25 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
        <joint name="sl_c_x" type="slide" axis="1 0 0" range="-0.08 0.08"/>
        <body name="strut_c" pos="0 0 -0.05">
          <inertial pos="0 0 -0.05" mass="0.7" diaginertia="0.001 0.001 0.0002"/>
          <joint name="sl_c_z" type="slide" axis="0 0 1" range="-0.06 0.06"/>
          <geom class="robot" type="box" size="0.02 0.02 0.05" pos="0 0 -0.05"/>
          <body name="wheel_c" pos="0 0 -0.12">
            <inertial pos="0 0 0" mass="0.4" diaginertia="0.000723333 0.00128 0.000723333"/>
            <joint name="spin_c" axis="0 1 0" damping="0.001"/>
            <geom class="robot" type="cylinder" size="0.08 0.025" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          </body>
        </body>
      </body>
      <body name="carriage_d" pos="-0.25 -0.25 -0.02">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
        <joint name="sl_d_x" type="slide" axis="1 0 0" range="-0.08 0.08"/>
        <body name="strut_d" pos="0 0 -0.05">
          <inertial pos="0 0 -0.05" mass="0.7" diaginertia="0.001 0.001 0.0002"/>
          <joint name="sl_d_z" type="slide" axis="0 0 1" range="-0.06 0.06"/>
          <geom class="robot" type="box" size="0.02 0.02 0.05" pos="0 0 -0.05"/>
          <body name="wheel_d" pos="0 0 -0.12">
            <inertial pos="0 0 0" mass="0.4" diaginertia="0.000723333 0.00128 0.000723333"/>
            <joint name="spin_d" axis="0 1 0" damping="0.001"/>
            <geom class="robot" type="cylinder" size="0.08 0.025" zaxis="0 1 0" rgba="0.1 0.1 0.1 1"/>
          </body>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
