"""Scenarios on the MuJoCo engine: engine ``"mujoco"``, heightfield terrain types, ``[mujoco]``.

Importing this module registers (see :mod:`hylos.sim.scenario`; it is one of its
:data:`~hylos.sim.scenario.PLUGINS`, imported before any scenario is parsed):

* the engine ``"mujoco"`` (:func:`run_mujoco`): the scenario's vehicle, terrain, motion and
  controller in :class:`~hylos.sim.mujoco.engine.MujocoSimulation`, returned as a
  :class:`~hylos.sim.log.SimLog` with the same standard channels as the kinematic engine
  (:data:`~hylos.sim.log.STANDARD_CHANNELS`) plus MuJoCo's own (measured attitude, world
  forces, COM), and the outcome (tip-over and its reason, active faults, warnings) in
  ``log.meta["summary_extra"]``;
* the terrain types ``asymmetric-irregular`` (:func:`~hylos.terrain.heightfield.
  asymmetric_irregular`, optionally with seeded roughness on top), ``asymmetric-undulations``
  (:func:`~hylos.terrain.heightfield.asymmetric_undulations`, ``paper-sim-irregular``),
  ``random-rough``
  (:func:`~hylos.terrain.heightfield.random_rough`) and ``heightmap`` (a 16-bit PNG, NPY or CSV
  file, :func:`~hylos.terrain.heightmap_io.load_heightmap`; its path is relative to the scenario
  file). They work on both engines. Analytic terrains other than planes (``two-slopes``,
  ``profile``) are sampled into a heightfield for MuJoCo (``[mujoco] terrain_cell``, triangle
  interpolation so the analysis sees exactly MuJoCo's surface); a ``plane`` stays a MuJoCo
  plane (:mod:`hylos.sim.mujoco.scenario_terrains`);
* the section ``[mujoco]`` (:mod:`hylos.sim.mujoco.scenario_options`).

Controllers: ``[controller] type`` as on the kinematic engine, built by
:func:`hylos.sim.scenario.build_controller` (``none`` is :class:`PostureController` with
``mode="none"``: legs locked, wheels and steering follow the trajectory), run by
:class:`ScenarioControllerAdapter` on the simulated sensors (inclinometer, encoders, contact
force sensors; the trajectory input ``v_t`` with the scenario's lateral speed, yaw rate and
heading hold, yaw from the platform's odometry).
"""

from __future__ import annotations

import math
from collections.abc import Callable
from pathlib import Path
from typing import Any

from hylos.errors import InvalidParameterError, ScenarioError, UnreachablePostureError
from hylos.model.vehicle import POSTURE
from hylos.sim.log import SimLog
from hylos.sim.mujoco.scenario_controller import (
    ScenarioControllerAdapter,
    TickRecord,
    build_scenario_controller,
    twist_gain_for,
)
from hylos.sim.mujoco.scenario_log import CONTACT_FORCE_THRESHOLD, result_to_log
from hylos.sim.mujoco.scenario_options import (
    ENGINE_NAME,
    IMPLEMENTATIONS,
    mujoco_options,
    validate_mujoco_section,
)
from hylos.sim.mujoco.scenario_terrains import TERRAINS
from hylos.sim.scenario import register_engine, register_section, register_terrain
from hylos.terrain.base import Terrain


def mujoco_terrain(sc, terrain: Terrain, options: dict[str, Any]) -> Terrain:
    """The terrain as MuJoCo can take it: heightfields and planes as they are (a plane with a
    hole fault is sampled), anything else sampled on a grid of ``terrain_cell`` covering the
    planned path (start, heading, speed x duration) plus ``terrain_margin`` on every side."""
    from hylos.terrain.heightfield import HeightfieldTerrain
    from hylos.terrain.plane import PlaneTerrain

    if isinstance(terrain, HeightfieldTerrain):
        return terrain
    if isinstance(terrain, PlaneTerrain) and options["faults"]["hole"] is None:
        return terrain
    x0, y0 = sc.start
    dist = math.hypot(sc.speed, sc.lateral) * sc.duration
    x1, y1 = x0 + dist * math.cos(sc.heading), y0 + dist * math.sin(sc.heading)
    m = options["terrain_margin"]
    extent = ((min(x0, x1) - m, max(x0, x1) + m), (min(y0, y1) - m, max(y0, y1) + m))
    try:
        return HeightfieldTerrain.from_terrain(
            terrain,
            extent,
            options["terrain_cell"],
            interpolation="triangles",
            outside="clamp",
        )
    except InvalidParameterError as exc:
        raise ScenarioError(f"{sc.source}: mujoco.terrain_cell: {exc}") from None


