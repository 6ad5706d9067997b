"""Vehicle files written by the tests (not in the repo's zoo): classes users bring."""

from __future__ import annotations

WHEEL_RADIUS = 0.075
LEGS = {
    "LF": (0.3, 0.18, 1),
    "RF": (0.3, -0.18, -1),
    "LH": (-0.3, 0.18, 1),
    "RH": (-0.3, -0.18, -1),
}


def three_joint_mjcf(hfe: float, kfe: float) -> str:
    """A 33.4 kg four-wheeler with ANYmal-style names (LF_HAA about x, LF_HFE and LF_KFE about
    y, LF_WHEEL), its nominal posture in a ``home`` keyframe (hfe, kfe) [rad]."""
    legs = []
    for n, (x, y, s) in LEGS.items():
        legs.append(
            f"""<body name="{n}_hip" pos="{x} {y} 0">
        <inertial pos="0 0 0" mass="0.5" diaginertia="0.0005 0.0005 0.0005"/>
        <joint name="{n}_HAA" axis="1 0 0" range="-0.6 0.6"/>
        <body name="{n}_thigh" pos="0 {0.05 * s} 0">
          <inertial pos="0 0 -0.1" mass="0.7" diaginertia="0.002 0.002 0.0002"/>
          <joint name="{n}_HFE" axis="0 1 0" range="-1.5 1.5"/>
          <body name="{n}_shank" pos="0 0 -0.22">
            <inertial pos="0 0 -0.1" mass="0.4" diaginertia="0.001 0.001 0.0001"/>
            <joint name="{n}_KFE" axis="0 1 0" range="-2.5 2.5"/>
            <body name="{n}_wheel_link" pos="0 {0.03 * s} -0.22">
              <inertial pos="0 0 0" mass="0.5" diaginertia="0.0008 0.0015 0.0008"/>
              <joint name="{n}_WHEEL" axis="0 1 0"/>
              <geom name="{n}_tyre" type="cylinder" size="{WHEEL_RADIUS} 0.025" zaxis="0 1 0"
                    friction="0.6 0.005 0.0001"/>
            </body>
          </body>
        </body>
      </body>"""
        )
    home = " ".join(f"0 {hfe} {kfe} 0" for _ in LEGS)
    return f"""<mujoco model="threejoint">
  <compiler angle="radian" autolimits="true"/>
  <worldbody>
    <geom name="floor" type="plane" size="0 0 0.05"/>
    <body name="trunk" pos="0 0 0.5">
      <freejoint/>
      <inertial pos="0.02 0 0" mass="25" diaginertia="0.3 0.8 0.9"/>
      <geom type="box" size="0.35 0.15 0.06" contype="0" conaffinity="0"/>
      {"".join(legs)}
    </body>
  </worldbody>
  <keyframe><key name="home" qpos="0 0 0.5 1 0 0 0 {home}"/></keyframe>
</mujoco>
"""
