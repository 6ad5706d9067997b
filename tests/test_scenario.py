"""Scenario files: the built-in paper-exp-slopes, named errors for bad files, the CLI."""

import argparse
import json
import math

import pytest

from hylos.cli.simulate import add_simulate_parser
from hylos.errors import ScenarioError
from hylos.sim.scenario import (
    TERRAIN_TYPES,
    TerrainType,
    load_scenario,
    register_terrain,
    scenario_from_dict,
)
from hylos.terrain import PlaneTerrain

MINIMAL = {"terrain": {"type": "plane", "slope_deg": 5.0}}


def test_builtin_paper_scenario():
    sc = load_scenario("paper-exp-slopes")
    assert sc.speed == 0.15 and sc.heading == pytest.approx(math.radians(38.0))
    assert sc.terrain_type == "two-slopes"
    assert sc.terrain_params["first_deg"] == 18.0 and sc.terrain_params["second_deg"] == 34.0
    assert sc.rate_hz == 10.0 and sc.dt == 0.01 and sc.controller == "suboptimal"
    ter = sc.build_terrain()
    assert ter.inclination([1.3, 0.0]) == pytest.approx(math.radians(18.0))
    assert sc.build_vehicle().name == "hylos"


@pytest.mark.parametrize(
    "data, key, choices",
    [
        ({**MINIMAL, "speeed": 1.0}, "speeed", "duration"),
        ({**MINIMAL, "motion": {"velocity": 1}}, "motion.velocity", "heading_deg"),
        ({"terrain": {"type": "moon"}}, "terrain.type", "two-slopes"),
        ({}, "[terrain] type", "plane"),
        ({"terrain": {"type": "plane", "slope": 5}}, "terrain.slope", "slope_deg"),
        ({"terrain": {"type": "profile"}}, "terrain.breakpoints", "required"),
        ({**MINIMAL, "controller": {"type": "pid"}}, "controller.type", "suboptimal"),
        ({**MINIMAL, "controller": {"normals": "lidar"}}, "controller.normals", "average-plane"),
        ({**MINIMAL, "controller": {"rate_hz": 30.0}}, "controller.rate_hz", "divisor"),
        ({**MINIMAL, "motion": {"speed": "fast"}}, "motion.speed", "number"),
        ({**MINIMAL, "duration": -1}, "duration", "> 0"),
        ({**MINIMAL, "sim": {"engine": "bullet"}}, "sim.engine", "kinematic"),
        ({**MINIMAL, "outputs": {"formats": ["xlsx"]}}, "outputs.formats", "parquet"),
        ({**MINIMAL, "controller": {"type": "fixed"}}, "controller.posture", "required"),
    ],
)
def test_bad_scenarios_name_the_key_and_the_choices(data, key, choices):
    with pytest.raises(ScenarioError) as err:
        scenario_from_dict(data, "bad.toml")
    msg = str(err.value)
    assert "bad.toml" in msg and key in msg and choices in msg


def test_bad_files(tmp_path):
    with pytest.raises(ScenarioError, match="neither a built-in scenario"):
        load_scenario(tmp_path / "missing.toml")
    broken = tmp_path / "broken.toml"
    broken.write_text("[terrain\ntype = 'plane'")
    with pytest.raises(ScenarioError, match="not valid TOML"):
        load_scenario(broken)
    bad_slope = tmp_path / "steep.toml"
    bad_slope.write_text('[terrain]\ntype = "plane"\nslope_deg = 95.0\n')
    with pytest.raises(ScenarioError, match=r"\[terrain\].*slope"):
        load_scenario(bad_slope).build_terrain()


def test_terrain_registry_is_extensible():
    register_terrain("flat-test", TerrainType(lambda z0: PlaneTerrain(0.0, 0.0, z0), {"z0": 0.0}))
    try:
        sc = scenario_from_dict({"terrain": {"type": "flat-test", "z0": 0.5}})
        assert sc.build_terrain().height([1.0, 2.0]) == 0.5
    finally:
        del TERRAIN_TYPES["flat-test"]


def run_cli(argv):
    parser = argparse.ArgumentParser()
    add_simulate_parser(parser.add_subparsers())
    args = parser.parse_args(argv)
    return args.func(args)


