"""The MuJoCo dynamic engine: statics at rest, holding on slopes, tip-over, control, faults."""

from __future__ import annotations

import math

import imageio.v3 as iio
import mujoco
import numpy as np
import pytest
from scipy.optimize import brentq

from hylos.analysis import evaluate, nominal_on_slope
from hylos.criteria.stability import stability_margin, tipover_angles
from hylos.errors import InvalidParameterError, SimulationError
from hylos.geometry.rotations import platform_to_world
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.mjcf_hylos import hylos_mjcf
from hylos.sim.mujoco import (
    FaultConfig,
    MujocoSimulation,
    SafetyLimits,
    SensorConfig,
    SimConfig,
    VideoConfig,
    attitude_from_up,
    hylos_simulation,
    make_controller,
)
from hylos.sim.mujoco.settings import (
    ActuatorSettings,
    ContactSettings,
    TyreSettings,
    stable_twist_gain,
    twist_stiffness,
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
    """Contact settings of hylos.sim.mujoco.settings: creep below 0.2 mm/s on 34 deg."""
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


def _twist_experiment(tyre: TyreSettings | None, e: float = 5e-4):
    """Settle on flat ground, then move the wheel set-points by e (+1, -1, -1, +1) along the
    platform z (hip by -e w / l_1, knee by the opposite angle: the lower link stays vertical,
    the wheel moves straight down); returns (loads before, loads after, sink before) [N, m]."""
    sim = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=0.1, tyre=tyre))
    sim.reset()
    m, d = sim.model, sim.data
    import mujoco

    mujoco.mj_step(m, d, nstep=1000)

    def loads() -> np.ndarray:
        acc = np.zeros(4)
        for _ in range(200):
            mujoco.mj_step(m, d)
            acc += sim.measure(0.0, 0.0, False).wheel_load
        return acc / 200

    f0 = loads()
    sink = VEHICLE.wheel_radius - d.xpos[sim.map.wheel_bodies][:, 2]
    w = np.array([1.0, -1.0, -1.0, 1.0])
    dalpha = -e * w / 0.2  # d z / d alpha = l_1 = 0.2 m at the nominal posture
    for i in range(4):
        d.act[m.actuator_actadr[sim.map.actuator[i, 0]]] += dalpha[i]
        d.act[m.actuator_actadr[sim.map.actuator[i, 1]]] -= dalpha[i]
    mujoco.mj_step(m, d, nstep=1000)
    return f0, loads(), sink


@pytest.mark.parametrize("k_tyre", [5000.0, 10000.0])
def test_tyre_sink_and_twist_stiffness_match_the_model(k_tyre):
    """A tyre of k N/m sinks load / k under the resting robot (MuJoCo's direct solref mapped
    by TyreSettings), and the twist loop's stiffness (diagonal load change per twist
    displacement, (w . df) / (4 e)) is the legs' servos in series with the tyres
    (twist_stiffness), within 10 %."""
    tyre = TyreSettings(stiffness=k_tyre)
    e = 5e-4
    f0, f1, sink = _twist_experiment(tyre, e)
    np.testing.assert_allclose(f0, WEIGHT / 4, rtol=1e-3)
    np.testing.assert_allclose(sink, f0 / k_tyre, rtol=0.01)
    w = np.array([1.0, -1.0, -1.0, 1.0])
    measured = (w @ (f1 - f0)) / (4 * e)
    k_series = 1.0 / (1.0 / (2000.0 / 0.2**2) + 1.0 / k_tyre)  # hip servo kp / l_1^2, tyre
    assert twist_stiffness(VEHICLE, tyre_stiffness=k_tyre) == pytest.approx(k_series, rel=1e-6)
    assert measured == pytest.approx(k_series, rel=0.10)


