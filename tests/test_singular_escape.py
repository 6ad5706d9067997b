"""Legs singular where they stand (a straight knee) under posture control
(hylos.control.singular_escape). Before, Eq. (22)'s pseudo-inverse gave the leg-length direction
no motion at all: a vehicle whose legs hang straight at its nominal posture stayed rigid under
``--controller suboptimal`` (never worse, but the body never levelled; the run said it never
settled)."""

from __future__ import annotations

import json
import math
from pathlib import Path

import numpy as np
import pytest

from hylos.control import FixedTarget, PostureController, SensorReading
from hylos.control.guard import GuardedTarget
from hylos.control.inverse_velocity import center_columns, platform_contacts
from hylos.control.singular_escape import (
    ESCAPE_RATIO_HIGH,
    escape_weight,
    full_leg_rank,
    singular_directions,
)
from hylos.model.registry import get_vehicle
from hylos.model.vehicle import POSTURE
from hylos.posture.newton import leg_centre_singular_values
from hylos.posture.vector import Z_G, posture_from_contacts
from vehicle_files import straight_leg_urdf, three_joint_mjcf

ZOO = sorted(
    str(p)
    for p in Path("examples/vehicles").iterdir()
    if p.suffix in (".xml", ".urdf") and p.stem != "skid4"  # skid4: no posture joints
)


@pytest.fixture(scope="module")
def straight4(tmp_path_factory):
    path = tmp_path_factory.mktemp("escape") / "straight4.urdf"
    path.write_text(straight_leg_urdf())
    return get_vehicle(str(path))


@pytest.fixture(scope="module")
def threejoint(tmp_path_factory):
    path = tmp_path_factory.mktemp("escape") / "threejoint_straight.xml"
    path.write_text(three_joint_mjcf(0.0, 0.0))
    return get_vehicle(str(path))


def _reading(v, roll: float = 0.0, q=None) -> SensorReading:
    q = np.array(v.q_nominal if q is None else q, dtype=float)
    return SensorReading(np.asarray(0.0), np.asarray(roll), q)


def _random_q(v, rng, size=()):
    """Random configurations within the limits (a joint shared by several legs, e.g. a rocker,
    one value in each of its slots)."""
    lo = np.where(np.isfinite(v.q_lower), v.q_lower, -1.0)
    hi = np.where(np.isfinite(v.q_upper), v.q_upper, 1.0)
    q = lo + (hi - lo) * rng.random(size + v.q_nominal.shape)
    for group in v.shared_slots:
        for leg, slot in group[1:]:
            q[..., leg, slot] = q[(..., *group[0])]
    return q


@pytest.mark.parametrize("name", ["hylos", "quadruped", "straight4", *ZOO])
def test_singular_values_are_those_of_the_padded_columns(name, request):
    """leg_centre_singular_values (one SVD over each leg's posture joints, batched) gives the
    numbers of the SVD of the zero-padded columns (what newton_start and the guard's
    far_from_singular used before), and v_i is a unit posture-joint direction with
    |J_i v_i| = sigma_r (the singular vector of sigma_r)."""
    v = request.getfixturevalue(name) if name == "straight4" else get_vehicle(name)
    rng = np.random.default_rng(3)
    q = _random_q(v, rng, (5,))
    posture = v.role_mask(POSTURE)
    cols = np.where(posture[..., None], center_columns(v.chain(q)), 0.0)
    padded = np.linalg.svd(cols, compute_uv=False)
    rank = full_leg_rank(v)
    sig, _, sig1, d = leg_centre_singular_values(v, None, rank, chain=v.chain(q), directions=True)
    idx = np.maximum(rank - 1, 0)
    expected = np.where(rank > 0, padded[..., np.arange(v.n_legs), idx], np.inf)
    np.testing.assert_allclose(sig, expected, rtol=1e-12, atol=1e-14)
    np.testing.assert_allclose(sig1, padded[..., 0], rtol=1e-12, atol=1e-14)
    on = rank > 0
    np.testing.assert_allclose(np.linalg.norm(d, axis=-1)[..., on], 1.0, rtol=1e-12)
    assert np.all(d[..., ~posture] == 0.0)
    moved = np.linalg.norm(np.einsum("...nkc,...nk->...nc", cols, d), axis=-1)
    np.testing.assert_allclose(moved[..., on], sig[..., on], rtol=1e-9, atol=1e-14)
    for b in range(q.shape[0]):  # the batch equals one configuration at a time
        one, r1 = leg_centre_singular_values(v, q[b], rank)
        np.testing.assert_allclose(one, sig[b], rtol=1e-12, atol=1e-14)
        assert np.array_equal(r1, rank)


