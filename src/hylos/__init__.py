"""hylos: stability and traction of wheel-legged, reconfigurable vehicles.

Implements Grand, BenAmar, Plumet and Bidaud, *Stability and traction optimization of
reconfigurable vehicles - application to the hybrid wheel-legged robot Hylos*: the kinetostatic
model (Section 2), the locomotion criteria (Section 3.1), posture optimisation and control
(Sections 3.2-4) and simulation (Section 5). Conventions: docs/conventions.md.
"""

from hylos.analysis import Evaluation, PostureAnalysis, analyze, evaluate, nominal_on_slope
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
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.params import HylosParams, load_params
from hylos.model.registry import builtin_robot_names, get_vehicle
from hylos.model.vehicle import ChainGeometry, Vehicle
from hylos.posture import Pose, place_on_terrain, suboptimal_posture
from hylos.terrain import PlaneTerrain, Terrain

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
    "nominal_on_slope",
    "place_on_terrain",
    "suboptimal_posture",
]
