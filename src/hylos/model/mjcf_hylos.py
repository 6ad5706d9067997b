"""The MJCF (MuJoCo XML) model of Hylos, generated from the same :class:`HylosParams`.

The body tree mirrors :mod:`hylos.model.hylos_closed_form` exactly, so the MuJoCo backend and
the closed form give the same :class:`~hylos.model.vehicle.ChainGeometry` (checked in
``tests/test_mujoco_backend.py``). Leg order FL, FR, RL, RR; ``s_x = (+1, +1, -1, -1)``,
``s_y = (+1, -1, +1, -1)``. Per leg (names as in the closed form)::

    platform (freejoint "root", frame = platform frame R, COM at its origin)
    └── {LEG}_link1   at the hip (s_x l_x, s_y l_y, 0);   hinge {LEG}_hip,  axis (0, -s_x, 0)
        └── {LEG}_link2   at (s_x l_1, 0, 0);             hinge {LEG}_knee, axis (0, -s_x, 0)
            └── {LEG}_steer  at (s_x l_2, 0, 0) = wheel centre; hinge {LEG}_steer, axis mu
                └── {LEG}_wheel  at the wheel centre;      hinge {LEG}_wheel, axis sigma

MuJoCo's ``qpos`` of each hinge *is* our joint value (alpha, beta, gamma, omega): the bodies are
laid out at alpha = beta = 0 (link 1 and link 2 collinear, pointing outward fore/aft, along
``s_x x``), so the nominal knee value beta = -pi/2 turns link 2 straight down. The steering and
wheel bodies are rotated so that their frame at zero steering and spin has the columns
``(e1, y, mu)`` of the closed form (e1 = y x mu forward, mu up along link 2): in those frames the
steering axis is local ``z`` and the wheel axis local ``y``.

Inertia (explicit ``<inertial>`` elements; the masses sit at the exact closed-form COM points):

* platform: ``m_platform`` at the origin, solid box 2 l_x x 2 l_y x platform_height;
* link 1 / link 2: ``m_link_1`` / ``m_link_2`` at the link midpoint, solid rod of radius
  :data:`LINK_RADIUS` along the link;
* steering body: 25 % of ``m_wheel`` at the wheel centre, solid sphere of radius
  :data:`STEER_RADIUS`;
* wheel body: 75 % of ``m_wheel`` at the wheel centre, solid disc of radius r_w and width
  ``wheel_width`` about the wheel axis.

Collision: robot geoms have ``contype=1 conaffinity=0`` and the ground ``contype=1
conaffinity=1``, so the robot touches the ground (and any terrain geom with ``conaffinity=1``)
but never itself. Actuator gains (:data:`LEG_KV`, :data:`WHEEL_KV`, :data:`STEER_KP`) and the
joint armature/damping are first guesses that the dynamic-simulation work may refine.
"""

from __future__ import annotations

import math

import mujoco

from hylos.model.hylos_closed_form import (
    JOINT_SLOTS,
    LEG_NAMES,
    SIGN_X,
    SIGN_Y,
    SUPPORT_CYCLE,
    WHEEL_BODY_SHARE,
)
from hylos.model.mujoco_vehicle import LegSpec, MujocoVehicle, VehicleSpec
from hylos.model.params import HylosParams
from hylos.model.vehicle import POSTURE, STEERING, WHEEL

#: radius of the link capsules (visual, contact and rod inertia) [m].
LINK_RADIUS = 0.015
#: radius of the sphere used for the steering body's inertia and visual [m].
STEER_RADIUS = 0.02
#: velocity-servo gain of the hip and knee actuators [N m s/rad].
LEG_KV = 100.0
#: velocity-servo gain of the wheel actuators [N m s/rad].
WHEEL_KV = 2.0
#: position-servo gain of the steering actuators [N m/rad].
STEER_KP = 20.0
#: rotor inertia added to every hinge (gearbox) [kg m^2].
ARMATURE = 0.01
#: viscous damping of hip, knee and steering hinges [N m s/rad].
JOINT_DAMPING = 0.05
#: viscous damping of the wheel hinges [N m s/rad].
WHEEL_DAMPING = 0.001


def _f(x: float) -> str:
    """A float written with full double precision (so MuJoCo reads back the same number)."""
    if x == 0.0:
        return "0"
    return repr(float(x))


def _v(*xs: float) -> str:
    return " ".join(_f(x) for x in xs)


def _box_inertia(m: float, a: float, b: float, c: float) -> tuple[float, float, float]:
    """Principal inertia [kg m^2] of a solid box of mass m and side lengths a, b, c (x, y, z)."""
    return (m * (b * b + c * c) / 12, m * (a * a + c * c) / 12, m * (a * a + b * b) / 12)


def _rod_inertia(m: float, length: float, radius: float) -> tuple[float, float, float]:
    """Principal inertia of a solid cylinder along local x (axial first)."""
    axial = m * radius**2 / 2
    transverse = m * (3 * radius**2 + length**2) / 12
    return (axial, transverse, transverse)


