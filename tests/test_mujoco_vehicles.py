"""The MuJoCo engine on vehicles other than Hylos, end to end.

Vehicles: a small ROS-style URDF rover (``tests/data/ros_rover.urdf``: REP-105 frames, the
platform ``base_link`` below the root ``base_footprint``, ROS joint names, no friction and no
actuators in the file) and the built-in wheeled quadruped (also loaded as a user file, to keep its
actuators).

Static loads: a rigid four-wheel vehicle is statically indeterminate (the diagonal twist
(+1, -1, -1, +1) changes no balance), so MuJoCo and the minimum-norm statics of ``hylos.analyze``
(Eq. 13) are compared after removing the twist component: within LOAD_TOL = 3 % of the weight
per wheel, the twist itself within TWIST_TOL = 10 % of the weight, the total within 0.5 %.
"""

from __future__ import annotations

import json
import math
import re
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np
import pytest

from hylos.analysis import evaluate, nominal_on_slope
from hylos.cli.main import main
from hylos.errors import HylosError, UnreachablePostureError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.mjcf_hylos import hylos_mjcf
from hylos.model.registry import get_vehicle
from hylos.sim.mujoco import MujocoSimulation, SimConfig
from hylos.sim.mujoco.model_build import build_simulation_model, platform_body_name
from hylos.sim.scenario import ENGINES, load_plugins, load_scenario
from hylos.terrain.plane import PlaneTerrain

DATA = Path(__file__).parent / "data"
ROVER = DATA / "ros_rover.urdf"
LOAD_TOL = 0.03
TWIST_TOL = 0.10
SIDE = math.pi / 2  # heading: left side uphill
load_plugins()  # the "mujoco" engine


@pytest.fixture(scope="module")
def rover():
    return get_vehicle(str(ROVER), backend="mujoco")


@pytest.fixture(scope="module")
def quadruped():
    return get_vehicle("quadruped", backend="mujoco")


def _twist(vehicle) -> np.ndarray:
    c = vehicle.chain(vehicle.q_nominal).wheel_center
    w = np.sign(c[:, 0] * c[:, 1])
    return w / np.linalg.norm(w)


def _rest(vehicle, slope: float, heading: float, controller="none", duration: float = 1.0):
    q, pose, terrain = nominal_on_slope(vehicle, slope, heading)
    sim = MujocoSimulation(
        vehicle, vehicle.xml, terrain, SimConfig(duration=duration, yaw=heading), controller
    )
    res = sim.run()
    ev = evaluate(vehicle, q, pose.position, pose.rotation, terrain)
    return res, ev, pose


def test_the_loaders_platform_body_is_the_simulations(rover):
    assert platform_body_name(rover) == "base_link"
    model, mp, _ = build_simulation_model(rover, rover.xml, PlaneTerrain())
    assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, mp.platform_body) == "base_link"
    assert mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_BODY, mp.root_body) == "base_footprint"


def test_export_mjcf_simulation_of_a_urdf_rover(tmp_path, capsys):
    out = tmp_path / "rover_sim.xml"
    assert main(["model", "export-mjcf", str(out), "--robot", str(ROVER), "--simulation"]) == 0
    model = mujoco.MjModel.from_xml_path(str(out))
    names = {mujoco.mj_id2name(model, mujoco.mjtObj.mjOBJ_SENSOR, i) for i in range(model.nsensor)}
    assert {"FL_contact_force", "RR_contact_force"} <= names
    assert mujoco.mj_name2id(model, mujoco.mjtObj.mjOBJ_BODY, "base_link") >= 0


@pytest.mark.parametrize("slope_deg", [0.0, 15.0])
@pytest.mark.parametrize("which", ["rover", "quadruped"])
def test_rest_loads_agree_with_the_statics(which, slope_deg, request):
    vehicle = request.getfixturevalue(which)
    weight = vehicle.total_mass * 9.81
    res, ev, pose = _rest(vehicle, math.radians(slope_deg), SIDE)
    assert not res.tipped_over and not res.ground_contact_lost, res.reason
    # the platform body starts where the placement put it (not the root body: base_footprint),
    # within the legs' sag under load
    np.testing.assert_allclose(res.position[0], pose.position, atol=0.01)
    total = res.wheel_force[-10:].mean(axis=0).sum(axis=0)
    np.testing.assert_allclose(total, [0.0, 0.0, weight], atol=0.005 * weight)
    diff = res.normal_force[-10:].mean(axis=0) - ev.forces[:, 2]
    w = _twist(vehicle)
    twist = diff @ w
    np.testing.assert_allclose(diff - twist * w, 0.0, atol=LOAD_TOL * weight)
    assert abs(twist) < TWIST_TOL * weight
    # MuJoCo's log observes the simulated contacts: the paper's m_s over them (a vehicle with
    # passive joints has evaluate()'s effective margin as ev.margin, its contacts' as this)
    assert res.margin[-1] == pytest.approx(float(ev.contact_margin), abs=0.01)