def sim_config(sc, options: dict[str, Any]):
    """The :class:`~hylos.sim.mujoco.config.SimConfig` of a scenario."""
    from hylos.sim.mujoco.config import FaultConfig, SafetyLimits, SensorConfig, SimConfig
    from hylos.sim.mujoco.settings import ContactSettings, TyreSettings
    from hylos.sim.mujoco.wheel_torque import WheelDriveConfig

    f, s = options["faults"], options["safety"]
    dt = options["timestep"]
    faults = FaultConfig(
        inclinometer_noise=math.radians(f["inclinometer_noise_deg"]),
        inclinometer_bias=tuple(math.radians(b) for b in f["inclinometer_bias_deg"]),
        stuck_joints=tuple(f["stuck_joints"]),
        slowed_joints=tuple((j, float(v)) for j, v in f["slowed_joints"].items()),
        hole=None if f["hole"] is None else tuple(f["hole"]),
        payload_mass=f["payload_mass"],
        payload_offset=tuple(f["payload_offset"]),
        start_time=f["start_time"],
    )
    try:
        return SimConfig(
            duration=sc.duration,
            speed=sc.speed,
            control_rate=sc.rate_hz,
            log_rate=sc.log_hz,
            start_xy=tuple(sc.start),
            yaw=sc.heading,
            settle_time=options["settle_time"],
            speed_ramp=options["speed_ramp"],
            seed=sc.seed,
            sensors=SensorConfig(
                inclinometer_noise=sc.inclinometer_noise,
                encoder_resolution=options["encoder_resolution"],
                wheel_load_filter=options["wheel_load_filter"],
            ),
            faults=faults,
            safety=SafetyLimits(
                max_roll=math.radians(s["max_roll_deg"]),
                max_pitch=math.radians(s["max_pitch_deg"]),
                tipover_hold=s["tipover_hold"],
                stop_on_tipover=s["stop_on_tipover"],
                ground_contact_hold=s["ground_contact_hold"],
                min_wheels_on_ground=s["min_wheels_on_ground"],
            ),
            contact=ContactSettings(timestep=dt, solref=(max(0.004, 2 * dt), 1.0)),
            wheel_collision=options["wheel_collision"],
            actuator_source=options["actuators"],
            wheel_drive=WheelDriveConfig(
                drive=options["wheel_drive"],
                forces=options["torque_forces"],
                torque_limit=options["wheel_torque_limit"],
                speed_loop_gain=options["wheel_speed_loop_gain"],
                speed_integral_time=options["wheel_speed_integral_time"],
            ),
            tyre=TyreSettings(
                stiffness=options["tyre_stiffness"],
                damping_ratio=options["tyre_damping_ratio"],
                impedance=options["tyre_impedance"],
                onset=options["tyre_onset"],
            )
            if options["tyre_stiffness"] > 0
            else None,
        )
    except InvalidParameterError as exc:
        raise ScenarioError(f"{sc.source}: [mujoco] {exc}") from None


def build_mujoco_simulation(sc):
    """(simulation, adapter, options) for a scenario, ready to ``run``."""
    from hylos.sim.mujoco.engine import MujocoSimulation

    options = mujoco_options(sc)
    vehicle = sc.build_vehicle()
    if sc.controller != "none" and not vehicle.role_mask(POSTURE).any():
        raise ScenarioError(
            f"{sc.source}: controller {sc.controller!r}: {vehicle.name!r} has no posture joints, "
            'so there is no posture to control; use [controller] type = "none" (rigid)'
        )
    terrain = mujoco_terrain(sc, sc.build_terrain(), options)
    adapter = build_scenario_controller(sc, vehicle, options)
    config = sim_config(sc, options)
    xml = getattr(vehicle, "xml", None) or sc.vehicle_mjcf()
    try:
        sim = MujocoSimulation(vehicle, xml, terrain, config, adapter)
    except InvalidParameterError as exc:
        raise ScenarioError(f"{sc.source}: [mujoco] {exc}") from None
    except UnreachablePostureError as exc:
        raise UnreachablePostureError(f"{sc.source}: {exc}") from None
    adapter.attach(sim)
    return sim, adapter, options


def video_config(sc, path: str | Path, options: dict[str, Any] | None = None, **overrides):
    """The :class:`~hylos.sim.mujoco.video.VideoConfig` of ``[mujoco.video]`` writing ``path``."""
    from hylos.sim.mujoco.video import VideoConfig

    v = dict((options or mujoco_options(sc))["video"])
    v.update({k: val for k, val in overrides.items() if val is not None})
    return VideoConfig(path=Path(path), **v)


def run_mujoco(
    sc,
    *,
    video=None,
    progress: Callable[[float, float], None] | None = None,
    prepared=None,
) -> SimLog:
    """Run a scenario on MuJoCo; returns its :class:`SimLog` (module docstring).

    Parameters
    ----------
    sc : the :class:`~hylos.sim.scenario.Scenario`.
    video : a :class:`~hylos.sim.mujoco.video.VideoConfig` (headless MP4), or None.
    progress : called with (t, duration) [s] at every control tick.
    prepared : the result of :func:`build_mujoco_simulation` (e.g. with a viewer attached).
    """
    from hylos.errors import SimulationError

    sim, adapter, options = prepared if prepared is not None else build_mujoco_simulation(sc)
    try:
        res = sim.run(video=video, progress=progress)
    except InvalidParameterError as exc:
        # e.g. the vehicle left a heightfield (outside='raise')
        raise SimulationError(f"{sc.source}: the MuJoCo run stopped: {exc}") from None
    return result_to_log(res, sim, adapter, sc)


register_engine(ENGINE_NAME, run_mujoco)
register_section(ENGINE_NAME, validate_mujoco_section)
for _name, _tt in TERRAINS.items():
    register_terrain(_name, _tt)

__all__ = [
    "CONTACT_FORCE_THRESHOLD",
    "ENGINE_NAME",
    "IMPLEMENTATIONS",
    "ScenarioControllerAdapter",
    "TERRAINS",
    "TickRecord",
    "build_mujoco_simulation",
    "build_scenario_controller",
    "twist_gain_for",
    "mujoco_options",
    "mujoco_terrain",
    "result_to_log",
    "run_mujoco",
    "sim_config",
    "validate_mujoco_section",
    "video_config",
]
