"""Postures: placement on a terrain, the posture vector (Eq. 15) and its inverse, the sub-optimal
posture (Eq. 28), the optimal posture (Eq. 12, 13) and the slope maps of Fig. 8."""

#: the names below, imported on first use (PEP 562): importing the package loads none of
#: its modules, so a process imports only what it uses (a one-off run starts faster)
_LAZY = {
    "INVERSE_METHODS": ("hylos.posture.inverse", "INVERSE_METHODS"),
    "HylosIK": ("hylos.posture.inverse", "HylosIK"),
    "PostureSolution": ("hylos.posture.inverse", "PostureSolution"),
    "check_posture_vector": ("hylos.posture.inverse", "check_posture_vector"),
    "configuration_to_posture": ("hylos.posture.inverse", "configuration_to_posture"),
    "hylos_plane_ik": ("hylos.posture.inverse", "hylos_plane_ik"),
    "newton_inverse": ("hylos.posture.inverse", "newton_inverse"),
    "posture_to_configuration": ("hylos.posture.inverse", "posture_to_configuration"),
    "OPTIMIZER_METHODS": ("hylos.posture.optimal", "METHODS"),
    "CriteriaTerms": ("hylos.posture.optimal", "CriteriaTerms"),
    "IterationRecord": ("hylos.posture.optimal", "IterationRecord"),
    "OptimalPosture": ("hylos.posture.optimal", "OptimalPosture"),
    "OptimizationStatus": ("hylos.posture.optimal", "OptimizationStatus"),
    "criteria_terms": ("hylos.posture.optimal", "criteria_terms"),
    "default_clearance": ("hylos.posture.optimal", "default_clearance"),
    "default_posture_bounds": ("hylos.posture.optimal", "default_posture_bounds"),
    "nominal_posture_vector": ("hylos.posture.optimal", "nominal_posture_vector"),
    "optimal_posture": ("hylos.posture.optimal", "optimal_posture"),
    "GAP_TOLERANCE": ("hylos.posture.placement", "GAP_TOLERANCE"),
    "Pose": ("hylos.posture.placement", "Pose"),
    "attitude_on_normal": ("hylos.posture.placement", "attitude_on_normal"),
    "place_on_terrain": ("hylos.posture.placement", "place_on_terrain"),
    "SLOPE_MAP_CRITERIA": ("hylos.posture.slope_map", "CRITERIA"),
    "SLOPE_MAP_POSTURES": ("hylos.posture.slope_map", "POSTURES"),
    "SlopeMap": ("hylos.posture.slope_map", "SlopeMap"),
    "first_crossing": ("hylos.posture.slope_map", "first_crossing"),
    "suboptimal_on_slope": ("hylos.posture.slope_map", "suboptimal_on_slope"),
    "compute_slope_map": ("hylos.posture.slope_map", "slope_map"),
    "suboptimal_posture": ("hylos.posture.suboptimal", "suboptimal_posture"),
    "suboptimal_wheelbases": ("hylos.posture.suboptimal", "suboptimal_wheelbases"),
    "PITCH": ("hylos.posture.vector", "PITCH"),
    "ROLL": ("hylos.posture.vector", "ROLL"),
    "X_FIRST": ("hylos.posture.vector", "X_FIRST"),
    "Z_G": ("hylos.posture.vector", "Z_G"),
    "posture_from_contacts": ("hylos.posture.vector", "posture_from_contacts"),
    "posture_names": ("hylos.posture.vector", "posture_names"),
}

__all__ = [
    "GAP_TOLERANCE",
    "INVERSE_METHODS",
    "OPTIMIZER_METHODS",
    "PITCH",
    "ROLL",
    "SLOPE_MAP_CRITERIA",
    "SLOPE_MAP_POSTURES",
    "X_FIRST",
    "Z_G",
    "CriteriaTerms",
    "HylosIK",
    "IterationRecord",
    "OptimalPosture",
    "OptimizationStatus",
    "Pose",
    "PostureSolution",
    "SlopeMap",
    "attitude_on_normal",
    "check_posture_vector",
    "compute_slope_map",
    "configuration_to_posture",
    "criteria_terms",
    "default_clearance",
    "default_posture_bounds",
    "first_crossing",
    "hylos_plane_ik",
    "newton_inverse",
    "nominal_posture_vector",
    "optimal_posture",
    "place_on_terrain",
    "posture_from_contacts",
    "posture_names",
    "posture_to_configuration",
    "suboptimal_on_slope",
    "suboptimal_posture",
    "suboptimal_wheelbases",
]


def __getattr__(name: str):
    if name in _LAZY:
        import importlib

        module, attr = _LAZY[name]
        value = getattr(importlib.import_module(module), attr)
        globals()[name] = value
        return value
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


def __dir__():
    return sorted(set(globals()) | set(_LAZY))
