"""The dynamic engine: a wheel-legged vehicle on a terrain in MuJoCo, with Hylos-like actuators,
simulated sensors, the posture controller in the loop, safety checks, faults and video.

Building (:func:`build_simulation_model`): the vehicle's MJCF (e.g.
:func:`hylos.model.mjcf_hylos.hylos_mjcf`) is parsed into an ``MjSpec``; the terrain replaces
the flat ground (:mod:`hylos.sim.mujoco_terrain`); actuators become Hylos-like servos and the
contact/solver settings of :mod:`hylos.sim.mujoco_settings` are applied; every wheel gets a
MuJoCo ``contact`` sensor (net force, world frame) and, by default, a *sphere* collision geom of
the wheel radius (``wheel_collision="sphere"``; the model's own cylinder becomes visual only).
A sphere touches a surface straight below its centre along the normal, as the zero-width disk of
the kinetostatic model does when the wheel plane contains the normal: with the 3 cm cylinder the
support would jump to the tyre's outer edge as soon as the platform rolls, moving the side-slope
tip-over angle of the nominal Hylos from 35.1 to about 37.8 deg. ``"cylinder"`` keeps the model's
geometry.

Actuators (as on Hylos): hip and knee take a joint *rate* command [rad/s], limited to the speed
limit, and hold position under load (``intvelocity``); steering takes an angle (position servo);
wheels take a rate (``intvelocity`` rate servo, so a zero command brakes).

Sensors: a two-axis inclinometer (roll and pitch of the platform relative to gravity, with
white noise and a bias; seeded), joint encoders (optionally quantised), and per-wheel contact
forces (the contact sensors, read as one array: no Python loop over contacts). For the log,
frame sensors copy the wheel and platform frames and the vehicle's centre of mass into the
same sensordata row, in the same forward pass.

Loop (:class:`MujocoSimulation`): physics at ``timestep`` (2 ms), log samples at ``log_rate``,
the controller at its rate (10 Hz) on the simulated sensors. The physics between two events
(control tick, video frame, end) is one ``mujoco.rollout`` call on the simulation's own
mjData, which records every step's state and sensordata in C and leaves mjData exactly where
``mj_step(..., nstep=k)`` would (bitwise, warm start included); the log samples inside the
stretch, their roll/pitch limit check and the wheel-load sums of the default filter
(``SensorConfig.wheel_load_filter = "mean"``: the controller gets the contact sensors' mean
over the control period) are then read from those rows. Python runs once per control period.

Safety: a run ends cleanly, with the reason, when the true stability margin m_s (Eq. 10, from
the true contact points and centre of mass) stays below 0 for ``tipover_hold`` seconds, or when
|roll| or |pitch| passes its limit. MuJoCo's divergence warnings (bad qacc/qpos/qvel) raise
:class:`~hylos.errors.SimulationError` (MuJoCo would otherwise reset the state silently).

Faults (:class:`FaultConfig`): inclinometer noise/bias, a leg actuator stuck or slowed, a hole
in the terrain (a wheel losing contact), a payload mass offset; each run records the list.
"""

from __future__ import annotations

import math
import os
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Protocol

import numpy as np

os.environ.setdefault("MUJOCO_GL", "egl")

import mujoco  # noqa: E402  (MUJOCO_GL must be set before the import)
import mujoco.rollout  # noqa: E402

from hylos.criteria.stability import stability_margin, tipover_angles  # noqa: E402
from hylos.errors import InvalidParameterError, SimulationError  # noqa: E402
from hylos.kinetostatics.statics import GRAVITY  # noqa: E402
from hylos.limits import check_run_size
from hylos.model.vehicle import POSTURE, STEERING, WHEEL, Vehicle  # noqa: E402
from hylos.posture.placement import Pose, place_on_terrain  # noqa: E402
from hylos.sim.ground_contact import INVALID, GroundContactMonitor  # noqa: E402
from hylos.sim.margin_jit import compiled_margin, margin_kernel  # noqa: E402
from hylos.sim.mujoco_settings import (  # noqa: E402
    ActuatorSettings,
    ContactSettings,
    TyreSettings,
    apply_actuator_settings,
    apply_contact_settings,
)
from hylos.sim.mujoco_terrain import add_terrain  # noqa: E402
from hylos.terrain.base import Terrain  # noqa: E402
from hylos.terrain.heightfield import HeightfieldTerrain, with_hole  # noqa: E402

CONTROLLER_MODES = ("none", "suboptimal", "optimal")
WHEEL_COLLISIONS = ("sphere", "cylinder")
#: how the contact-force sensors are read at a control tick (:class:`SensorConfig`).
WHEEL_LOAD_FILTERS = ("mean", "instant")
_DIVERGENCE = (
    mujoco.mjtWarning.mjWARN_BADQACC,
    mujoco.mjtWarning.mjWARN_BADQPOS,
    mujoco.mjtWarning.mjWARN_BADQVEL,
)
_DIV0, _DIV1, _DIV2 = (int(k) for k in _DIVERGENCE)
_CAPACITY = (mujoco.mjtWarning.mjWARN_CONTACTFULL, mujoco.mjtWarning.mjWARN_CNSTRFULL)


# --- configuration ----------------------------------------------------------------------------
@dataclass(frozen=True)
class SensorConfig:
    """The simulated sensors of a healthy robot.

    inclinometer_noise : standard deviation of white noise on roll and pitch [rad].
    inclinometer_bias : (roll, pitch) constant offsets [rad].
    encoder_resolution : quantisation step of the joint encoders [rad]; 0 = exact.
    wheel_load_filter : how the contact-force sensors are read at a control tick:
        ``"mean"`` (default) the average of the sensor over the control period, accumulated
        at every physics step (a load cell behind an anti-aliasing filter / integrating ADC:
        impacts and the contact solver's step-to-step chatter, up to 250 Hz at 2 ms, are
        averaged instead of aliased into the 10 Hz loop); ``"instant"`` one sample at the tick.
    """

    inclinometer_noise: float = math.radians(0.1)
    inclinometer_bias: tuple[float, float] = (0.0, 0.0)
    encoder_resolution: float = 0.0
    wheel_load_filter: str = "mean"

    def __post_init__(self) -> None:
        if self.wheel_load_filter not in WHEEL_LOAD_FILTERS:
            raise InvalidParameterError(
                f"wheel_load_filter {self.wheel_load_filter!r}; choose one of "
                f"{', '.join(WHEEL_LOAD_FILTERS)}"
            )


#: bounds of the fault settings: a payload heavier than this [kg] or farther from the platform
#: origin than this [m] is not a fault of a rover but a typing error
MAX_PAYLOAD_MASS = 1000.0
MAX_FAULT_DISTANCE = 10.0


@dataclass(frozen=True)
class FaultConfig:
    """Faults injected in one run (all off by default).

    inclinometer_noise, inclinometer_bias : added to the sensor's own [rad].
    stuck_joints : joint names whose actuator holds its position from ``start_time`` on.
    slowed_joints : (joint name, factor in (0, 1)) pairs: commanded rates and speed limit times
        the factor from ``start_time`` on.
    hole : (x, y, radius, depth) [m] of a pit cut into the (heightfield) terrain.
    payload_mass, payload_offset : a point mass [kg] at an offset [m] in the platform frame, not
        known to the controller.
    """

    inclinometer_noise: float = 0.0
    inclinometer_bias: tuple[float, float] = (0.0, 0.0)
    stuck_joints: tuple[str, ...] = ()
    slowed_joints: tuple[tuple[str, float], ...] = ()
    hole: tuple[float, float, float, float] | None = None
    payload_mass: float = 0.0
    payload_offset: tuple[float, float, float] = (0.0, 0.0, 0.0)
    start_time: float = 0.0

    def __post_init__(self) -> None:
        def finite(label: str, values, low: float | None = None, high: float | None = None):
            for v in values:
                ok = isinstance(v, (int, float)) and not isinstance(v, bool) and math.isfinite(v)
                if not ok or (low is not None and v < low) or (high is not None and v > high):
                    rng = f"in [{low:g}, {high:g}]" if high is not None else f">= {low:g}"
                    raise InvalidParameterError(
                        f"fault {label} = {v!r}: must be a finite number "
                        + (rng if low is not None else "")
                    )

        finite("inclinometer_noise [rad]", [self.inclinometer_noise], 0.0, math.pi / 2)
        if len(self.inclinometer_bias) != 2:
            raise InvalidParameterError(
                f"fault inclinometer_bias = {self.inclinometer_bias!r}: need [roll, pitch] [rad]"
            )
        finite("inclinometer_bias [rad]", self.inclinometer_bias, -math.pi / 2, math.pi / 2)
        finite("start_time [s]", [self.start_time], 0.0)
        finite("payload_mass [kg]", [self.payload_mass], 0.0, MAX_PAYLOAD_MASS)
        if len(self.payload_offset) != 3:
            raise InvalidParameterError(
                f"fault payload_offset = {self.payload_offset!r}: need [x, y, z] [m] (platform)"
            )
        finite("payload_offset [m]", self.payload_offset, -MAX_FAULT_DISTANCE, MAX_FAULT_DISTANCE)
        if self.hole is not None:
            if len(self.hole) != 4:
                raise InvalidParameterError(
                    f"fault hole = {self.hole!r}: need [x, y, radius, depth] [m]"
                )
            x, y, r, d = self.hole
            finite("hole position [m]", [x, y], -1e6, 1e6)
            finite("hole radius [m]", [r], 1e-4, MAX_FAULT_DISTANCE)
            finite("hole depth [m]", [d], 0.0, MAX_FAULT_DISTANCE)

    def active(self) -> list[str]:
        """Human-readable list of the active faults (empty when healthy)."""
        out = []
        if self.inclinometer_noise > 0:
            out.append(f"inclinometer noise {math.degrees(self.inclinometer_noise):.2f} deg")
        if any(b != 0 for b in self.inclinometer_bias):
            r, p = (math.degrees(b) for b in self.inclinometer_bias)
            out.append(f"inclinometer bias roll {r:+.2f} deg, pitch {p:+.2f} deg")
        for j in self.stuck_joints:
            out.append(f"actuator {j} stuck from t = {self.start_time:g} s")
        for j, f in self.slowed_joints:
            out.append(f"actuator {j} slowed to {100 * f:.0f}% from t = {self.start_time:g} s")
        if self.hole is not None:
            x, y, r, d = self.hole
            out.append(f"hole at ({x:g}, {y:g}) m, radius {r:g} m, depth {d:g} m")
        if self.payload_mass > 0:
            out.append(
                f"payload {self.payload_mass:g} kg at {tuple(self.payload_offset)} m (platform)"
            )
        return out


