"""Scenario and Hylos parameter files: every key's type and range checked, one clear error
naming the file and the dotted key (issue 12, item 6)."""

import math
import subprocess
import sys

import pytest

from hylos.errors import ModelFileError, ScenarioError
from hylos.model.params import HylosParams, load_params
from hylos.sim.scenario import load_scenario

BASE = """
duration = 1.0
[terrain]
type = "plane"
"""


def _write(tmp_path, text, name="s.toml"):
    f = tmp_path / name
    f.write_text(text)
    return f


def _refused(tmp_path, text, *match):
    f = _write(tmp_path, text)
    with pytest.raises(ScenarioError) as info:
        load_scenario(f)
    msg = str(info.value)
    assert msg.startswith(str(f)) and "\n" not in msg
    for m in match:
        assert m in msg, msg
    return msg


def test_base_scenario_loads(tmp_path):
    sc = load_scenario(_write(tmp_path, BASE))
    assert sc.duration == 1.0


def test_non_utf8_scenario_names_the_file(tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes(BASE.encode() + b'description = "pente \xe9lev\xe9e"\n')
    with pytest.raises(ScenarioError, match="not UTF-8") as info:
        load_scenario(f)
    assert str(f) in str(info.value)


def test_non_utf8_parameter_file_names_the_file(tmp_path):
    f = tmp_path / "p.toml"
    f.write_bytes(b'name = "h\xe9"\n')
    with pytest.raises(ModelFileError, match="not UTF-8") as info:
        load_params(f)
    assert str(f) in str(info.value)


@pytest.mark.parametrize(
    "extra,key",
    [
        ('[motion]\nspeed = "fast"', "motion.speed"),
        ('[sim]\ndt = "small"', "sim.dt"),
        ('[controller]\nrate_hz = "10"', "controller.rate_hz"),
        ("[motion]\nheading_deg = nan", "motion.heading_deg"),
        ("[motion]\nstart = [1e300, 0.0]", "motion.start"),
        ("[motion]\nstart = [0.0, inf]", "motion.start"),
        ("[motion]\nheading_deg = 1e300", "motion.heading_deg"),
        ("[motion]\nspeed = 1e300", "motion.speed"),
        ("[motion]\nyaw_rate_deg = 1e300", "motion.yaw_rate_deg"),
        ("[motion]\nheading_gain = 1e300", "motion.heading_gain"),
        ("[controller]\nz_g = -1e300", "controller.z_g"),
        ("[controller]\npitch_deg = 90.0", "controller.pitch_deg"),
        ("[sensors]\ninclinometer_noise_deg = 1e300", "sensors.inclinometer_noise_deg"),
        ("[sim]\ncontact_tolerance = 1e300", "sim.contact_tolerance"),
        ("seed = -1", "seed"),
        ("[vehicle]\nname = 3", "vehicle.name"),
        ("name = [1, 2]", "name"),
        ("[mujoco]\nsettle_time = 1e7", "mujoco.settle_time"),
        ("[mujoco.faults]\npayload_offset = [1e300, 0.0, 0.0]", "mujoco.faults.payload_offset"),
    ],
)
def test_bad_values_name_the_key(tmp_path, extra, key):
    _refused(tmp_path, BASE + extra + "\n", key)


def test_terrain_value_types_are_checked(tmp_path):
    _refused(tmp_path, BASE + 'slope_deg = "steep"\n', "terrain.slope_deg")
    _refused(tmp_path, BASE + "z0 = inf\n", "terrain.z0")
    _refused(tmp_path, BASE + "z0 = 1e300\n", "[terrain]", "z0")
    _refused(tmp_path, BASE + "downhill_azimuth_deg = 1e300\n", "[terrain]", "azimuth")
    text = 'duration = 1.0\n[terrain]\ntype = "profile"\nbreakpoints = ["a"]\nslopes_deg = [1, 2]\n'
    _refused(tmp_path, text, "[terrain]")
    text = 'duration = 1.0\n[terrain]\ntype = "asymmetric-irregular"\nstart = 1e300\n'
    _refused(tmp_path, text, "start")
    text = 'duration = 1.0\n[terrain]\ntype = "asymmetric-irregular"\ncell = 1e-300\n'
    _refused(tmp_path, text, "nodes per side")


def test_duration_shorter_than_a_step_is_refused(tmp_path):
    _refused(tmp_path, BASE.replace("1.0", "0.001"), "duration", "nothing would be simulated")


def test_duration_shorter_than_a_log_period_is_refused(tmp_path):
    _refused(tmp_path, BASE + "[sim]\nlog_hz = 0.1\n", "duration", "log period")


def test_log_denser_than_the_steps_is_refused(tmp_path):
    _refused(tmp_path, BASE + "[sim]\nlog_hz = 1e9\n", "sim.log_hz", "<= 100 Hz")


def test_huge_duration_is_refused_with_the_limit(tmp_path):
    _refused(tmp_path, BASE.replace("1.0", "1e12"), "duration", "physics steps", "at most")


def test_duration_override_is_checked_too(tmp_path):
    sc = load_scenario(_write(tmp_path, BASE))
    with pytest.raises(ScenarioError, match="physics steps"):
        sc.with_overrides(duration=1e12)
    with pytest.raises(ScenarioError, match="nothing would be simulated"):
        sc.with_overrides(duration=1e-4)


def test_fixed_posture_outside_the_workspace_is_refused_at_load(tmp_path):
    ok = BASE + '[controller]\ntype = "fixed"\nposture = [0.0, 0.0, -0.25, 0.3, 0.3, -0.3, -0.3]\n'
    assert load_scenario(_write(tmp_path, ok)).posture is not None
    far = ok.replace("0.3, 0.3, -0.3, -0.3", "2.0, 0.3, -0.3, -0.3")
    _refused(tmp_path, far, "controller.posture", "workspace", "FL")
    short = ok.replace("0.3, 0.3, -0.3, -0.3", "0.3")
    _refused(tmp_path, short, "controller.posture", "needs 7 numbers")
    # reachable but beyond the hip limits (|alpha| <= 50 deg): the joint is named
    lim = ok.replace("0.3, 0.3, -0.3, -0.3", "0.0, 0.3, -0.3, -0.3").replace("-0.25", "-0.2")
    _refused(tmp_path, lim, "controller.posture", "FL_hip", "[-50.0, 50.0] deg")


def test_faults_that_can_never_act_are_refused(tmp_path):
    text = BASE + '[mujoco.faults]\nstart_time = 5.0\nstuck_joints = ["FL_hip"]\n'
    _refused(tmp_path, text, "mujoco.faults.start_time", "never act", "stuck_joints")
    # a payload acts from t = 0: a late start_time does not matter for it
    load_scenario(
        _write(tmp_path, BASE + "[mujoco.faults]\nstart_time = 5.0\npayload_mass = 1.0\n")
    )
    # a shorter --duration makes the faults unreachable: refused as well
    sc = load_scenario(
        _write(tmp_path, BASE.replace("1.0", "10.0") + '[mujoco.faults]\nstart_time = 5.0\n'
               'inclinometer_bias_deg = [1.0, 0.0]\n')
    )  # fmt: skip
    with pytest.raises(ScenarioError, match="never act"):
        sc.with_overrides(duration=2.0)


def test_summary_lists_only_the_faults_that_acted():
    from hylos.sim.mujoco import FaultConfig
    from hylos.sim.summary import fired_faults

    f = FaultConfig(stuck_joints=("FL_hip",), payload_mass=1.0, start_time=5.0)
    acted, never = fired_faults(f, 2.0)  # the run ended (tipped over) before 5 s
    assert any("payload" in a for a in acted) and not any("stuck" in a for a in acted)
    assert any("stuck" in n for n in never)
    acted, never = fired_faults(f, 6.0)
    assert len(acted) == 2 and never == []


@pytest.mark.parametrize(
    "text,match",
    [
        ("[limits]\nbeta = [-80.0, -40.0]\n", "limits.beta"),
        ("[limits]\nalpha = [10.0, 50.0]\n", "limits.alpha"),
        ("[limits]\nsteering = [5.0, 100.0]\n", "limits.steering"),
        ('[limits]\nalpha = ["a", 50.0]\n', "limits.alpha"),
        ("[limits]\nalpha = [nan, 50.0]\n", "limits.alpha"),
        ("[limits]\nalpha = [true, 50.0]\n", "limits.alpha"),
        ("[geometry]\nl_1 = 1e300\n", "geometry.l_1"),
        ("[mass]\nplatform = inf\n", "mass.platform"),
        ("[ground]\nfriction = 1e300\n", "ground.friction"),
        ("name = 3\n", "name"),
    ],
)
def test_bad_parameter_values_name_the_key(tmp_path, text, match):
    f = _write(tmp_path, text, "p.toml")
    with pytest.raises(ModelFileError, match=match) as info:
        load_params(f)
    assert str(f) in str(info.value)


def test_nominal_outside_the_limits_is_refused_at_load():
    with pytest.raises(Exception, match="nominal knee"):
        HylosParams(beta_min=math.radians(-80))


def test_cli_non_utf8_scenario_is_one_line(tmp_path):
    f = tmp_path / "latin1.toml"
    f.write_bytes(BASE.encode() + b'description = "\xe9"\n')
    r = subprocess.run(
        [sys.executable, "-m", "hylos.cli.main", "simulate", str(f), "--out", str(tmp_path / "o")],
        capture_output=True, text=True, timeout=120,
    )  # fmt: skip
    assert r.returncode == 2
    lines = r.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("hylos: error:") and "UTF-8" in lines[0]


def test_terrain_api_refuses_absurd_placements():
    from hylos.errors import InvalidParameterError
    from hylos.terrain.heightfield import random_rough
    from hylos.terrain.plane import PlaneTerrain
    from hylos.terrain.profile import ProfileTerrain

    for make in (
        lambda: PlaneTerrain(0.1, 0.0, 1e300),
        lambda: PlaneTerrain(0.1, 1e300, 0.0),
        lambda: ProfileTerrain([1e300], [0.0, 0.1]),
        lambda: ProfileTerrain(["a"], [0.0, 0.1]),
        lambda: ProfileTerrain([1.0], [0.0, 0.1], h0=1e300),
        lambda: ProfileTerrain([1.0], [0.0, 0.1], blend=[0.1, 0.1, 0.1]),
        lambda: random_rough(0, correlation_length=1e300),  # was inf heights, "fill the holes"
        lambda: random_rough(0, rms=1e300),
    ):
        with pytest.raises(InvalidParameterError):
            make()


def test_terrain_type_of_the_wrong_kind_is_named(tmp_path):
    _refused(tmp_path, "duration = 1.0\n[terrain]\ntype = []\n", "terrain.type", "choose one of")


@pytest.mark.parametrize("points", [0.0, [0.0, 0.0, 0.0, 0.0], "ab", [[1.0, 2.0], [3.0]]])
def test_terrain_queries_of_the_wrong_shape_raise_a_hylos_error(points):
    import numpy as np

    from hylos.errors import InvalidParameterError
    from hylos.terrain.heightfield import random_rough
    from hylos.terrain.plane import PlaneTerrain
    from hylos.terrain.profile import two_slopes

    for terrain in (PlaneTerrain(0.1), two_slopes(), random_rough(0)):
        with pytest.raises(InvalidParameterError, match="query points"):
            terrain.height(np.asarray(points, dtype=object) if isinstance(points, list) else points)


def test_log_rate_bound_follows_the_engine_step(tmp_path):
    """MuJoCo steps at [mujoco] timestep (2 ms): a 200 Hz log is fine there, 1 kHz is not."""
    mj = BASE + '[sim]\nengine = "mujoco"\nlog_hz = 200.0\n'
    assert load_scenario(_write(tmp_path, mj)).log_hz == 200.0
    _refused(tmp_path, mj.replace("200.0", "1000.0"), "sim.log_hz", "mujoco.timestep")
    kin = mj.replace('engine = "mujoco"', 'engine = "kinematic"')
    _refused(tmp_path, kin, "sim.log_hz", "(sim.dt)")
