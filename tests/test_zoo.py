"""The vehicle zoo (examples/vehicles/): loading, statics on slopes, passive joints, rigid runs."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hylos.analysis import evaluate, nominal_on_slope
from hylos.errors import NoPostureJointsError, SingularConfigurationError
from hylos.kinetostatics.statics import GRAVITY
from hylos.model.registry import get_vehicle
from hylos.model.vehicle import PASSIVE, POSTURE, SLIDE, STEERING, WHEEL

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
FILES = ("rover6.urdf", "quad_steer.xml", "slider4.xml", "rocker6.xml", "skid4.urdf")

#: what each file says (read from the files by hand, not from the loader):
#: legs, posture/steering/passive/slide joint counts, mass [kg], platform, friction (value, source),
#: actuators in the file.
EXPECTED = {
    "rover6.urdf": (("FL", "FR", "ML", "MR", "RL", "RR"), 12, 4, 0, 6, 35.0, "base_link",
                    (0.8, "default"), False),
    "quad_steer.xml": (("FL", "FR", "RL", "RR"), 12, 4, 0, 0, 20.6, "platform",
                       (0.9, "model file"), True),
    "slider4.xml": (("FL", "FR", "RL", "RR"), 8, 0, 0, 8, 18.4, "chassis",
                    (0.7, "sidecar"), False),
    "rocker6.xml": (("FL", "ML", "RL", "FR", "MR", "RR"), 0, 4, 4, 0, 24.6, "body",
                    (0.7, "model file"), False),
    "skid4.urdf": (("FL", "FR", "RL", "RR"), 0, 0, 0, 0, 12.4, "base_link",
                   (0.8, "default"), False),
}  # fmt: skip


@pytest.fixture(scope="module", params=FILES)
def zoo_vehicle(request):
    return request.param, get_vehicle(ZOO / request.param)


def test_every_zoo_file_has_a_scenario_and_an_index_entry() -> None:
    index = (ZOO / "README.md").read_text()
    for name in FILES:
        assert (ZOO / name).is_file() and name in index
        assert (ZOO / (Path(name).stem + ".toml")).is_file()


def test_loader_finds_legs_roles_and_sources(zoo_vehicle) -> None:
    name, v = zoo_vehicle
    legs, n_posture, n_steer, n_passive, n_slide, mass, platform, friction, acts = EXPECTED[name]
    assert v.leg_names == legs
    assert int(np.sum(v.joint_roles == POSTURE)) == n_posture
    assert int(np.sum(v.joint_roles == STEERING)) == n_steer
    assert len(v.passive_groups) == n_passive
    assert int(np.sum(v.joint_types == SLIDE)) == n_slide
    assert np.all(np.sum(v.joint_roles == WHEEL, axis=1) == 1)
    assert v.total_mass == pytest.approx(mass)
    assert v.platform_body_name == platform
    assert v.friction == pytest.approx(friction[0]) and v.friction_source == friction[1]
    assert v.has_actuators is acts
    units = v.joint_units
    assert np.all((units == "m") == (v.joint_types == SLIDE))


def _world_forces(ev) -> np.ndarray:
    """Contact forces in world coordinates (frame rows t, l, n) [N], (..., n, 3)."""
    return np.einsum("...nij,...ni->...nj", ev.contact.frame_world, ev.forces)


@pytest.mark.parametrize("slope_deg", [0.0, 10.0, 20.0])
@pytest.mark.parametrize("heading_deg", [0.0, 45.0, 90.0, 150.0])
def test_analyze_balances_the_weight(zoo_vehicle, slope_deg, heading_deg) -> None:
    _, v = zoo_vehicle
    q, pose, terrain = nominal_on_slope(v, math.radians(slope_deg), math.radians(heading_deg))
    ev = evaluate(v, q, pose.position, pose.rotation, terrain)
    weight = ev.mass * GRAVITY
    forces = _world_forces(ev)
    # force balance in world: the ground carries the weight, nothing else
    assert np.allclose(forces.sum(axis=0), [0.0, 0.0, weight], atol=1e-6 * weight)
    # moment balance about the centre of mass
    arms = ev.contact.point_world - ev.com_world
    moment = np.cross(arms, forces).sum(axis=0)
    assert np.allclose(moment, 0.0, atol=1e-6 * weight)
    assert np.all(np.isfinite(ev.torques))


def _contact_point_velocity_fd(v, q, pose, ev, group, eps=1e-6) -> np.ndarray:
    """d(contact material point)/dq of one (possibly shared) joint, contact frames, by finite
    differences of the chain (platform held); (n, 3)."""
    R = pose.rotation
    c_plat = (ev.contact.point_world - pose.position) @ R  # platform coordinates
    geo = v.chain(q)
    material = np.einsum("nji,nj->ni", geo.wheel_rotation, c_plat - geo.wheel_center)
    moved = []
    for sign in (1.0, -1.0):
        qq = q.copy()
        for leg, slot in group:
            qq[leg, slot] += sign * eps
        g = v.chain(qq)
        moved.append(g.wheel_center + np.einsum("nij,nj->ni", g.wheel_rotation, material))
    dp_world = ((moved[0] - moved[1]) / (2 * eps)) @ R.T
    return np.einsum("nij,nj->ni", ev.contact.frame_world, dp_world)


def _com_velocity_fd(v, q, group, eps=1e-6) -> np.ndarray:
    out = []
    for sign in (1.0, -1.0):
        qq = q.copy()
        for leg, slot in group:
            qq[leg, slot] += sign * eps
        out.append(v.chain(qq).com)
    return (out[0] - out[1]) / (2 * eps)


@pytest.mark.parametrize("slope_deg,heading_deg", [(0, 0), (12, 30), (20, 90), (15, 200)])
def test_passive_joints_have_zero_torque_by_virtual_work(slope_deg, heading_deg) -> None:
    """rocker6: the work of the contact forces and gravity over a virtual motion of each passive
    joint (finite differences of the chain, not the Jacobians) is zero, and the forces are the
    minimum-norm ones under those constraints (an independent least-squares solve)."""
    v = get_vehicle(ZOO / "rocker6.xml")
    q, pose, terrain = nominal_on_slope(v, math.radians(slope_deg), math.radians(heading_deg))
    ev = evaluate(v, q, pose.position, pose.rotation, terrain)
    n = v.n_legs
    g_world = np.array([0.0, 0.0, -GRAVITY])
    rows, rhs = [], []
    for group in v.passive_groups:
        dp = _contact_point_velocity_fd(v, q, pose, ev, group)  # (n, 3)
        work_contact = float(np.sum(dp * ev.forces))
        q_gravity = float(ev.mass * g_world @ (pose.rotation @ _com_velocity_fd(v, q, group)))
        assert abs(work_contact + q_gravity) < 1e-6 * ev.mass * GRAVITY  # tau_passive = 0
        for leg, slot in group:  # the reported torque, in every slot of the shared joint
            assert abs(ev.torques[leg, slot]) < 1e-8 * ev.mass * GRAVITY
        rows.append(dp.reshape(3 * n))
        rhs.append(-q_gravity)
    # independent solve: min |f| subject to the world force/moment balance and the FD rows
    F = ev.contact.frame_world  # (n, 3, 3), rows t, l, n
    arms = ev.contact.point_world - ev.com_world
    balance = np.zeros((6, 3 * n))
    for i in range(n):
        balance[:3, 3 * i : 3 * i + 3] = F[i].T
        balance[3:, 3 * i : 3 * i + 3] = np.cross(arms[i], F[i]).T  # moment of F_i^t f_i
    A = np.vstack([balance, np.array(rows)])
    b = np.concatenate([[0.0, 0.0, ev.mass * GRAVITY, 0.0, 0.0, 0.0], rhs])
    f_indep = np.linalg.lstsq(A, b, rcond=1e-9)[0]
    assert np.allclose(f_indep.reshape(n, 3), ev.forces, atol=1e-4 * ev.mass * GRAVITY)


def test_passive_statics_differ_from_the_unconstrained_ones() -> None:
    """Without the zero-torque rows the bogie's two wheels would not share its load by its
    geometry: the constraint changes the answer (so the test above can fail)."""
    from hylos.kinetostatics.statics import solve_contact_forces
    from hylos.kinetostatics.velocity import stack_locomotion

    v = get_vehicle(ZOO / "rocker6.xml")
    q, pose, terrain = nominal_on_slope(v, math.radians(15), math.radians(30))
    ev = evaluate(v, q, pose.position, pose.rotation, terrain)
    free = solve_contact_forces(stack_locomotion(ev.L), _wrench(v, pose, ev))
    assert np.max(np.abs(free.forces - ev.forces)) > 1.0  # [N]


def _wrench(v, pose, ev) -> np.ndarray:
    from hylos.kinetostatics.statics import applied_wrench

    return applied_wrench(pose.rotation, v.chain(v.q_nominal).com, ev.mass)


def test_a_passive_mechanism_out_of_equilibrium_is_refused(tmp_path: Path) -> None:
    """Move rocker6's body mass off the rocker axle: the body would swing, no static forces."""
    text = (
        (ZOO / "rocker6.xml")
        .read_text()
        .replace('<inertial pos="0 0 0" mass="15"', '<inertial pos="0.1 0 0" mass="15"')
    )
    (tmp_path / "offset.xml").write_text(text)
    side = (ZOO / "rocker6.hylos.toml").read_text()
    (tmp_path / "offset.hylos.toml").write_text(side)
    v = get_vehicle(tmp_path / "offset.xml")
    q, pose, terrain = nominal_on_slope(v, math.radians(10), 0.0)
    with pytest.raises(SingularConfigurationError, match="not in static equilibrium"):
        evaluate(v, q, pose.position, pose.rotation, terrain)


