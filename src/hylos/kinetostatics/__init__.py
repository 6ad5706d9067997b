"""Kinetostatics of wheel-legged vehicles (Section 2): contacts, velocity model, statics."""

from hylos._lazy import lazy_exports

#: the names below, imported on first use (PEP 562): importing the package loads none of
#: its modules, so a process imports only what it uses (a one-off run starts faster)
_LAZY = {
    "CONTACT_MODELS": ("hylos.kinetostatics.contact", "CONTACT_MODELS"),
    "ContactGeometry": ("hylos.kinetostatics.contact", "ContactGeometry"),
    "contact_frames": ("hylos.kinetostatics.contact", "contact_frames"),
    "contact_geometry": ("hylos.kinetostatics.contact", "contact_geometry"),
    "GRAVITY": ("hylos.kinetostatics.statics", "GRAVITY"),
    "StaticSolution": ("hylos.kinetostatics.statics", "StaticSolution"),
    "applied_wrench": ("hylos.kinetostatics.statics", "applied_wrench"),
    "generalized_gravity": ("hylos.kinetostatics.statics", "generalized_gravity"),
    "joint_torques": ("hylos.kinetostatics.statics", "joint_torques"),
    "passive_constraints": ("hylos.kinetostatics.statics", "passive_constraints"),
    "solve_contact_forces": ("hylos.kinetostatics.statics", "solve_contact_forces"),
    "solve_contact_forces_passive": ("hylos.kinetostatics.statics", "solve_contact_forces_passive"),
    "FORCE_METHODS": ("hylos.kinetostatics.traction_optimal", "FORCE_METHODS"),
    "TractionOptimalSolution": ("hylos.kinetostatics.traction_optimal", "TractionOptimalSolution"),
    "traction_optimal_forces": ("hylos.kinetostatics.traction_optimal", "traction_optimal_forces"),
    "leg_jacobians": ("hylos.kinetostatics.velocity", "leg_jacobians"),
    "locomotion_matrices": ("hylos.kinetostatics.velocity", "locomotion_matrices"),
    "stack_jacobian": ("hylos.kinetostatics.velocity", "stack_jacobian"),
    "stack_locomotion": ("hylos.kinetostatics.velocity", "stack_locomotion"),
}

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


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
