"""The paper's claims, one :class:`~hylos.report.document.Comparison` row each, by figure.

Each row quotes the paper (text), names the keys of the run's ``results.json`` that hold our
values, and carries the rule that decides its verdict from those values (``check``): a claim
stated as a bound ("< 1 deg") is reproduced when our value keeps it; a claim stated as a value
("16 / 42 N") when ours is within :data:`REL_TOL` of it (or :data:`ABS_TOL_DEG` for angles);
a shape claim ("smaller across the slope") when the shape holds. Rows without a check are ours
only ("not in the paper", e.g. the on-line optimal control the paper could not run).
"""

from __future__ import annotations

import math
from typing import Any

from hylos.report.document import Comparison

#: relative tolerance of a claim stated as a value
REL_TOL = 0.25
#: [deg] absolute tolerance of an angle stated as a value (the larger of the two applies)
ABS_TOL_DEG = 2.0

#: section keys and titles, in the paper's order
SECTIONS = {
    "fig8": "Fig. 8: stability and controllability limits on slopes",
    "figs9_12": "Figs. 9-12: simulation on irregular asymmetric terrain, 0.30 m/s",
    "figs13_14": "Figs. 13-14: experiment 1, two slopes 18° / 34°, heading 38°, 0.15 m/s",
    "figs15_16": "Figs. 15-16: experiment 2, asymmetric irregular terrain, heading 0, 0.08 m/s",
}

#: Fig. 14's experiment: slope [deg] and heading [deg] of the steeper slope (Section 5.3)
EXP1_SLOPE_DEG, EXP1_HEADING_DEG = 34.0, 38.0


def near(paper: float, angle: bool = False):
    """A check: the value is within REL_TOL of ``paper`` (or ABS_TOL_DEG for an angle)."""

    def check(value: float) -> bool:
        tol = max(REL_TOL * abs(paper), ABS_TOL_DEG if angle else 0.0)
        return abs(float(value) - paper) <= tol

    return check


def eq29_ground_angles(slope_deg: float, heading_deg: float) -> tuple[float, float]:
    """(pitch, roll) [deg] of the rigid nominal posture on a plane of slope eta_s at heading
    theta_s (Eq. 29): asin(cos theta_s sin eta_s), asin(sin theta_s sin eta_s)."""
    eta, theta = math.radians(slope_deg), math.radians(heading_deg)
    return (
        math.degrees(math.asin(math.cos(theta) * math.sin(eta))),
        math.degrees(math.asin(math.sin(theta) * math.sin(eta))),
    )


def fig8_rows() -> list[Comparison]:
    s = "fig8"
    return [
        Comparison(
            "nominal stability limit, worst heading [deg]",
            "smallest at θ_s = 90° (gauge < wheelbase)",
            ("fig8.nominal.stability.worst_heading_deg",),
            ".0f",
            check=lambda h: min(abs(h - 90.0), abs(h - 270.0)) <= 5.0,
            why="weakest heading elsewhere",
            section=s,
        ),
        Comparison(
            "nominal stability limit at θ_s = 0° / 90° [deg]",
            "smaller at 90° (not given numerically)",
            ("fig8.nominal.stability.at_0_deg", "fig8.nominal.stability.at_90_deg"),
            ".1f",
            check=lambda a, b: b < a,
            why="not smaller across the slope",
            section=s,
        ),
        Comparison(
            "nominal controllability limit at 0° / 90° [deg]",
            "smaller at 90° (not given numerically)",
            ("fig8.nominal.controllability.at_0_deg", "fig8.nominal.controllability.at_90_deg"),
            ".1f",
            check=lambda a, b: b < a,
            why="not smaller across the slope",
            section=s,
        ),
        Comparison(
            "sub-optimal controllability limit, min / max over headings; atan f_s [deg]",
            "isotropic",
            (
                "fig8.suboptimal.controllability.min_deg",
                "fig8.suboptimal.controllability.max_deg",
                "fig8.atan_friction_deg",
            ),
            ".1f",
            "isotropic at atan f_s: the level platform's wheels all see the slope's friction need",
            check=lambda lo, hi, _atan: hi - lo <= 1.0,
            why="depends on the heading by more than 1°",
            section=s,
        ),
        Comparison(
            "sub-optimal domain contains the nominal one (both limits, every heading)",
            "yes, far larger",
            ("fig8.suboptimal_contains_nominal",),
            check=bool,
            why="a heading where the sub-optimal limit is smaller",
            section=s,
        ),
        Comparison(
            "sub-optimal stability limit, min over headings [deg]; reached on the grid",
            "theoretically very large",
            ("fig8.suboptimal.stability.min_deg", "fig8.suboptimal.stability.reached_on_grid"),
            ".1f",
            "not reached: beyond the grid's largest slope (drawn as '≥' in the figure)",
            check=lambda lo, _reached: lo >= 50.0,
            why="below 50° at some heading",
            section=s,
        ),
        Comparison(
            "sub-optimal leg-workspace limit at 0° / 90°; sub-optimal stability min [deg]",
            "limits the sub-optimal domain in practice (|α_i|, |β_i| < 50°)",
            (
                "fig8.suboptimal.workspace.at_0_deg",
                "fig8.suboptimal.workspace.at_90_deg",
                "fig8.suboptimal.stability.min_deg",
            ),
            ".1f",
            "our assumed leg dimensions",
            check=lambda w0, w90, stab: max(w0, w90) < stab,
            why="the stability limit comes first",
            section=s,
        ),
    ]