@pytest.mark.parametrize("name", ["rocker6.xml", "skid4.urdf"])
def test_no_posture_joints_refuse_optimisation(name) -> None:
    from hylos.posture.optimal import optimal_posture
    from hylos.terrain.plane import PlaneTerrain

    v = get_vehicle(ZOO / name)
    assert not v.has_posture_joints
    with pytest.raises(NoPostureJointsError, match="no posture joints"):
        optimal_posture(v, PlaneTerrain(math.radians(10)))


def test_skid_steer_nominal_slope_map() -> None:
    from hylos.posture.slope_map import slope_map

    v = get_vehicle(ZOO / "skid4.urdf")
    res = slope_map(
        v,
        postures=("nominal",),
        resolution=math.radians(10),
        heading_resolution=math.radians(90),
        max_slope=math.radians(40),
    )
    assert res is not None
    with pytest.raises(NoPostureJointsError, match="--postures nominal"):
        slope_map(v, resolution=math.radians(10), heading_resolution=math.radians(90))


def test_skid_steer_slope_map_study_maps_the_nominal_posture_by_default(tmp_path) -> None:
    """A slope-map campaign on a vehicle with no posture joints maps its nominal posture when
    slope_map.postures is not given (as `hylos slope-map` does since 5d2e09d); asked for
    explicitly, the other postures are still refused."""
    from hylos.campaign import campaign_from_dict, run_campaign
    from hylos.campaign.results import read_csv

    opts = {
        "vehicle.name": str(ZOO / "skid4.urdf"),
        "slope_map.resolution_deg": 10.0,
        "slope_map.heading_resolution_deg": 90.0,
        "slope_map.max_slope_deg": 40.0,
    }
    outcome = run_campaign(
        campaign_from_dict({"study": "slope-map", "set": opts}), tmp_path / "d", workers=1
    )
    assert outcome.all_ok
    (row,) = read_csv(tmp_path / "d" / "results.csv")
    assert 0 < float(row["nominal.stability_worst_deg"]) <= 40.0
    assert not any(k.startswith(("suboptimal.", "optimal.")) for k in row)
    asked = {**opts, "slope_map.postures": ["nominal", "optimal"]}
    outcome = run_campaign(
        campaign_from_dict({"study": "slope-map", "set": asked}), tmp_path / "a", workers=1
    )
    assert not outcome.all_ok
    (row,) = read_csv(tmp_path / "a" / "results.csv")
    assert row["status"] == "failed" and "no posture joints" in row["error"]


