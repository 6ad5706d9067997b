"""Locomotion criteria of Section 3.1: stability (Eq. 10), traction (Eq. 11), objective (Eq. 12);
the static and energy stability margins beside the force-angle one."""

from hylos.criteria.margins import (
    MARGIN_UNITS,
    axis_margins,
    energy_heights,
    energy_margins,
    static_margins,
)
from hylos.criteria.objective import objective
from hylos.criteria.stability import (
    ANGLE_METHODS,
    STABILITY_METHODS,
    margin_unit,
    stability_margin,
    tipover_angles,
)
from hylos.criteria.traction import slipping, traction_ratios

__all__ = [
    "ANGLE_METHODS",
    "MARGIN_UNITS",
    "STABILITY_METHODS",
    "axis_margins",
    "energy_heights",
    "energy_margins",
    "margin_unit",
    "objective",
    "slipping",
    "stability_margin",
    "static_margins",
    "tipover_angles",
    "traction_ratios",
]
