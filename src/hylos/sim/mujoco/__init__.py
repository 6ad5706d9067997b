"""The MuJoCo (dynamic) engine: a wheel-legged vehicle on a terrain in MuJoCo.

Modules: :mod:`~hylos.sim.mujoco.config` (run, sensor, fault, safety settings),
:mod:`~hylos.sim.mujoco.settings` (contact, actuator, tyre settings), :mod:`~hylos.sim.mujoco.
terrain` (the terrain as a MuJoCo geom), :mod:`~hylos.sim.mujoco.model_build` (the compiled
model), :mod:`~hylos.sim.mujoco.controllers` (controllers on the simulated sensors),
:mod:`~hylos.sim.mujoco.engine` (:class:`MujocoSimulation`: state, sensors, safety margin,
physics stretches), :mod:`~hylos.sim.mujoco.run_loop` (one run), :mod:`~hylos.sim.mujoco.result`
(:class:`SimResult`), :mod:`~hylos.sim.mujoco.video` (headless MP4). Scenarios on this engine:
:mod:`~hylos.sim.mujoco.scenario_engine` (the ``mujoco`` engine plugin) with its
``scenario_*`` modules and :mod:`~hylos.sim.mujoco.viewer`.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before the first import of mujoco

from hylos.sim.mujoco.config import (  # noqa: E402
    WHEEL_COLLISIONS,
    WHEEL_LOAD_FILTERS,
    FaultConfig,
    SafetyLimits,
    SensorConfig,
    SimConfig,
)
from hylos.sim.mujoco.controllers import (  # noqa: E402
    CONTROLLER_MODES,
    Controller,
    Measurement,
    RigidController,
    SimpleSuboptimalController,
    make_controller,
)
from hylos.sim.mujoco.engine import MujocoSimulation, hylos_simulation, simulate  # noqa: E402
from hylos.sim.mujoco.model_build import ModelMap, build_simulation_model  # noqa: E402
from hylos.sim.mujoco.result import SimResult, attitude_from_up  # noqa: E402
from hylos.sim.mujoco.video import VideoConfig  # noqa: E402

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
    "WHEEL_COLLISIONS",
    "WHEEL_LOAD_FILTERS",
    "attitude_from_up",
    "build_simulation_model",
    "hylos_simulation",
    "make_controller",
    "simulate",
]
