"""The scenario's controller on MuJoCo's simulated sensors (:class:`ScenarioControllerAdapter`),
its load-balancing gain (:func:`twist_gain_for`) and how it is built
(:func:`build_scenario_controller`)."""

from __future__ import annotations

import dataclasses
import math
from typing import Any

import numpy as np

from hylos.errors import ScenarioError
from hylos.sim.normal_error import NormalErrorMeter
from hylos.sim.scenario import build_controller


@dataclasses.dataclass(frozen=True)
class TickRecord:
    """What one control tick decided (for the log): time [s], posture p and target p*
    (3 + n,), speed scale, saturation and limit flags."""

    t: float
    p: np.ndarray
    p_target: np.ndarray
    scale: float
    speed_saturated: bool
    joint_limited: np.ndarray
    steering_limited: np.ndarray


class ScenarioControllerAdapter:
    """Runs a :class:`~hylos.control.controller.PostureController` (or the engine's stand-in)
    on MuJoCo's simulated sensors, with the scenario's trajectory inputs.

    Inputs per tick: inclinometer pitch/roll and encoders
    (:class:`~hylos.sim.mujoco.controllers.Measurement`); the sensed wheel normal forces
    (contact sensors, along the platform z axis, clipped at 0) as
    ``SensorReading.wheel_forces`` when the controller's ``SensorReading`` has that field; the
    true terrain normals (platform frame) when the controller asks for ``normals="known"``.
    Trajectory: ``v_t = (v_x, v_y, yaw_rate)`` with v_x the engine's ramped speed, v_y and the
    yaw rate ramped alike, plus the heading hold of the kinematic engine,
    ``yaw_rate += heading_gain * (heading - yaw)`` (yaw from the platform's odometry).
    Every tick is kept in :attr:`ticks` (for the log's p, p_target and limit flags).
    """

    def __init__(
        self,
        controller,
        *,
        speed: float,
        lateral: float = 0.0,
        yaw_rate: float = 0.0,
        heading: float = 0.0,
        heading_gain: float = 0.0,
    ) -> None:
        from hylos.control.controller import PostureController, SensorReading

        self.inner = controller
        self.vehicle = controller.vehicle
        self._library = isinstance(controller, PostureController)
        self._reading = SensorReading
        fields = {f.name for f in dataclasses.fields(SensorReading)}
        self._has_forces = "wheel_forces" in fields
        from hylos.model.vehicle import STEERING

        self._steer = self.vehicle.role_mask(STEERING)
        self._steer_rows = np.any(self._steer, axis=1)
        if self._library:
            self.name = controller.mode if controller.mode == "none" else controller.target.name
            self.pitch_target = float(getattr(controller.target, "pitch", 0.0))
        else:
            self.name = controller.name
            self.pitch_target = float(getattr(controller, "pitch_target", 0.0))
        self.speed = float(speed)
        self.lateral = float(lateral)
        self.yaw_rate = float(yaw_rate)
        self.heading = float(heading)
        self.heading_gain = float(heading_gain)
        self.ticks: list[TickRecord] = []
        self.sim = None  # set by attach()
        self.last = None
        self.normal_errors = NormalErrorMeter()

    def reset(self) -> None:
        """Start a new run: clear the tick records and the controller's state."""
        self.ticks = []
        self.last = None
        self.normal_errors = NormalErrorMeter()
        reset = getattr(self.inner, "reset", None)
        if callable(reset):
            reset()

    def attach(self, sim) -> None:
        """Give the adapter the simulation it runs in (odometry yaw, known normals)."""
        self.sim = sim
        if self._library:
            self.inner.reset()

    def _yaw(self) -> float:
        if self.sim is None:
            return self.heading
        R = self.sim.data.xmat[self.sim.map.platform_body].reshape(3, 3)
        return math.atan2(R[1, 0], R[0, 0])

    def _known_normals(self) -> np.ndarray:
        sim = self.sim
        d = sim.data
        R = d.xmat[sim.map.platform_body].reshape(3, 3)
        n = sim.wheel_terrain_normals()
        return n @ R  # rows: R^T n, platform frame

    def _contact_normals(self) -> np.ndarray:
        """MuJoCo's contact normal on each wheel, platform frame (NaN rows: no contact; the
        meter skips them)."""
        R = self.sim.data.xmat[self.sim.map.platform_body].reshape(3, 3)
        return self.sim.wheel_contact_normals() @ R

    def command(self, m) -> np.ndarray:
        ramp = m.speed / self.speed if self.speed != 0 else 1.0
        if not self._library:
            out = self.inner.command(m)
            self._record_simple(m)
            return out
        yaw_rate = self.yaw_rate * ramp
        if self.heading_gain > 0:
            err = (self.heading - self._yaw() + math.pi) % (2 * math.pi) - math.pi
            yaw_rate += self.heading_gain * err
        v_t = np.array([m.speed, self.lateral * ramp, yaw_rate])
        kw: dict[str, Any] = {}
        if self._has_forces and m.wheel_load is not None:
            kw["wheel_forces"] = np.maximum(np.asarray(m.wheel_load, dtype=float), 0.0)
        if self.inner.normals == "known":
            kw["normals"] = self._known_normals()
        reading = self._reading(
            pitch=np.asarray(m.pitch), roll=np.asarray(m.roll), q=m.q, time=m.t, **kw
        )
        cmd = self.inner.step(reading, v_t)
        self.last = cmd
        if self.sim is not None:  # the controller's normals against MuJoCo's contact normals
            on = None if m.wheel_load is None else np.asarray(m.wheel_load, dtype=float) > 0
            axis = self.vehicle.chain(np.asarray(m.q, dtype=float)).wheel_axis  # platform
            self.normal_errors.add(cmd.normals, self._contact_normals(), on, axis)
        self.ticks.append(
            TickRecord(
                t=m.t,
                p=np.array(cmd.p, dtype=float),
                p_target=np.array(cmd.p_target, dtype=float),
                scale=float(cmd.scale),
                speed_saturated=bool(cmd.speed_saturated),
                joint_limited=np.array(cmd.joint_limited, dtype=bool),
                steering_limited=np.array(cmd.steering_limited, dtype=bool),
            )
        )
        out = np.array(cmd.qdot, dtype=float)
        out[self._steer] = np.asarray(cmd.steering)[self._steer_rows]
        return out

    def _record_simple(self, m) -> None:
        c = self.inner
        n = self.vehicle.n_legs
        target = np.concatenate([[0.0, c.pitch_target, c.z_g_target], c.x_target])
        self.ticks.append(
            TickRecord(
                t=m.t,
                p=np.full(3 + n, np.nan),
                p_target=target,
                scale=1.0,
                speed_saturated=False,
                joint_limited=np.zeros(self.vehicle.joint_roles.shape, dtype=bool),
                steering_limited=np.zeros(n, dtype=bool),
            )
        )