@pytest.mark.parametrize("onset", [0.0, 1e-4])
def test_stiff_tyre_sinks_load_over_k_with_or_without_the_impedance_ramp(onset):
    """The paper scenarios' 1e5 N/m tyre sinks load / k = 0.29 mm under the resting robot: the
    0.1 mm impedance ramp (TyreSettings.onset) changes the force law only below its width."""
    tyre = TyreSettings(stiffness=1.0e5, onset=onset)
    f0, _, sink = _twist_experiment(tyre, 5e-4)
    np.testing.assert_allclose(f0, WEIGHT / 4, rtol=1e-3)
    np.testing.assert_allclose(sink, f0 / 1.0e5, rtol=0.01)
    assert np.all(sink > 2 * tyre.onset)  # the resting wheels are past the ramp


def test_stable_twist_gain_follows_the_rule():
    # g = k_w n k_c T / sum f  ->  k_w = 0.5 * 117.72 / (4 * 5e4 * 0.1)
    assert stable_twist_gain(5e4, 117.72, 0.1) == pytest.approx(0.0029430)
    with pytest.raises(InvalidParameterError, match=r"\(0, 2\)"):
        stable_twist_gain(5e4, 117.72, 0.1, loop_gain=2.0)
    with pytest.raises(InvalidParameterError, match="stiffness"):
        stable_twist_gain(0.0, 117.72, 0.1)


def test_braked_hylos_with_tyres_holds_on_34deg_without_creep():
    """The tyre's friction rows keep the stiff reference: still < 0.2 mm/s of creep facing
    downhill on 34 deg. (Sideways, 34 deg is 1.1 deg below the rigid tip-over angle, and the
    compliant downhill tyres tip the robot over: tyres lower the tip-over angle.)"""
    q, pose, terrain = nominal_on_slope(VEHICLE, math.radians(34), 0.0)
    sim = hylos_simulation(terrain, SimConfig(duration=3.0, yaw=0.0, tyre=TyreSettings()))
    res = sim.run()
    sel = res.t >= 1.0
    drift = np.linalg.norm(res.position[sel][-1] - res.position[sel][0])
    assert drift / (res.t[sel][-1] - res.t[sel][0]) < 2e-4
    assert not res.tipped_over


def test_wheel_load_filter_is_the_mean_over_the_control_period():
    """The controller's wheel loads with "mean" are the average of the per-step contact
    sensors since the previous tick (recomputed here by stepping a twin simulation)."""
    import mujoco

    seen = []

    class Recorder:
        name = "recorder"

        def __init__(self) -> None:
            self.inner = make_controller("none", VEHICLE)

        def command(self, m):
            seen.append(m.wheel_load.copy())
            return self.inner.command(m)

    terrain = HeightfieldTerrain.from_terrain(PlaneTerrain(0.0), ((-1.0, 2.0), (-0.6, 0.6)), 0.04)
    cfg = SimConfig(duration=0.2, speed=0.3, settle_time=0.0, log_rate=10.0)
    MujocoSimulation(VEHICLE, hylos_mjcf(), terrain, cfg, Recorder()).run()
    twin = MujocoSimulation(VEHICLE, hylos_mjcf(), terrain, cfg, Recorder())
    twin.reset()
    seen_twin = list(seen)
    seen.clear()
    m, d = twin.model, twin.data
    twin._apply_command(twin.controller.command(twin.measure(0.0, 0.0, False)), False)
    acc = np.zeros(4)
    for _ in range(50):  # one control period, 0.1 s at 2 ms
        mujoco.mj_step(m, d)
        zp = d.xmat[twin.map.platform_body].reshape(3, 3)[:, 2]
        acc += -(d.sensordata[twin._force_idx].reshape(-1, 3) @ zp)
    # the run's second tick saw the mean of the first period (platform z read at the tick:
    # it tilts by < 1e-3 rad here, hence the tolerance)
    np.testing.assert_allclose(seen_twin[1], acc / 50, rtol=2e-3, atol=0.05)
    with pytest.raises(InvalidParameterError, match="mean, instant"):
        SensorConfig(wheel_load_filter="median")