@pytest.mark.parametrize("name", FILES)
def test_rigid_kinematic_run(name) -> None:
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = load_scenario(ZOO / (Path(name).stem + ".toml"))
    log = run_kinematic(sc.with_overrides(controller="none", duration=1.0))
    t = log.channels["time"]
    assert t[-1] == pytest.approx(1.0)
    assert np.all(np.isfinite(log.channels["position"]))
    assert np.all(log.channels["margin"] > 0)
    moved = log.channels["position"][-1] - log.channels["position"][0]
    assert 0.05 < float(np.hypot(moved[0], moved[1])) < 0.15  # 0.1 m/s for 1 s


def test_log_columns_name_the_file_joints_only() -> None:
    """Legs with fewer joints than the widest are padded with inert slots internally; the log's
    joint columns are the file's joints, nothing else (skid4: one wheel joint per leg)."""
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = load_scenario(ZOO / "skid4.toml")
    vehicle = get_vehicle(ZOO / "skid4.urdf")
    assert vehicle.n_joints == 3  # padded: the per-leg solve needs 3 slots
    cols = run_kinematic(sc.with_overrides(controller="none", duration=0.2)).columns()
    joints = sorted(c.removeprefix("q_") for c in cols if c.startswith("q_"))
    wheels = [f"{c}_{s}_wheel_joint" for c in ("front", "rear") for s in ("left", "right")]
    assert joints == sorted(wheels)
    for channel in ("qdot", "joint_limited"):
        assert sorted(c for c in cols if c.startswith(channel + "_")) == [
            f"{channel}_{j}" for j in joints
        ]


