"""The MuJoCo (dynamic) engine: a wheel-legged vehicle on a terrain in MuJoCo.

Modules: :mod:`~hylos.sim.mujoco.config` (run, sensor, fault, safety settings),
:mod:`~hylos.sim.mujoco.settings` (contact, actuator, tyre settings), :mod:`~hylos.sim.mujoco.
terrain` (the terrain as a MuJoCo geom), :mod:`~hylos.sim.mujoco.model_build` (the compiled
model), :mod:`~hylos.sim.mujoco.controllers` (controllers on the simulated sensors),
:mod:`~hylos.sim.mujoco.engine` (:class:`MujocoSimulation`: set-up, reset, commands, physics
stretches), :mod:`~hylos.sim.mujoco.state_readings` (its sensors, contacts and true margin),
:mod:`~hylos.sim.mujoco.run_loop` (one run), :mod:`~hylos.sim.mujoco.result`
(:class:`SimResult`), :mod:`~hylos.sim.mujoco.video` (headless MP4). Scenarios on this engine:
:mod:`~hylos.sim.mujoco.scenario_engine` (the ``mujoco`` engine plugin) with its
``scenario_*`` modules and :mod:`~hylos.sim.mujoco.viewer`.
"""

import os

os.environ.setdefault("MUJOCO_GL", "egl")  # before the first import of mujoco

from hylos._lazy import lazy_exports

#: the names below, imported on first use (PEP 562): importing the package loads none of
#: its modules, so a process imports only what it uses (a one-off run starts faster)
_LAZY = {
    "WHEEL_COLLISIONS": ("hylos.sim.mujoco.config", "WHEEL_COLLISIONS"),
    "WHEEL_LOAD_FILTERS": ("hylos.sim.mujoco.config", "WHEEL_LOAD_FILTERS"),
    "FaultConfig": ("hylos.sim.mujoco.config", "FaultConfig"),
    "SafetyLimits": ("hylos.sim.mujoco.config", "SafetyLimits"),
    "SensorConfig": ("hylos.sim.mujoco.config", "SensorConfig"),
    "SimConfig": ("hylos.sim.mujoco.config", "SimConfig"),
    "CONTROLLER_MODES": ("hylos.sim.mujoco.controllers", "CONTROLLER_MODES"),
    "Controller": ("hylos.sim.mujoco.controllers", "Controller"),
    "Measurement": ("hylos.sim.mujoco.controllers", "Measurement"),
    "RigidController": ("hylos.sim.mujoco.controllers", "RigidController"),
    "SimpleSuboptimalController": ("hylos.sim.mujoco.controllers", "SimpleSuboptimalController"),
    "make_controller": ("hylos.sim.mujoco.controllers", "make_controller"),
    "MujocoSimulation": ("hylos.sim.mujoco.engine", "MujocoSimulation"),
    "hylos_simulation": ("hylos.sim.mujoco.engine", "hylos_simulation"),
    "simulate": ("hylos.sim.mujoco.engine", "simulate"),
    "ModelMap": ("hylos.sim.mujoco.model_build", "ModelMap"),
    "build_simulation_model": ("hylos.sim.mujoco.model_build", "build_simulation_model"),
    "SimResult": ("hylos.sim.mujoco.result", "SimResult"),
    "attitude_from_up": ("hylos.sim.mujoco.result", "attitude_from_up"),
    "VideoConfig": ("hylos.sim.mujoco.video", "VideoConfig"),
}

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


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