@dataclass(frozen=True)
class SafetyLimits:
    """When a run is stopped as a tip-over: m_s < 0 held for ``tipover_hold`` [s], or an
    attitude angle past its limit [rad], or fewer than ``min_wheels_on_ground`` wheels touching
    the ground for ``ground_contact_hold`` [s]; and when it is stopped as *invalid*: the wheels
    carrying less than half the weight for ``ground_contact_hold`` (in the air, or resting on
    the body: its numbers are not those of a vehicle on wheels; that stop is always made). See
    :class:`~hylos.sim.ground_contact.GroundContactMonitor`."""

    max_roll: float = math.radians(60.0)
    max_pitch: float = math.radians(60.0)
    tipover_hold: float = 0.2
    stop_on_tipover: bool = True
    ground_contact_hold: float = 0.5
    min_wheels_on_ground: int = 3

    def __post_init__(self) -> None:
        for label in ("max_roll", "max_pitch"):
            v = getattr(self, label)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 < v <= math.pi):
                raise InvalidParameterError(f"safety {label} = {v!r} rad: must be in (0, pi]")
        for label in ("tipover_hold", "ground_contact_hold"):
            v = getattr(self, label)
            if not (isinstance(v, (int, float)) and math.isfinite(v) and 0 <= v <= 60):
                raise InvalidParameterError(f"safety {label} = {v!r} s: must be in [0, 60] s")
        n = self.min_wheels_on_ground
        if isinstance(n, bool) or not isinstance(n, int) or not 1 <= n <= 64:
            raise InvalidParameterError(
                f"safety min_wheels_on_ground = {n!r}: must be an integer in [1, 64] (default 3)"
            )


@dataclass(frozen=True)
class SimConfig:
    """One dynamic run.

    duration [s]; speed: forward speed command [m/s]; control_rate, log_rate [Hz];
    start_xy [m], yaw [rad]: initial placement (z, pitch, roll solved on the terrain);
    tyre: compliant tyres (:class:`~hylos.sim.mujoco_settings.TyreSettings`), None: MuJoCo's
    stiff contacts of ``contact``;
    settle_time [s]: braked rest before t = 0 (not logged); speed_ramp [s]: time to reach the
    speed; seed: sensor noise.
    """

    duration: float = 5.0
    speed: float = 0.0
    control_rate: float = 10.0
    log_rate: float = 50.0
    start_xy: tuple[float, float] = (0.0, 0.0)
    yaw: float = 0.0
    settle_time: float = 0.3
    speed_ramp: float = 0.5
    seed: int = 0
    sensors: SensorConfig = field(default_factory=SensorConfig)
    faults: FaultConfig = field(default_factory=FaultConfig)
    safety: SafetyLimits = field(default_factory=SafetyLimits)
    contact: ContactSettings = field(default_factory=ContactSettings)
    actuators: ActuatorSettings = field(default_factory=ActuatorSettings)
    wheel_collision: str = "sphere"
    tyre: TyreSettings | None = None

    def __post_init__(self) -> None:
        for label in ("duration", "control_rate", "log_rate"):
            v = getattr(self, label)
            if not (math.isfinite(v) and v > 0):
                raise InvalidParameterError(f"{label} = {v!r}: must be a finite number > 0")
        for label in ("settle_time", "speed_ramp"):
            v = getattr(self, label)
            if not (math.isfinite(v) and v >= 0):
                raise InvalidParameterError(f"{label} = {v!r}: must be a finite number >= 0")
        if not math.isfinite(self.speed):
            raise InvalidParameterError(f"speed = {self.speed!r}: must be finite [m/s]")
        check_run_size(
            self.duration, self.contact.timestep, self.log_rate, settle_time=self.settle_time
        )  # hylos.limits: steps and log rows bounded before anything is allocated
        if self.wheel_collision not in WHEEL_COLLISIONS:
            raise InvalidParameterError(
                f"wheel_collision {self.wheel_collision!r}; choose one of "
                f"{', '.join(WHEEL_COLLISIONS)}"
            )


@dataclass(frozen=True)
class VideoConfig:
    """Headless MP4 output: ``path``, frame size [px], frames per second, camera distance [m]."""

    path: str | Path
    width: int = 320
    height: int = 240
    fps: float = 25.0
    distance: float = 1.8
    azimuth: float = 135.0
    elevation: float = -25.0


# --- controller interface ---------------------------------------------------------------------
@dataclass(frozen=True)
class Measurement:
    """What the controller sees at a control instant.

    t [s]; roll, pitch: inclinometer [rad] (REP-103, relative to gravity); q: encoders
    (n_legs, n_joints) [rad]; speed: the forward speed command [m/s] at this instant;
    wheel_load: (n_legs,) contact-sensor force of the ground on each wheel along the platform's
    z axis [N] (0 for a wheel in the air).
    """

    t: float
    roll: float
    pitch: float
    q: np.ndarray
    speed: float
    wheel_load: np.ndarray | None = None


class Controller(Protocol):
    """A posture controller: ``command(measurement)`` -> (n_legs, n_joints) joint commands.

    Posture and wheel slots are rates [rad/s], steering slots angles [rad], inert slots ignored.
    A controller with a ``reset()`` method has it called at the start of every run (so that
    repeated runs of one simulation are identical).
    """

    name: str

    def command(self, m: Measurement) -> np.ndarray: ...


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (np.cross costs ~20 us per call on small arrays)."""
    a, b = np.broadcast_arrays(a, b)
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def wheel_rate_signs(vehicle: Vehicle) -> np.ndarray:
    """(n_legs,) +1/-1: the sign of wheel rate that drives each wheel forward (+x) at nominal.

    A wheel rolling forward on flat ground needs omega x (-r_w z) = -v x, i.e. an angular
    velocity +v/r_w about +y; the sign is that of the wheel axis' y component.
    """
    axis = vehicle.chain(vehicle.q_nominal).wheel_axis
    s = np.sign(axis[:, 1])
    s[s == 0] = 1.0
    return s


class RigidController:
    """The rigid nominal posture: legs and steering held, wheels at speed/r_w (no posture control).

    The joint set-points are those at the first call (the posture the run starts with).
    """

    name = "none"

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self._signs = wheel_rate_signs(vehicle)
        self._steer0: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the held set-points (taken again at the next run's first call)."""
        self._steer0 = None

    def command(self, m: Measurement) -> np.ndarray:
        v = self.vehicle
        if self._steer0 is None:
            self._steer0 = m.q.copy()
        out = np.zeros_like(m.q)
        steer = v.role_mask(STEERING)
        out[steer] = self._steer0[steer]
        wheel = v.role_mask(WHEEL)
        out[wheel] = (m.speed / v.wheel_radius * self._signs)[np.any(wheel, axis=1)]
        return out