def test_controlled_rover_is_not_worse_than_rigid_on_a_side_slope(rover):
    rigid, _, _ = _rest(rover, math.radians(15), SIDE, "none", duration=2.0)
    ctrl, _, _ = _rest(rover, math.radians(15), SIDE, "suboptimal", duration=2.0)
    assert not ctrl.tipped_over and not ctrl.ground_contact_lost, ctrl.reason
    assert ctrl.margin.min() >= rigid.margin.min() - 0.01
    assert abs(ctrl.roll[-1]) < abs(rigid.roll[-1])  # it levels the platform


def test_friction_and_actuators_are_stated(rover):
    _, mp, _ = build_simulation_model(rover, rover.xml, PlaneTerrain())
    res, _, _ = _rest(rover, 0.0, 0.0, duration=0.2)
    s = res.summary()
    assert s["friction"] == pytest.approx(rover.friction)
    assert s["friction_source"]
    # a URDF has no actuators: the tuned servos everywhere
    assert s["actuators"]["tuned"] == sorted(
        n for leg in rover.joint_names for n in leg if "inert" not in n
    )
    assert s["actuators"]["model"] == []


def _quadruped_file(tmp_path, edit=None) -> Path:
    text = resources.files("hylos.model.data").joinpath("quadruped.xml").read_text()
    text = text.replace('<mujoco model="quadruped">', '<mujoco model="my_quadruped">')
    if edit is not None:
        text = edit(text)
    path = tmp_path / "my_quadruped.xml"
    path.write_text(text)
    return path


def test_a_files_own_actuators_are_kept_and_builtins_get_the_tuned_servos(tmp_path, quadruped):
    mine = get_vehicle(str(_quadruped_file(tmp_path)), backend="mujoco")
    sim = MujocoSimulation(mine, mine.xml, PlaneTerrain(), SimConfig(duration=0.2))
    m = sim.model
    act = m.actuator("FL_flex_act")  # the file's <velocity kv="100">
    assert act.gainprm[0] == pytest.approx(100.0) and act.biasprm[2] == pytest.approx(-100.0)
    assert act.dyntype[0] == mujoco.mjtDyn.mjDYN_NONE
    res = sim.run()
    assert res.summary()["actuators"]["tuned"] == []
    assert "FL_flex" in res.summary()["actuators"]["model"]
    # the built-in quadruped: its file's actuators are illustrative, the engine's servos run it
    builtin = MujocoSimulation(quadruped, quadruped.xml, PlaneTerrain(), SimConfig(duration=0.2))
    act = builtin.model.actuator("FL_flex_act")
    assert act.dyntype[0] == mujoco.mjtDyn.mjDYN_INTEGRATOR
    # asked explicitly, the tuned servos replace the file's
    tuned = MujocoSimulation(mine, mine.xml, PlaneTerrain(), SimConfig(actuator_source="tuned"))
    assert tuned.model.actuator("FL_flex_act").dyntype[0] == mujoco.mjtDyn.mjDYN_INTEGRATOR


def test_a_torque_motor_where_the_engine_sends_rates_is_refused(tmp_path):
    path = _quadruped_file(
        tmp_path,
        lambda t: t.replace(
            '<velocity name="FL_knee_act" joint="FL_knee" kv="100" ctrlrange="-1 1"/>',
            '<motor name="FL_knee_act" joint="FL_knee" ctrlrange="-1 1"/>',
        ),
    )
    mine = get_vehicle(str(path), backend="mujoco")
    with pytest.raises(HylosError, match="FL_knee.*rate"):
        MujocoSimulation(mine, mine.xml, PlaneTerrain())