def test_mj_step_nstep_is_bitwise_the_same_as_single_steps():
    """The loop steps ``mj_step(m, d, nstep=k)`` between events: MuJoCo's nstep must give the
    very same state as k single steps (checked here on the rolling robot, a command change
    between chunks, heightfield contacts)."""
    from hylos.terrain.heightfield import asymmetric_irregular

    sim = hylos_simulation(asymmetric_irregular(), SimConfig(duration=0.1, speed=0.3))
    m = sim.model
    sim.reset()
    a = sim.data
    b = mujoco.MjData(m)
    mujoco.mj_copyData(b, m, a)
    rng = np.random.default_rng(3)
    for k in (1, 7, 25, 50):
        ctrl = a.ctrl + 0.2 * rng.standard_normal(m.nu)
        a.ctrl[:] = ctrl
        b.ctrl[:] = ctrl
        mujoco.mj_step(m, a, nstep=k)
        for _ in range(k):
            mujoco.mj_step(m, b)
    assert a.time == b.time and a.time > 0.05
    for name in ("qpos", "qvel", "act", "qacc_warmstart", "sensordata", "xpos", "subtree_com"):
        np.testing.assert_array_equal(getattr(a, name), getattr(b, name), err_msg=name)


def _result_arrays(res) -> dict:
    import dataclasses

    return {
        f.name: getattr(res, f.name)
        for f in dataclasses.fields(res)
        if isinstance(getattr(res, f.name), np.ndarray)
    }


@pytest.mark.parametrize(
    ("load_filter", "control_rate", "log_rate"),
    [("mean", 10.0, 50.0), ("instant", 10.0, 50.0), ("mean", 7.0, 30.0)],
)
def test_optimised_loop_log_equals_the_reference_loop(load_filter, control_rate, log_rate):
    """The loop with rollout stretches between ticks (log samples from the recorded rows) and
    the contiguous sensor sums logs exactly what the old loop (one mj_step per call, wheel
    loads summed by fancy indexing) logs: same seed, irregular terrain, the engine's
    sub-optimal controller whose load balancing reads the (averaged) wheel loads, noisy
    inclinometer; also with log samples that do not fall on control ticks (7 Hz, 30 Hz)."""
    from hylos.terrain.heightfield import asymmetric_irregular

    cfg = SimConfig(
        duration=1.5,
        speed=0.3,
        seed=5,
        control_rate=control_rate,
        log_rate=log_rate,
        sensors=SensorConfig(inclinometer_noise=math.radians(0.3), wheel_load_filter=load_filter),
    )
    runs = []
    for reference in (True, False):
        controller = make_controller("suboptimal", VEHICLE, implementation="simple", k_twist=3.0)
        sim = hylos_simulation(asymmetric_irregular(), cfg, controller)
        sim._reference_loop = reference
        runs.append(sim.run())
    ref, new = runs
    n_samples = 750 // int(round(1 / (log_rate * 0.002))) + 1  # every n_log of 750 steps
    assert new.physics_steps == ref.physics_steps and len(new.t) == len(ref.t) == n_samples
    for name, arr in _result_arrays(ref).items():
        np.testing.assert_allclose(_result_arrays(new)[name], arr, rtol=0, atol=1e-9, err_msg=name)
    # the controller saw (and acted on) changing commands: the comparison is not vacuous
    assert np.ptp(ref.command[:, :, 0]) > 0 and np.ptp(ref.normal_force) > 1.0
    assert new.reason == ref.reason


