"""hylos: stability and traction of wheel-legged, reconfigurable vehicles.

Implements Grand, BenAmar, Plumet and Bidaud, *Stability and traction optimization of
reconfigurable vehicles - application to the hybrid wheel-legged robot Hylos*: the kinetostatic
model (Section 2), the locomotion criteria (Section 3.1), posture optimisation and control
(Sections 3.2-4) and simulation (Section 5). Conventions: docs/conventions.md.

The shortest paths:

    hylos.analyze(vehicle, q, pose, terrain)       # criteria of one posture (Eqs. 8-13)
    hylos.optimize(vehicle, terrain, yaw)          # p* = argmin Phi (Eq. 12), optimal_posture
    hylos.slope_map(vehicle)                       # the limits of Fig. 8 (compute_slope_map)
    hylos.simulate("paper-sim-irregular", engine="kinematic", duration=5.0)   # a SimLog
"""

from hylos.errors import (
    HylosError,
    InvalidParameterError,
    ModelFileError,
    ScenarioError,
    SensorError,
    SimulationError,
    SingularConfigurationError,
    UnknownRobotError,
    UnreachablePostureError,
    WheelsOffGroundError,
)

__version__ = "0.1.0"

__all__ = [
    "ChainGeometry",
    "Evaluation",
    "HylosClosedForm",
    "HylosError",
    "HylosParams",
    "InvalidParameterError",
    "ModelFileError",
    "PlaneTerrain",
    "Pose",
    "PostureAnalysis",
    "ScenarioError",
    "SensorError",
    "SimulationError",
    "SingularConfigurationError",
    "Terrain",
    "UnknownRobotError",
    "UnreachablePostureError",
    "Vehicle",
    "WheelsOffGroundError",
    "__version__",
    "analyze",
    "builtin_robot_names",
    "get_vehicle",
    "evaluate",
    "load_params",
    "load_scenario",
    "nominal_on_slope",
    "optimize",
    "place_on_terrain",
    "simulate",
    "slope_map",
    "slope_terrain",
    "suboptimal_posture",
]

from hylos._lazy import lazy_exports

#: Attributes imported on first use: ``import hylos`` (and the CLI) loads no SciPy, MuJoCo or
#: numba until a name that needs them is used (a one-off process starts faster).
_LAZY = {
    "Evaluation": ("hylos.analysis", "Evaluation"),
    "PostureAnalysis": ("hylos.analysis", "PostureAnalysis"),
    "analyze": ("hylos.analysis", "analyze"),
    "evaluate": ("hylos.analysis", "evaluate"),
    "nominal_on_slope": ("hylos.analysis", "nominal_on_slope"),
    "slope_terrain": ("hylos.analysis", "slope_terrain"),
    "HylosClosedForm": ("hylos.model.hylos_closed_form", "HylosClosedForm"),
    "HylosParams": ("hylos.model.params", "HylosParams"),
    "load_params": ("hylos.model.params", "load_params"),
    "builtin_robot_names": ("hylos.model.registry", "builtin_robot_names"),
    "get_vehicle": ("hylos.model.registry", "get_vehicle"),
    "ChainGeometry": ("hylos.model.vehicle", "ChainGeometry"),
    "Vehicle": ("hylos.model.vehicle", "Vehicle"),
    "Pose": ("hylos.posture", "Pose"),
    "place_on_terrain": ("hylos.posture", "place_on_terrain"),
    "suboptimal_posture": ("hylos.posture", "suboptimal_posture"),
    "slope_map": ("hylos.posture", "compute_slope_map"),
    "optimize": ("hylos.posture", "optimal_posture"),
    "PlaneTerrain": ("hylos.terrain", "PlaneTerrain"),
    "Terrain": ("hylos.terrain", "Terrain"),
    "simulate": ("hylos.run_scenario", "simulate"),
    "load_scenario": ("hylos.sim.scenario", "load_scenario"),
}


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