class SimpleSuboptimalController:
    """A compact sub-optimal posture controller (Eqs. 24, 26-28 with a simplified Eq. 22).

    Stand-in for the controller of :mod:`hylos.control` when it is not available. Target
    (Section 5): roll 0, pitch ``pitch_target``, z_g = ``z_g_target`` (default: the nominal
    posture's), wheelbases from Eq. (28). Measured posture: roll and pitch from the inclinometer,
    z_g and x_i from the encoders (contacts straight below the wheel centres, the paper's
    simplified model over the average contact plane). Posture rates ``pdot = K (p* - p)``
    (Eq. 24) become per-leg contact velocities in the platform frame::

        z_i' = -(v_z + (omega x r_i)_z),  v_z = -z_g' (Eq. 26),  omega = (roll', pitch', 0)
        x_i' = K_x (x_i* - x_i)

    and joint rates by the least-squares inverse of each leg's posture Jacobian (rows x, z of
    d(wheel centre)/dq, from the joint screws of the vehicle's chain geometry). All legs'
    rates are scaled by one factor so none exceeds its speed limit; wheel rates follow
    Eq. (17): ``(v + x_i')/r_w``.

    A rigid platform on four stiff legs rests on a diagonal when the terrain is twisted (one
    wheel in the air); the posture vector (roll, pitch, z_g) cannot see that mode. With
    ``k_twist > 0`` and a four-wheel vehicle, the measured wheel loads feed back on the twist
    mode ``w = (+1, -1, -1, +1)/2`` (FL, FR, RL, RR): ``z_i' += k_twist w_i (w . f)/(m g)`` [m/s],
    which lifts the overloaded diagonal and lowers the other until the loads balance (a load
    balancing term of our own; the paper's simulator had compliant wheel-soil contacts instead).
    """

    name = "suboptimal"

    def __init__(
        self,
        vehicle: Vehicle,
        gains: Sequence[float] = (4.0, 4.0, 2.0, 1.0),
        pitch_target: float = 0.0,
        z_g_target: float | None = None,
        k_twist: float = 0.3,
    ) -> None:
        from hylos.posture.suboptimal import suboptimal_wheelbases

        self.vehicle = vehicle
        self.k_roll, self.k_pitch, self.k_z, self.k_x = (float(g) for g in gains)
        self._posture = vehicle.role_mask(POSTURE)
        self._wheel = vehicle.role_mask(WHEEL)
        self._steer = vehicle.role_mask(STEERING)
        self._signs = wheel_rate_signs(vehicle)
        self._rw = vehicle.wheel_radius
        c0 = self._contacts(vehicle.q_nominal[None])[0]
        self.z_g_target = float(c0[:, 2].mean()) if z_g_target is None else float(z_g_target)
        self.pitch_target = float(pitch_target)
        self.x_target = suboptimal_wheelbases(c0[:, 0], self.z_g_target, self.pitch_target)
        self._qmax = vehicle.qdot_max
        self._lim = np.where(self._posture, self._qmax, np.inf)
        self._slots = [j for j in range(vehicle.n_joints) if np.any(self._posture[:, j])]
        self._slide = np.asarray(vehicle.chain(vehicle.q_nominal).joint_is_slide, dtype=bool)
        self._wheel_rows = np.any(self._wheel, axis=1)
        self._steer0: np.ndarray | None = None
        self.k_twist = float(k_twist)
        self._weight = vehicle.total_mass * GRAVITY
        self._twist = self._twist_mode(vehicle)

    @staticmethod
    def _twist_mode(vehicle: Vehicle) -> np.ndarray | None:
        """(+1, -1, -1, +1)/2 in the legs' order for a 4-wheel vehicle (signs of x_i y_i)."""
        if vehicle.n_legs != 4:
            return None
        c = vehicle.chain(vehicle.q_nominal).wheel_center
        w = np.sign(c[:, 0] * c[:, 1])
        return w / 2 if np.all(w != 0) and w.sum() == 0 else None

    def reset(self) -> None:
        """Forget the held steering set-points (taken again at the next run's first call)."""
        self._steer0 = None

    def _contacts(self, q: np.ndarray) -> np.ndarray:
        c = self.vehicle.chain(q).wheel_center.copy()
        c[..., 2] -= self._rw
        return c

    def command(self, m: Measurement) -> np.ndarray:
        q = m.q
        if self._steer0 is None:
            self._steer0 = q.copy()
        chain = self.vehicle.chain(q)
        r = chain.wheel_center.copy()
        r[:, 2] -= self._rw
        # posture Jacobian d(wheel centre)/dq of each leg: axis x (centre - anchor) for a hinge,
        # the axis for a slide (platform frame), rows x and z, posture slots only
        slots = self._slots
        axis = chain.joint_axis[:, slots]
        lever = chain.wheel_center[:, None, :] - chain.joint_anchor[:, slots]
        col = np.where(self._slide[:, slots, None], axis, _cross(axis, lever))
        col = col * self._posture[:, slots, None]
        jac = np.swapaxes(col[..., [0, 2]], -1, -2)  # (n, 2, len(slots))
        # Eq. (24): posture rates
        roll_dot = self.k_roll * (0.0 - m.roll)
        pitch_dot = self.k_pitch * (self.pitch_target - m.pitch)
        z_g = r[:, 2].mean()
        zg_dot = self.k_z * (self.z_g_target - z_g)
        x_dot = self.k_x * (self.x_target - r[:, 0])
        omega = np.array([roll_dot, pitch_dot, 0.0])
        v_z = -zg_dot  # Eq. (26)
        z_dot = -(v_z + omega[0] * r[:, 1] - omega[1] * r[:, 0])  # (omega x r)_z
        if self._twist is not None and self.k_twist > 0 and m.wheel_load is not None:
            z_dot = z_dot + self.k_twist * self._twist * (self._twist @ m.wheel_load) / self._weight
        target = np.stack([x_dot, z_dot], axis=-1)[..., None]
        jt = np.swapaxes(jac, -1, -2)
        qd = np.linalg.solve(jt @ jac + 1e-9 * np.eye(len(slots)), jt @ target)[..., 0]
        out = np.zeros_like(q)
        for a, j in enumerate(slots):
            out[:, j] = np.where(self._posture[:, j], qd[:, a], 0.0)
        ratio = np.max(np.abs(out) / self._lim)
        if ratio > 1:
            out[self._posture] /= ratio
            x_dot = x_dot / ratio
        out[self._steer] = self._steer0[self._steer]
        # the contact moves at x_dot relative to the platform: the wheel rolls by v + x_dot
        wheel_rate = (m.speed + x_dot) / self._rw * self._signs
        out[self._wheel] = wheel_rate[self._wheel_rows]
        return out


class PostureControllerAdapter:
    """Runs :class:`hylos.control.controller.PostureController` (Eq. 24, 22, 23) on the
    simulated sensors: inclinometer and encoders in, joint rates and steering angles out.

    The trajectory input is ``v_t = (speed, 0, 0)`` (straight ahead). The sensed wheel loads
    (``Measurement.wheel_load``, negative values read as 0) are passed on when the controller's
    load balancing uses them (``twist_gain > 0``; mind that the library's default k_w =
    0.01 m/s is unstable on MuJoCo's stiff contacts: :func:`make_controller` sets 0 unless told,
    and with tyres choose k_w by ``hylos.sim.mujoco_settings.stable_twist_gain``). ``last``
    keeps the last
    :class:`~hylos.control.controller.ControlCommand` (posture error, saturation flags).
    """

    def __init__(self, controller) -> None:
        from hylos.control.controller import SensorReading

        self._reading = SensorReading
        self.inner = controller
        self.vehicle = controller.vehicle
        self.name = (
            getattr(controller.target, "name", "posture") if controller.mode != "none" else "none"
        )
        self._steer = self.vehicle.role_mask(STEERING)
        self._steer_rows = np.any(self._steer, axis=1)
        target = controller.target
        self.pitch_target = float(getattr(target, "pitch", 0.0))
        self.last = None
        controller.reset()

    def reset(self) -> None:
        """Reset the library controller (steering memory, integral term, warm start)."""
        self.inner.reset()
        self.last = None

    def command(self, m: Measurement) -> np.ndarray:
        forces = None
        if m.wheel_load is not None and float(getattr(self.inner, "twist_gain", 0.0)) > 0:
            forces = np.maximum(np.asarray(m.wheel_load, dtype=float), 0.0)
        reading = self._reading(
            pitch=np.asarray(m.pitch),
            roll=np.asarray(m.roll),
            q=m.q,
            time=m.t,
            wheel_forces=forces,
        )
        cmd = self.inner.step(reading, np.array([m.speed, 0.0, 0.0]))
        self.last = cmd
        out = np.array(cmd.qdot, dtype=float)
        out[self._steer] = np.asarray(cmd.steering)[self._steer_rows]
        return out


def make_controller(mode: str, vehicle: Vehicle, *, rate_hz: float = 10.0, **kwargs) -> Controller:
    """The controller of a mode: "none" (rigid nominal), "suboptimal", "optimal".

    "suboptimal" is :class:`hylos.control.controller.PostureController` with its sub-optimal
    target (Eq. 28) when that module is importable, else :class:`SimpleSuboptimalController`;
    ``implementation="simple"`` forces the latter. "optimal" uses ``hylos.control``'s on-line
    optimal target (``OptimalTarget``) when it exists.

    The library controller's load balancing is off here (``twist_gain = 0``) unless
    ``twist_gain`` is given: on MuJoCo's stiff contacts (about 1.6e6 N/m per wheel) the
    library's default k_w = 0.01 m/s makes the twist loop unstable (loop gain
    ``k_w n k_c T / sum f`` about 50, stable below 2, :mod:`hylos.control.load_balance`), so a
    robot standing on flat ground rocks on its diagonals; scenarios choose it explicitly.
    """
    if mode not in CONTROLLER_MODES:
        raise InvalidParameterError(
            f"controller {mode!r} unknown; choose one of {', '.join(CONTROLLER_MODES)}"
        )
    if mode == "none":
        return RigidController(vehicle)
    implementation = kwargs.pop("implementation", "library")
    try:
        from hylos.control import controller as control
    except ImportError:  # pragma: no cover - the library ships hylos.control
        control = None
    if implementation != "simple" and control is not None:
        kwargs.setdefault("twist_gain", 0.0)
    if mode == "suboptimal":
        if implementation == "simple" or control is None:
            return SimpleSuboptimalController(vehicle, **kwargs)
        return PostureControllerAdapter(
            control.PostureController(vehicle, rate_hz=rate_hz, **kwargs)
        )
    target_cls = getattr(control, "OptimalTarget", None) if control is not None else None
    if target_cls is None:
        raise InvalidParameterError(
            "controller 'optimal' needs an on-line optimal posture target "
            "(hylos.control.controller.OptimalTarget), which this installation lacks; use "
            "'suboptimal' or 'none'"
        )
    target = (
        target_cls.for_vehicle(vehicle)
        if hasattr(target_cls, "for_vehicle")
        else target_cls(vehicle)
    )
    return PostureControllerAdapter(
        control.PostureController(vehicle, target=target, rate_hz=rate_hz, **kwargs)
    )


# --- model building -----------------------------------------------------------------------------
@dataclass(frozen=True)
class ModelMap:
    """Where the vehicle lives in the compiled model (ids and addresses; -1 for inert slots)."""

    platform_body: int
    root_body: int
    free_qpos: int
    free_dof: int
    joint_qpos: np.ndarray
    joint_dof: np.ndarray
    actuator: np.ndarray
    wheel_bodies: np.ndarray
    wheel_geoms: np.ndarray
    force_sensor_adr: np.ndarray
    terrain_geom: int
    #: sensordata addresses of the log's kinematics (``LOG_SENSORS``): per wheel body its
    #: origin (3) and frame axes (9, x then y then z axis = the columns of ``xmat``); the
    #: platform's frame axes (9); the whole vehicle's centre of mass (3), all in world
    wheel_pos_adr: np.ndarray
    wheel_axes_adr: np.ndarray
    platform_axes_adr: int
    com_adr: int


_AXIS_SENSORS = (
    ("xaxis", mujoco.mjtSensor.mjSENS_FRAMEXAXIS),
    ("yaxis", mujoco.mjtSensor.mjSENS_FRAMEYAXIS),
    ("zaxis", mujoco.mjtSensor.mjSENS_FRAMEZAXIS),
)


def _add_frame_sensors(spec: mujoco.MjSpec, prefix: str, body: str, *, position: bool) -> None:
    """Sensors copying a body frame's origin (``xpos``, if ``position``) and axes (the columns
    of ``xmat``) into sensordata, in world: MuJoCo computes them in the same forward pass as
    the contact-force sensors, so a logged sensordata row carries the kinematics of its own
    instant (the run loop logs whole rows, see :meth:`MujocoSimulation.run`)."""
    xbody = mujoco.mjtObj.mjOBJ_XBODY  # the body frame (mjOBJ_BODY would be the inertial frame)
    if position:
        spec.add_sensor(
            name=f"{prefix}_pos", type=mujoco.mjtSensor.mjSENS_FRAMEPOS, objtype=xbody, objname=body
        )
    for suffix, kind in _AXIS_SENSORS:
        spec.add_sensor(name=f"{prefix}_{suffix}", type=kind, objtype=xbody, objname=body)


