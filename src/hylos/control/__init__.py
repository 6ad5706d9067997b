"""Posture control (Sections 4.2-4.3): the inverse velocity model and the posture controller."""

from hylos.control.controller import (
    ControlCommand,
    FixedTarget,
    OptimalTarget,
    PostureController,
    PostureTarget,
    SensorReading,
    SuboptimalTarget,
    TargetInput,
    average_plane_normal,
    nominal_posture,
)
from hylos.control.inverse_velocity import (
    ZG_MODELS,
    InverseVelocity,
    coupling_matrix,
    generic_steering_angle,
    hylos_steering_angle,
    inverse_velocity,
    platform_contacts,
    posture_inverse_velocity,
    reduced_matrices,
    selection_matrices,
)
from hylos.control.load_balance import (
    DEFAULT_TWIST_GAIN,
    support_null_projector,
    twist_mode,
    twist_rates,
)

__all__ = [
    "DEFAULT_TWIST_GAIN",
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
