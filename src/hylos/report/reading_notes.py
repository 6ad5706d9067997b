"""How to read each section of the reproduction report: short paragraphs whose numbers are
read from the run's results (never typed in), keyed by the section of
:data:`hylos.report.claims.SECTIONS`."""

from __future__ import annotations

from typing import Any

from hylos.report.document import lookup

DIFFERENCES = (
    "Why our numbers may differ from the paper's: the paper gives its terrains only as "
    "pictures; ours are defined in code and fixed (hylos.terrain.profile.two_slopes; "
    "hylos.terrain.heightfield.asymmetric_undulations for the simulation, designed so that the "
    "rigid posture tips over while the height differences stay within the legs' stroke and "
    "speed limits at 0.30 m/s; asymmetric_irregular for experiment 2). Hylos' platform "
    "half-length and half-gauge, masses and actuator limits are our assumptions "
    "(src/hylos/model/data/hylos.toml). The paper's own dynamic simulator and its wheel-ground "
    "model are not available; ours is MuJoCo with rigid contacts and optional compliant tyres, "
    "beside a quasi-static kinematic engine. The stability margin is Papadopoulos & Rey's "
    "force-angle measure with the true centre of mass. The on-line optimal posture control is "
    "a case the paper could not run: its rows say 'not in the paper'."
)

VERDICT_RULES = (
    "Verdicts are computed from the numbers of this run: a claim stated as a bound "
    '("< 1°") is reproduced when ours keeps it; a claim stated as a value ("16 / 42 N") '
    'when ours is within 25 % of it (2° for angles); a claim about a shape ("smaller across '
    "the slope\") when the shape holds. 'differs' says why; 'not in the paper' marks our "
    "additions; 'n/a' a number the run did not define."
)


def _v(results: dict[str, Any], key: str, fmt: str = ".2f") -> str:
    try:
        value = lookup(results, key)
    except KeyError:
        return "n/a"
    if value is None:
        return "n/a"
    if isinstance(value, bool):
        return "yes" if value else "no"
    if isinstance(value, (int, float)):
        return format(value, fmt)
    return str(value)


def fig8_notes(results: dict[str, Any]) -> list[str]:
    return [
        "The rigid nominal posture is weakest across the slope (gauge < wheelbase); the "
        "sub-optimal posture, level with constant ground clearance, has an isotropic "
        f"controllability limit at atan f_s = {_v(results, 'fig8.atan_friction_deg', '.1f')}°, "
        "and its domain contains the nominal one. Its stability limit lies beyond the grid's "
        "largest slope at every heading (drawn as '≥' on the outer ring), so in practice the "
        "leg workspace bounds it (dotted).",
    ]


def irregular_notes(results: dict[str, Any]) -> list[str]:
    m, k = "sim_irregular", "sim_irregular_kinematic"
    notes = [
        "As in the paper the rigid posture tips over and posture control keeps the vehicle up. "
        "The scenario uses known contact normals, as the paper's simulation did (its "
        "average-plane estimate is the simplification of its experiments): with the average "
        "plane, the steering solved for one tilted plane makes the robot crab sideways off its "
        "tracks onto side slopes steeper than the friction angle.",
        f"MuJoCo, sub-optimal control: roll error {_v(results, f'{m}.suboptimal.roll_error_max_after_settling_deg')}° "  # noqa: E501
        f"after settling at t = {_v(results, f'{m}.suboptimal.settling_time_s')} s (the "
        "whole-run maximum includes the start-up transient); normal-force standard deviation "
        f"{_v(results, f'{m}.suboptimal.normal_std_max_N', '.1f')} N against "
        f"{_v(results, f'{m}.none.normal_std_max_N', '.1f')} N rigid. The per-sample minimum "
        "normal force dips where a wheel meets several heightfield triangles (MuJoCo adds a "
        "contact per triangle, its stiffness jumps for 20-50 ms); averaged over 0.2 s it is "
        f"{_v(results, f'{m}.suboptimal.min_normal_over_mean_filtered')} of the mean. The "
        "kinematic engine, quasi-static, keeps the loads balanced (std "
        f"{_v(results, f'{k}.suboptimal.normal_std_max_N', '.1f')} N): its force rows differ "
        "from the paper's dynamic simulation by design.",
        "The on-line optimal posture (minimum Φ, beyond the paper) widens and lowers the "
        "vehicle rather than levelling it, so its pitch and roll errors are not comparable with "
        "the paper's levelling target; judge it by m_s (mean "
        f"{_v(results, f'{m}.optimal.margin_mean_rad')} rad in MuJoCo) and the load spread.",
    ]
    return notes


def slopes_notes(results: dict[str, Any]) -> list[str]:
    m = "exp_slopes"
    return [
        "The rigid run's attitude is the ground's equivalent slope (Eq. 29, the solid curves of "
        "Fig. 14); each run's own ground line is drawn in its colour, since a slower run is "
        "on a different part of the terrain at the same time.",
        "On the 34° slope the leg command is speed-saturated and the joints sit at their limits "
        "(the sub-optimal posture lies outside our assumed leg workspace there), so the "
        "controlled peaks come mostly from the workspace and the leg speed limit, less from "
        "the 10 Hz loop. The controlled robot may be slowed by those limits; its course in "
        f"MuJoCo: {_v(results, f'{m}.suboptimal.course_note')}; the rigid run's: "
        f"{_v(results, f'{m}.none.course_note')}.",
    ]


def irregular_experiment_notes(results: dict[str, Any]) -> list[str]:
    e = "exp_irregular"
    return [
        f"Rigid {_v(results, f'{e}.none.max_abs_pitch_deg', '.1f')}° / "
        f"{_v(results, f'{e}.none.max_abs_roll_deg', '.1f')}° against the paper's 10° / 30°; "
        f"sub-optimal control {_v(results, f'{e}.suboptimal.max_abs_pitch_deg', '.1f')}° / "
        f"{_v(results, f'{e}.suboptimal.max_abs_roll_deg', '.1f')}° against 3° / 4° (our "
        "sensors are ideal unless the scenario adds noise, and our joints have no backlash).",
    ]


NOTES = {
    "fig8": fig8_notes,
    "figs9_12": irregular_notes,
    "figs13_14": slopes_notes,
    "figs15_16": irregular_experiment_notes,
}
