"""The MuJoCo dynamic engine: statics at rest, holding on slopes, tip-over, control, faults."""

from __future__ import annotations

import math

import imageio.v3 as iio
import numpy as np
import pytest
from scipy.optimize import brentq

from hylos.analysis import evaluate, nominal_on_slope
from hylos.criteria.stability import stability_margin, tipover_angles
from hylos.errors import InvalidParameterError, SimulationError
from hylos.geometry.rotations import platform_to_world
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.mjcf_hylos import hylos_mjcf
from hylos.sim.mujoco_settings import ActuatorSettings, ContactSettings
from hylos.sim.mujoco_sim import (
    FaultConfig,
    MujocoSimulation,
    SensorConfig,
    SimConfig,
    VideoConfig,
    attitude_from_up,
    hylos_simulation,
    make_controller,
)
from hylos.terrain.heightfield import HeightfieldTerrain
from hylos.terrain.plane import PlaneTerrain

VEHICLE = HylosClosedForm()
WEIGHT = VEHICLE.total_mass * 9.81
SIDE = math.pi / 2  # heading theta_s: left side uphill


def _kinetostatic_margin(slope: float, heading: float = SIDE) -> float:
    q, pose, terrain = nominal_on_slope(VEHICLE, slope, heading)
    return float(evaluate(VEHICLE, q, pose.position, pose.rotation, terrain).margin)


@pytest.fixture(scope="module")
def tip_angle() -> float:
    """The side slope where m_s of the rigid nominal posture reaches 0 (root finding)."""
    return brentq(_kinetostatic_margin, math.radians(10), math.radians(60), xtol=1e-10)


def _at_rest(slope: float, heading: float, duration: float = 1.0, **kw):
    q, pose, terrain = nominal_on_slope(VEHICLE, slope, heading)
    sim = hylos_simulation(terrain, SimConfig(duration=duration, yaw=heading, **kw))
    res = sim.run()
    ev = evaluate(VEHICLE, q, pose.position, pose.rotation, terrain)
    return res, ev


def test_attitude_from_up_inverts_the_zyx_rotation():
    rng = np.random.default_rng(0)
    yaw, pitch, roll = rng.uniform(-1.2, 1.2, (3, 50))
    R = platform_to_world(yaw, pitch, roll)
    up = np.einsum("kji,j->ki", R, [0.0, 0.0, 1.0])  # R^T z
    r, p = attitude_from_up(up)
    np.testing.assert_allclose(r, roll, atol=1e-12)
    np.testing.assert_allclose(p, pitch, atol=1e-12)


def test_flat_ground_wheel_loads_match_kinetostatics():
    res, ev = _at_rest(0.0, 0.0)
    fn = res.normal_force[-10:].mean(axis=0)
    np.testing.assert_allclose(fn, ev.forces[:, 2], rtol=0.05)
    assert fn.sum() == pytest.approx(WEIGHT, rel=1e-3)  # independent check: total = m g
    assert not res.tipped_over and res.reason == "completed"


def test_planar_slope_dynamic_and_quasi_static_forces_agree():
    """On a 20 deg slope at heading 45 deg.

    A rigid four-wheel vehicle is statically indeterminate: normal forces (+1, -1, -1, +1)
    on (FL, FR, RL, RR) (the diagonal twist) change no force or moment balance, so the
    pseudo-inverse solution of Eq. (13) and MuJoCo's (set by the leg and contact compliances)
    may differ by a twist. Hence: (1) the total contact force equals the weight within 0.5 %,
    (2) the normal forces agree within 2 % of the weight once their twist components are
    removed, and (3) the twist itself stays below 10 % of the weight.
    """
    res, ev = _at_rest(math.radians(20), math.radians(45))
    total = res.wheel_force[-10:].mean(axis=0).sum(axis=0)
    np.testing.assert_allclose(total, [0.0, 0.0, WEIGHT], atol=0.005 * WEIGHT)
    diff = res.normal_force[-10:].mean(axis=0) - ev.forces[:, 2]
    w = np.array([1.0, -1.0, -1.0, 1.0]) / 2
    twist = diff @ w
    np.testing.assert_allclose(diff - twist * w, 0.0, atol=0.02 * WEIGHT)
    assert abs(twist) < 0.10 * WEIGHT
    # the true margin of the resting vehicle is the kinetostatic one
    assert res.margin[-1] == pytest.approx(float(ev.margin), abs=5e-3)


