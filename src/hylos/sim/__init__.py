"""Simulation: the kinematic (quasi-static) engine, the MuJoCo dynamic engine, scenarios, logs."""

#: the names below, imported on first use (PEP 562): importing the package loads none of
#: its modules, so a process imports only what it uses (a one-off run starts faster)
_LAZY = {
    "KinematicConfig": ("hylos.sim.kinematic", "KinematicConfig"),
    "KinematicSimulator": ("hylos.sim.kinematic", "KinematicSimulator"),
    "quasi_static_criteria": ("hylos.sim.kinematic", "quasi_static_criteria"),
    "STANDARD_CHANNELS": ("hylos.sim.log", "STANDARD_CHANNELS"),
    "LogBuilder": ("hylos.sim.log", "LogBuilder"),
    "SimLog": ("hylos.sim.log", "SimLog"),
    "read_csv_log": ("hylos.sim.log", "read_csv_log"),
    "FaultConfig": ("hylos.sim.mujoco", "FaultConfig"),
    "MujocoSimulation": ("hylos.sim.mujoco", "MujocoSimulation"),
    "SafetyLimits": ("hylos.sim.mujoco", "SafetyLimits"),
    "SensorConfig": ("hylos.sim.mujoco", "SensorConfig"),
    "SimConfig": ("hylos.sim.mujoco", "SimConfig"),
    "SimResult": ("hylos.sim.mujoco", "SimResult"),
    "VideoConfig": ("hylos.sim.mujoco", "VideoConfig"),
    "hylos_simulation": ("hylos.sim.mujoco", "hylos_simulation"),
    "make_controller": ("hylos.sim.mujoco", "make_controller"),
    "ActuatorSettings": ("hylos.sim.mujoco.settings", "ActuatorSettings"),
    "ContactSettings": ("hylos.sim.mujoco.settings", "ContactSettings"),
    "apply_actuator_settings": ("hylos.sim.mujoco.settings", "apply_actuator_settings"),
    "apply_contact_settings": ("hylos.sim.mujoco.settings", "apply_contact_settings"),
    "add_terrain": ("hylos.sim.mujoco.terrain", "add_terrain"),
    "BUILTIN_SCENARIOS": ("hylos.sim.scenario", "BUILTIN_SCENARIOS"),
    "ENGINES": ("hylos.sim.scenario", "ENGINES"),
    "TERRAIN_TYPES": ("hylos.sim.scenario", "TERRAIN_TYPES"),
    "Scenario": ("hylos.sim.scenario", "Scenario"),
    "TerrainType": ("hylos.sim.scenario", "TerrainType"),
    "build_controller": ("hylos.sim.scenario", "build_controller"),
    "load_plugins": ("hylos.sim.scenario", "load_plugins"),
    "load_scenario": ("hylos.sim.scenario", "load_scenario"),
    "register_engine": ("hylos.sim.scenario", "register_engine"),
    "register_section": ("hylos.sim.scenario", "register_section"),
    "register_terrain": ("hylos.sim.scenario", "register_terrain"),
    "scenario_from_dict": ("hylos.sim.scenario", "scenario_from_dict"),
    "summarize": ("hylos.sim.summary", "summarize"),
}

__all__ = [
    "BUILTIN_SCENARIOS",
    "ENGINES",
    "STANDARD_CHANNELS",
    "TERRAIN_TYPES",
    "ActuatorSettings",
    "ContactSettings",
    "FaultConfig",
    "KinematicConfig",
    "KinematicSimulator",
    "LogBuilder",
    "MujocoSimulation",
    "SafetyLimits",
    "Scenario",
    "SensorConfig",
    "SimConfig",
    "SimLog",
    "SimResult",
    "TerrainType",
    "VideoConfig",
    "add_terrain",
    "apply_actuator_settings",
    "apply_contact_settings",
    "build_controller",
    "hylos_simulation",
    "load_plugins",
    "load_scenario",
    "make_controller",
    "quasi_static_criteria",
    "read_csv_log",
    "register_engine",
    "register_section",
    "register_terrain",
    "scenario_from_dict",
    "summarize",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