def test_cli_writes_log_figure_and_summary(tmp_path, monkeypatch):
    monkeypatch.setenv("MPLBACKEND", "Agg")
    scen = tmp_path / "short.toml"
    scen.write_text(
        'name = "short"\nduration = 1.0\n[terrain]\ntype = "plane"\nslope_deg = 8.0\n'
        "[motion]\nspeed = 0.1\nheading_deg = 30.0\n"
    )
    out = tmp_path / "out"
    argv = ["simulate", str(scen), "--out", str(out), "--format", "parquet", "--figures"]
    assert run_cli(argv) == 0
    summary = json.loads((out / "summary.json").read_text())
    for key in (
        "pitch_error_max_deg",
        "roll_error_max_deg",
        "margin_mean_rad",
        "margin_min_rad",
        "min_normal_over_mean",
        "simulated_time_s",
        "wall_time_s",
        "tipped_over",
    ):
        assert key in summary
    assert summary["simulated_time_s"] == pytest.approx(1.0)
    assert (out / "log.parquet").is_file() and (out / "pitch_roll.png").is_file()
    with pytest.raises(ScenarioError, match="engine 'bullet' unknown"):
        run_cli(["simulate", str(scen), "--engine", "bullet", "--out", str(out)])
    with pytest.raises(ScenarioError, match="neither a built-in"):
        run_cli(["simulate", "no-such-scenario", "--out", str(out)])
    # --controller none and --duration override the file
    assert (
        run_cli(
            [
                "simulate",
                str(scen),
                "--controller",
                "none",
                "--duration",
                "0.5",
                "--out",
                str(out),
                "--no-figure",
            ]
        )
        == 0
    )
    summary = json.loads((out / "summary.json").read_text())
    assert summary["controller"] == "none" and summary["simulated_time_s"] == pytest.approx(0.5)


def test_controller_twist_gain_reaches_the_posture_controller():
    from hylos.sim.scenario import build_controller

    sc = scenario_from_dict({**MINIMAL, "controller": {"twist_gain": 0.02}})
    assert sc.twist_gain == 0.02
    assert build_controller(sc, sc.build_vehicle()).twist_gain == 0.02
    default = scenario_from_dict(MINIMAL)
    assert default.twist_gain is None
    from hylos.control.load_balance import DEFAULT_TWIST_GAIN

    assert build_controller(default, default.build_vehicle()).twist_gain == DEFAULT_TWIST_GAIN
    with pytest.raises(ScenarioError, match="controller.twist_gain"):
        scenario_from_dict({**MINIMAL, "controller": {"twist_gain": -1.0}})


def test_filtered_minimum_normal_force_ignores_a_one_sample_dip():
    """Constant 30 N on four wheels at 50 Hz, one sample of one wheel at 0 N: the raw minimum
    over the mean is 0; over the 0.2 s window (10 samples) the dip weighs 1/10, so the
    filtered minimum is 27 N over the mean (30 - 30 / (4 * 100) N)."""
    import numpy as np

    from hylos.sim.log import SimLog
    from hylos.sim.summary import moving_average, summarize

    k = 100
    t = np.arange(k) * 0.02
    force = np.zeros((k, 4, 3))
    force[..., 2] = 30.0
    force[40, 1, 2] = 0.0
    mean = 30.0 - 30.0 / (4 * k)
    zeros = np.zeros(k)
    log = SimLog(
        channels={
            "time": t,
            "pitch": zeros,
            "roll": zeros,
            "p_target": np.zeros((k, 7)),
            "force": force,
            "margin": np.full(k, 0.5),
            "in_contact": force[..., 2] > 0.5,
            "position": np.zeros((k, 3)),
            "ground_pitch": zeros,
            "ground_roll": zeros,
            "speed_saturated": np.zeros(k, dtype=bool),
            "joint_limited": np.zeros((k, 4, 4), dtype=bool),
        },
        labels={},
        meta={},
    )
    s = summarize(log, wall_time=1.0)
    assert s["min_normal_over_mean"] == 0.0
    assert s["min_normal_over_mean_filtered"] == pytest.approx(27.0 / mean)
    assert s["normal_filter_window_s"] == 0.2
    assert moving_average(force[..., 2], t).shape == (k - 9, 4)