def twist_gain_for(sc, vehicle, options: dict[str, Any]) -> tuple[float | None, str]:
    """The load-balancing gain k_w [m/s] of a MuJoCo run and where it comes from.

    ``[mujoco] twist_gain``, else ``[controller] twist_gain``, else (None, "stand-in default")
    for ``implementation = "simple"``, else without tyres (``tyre_stiffness = 0``) None (the
    library's default, 0.01 m/s), else the stability rule
    (:func:`~hylos.sim.mujoco.settings.stable_twist_gain`): ``k_w = g sum f / (n k_c T)``
    with g = ``twist_loop_gain``, sum f the weight, T the control period and k_c
    (:func:`~hylos.sim.mujoco.settings.twist_stiffness`) the legs' servo stiffness in series
    with the tyres'.
    """
    from hylos.kinetostatics.statics import GRAVITY
    from hylos.sim.mujoco.settings import ActuatorSettings, stable_twist_gain, twist_stiffness

    if options.get("twist_gain") is not None:
        return float(options["twist_gain"]), "[mujoco] twist_gain"
    if getattr(sc, "twist_gain", None) is not None:
        return float(sc.twist_gain), "[controller] twist_gain"
    if options["implementation"] == "simple":
        return None, "stand-in default"
    if not options.get("tyre_stiffness"):
        # stiff contacts: the rule would give ~0.003 m/s, too slow to follow the terrain's
        # twist once a wheel has lifted (measured: paper-exp-irregular roll error 25 deg
        # against 1.5 deg with the library's 0.01 m/s, loop gain 1.6 < 2)
        return None, "library default (stiff contacts)"
    k_c = twist_stiffness(vehicle, ActuatorSettings(), options["tyre_stiffness"])
    g = options["twist_loop_gain"]
    k_w = stable_twist_gain(k_c, vehicle.total_mass * GRAVITY, 1.0 / sc.rate_hz, vehicle.n_legs, g)
    return k_w, f"stability rule: loop gain {g:g}, k_c = {k_c:.3g} N/m"


def build_scenario_controller(sc, vehicle, options: dict[str, Any]) -> ScenarioControllerAdapter:
    """The adapter running the scenario's controller (``[mujoco] implementation``); the
    load-balancing gain from :func:`twist_gain_for`."""
    twist, twist_source = twist_gain_for(sc, vehicle, options)
    if options["implementation"] == "simple":
        if sc.controller not in ("none", "suboptimal"):
            raise ScenarioError(
                f"{sc.source}: mujoco.implementation: 'simple' is a sub-optimal controller; "
                f"controller type {sc.controller!r} needs implementation = 'library'"
            )
        if sc.controller == "suboptimal":
            from hylos.sim.mujoco.controllers import SimpleSuboptimalController

            kw = {} if twist is None else {"k_twist": twist}
            inner = SimpleSuboptimalController(
                vehicle, pitch_target=sc.pitch, z_g_target=sc.z_g, **kw
            )
            return ScenarioControllerAdapter(inner, speed=sc.speed)
    inner = build_controller(sc, vehicle)
    if twist is not None:
        names = {f.name for f in dataclasses.fields(inner)}
        if "twist_gain" in names:
            inner = dataclasses.replace(inner, twist_gain=twist)
        else:
            raise ScenarioError(
                f"{sc.source}: mujoco.twist_gain: this PostureController has no load-balancing "
                "term (no 'twist_gain' option); remove the key or use implementation = 'simple'"
            )
    adapter = ScenarioControllerAdapter(
        inner,
        speed=sc.speed,
        lateral=sc.lateral,
        yaw_rate=sc.yaw_rate,
        heading=sc.heading,
        heading_gain=sc.heading_gain,
    )
    adapter.twist_gain = getattr(inner, "twist_gain", None)
    adapter.twist_gain_source = twist_source
    return adapter
