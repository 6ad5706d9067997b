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

import sys as _sys
import types as _types

from hylos.analysis import (
    Evaluation,
    PostureAnalysis,
    analyze,
    evaluate,
    nominal_on_slope,
    slope_terrain,
)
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
from hylos.posture import compute_slope_map as slope_map
from hylos.posture import optimal_posture as optimize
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
    "load_scenario",
    "nominal_on_slope",
    "optimize",
    "place_on_terrain",
    "simulate",
    "slope_map",
    "slope_terrain",
    "suboptimal_posture",
]

#: Attributes imported on first use (they load the simulation engines, MuJoCo included).
_LAZY = {
    "simulate": ("hylos.run_scenario", "simulate"),
    "load_scenario": ("hylos.sim.scenario", "load_scenario"),
}


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module 'hylos' has no attribute {name!r}")


class _CallableSlopeMapModule(_types.ModuleType):
    """``hylos.posture.slope_map`` is both the module (``from hylos.posture.slope_map import
    SlopeMap`` keeps working) and, called, the function ``compute_slope_map``: so that
    ``from hylos.posture import slope_map; slope_map(vehicle)`` does what it reads."""

    def __call__(self, *args, **kwargs):
        return self.slope_map(*args, **kwargs)


_sys.modules["hylos.posture.slope_map"].__class__ = _CallableSlopeMapModule
