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


def straight_leg_urdf() -> str:
    """A 28.4 kg URDF quadruped (REP-105 frames, ``left_front_abad_joint`` ... names) whose
    legs hang straight at the zero pose: abduction (x) + hip (y) + knee (y) + wheel (r 0.07 m),
    thigh and shank 0.2 m; a singular nominal posture (the knee straight)."""

    def link(name, m, xyz="0 0 0", coll=""):
        i = max(1e-4, m * 0.002)
        return (
            f'<link name="{name}"><inertial><origin xyz="{xyz}"/><mass value="{m}"/>'
            f'<inertia ixx="{i}" iyy="{i}" izz="{i}" ixy="0" ixz="0" iyz="0"/></inertial>'
            f"{coll}</link>\n"
        )

    def joint(name, typ, parent, child, xyz, axis, lim=None):
        limit = (
            f'<limit lower="{lim[0]}" upper="{lim[1]}" effort="100" velocity="1.0"/>'
            if lim
            else '<limit effort="30" velocity="10"/>'
        )
        return (
            f'<joint name="{name}" type="{typ}"><parent link="{parent}"/><child link="{child}"/>'
            f'<origin xyz="{xyz}"/><axis xyz="{axis}"/>{limit}</joint>\n'
        )

    tyre = (
        '<collision><origin rpy="1.5707963267948966 0 0"/>'
        '<geometry><cylinder radius="0.07" length="0.05"/></geometry></collision>'
    )
    out = ['<?xml version="1.0"?>\n<robot name="straight4">\n<link name="base_footprint"/>\n']
    out.append(
        '<link name="base_link"><inertial><origin xyz="0 0 0"/><mass value="18"/>'
        '<inertia ixx="0.255" iyy="0.75" izz="0.975" ixy="0" ixz="0" iyz="0"/></inertial>'
        '<collision><geometry><box size="0.7 0.4 0.1"/></geometry></collision></link>\n'
    )
    out.append(
        joint("base_footprint_joint", "fixed", "base_footprint", "base_link", "0 0 0.52", "0 0 1")
    )
    for fb, x in (("front", 0.3), ("rear", -0.3)):
        for lr, y in (("left", 0.2), ("right", -0.2)):
            p = f"{lr}_{fb}"
            out.append(link(f"{p}_abad_link", 0.6))
            out.append(
                joint(f"{p}_abad_joint", "revolute", "base_link", f"{p}_abad_link",
                      f"{x} {y} -0.05", "1 0 0", (-0.4, 0.4))
            )  # fmt: skip
            out.append(link(f"{p}_thigh_link", 0.8, "0 0 -0.1"))
            out.append(
                joint(f"{p}_hip_joint", "revolute", f"{p}_abad_link", f"{p}_thigh_link",
                      "0 0 0", "0 1 0", (-1.2, 1.2))
            )  # fmt: skip
            out.append(link(f"{p}_shin_link", 0.5, "0 0 -0.1"))
            out.append(
                joint(f"{p}_knee_joint", "revolute", f"{p}_thigh_link", f"{p}_shin_link",
                      "0 0 -0.2", "0 1 0", (-2.2, 2.2))
            )  # fmt: skip
            out.append(link(f"{p}_wheel_link", 0.7, "0 0 0", tyre))
            out.append(
                joint(f"{p}_wheel_joint", "continuous", f"{p}_shin_link", f"{p}_wheel_link",
                      "0 0 -0.2", "0 1 0")
            )  # fmt: skip
    out.append("</robot>\n")
    return "".join(out)
