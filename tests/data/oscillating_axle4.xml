<mujoco model="oscillating_axle4">
  <!-- A test vehicle (tests/test_passive_lift.py): four wheels, the front axle on a passive roll hinge (an oscillating axle), each leg a vertical lift slide; friction 1.5 so that the side slope tips it before it slides. -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <default><geom condim="3" friction="1.5 0.005 0.0001"/><joint armature="0.01" damping="0.5"/></default>
  <worldbody>
    <geom name="ground" type="plane" size="0 0 0.05"/>
    <body name="chassis" pos="0 0 0.4">
      <freejoint name="root"/>
      <inertial pos="0 0 0.03" mass="20" diaginertia="0.3 0.8 1.0"/>
      <geom type="box" size="0.4 0.2 0.06"/>
      <body name="front_axle" pos="0.3 0 -0.05">
        <inertial pos="0 0 0" mass="1.5" diaginertia="0.03 0.003 0.03"/>
        <joint name="axle_passive" axis="1 0 0" range="-0.4 0.4"/>
        <geom type="capsule" size="0.02" fromto="0 -0.28 0 0 0.28 0"/>
        <body name="fl_leg" pos="0 0.28 0">
          <inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.002 0.002 0.001"/>
          <joint name="front_left_lift" type="slide" axis="0 0 1" range="-0.1 0.1"/>
          <body name="fl_wheel" pos="0 0.04 -0.2">
            <inertial pos="0 0 0" mass="0.8" diaginertia="0.002 0.004 0.002"/>
            <joint name="front_left_wheel" axis="0 1 0" damping="0.001"/>
            <geom type="cylinder" size="0.12 0.03" zaxis="0 1 0"/>
          </body>
        </body>
        <body name="fr_leg" pos="0 -0.28 0">
          <inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.002 0.002 0.001"/>
          <joint name="front_right_lift" type="slide" axis="0 0 1" range="-0.1 0.1"/>
          <body name="fr_wheel" pos="0 -0.04 -0.2">
            <inertial pos="0 0 0" mass="0.8" diaginertia="0.002 0.004 0.002"/>
            <joint name="front_right_wheel" axis="0 1 0" damping="0.001"/>
            <geom type="cylinder" size="0.12 0.03" zaxis="0 1 0"/>
          </body>
        </body>
      </body>
      <body name="rl_leg" pos="-0.3 0.28 -0.05">
        <inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.002 0.002 0.001"/>
        <joint name="rear_left_lift" type="slide" axis="0 0 1" range="-0.1 0.1"/>
        <body name="rl_wheel" pos="0 0.04 -0.2">
          <inertial pos="0 0 0" mass="0.8" diaginertia="0.002 0.004 0.002"/>
          <joint name="rear_left_wheel" axis="0 1 0" damping="0.001"/>
          <geom type="cylinder" size="0.12 0.03" zaxis="0 1 0"/>
        </body>
      </body>
      <body name="rr_leg" pos="-0.3 -0.28 -0.05">
        <inertial pos="0 0 -0.1" mass="0.5" diaginertia="0.002 0.002 0.001"/>
        <joint name="rear_right_lift" type="slide" axis="0 0 1" range="-0.1 0.1"/>
        <body name="rr_wheel" pos="0 -0.04 -0.2">
          <inertial pos="0 0 0" mass="0.8" diaginertia="0.002 0.004 0.002"/>
          <joint name="rear_right_wheel" axis="0 1 0" damping="0.001"/>
          <geom type="cylinder" size="0.12 0.03" zaxis="0 1 0"/>
        </body>
      </body>
    </body>
  </worldbody>
</mujoco>