def test_load_balancing_keys_reach_the_controller_and_are_validated():
    from hylos.errors import ScenarioError
    from hylos.model.hylos_closed_form import HylosClosedForm
    from hylos.sim.scenario import build_controller, load_scenario, scenario_from_dict

    sc = load_scenario("paper-exp-irregular")
    c = build_controller(sc, HylosClosedForm())
    assert (c.twist_gain, c.twist_integral_time, c.twist_integral_limit) == (0.005, 0.3, 0.02)
    bad = {"terrain": {"type": "plane"}, "controller": {"twist_integral_time": -1.0}}
    with pytest.raises(ScenarioError, match="controller.twist_integral_time"):
        scenario_from_dict(bad)


@pytest.mark.parametrize(
    "controller",
    [{"z_g": 5.0}, {"type": "fixed", "posture": [0.0, 0.0, 0.1, 0.3, 0.3, -0.3, -0.3]}],
)
def test_a_ground_clearance_above_the_platform_is_refused(controller):
    from hylos.errors import ScenarioError
    from hylos.sim.scenario import scenario_from_dict

    with pytest.raises(ScenarioError, match="must be < 0"):
        scenario_from_dict({"terrain": {"type": "plane"}, "controller": controller})


def test_kinematic_engine_says_it_ignores_mujoco_faults(tmp_path, capsys):
    """[mujoco.faults] act on the MuJoCo engine only: a kinematic run names the ignored keys
    in its summary and prints one warning line; without faults there is no such line."""
    body = (
        'name = "faulty"\nduration = 0.3\n[terrain]\ntype = "plane"\nslope_deg = 5.0\n'
        "[motion]\nspeed = 0.1\n"
    )
    faulty = tmp_path / "faulty.toml"
    faulty.write_text(body + "[mujoco.faults]\npayload_mass = 1.5\ninclinometer_noise_deg = 0.5\n")
    clean = tmp_path / "clean.toml"
    clean.write_text(body)
    for scen, expect in ((faulty, ["inclinometer_noise_deg", "payload_mass"]), (clean, None)):
        out = tmp_path / scen.stem
        assert run_cli(["simulate", str(scen), "--out", str(out), "--no-figure"]) == 0
        summary = json.loads((out / "summary.json").read_text())
        lines = [ln for ln in capsys.readouterr().out.splitlines() if "ignores" in ln]
        if expect is None:
            assert "faults_ignored" not in summary and lines == []
        else:
            assert sorted(summary["faults_ignored"]) == expect
            assert len(lines) == 1 and "[mujoco.faults]" in lines[0]


def _attitude_log(t, pitch, roll, position=None, meta=None, yaw=None):
    """A minimal SimLog with the channels summarize reads (target p* = 0)."""
    import numpy as np

    from hylos.sim.log import SimLog

    k = len(t)
    force = np.zeros((k, 4, 3))
    force[..., 2] = 30.0
    zeros = np.zeros(k)
    return SimLog(
        channels={
            "time": t,
            "pitch": pitch,
            "roll": roll,
            "p_target": np.zeros((k, 7)),
            "force": force,
            "margin": np.full(k, 0.5),
            "in_contact": np.ones((k, 4), dtype=bool),
            "position": np.zeros((k, 3)) if position is None else position,
            "ground_pitch": zeros,
            "ground_roll": zeros,
            "speed_saturated": np.zeros(k, dtype=bool),
            "joint_limited": np.zeros((k, 4, 4), dtype=bool),
        }
        | ({} if yaw is None else {"yaw": yaw}),
        labels={},
        meta=meta or {},
    )


