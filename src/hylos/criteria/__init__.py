"""Locomotion criteria of Section 3.1: stability (Eq. 10), traction (Eq. 11), objective (Eq. 12);
the static and energy stability margins beside the force-angle one."""

from hylos._lazy import lazy_exports

# a function named like its module: imported now, so that the name is the function
from hylos.criteria.objective import objective

#: the names below, imported on first use (PEP 562): importing the package loads none of
#: its modules, so a process imports only what it uses (a one-off run starts faster)
_LAZY = {
    "MARGIN_UNITS": ("hylos.criteria.margins", "MARGIN_UNITS"),
    "axis_margins": ("hylos.criteria.margins", "axis_margins"),
    "energy_heights": ("hylos.criteria.margins", "energy_heights"),
    "energy_margins": ("hylos.criteria.margins", "energy_margins"),
    "static_margins": ("hylos.criteria.margins", "static_margins"),
    "ANGLE_METHODS": ("hylos.criteria.stability", "ANGLE_METHODS"),
    "STABILITY_METHODS": ("hylos.criteria.stability", "STABILITY_METHODS"),
    "margin_unit": ("hylos.criteria.stability", "margin_unit"),
    "stability_margin": ("hylos.criteria.stability", "stability_margin"),
    "tipover_angles": ("hylos.criteria.stability", "tipover_angles"),
    "slipping": ("hylos.criteria.traction", "slipping"),
    "traction_ratios": ("hylos.criteria.traction", "traction_ratios"),
}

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


__getattr__, __dir__ = lazy_exports(__name__, _LAZY, globals())
