"""Posture control (Sections 4.2-4.3): the inverse velocity model and the posture controller.

Modules: ``controller`` (the tick, Eq. 24), ``tick_io`` (readings, target input, commands),
``targets`` (sub-optimal Eq. 28 and fixed), ``optimal_target`` (on-line Eq. 12), ``guard``
(never worse than the rigid posture), ``ground_plane`` (average contact plane), ``actuator_limits``
(speed scale, joint stops), ``compiled_step`` (the compiled Hylos tick), ``inverse_velocity``
(Eq. 18-23), ``leg_corrections`` (lateral row, steering compensation), ``load_balance`` (twist
extension), ``jit`` / ``jit_tree`` (compiled math).
"""

from hylos._lazy import lazy_exports

# a function named like its module: imported now, so that the name is the function
from hylos.control.inverse_velocity import inverse_velocity

#: the names below, imported on first use (PEP 562): importing the package loads none of
#: its modules, so a process imports only what it uses (a one-off run starts faster)
_LAZY = {
    "NORMAL_ESTIMATORS": ("hylos.control.controller", "NORMAL_ESTIMATORS"),
    "PostureController": ("hylos.control.controller", "PostureController"),
    "average_plane_normal": ("hylos.control.ground_plane", "average_plane_normal"),
    "GuardedTarget": ("hylos.control.guard", "GuardedTarget"),
    "ZG_MODELS": ("hylos.control.inverse_velocity", "ZG_MODELS"),
    "InverseVelocity": ("hylos.control.inverse_velocity", "InverseVelocity"),
    "coupling_matrix": ("hylos.control.inverse_velocity", "coupling_matrix"),
    "generic_steering_angle": ("hylos.control.steering_angles", "generic_steering_angle"),
    "hylos_steering_angle": ("hylos.control.steering_angles", "hylos_steering_angle"),
    "platform_contacts": ("hylos.control.inverse_velocity", "platform_contacts"),
    "posture_inverse_velocity": ("hylos.control.inverse_velocity", "posture_inverse_velocity"),
    "reduced_matrices": ("hylos.control.inverse_velocity", "reduced_matrices"),
    "selection_matrices": ("hylos.control.inverse_velocity", "selection_matrices"),
    "DEFAULT_TWIST_GAIN": ("hylos.control.load_balance", "DEFAULT_TWIST_GAIN"),
    "support_null_projector": ("hylos.control.load_balance", "support_null_projector"),
    "twist_mode": ("hylos.control.load_balance", "twist_mode"),
    "twist_rates": ("hylos.control.load_balance", "twist_rates"),
    "DEFAULT_SLIDE_MARGIN": ("hylos.control.optimal_target", "DEFAULT_SLIDE_MARGIN"),
    "OptimalTarget": ("hylos.control.optimal_target", "OptimalTarget"),
    "FixedTarget": ("hylos.control.targets", "FixedTarget"),
    "SuboptimalTarget": ("hylos.control.targets", "SuboptimalTarget"),
    "nominal_posture": ("hylos.control.targets", "nominal_posture"),
    "ControlCommand": ("hylos.control.tick_io", "ControlCommand"),
    "PostureTarget": ("hylos.control.tick_io", "PostureTarget"),
    "SensorReading": ("hylos.control.tick_io", "SensorReading"),
    "TargetInput": ("hylos.control.tick_io", "TargetInput"),
}

__all__ = [
    "DEFAULT_SLIDE_MARGIN",
    "DEFAULT_TWIST_GAIN",
    "GuardedTarget",
    "NORMAL_ESTIMATORS",
    "support_null_projector",
    "twist_mode",
    "twist_rates",
    "ZG_MODELS",
    "ControlCommand",
    "FixedTarget",
    "InverseVelocity",
    "OptimalTarget",
    "PostureController",
    "PostureTarget",
    "SensorReading",
    "SuboptimalTarget",
    "TargetInput",
    "average_plane_normal",
    "coupling_matrix",
    "generic_steering_angle",
    "hylos_steering_angle",
    "inverse_velocity",
    "nominal_posture",
    "platform_contacts",
    "posture_inverse_velocity",
    "reduced_matrices",
    "selection_matrices",
]


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