def test_summary_separates_the_start_up_transient():
    """A 15 deg roll start decaying exponentially (tau 0.3 s), then a 2 deg bump at t = 6 s:
    the whole-run max roll error is the start's 15 deg; the transient ends when the error is
    within 1 deg for 1 s (15 exp(-t / 0.3) = 1 at t = 0.3 ln 15 = 0.81 s); from then on the
    max error is the bump's 2 deg."""
    import math

    import numpy as np

    from hylos.sim.summary import summarize

    t = np.arange(0.0, 10.0, 0.01)
    roll = np.radians(15.0) * np.exp(-t / 0.3)
    roll[(t >= 6.0) & (t < 6.2)] = math.radians(2.0)
    s = summarize(_attitude_log(t, np.zeros_like(t), roll), wall_time=1.0)
    assert s["roll_error_max_deg"] == pytest.approx(15.0)
    assert s["settling_time_s"] == pytest.approx(0.3 * math.log(15.0), abs=0.011)
    assert s["roll_error_max_after_settling_deg"] == pytest.approx(2.0)
    assert s["pitch_error_max_after_settling_deg"] == 0.0
    # an error that never enters the band: no settling, no after-settling errors
    s = summarize(_attitude_log(t, np.full_like(t, 0.1), roll), wall_time=1.0)
    assert s["settling_time_s"] is None
    assert s["pitch_error_max_after_settling_deg"] is None


def test_summary_says_when_a_run_ends_before_its_course():
    """Planned 10 s at 0.2 m/s (2 m): a run that stops at 4 s after 0.8 m ended early; a full
    10 s run that covered 1.0 m was slowed; one that covered 2 m is complete."""
    import numpy as np

    from hylos.sim.summary import summarize

    meta = {"planned_duration_s": 10.0, "commanded_speed_m_s": 0.2, "dt": 0.01}

    def run(duration, speed):
        t = np.arange(0.0, duration + 1e-9, 0.05)
        pos = np.zeros((len(t), 3))
        pos[:, 0] = speed * t
        zeros = np.zeros_like(t)
        return summarize(_attitude_log(t, zeros, zeros, pos, meta), wall_time=1.0)

    early = run(4.0, 0.2)
    assert early["ended_early"] and not early["course_complete"]
    assert early["distance_fraction"] == pytest.approx(0.4)
    assert early["planned_distance_m"] == pytest.approx(2.0)
    assert "ended early" in early["course_note"]
    slowed = run(10.0, 0.1)
    assert not slowed["ended_early"] and not slowed["course_complete"]
    assert slowed["distance_fraction"] == pytest.approx(0.5)
    full = run(10.0, 0.2)
    assert full["course_complete"] and full["course_note"].startswith("complete")


def test_summary_says_when_a_run_turns_less_than_commanded():
    """Planned 10 s at 0.2 m/s turning 6 deg/s open loop (60 deg): a run that turned 20 deg
    (a skid-steer's wheels slipping) did not complete its course and says so; one that turned
    59 deg did; with a heading hold (heading_gain > 0) the yaw rate only offsets the held
    heading, so no turn is planned."""
    import numpy as np

    from hylos.sim.summary import summarize

    meta = {"planned_duration_s": 10.0, "commanded_speed_m_s": 0.2, "dt": 0.01}
    meta["commanded_yaw_rate_rad_s"] = np.radians(6.0)

    def run(turn_deg, meta):
        t = np.arange(0.0, 10.0 + 1e-9, 0.05)
        pos = np.zeros((len(t), 3))
        pos[:, 0] = 0.2 * t
        yaw = 3.0 + np.radians(turn_deg) * t / t[-1]  # crosses +-pi: unwrapped
        yaw = (yaw + np.pi) % (2 * np.pi) - np.pi
        zeros = np.zeros_like(t)
        return summarize(_attitude_log(t, zeros, zeros, pos, meta, yaw), wall_time=1.0)

    short = run(20.0, meta)
    assert not short["course_complete"]
    assert short["turned_deg"] == pytest.approx(20.0)
    assert short["planned_turn_deg"] == pytest.approx(60.0)
    assert short["turn_fraction"] == pytest.approx(1 / 3)
    assert "turned 20.0 deg of 60.0 deg planned" in short["course_note"]
    assert short["course_note"].startswith("turned less than commanded")
    full = run(59.0, meta)
    assert full["course_complete"] and full["course_note"].startswith("complete")
    held = run(20.0, meta | {"heading_gain_1_s": 1.0})
    assert held["course_complete"] and held["planned_turn_deg"] is None
    # a log without the planned course says nothing about it
    assert summarize(_attitude_log(np.arange(3.0), np.zeros(3), np.zeros(3)))["ended_early"] is None
