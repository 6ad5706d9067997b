"""Every run reports how far the controller's contact normals are from the terrain's
(hylos.sim.normal_error), on both engines and for every normals mode."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.sim.normal_error import NormalErrorMeter, normal_angles_deg
from hylos.sim.scenario import load_scenario, run_kinematic
from hylos.sim.summary import summarize


def test_meter_mean_max_and_mask():
    m = NormalErrorMeter()
    up = np.array([[0.0, 0.0, 1.0]] * 2)
    tilted = np.array([[math.sin(0.1), 0.0, math.cos(0.1)], [0.0, math.sin(0.3), math.cos(0.3)]])
    m.add(up, tilted, on_ground=np.array([True, False]))
    m.add(up, up)
    r = m.result()
    assert r["normal_error_samples"] == 3
    assert r["normal_error_max_deg"] == pytest.approx(math.degrees(0.1))
    assert r["normal_error_mean_deg"] == pytest.approx(math.degrees(0.1) / 3)
    assert NormalErrorMeter().result()["normal_error_mean_deg"] is None
    assert normal_angles_deg([0, 0, 2.0], [0, 1.0, 0]) == pytest.approx(90.0)


@pytest.mark.parametrize("vehicle", ["hylos", "quadruped"])
def test_kinematic_engine_reports_the_error_of_each_mode(vehicle):
    """Known normals: no error; the average plane on irregular ground: degrees of error (both
    metered at every control tick, the compiled Hylos run included)."""
    base = load_scenario("paper-sim-irregular").with_overrides(duration=3.0)
    if vehicle != "hylos":
        base = base.with_overrides(vehicle=vehicle)
    results = {}
    for mode in ("known", "average-plane", "estimated"):
        log = run_kinematic(base.with_overrides(normals=mode))
        s = summarize(log)
        assert s["normals"] == mode
        assert s["normal_error_max_deg"] >= s["normal_error_mean_deg"] >= 0.0
        results[mode] = s["normal_error_mean_deg"]
    assert results["known"] < 1e-5
    assert results["average-plane"] > 1.0
    assert math.isfinite(results["estimated"])


def test_estimated_normals_refuse_a_batch():
    from hylos.control import PostureController, SensorReading
    from hylos.errors import InvalidParameterError
    from hylos.model.registry import get_vehicle

    v = get_vehicle("hylos")
    ctl = PostureController(v, normals="estimated")
    q = np.broadcast_to(v.q_nominal, (2,) + v.q_nominal.shape)
    reading = SensorReading(np.zeros(2), np.zeros(2), q)
    with pytest.raises(InvalidParameterError, match="one vehicle over time"):
        ctl.step(reading, np.zeros((2, 3)))
    one = SensorReading(np.asarray(0.0), np.asarray(0.0), v.q_nominal)
    cmd = ctl.step(one, np.array([0.1, 0.0, 0.0]))
    assert np.all(np.isfinite(cmd.qdot))


def test_mujoco_engine_reports_the_error(tmp_path):
    from hylos.sim import ENGINES, load_plugins

    load_plugins()
    path = tmp_path / "plane.toml"
    path.write_text(
        'name = "side-slope"\nduration = 1.0\n[vehicle]\nname = "hylos"\n'
        '[terrain]\ntype = "plane"\nslope_deg = 15.0\n[motion]\nspeed = 0.1\n'
        'heading_deg = 90.0\n[controller]\ntype = "suboptimal"\n[sim]\nengine = "mujoco"\n'
    )
    out = {}
    for mode in ("known", "average-plane"):
        sc = load_scenario(path).with_overrides(normals=mode)
        s = summarize(ENGINES["mujoco"](sc))
        out[mode] = s["normal_error_mean_deg"]
    assert out["known"] < 1e-6
    assert 0.0 < out["average-plane"] < 1.0  # a plane: the contacts' plane is nearly right


def test_mujoco_truth_is_its_own_contact_normal(tmp_path):
    """The MuJoCo engine measures against MuJoCo's contact normals: on a 15 deg plane those are
    the plane's (independent: from the slope), on a wheel without contact NaN."""
    from hylos.sim.mujoco.scenario_engine import build_mujoco_simulation
    from hylos.terrain.plane import PlaneTerrain

    path = tmp_path / "plane.toml"
    path.write_text(
        'name = "side-slope"\nduration = 0.3\n[vehicle]\nname = "hylos"\n'
        '[terrain]\ntype = "plane"\nslope_deg = 15.0\n[motion]\nspeed = 0.0\n'
        'heading_deg = 90.0\n[controller]\ntype = "none"\n[sim]\nengine = "mujoco"\n'
    )
    sim, _, _ = build_mujoco_simulation(load_scenario(path))
    sim.run()
    n = sim.wheel_contact_normals()
    expected = PlaneTerrain(math.radians(15.0)).normal([0.0, 0.0])
    np.testing.assert_allclose(n, np.broadcast_to(expected, n.shape), atol=1e-6)
    sim.data.ncon = 0
    assert np.all(np.isnan(sim.wheel_contact_normals()))


def test_the_error_splits_into_the_wheel_plane_and_sideways():
    """A normal tilted 10 deg about the wheel axis (y) and one tilted 4 deg towards it: the
    split puts each error on its side (hand values)."""
    from hylos.sim.normal_error import wheel_plane_angles_deg

    axis = np.array([[0.0, 1.0, 0.0]])
    a, b = math.radians(10.0), math.radians(4.0)
    in_plane = np.array([[math.sin(a), 0.0, math.cos(a)]])
    sideways = np.array([[0.0, math.sin(b), math.cos(b)]])
    up = np.array([[0.0, 0.0, 1.0]])
    np.testing.assert_allclose(
        np.abs(wheel_plane_angles_deg(in_plane, axis) - wheel_plane_angles_deg(up, axis)),
        [[10.0, 0.0]],
        atol=1e-12,
    )
    np.testing.assert_allclose(
        np.abs(wheel_plane_angles_deg(sideways, axis) - wheel_plane_angles_deg(up, axis)),
        [[0.0, 4.0]],
        atol=1e-12,
    )
    meter = NormalErrorMeter()
    meter.add(np.vstack([in_plane, sideways]), np.vstack([up, up]), None, np.vstack([axis, axis]))
    r = meter.result()
    assert r["normal_error_in_plane_mean_deg"] == pytest.approx(5.0)
    assert r["normal_error_sideways_mean_deg"] == pytest.approx(2.0)
    assert NormalErrorMeter().result()["normal_error_sideways_mean_deg"] is None