def test_straight_legs_are_singular_and_the_zoo_legs_are_not(straight4, threejoint):
    for v in (straight4, threejoint):
        rho, d = singular_directions(v, v.chain(v.q_nominal))
        np.testing.assert_allclose(rho, 0.0, atol=1e-9)
        np.testing.assert_allclose(escape_weight(rho), 1.0)
        # the bending direction: knee and hip together, no first-order wheel-centre motion
        cols = center_columns(v.chain(v.q_nominal))
        np.testing.assert_allclose(np.einsum("nkc,nk->nc", cols, d), 0.0, atol=1e-12)
        assert np.all(np.abs(d[:, 2]) > 0.5)
    lowest = {}
    for name in ("hylos", "quadruped", *ZOO):
        v = get_vehicle(name)
        rho, _ = singular_directions(v, v.chain(v.q_nominal))
        lowest[name] = float(np.min(rho))
        assert np.all(rho > ESCAPE_RATIO_HIGH), (name, rho)  # Eq. (22) alone, as before
    assert min(lowest.values()) > 0.14, lowest  # rover6 0.15, quad_steer 0.22, hylos 0.38


def test_the_feedback_laws_and_the_rolling_without_slip(straight4):
    """singular_leg_rates: Eq. (22) untouched where no leg is near singular; along v_i alone
    on a singular leg (its other directions keep Eq. 22's rates); every posture joint on
    gain (q* - q) where a leg and its target are straight and q is at q*'s side; the contact's
    rolling velocity (row t of J*) unchanged throughout (the wheel rate absorbs it)."""
    from hylos.control.singular_escape import singular_leg_rates
    from hylos.model.vehicle import WHEEL

    v = straight4
    rng = np.random.default_rng(5)
    posture, wheel = v.role_mask(POSTURE), v.role_mask(WHEEL)
    slide = np.zeros(posture.shape, dtype=bool)
    q = np.array(v.q_nominal, dtype=float)
    q_star = q + np.where(posture, 0.05 * rng.standard_normal(q.shape), 0.0)
    qdot = rng.standard_normal(q.shape)
    J = rng.standard_normal((v.n_legs, 3, v.n_joints))
    d = np.where(posture, rng.standard_normal(q.shape), 0.0)
    d /= np.linalg.norm(d, axis=-1, keepdims=True)
    far, none = np.full(v.n_legs, 0.5), np.full(v.n_legs, 0.5)
    out, w, W = singular_leg_rates(qdot, q, q_star, far, d, none, posture, slide, wheel, J, 2.0)
    assert out is qdot and np.all(w == 0.0) and W == 0.0
    rho = np.array([0.0, 0.5, 0.5, 0.5])  # leg 0 singular, its target bent
    out, w, W = singular_leg_rates(qdot, q, q_star, rho, d, none, posture, slide, wheel, J, 2.0)
    assert w[0] == 1.0 and W == 0.0
    np.testing.assert_allclose(np.sum(d[0] * out[0]), 2.0 * np.sum(d[0] * (q_star[0] - q[0])))
    ortho = np.where(posture[0], out[0] - qdot[0], 0.0)  # the change lies along v_0 alone
    np.testing.assert_allclose(ortho - np.sum(ortho * d[0]) * d[0], 0.0, atol=1e-12)
    np.testing.assert_allclose(out[1:], qdot[1:])
    np.testing.assert_allclose(np.sum(J[..., 0, :] * out, -1), np.sum(J[..., 0, :] * qdot, -1))
    straight = np.zeros(v.n_legs)  # every leg and its target straight, q* 0.05 rad away
    out, w, W = singular_leg_rates(
        qdot, q, q_star, straight, d, straight, posture, slide, wheel, J, 2.0
    )
    far_by = np.max(np.abs(q_star - q)[posture]) / 0.2
    assert W == pytest.approx(1.0 - far_by)
    expect = (1.0 - W) * (
        qdot + (2.0 * np.sum(d * (q_star - q), -1) - np.sum(d * qdot, -1))[:, None] * d
    ) + W * 2.0 * (q_star - q)
    np.testing.assert_allclose(out[posture], expect[posture], rtol=1e-12, atol=1e-12)
    np.testing.assert_allclose(np.sum(J[..., 0, :] * out, -1), np.sum(J[..., 0, :] * qdot, -1))


