"""Posture control (Sections 4.2-4.3): the inverse velocity model and the posture controller.

Modules: ``controller`` (the tick, Eq. 24), ``tick_io`` (readings, target input, commands),
``targets`` (sub-optimal Eq. 28 and fixed), ``optimal_target`` (on-line Eq. 12), ``guard``
(never worse than the rigid posture), ``ground_plane`` (average contact plane), ``actuator_limits``
(speed scale, joint stops), ``compiled_step`` (the compiled Hylos tick), ``inverse_velocity``
(Eq. 18-23), ``leg_corrections`` (lateral row, steering compensation), ``load_balance`` (twist
extension), ``jit`` / ``jit_tree`` (compiled math).
"""

from hylos.control.controller import NORMAL_ESTIMATORS, PostureController
from hylos.control.ground_plane import average_plane_normal
from hylos.control.guard import GuardedTarget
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
from hylos.control.optimal_target import DEFAULT_SLIDE_MARGIN, OptimalTarget
from hylos.control.targets import FixedTarget, SuboptimalTarget, nominal_posture
from hylos.control.tick_io import ControlCommand, PostureTarget, SensorReading, TargetInput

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