def _add_log_sensors(spec: mujoco.MjSpec, vehicle: Vehicle, wheel_bodies: list[str]) -> None:
    for leg, body in zip(vehicle.leg_names, wheel_bodies, strict=True):
        _add_frame_sensors(spec, f"{leg}_wheel_log", body, position=True)


def _root_body_name(spec: mujoco.MjSpec, body: str) -> str:
    """The name of the top body (child of the world) above ``body``."""
    b = spec.body(body)
    while b.parent is not None and b.parent.name != "world":
        b = b.parent
    if not b.name:
        b.name = "vehicle_root"
    return b.name


def _collision_wheel_geoms(spec: mujoco.MjSpec, body_name: str) -> list:
    body = spec.body(body_name)
    return [g for g in body.geoms if g.contype or g.conaffinity]


def build_simulation_model(
    vehicle: Vehicle,
    xml: str,
    terrain: Terrain,
    *,
    platform_body: str = "platform",
    contact: ContactSettings | None = None,
    actuators: ActuatorSettings | None = None,
    wheel_collision: str = "sphere",
    faults: FaultConfig | None = None,
    tyre: TyreSettings | None = None,
) -> tuple[mujoco.MjModel, ModelMap, mujoco.MjSpec]:
    """Compile the vehicle on the terrain with Hylos-like actuators, sensors and settings.

    ``vehicle`` gives the joint names and roles, wheel radii and speed limits; ``xml`` is its
    MJCF (joint names as in ``vehicle.joint_names``). Returns (model, map, spec).
    """
    faults = faults if faults is not None else FaultConfig()
    spec = mujoco.MjSpec.from_string(xml)
    friction = float(vehicle.friction)
    add_terrain(spec, terrain, friction=friction)
    names = vehicle.joint_names
    roles = vehicle.joint_roles
    joints = {j.name for j in spec.joints}
    pairs, limits = [], {}
    for i in range(vehicle.n_legs):
        for j in range(vehicle.n_joints):
            if roles[i, j] in (POSTURE, STEERING, WHEEL):
                if names[i][j] not in joints:
                    raise InvalidParameterError(
                        f"joint {names[i][j]!r} of {vehicle.name!r} is not in the MJCF; its "
                        f"joints are: {', '.join(sorted(joints))}"
                    )
                pairs.append((names[i][j], str(roles[i, j])))
                limits[names[i][j]] = float(vehicle.qdot_max[i, j])
    apply_actuator_settings(spec, pairs, limits, actuators)
    # wheels: collision geom and contact sensor
    wheel_joint = {i: names[i][int(np.argmax(roles[i] == WHEEL))] for i in range(vehicle.n_legs)}
    body_of = {}
    for b in spec.bodies:
        for jt in b.joints:
            body_of[jt.name] = b.name
    wheel_geom_names = []
    for i in range(vehicle.n_legs):
        bname = body_of[wheel_joint[i]]
        geoms = _collision_wheel_geoms(spec, bname)
        if wheel_collision == "sphere":
            for g in geoms:
                g.contype = 0
                g.conaffinity = 0
            gname = f"{vehicle.leg_names[i]}_wheel_contact"
            spec.body(bname).add_geom(
                name=gname,
                type=mujoco.mjtGeom.mjGEOM_SPHERE,
                size=[float(vehicle.wheel_radius[i]), 0, 0],
                contype=1,
                conaffinity=0,
                group=3,
                rgba=[0, 0, 0, 0],
                friction=[friction, 0.005, 0.0001],
                mass=0.0,
            )
        else:
            if not geoms:
                raise InvalidParameterError(
                    f"wheel body {bname!r} has no colliding geom; use wheel_collision='sphere'"
                )
            gname = geoms[0].name
            if not gname:
                gname = geoms[0].name = f"{vehicle.leg_names[i]}_wheel_contact"
        wheel_geom_names.append(gname)
        spec.add_sensor(
            name=f"{vehicle.leg_names[i]}_contact_force",
            type=mujoco.mjtSensor.mjSENS_CONTACT,
            objtype=mujoco.mjtObj.mjOBJ_GEOM,
            objname=gname,
            intprm=[3, 3, 1],  # data found|force, reduce netforce, num 1
        )
    if spec.body(platform_body) is None:
        raise InvalidParameterError(f"platform body {platform_body!r} is not in the model")
    _add_log_sensors(spec, vehicle, [body_of[wheel_joint[i]] for i in range(vehicle.n_legs)])
    _add_frame_sensors(spec, "platform_log", platform_body, position=False)
    root_name = _root_body_name(spec, platform_body)
    spec.add_sensor(
        name="vehicle_com_log",
        type=mujoco.mjtSensor.mjSENS_SUBTREECOM,
        objtype=mujoco.mjtObj.mjOBJ_BODY,
        objname=root_name,
    )
    if faults.payload_mass > 0:
        # the inertial frame is given explicitly at the body origin: MjSpec's ipos defaults to
        # "undefined" (NaN), which the compiler replaces by the body's pos, i.e. the mass would
        # sit at twice the offset from the platform origin
        spec.body(platform_body).add_body(
            name="payload",
            pos=list(faults.payload_offset),
            ipos=[0.0, 0.0, 0.0],
            iquat=[1.0, 0.0, 0.0, 0.0],
            mass=float(faults.payload_mass),
            inertia=[1e-5, 1e-5, 1e-5],
            explicitinertial=True,
        )
    apply_contact_settings(spec, contact)
    if tyre is not None:
        # explicit wheel-terrain pairs carry the tyre (TyreSettings); the wheel geoms leave
        # the dynamic collisions so that each wheel has exactly one contact model
        cs = contact if contact is not None else ContactSettings()
        wheel_set = set(wheel_geom_names)
        for g in spec.geoms:
            if g.name in wheel_set:
                g.contype = 0
                g.conaffinity = 0
        for gname in wheel_geom_names:
            spec.add_pair(
                name=f"{gname}_tyre",
                geomname1=gname,
                geomname2="terrain",
                condim=cs.condim,
                friction=[friction, friction, 0.005, 0.0001, 0.0001],
                solref=[-1.0, -1.0],  # set from the compiled inverse weights below
                solimp=list(tyre.solimp()),
                solreffriction=list(cs.solref),
            )
    try:
        model = spec.compile()
    except ValueError as exc:
        raise SimulationError(f"MuJoCo could not compile the simulation model: {exc}") from None

    def jid(name: str) -> int:
        return mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_JOINT, name)

    pb = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, platform_body)  # checked above
    root = int(model.body_rootid[pb])
    free = [j for j in range(model.njnt) if model.jnt_bodyid[j] == root]
    if not free or model.jnt_type[free[0]] != mujoco.mjtJoint.mjJNT_FREE:
        raise InvalidParameterError(
            f"the root body of {platform_body!r} has no free joint; the dynamic engine needs a "
            "floating base"
        )
    shape = roles.shape
    qadr = np.full(shape, -1)
    dadr = np.full(shape, -1)
    act = np.full(shape, -1)
    act_of_joint = {int(model.actuator_trnid[a, 0]): a for a in range(model.nu)}
    for i in range(shape[0]):
        for j in range(shape[1]):
            if roles[i, j] in (POSTURE, STEERING, WHEEL):
                k = jid(names[i][j])
                qadr[i, j] = model.jnt_qposadr[k]
                dadr[i, j] = model.jnt_dofadr[k]
                act[i, j] = act_of_joint.get(k, -1)
    wb = np.array([model.jnt_bodyid[jid(wheel_joint[i])] for i in range(vehicle.n_legs)], dtype=int)
    wg = np.array([mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, n) for n in wheel_geom_names])
    sadr = np.array(
        [
            model.sensor_adr[
                mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, f"{leg}_contact_force")
            ]
            for leg in vehicle.leg_names
        ]
    )
    tg = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_GEOM, "terrain")

    def sadr_of(name: str) -> int:
        return int(model.sensor_adr[mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_SENSOR, name)])

    wheel_pos_adr = np.array([sadr_of(f"{leg}_wheel_log_pos") for leg in vehicle.leg_names])
    wheel_axes_adr = np.array([sadr_of(f"{leg}_wheel_log_xaxis") for leg in vehicle.leg_names])
    platform_axes_adr = sadr_of("platform_log_xaxis")
    for leg in list(vehicle.leg_names) + [None]:
        base = "platform_log" if leg is None else f"{leg}_wheel_log"
        a = sadr_of(f"{base}_xaxis")
        assert sadr_of(f"{base}_yaxis") == a + 3 and sadr_of(f"{base}_zaxis") == a + 6
    if tyre is not None:
        quarter = float(np.sum(model.body_mass)) / vehicle.n_legs
        tyre.check_honoured(quarter, float(np.min(vehicle.wheel_radius)), model.opt.timestep)
        for i, gname in enumerate(wheel_geom_names):
            pid = mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_PAIR, f"{gname}_tyre")
            model.pair_solref[pid] = tyre.solref(float(model.body_invweight0[wb[i], 0]), quarter)
    mapping = ModelMap(
        platform_body=pb,
        root_body=root,
        free_qpos=int(model.jnt_qposadr[free[0]]),
        free_dof=int(model.jnt_dofadr[free[0]]),
        joint_qpos=qadr,
        joint_dof=dadr,
        actuator=act,
        wheel_bodies=wb,
        wheel_geoms=wg,
        force_sensor_adr=sadr,
        terrain_geom=tg,
        wheel_pos_adr=wheel_pos_adr,
        wheel_axes_adr=wheel_axes_adr,
        platform_axes_adr=platform_axes_adr,
        com_adr=sadr_of("vehicle_com_log"),
    )
    return model, mapping, spec