def test_an_initial_configuration_outside_the_joint_limits_is_refused(rover):
    sim = MujocoSimulation(rover, rover.xml, PlaneTerrain(), SimConfig(duration=0.1))
    q0 = rover.q_nominal.copy()
    q0[1, 1] = rover.q_upper[1, 1] + 0.05  # FR knee past its upper limit
    with pytest.raises(UnreachablePostureError, match="FR.*front_right_knee_joint"):
        sim.run(q0=q0)


def test_a_nominal_posture_outside_the_models_joint_limits_is_refused_when_building():
    """The vehicle's nominal knee (-90 deg) is within its own limits but outside a tighter
    range in the MJCF: MuJoCo would have pushed the knees to -100 deg in the first steps."""
    xml = re.sub(r'(name="FL_knee"[^>]*?range=")[^"]*', r"\g<1>-2.4 -1.75", hylos_mjcf(), count=1)
    with pytest.raises(UnreachablePostureError, match="nominal posture.*FL.*FL_knee"):
        MujocoSimulation(HylosClosedForm(), xml, PlaneTerrain())


def test_simulate_a_urdf_rover_from_a_scenario(tmp_path, capsys):
    scenario = tmp_path / "rover.toml"
    scenario.write_text(
        f"""name = "rover-slope"
duration = 1.0
[vehicle]
name = "{ROVER.as_posix()}"
backend = "mujoco"
[terrain]
type = "plane"
slope_deg = 10.0
[motion]
speed = 0.1
[controller]
type = "none"
[sim]
engine = "mujoco"
"""
    )
    out = tmp_path / "out"
    code = main(["simulate", str(scenario), "--out", str(out), "--no-figure", "--no-progress"])
    assert code == 0, capsys.readouterr()
    summary = json.loads((out / "summary.json").read_text())
    assert summary["tipped_over"] is False
    assert summary["friction"] == pytest.approx(get_vehicle(str(ROVER)).friction)
    assert summary["actuators"]["model"] == []
    printed = capsys.readouterr().out
    assert "tuned servos" in printed and "friction" in printed


# --- the vehicle zoo (examples/vehicles/) --------------------------------------------------------
ZOO = Path(__file__).parent.parent / "examples" / "vehicles"
ZOO_FILES = ["rover6.urdf", "quad_steer.xml", "slider4.xml", "rocker6.xml", "skid4.urdf"]


