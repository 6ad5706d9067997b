"""The Python conveniences: python -m hylos, top-level shortcuts, to_pandas, readable reprs,
the unit-named joint keys of analyze's JSON."""

from __future__ import annotations

import math
import subprocess
import sys
import warnings
from pathlib import Path

import numpy as np
import pytest

import hylos
from hylos.errors import HylosError, ScenarioError
from hylos.sim.scenario import load_scenario, run_kinematic

ROOT = Path(__file__).resolve().parents[1]
SLIDER4 = ROOT / "examples" / "vehicles" / "slider4.xml"


def test_python_m_hylos_is_the_cli():
    done = subprocess.run(
        [sys.executable, "-m", "hylos", "--version"], capture_output=True, text=True, timeout=120
    )
    assert done.returncode == 0, done.stderr
    assert hylos.__version__ in done.stdout
    bad = subprocess.run(
        [sys.executable, "-m", "hylos", "analyze", "--slope", "nope"],
        capture_output=True,
        text=True,
        timeout=120,
    )
    assert bad.returncode == 2
    lines = bad.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hylos: error:"), bad.stderr


def test_top_level_shortcuts_are_the_library_functions():
    from hylos.posture import compute_slope_map, optimal_posture
    from hylos.run_scenario import simulate

    assert hylos.slope_map is compute_slope_map
    assert hylos.optimize is optimal_posture
    assert hylos.simulate is simulate
    assert hylos.load_scenario is load_scenario
    with pytest.raises(AttributeError, match="no attribute 'nope'"):
        hylos.nope  # noqa: B018


def test_posture_slope_map_is_callable_and_still_the_module():
    from hylos.posture import compute_slope_map, slope_map
    from hylos.posture.slope_map import SlopeMap, first_crossing  # the module's names

    assert callable(slope_map) and slope_map.SlopeMap is SlopeMap
    assert slope_map.first_crossing is first_crossing
    vehicle = hylos.HylosClosedForm()
    grid = dict(
        postures=("nominal",),
        resolution=math.radians(10),
        heading_resolution=math.radians(90),
        max_slope=math.radians(50),
    )
    a = slope_map(vehicle, **grid)
    b = compute_slope_map(vehicle, **grid)
    assert isinstance(a, SlopeMap)
    for criterion in ("stability", "controllability"):
        np.testing.assert_array_equal(a.limits[criterion], b.limits[criterion])


def test_simulate_runs_the_scenario_engine_with_overrides():
    log = hylos.simulate("paper-exp-slopes", duration=1.0, controller="none")
    reference = run_kinematic(
        load_scenario("paper-exp-slopes").with_overrides(duration=1.0, controller="none")
    )
    assert log.meta["engine"] == "kinematic"
    assert math.isclose(float(log.time[-1]), 1.0)
    np.testing.assert_array_equal(log["margin"], reference["margin"])
    np.testing.assert_array_equal(log["q"], reference["q"])
    calls = []
    hylos.simulate(
        load_scenario("paper-exp-slopes"), duration=0.5, progress=lambda t, T: calls.append((t, T))
    )
    assert calls and calls[-1] == (0.5, 0.5)


def test_simulate_applies_dotted_settings_like_the_cli():
    settings = {"motion.speed": 0.1, "terrain.first_deg": 10.0}
    log = hylos.simulate("paper-exp-slopes", settings=settings, duration=1.0)
    reference = run_kinematic(
        load_scenario("paper-exp-slopes", settings).with_overrides(duration=1.0)
    )
    np.testing.assert_array_equal(log["position"], reference["position"])
    default = hylos.simulate("paper-exp-slopes", duration=1.0)
    assert not np.array_equal(log["position"], default["position"])  # the settings acted
    with pytest.raises(ScenarioError, match="settings= .*need a scenario name"):
        hylos.simulate(load_scenario("paper-exp-slopes"), settings={"motion.speed": 0.1})
    with pytest.raises(ScenarioError, match="speeed"):
        hylos.simulate("paper-exp-slopes", settings={"motion.speeed": 0.1})


