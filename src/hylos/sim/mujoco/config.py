"""Settings of one MuJoCo run: sensors, faults, safety limits and the run itself.

Plain frozen dataclasses, validated on construction (:class:`~hylos.errors.InvalidParameterError`
naming the field, its unit and the valid range); the scenario section ``[mujoco]``
(:mod:`hylos.sim.mujoco.scenario_options`) builds them from a TOML file.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

from hylos.errors import InvalidParameterError
from hylos.limits import check_run_size
from hylos.sim.mujoco.actuators import ACTUATOR_SOURCES
from hylos.sim.mujoco.settings import ActuatorSettings, ContactSettings, TyreSettings
from hylos.sim.mujoco.wheel_torque import WheelDriveConfig

WHEEL_COLLISIONS = ("sphere", "cylinder")
#: how the contact-force sensors are read at a control tick (:class:`SensorConfig`).
WHEEL_LOAD_FILTERS = ("mean", "instant")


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
    tyre: compliant tyres (:class:`~hylos.sim.mujoco.settings.TyreSettings`), None: MuJoCo's
    stiff contacts of ``contact``;
    settle_time [s]: braked rest before t = 0 (not logged); speed_ramp [s]: time to reach the
    speed; seed: sensor noise; actuators: gains of the tuned servos; actuator_source: "auto",
    "model" or "tuned", which actuators drive the joints (:mod:`hylos.sim.mujoco.actuators`);
    wheel_drive: rate servos or torque motors on the wheels
    (:class:`~hylos.sim.mujoco.wheel_torque.WheelDriveConfig`).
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
    actuator_source: str = "auto"
    wheel_drive: WheelDriveConfig = field(default_factory=WheelDriveConfig)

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
        if self.actuator_source not in ACTUATOR_SOURCES:
            raise InvalidParameterError(
                f"actuator_source {self.actuator_source!r}; choose one of "
                f"{', '.join(ACTUATOR_SOURCES)}"
            )
        if self.wheel_collision not in WHEEL_COLLISIONS:
            raise InvalidParameterError(
                f"wheel_collision {self.wheel_collision!r}; choose one of "
                f"{', '.join(WHEEL_COLLISIONS)}"
            )