def test_library_adapter_passes_wheel_loads_only_with_load_balancing():
    """The adapter hands the sensed loads to the controller when its twist gain is > 0 (the
    loads (40, 20, 20, 40) N give the diagonal imbalance 1/3 by hand); by default (stiff
    contacts, see make_controller) load balancing is off and the loads are not used."""
    from hylos.sim.mujoco import Measurement

    m = Measurement(
        t=0.0,
        roll=0.0,
        pitch=0.0,
        q=VEHICLE.q_nominal.copy(),
        speed=0.0,
        wheel_load=np.array([40.0, 20.0, 20.0, 40.0]),
    )
    balancing = make_controller("suboptimal", VEHICLE, twist_gain=0.03)
    balancing.command(m)
    assert float(balancing.last.load_imbalance) == pytest.approx(1 / 3)
    np.testing.assert_allclose(balancing.last.twist_rate, 0.01 * np.array([1, -1, -1, 1]))
    default = make_controller("suboptimal", VEHICLE)
    default.command(m)
    assert float(default.last.load_imbalance) == 0.0
    np.testing.assert_allclose(default.last.twist_rate, 0.0)


def test_repeated_runs_of_one_simulation_are_identical():
    """A second run() of the same simulation starts like the first: the inclinometer noise is
    drawn again from the seed and the controller's state (steering memory, set-points) is
    cleared; before, the noise stream went on and the second run differed."""
    cfg = SimConfig(
        duration=0.6, speed=0.2, sensors=SensorConfig(inclinometer_noise=math.radians(0.5))
    )
    for mode in ("suboptimal", "none"):
        sim = hylos_simulation(PlaneTerrain(math.radians(5)), cfg, mode)
        a, b = sim.run(), sim.run()
        np.testing.assert_array_equal(a.position, b.position)
        np.testing.assert_array_equal(a.roll_measured, b.roll_measured)
        np.testing.assert_array_equal(a.command, b.command)


def test_lean_online_margin_equals_the_library_criterion_while_tipping():
    """The plain-float safety margin against the library criterion along a rigid tip-over on
    a 40 deg side slope (negative margins included), every control tick."""
    q, pose, terrain = nominal_on_slope(VEHICLE, math.radians(40), math.pi / 2)
    cfg = SimConfig(
        duration=1.0, yaw=math.pi / 2, safety=SafetyLimits(stop_on_tipover=False, max_roll=3.0)
    )
    sim = hylos_simulation(terrain, cfg, "none")
    seen = []
    inner = sim.controller.command

    def command(m):
        d, mp = sim.data, sim.map
        pts, _ = sim._contact_points(d.xpos[mp.wheel_bodies], d.xmat[mp.wheel_bodies])
        f = sim.model.opt.gravity
        theta = tipover_angles(pts, d.subtree_com[mp.root_body], f, VEHICLE.support_cycle)
        seen.append((sim.true_margin(), sim._true_margin_floats(), float(stability_margin(theta))))
        return inner(m)

    sim.controller.command = command
    sim.run()
    got, floats, want = np.array(seen).T
    assert sim._margin_kernel is not None  # the compiled kernel is what ran (numba installed)
    np.testing.assert_allclose(got, want, rtol=0, atol=1e-12)
    np.testing.assert_allclose(floats, want, rtol=0, atol=1e-12)
    assert want.min() < 0.0  # the run did tip


def test_divergence_on_a_second_run_is_caught_with_its_time_span():
    """The divergence check reads MuJoCo's live warning counters; they stay valid across
    resets: a bad-acceleration warning injected in a second run raises, naming the chunk."""
    sim = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=0.6))
    sim.run()
    inner = sim.controller.command

    def command(m):
        if m.t > 0.25:
            sim.data.warning[mujoco.mjtWarning.mjWARN_BADQACC].number = 1
        return inner(m)

    sim.controller.command = command
    with pytest.raises(SimulationError, match=r"MuJoCo diverged between t = 0\.3"):
        sim.run()
    sim.controller.command = inner
    assert sim.run().sim_time == pytest.approx(0.6)  # reset clears the counters


def test_contact_settings_jacobian_reaches_the_model():
    sim = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=0.1))
    assert sim.model.opt.jacobian == mujoco.mjtJacobian.mjJAC_SPARSE
    with pytest.raises(InvalidParameterError, match="jacobian"):
        ContactSettings(jacobian="fast")


