"""Vehicle models: the Vehicle interface, Hylos (closed form and MuJoCo), generic MJCF/URDF."""

from hylos._lazy import lazy_exports

#: the names below, imported on first use (PEP 562): importing the package loads none of
#: its modules, so a process imports only what it uses (a one-off run starts faster)
_LAZY = {
    "LEG_NAMES": ("hylos.model.hylos_closed_form", "LEG_NAMES"),
    "HylosClosedForm": ("hylos.model.hylos_closed_form", "HylosClosedForm"),
    "load_vehicle_file": ("hylos.model.loader", "load_vehicle_file"),
    "hylos_mjcf": ("hylos.model.mjcf_hylos", "hylos_mjcf"),
    "hylos_mujoco_vehicle": ("hylos.model.mjcf_hylos", "hylos_mujoco_vehicle"),
    "MobilityIndex": ("hylos.model.mobility", "MobilityIndex"),
    "mobility_index": ("hylos.model.mobility", "mobility_index"),
    "LegSpec": ("hylos.model.mujoco_vehicle", "LegSpec"),
    "MujocoVehicle": ("hylos.model.mujoco_vehicle", "MujocoVehicle"),
    "VehicleSpec": ("hylos.model.mujoco_vehicle", "VehicleSpec"),
    "HylosParams": ("hylos.model.params", "HylosParams"),
    "load_params": ("hylos.model.params", "load_params"),
    "BACKENDS": ("hylos.model.registry", "BACKENDS"),
    "builtin_robot_names": ("hylos.model.registry", "builtin_robot_names"),
    "get_vehicle": ("hylos.model.registry", "get_vehicle"),
    "vehicle_mjcf": ("hylos.model.registry", "vehicle_mjcf"),
    "INERT": ("hylos.model.vehicle", "INERT"),
    "POSTURE": ("hylos.model.vehicle", "POSTURE"),
    "STEERING": ("hylos.model.vehicle", "STEERING"),
    "WHEEL": ("hylos.model.vehicle", "WHEEL"),
    "ChainGeometry": ("hylos.model.vehicle", "ChainGeometry"),
    "Vehicle": ("hylos.model.vehicle", "Vehicle"),
}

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


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