def test_quad_steer_rigid_run_drives_forward() -> None:
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = load_scenario(ZOO / "quad_steer.toml")
    log = run_kinematic(sc.with_overrides(controller="none", duration=1.0))
    moved = log.channels["position"][-1] - log.channels["position"][0]
    assert 0.05 < float(np.hypot(moved[0], moved[1])) < 0.15
    assert np.all(np.abs(log.channels["steering_cmd"]) < 0.5)


def _rigid_run_of_a_variant(tmp_path: Path, edit) -> dict:
    """quad_steer edited by ``edit`` (a text replacement), rigid, 1 s on the kinematic engine."""
    from hylos.sim.scenario import load_scenario, run_kinematic

    xml = (ZOO / "quad_steer.xml").read_text()
    changed = edit(xml)
    assert changed != xml  # the edit applied
    (tmp_path / "variant.xml").write_text(changed)
    toml = (ZOO / "quad_steer.toml").read_text().replace('"quad_steer.xml"', '"variant.xml"')
    (tmp_path / "variant.toml").write_text(toml)
    sc = load_scenario(tmp_path / "variant.toml")
    return run_kinematic(sc.with_overrides(controller="none", duration=1.0)).channels


@pytest.mark.parametrize(
    "edit",
    [
        # wider abduction offset, a steering axis tilted less (0.3 rad instead of 0.6)
        lambda x: (
            x.replace('pos="0 0.06 0"', 'pos="0 0.09 0"')
            .replace('pos="0 -0.06 0"', 'pos="0 -0.09 0"')
            .replace('euler="0 0.6 0"', 'euler="0 0.3 0"')
        ),
        # abduction about a tilted axis (a hip that also turns the leg in yaw)
        lambda x: x.replace('axis="1 0 0"', 'axis="1 0 0.3"'),
    ],
    ids=["wide-abduction", "tilted-abduction"],
)
def test_redundant_steered_legs_drive_straight_when_rigid(tmp_path: Path, edit) -> None:
    # the minimum-norm posture rates of an under-determined leg (abduction + flexion + knee +
    # wheel, three rows in Eq. 21) used to enter v' of Eq. (19) and turn the steering to +-1 rad
    ch = _rigid_run_of_a_variant(tmp_path, edit)
    moved = ch["position"][-1] - ch["position"][0]
    assert 0.05 < float(np.hypot(moved[0], moved[1])) < 0.15
    assert np.all(np.abs(ch["steering_cmd"]) < 0.05)
    assert np.all(ch["margin"] > 0)