def irregular_rows(results: dict[str, Any], key: str, engine: str) -> list[Comparison]:
    """Rows of the simulation on irregular terrain (Figs. 9-12) for one engine."""
    sim = results.get(key, {})
    s = "figs9_12"
    quasi_static = engine == "kinematic"
    rows: list[Comparison] = []
    if "none" in sim:
        rows += [
            Comparison(
                f"{engine}: rigid nominal posture tips over",
                "yes",
                (f"{key}.none.tipped_over",),
                check=bool,
                why="our rigid run held",
                section=s,
            ),
            Comparison(
                f"{engine}: rigid, share of samples with a wheel off the ground",
                "wheels leave the ground",
                (f"{key}.none.wheel_lift_fraction",),
                ".2f",
                check=lambda f: f > 0.0,
                why="every wheel stayed on the ground",
                section=s,
            ),
        ]
    for ctrl, label in (("suboptimal", "sub-optimal"), ("optimal", "on-line optimal")):
        if ctrl not in sim:
            continue
        p = f"{key}.{ctrl}"
        paper = ctrl == "suboptimal"  # the paper ran the sub-optimal control only

        def claim(check, why="", paper=paper):
            return {"check": check, "why": why} if paper else {}

        rows += [
            Comparison(
                f"{engine}, {label}: tips over",
                "no" if paper else "not run",
                (f"{p}.tipped_over",),
                **claim(lambda t: not t, "it tipped over"),
                section=s,
            ),
            Comparison(
                f"{engine}, {label}: max roll error after settling; whole run [deg]",
                "< 1" if paper else "not run",
                (f"{p}.roll_error_max_after_settling_deg", f"{p}.roll_error_max_deg"),
                ".2f",
                "settling: both errors within 1° for 1 s (summary.json settling_time_s)",
                **claim(lambda a, _whole: a < 1.0, "above 1°"),
                section=s,
            ),
            Comparison(
                f"{engine}, {label} / rigid: normal-force std max [N]",
                "16 / 42" if paper else "not run",
                (f"{p}.normal_std_max_N", f"{key}.none.normal_std_max_N"),
                ".1f",
                **claim(
                    lambda a, b: near(16.0)(a) and near(42.0)(b),
                    "quasi-static engine: no impacts, the load balancing evens the loads"
                    if quasi_static
                    else "our terrain, masses and contact model",
                ),
                section=s,
            ),
            Comparison(
                f"{engine}, {label}: normal-force std max over rigid",
                "0.38 (16 / 42)" if paper else "not run",
                (f"{key}.ratios.{ctrl}.normal_std_max_N",),
                ".2f",
                **claim(
                    near(16.0 / 42.0),
                    "quasi-static engine: loads balanced far better than in dynamics"
                    if quasi_static
                    else "our terrain, masses and contact model",
                ),
                section=s,
            ),
            Comparison(
                f"{engine}, {label}: min normal force over mean, per sample / 0.2 s average",
                "> 0.5" if paper else "not run",
                (f"{p}.min_normal_over_mean", f"{p}.min_normal_over_mean_filtered"),
                ".2f",
                "per sample: MuJoCo's per-triangle heightfield contacts make 20-50 ms dips"
                if not quasi_static
                else "",
                **claim(lambda _raw, avg: avg > 0.5, "below half the mean"),
                section=s,
            ),
            Comparison(
                f"{engine}, {label}: share of samples with a wheel off the ground",
                "0 (all wheels kept in contact)" if paper else "not run",
                (f"{p}.wheel_lift_fraction",),
                ".2f",
                **claim(lambda f: f <= 0.01, "wheels leave the ground"),
                section=s,
            ),
            Comparison(
                f"{engine}, {label} / rigid: m_s mean [rad]",
                "0.6 / 0.15" if paper else "not run",
                (f"{p}.margin_mean_rad", f"{key}.none.margin_mean_rad"),
                ".2f",
                **claim(
                    lambda a, b: near(0.6)(a) and b < a,
                    "not above the rigid run's",
                ),
                section=s,
            ),
            Comparison(
                f"{engine}, {label} / rigid: m_s min [rad]",
                "0.5 / 0 (tip-over)" if paper else "not run",
                (f"{p}.margin_min_rad", f"{key}.none.margin_min_rad"),
                ".2f",
                **claim(lambda a, b: near(0.5)(a) and b <= 0.02, "off the paper's values"),
                section=s,
            ),
        ]
    return rows


