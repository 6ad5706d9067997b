"""Postures: placement on a terrain, the posture vector (Eq. 15) and its inverse, the sub-optimal
posture (Eq. 28), the optimal posture (Eq. 12, 13) and the slope maps of Fig. 8."""

from hylos.posture.inverse import (
    INVERSE_METHODS,
    HylosIK,
    PostureSolution,
    check_posture_vector,
    configuration_to_posture,
    hylos_plane_ik,
    newton_inverse,
    posture_to_configuration,
)
from hylos.posture.optimal import METHODS as OPTIMIZER_METHODS
from hylos.posture.optimal import (
    CriteriaTerms,
    IterationRecord,
    OptimalPosture,
    OptimizationStatus,
    criteria_terms,
    default_clearance,
    default_posture_bounds,
    nominal_posture_vector,
    optimal_posture,
)
from hylos.posture.placement import GAP_TOLERANCE, Pose, attitude_on_normal, place_on_terrain
from hylos.posture.slope_map import CRITERIA as SLOPE_MAP_CRITERIA
from hylos.posture.slope_map import POSTURES as SLOPE_MAP_POSTURES
from hylos.posture.slope_map import SlopeMap, first_crossing, suboptimal_on_slope
from hylos.posture.slope_map import slope_map as compute_slope_map
from hylos.posture.suboptimal import suboptimal_posture, suboptimal_wheelbases
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G, posture_from_contacts, posture_names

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