@pytest.mark.parametrize("which", ["straight4", "threejoint"])
def test_a_straight_knee_bends_toward_a_lower_target(which, request):
    """A level target 5 cm lower than the straight legs, on flat ground: the first tick bends
    every knee (Eq. 22 alone: every knee rate zero)."""
    v = request.getfixturevalue(which)
    chain = v.chain(v.q_nominal)
    up = np.tile([0.0, 0.0, 1.0], (v.n_legs, 1))
    p = posture_from_contacts(0.0, 0.0, platform_contacts(chain, v.wheel_radius, up))
    p[Z_G] += 0.05
    v_t = np.array([0.1, 0.0, 0.0])
    ctl = PostureController(v, target=FixedTarget(p))
    cmd = ctl.step(_reading(v), v_t)
    knee = np.abs(cmd.qdot[:, 2])
    assert np.all(knee > 0.05), cmd.qdot
    assert np.all(np.isfinite(cmd.qdot))
    assert ctl.escape_ticks == 1
    # the same controller on Eq. (22) alone (no guard, hence no target configuration)
    plain = PostureController(v, target=FixedTarget(p), guard=False)
    cmd0 = plain.step(_reading(v), v_t)
    assert plain.escape_ticks == 0
    np.testing.assert_allclose(cmd0.qdot[:, 2], 0.0, atol=1e-6)
    # the rigid posture (no control) still has no posture-joint motion
    rigid = PostureController(v, mode="none").step(_reading(v), v_t)
    posture = v.role_mask(POSTURE)
    np.testing.assert_allclose(np.where(posture, rigid.qdot, 0.0), 0.0, atol=1e-12)


def test_the_compiled_and_the_reference_tick_escape_alike(straight4):
    """The same straight-knee tick on the compiled measurement / inverse velocity
    (hylos.control.jit_tree, fast=True) and on the reference functions (fast=False): both
    apply the escape, with the same command to 1e-9; a batch equals its runs."""
    v = straight4
    rng = np.random.default_rng(11)
    qs = [np.array(v.q_nominal, dtype=float)]
    qs.append(
        v.q_nominal
        + np.where(v.role_mask(POSTURE), 0.02 * rng.standard_normal(v.q_nominal.shape), 0.0)
    )
    roll = math.radians(-14.0)
    for q in qs:
        cmds = {}
        for fast in (True, False):
            ctl = PostureController(v, fast=fast)
            assert ctl._tree is not None
            cmds[fast] = ctl.step(_reading(v, roll, q), np.array([0.1, 0.0, 0.0]))
            assert ctl.escape_ticks == 1
            assert isinstance(ctl.target, GuardedTarget) and ctl.target.guarded_ticks == 0
        np.testing.assert_allclose(cmds[True].qdot, cmds[False].qdot, rtol=0, atol=1e-9)
        assert np.max(np.abs(cmds[True].qdot[:, 2])) > 0.05
    ctl = PostureController(v)
    batch = SensorReading(np.asarray(0.0), np.full(2, roll), np.stack(qs))
    cmd = ctl.step(batch, np.array([0.1, 0.0, 0.0]))
    for b, q in enumerate(qs):
        one = PostureController(v).step(_reading(v, roll, q), np.array([0.1, 0.0, 0.0]))
        np.testing.assert_allclose(cmd.qdot[b], one.qdot, rtol=0, atol=1e-9)


@pytest.mark.parametrize("name", ["quadruped", "examples/vehicles/rover6.urdf"])
def test_regular_vehicles_never_take_the_escape(name):
    """Hylos' and the zoo's legs are far from singular on a controlled drive: the escape never
    acts there (their commands are Eq. 22's, as before)."""
    from hylos.analysis import slope_terrain
    from hylos.sim import KinematicSimulator

    v = get_vehicle(name)
    ctl = PostureController(v)
    KinematicSimulator(v, slope_terrain(math.radians(12.0)), ctl).run(
        2.0, [0.1, 0.0, 0.0], yaw=math.radians(90.0)
    )
    assert ctl.escape_ticks == 0
    assert ctl.target.ticks >= 19


SIDE_SLOPE_DEG = 14.5


def _scenario(tmp_path: Path, vehicle: Path, engine: str, controller: str, duration: float):
    sc = tmp_path / f"straight4_{engine}_{controller}.toml"
    sc.write_text(
        f'name = "straight4"\nduration = {duration}\n[vehicle]\nname = "{vehicle.as_posix()}"\n'
        f'[terrain]\ntype = "plane"\nslope_deg = {SIDE_SLOPE_DEG}\n[motion]\nspeed = 0.1\n'
        f'heading_deg = 90.0\n[controller]\ntype = "{controller}"\nrate_hz = 10.0\n'
        f'[sim]\nengine = "{engine}"\n'
    )
    return sc