def test_log_sensors_copy_the_frames_and_com_of_their_instant():
    """The log reads the wheel and platform frames and the COM from sensordata rows: after
    steps they equal mjData's xpos, xmat (axes = its columns) and subtree_com bitwise."""
    from hylos.terrain.heightfield import asymmetric_irregular

    sim = hylos_simulation(asymmetric_irregular(), SimConfig(duration=0.2, speed=0.3))
    sim.reset()
    m, d, mp = sim.model, sim.data, sim.map
    sim._apply_command(make_controller("none", VEHICLE).command(sim.measure(0, 0.3, False)), False)
    mujoco.mj_step(m, d, nstep=37)
    s = d.sensordata
    for w, b in enumerate(mp.wheel_bodies):
        a = mp.wheel_pos_adr[w]
        np.testing.assert_array_equal(s[a : a + 3], d.xpos[b])
        a = mp.wheel_axes_adr[w]
        np.testing.assert_array_equal(s[a : a + 9].reshape(3, 3).T.ravel(), d.xmat[b])
    a = mp.platform_axes_adr
    np.testing.assert_array_equal(s[a : a + 9].reshape(3, 3).T.ravel(), d.xmat[mp.platform_body])
    np.testing.assert_array_equal(s[mp.com_adr : mp.com_adr + 3], d.subtree_com[mp.root_body])
    assert abs(d.xmat[mp.wheel_bodies]).min() < 0.99  # a real rotation, not the identity


def test_tipping_run_ends_at_the_same_sample_with_and_without_rollout_stretches():
    """A rigid tip-over on a 40 deg side slope, stopped by the roll limit at a log sample
    inside a control period: the stretched loop (mujoco.rollout between ticks, samples from
    its rows) ends at the same sample, with the same log and reason, as the step-by-step
    reference loop."""
    q, pose, terrain = nominal_on_slope(VEHICLE, math.radians(40), math.pi / 2)
    cfg = SimConfig(duration=3.0, yaw=math.pi / 2, safety=SafetyLimits(max_roll=math.radians(60)))
    runs = []
    for reference in (True, False):
        sim = hylos_simulation(terrain, cfg, "none")
        sim._reference_loop = reference
        runs.append(sim.run())
    ref, new = runs
    assert ref.tipped_over and new.tipped_over and new.reason == ref.reason
    assert "roll" in ref.reason
    t_tip = float(ref.reason.split("t = ")[1].split(" s")[0])
    assert round(t_tip / 0.1, 6) % 1 != 0  # between two ticks (the case this test is about)
    assert len(new.t) == len(ref.t)
    for name, arr in _result_arrays(ref).items():
        np.testing.assert_array_equal(_result_arrays(new)[name], arr, err_msg=name)


def test_a_capacity_warning_inside_a_stretch_replays_it_step_by_step():
    """When MuJoCo warns inside a rollout stretch (the rollout stops at any warning), the
    stretch is undone and stepped again one call at a time: the log equals the reference
    loop's. The undone stretch's counts are dropped (a real capacity warning recurs in the
    replay and is counted there; this injected one does not, so none is left)."""
    from hylos.terrain.heightfield import asymmetric_irregular

    cfg = SimConfig(duration=0.8, speed=0.3)
    ref_sim = hylos_simulation(asymmetric_irregular(), cfg, "suboptimal")
    ref_sim._reference_loop = True
    ref = ref_sim.run()
    sim = hylos_simulation(asymmetric_irregular(), cfg, "suboptimal")
    sim._prepare_rollout(50)
    roller = sim._roller
    calls = []

    class Flaky:
        def rollout(self, *args, **kwargs):
            roller.rollout(*args, **kwargs)
            calls.append(sim.data.time)
            if len(calls) == 3:  # the third stretch "warns"
                sim.data.warning[mujoco.mjtWarning.mjWARN_CONTACTFULL].number += 1

    sim._roller = Flaky()
    new = sim.run()
    assert len(calls) == 3  # stretches after the warning are stepped, not rolled out
    assert new.warnings == ref.warnings == ()
    for name, arr in _result_arrays(ref).items():
        np.testing.assert_array_equal(_result_arrays(new)[name], arr, err_msg=name)


