"""Vehicle models: the Vehicle interface, Hylos (closed form and MuJoCo), generic MJCF/URDF."""

from hylos.model.hylos_closed_form import LEG_NAMES, HylosClosedForm
from hylos.model.loader import load_vehicle_file
from hylos.model.mjcf_hylos import hylos_mjcf, hylos_mujoco_vehicle
from hylos.model.mobility import MobilityIndex, mobility_index
from hylos.model.mujoco_vehicle import LegSpec, MujocoVehicle, VehicleSpec
from hylos.model.params import HylosParams, load_params
from hylos.model.registry import BACKENDS, builtin_robot_names, get_vehicle, vehicle_mjcf
from hylos.model.vehicle import INERT, POSTURE, STEERING, WHEEL, ChainGeometry, Vehicle

__all__ = [
    "BACKENDS",
    "INERT",
    "LEG_NAMES",
    "POSTURE",
    "STEERING",
    "WHEEL",
    "ChainGeometry",
    "HylosClosedForm",
    "HylosParams",
    "LegSpec",
    "MobilityIndex",
    "MujocoVehicle",
    "Vehicle",
    "VehicleSpec",
    "builtin_robot_names",
    "get_vehicle",
    "hylos_mjcf",
    "hylos_mujoco_vehicle",
    "load_params",
    "load_vehicle_file",
    "mobility_index",
    "vehicle_mjcf",
]