def _simulate(tmp_path, vehicle, engine, controller, duration):
    from hylos.cli.main import main

    sc = _scenario(tmp_path, vehicle, engine, controller, duration)
    out = tmp_path / f"out_{engine}_{controller}"
    argv = ["simulate", str(sc), "--out", str(out), "--no-figure", "--no-progress"]
    assert main(argv) == 0
    return json.loads((out / "summary.json").read_text())


@pytest.fixture(scope="module")
def straight4_file(tmp_path_factory):
    path = tmp_path_factory.mktemp("escape_run") / "straight4.urdf"
    path.write_text(straight_leg_urdf())
    return path


def test_a_straight_legged_vehicle_levels_on_a_side_slope(straight4_file, tmp_path):
    """End to end (``hylos simulate`` on the straight-leg URDF, 14.5 deg side slope, kinematic
    engine, sub-optimal target): the knees leave the straight configuration, the body levels
    and the run settles on its target within 2.5 s, and m_s is never below the rigid run's
    (before: rigid, roll at the ground's 14.5 deg, 'never settled')."""
    from hylos.sim.scenario import load_scenario, run_kinematic

    rigid = _simulate(tmp_path, straight4_file, "kinematic", "none", 4.0)
    ctl = _simulate(tmp_path, straight4_file, "kinematic", "suboptimal", 4.0)
    print(_measured("kinematic suboptimal", rigid, ctl))
    assert min(abs(r) for r in rigid["roll_range_deg"]) > SIDE_SLOPE_DEG - 1.0
    assert ctl["escape_ticks"] > 0 and ctl["guarded_ticks"] == 0
    assert ctl["settling_time_s"] is not None and ctl["settling_time_s"] < 2.5
    assert min(abs(r) for r in ctl["roll_range_deg"]) < 0.5
    assert ctl["margin_min_rad"] >= rigid["margin_min_rad"] - 1e-9
    assert ctl["margin_mean_rad"] > rigid["margin_mean_rad"] + 0.05
    # the knees bent: the uphill legs' (they shorten) by more than 1 rad at the end
    sc = _scenario(tmp_path, straight4_file, "kinematic", "suboptimal", 4.0)
    log = run_kinematic(load_scenario(sc))
    knee = np.abs(log["q"][-1][:, 2])
    print(f"MEASURED knees at the end {np.round(knee, 3)} rad")
    assert np.sum(knee > 1.0) == 2, knee
    assert np.all(np.abs(log["q"][0][:, 2]) < 1e-9)


def _measured(what, rigid, ctl) -> str:
    return (
        f"\nMEASURED {what}: settled {ctl['settling_time_s']} s, roll {ctl['roll_range_deg']} "
        f"(rigid {rigid['roll_range_deg']}), m_s min {ctl['margin_min_rad']:.3f} (rigid "
        f"{rigid['margin_min_rad']:.3f}), mean {ctl['margin_mean_rad']:.3f} (rigid "
        f"{rigid['margin_mean_rad']:.3f}), escape ticks {ctl['escape_ticks']}, guarded "
        f"{ctl['guarded_ticks']} of {ctl['target_ticks']} ({ctl['guard_reason']})"
    )


@pytest.mark.parametrize("engine, controller", [("kinematic", "optimal"), ("mujoco", "suboptimal")])
def test_where_the_escape_does_not_level_it_is_never_worse(
    straight4_file, tmp_path, engine, controller
):
    """Where the knees are not bent (known limitations in the README): the on-line optimal
    target (Eq. 22 alone: following a moving target with a leg held straight lifted a wheel)
    and MuJoCo (the reached posture of the servos' initial sag is already worse than the rigid
    one: the guard reverts at t = 0): the controlled run's m_s is never below the rigid run's."""
    rigid = _simulate(tmp_path, straight4_file, engine, "none", 2.0)
    ctl = _simulate(tmp_path, straight4_file, engine, controller, 2.0)
    print(_measured(f"{engine} {controller}", rigid, ctl))
    assert ctl["margin_min_rad"] >= rigid["margin_min_rad"] - 1e-3
    if controller == "optimal":
        assert ctl["escape_ticks"] == 0


@pytest.mark.parametrize("name", ["hylos", "quadruped", "examples/vehicles/rover6.urdf"])
def test_centre_columns_are_np_cross_bit_for_bit(name):
    """center_columns writes a x lever out (it runs every tick): the same bits as np.cross."""
    v = get_vehicle(name)
    chain = v.chain(_random_q(v, np.random.default_rng(2), (6,)))
    lever = chain.wheel_center[..., :, None, :] - chain.joint_anchor
    cross = np.cross(chain.joint_axis, lever)
    expected = np.where(chain.joint_is_slide[..., None], chain.joint_axis, cross)
    assert np.array_equal(center_columns(chain), expected)