# --- results ------------------------------------------------------------------------------------
@dataclass(frozen=True)
class SimResult:
    """A finished run: the log (arrays over samples), the outcome and timing.

    Log arrays (k samples at ``log_rate``): t (k,) [s]; position (k, 3) [m] platform origin;
    roll, pitch, yaw (k,) [rad] true attitude (roll/pitch relative to gravity);
    roll_measured, pitch_measured (k,) inclinometer at the last control instant [rad];
    q (k, n, j) joints [rad]; command (k, n, j) actuator commands; wheel_force (k, n, 3) [N]
    net force of the ground on each wheel, world frame; normal_force (k, n) [N] its component
    along the terrain normal below the wheel; contact_points (k, n, 3) [m]; com (k, 3) [m];
    margin (k,) true m_s [rad] (Eq. 10, force-angle, from the true contact points and COM).
    """

    vehicle: str
    leg_names: tuple[str, ...]
    controller: str
    t: np.ndarray
    position: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    roll_measured: np.ndarray
    pitch_measured: np.ndarray
    q: np.ndarray
    command: np.ndarray
    wheel_force: np.ndarray
    normal_force: np.ndarray
    contact_points: np.ndarray
    com: np.ndarray
    margin: np.ndarray
    tipped_over: bool
    reason: str
    faults: tuple[str, ...]
    sim_time: float
    wall_time: float
    physics_steps: int
    timestep: float
    warnings: tuple[str, ...]
    roll_target: float = 0.0
    pitch_target: float = 0.0
    video_frames: int = 0
    #: the safety monitor stopped the run: too few wheels on the ground (see SafetyLimits);
    #: the run is not valid as a vehicle on wheels, ``reason`` says why
    ground_contact_lost: bool = False

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf

    def columns(self) -> dict[str, np.ndarray]:
        """Flat log columns (name -> (k,) array) for CSV/Parquet writers."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for a, name in enumerate("xyz"):
            cols[name] = self.position[:, a]
        cols.update(
            roll=self.roll,
            pitch=self.pitch,
            yaw=self.yaw,
            roll_measured=self.roll_measured,
            pitch_measured=self.pitch_measured,
            margin=self.margin,
        )
        for i, leg in enumerate(self.leg_names):
            cols[f"fn_{leg}"] = self.normal_force[:, i]
            for j in range(self.q.shape[2]):
                cols[f"q_{leg}_{j}"] = self.q[:, i, j]
        return cols

    def summary(self) -> dict:
        """Metrics of Figs 10-12 (JSON-friendly): attitude errors, force balance, m_s."""
        fn = self.normal_force
        std = fn.std(axis=1) if len(fn) else np.zeros(0)
        mean_load = fn.mean() if fn.size else math.nan
        after = self.t >= 0

        def mx(a: np.ndarray) -> float:
            return float(np.max(a)) if a.size else math.nan

        return {
            "vehicle": self.vehicle,
            "engine": "mujoco",
            "controller": self.controller,
            "max_roll_error_deg": math.degrees(mx(np.abs(self.roll[after] - self.roll_target))),
            "max_pitch_error_deg": math.degrees(mx(np.abs(self.pitch[after] - self.pitch_target))),
            "normal_force_std_max_N": mx(std),
            "normal_force_std_mean_N": float(std.mean()) if std.size else math.nan,
            "normal_force_min_over_mean": float(fn.min() / mean_load)
            if fn.size and mean_load > 0
            else math.nan,
            "margin_mean_rad": float(np.mean(self.margin)) if self.margin.size else math.nan,
            "margin_min_rad": float(np.min(self.margin)) if self.margin.size else math.nan,
            "tipped_over": self.tipped_over,
            "ground_contact_lost": self.ground_contact_lost,
            "reason": self.reason,
            "faults": list(self.faults),
            "sim_time_s": self.sim_time,
            "wall_time_s": self.wall_time,
            "real_time_factor": self.real_time_factor,
            "physics_steps": self.physics_steps,
            "timestep_s": self.timestep,
            "warnings": list(self.warnings),
            "video_frames": self.video_frames,
        }


# --- the engine ---------------------------------------------------------------------------------
def attitude_from_up(up_platform: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(roll, pitch) [rad] from the 'up' direction (against gravity) in platform coordinates.

    For R = Rz(yaw) Ry(pitch) Rx(roll), world z in platform coordinates is
    (-sin pitch, sin roll cos pitch, cos roll cos pitch), hence roll = atan2(u_y, u_z) and
    pitch = atan2(-u_x, hypot(u_y, u_z)) (REP-103: positive pitch = nose down).
    """
    u = np.asarray(up_platform, dtype=float)
    roll = np.arctan2(u[..., 1], u[..., 2])
    pitch = np.arctan2(-u[..., 0], np.hypot(u[..., 1], u[..., 2]))
    return roll, pitch


def _quat_from_matrix(R: np.ndarray) -> np.ndarray:
    q = np.zeros(4)
    mujoco.mju_mat2Quat(q, np.ascontiguousarray(R, dtype=float).ravel())
    return q


