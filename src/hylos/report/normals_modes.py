"""The report's optional section "contact normals" (``hylos reproduce --normals-modes``): the
controller's three normals modes (``[controller] normals``: the terrain's own, the paper's
average plane, the rolling estimate of :mod:`hylos.control.normal_estimation`) compared on the
paper's irregular-terrain simulation (MuJoCo), against MuJoCo's own contact normals
(:mod:`hylos.sim.normal_error`). Not in the paper, whose experiments used the average plane.
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from hylos.report import variant_sections
from hylos.report.document import Comparison
from hylos.report.variant_sections import VariantSection

SECTION_KEY = "normals_modes"
SECTION_TITLE = "Not in the paper: the controller's contact normals (MuJoCo), three modes"

#: (key, scenario, title, simulated time of --quick [s])
CASES: tuple[tuple[str, str | dict, str, float], ...] = (
    ("sim_irregular", "paper-sim-irregular", "paper-sim-irregular (sub-optimal control)", 6.0),
)
#: (key, [controller] normals, label)
MODES = (
    ("known", "known", "known (oracle)"),
    ("average_plane", "average-plane", "average plane"),
    ("estimated", "estimated", "estimated"),
)
#: the table's rows: (text, summary key, format)
QUANTITIES = (
    ("normal error, mean [°]", "normal_error_mean_deg", ".2f"),
    ("normal error, max [°]", "normal_error_max_deg", ".1f"),
    ("normal error in the wheel plane, mean [°]", "normal_error_in_plane_mean_deg", ".2f"),
    ("normal error sideways, mean [°]", "normal_error_sideways_mean_deg", ".2f"),
    ("max roll error after settling [°]", "roll_error_max_after_settling_deg", ".2f"),
    ("normal-force std, max [N]", "normal_std_max_N", ".1f"),
    ("m_s min [rad]", "margin_min_rad", ".3f"),
)
KEEP = tuple(key for _, key, _ in QUANTITIES) + ("simulated_time_s", "normals")


def section() -> VariantSection:
    """The section as data (:mod:`hylos.report.variant_sections`)."""
    return VariantSection(
        key=SECTION_KEY,
        title=SECTION_TITLE,
        cases=CASES,
        variants=tuple((key, {"controller.normals": mode}, label) for key, mode, label in MODES),
        keep=KEEP,
        quantities=QUANTITIES,
        paper="average plane only",
    )


def output_names() -> list[str]:
    """The files the section's runs write, relative to the report's folder."""
    return variant_sections.output_names(section())


def run_normals_modes(
    out: Path, quick: bool, step: Callable[[str], None] | None = None
) -> tuple[dict[str, Any], dict[str, float]]:
    """Run every case with every normals mode; (results, wall times [s])."""
    return variant_sections.run_section(section(), out, quick, step)


def comparison_rows() -> list[Comparison]:
    """The section's rows, "not in the paper"."""
    return variant_sections.comparison_rows(section())


def notes(results: dict[str, Any]) -> list[str]:
    """The section's reading notes."""
    return [
        "The normal error is the angle between the normals the controller used and MuJoCo's "
        "own contact normals, at every control tick, wheels on the ground; it is split about "
        "each wheel's axis into the contact angle in the wheel's plane (what rolling observes) "
        "and the sideways tilt out of it.",
        "The rolling estimate corrects the average plane in each wheel's plane only: a wheel "
        "rolling straight gives no information about the sideways tilt under it (its centre "
        "moves in the tilted tangent plane whatever that tilt), which is most of the average "
        "plane's error on this terrain. Halving the error needs a sensor beyond rolling "
        "kinematics (README, 'contact normals').",
    ]
