"""Slides in metres, hinges in radians: optimiser limits, CLI text and JSON, joint margins."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.cli.main import main
from hylos.errors import InvalidParameterError
from hylos.model.registry import get_vehicle
from hylos.posture.optimal import optimal_posture
from hylos.posture.units import JointMargin, joint_is_slide

SLIDE_ROVER = Path(__file__).parent / "data" / "slide_rover.xml"


@pytest.fixture(scope="module")
def rover():
    return get_vehicle(str(SLIDE_ROVER))


def test_the_rover_has_slides_and_hinges(rover):
    slide = joint_is_slide(rover)
    names = [n for leg in rover.joint_names for n in leg]
    assert {n for n, s in zip(names, slide.ravel(), strict=True) if s} == {
        f"{leg}_lift" for leg in ("FL", "FR", "RL", "RR")
    }


def test_slide_limits_are_named_in_metres(rover):
    res = optimal_posture(rover, slope_terrain(math.radians(25)), math.radians(90))
    lifts = [a for a in res.active if "_lift" in a]
    assert lifts, res.active  # the lifts are at their limits on this side slope
    assert all(a.endswith(" m") and "deg" not in a for a in lifts)
    assert any(a.endswith("0.080 m") for a in lifts)
    flex = [a for a in res.active if "_flex" in a]
    assert all(a.endswith(" deg") for a in flex)


def test_cli_optimize_text_and_json_say_metres_for_slides(capsys):
    code = main(["optimize", "--robot", str(SLIDE_ROVER), "--slope", "25", "--heading", "90"])
    out = capsys.readouterr().out
    assert code == 0
    bounds = out.split("active workspace bounds:")[1]
    assert "_lift >= -0.080 m" in bounds or "_lift <= 0.080 m" in bounds
    assert "_lift >= -4.6 deg" not in bounds and "_lift <= 4.6 deg" not in bounds
    code = main(
        ["optimize", "--robot", str(SLIDE_ROVER), "--slope", "25", "--heading", "90", "--json"]
    )
    data = json.loads(capsys.readouterr().out)
    assert code == 0 and data["admissible"] and data["failed_constraint"] is None
    assert set(data["joints"]["FL"]) == {"FL_flex_rad", "FL_lift_m", "FL_wheel_rad"}
    assert abs(data["joints"]["FL"]["FL_lift_m"]) <= 0.08 + 1e-9
    assert set(data["posture"]) >= {"roll_rad", "pitch_rad", "z_g_m", "x_FL_m"}


def test_cli_analyze_json_joints_say_their_unit(capsys):
    code = main(["analyze", "--robot", str(SLIDE_ROVER), "--slope", "10", "--json"])
    data = json.loads(capsys.readouterr().out)
    assert code == 0
    assert set(data["joints"]["RR"]) == {"RR_flex_rad", "RR_lift_m", "RR_wheel_rad"}


def test_joint_margin_per_type(rover):
    terrain = slope_terrain(math.radians(25))
    margin = JointMargin(hinge=math.radians(5), slide=0.02)
    res = optimal_posture(rover, terrain, math.radians(90), joint_margin=margin)
    assert res.admissible
    slide = joint_is_slide(rover)
    free = rover.role_mask("posture")
    q = res.q
    room = np.minimum(q - rover.q_lower, rover.q_upper - q)
    assert np.all(room[free & slide] >= 0.02 - 1e-6)
    assert np.all(room[free & ~slide] >= math.radians(5) - 1e-6)
    # the lift limits named at their moved values, in metres
    assert any(a.endswith("0.060 m") for a in res.active), res.active
    # a plain number is the hinge margin only: slides keep their full travel
    plain = optimal_posture(rover, terrain, math.radians(90), joint_margin=math.radians(10))
    assert plain.admissible
    assert any(a.endswith("0.080 m") for a in plain.active)


@pytest.mark.parametrize(
    "margin, text",
    [
        ((0.1, 0.09), "slide"),
        ((0.1, float("nan")), "slide"),
        (("a", 0.0), "hinge"),
        ({"knee": 0.1}, "unknown"),
        ((0.1,), "hinge"),
    ],
)
def test_bad_joint_margins_are_refused_with_their_type(rover, margin, text):
    with pytest.raises(InvalidParameterError, match=text):
        optimal_posture(rover, slope_terrain(0.1), 0.0, joint_margin=margin)


def test_optimize_exits_3_naming_the_failed_constraint(capsys):
    code = main(["optimize", "--slope", "89", "--heading", "0"])
    cap = capsys.readouterr()
    assert code == 3
    assert "NOT ADMISSIBLE" in cap.out
    err = cap.err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hylos: error:") and "fails" in err[0]


def test_optimal_target_accepts_a_vehicle_with_slides(rover):
    from hylos.control import DEFAULT_SLIDE_MARGIN, OptimalTarget

    target = OptimalTarget(rover)  # was refused: 0.1745 "rad" against a 0.16 m slide range
    plane = slope_terrain(math.radians(20))
    res = optimal_posture(rover, plane, 0.0, joint_margin=target._margin)
    assert res.admissible
    assert target._margin.slide == DEFAULT_SLIDE_MARGIN
    assert target._margin.hinge == pytest.approx(math.radians(10))
    with pytest.raises(InvalidParameterError, match="slide"):
        OptimalTarget(rover, joint_margin=(0.1, 0.09))


def test_scenario_sets_the_optimal_targets_joint_margin_per_type(rover):
    from hylos.errors import ScenarioError
    from hylos.sim.scenario import build_controller, scenario_from_dict

    def scenario(**ctl):
        return scenario_from_dict(
            {
                "vehicle": {"name": str(SLIDE_ROVER)},
                "terrain": {"type": "plane"},
                "controller": {"type": "optimal", **ctl},
            }
        )

    ctl = build_controller(scenario(joint_margin_deg=5.0, joint_margin_m=0.02), rover)
    target = ctl.target.target if hasattr(ctl.target, "target") else ctl.target
    assert target._margin == JointMargin(hinge=math.radians(5.0), slide=0.02)
    with pytest.raises(ScenarioError, match="joint_margin_m"):
        build_controller(scenario(joint_margin_m=0.09), rover)  # > half the 0.16 m slide range
    for bad in ({"joint_margin_deg": -1.0}, {"joint_margin_m": "a"}, {"joint_margin_deg": 90}):
        with pytest.raises(ScenarioError, match="joint_margin"):
            scenario(**bad)