class MujocoSimulation:
    """A vehicle on a terrain in MuJoCo, ready to :meth:`run`.

    Parameters
    ----------
    vehicle : the kinematic model (names, roles, limits, wheel radii); the controller uses it.
    xml : the vehicle's MJCF.
    terrain : a HeightfieldTerrain or PlaneTerrain (the same object serves the analysis).
    config : run settings.
    controller : a :class:`Controller`, or a mode name ("none", "suboptimal", "optimal").
    platform_body : name of the platform body in the MJCF.
    """

    def __init__(
        self,
        vehicle: Vehicle,
        xml: str,
        terrain: Terrain,
        config: SimConfig | None = None,
        controller: Controller | str = "none",
        *,
        platform_body: str = "platform",
    ) -> None:
        self.config = cfg = config if config is not None else SimConfig()
        self.vehicle = vehicle
        faults = cfg.faults
        if faults.hole is not None:
            if not isinstance(terrain, HeightfieldTerrain):
                raise InvalidParameterError(
                    "the 'hole' fault needs a heightfield terrain; sample the terrain with "
                    "HeightfieldTerrain.from_terrain(terrain, extent, cell) first"
                )
            x, y, r, d = faults.hole
            terrain = with_hole(terrain, (x, y), r, d)
        self.terrain = terrain
        all_joints = {n for leg in vehicle.joint_names for n in leg}
        for j in list(faults.stuck_joints) + [j for j, _ in faults.slowed_joints]:
            if j not in all_joints:
                raise InvalidParameterError(
                    f"fault on joint {j!r}: no such joint; joints are "
                    f"{', '.join(sorted(all_joints))}"
                )
        for j, f in faults.slowed_joints:
            if not 0 < f < 1:
                raise InvalidParameterError(f"slowed joint {j!r}: factor {f} must be in (0, 1)")
        self.model, self.map, self.spec = build_simulation_model(
            vehicle,
            xml,
            terrain,
            platform_body=platform_body,
            contact=cfg.contact,
            actuators=cfg.actuators,
            wheel_collision=cfg.wheel_collision,
            faults=faults,
            tyre=cfg.tyre,
        )
        self.data = mujoco.MjData(self.model)
        self.controller: Controller = (
            make_controller(controller, vehicle, rate_hz=cfg.control_rate)
            if isinstance(controller, str)
            else controller
        )
        self.rng = np.random.default_rng(cfg.seed)
        flat = {n: (i, j) for i, leg in enumerate(vehicle.joint_names) for j, n in enumerate(leg)}
        self._stuck = np.zeros(vehicle.joint_roles.shape, dtype=bool)
        for n in faults.stuck_joints:
            self._stuck[flat[n]] = True
        self._slow = np.ones(vehicle.joint_roles.shape)
        for n, f in faults.slowed_joints:
            self._slow[flat[n]] = f
        self._cycle = np.array(vehicle.support_cycle, dtype=int)
        self._force_idx = (self.map.force_sensor_adr[:, None] + np.arange(1, 4)).ravel()
        self._cycle_next = np.roll(self._cycle, -1)
        self._wheel_radius = np.ascontiguousarray(vehicle.wheel_radius, dtype=float)
        self._margin_kernel = compiled_margin()  # compiled or loaded now, not inside a run
        self._faulty_actuators = bool(faults.stuck_joints or faults.slowed_joints)
        self._valid = self.map.joint_qpos >= 0
        self._warn_counts = None
        self._roller = None  # mujoco.rollout.Rollout, made on first use
        self._rollout_buffers: dict = {}
        #: where qpos sits in an mjSTATE_FULLPHYSICS state vector (after the time)
        self._state_qpos = slice(
            mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_TIME),
            mujoco.mj_stateSize(self.model, mujoco.mjtState.mjSTATE_TIME) + self.model.nq,
        )
        self._resets = 0
        self._normals_key: tuple | None = None
        act = self.map.actuator
        self._rate = vehicle.role_mask(POSTURE) | vehicle.role_mask(WHEEL)
        self._rate_lim = np.where(self._rate, vehicle.qdot_max, np.inf)
        self._steer_act = vehicle.role_mask(STEERING) & (act >= 0)
        self._has_act = act >= 0
        self._act_ids = act[self._has_act]
        self._qpos_valid = self.map.joint_qpos[self._valid]
        self._mass = float(np.sum(self.model.body_mass[self.map.root_body :]))
        self.pose0: Pose | None = None
        #: initial clearance of the wheels along the platform z axis [m] (0: touching)
        self._lift = 0.0
        #: tests only: step one physics step per call, log from mjData at each sample and sum
        #: the wheel-load sensors by fancy indexing (the loop before the rollout stretches and
        #: the contiguous-view sums), as a reference
        self._reference_loop = False

    # --- state --------------------------------------------------------------------------------
    def reset(self, q0: np.ndarray | None = None) -> Pose:
        """Place the vehicle (joint values q0, default nominal) on the terrain at rest."""
        v, cfg, m, d = self.vehicle, self.config, self.model, self.data
        q0 = v.q_nominal if q0 is None else v.check_q(q0)
        self._resets += 1
        pose = place_on_terrain(v, q0, self.terrain, cfg.start_xy, cfg.yaw)
        mujoco.mj_resetData(m, d)
        fq = self.map.free_qpos
        R = pose.rotation
        # the platform body frame is the platform frame (origin G), wheels touching the ground
        d.qpos[fq : fq + 3] = pose.position + self._lift * pose.rotation[..., :, 2]
        d.qpos[fq + 3 : fq + 7] = _quat_from_matrix(R)
        qa = self.map.joint_qpos
        d.qpos[qa[self._valid]] = q0[self._valid]
        for a in range(m.nu):
            adr = m.actuator_actadr[a]
            jq = m.jnt_qposadr[m.actuator_trnid[a, 0]]
            if adr >= 0:
                d.act[adr] = d.qpos[jq]
        act = self.map.actuator
        steer = v.role_mask(STEERING) & (act >= 0)
        d.ctrl[act[steer]] = q0[steer]
        mujoco.mj_forward(m, d)
        self.pose0 = pose
        self._normals_key = None
        return pose

    def wheel_terrain_normals(self) -> np.ndarray:
        """(n, 3) world terrain normals below the wheel centres at the current state, read-only
        (cached on the wheel positions: the adapter's known normals and the safety check share
        them within a tick)."""
        xy = self.data.xpos[self.map.wheel_bodies][:, :2]
        key = (self._resets, xy.tobytes())
        if self._normals_key != key:
            n = np.array(self.terrain.normal(xy), dtype=float)
            n.setflags(write=False)
            self._normals, self._normals_key = n, key
        return self._normals

    def wheel_gaps(self) -> np.ndarray:
        """(n,) distance [m] of each wheel's contact point (disk-terrain, as the log's) from the
        terrain along its normal at the current state (negative: into the ground)."""
        wb = self.map.wheel_bodies
        pts, n = self._contact_points(self.data.xpos[wb], self.data.xmat[wb])
        h = np.asarray(self.terrain.height(pts[:, :2]), dtype=float)
        return n[:, 2] * (pts[:, 2] - h)

    def _up_platform(self) -> np.ndarray:
        R = self.data.xmat[self.map.platform_body].reshape(3, 3)
        g = self.model.opt.gravity
        return -(R.T @ g) / np.linalg.norm(g)

    def _encoders(self) -> np.ndarray:
        q = np.zeros(self.vehicle.joint_roles.shape)
        q[self._valid] = self.data.qpos[self._qpos_valid]
        res = self.config.sensors.encoder_resolution
        if res > 0:
            q = np.round(q / res) * res
        return q

    def measure(
        self,
        t: float,
        speed: float,
        faults_on: bool,
        contact_force: np.ndarray | None = None,
    ) -> Measurement:
        """Simulated sensors: inclinometer (noise, bias, faults), encoders and wheel loads.

        ``contact_force`` : (3 n,) the contact sensors' world-frame forces to read (e.g. their
        average over the control period, :class:`SensorConfig` ``wheel_load_filter``); None:
        the instantaneous values. The load is the force of the ground on each wheel along the
        platform's current z axis [N].
        """
        s, f = self.config.sensors, self.config.faults
        d = self.data
        R = d.xmat[self.map.platform_body]
        r_ = R.tolist()
        g_ = self.model.opt.gravity.tolist()
        gn = math.sqrt(g_[0] * g_[0] + g_[1] * g_[1] + g_[2] * g_[2])
        u0 = -(r_[0] * g_[0] + r_[3] * g_[1] + r_[6] * g_[2]) / gn  # up = -R^T g / |g|
        u1 = -(r_[1] * g_[0] + r_[4] * g_[1] + r_[7] * g_[2]) / gn
        u2 = -(r_[2] * g_[0] + r_[5] * g_[1] + r_[8] * g_[2]) / gn
        roll = math.atan2(u1, u2)  # attitude_from_up in plain floats
        pitch = math.atan2(-u0, math.hypot(u1, u2))
        noise = s.inclinometer_noise + (f.inclinometer_noise if faults_on else 0.0)
        b0, b1 = s.inclinometer_bias
        if faults_on:
            b0, b1 = b0 + f.inclinometer_bias[0], b1 + f.inclinometer_bias[1]
        e0 = e1 = 0.0
        if noise > 0:
            e0, e1 = (self.rng.standard_normal(2) * noise).tolist()
        zp = R[2::3]  # platform z axis in world: the third column of R
        raw = d.sensordata[self._force_idx] if contact_force is None else contact_force
        load = -(np.asarray(raw).reshape(-1, 3) @ zp)
        return Measurement(
            t=t,
            roll=float(roll + b0 + e0),
            pitch=float(pitch + b1 + e1),
            q=self._encoders(),
            speed=speed,
            wheel_load=load,
        )

    def _apply_command(self, cmd: np.ndarray, faults_on: bool) -> None:
        d = self.data
        cmd = np.array(cmd, dtype=float)
        if cmd.shape != self._rate.shape or not np.all(np.isfinite(cmd[self._valid])):
            raise SimulationError(
                f"controller {self.controller.name!r} returned a command of shape {cmd.shape} "
                f"or with NaN; expected finite values of shape {self._rate.shape}"
            )
        lim = self._rate_lim
        if faults_on and (self._faulty_actuators):
            cmd = np.where(self._rate, cmd * self._slow, cmd)
            lim = lim * self._slow
            cmd[self._stuck & self._rate] = 0.0
            stuck_steer = self._stuck & self._steer_act
            if np.any(stuck_steer):
                cmd[stuck_steer] = d.qpos[self.map.joint_qpos[stuck_steer]]
        np.clip(cmd, -lim, lim, out=cmd)
        d.ctrl[self._act_ids] = cmd[self._has_act]

    def true_margin(self) -> float:
        """m_s (Eq. 10, force-angle) from MuJoCo's state: true contact points, COM, gravity.

        A lean version of :func:`hylos.criteria.stability.tipover_angles` for one state (the
        online safety check runs it at the control rate): the compiled
        :func:`hylos.sim.margin_jit.margin_kernel` (interpreted without numba);
        the log's margin uses the library function itself (tested equal).
        """
        kernel = self._margin_kernel if self._margin_kernel is not None else margin_kernel
        return float(kernel(*self._margin_inputs()))

    def _true_margin_floats(self) -> float:
        """:meth:`true_margin` interpreted (the compiled kernel's reference)."""
        return float(margin_kernel(*self._margin_inputs()))

    def _margin_inputs(self) -> tuple:
        """:func:`~hylos.sim.margin_jit.margin_kernel`'s arguments at the current state."""
        d = self.data
        return (
            d.xpos,
            d.xmat,
            self.map.wheel_bodies,
            self._wheel_axis_local,
            self.wheel_terrain_normals(),
            self._wheel_radius,
            d.subtree_com[self.map.root_body],
            self.model.opt.gravity,
            self._cycle,
            self._cycle_next,
        )

    def _wheel_axes_world(self, xmat: np.ndarray) -> np.ndarray:
        """(..., n, 3) wheel spin axes in world from the wheel bodies' orientations."""
        wj = self._wheel_axis_local
        R = xmat.reshape(xmat.shape[:-1] + (3, 3))
        return np.einsum("...ij,...j->...i", R, wj)

    @property
    def _wheel_axis_local(self) -> np.ndarray:
        if not hasattr(self, "_axis_local"):
            m = self.model
            axes = []
            for b in self.map.wheel_bodies:
                j = [k for k in range(m.njnt) if m.jnt_bodyid[k] == b][0]
                axes.append(m.jnt_axis[j])
            self._axis_local = np.array(axes)
        return self._axis_local

    def _contact_points(self, centre: np.ndarray, xmat: np.ndarray) -> tuple[np.ndarray, ...]:
        """Disk-terrain contact (DESIGN slip 7) below each wheel: (points, normals)."""
        n = self.terrain.normal(centre[..., :2])
        sigma = self._wheel_axes_world(xmat)
        u = n - np.sum(n * sigma, axis=-1, keepdims=True) * sigma
        u /= np.linalg.norm(u, axis=-1, keepdims=True)
        return centre - self.vehicle.wheel_radius[:, None] * u, n

    def _prepare_rollout(self, max_steps: int) -> None:
        """Buffers for :meth:`_rollout` stretches of up to ``max_steps`` physics steps."""
        m = self.model
        full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
        ns = mujoco.mj_stateSize(m, full)
        b = self._rollout_buffers
        if b.get("max_steps", 0) < max_steps or b.get("nstate") != ns:
            b.update(
                max_steps=max_steps,
                nstate=ns,
                state0=np.empty((1, ns)),
                warmstart0=np.empty((1, m.nv)),
                control=np.empty((1, max_steps, m.nu)),
                state=np.empty((1, max_steps, ns)),
                sensordata=np.empty((1, max_steps, m.nsensordata)),
                # the wheel-load sums (run loop): the contiguous block of the force sensors
                acc=np.empty((max_steps + 1, int(np.ptp(self._force_idx)) + 1)),
            )
        if self._roller is None:
            self._roller = mujoco.rollout.Rollout(nthread=0)  # on this thread, no pool

    def _rollout(
        self, nstep: int, span: tuple[float, float]
    ) -> tuple[np.ndarray, np.ndarray] | None:
        """Advance ``nstep`` physics steps under the current ``ctrl`` with one
        ``mujoco.rollout`` call, on this simulation's own mjData (so it ends exactly where
        ``mj_step(..., nstep)`` would: same state and warm start, bitwise).

        Returns (states (nstep, nstate) as mjSTATE_FULLPHYSICS after each step, sensordata
        (nstep, nsensordata) of each step), views valid until the next call; ``None`` if MuJoCo
        raised a capacity warning (the rollout stops at any warning): the state is then put back
        and the caller steps the stretch itself. A divergence raises :class:`SimulationError`.
        """
        m, d, b = self.model, self.data, self._rollout_buffers
        full = int(mujoco.mjtState.mjSTATE_FULLPHYSICS)
        state0, warm0 = b["state0"], b["warmstart0"]
        mujoco.mj_getState(m, d, state0[0], full)
        warm0[0] = d.qacc_warmstart
        control = b["control"][:, :nstep]
        control[0] = d.ctrl
        states = b["state"][:, :nstep]
        sens = b["sensordata"][:, :nstep]
        counts = self._warnings_view()
        saved = counts.copy()
        if saved.any():
            self._check_warnings(span)  # flagged since the last stretch
        self._roller.rollout(
            [m],
            [d],
            state0,
            control,
            control_spec=int(mujoco.mjtState.mjSTATE_CTRL),
            skip_checks=True,
            nstep=nstep,
            initial_warmstart=warm0,
            state=states,
            sensordata=sens,
        )
        # the rollout clears mjData's warning counters before it starts: add the run's back
        fresh = counts.copy()
        counts[:] = saved + fresh
        if fresh.any():
            self._check_warnings(span)  # a divergence raises
            mujoco.mj_setState(m, d, state0[0], full)  # a capacity warning: undo the stretch
            d.qacc_warmstart[:] = warm0[0]
            counts[:] = saved
            return None
        if not np.isfinite(states).all():
            raise SimulationError(
                f"MuJoCo state is not finite between t = {span[0]:.4f} and {span[1]:.4f} s"
            )
        return states[0], sens[0]

    def _warnings_view(self) -> np.ndarray:
        """mjData's warning counters (a live view)."""
        if self._warn_counts is None:
            self._warn_counts = self.data.warning.number
        return self._warn_counts

    def _check_warnings(self, span: tuple[float, float] | None = None) -> None:
        """Raise :class:`SimulationError` if MuJoCo reported a divergence in the last chunk.

        ``span`` = (start, end) [s] of that chunk on the run's clock (MuJoCo resets the state,
        time included, when it diverges, so ``data.time`` no longer says when it happened).
        """
        counts = self._warnings_view()
        if not (counts[_DIV0] or counts[_DIV1] or counts[_DIV2]):
            return
        w = self.data.warning
        for kind in _DIVERGENCE:
            if w[kind].number > 0:
                when = (
                    f"between t = {span[0]:.4f} and {span[1]:.4f} s"
                    if span is not None
                    else f"at t = {self.data.time:.4f} s"
                )
                raise SimulationError(
                    f"MuJoCo diverged {when} "
                    f"({mujoco.mjtWarning(kind).name} at DOF {w[kind].lastinfo}); "
                    "reduce the time step or the contact stiffness, or check the model"
                )

    # --- running ------------------------------------------------------------------------------
    def run(
        self,
        *,
        video: VideoConfig | None = None,
        progress: Callable[[float, float], None] | None = None,
        gravity_tilt: Callable[[float], tuple[float, float]] | None = None,
        q0: np.ndarray | None = None,
    ) -> SimResult:
        """Run ``config.duration`` seconds after a braked settling period.

        Parameters
        ----------
        video : write a headless MP4.
        progress : called with (t, duration) at every control instant.
        gravity_tilt : t -> (slope, downhill azimuth) [rad]: tilt gravity instead of the terrain
            (a tilting table: on flat ground equivalent to a planar slope), evaluated at the
            control rate; ``None`` keeps gravity vertical.
        q0 : initial joint values (default nominal).
        """
        cfg, m, d, v = self.config, self.model, self.data, self.vehicle
        self.reset(q0)
        # every run starts alike: sensor noise from the seed, controller state cleared
        self.rng = np.random.default_rng(cfg.seed)
        reset_controller = getattr(self.controller, "reset", None)
        if callable(reset_controller):
            reset_controller()
        dt = m.opt.timestep
        g0 = float(np.linalg.norm(m.opt.gravity)) or GRAVITY

        def set_gravity(t: float) -> None:
            if gravity_tilt is None:
                return
            eta, az = gravity_tilt(t)
            m.opt.gravity[:] = g0 * np.array(
                [math.sin(eta) * math.cos(az), math.sin(eta) * math.sin(az), -math.cos(eta)]
            )

        hold = RigidController(v)
        wall0 = time.perf_counter()
        # settle, braked and held
        set_gravity(0.0)
        n_settle = int(round(cfg.settle_time / dt))
        if n_settle:
            self._apply_command(hold.command(self.measure(0.0, 0.0, False)), False)
            mujoco.mj_step(m, d, nstep=n_settle)
            self._check_warnings((-cfg.settle_time, 0.0))
        n_total = int(round(cfg.duration / dt))
        n_ctrl = max(1, int(round(1.0 / (cfg.control_rate * dt))))
        n_log = max(1, int(round(1.0 / (cfg.log_rate * dt))))
        k_log = n_total // n_log + 1
        nl, nj = v.joint_roles.shape
        nb = len(self.map.wheel_bodies)
        log_t = np.empty(k_log)
        log_qpos = np.empty((k_log, m.nq))
        # whole sensordata rows: the contact forces and the log's kinematics (LOG sensors of
        # build_simulation_model: wheel and platform frames, COM), all of one instant
        log_sens = np.empty((k_log, m.nsensordata))
        log_grav = np.empty((k_log, 3))
        log_meas = np.empty((k_log, 2))
        log_cmd = np.zeros((k_log, nl, nj))
        renderer = None
        frames_written = 0
        if video is not None:
            renderer, writer, cam = _open_video(m, video)
            frame_times = np.arange(0.0, cfg.duration + 1e-9, 1.0 / video.fps)
            frame_steps = list(np.round(frame_times / dt).astype(int))
        else:
            frame_steps = []
        pb = self.map.platform_body
        pa = self.map.platform_axes_adr
        qa = self.map.joint_qpos
        cmd = np.zeros((nl, nj))
        meas = (0.0, 0.0)
        below_since: float | None = None
        # wheel-load filter: the contact sensors summed over every physics step since the last
        # control tick (SensorConfig.wheel_load_filter = "mean")
        averaging = cfg.sensors.wheel_load_filter == "mean"
        fidx = self._force_idx
        force_sum = np.zeros(len(fidx))
        force_n = 0
        # the sum runs on one contiguous block of sensordata covering the force sensors (no
        # per-step fancy indexing or allocation); elementwise the same additions in the same
        # order, so the same floating-point result as summing sensordata[fidx] step by step
        f_lo, f_hi = int(fidx.min()), int(fidx.max()) + 1
        sens_block = d.sensordata[f_lo:f_hi]
        block_sum = np.zeros(f_hi - f_lo)
        block_idx = fidx - f_lo
        reference = self._reference_loop
        # the physics between two events (control tick, video frame, end) runs as one
        # mujoco.rollout call that records every step's state and sensordata in C; the log
        # samples inside it are read from those rows (the reference loop, tests only, steps
        # one mj_step per call and logs from mjData)
        chunked = not reference
        if chunked:
            self._prepare_rollout(n_ctrl)
        mj_step = mujoco.mj_step
        sl = cfg.safety
        tipped, reason = False, "completed"
        monitor = GroundContactMonitor(
            weight=self._mass * g0,
            n_wheels=len(self.map.wheel_bodies),
            min_wheels=sl.min_wheels_on_ground,
            hold=sl.ground_contact_hold,
            wheel_radius=self._wheel_radius,
        )
        lost_contact = False
        k = 0
        step = 0
        next_ctrl, next_log = 0, 0
        fi = 0
        faults = self.config.faults

        def tip_reason(t: float, roll: float, pitch: float) -> str:
            return (
                f"tipped over at t = {t:.2f} s: roll {math.degrees(roll):.1f} deg, "
                f"pitch {math.degrees(pitch):.1f} deg past the limits "
                f"({math.degrees(sl.max_roll):.0f}, {math.degrees(sl.max_pitch):.0f} deg)"
            )

        try:
            while True:
                t = step * dt
                if step == next_log:
                    log_t[k] = t
                    log_qpos[k] = d.qpos
                    log_sens[k] = d.sensordata
                    log_grav[k] = m.opt.gravity
                    log_meas[k] = meas
                    log_cmd[k] = cmd
                    k += 1
                    next_log += n_log
                    r_ = d.xmat[pb].tolist()
                    g_ = m.opt.gravity.tolist()
                    u0 = -(r_[0] * g_[0] + r_[3] * g_[1] + r_[6] * g_[2])  # up = -R^T g
                    u1 = -(r_[1] * g_[0] + r_[4] * g_[1] + r_[7] * g_[2])
                    u2 = -(r_[2] * g_[0] + r_[5] * g_[1] + r_[8] * g_[2])
                    roll = math.atan2(u1, u2)  # attitude_from_up in plain floats
                    pitch = math.atan2(-u0, math.hypot(u1, u2))
                    if abs(roll) > sl.max_roll or abs(pitch) > sl.max_pitch:
                        if not tipped:
                            tipped, reason = True, tip_reason(t, roll, pitch)
                        if sl.stop_on_tipover:
                            break
                if fi < len(frame_steps) and step == frame_steps[fi]:
                    cam.lookat[:] = d.xpos[pb]
                    renderer.update_scene(d, camera=cam)
                    writer.append_data(renderer.render())
                    frames_written += 1
                    fi += 1
                if step >= n_total:
                    break
                if step == next_ctrl:
                    set_gravity(t)
                    faults_on = t >= faults.start_time
                    ramp = 1.0 if cfg.speed_ramp <= 0 else min(1.0, t / cfg.speed_ramp)
                    if averaging and not reference:
                        force_sum[:] = block_sum[block_idx]
                        block_sum[:] = 0.0
                    mean_force = force_sum / force_n if averaging and force_n else None
                    mm = self.measure(t, cfg.speed * ramp, faults_on, mean_force)
                    force_sum[:] = 0.0
                    force_n = 0
                    meas = (mm.roll, mm.pitch)
                    cmd = np.asarray(self.controller.command(mm), dtype=float)
                    self._apply_command(cmd, faults_on)
                    next_ctrl += n_ctrl
                    raw = d.sensordata[fidx] if mean_force is None else mean_force
                    event = monitor.update(t, raw.reshape(-1, 3), self.wheel_gaps)
                    if event is not None and not tipped:
                        kind, reason = event
                        if kind == INVALID:
                            lost_contact = True
                            break
                        tipped = True
                        if sl.stop_on_tipover:
                            break
                    ms = self.true_margin()
                    if ms < 0:
                        below_since = t if below_since is None else below_since
                        if t - below_since >= cfg.safety.tipover_hold - 1e-9 and not tipped:
                            tipped = True
                            reason = (
                                f"tipped over at t = {below_since:.2f} s: true stability "
                                f"margin m_s < 0 for {cfg.safety.tipover_hold:g} s"
                            )
                            if cfg.safety.stop_on_tipover:
                                break
                    else:
                        below_since = None
                    if progress is not None:
                        progress(t, cfg.duration)
                nxt = min(next_ctrl, n_total)
                if fi < len(frame_steps):
                    nxt = min(nxt, frame_steps[fi])
                nstep = nxt - step
                rows = self._rollout(nstep, (step * dt, nxt * dt)) if chunked and nstep else None
                if rows is not None:
                    st, sd = rows
                    if next_log < nxt:
                        # the log samples strictly inside the stretch (one at its end is
                        # logged from mjData at the top of the loop, like the first)
                        r = slice(next_log - step - 1, nstep - 1, n_log)  # their rows
                        c = len(range(r.start, r.stop, n_log))
                        g = m.opt.gravity
                        axes = sd[r, pa : pa + 9].reshape(c, 3, 3)  # rows: the axes of R
                        up = -(axes @ g)  # -R^T g, as above
                        roll_s = np.arctan2(up[:, 1], up[:, 2])
                        pitch_s = np.arctan2(-up[:, 0], np.hypot(up[:, 1], up[:, 2]))
                        bad = (np.abs(roll_s) > sl.max_roll) | (np.abs(pitch_s) > sl.max_pitch)
                        stop = False
                        if bad.any():
                            i = int(np.argmax(bad))
                            if not tipped:
                                t_i = (next_log + i * n_log) * dt
                                tipped, reason = True, tip_reason(t_i, roll_s[i], pitch_s[i])
                            if sl.stop_on_tipover:
                                c, stop = i + 1, True
                                r = slice(r.start, r.start + i * n_log + 1, n_log)
                        sel = slice(k, k + c)
                        log_t[sel] = np.arange(next_log, next_log + c * n_log, n_log) * dt
                        log_qpos[sel] = st[r, self._state_qpos]
                        log_sens[sel] = sd[r]
                        log_grav[sel] = g
                        log_meas[sel] = meas
                        log_cmd[sel] = cmd
                        k += c
                        next_log += c * n_log
                        if stop:
                            step = nxt
                            break
                    if averaging:
                        acc = self._rollout_buffers["acc"][: nstep + 1]
                        acc[0] = block_sum
                        acc[1:] = sd[:, f_lo:f_hi]
                        np.cumsum(acc, axis=0, out=acc)  # sequential, as step by step
                        block_sum[:] = acc[nstep]
                        force_n += nstep
                    step = nxt
                    continue
                if rows is None and chunked and nstep:
                    chunked = False  # _rollout declined (capacity warning): step from here
                nxt = min(nxt, next_log)
                nstep = nxt - step
                if nstep > 0:
                    if averaging and reference:
                        sd = d.sensordata
                        for _ in range(nstep):
                            mj_step(m, d)
                            force_sum += sd[fidx]
                        force_n += nstep
                    elif averaging:
                        for _ in range(nstep):
                            mj_step(m, d)
                            block_sum += sens_block
                        force_n += nstep
                    elif reference:
                        for _ in range(nstep):
                            mj_step(m, d)
                    else:
                        mj_step(m, d, nstep=nstep)
                    self._check_warnings((step * dt, nxt * dt))
                    step = nxt
                    if not np.isfinite(d.qacc).all():
                        raise SimulationError(f"MuJoCo state is not finite at t = {d.time:.4f} s")
        finally:
            if renderer is not None:
                writer.close()
                renderer.close()
        # the log's kinematics from its sensordata rows (wall time counts this work: it used to
        # be done during the run)
        s = slice(0, k)
        sens = log_sens[s]
        mp = self.map
        xpos = sens[:, mp.wheel_pos_adr[:, None] + np.arange(3)]  # (k, n, 3)
        axes = sens[:, mp.wheel_axes_adr[:, None] + np.arange(9)].reshape(k, nb, 3, 3)
        xmat = axes.swapaxes(-1, -2).reshape(k, nb, 9)  # the axes are the columns of xmat
        pmat = sens[:, pa : pa + 9].reshape(k, 3, 3).swapaxes(-1, -2)
        com = sens[:, mp.com_adr : mp.com_adr + 3]
        wall = time.perf_counter() - wall0
        # --- post-processing, vectorised over the log -------------------------------------------
        fq = self.map.free_qpos
        qpos = log_qpos[s]
        q = np.zeros((k, nl, nj))
        q[:, self._valid] = qpos[:, qa[self._valid]]
        grav = log_grav[s]
        up = -np.einsum("kji,kj->ki", pmat, grav) / np.linalg.norm(grav, axis=-1, keepdims=True)
        roll, pitch = attitude_from_up(up)
        yaw = np.arctan2(pmat[:, 1, 0], pmat[:, 0, 0])
        pts, normals = self._contact_points(xpos, xmat)
        # the contact sensor reports the force of the wheel on the ground: negate
        adr = self.map.force_sensor_adr
        force = -np.stack([sens[:, a + 1 : a + 4] for a in adr], axis=1)
        fn = np.sum(force * normals, axis=-1)
        theta = tipover_angles(pts, com, self._mass * grav, v.support_cycle)
        warnings = []
        for kind in _CAPACITY:
            if d.warning[kind].number > 0:
                warnings.append(f"{mujoco.mjtWarning(kind).name} x{d.warning[kind].number}")
        target_pitch = float(getattr(self.controller, "pitch_target", 0.0))
        return SimResult(
            vehicle=v.name,
            leg_names=tuple(v.leg_names),
            controller=self.controller.name,
            t=log_t[s].copy(),
            position=qpos[:, fq : fq + 3].copy(),
            roll=roll,
            pitch=pitch,
            yaw=yaw,
            roll_measured=log_meas[s, 0].copy(),
            pitch_measured=log_meas[s, 1].copy(),
            q=q,
            command=log_cmd[s].copy(),
            wheel_force=force,
            normal_force=fn,
            contact_points=pts,
            com=com.copy(),
            margin=stability_margin(theta),
            tipped_over=tipped,
            reason=reason,
            ground_contact_lost=lost_contact,
            faults=tuple(faults.active()),
            sim_time=float(log_t[k - 1]) if k else 0.0,
            wall_time=wall,
            physics_steps=step + n_settle,
            timestep=dt,
            warnings=tuple(warnings),
            roll_target=0.0,
            pitch_target=target_pitch if self.controller.name != "none" else 0.0,
            video_frames=frames_written,
        )