def test_controlled_rover_is_not_worse_than_rigid_on_a_side_slope_kinematic() -> None:
    """rover6 (hip hinge + lift slide legs, steered end wheels) across its 12 deg side slope."""
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = load_scenario(ZOO / "rover6.toml")
    assert abs(math.degrees(sc.heading) - 90.0) < 1e-9 and sc.controller == "suboptimal"
    rigid = run_kinematic(sc.with_overrides(controller="none", duration=4.0)).channels
    ctrl = run_kinematic(sc.with_overrides(duration=4.0)).channels
    assert np.min(ctrl["margin"]) >= np.min(rigid["margin"]) - 0.01


def test_controlled_rover_acts_on_its_side_slope() -> None:
    """The controlled rover6 levels its body: the target is used on most ticks and the final
    roll is well below the slope's 12 deg, never worse than rigid (m_s min, rho max). The
    guard used to refuse every tick: the legs (hip about x + lift slide) cannot move a wheel
    fore-aft, and the inverse demanded wheelbases only the contact geometry sets."""
    from hylos.sim.scenario import load_scenario, run_kinematic

    sc = load_scenario(ZOO / "rover6.toml").with_overrides(duration=4.0)
    log = run_kinematic(sc)
    rigid = run_kinematic(sc.with_overrides(controller="none")).channels
    ticks = int(round(4.0 * 10)) + 1
    assert log.meta["guarded_ticks"] < ticks // 2
    assert abs(math.degrees(log.channels["roll"][-1])) < 6.0
    assert np.min(log.channels["margin"]) >= np.min(rigid["margin"]) - 1e-6
    assert np.max(log.channels["rho"]) <= np.max(rigid["rho"]) + 1e-6


def test_controlled_quad_steer_is_not_worse_than_rigid_on_a_side_slope() -> None:
    from hylos.sim.scenario import load_scenario, run_kinematic

    # abduction + flexion + knee + a tilted, offset steering axis + wheel; it used to fall to
    # m_s 0.05-0.09 rad at ~1.3 s (rigid 0.30): the steering, turned by the levelling's lateral
    # contact motion, moved the wheels itself and lifted one (inverse_velocity's
    # steering_compensation now takes that motion out with the posture joints)
    sc = load_scenario(ZOO / "quad_steer.toml")
    assert sc.controller == "suboptimal" and abs(math.degrees(sc.heading) - 90.0) < 1e-9
    rigid = run_kinematic(sc.with_overrides(controller="none", duration=3.0)).channels
    ctrl = run_kinematic(sc.with_overrides(duration=3.0)).channels
    assert np.min(ctrl["margin"]) >= np.min(rigid["margin"]) - 0.01
    assert ctrl["margin"][-1] > rigid["margin"][-1]  # it levels: the level body's margin
    assert np.all(ctrl["in_contact"])  # no wheel lifted


def test_units_of_slides_in_limit_messages() -> None:
    from hylos.errors import UnreachablePostureError

    v = get_vehicle(ZOO / "slider4.xml")
    q = v.q_nominal.copy()
    q[0, 1] = 0.2  # the lift slide, limit 0.06 m
    with pytest.raises(UnreachablePostureError, match=r"0\.2000 m .*\[-0\.0600, 0\.0600\] m"):
        v.check_limits(q)
    assert v.format_joint_value(0, 1, 0.08) == "0.080 m"
    assert v.format_joint_value(0, 2, math.radians(10)) == "10.00 deg"


def test_roles_include_passive() -> None:
    v = get_vehicle(ZOO / "rocker6.xml")
    assert v.joint_roles[0, 0] == PASSIVE
    assert ((0, 0), (1, 0), (2, 0)) in v.shared_slots


def test_mobility_counts_a_shared_rocker_once() -> None:
    from hylos.model.mobility import kutzbach_gruebler, mobility_index

    v = get_vehicle(ZOO / "rocker6.xml")
    # by hand: joints = 2 rockers + 2 bogies + 4 steering + 6 wheels = 14, contacts = 6
    m = mobility_index(v)
    assert (m.b, m.j, m.sum_f) == (1 + 14 + 1, 14 + 6, 14 + 3 * 6)
    assert m.m == kutzbach_gruebler(32, 20, 16)


