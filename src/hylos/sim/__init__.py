"""Simulation: the kinematic (quasi-static) engine, the MuJoCo dynamic engine, scenarios, logs."""

from hylos.sim.kinematic import KinematicConfig, KinematicSimulator, quasi_static_criteria
from hylos.sim.log import STANDARD_CHANNELS, LogBuilder, SimLog, read_csv_log
from hylos.sim.mujoco import (
    FaultConfig,
    MujocoSimulation,
    SafetyLimits,
    SensorConfig,
    SimConfig,
    SimResult,
    VideoConfig,
    hylos_simulation,
    make_controller,
)
from hylos.sim.mujoco.settings import (
    ActuatorSettings,
    ContactSettings,
    apply_actuator_settings,
    apply_contact_settings,
)
from hylos.sim.mujoco.terrain import add_terrain
from hylos.sim.scenario import (
    BUILTIN_SCENARIOS,
    ENGINES,
    TERRAIN_TYPES,
    Scenario,
    TerrainType,
    build_controller,
    load_plugins,
    load_scenario,
    register_engine,
    register_section,
    register_terrain,
    scenario_from_dict,
)
from hylos.sim.summary import summarize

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