# --- video --------------------------------------------------------------------------------------
def ensure_headless_gl() -> None:
    """Use EGL for off-screen rendering when no backend was chosen (MUJOCO_GL unset at import)."""
    os.environ.setdefault("MUJOCO_GL", "egl")
    from mujoco.rendering.classic import gl_context

    if getattr(gl_context, "_MUJOCO_GL", "egl") == "" and not os.environ.get("DISPLAY"):
        os.environ.setdefault("PYOPENGL_PLATFORM", "egl")
        from mujoco.egl import GLContext

        gl_context.GLContext = GLContext


def _open_video(model: mujoco.MjModel, video: VideoConfig):
    import imageio.v2 as iio

    for label in ("width", "height"):
        value = getattr(video, label)
        if not (isinstance(value, int) and 16 <= value <= 4096):
            raise InvalidParameterError(f"video {label} = {value!r}: need an integer in [16, 4096]")
    if not (math.isfinite(video.fps) and video.fps > 0):
        raise InvalidParameterError(f"video fps = {video.fps!r}: must be > 0")
    ensure_headless_gl()
    model.vis.global_.offwidth = max(model.vis.global_.offwidth, video.width)
    model.vis.global_.offheight = max(model.vis.global_.offheight, video.height)
    renderer = mujoco.Renderer(model, video.height, video.width)
    path = Path(video.path)
    path.parent.mkdir(parents=True, exist_ok=True)
    writer = iio.get_writer(
        str(path),
        fps=video.fps,
        codec="libx264",
        quality=7,
        macro_block_size=1,
        ffmpeg_log_level="error",
    )
    cam = mujoco.MjvCamera()
    cam.type = mujoco.mjtCamera.mjCAMERA_FREE
    cam.distance = video.distance
    cam.azimuth = video.azimuth
    cam.elevation = video.elevation
    return renderer, writer, cam