@pytest.mark.parametrize("heading_deg", [0.0, 90.0])
def test_braked_hylos_holds_on_34deg_without_creep(heading_deg):
    """Contact settings of hylos.sim.mujoco_settings: creep below 0.2 mm/s on 34 deg."""
    res, _ = _at_rest(math.radians(34), math.radians(heading_deg), duration=3.0)
    sel = res.t >= 1.0
    drift = np.linalg.norm(res.position[sel][-1] - res.position[sel][0])
    speed = drift / (res.t[sel][-1] - res.t[sel][0])
    assert speed < 2e-4
    assert not res.tipped_over


def test_lean_online_margin_equals_the_library_criterion():
    q, pose, terrain = nominal_on_slope(VEHICLE, math.radians(15), 0.7)
    sim = hylos_simulation(terrain, SimConfig(duration=0.1, yaw=0.7))
    sim.reset()
    d, mp = sim.data, sim.map
    pts, _ = sim._contact_points(d.xpos[mp.wheel_bodies], d.xmat[mp.wheel_bodies])
    theta = tipover_angles(
        pts, d.subtree_com[mp.root_body], sim.model.opt.gravity, VEHICLE.support_cycle
    )
    assert sim.true_margin() == pytest.approx(float(stability_margin(theta)), abs=1e-12)


def test_rigid_nominal_holds_below_and_tips_above_the_kinetostatic_angle(tip_angle):
    below, _ = _at_rest(tip_angle - math.radians(2), SIDE, duration=2.0)
    assert not below.tipped_over
    assert below.margin.min() > 0
    above, _ = _at_rest(tip_angle + math.radians(2), SIDE, duration=2.0)
    assert above.tipped_over
    assert "tipped over" in above.reason


def test_rigid_tips_on_a_slowly_tilted_table_within_2deg_of_prediction(tip_angle):
    """Gravity tilted at 0.5 deg/s from 31 deg: the tip-over happens within 2 deg of the
    kinetostatic angle (the 0.2 s hold of the detector adds 0.1 deg)."""
    start, rate = math.radians(31.0), math.radians(0.5)
    sim = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=16.0, yaw=SIDE))
    res = sim.run(gravity_tilt=lambda t: (start + rate * t, 0.0))
    assert res.tipped_over
    t_tip = float(res.reason.split("t = ")[1].split(" s")[0])
    assert abs(start + rate * t_tip - tip_angle) < math.radians(2)


def test_suboptimal_control_holds_the_slope_the_rigid_posture_tips_on(tip_angle):
    target = tip_angle + math.radians(2)
    sim = hylos_simulation(
        PlaneTerrain(0.0), SimConfig(duration=8.0, yaw=SIDE), controller="suboptimal"
    )
    res = sim.run(gravity_tilt=lambda t: (min(target, target * t / 5.0), 0.0))
    assert not res.tipped_over, res.reason
    assert res.margin[-1] > 0.2
    assert abs(math.degrees(res.roll[-1])) < 2.0  # levelled (target roll 0)


def test_runs_are_deterministic_for_a_seed():
    cfg = SimConfig(
        duration=1.0, speed=0.2, sensors=SensorConfig(inclinometer_noise=math.radians(0.5))
    )
    terrain = PlaneTerrain(math.radians(5))
    a = hylos_simulation(terrain, cfg, "suboptimal").run()
    b = hylos_simulation(terrain, cfg, "suboptimal").run()
    np.testing.assert_array_equal(a.position, b.position)
    np.testing.assert_array_equal(a.roll_measured, b.roll_measured)
    c = hylos_simulation(terrain, SimConfig(**{**cfg.__dict__, "seed": 1}), "suboptimal").run()
    assert not np.array_equal(a.roll_measured, c.roll_measured)


def test_inclinometer_bias_fault_is_seen_by_the_controller_and_recorded():
    bias = math.radians(3.0)
    cfg = SimConfig(
        duration=3.0,
        sensors=SensorConfig(inclinometer_noise=0.0),
        faults=FaultConfig(inclinometer_bias=(bias, 0.0)),
    )
    res = hylos_simulation(PlaneTerrain(0.0), cfg, "suboptimal").run()
    assert res.faults and "inclinometer bias" in res.faults[0]
    # the controller levels the *measured* roll, so the true roll converges to -bias
    assert res.roll_measured[-1] == pytest.approx(res.roll[-1] + bias, abs=1e-3)
    assert res.roll[-1] == pytest.approx(-bias, abs=math.radians(0.5))