def slopes_rows(results: dict[str, Any], key: str, engine: str) -> list[Comparison]:
    """Rows of experiment 1 (two slopes, Figs. 13-14) re-enacted on one engine."""
    case = results.get(key, {})
    s = "figs13_14"
    if "none" not in case:
        return []
    gp, gr = eq29_ground_angles(EXP1_SLOPE_DEG, EXP1_HEADING_DEG)
    rows = [
        Comparison(
            f"{engine}: rigid pitch / roll max (= the ground's equivalent angles) [deg]",
            f"Fig. 14 solid curves; Eq. 29 on the 34° slope at 38°: {gp:.1f} / {gr:.1f}",
            (f"{key}.none.max_abs_pitch_deg", f"{key}.none.max_abs_roll_deg"),
            ".1f",
            "our max includes the transitions between the slopes",
            check=lambda p, r: near(gp, angle=True)(p) and near(gr, angle=True)(r),
            why="our terrain profile differs from Eq. 29's plane",
            section=s,
        ),
    ]
    for ctrl, label in (("suboptimal", "sub-optimal"), ("optimal", "on-line optimal")):
        if ctrl not in case:
            continue
        paper = ctrl == "suboptimal"
        if paper:
            rows.append(
                Comparison(
                    f"{engine}, {label}: max |pitch| / |roll|; rigid's [deg]",
                    "small peaks (10 Hz loop, leg speed limits), far below the ground's",
                    (
                        f"{key}.{ctrl}.max_abs_pitch_deg",
                        f"{key}.{ctrl}.max_abs_roll_deg",
                        f"{key}.none.max_abs_pitch_deg",
                        f"{key}.none.max_abs_roll_deg",
                    ),
                    ".1f",
                    "reproduced when both are below a quarter of the rigid run's",
                    check=lambda p, r, rp, rr: p < rp / 4 and r < rr / 4,
                    why="peaks above a quarter of the ground angles",
                    section=s,
                )
            )
        else:
            rows.append(
                Comparison(
                    f"{engine}, {label}: max |pitch| / |roll| [deg]",
                    "not run",
                    (f"{key}.{ctrl}.max_abs_pitch_deg", f"{key}.{ctrl}.max_abs_roll_deg"),
                    ".1f",
                    "the Φ-optimal posture does not aim at a level platform",
                    section=s,
                )
            )
        rows.append(
            Comparison(
                f"{engine}, {label}: distance covered / planned [m]",
                "not given",
                (f"{key}.{ctrl}.distance_m", f"{key}.{ctrl}.planned_distance_m"),
                ".2f",
                "the speed-limited controlled robot may not reach the second slope's top",
                section=s,
            )
        )
    return rows


def irregular_experiment_rows(results: dict[str, Any]) -> list[Comparison]:
    """Rows of experiment 2 (asymmetric irregular terrain, Figs. 15-16)."""
    case = results.get("exp_irregular", {})
    s = "figs15_16"
    if "none" not in case:
        return []
    rows = [
        Comparison(
            "MuJoCo: rigid, max |pitch| / |roll| [deg]",
            "10 / 30",
            ("exp_irregular.none.max_abs_pitch_deg", "exp_irregular.none.max_abs_roll_deg"),
            ".1f",
            check=lambda p, r: near(10.0, angle=True)(p) and near(30.0, angle=True)(r),
            why="our terrain is designed from the paper's picture only",
            section=s,
        )
    ]
    for ctrl, label in (("suboptimal", "sub-optimal"), ("optimal", "on-line optimal")):
        if ctrl not in case:
            continue
        paper = ctrl == "suboptimal"
        rows.append(
            Comparison(
                f"MuJoCo, {label}: max |pitch| / |roll| [deg]",
                "3 / 4 (at most)" if paper else "not run",
                (
                    f"exp_irregular.{ctrl}.max_abs_pitch_deg",
                    f"exp_irregular.{ctrl}.max_abs_roll_deg",
                ),
                ".1f",
                "ideal sensors and no backlash: below the paper's bound" if paper else "",
                **(
                    {"check": lambda p, r: p <= 3.0 and r <= 4.0, "why": "above 3° / 4°"}
                    if paper
                    else {}
                ),
                section=s,
            )
        )
    return rows


def comparison_rows(results: dict[str, Any]) -> list[Comparison]:
    """Every row of the report, in section order (each row's ``section`` names its figure)."""
    rows = fig8_rows()
    for key, engine in (("sim_irregular", "MuJoCo"), ("sim_irregular_kinematic", "kinematic")):
        rows += irregular_rows(results, key, engine)
    for key, engine in (("exp_slopes", "MuJoCo"), ("exp_slopes_kinematic", "kinematic")):
        rows += slopes_rows(results, key, engine)
    rows += irregular_experiment_rows(results)
    return rows