def simulate(
    vehicle: Vehicle,
    xml: str,
    terrain: Terrain,
    config: SimConfig | None = None,
    controller: Controller | str = "none",
    **run_kwargs,
) -> SimResult:
    """Build a :class:`MujocoSimulation` and run it once (convenience)."""
    return MujocoSimulation(vehicle, xml, terrain, config, controller).run(**run_kwargs)


def hylos_simulation(
    terrain: Terrain,
    config: SimConfig | None = None,
    controller: Controller | str = "none",
    params=None,
) -> MujocoSimulation:
    """Hylos (closed-form kinematics for the controller, generated MJCF for MuJoCo)."""
    from hylos.model.hylos_closed_form import HylosClosedForm
    from hylos.model.mjcf_hylos import hylos_mjcf
    from hylos.model.params import HylosParams

    p = params if params is not None else HylosParams()
    return MujocoSimulation(HylosClosedForm(p), hylos_mjcf(p), terrain, config, controller)


__all__ = [
    "CONTROLLER_MODES",
    "Controller",
    "FaultConfig",
    "Measurement",
    "ModelMap",
    "MujocoSimulation",
    "RigidController",
    "SafetyLimits",
    "SensorConfig",
    "SimConfig",
    "SimResult",
    "SimpleSuboptimalController",
    "VideoConfig",
    "WHEEL_LOAD_FILTERS",
    "attitude_from_up",
    "build_simulation_model",
    "hylos_simulation",
    "make_controller",
    "simulate",
]
