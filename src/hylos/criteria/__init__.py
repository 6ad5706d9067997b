"""Locomotion criteria of Section 3.1: stability (Eq. 10), traction (Eq. 11), objective (Eq. 12)."""

from hylos.criteria.objective import objective
from hylos.criteria.stability import STABILITY_METHODS, stability_margin, tipover_angles
from hylos.criteria.traction import slipping, traction_ratios

__all__ = [
    "STABILITY_METHODS",
    "objective",
    "slipping",
    "stability_margin",
    "tipover_angles",
    "traction_ratios",
]