def _disc_inertia(m: float, radius: float, width: float) -> tuple[float, float, float]:
    """Principal inertia of a solid disc whose axis is local y."""
    transverse = m * (3 * radius**2 + width**2) / 12
    return (transverse, m * radius**2 / 2, transverse)


def hylos_mjcf(params: HylosParams | None = None) -> str:
    """MJCF text of Hylos built from ``params`` (defaults: ``HylosParams()``).

    Parameters
    ----------
    params : HylosParams, optional
        Dimensions [m], masses [kg], joint ranges [rad], speed limits [rad/s] and friction.

    Returns
    -------
    str
        A complete ``<mujoco>`` document: options, defaults, ground plane, light, the robot,
        one actuator per joint (``{joint}_act``) and a keyframe ``nominal`` (alpha = 0,
        beta = -pi/2, platform origin at height l_2 + r_w so the wheels touch z = 0).
    """
    p = params if params is not None else HylosParams()
    mw = p.m_wheel
    plat_i = _box_inertia(p.m_platform, 2 * p.l_x, 2 * p.l_y, p.platform_height)
    link1_i = _rod_inertia(p.m_link_1, p.l_1, LINK_RADIUS)
    link2_i = _rod_inertia(p.m_link_2, p.l_2, LINK_RADIUS)
    m_steer = (1 - WHEEL_BODY_SHARE) * mw
    m_wheel = WHEEL_BODY_SHARE * mw
    steer_i = 0.4 * m_steer * STEER_RADIUS**2
    wheel_i = _disc_inertia(m_wheel, p.r_w, p.wheel_width)

    legs: list[str] = []
    for leg, sx, sy in zip(LEG_NAMES, SIGN_X, SIGN_Y, strict=True):
        sx, sy = float(sx), float(sy)
        hinge = _v(0.0, -sx, 0.0)
        # steering/wheel frame in link-2 coordinates: columns (e1, y, mu) with mu = (-s_x, 0, 0)
        # and e1 = y x mu = (0, 0, s_x): a rotation about y by -s_x pi/2.
        half = -sx * math.pi / 4
        quat = _v(math.cos(half), 0.0, math.sin(half), 0.0)
        legs.append(
            f"""
      <body name="{leg}_link1" pos="{_v(sx * p.l_x, sy * p.l_y, 0.0)}">
        <inertial pos="{_v(sx * p.l_1 / 2, 0.0, 0.0)}" mass="{_f(p.m_link_1)}"
                  diaginertia="{_v(*link1_i)}"/>
        <joint name="{leg}_hip" class="leg" axis="{hinge}"
               range="{_v(p.alpha_min, p.alpha_max)}"/>
        <geom name="{leg}_link1_geom" class="robot" type="capsule" size="{_f(LINK_RADIUS)}"
              fromto="0 0 0 {_v(sx * p.l_1, 0.0, 0.0)}"/>
        <body name="{leg}_link2" pos="{_v(sx * p.l_1, 0.0, 0.0)}">
          <inertial pos="{_v(sx * p.l_2 / 2, 0.0, 0.0)}" mass="{_f(p.m_link_2)}"
                    diaginertia="{_v(*link2_i)}"/>
          <joint name="{leg}_knee" class="leg" axis="{hinge}"
                 range="{_v(p.beta_min, p.beta_max)}"/>
          <geom name="{leg}_link2_geom" class="robot" type="capsule" size="{_f(LINK_RADIUS)}"
                fromto="0 0 0 {_v(sx * p.l_2, 0.0, 0.0)}"/>
          <body name="{leg}_steer" pos="{_v(sx * p.l_2, 0.0, 0.0)}" quat="{quat}">
            <inertial pos="0 0 0" mass="{_f(m_steer)}" diaginertia="{_v(*[steer_i] * 3)}"/>
            <joint name="{leg}_steer" class="leg" axis="0 0 1"
                   range="{_v(p.steering_min, p.steering_max)}"/>
            <geom name="{leg}_steer_geom" class="visual" type="sphere"
                  size="{_f(STEER_RADIUS)}"/>
            <body name="{leg}_wheel">
              <inertial pos="0 0 0" mass="{_f(m_wheel)}" diaginertia="{_v(*wheel_i)}"/>
              <joint name="{leg}_wheel" class="wheel" axis="0 1 0"/>
              <geom name="{leg}_wheel_geom" class="robot" type="cylinder"
                    size="{_v(p.r_w, p.wheel_width / 2)}" zaxis="0 1 0" material="tyre"/>
            </body>
          </body>
        </body>
      </body>"""
        )

    actuators: list[str] = []
    for leg in LEG_NAMES:
        for slot in JOINT_SLOTS:
            joint = f"{leg}_{slot}"
            if slot in ("hip", "knee"):
                actuators.append(
                    f'    <velocity name="{joint}_act" joint="{joint}" kv="{_f(LEG_KV)}" '
                    f'ctrlrange="{_v(-p.leg_speed, p.leg_speed)}"/>'
                )
            elif slot == "steer":
                actuators.append(
                    f'    <position name="{joint}_act" joint="{joint}" kp="{_f(STEER_KP)}" '
                    f'ctrlrange="{_v(p.steering_min, p.steering_max)}"/>'
                )
            else:
                actuators.append(
                    f'    <velocity name="{joint}_act" joint="{joint}" kv="{_f(WHEEL_KV)}" '
                    f'ctrlrange="{_v(-p.wheel_speed, p.wheel_speed)}"/>'
                )

    key_qpos = [0.0, 0.0, p.l_2 + p.r_w, 1.0, 0.0, 0.0, 0.0] + [0.0, -math.pi / 2, 0.0, 0.0] * 4
    key_ctrl = [0.0] * (4 * len(JOINT_SLOTS))

    return f"""<mujoco model="{p.name}">
  <!-- Generated by hylos.model.mjcf_hylos.hylos_mjcf from HylosParams; do not edit by hand.
       Units SI, angles in radians. Leg order FL, FR, RL, RR. -->
  <compiler angle="radian" autolimits="true" inertiafromgeom="false"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>

  <visual>
    <global offwidth="1280" offheight="720"/>
  </visual>

  <asset>
    <texture name="grid" type="2d" builtin="checker" width="512" height="512"
             rgb1="0.35 0.38 0.42" rgb2="0.45 0.48 0.52"/>
    <material name="grid" texture="grid" texrepeat="8 8" reflectance="0.1"/>
    <material name="body" rgba="0.75 0.55 0.20 1"/>
    <material name="link" rgba="0.30 0.30 0.32 1"/>
    <material name="tyre" rgba="0.10 0.10 0.10 1"/>
  </asset>

  <default>
    <geom condim="3" friction="{_f(p.friction)} 0.005 0.0001"/>
    <default class="robot">
      <geom contype="1" conaffinity="0" material="link"/>
    </default>
    <default class="visual">
      <geom contype="0" conaffinity="0" group="1" material="link"/>
    </default>
    <default class="leg">
      <joint type="hinge" armature="{_f(ARMATURE)}" damping="{_f(JOINT_DAMPING)}"/>
    </default>
    <default class="wheel">
      <joint type="hinge" armature="{_f(ARMATURE)}" damping="{_f(WHEEL_DAMPING)}"/>
    </default>
  </default>

  <worldbody>
    <light name="sun" directional="true" pos="0 0 5" dir="-0.3 0.2 -1" diffuse="0.8 0.8 0.8"/>
    <geom name="ground" type="plane" size="0 0 0.05" material="grid"
          contype="1" conaffinity="1"/>
    <body name="platform">
      <freejoint name="root"/>
      <inertial pos="0 0 0" mass="{_f(p.m_platform)}" diaginertia="{_v(*plat_i)}"/>
      <geom name="platform_geom" class="robot" type="box" material="body"
            size="{_v(p.l_x, p.l_y, p.platform_height / 2)}"/>{"".join(legs)}
    </body>
  </worldbody>

  <actuator>
{chr(10).join(actuators)}
  </actuator>

  <keyframe>
    <key name="nominal" qpos="{_v(*key_qpos)}" ctrl="{_v(*key_ctrl)}"/>
  </keyframe>
</mujoco>
"""