def test_simulate_refuses_what_it_cannot_run():
    with pytest.raises(ScenarioError, match="unknown scenario field.*speeed"):
        hylos.simulate("paper-exp-slopes", speeed=0.1)
    with pytest.raises(ScenarioError, match="engine 'warp' unknown"):
        hylos.simulate("paper-exp-slopes", engine="warp")
    with pytest.raises(ScenarioError, match="neither a built-in scenario"):
        hylos.simulate("no-such-scenario")
    with pytest.raises(ScenarioError, match="needs a Scenario"):
        hylos.simulate(42)
    with pytest.raises(ScenarioError, match="duration"):
        hylos.simulate("paper-exp-slopes", duration=-1.0)


def test_simulate_warns_on_a_run_marked_not_valid(monkeypatch):
    from hylos.sim import scenario as scenario_module
    from hylos.sim.log import SimLog

    def fake_engine(sc):
        return SimLog(
            channels={"time": np.zeros(1)},
            labels={},
            meta={"summary_extra": {"valid": False, "tipped_over_reason": "ground contact lost"}},
        )

    monkeypatch.setitem(scenario_module.ENGINES, "kinematic", fake_engine)
    with pytest.warns(hylos.run_scenario.InvalidRunWarning, match="ground contact lost"):
        hylos.simulate("paper-exp-slopes", duration=0.5)


@pytest.fixture(scope="module")
def short_log():
    return hylos.simulate("paper-exp-slopes", duration=1.0)


def test_to_pandas_has_the_csv_columns_and_values(short_log):
    pd = pytest.importorskip("pandas")
    frame = short_log.to_pandas()
    columns = short_log.columns()
    assert isinstance(frame, pd.DataFrame)
    assert frame.index.name == "time"
    assert list(frame.columns) == [name for name in columns if name != "time"]
    np.testing.assert_array_equal(frame.index.to_numpy(), columns["time"])
    np.testing.assert_array_equal(frame["force_FL_n"].to_numpy(), short_log["force"][:, 0, 2])
    np.testing.assert_array_equal(frame["q_RR_knee"].to_numpy(), short_log["q"][:, 3, 1])
    assert frame["in_contact_FL"].dtype == bool  # booleans stay booleans (CSV writes 0/1)
    assert frame.attrs["engine"] == "kinematic"


def test_to_pandas_without_pandas_says_how_to_get_it(short_log, monkeypatch):
    monkeypatch.setitem(sys.modules, "pandas", None)  # import pandas now raises ImportError
    with pytest.raises(HylosError, match=r"pip install 'hylos\[pandas\]'"):
        short_log.to_pandas()


def test_reprs_are_short_and_dump_no_arrays(short_log):
    vehicle = hylos.HylosClosedForm()
    text = repr(vehicle)
    assert "'hylos'" in text and "4 legs" in text and "8 posture" in text
    assert f"{vehicle.total_mass:.2f} kg" in text
    slider = repr(hylos.get_vehicle(str(SLIDER4)))
    assert "'slider4'" in slider and "MujocoVehicle" in slider
    log_text = repr(short_log)
    assert f"{len(short_log)} samples" in log_text and "force(4, 3)" in log_text
    assert "engine='kinematic'" in log_text and "t = 0.000..1.000 s" in log_text
    sc_text = repr(load_scenario("paper-sim-irregular"))
    assert "'paper-sim-irregular'" in sc_text and "engine" in sc_text
    for s in (text, slider, log_text, sc_text):
        assert "\n" not in s and "array(" not in s and len(s) < 600, s


def test_analyze_json_names_each_joint_with_its_unit():
    from hylos.cli.main import main

    vehicle = hylos.get_vehicle(str(SLIDER4))
    q, pose, terrain = hylos.nominal_on_slope(vehicle, math.radians(10), 0.0)
    d = hylos.analyze(vehicle, q, pose, terrain).to_dict()
    types = vehicle.joint_types
    for i, leg in enumerate(vehicle.leg_names):
        expected = {}
        for j, name in enumerate(vehicle.joint_names[i]):
            if types[i, j] == "inert":
                continue
            expected[f"{name}_{'m' if types[i, j] == 'slide' else 'rad'}"] = float(q[i, j])
        assert d["joints"][leg] == expected
    assert any(k.endswith("_m") for k in d["joints"]["FL"])  # slider4 has slides
    assert d["joints_rad"]["FL"] == q[0].tolist()  # the old key stays, for compatibility
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        assert main(["analyze", "--slope", "5", "--json"]) == 0
