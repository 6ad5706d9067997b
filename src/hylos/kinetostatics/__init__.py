"""Kinetostatics of wheel-legged vehicles (Section 2): contacts, velocity model, statics."""

from hylos.kinetostatics.contact import (
    CONTACT_MODELS,
    ContactGeometry,
    contact_frames,
    contact_geometry,
)
from hylos.kinetostatics.statics import (
    GRAVITY,
    StaticSolution,
    applied_wrench,
    generalized_gravity,
    joint_torques,
    passive_constraints,
    solve_contact_forces,
    solve_contact_forces_passive,
)
from hylos.kinetostatics.traction_optimal import (
    FORCE_METHODS,
    TractionOptimalSolution,
    traction_optimal_forces,
)
from hylos.kinetostatics.velocity import (
    leg_jacobians,
    locomotion_matrices,
    stack_jacobian,
    stack_locomotion,
)

__all__ = [
    "CONTACT_MODELS",
    "FORCE_METHODS",
    "GRAVITY",
    "ContactGeometry",
    "StaticSolution",
    "TractionOptimalSolution",
    "applied_wrench",
    "contact_frames",
    "contact_geometry",
    "generalized_gravity",
    "joint_torques",
    "leg_jacobians",
    "locomotion_matrices",
    "passive_constraints",
    "solve_contact_forces",
    "solve_contact_forces_passive",
    "stack_jacobian",
    "stack_locomotion",
    "traction_optimal_forces",
]
