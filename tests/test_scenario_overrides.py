"""Scenario overrides by dotted key: ``load_scenario(..., settings)`` and ``simulate --set``."""

from __future__ import annotations

import math
import tomllib
from importlib import resources

import pytest

from hylos.cli.main import main
from hylos.errors import ScenarioError
from hylos.sim.scenario import load_scenario, scenario_from_dict
from hylos.sim.scenario_overrides import parse_setting, settings_from_args


def _builtin_table(name: str) -> dict:
    text = resources.files("hylos.sim").joinpath("data", f"{name}.toml").read_text("utf-8")
    return tomllib.loads(text)


def test_a_setting_equals_the_same_key_written_in_the_file():
    table = _builtin_table("paper-exp-slopes")
    table.setdefault("motion", {})["heading_deg"] = 90.0
    table.setdefault("controller", {})["type"] = "none"
    by_file = scenario_from_dict(table, "built-in scenario paper-exp-slopes")
    by_set = load_scenario(
        "paper-exp-slopes", settings_from_args(["motion.heading_deg=90", "controller.type=none"])
    )
    assert by_set == by_file
    assert by_set.heading == pytest.approx(math.pi / 2) and by_set.controller == "none"


def test_values_are_toml_and_bare_words_are_strings():
    assert parse_setting("duration=2") == ("duration", 2)
    assert parse_setting("outputs.figure=false") == ("outputs.figure", False)
    assert parse_setting("controller.type=suboptimal") == ("controller.type", "suboptimal")
    assert parse_setting('sim.engine="kinematic"') == ("sim.engine", "kinematic")
    assert parse_setting("motion.start=[1.0, 2.0]") == ("motion.start", [1.0, 2.0])
    for bad in ("duration", "=3", "a..b=1", "duration="):
        with pytest.raises(ScenarioError):
            parse_setting(bad)


def test_unknown_key_and_bad_value_name_the_key():
    with pytest.raises(ScenarioError, match=r"motion\.speeed: unknown key.*set by motion\.speeed"):
        load_scenario("paper-exp-slopes", {"motion.speeed": 0.1})
    with pytest.raises(ScenarioError, match=r"controller\.type: 'bogus' unknown"):
        load_scenario("paper-exp-slopes", {"controller.type": "bogus"})
    with pytest.raises(ScenarioError, match=r"duration"):
        load_scenario("paper-exp-slopes", {"duration": -1.0})


def test_vehicle_dimensions_reach_the_vehicle_and_are_checked_like_the_parameter_file():
    sc = load_scenario("paper-exp-slopes", {"vehicle.l_1": 0.25, "vehicle.l_y": 0.2})
    vehicle = sc.build_vehicle()
    assert vehicle.params.l_1 == 0.25 and vehicle.params.l_y == 0.2
    assert vehicle.params.l_2 == load_scenario("paper-exp-slopes").build_vehicle().params.l_2
    with pytest.raises(ScenarioError, match=r"vehicle\.l_1.*must be > 0"):
        load_scenario("paper-exp-slopes", {"vehicle.l_1": -0.1})
    with pytest.raises(ScenarioError, match=r"vehicle\.alpha"):
        load_scenario("paper-exp-slopes", {"vehicle.alpha": [10.0, 5.0]})
    with pytest.raises(ScenarioError, match=r"vehicle\.l_1.*Hylos only"):
        load_scenario("paper-exp-slopes", {"vehicle.name": "quadruped", "vehicle.l_1": 0.3})


def test_the_mjcf_of_changed_dimensions_differs():
    base = load_scenario("paper-exp-slopes").vehicle_mjcf()
    longer = load_scenario("paper-exp-slopes", {"vehicle.l_1": 0.3}).vehicle_mjcf()
    assert base != longer


def test_setting_the_terrain_type_starts_a_fresh_terrain_table():
    sc = load_scenario("paper-exp-slopes", {"terrain.type": "plane", "terrain.slope_deg": 20})
    assert sc.terrain_type == "plane" and sc.terrain_params["slope_deg"] == 20.0


def test_cli_set_errors_are_one_line_exit_2(tmp_path, capsys):
    out = tmp_path / "run"
    code = main(["simulate", "paper-exp-slopes", "--set", "motion.foo=1", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "motion.foo" in err[0]
    assert not out.exists()
    code = main(["simulate", "paper-exp-slopes", "--set", "duration", "--out", str(out)])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 2 and len(err) == 1 and "KEY=VALUE" in err[0]