def _split_indeterminate(res, vehicle, diff: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(determined, indeterminate) parts of normal-force differences (n,): the part that the
    normal-force balance (sum f_n and the two moments about the COM in the ground plane)
    sees, and the part it cannot see (its null space: the twists of a rigid n-wheel vehicle)."""
    pts, com = res.contact_points[-1], res.com[-1]
    n = np.array([0.0, 0.0, 1.0])
    e1 = np.cross(n, [0.0, 1.0, 0.0])
    e1 = e1 / np.linalg.norm(e1) if np.linalg.norm(e1) > 0 else np.array([1.0, 0.0, 0.0])
    e2 = np.cross(n, e1)
    a = np.stack([np.ones(len(pts)), (pts - com) @ e1, (pts - com) @ e2])
    seen = np.linalg.pinv(a) @ (a @ diff)
    return seen, diff - seen


@pytest.mark.parametrize("slope_deg", [0.0, 10.0])
@pytest.mark.parametrize("name", ZOO_FILES)
def test_zoo_rest_loads_agree_with_the_statics(name, slope_deg):
    vehicle = get_vehicle(str(ZOO / name), backend="mujoco")
    weight = vehicle.total_mass * 9.81
    res, ev, pose = _rest(vehicle, math.radians(slope_deg), SIDE)
    assert not res.tipped_over and not res.ground_contact_lost, res.reason
    np.testing.assert_allclose(res.position[0], pose.position, atol=0.01)
    total = res.wheel_force[-10:].mean(axis=0).sum(axis=0)
    np.testing.assert_allclose(total, [0.0, 0.0, weight], atol=0.005 * weight)
    diff = res.normal_force[-10:].mean(axis=0) - ev.forces[:, 2]
    seen, unseen = _split_indeterminate(res, vehicle, diff)
    np.testing.assert_allclose(seen, 0.0, atol=LOAD_TOL * weight)
    np.testing.assert_allclose(unseen, 0.0, atol=TWIST_TOL * weight)
    # MuJoCo's log observes the simulated contacts: the paper's m_s over them (a vehicle with
    # passive joints has evaluate()'s effective margin as ev.margin, its contacts' as this)
    assert res.margin[-1] == pytest.approx(float(ev.contact_margin), abs=0.01)


@pytest.mark.parametrize("name", ["rover6", "quad_steer", "slider4", "rocker6", "skid4"])
def test_zoo_scenarios_run_on_mujoco(name):
    """Each zoo scenario, 2 s on MuJoCo: it holds, the run is valid, and with posture control
    the margin is no lower than the rigid posture's (within 0.01 rad)."""
    sc = load_scenario(ZOO / f"{name}.toml").with_overrides(engine="mujoco", duration=2.0)
    run = ENGINES["mujoco"]
    log = run(sc)
    extra = log.meta["summary_extra"]
    assert extra["valid"] and not extra["tipped_over"], extra["tipped_over_reason"]
    vehicle = sc.build_vehicle()
    assert extra["friction"] == pytest.approx(vehicle.friction)
    assert extra["friction_source"] == vehicle.friction_source
    if name == "quad_steer":  # its own actuators drive it
        assert extra["actuators"]["tuned"] == [] and extra["actuators"]["model"]
    if sc.controller != "none":
        rigid = run(sc.with_overrides(controller="none"))
        assert np.min(log["margin"]) >= np.min(rigid["margin"]) - 0.01
        # the guard's count reaches the summary (was None on this engine)
        from hylos.sim.summary import summarize

        summary = summarize(log)
        assert isinstance(summary["guarded_ticks"], int) and summary["guarded_ticks"] >= 0
        assert (summary["guard_reason"] is None) == (summary["guarded_ticks"] == 0)


@pytest.mark.parametrize("name", ["skid4", "rover6"])
def test_rigid_zoo_vehicle_starts_on_rough_ground_on_mujoco(name):
    """On rough ground a rigid vehicle's wheels cannot all touch: MuJoCo starts it resting on
    the wheels that can (the others a few mm up, named in the notes) instead of refusing."""
    sc = load_scenario(ZOO / f"{name}.toml").with_overrides(
        engine="mujoco", duration=0.5, controller="none"
    )
    sc = sc.with_overrides(
        terrain_type="random-rough",
        terrain_params={
            "seed": 3,
            "rms": 0.02,
            "extent": [[-1.0, 3.0], [-1.5, 1.5]],
            "cell": 0.04,
            "correlation_length": 0.4,
            "hurst": 0.8,
        },
    )
    log = ENGINES["mujoco"](sc)
    extra = log.meta["summary_extra"]
    assert extra["valid"] and not extra["tipped_over"], extra["tipped_over_reason"]
    (note,) = [n for n in extra["notes"] if n.startswith("start:")]
    assert "mm above it" in note
    assert np.sum(log["in_contact"][-1]) >= 3


def test_zoo_passive_joints_are_free_and_no_posture_joints_means_rigid_only():
    rocker = get_vehicle(str(ZOO / "rocker6.xml"), backend="mujoco")
    sim = MujocoSimulation(rocker, rocker.xml, PlaneTerrain(), SimConfig(duration=0.2))
    passive = sim.map.actuators.passive
    assert passive and all(
        mujoco.mj_name2id(sim.model, mujoco.mjtObj.mjOBJ_ACTUATOR, f"{j}_act") < 0 for j in passive
    )
    sc = load_scenario(ZOO / "skid4.toml").with_overrides(engine="mujoco", duration=0.5)
    with pytest.raises(HylosError, match="no posture joints"):
        ENGINES["mujoco"](sc.with_overrides(controller="suboptimal"))


def test_controlled_quadruped_is_not_worse_than_rigid_on_a_side_slope(quadruped):
    rigid, _, _ = _rest(quadruped, math.radians(15), SIDE, "none", duration=2.0)
    ctrl, _, _ = _rest(quadruped, math.radians(15), SIDE, "suboptimal", duration=2.0)
    # was 0.11 rad against rigid's 0.29: the track hold ignored the lateral rate of the
    # minimum-norm leg rates, the uphill wheels drifted outwards and the downhill knees
    # straightened to their limit
    assert ctrl.margin.min() >= rigid.margin.min() - 0.01
    assert ctrl.margin[-1] > rigid.margin[-1]  # the sub-optimal posture's larger margin
    assert abs(ctrl.roll[-1]) < abs(rigid.roll[-1])  # it levels the platform
