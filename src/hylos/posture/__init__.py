"""Postures: placing a vehicle on a terrain, the posture vector (Eq. 15), sub-optimal posture."""

from hylos.posture.placement import GAP_TOLERANCE, Pose, attitude_on_normal, place_on_terrain
from hylos.posture.suboptimal import suboptimal_posture, suboptimal_wheelbases
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G, posture_from_contacts, posture_names

__all__ = [
    "GAP_TOLERANCE",
    "PITCH",
    "ROLL",
    "X_FIRST",
    "Z_G",
    "Pose",
    "attitude_on_normal",
    "place_on_terrain",
    "posture_from_contacts",
    "posture_names",
    "suboptimal_posture",
    "suboptimal_wheelbases",
]