def hylos_vehicle_spec(params: HylosParams | None = None) -> VehicleSpec:
    """The :class:`VehicleSpec` reading Hylos out of :func:`hylos_mjcf`.

    Legs FL, FR, RL, RR with slots (hip, knee, steer, wheel), nominal alpha = 0, beta = -pi/2,
    the closed form's support cycle and friction, and the closed form's speed limits (the
    steering actuator is a position servo, so its limit ``steering_speed`` is given here).
    """
    p = params if params is not None else HylosParams()
    legs = tuple(
        LegSpec(
            name=leg,
            joints=tuple(f"{leg}_{slot}" for slot in JOINT_SLOTS),
            roles=(POSTURE, POSTURE, STEERING, WHEEL),
            wheel_body=f"{leg}_wheel",
            wheel_radius=p.r_w,
            nominal=(0.0, -math.pi / 2, 0.0, 0.0),
            qdot_max=(p.leg_speed, p.leg_speed, p.steering_speed, p.wheel_speed),
        )
        for leg in LEG_NAMES
    )
    return VehicleSpec(
        platform="platform",
        legs=legs,
        name=p.name,
        support_cycle=SUPPORT_CYCLE,
        friction=p.friction,
        friction_source="parameters",
    )


def hylos_mujoco_vehicle(params: HylosParams | None = None) -> MujocoVehicle:
    """Hylos on the generic MuJoCo backend, built from :func:`hylos_mjcf` of ``params``."""
    xml = hylos_mjcf(params)
    model = mujoco.MjModel.from_xml_string(xml)
    return MujocoVehicle(model, hylos_vehicle_spec(params), xml=xml)