def test_payload_mass_sits_at_its_offset_and_loads_the_wheels_as_the_statics_predict():
    # the payload is a point mass at payload_offset in the platform frame: MuJoCo's vehicle COM
    # must be the mass-weighted mean of the bare vehicle's COM and that point (a regression: the
    # mass used to sit at twice the offset), and the wheel loads at rest those of Eq. 13 with
    # the payload's weight as an extra applied force
    offset = np.array([0.05, 0.12, 0.05])
    mass = 3.0
    terrain = PlaneTerrain(0.0)
    bare = hylos_simulation(terrain, SimConfig(duration=0.5))
    loaded = hylos_simulation(
        terrain,
        SimConfig(duration=0.5, faults=FaultConfig(payload_mass=mass, payload_offset=offset)),
    )
    for sim in (bare, loaded):
        sim.reset()
    root = bare.map.root_body
    com_bare = bare.data.subtree_com[root].copy()
    M = float(np.sum(bare.model.body_mass[root:]))
    R = loaded.pose0.rotation
    point = loaded.pose0.position + R @ offset
    expected = (M * com_bare + mass * point) / (M + mass)
    np.testing.assert_allclose(loaded.data.subtree_com[root], expected, atol=1e-9)

    res = loaded.run()
    q, pose = VEHICLE.q_nominal, loaded.pose0
    weight_p = R.T @ np.array([0.0, 0.0, -mass * 9.81])  # platform coordinates
    ev = evaluate(
        VEHICLE,
        q,
        pose.position,
        pose.rotation,
        terrain,
        external_force=weight_p,
        external_moment=np.cross(offset, weight_p),
    )
    tail = res.normal_force[len(res.normal_force) // 2 :].mean(axis=0)
    assert tail.sum() == pytest.approx((VEHICLE.total_mass + mass) * 9.81, rel=0.01)
    # left wheels (FL, RL) carry more than the right ones, as the statics say
    left_share = (tail[0] + tail[2]) / tail.sum()
    left_pred = (ev.forces[0, 2] + ev.forces[2, 2]) / ev.forces[:, 2].sum()
    assert left_share == pytest.approx(left_pred, abs=0.02)


@pytest.mark.parametrize("stiffness", [1e-3, 100.0, 1.5e6, 1e7, 1e9])
def test_tyre_stiffness_outside_what_the_vehicle_and_step_honour_is_refused(stiffness):
    # too soft: the static sink exceeds 20 % of r_w (the body reaches the ground, 100 N/m sank
    # as far as 1e-3); too stiff for 2 ms: the tyre mode is not resolved (3e6 and up throw the
    # robot into the air, 1e9 to 40 m). Both used to run and report "held".
    with pytest.raises(InvalidParameterError, match="tyre stiffness"):
        hylos_simulation(PlaneTerrain(0.0), SimConfig(tyre=TyreSettings(stiffness=stiffness)))


def test_tyre_range_follows_the_time_step_and_its_ends_hold_the_robot():
    t = TyreSettings(stiffness=1e5)
    m_q = VEHICLE.total_mass / 4
    lo, hi2 = t.honoured_range(m_q, VEHICLE.params.r_w, 0.002)
    _, hi1 = t.honoured_range(m_q, VEHICLE.params.r_w, 0.001)
    assert lo == pytest.approx(m_q * 9.81 / (0.2 * VEHICLE.params.r_w))
    assert hi1 == pytest.approx(4 * hi2)  # omega dt bound: k_max ~ 1 / dt^2
    # the stiffest accepted tyre at 2 ms rests evenly on four wheels
    cfg = SimConfig(duration=1.5, tyre=TyreSettings(stiffness=0.999 * hi2))
    res = hylos_simulation(PlaneTerrain(0.0), cfg).run()
    tail = res.normal_force[-10:]
    np.testing.assert_allclose(tail, WEIGHT / 4, rtol=0.05)
    assert not res.ground_contact_lost


def test_vehicle_without_ground_contact_is_stopped_as_invalid():
    # started 50 m above the ground (as a vehicle thrown by unstable contacts): the run used
    # to complete "held" with every wheel load 0
    sim = hylos_simulation(PlaneTerrain(0.0), SimConfig(duration=3.0, settle_time=0.0))
    sim._lift = 50.0  # initial clearance of the wheels [m]
    res = sim.run()
    assert res.ground_contact_lost and not res.tipped_over
    assert "not valid" in res.reason and "in the air" in res.reason
    assert res.t[-1] < 1.0  # stopped after ground_contact_hold = 0.5 s, not at 3 s
    assert res.summary()["ground_contact_lost"] is True


def test_safety_and_fault_settings_are_range_checked():
    with pytest.raises(InvalidParameterError, match="min_wheels_on_ground"):
        SafetyLimits(min_wheels_on_ground=0)
    with pytest.raises(InvalidParameterError, match="ground_contact_hold"):
        SafetyLimits(ground_contact_hold=math.nan)
    with pytest.raises(InvalidParameterError, match="payload_offset"):
        FaultConfig(payload_mass=1.0, payload_offset=(0.0, 1e300, 0.0))
    with pytest.raises(InvalidParameterError, match="payload_mass"):
        FaultConfig(payload_mass=math.inf)
    with pytest.raises(InvalidParameterError, match="timestep"):
        ContactSettings(timestep=1.0)
    with pytest.raises(InvalidParameterError, match="leg_kp"):
        ActuatorSettings(leg_kp=-1.0)


def test_wheel_gaps_are_zero_at_rest_and_the_lift_when_raised():
    sim = hylos_simulation(PlaneTerrain(math.radians(10)), SimConfig(duration=0.1, yaw=0.7))
    sim.reset()
    np.testing.assert_allclose(sim.wheel_gaps(), 0.0, atol=1e-9)
    sim._lift = 0.03
    sim.reset()
    # raised along the platform z axis by 3 cm: the gap along the normal is 3 cm (plane normal
    # and platform z coincide for the placed nominal posture on a plane)
    np.testing.assert_allclose(sim.wheel_gaps(), 0.03, rtol=1e-6)


def test_cli_exits_3_and_marks_the_outputs_when_the_run_is_not_valid(tmp_path, monkeypatch, capsys):
    # a run the ground-contact monitor stops as not valid must not exit 0 "held": here the
    # wheels are asked to carry 200 % of the weight, which they never do
    import json

    import hylos.sim.ground_contact as gc
    from hylos.cli.main import main

    monkeypatch.setattr(gc, "MIN_SUPPORT", 2.0)
    scenario = tmp_path / "flat.toml"
    scenario.write_text(
        'name = "flat"\nduration = 2.0\n[terrain]\ntype = "plane"\n[motion]\nspeed = 0.1\n'
        '[sim]\nengine = "mujoco"\n[outputs]\nfigure = false\n'
    )
    out = tmp_path / "out"
    code = main(["simulate", str(scenario), "--out", str(out), "--no-progress"])
    err = capsys.readouterr().err.strip().splitlines()
    assert code == 3
    assert err[-1].startswith("hylos: error: flat: the run is not valid")
    summary = json.loads((out / "summary.json").read_text())
    assert summary["valid"] is False and summary["ground_contact_lost"] is True
    assert json.loads((out / "run.json").read_text())["status"] == "invalid"