def test_slide_nominal_out_of_range_says_metres(tmp_path: Path) -> None:
    from hylos.errors import ModelFileError

    text = (ZOO / "slider4.xml").read_text()
    (tmp_path / "s.xml").write_text(text)
    side = (
        (ZOO / "slider4.hylos.toml")
        .read_text()
        .replace(
            'joints = ["sl_a_x", "sl_a_z", "spin_a"]',
            'joints = ["sl_a_x", "sl_a_z", "spin_a"]\nnominal = [0.0, 0.1, 0.0]',
        )
    )
    (tmp_path / "s.hylos.toml").write_text(side)
    with pytest.raises(ModelFileError, match=r"0\.1 m of joint 'sl_a_z'.*\[-0\.06, 0\.06\] m"):
        get_vehicle(tmp_path / "s.xml")


@pytest.mark.parametrize(
    "name,source", [("rover6.urdf", "0.8 (default)"), ("slider4.xml", "0.7 (sidecar)")]
)
def test_analyze_states_the_friction_source(name, source, capsys) -> None:
    from hylos.cli.main import main

    assert main(["analyze", "--robot", str(ZOO / name), "--slope", "10", "--heading", "90"]) == 0
    assert f"(friction {source}," in capsys.readouterr().out


@pytest.mark.parametrize("command", ["analyze", "optimize"])
def test_json_joints_are_the_file_joints(command, capsys) -> None:
    """rover6's middle legs have no steering joint (padded with an inert slot internally): the
    JSON's joints per leg are the file's joints with their units, no padding."""
    from hylos.cli.main import main

    args = [command, "--robot", str(ZOO / "rover6.urdf"), "--slope", "10", "--heading", "90"]
    assert main(args + ["--json"]) == 0
    joints = json.loads(capsys.readouterr().out)["joints"]
    vehicle = get_vehicle(ZOO / "rover6.urdf")
    for i, leg in enumerate(vehicle.leg_names):
        real = [n for n, r in zip(vehicle.joint_names[i], vehicle.joint_roles[i]) if r != "inert"]
        assert [k.rsplit("_", 1)[0] for k in joints[leg]] == real
    assert len(joints["ML"]) == 3 and len(joints["FL"]) == 4  # hip, lift, (steer,) wheel


@pytest.mark.parametrize(
    "command",
    [
        ["optimize", "--slope", "10", "--heading", "0"],
        ["slope-map", "--out", "OUT", "--resolution", "10", "--postures", "nominal,optimal"],
    ],
)
def test_cli_refuses_posture_tasks_without_posture_joints(command, tmp_path, capsys) -> None:
    from hylos.cli.main import main

    argv = [c.replace("OUT", str(tmp_path / "map")) for c in command]
    assert main(argv[:1] + ["--robot", str(ZOO / "skid4.urdf")] + argv[1:]) == 2
    err = capsys.readouterr().err.strip().splitlines()
    assert len(err) == 1 and err[0].startswith("hylos: error:") and "no posture joints" in err[0]


def test_cli_slope_map_of_a_vehicle_without_posture_joints_maps_the_nominal(tmp_path, capsys):
    """By default slope-map maps every posture the vehicle has: a skid-steer's nominal only,
    and says so (asking for the optimal posture explicitly is refused, above)."""
    from hylos.cli.main import main

    out = tmp_path / "map"
    argv = ["slope-map", "--robot", str(ZOO / "skid4.urdf"), "--out", str(out)]
    argv += ["--resolution", "10", "--heading-resolution", "90", "--max-slope", "40"]
    assert main(argv + ["--no-progress"]) == 0
    err = capsys.readouterr().err
    assert "no posture joints: mapping its nominal posture only" in err
    data = json.loads((out / "slope_map.json").read_text())
    assert list(data["limits_deg"]) == ["nominal"] and data["postures_pending"] == []
