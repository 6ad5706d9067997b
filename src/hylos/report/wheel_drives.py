"""The report's optional section "torque-driven wheels" (``hylos reproduce --wheel-drives``):
the MuJoCo engine's wheel drives compared on the paper's irregular-terrain simulation and on a
30 deg slope crossed diagonally - rate servos, torque motors with Eq. 13's minimum-norm forces,
torque motors with the traction-optimal forces (:mod:`hylos.sim.mujoco.wheel_torque`).

Each run's numbers come from its summary (measured traction ratio, wheel slip, m_s, course);
the section's rows are "not in the paper" (the paper drives its wheels by speed).
"""

from __future__ import annotations

from collections.abc import Callable
from pathlib import Path
from typing import Any

from hylos.report import variant_sections
from hylos.report.document import Comparison
from hylos.report.variant_sections import VariantSection

SECTION_KEY = "wheel_drives"
SECTION_TITLE = "Not in the paper: torque-driven wheels (MuJoCo), three wheel drives"

#: the slope case: examples/scenarios/slope30_diagonal.toml as a table (the report does not
#: read the examples folder, which is not installed)
SLOPE30_DIAGONAL: dict[str, Any] = {
    "name": "slope30-diagonal",
    "description": "Rigid Hylos across a 30 deg slope at heading 45 deg, 0.10 m/s, MuJoCo",
    "duration": 6.0,
    "seed": 0,
    "vehicle": {"name": "hylos", "backend": "closed-form"},
    "terrain": {"type": "plane", "slope_deg": 30.0, "downhill_azimuth_deg": 0.0},
    "motion": {"speed": 0.10, "heading_deg": 45.0, "heading_gain": 1.0},
    "controller": {"type": "none", "normals": "known"},
    "sim": {"engine": "mujoco", "log_hz": 50.0},
    "sensors": {"inclinometer_noise_deg": 0.1},
    "mujoco": {"timestep": 0.002},
}

#: (key, scenario: a built-in name or a table, title, simulated time of --quick [s])
CASES: tuple[tuple[str, str | dict, str, float], ...] = (
    ("sim_irregular", "paper-sim-irregular", "paper-sim-irregular (sub-optimal control)", 6.0),
    ("slope30_diagonal", SLOPE30_DIAGONAL, "30° slope at heading 45°, rigid posture", 6.0),
)
#: (key, wheel_drive, torque_forces, label)
DRIVES = (
    ("speed", "speed", "traction-optimal", "speed servos"),
    ("torque_min_norm", "torque", "min-norm", "torque, min-norm"),
    ("torque_traction_optimal", "torque", "traction-optimal", "torque, traction-optimal"),
)
#: summary keys kept per run
KEEP = (
    "traction_ratio_max_mean",
    "traction_ratio_max_p95",
    "wheel_slip_speed_mean_m_per_s",
    "wheel_slip_speed_p95_m_per_s",
    "margin_min_rad",
    "distance_fraction",
    "tipped_over",
    "normal_std_max_N",
    "wheel_torque_fallback_ticks",
    "simulated_time_s",
)


#: the table's rows: (text, summary key, format)
QUANTITIES = (
    ("measured max ρ_i, mean over time", "traction_ratio_max_mean", ".3f"),
    ("wheel slip speed, mean [m/s]", "wheel_slip_speed_mean_m_per_s", ".2g"),
    ("m_s min [rad]", "margin_min_rad", ".3f"),
    ("course covered (fraction of the planned distance)", "distance_fraction", ".2f"),
    ("tipped over", "tipped_over", ""),
)


def section() -> VariantSection:
    """The section as data (:mod:`hylos.report.variant_sections`), from this module's
    :data:`CASES` and :data:`DRIVES`."""
    return VariantSection(
        key=SECTION_KEY,
        title=SECTION_TITLE,
        cases=CASES,
        variants=tuple(
            (key, {"mujoco.wheel_drive": drive, "mujoco.torque_forces": forces}, label)
            for key, drive, forces, label in DRIVES
        ),
        keep=KEEP,
        quantities=QUANTITIES,
        paper="speed-driven wheels only",
    )


def output_names() -> list[str]:
    """The files the section's runs write, relative to the report's folder."""
    return variant_sections.output_names(section())


def run_wheel_drives(
    out: Path, quick: bool, step: Callable[[str], None] | None = None
) -> tuple[dict[str, Any], dict[str, float]]:
    """Run every case with every drive; (results, wall times [s]). ``step(label)`` is called
    before each run (progress)."""
    return variant_sections.run_section(section(), out, quick, step)


def comparison_rows() -> list[Comparison]:
    """The section's rows: per case, each quantity for the three drives (servos / min-norm /
    traction-optimal), "not in the paper"."""
    return variant_sections.comparison_rows(section())


def notes(results: dict[str, Any]) -> list[str]:
    """The section's reading notes."""
    return [
        'With [mujoco] wheel_drive = "torque" the wheels are torque motors: at each control '
        "tick tau_i = r_w f_t,i (Eq. 9) of the chosen contact-force distribution, from the "
        "statics of the measured state (inclinometer, encoders, the controller's normals), plus "
        "a speed loop shared in proportion to the sensed wheel loads (docs/margins.md). The "
        "wheel torques set the longitudinal forces only; the lateral forces and the diagonal "
        "split of the normal forces stay those of the legs' servos and the contacts, so the "
        "measured max rho_i can sit at the friction limit on a wheel whatever the torques: "
        "compare the slip and the course covered too.",
        "On the 30° slope crossed at 45° the minimum-norm forces ask rho = 3.8 of the uphill "
        "rear wheel (hylos analyze --slope 30 --heading 45): with those torques the wheels "
        "slip and the rigid robot slides downhill (course covered far above 1); the "
        "traction-optimal torques ask tan 30° = 0.577 of "
        "every wheel and drive the planned course like the servos.",
    ]