def test_stuck_actuator_holds_its_joint():
    cfg = SimConfig(
        duration=3.0, yaw=SIDE, faults=FaultConfig(stuck_joints=("FL_hip",), start_time=0.0)
    )
    sim = hylos_simulation(PlaneTerrain(0.0), cfg, "suboptimal")
    res = sim.run(gravity_tilt=lambda t: (math.radians(20) * min(1.0, t / 2), 0.0))
    hip = res.q[:, 0, 0]
    assert np.ptp(hip) < math.radians(1.0)  # stuck (only servo compliance under load)
    assert np.ptp(res.q[:, 2, 0]) > math.radians(5)  # RL hip moves to level the roll
    assert any("FL_hip stuck" in f for f in res.faults)


def test_hole_makes_a_wheel_lose_contact_and_payload_adds_load():
    flat = HeightfieldTerrain.from_terrain(PlaneTerrain(0.0), ((-1.0, 2.0), (-0.6, 0.6)), 0.02)
    # front-left wheel starts at (0.3, 0.15): a hole just ahead of it
    cfg = SimConfig(
        duration=1.5,
        speed=0.2,
        faults=FaultConfig(hole=(0.55, 0.15, 0.08, 0.3), payload_mass=2.0),
    )
    res = hylos_simulation(flat, cfg).run()
    fl = res.normal_force[:, 0]
    assert fl[: len(fl) // 8].mean() > 20.0
    assert fl.min() < 1.0  # the wheel over the hole carries nothing
    assert res.normal_force[:5].sum(axis=1).mean() == pytest.approx(
        (VEHICLE.total_mass + 2.0) * 9.81, rel=0.02
    )
    assert len(res.faults) == 2


def test_divergence_raises_a_named_error(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)  # MuJoCo writes MUJOCO_LOG.TXT into the working directory
    cfg = SimConfig(
        duration=0.5,
        contact=ContactSettings(timestep=0.02, solref=(0.04, 1.0)),
        actuators=ActuatorSettings(leg_kp=1e8),
    )
    with pytest.raises(SimulationError, match="MuJoCo diverged"):
        hylos_simulation(PlaneTerrain(0.0), cfg).run()


def test_bad_configuration_errors():
    with pytest.raises(InvalidParameterError, match="controller 'fast' unknown"):
        make_controller("fast", VEHICLE)
    with pytest.raises(InvalidParameterError, match="duration"):
        SimConfig(duration=0.0)
    with pytest.raises(InvalidParameterError, match="no such joint"):
        hylos_simulation(PlaneTerrain(0.0), SimConfig(faults=FaultConfig(stuck_joints=("XX_hip",))))
    with pytest.raises(InvalidParameterError, match="needs a heightfield"):
        hylos_simulation(PlaneTerrain(0.0), SimConfig(faults=FaultConfig(hole=(0, 0, 0.1, 0.1))))
    with pytest.raises(InvalidParameterError, match="twice the time step"):
        ContactSettings(solref=(0.002, 1.0))


def test_generic_mjcf_vehicle_runs():
    """The engine takes any Vehicle + MJCF: the MuJoCo-backend Hylos (generic code path)."""
    from hylos.model.mjcf_hylos import hylos_mujoco_vehicle

    vehicle = hylos_mujoco_vehicle()
    res = MujocoSimulation(vehicle, hylos_mjcf(), PlaneTerrain(0.0), SimConfig(duration=0.5)).run()
    assert res.normal_force[-1].sum() == pytest.approx(WEIGHT, rel=1e-3)


def test_video_has_the_expected_frame_count(tmp_path):
    path = tmp_path / "run.mp4"
    sim = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=0.4, speed=0.2))
    res = sim.run(video=VideoConfig(path, width=64, height=48, fps=10))
    assert res.video_frames == 5  # t = 0, 0.1, ..., 0.4
    frames = iio.imread(path, plugin="pyav") if _has_pyav() else _ffmpeg_frames(path)
    assert len(frames) == 5
    assert frames[0].shape == (48, 64, 3)


def _has_pyav() -> bool:
    try:
        import av  # noqa: F401
    except ImportError:
        return False
    return True


def _ffmpeg_frames(path):
    import imageio.v2 as iio2

    with iio2.get_reader(str(path), format="FFMPEG") as reader:
        return [f for f in reader]
