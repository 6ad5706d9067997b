"""The kinematic simulator: Eq. 29 for the rigid nominal posture, bounded pitch/roll under
control on the paper's two slopes, wheels on the ground, logs."""

import math

import numpy as np
import pytest

from hylos.control.controller import PostureController
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics import contact_geometry
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.sim.kinematic import KinematicConfig, KinematicSimulator
from hylos.sim.log import read_csv_log
from hylos.sim.summary import summarize
from hylos.terrain import PlaneTerrain
from hylos.terrain.profile import TWO_SLOPES_DEFAULTS, two_slopes

VEHICLE = HylosClosedForm()
HEADING = math.radians(38.0)
#: bounds measured on paper-exp-slopes (see the report): |pitch|, |roll| [deg]
BOUND_AVERAGE_PLANE = (5.0, 3.5)
BOUND_KNOWN_NORMALS = (2.5, 1.5)


def run(mode, duration, normals="average-plane", terrain=None, twist_gain=None, **kw):
    ckw = {} if twist_gain is None else {"twist_gain": twist_gain}
    c = PostureController(VEHICLE, mode=mode, normals=normals, **ckw)
    sim = KinematicSimulator(VEHICLE, terrain or two_slopes(), c, KinematicConfig(**kw))
    return sim.run(duration, [0.15, 0.0, 0.0], yaw=HEADING, heading_gain=1.0)


def on_planar_piece(log, lo, hi):
    """Samples whose four contacts all lie on the straight part s in [lo, hi] (world x)."""
    R = platform_to_world(log["yaw"], log["pitch"], log["roll"])
    c = contact_geometry(
        log["position"], R, VEHICLE.chain(log["q"]), VEHICLE.wheel_radius, two_slopes()
    )
    x = c.point_world[..., 0]
    return np.all((x > lo) & (x < hi), axis=-1)


def test_rigid_nominal_posture_follows_the_exact_slope_attitude():
    d = TWO_SLOPES_DEFAULTS
    log = run("none", 14.0)
    b, k1 = d["blend"], d["run_up"]
    sel = on_planar_piece(log, k1 + b, k1 + d["length_1"] - b)
    assert sel.sum() > 50
    eta = math.radians(18.0)
    th = log["yaw"][sel]  # heading theta_s (the profile descends along +x)
    roll_29 = np.arcsin(np.sin(th) * np.sin(eta))  # Eq. (29), exact in roll
    pitch_exact = np.arctan(np.cos(th) * np.tan(eta))  # Eq. (29)'s pitch is approximate
    np.testing.assert_allclose(log["roll"][sel], roll_29, atol=1e-6)
    np.testing.assert_allclose(log["pitch"][sel], pitch_exact, atol=1e-6)
    assert np.max(np.abs(log["yaw"] - HEADING)) < math.radians(2.0)
    # the ground's equivalent angles (Fig. 14) equal the rigid posture's there
    np.testing.assert_allclose(log["ground_pitch"][sel], log["pitch"][sel], atol=1e-6)


def test_controlled_pitch_and_roll_stay_within_the_measured_bound():
    log = run("posture", 16.0)
    assert np.max(np.degrees(np.abs(log["pitch"]))) < BOUND_AVERAGE_PLANE[0]
    assert np.max(np.degrees(np.abs(log["roll"]))) < BOUND_AVERAGE_PLANE[1]
    assert np.max(np.degrees(log["ground_pitch"])) > 14.0  # it did go down the 18 deg slope


@pytest.mark.slow
def test_full_two_slope_run_bounds_with_and_without_control():
    free = run("none", 50.0)
    ctl = run("posture", 50.0)
    known = run("posture", 50.0, normals="known")
    assert np.max(np.degrees(free["pitch"])) > 27.5  # atan(cos 38 tan 34) = 27.99 deg
    assert np.max(np.degrees(np.abs(ctl["pitch"]))) < BOUND_AVERAGE_PLANE[0]
    assert np.max(np.degrees(np.abs(ctl["roll"]))) < BOUND_AVERAGE_PLANE[1]
    assert np.max(np.degrees(np.abs(known["pitch"]))) < BOUND_KNOWN_NORMALS[0]
    assert np.max(np.degrees(np.abs(known["roll"]))) < BOUND_KNOWN_NORMALS[1]
    assert np.all(known["in_contact"])  # consistent normals: no wheel lifts
    assert summarize(known)["margin_min_rad"] > 0.4


def test_wheels_touch_the_ground_checked_independently():
    log = run("posture", 8.0)
    R = platform_to_world(log["yaw"], log["pitch"], log["roll"])
    c = contact_geometry(
        log["position"], R, VEHICLE.chain(log["q"]), VEHICLE.wheel_radius, two_slopes()
    )
    on = log["in_contact"]
    assert np.max(np.abs(c.gap[on])) < 1.05e-3  # contact tolerance 1 mm + 2nd-order motion
    assert np.all(c.gap[~on] > -1e-6)  # a lifted wheel is above the ground, never inside
    assert np.all(np.isfinite(log["force"]))


def test_on_a_plane_with_known_normals_all_wheels_roll_and_forces_balance():
    log = run("posture", 3.0, normals="known", terrain=PlaneTerrain(math.radians(10.0)))
    assert np.all(log["in_contact"])
    fn = log["force"][..., 2]
    # on a plane every contact has the same normal n, so the normal forces balance the weight's
    # component along n: sum f_n = m g cos(10 deg) exactly (the tangential forces take the rest)
    mg = 12.0 * 9.81
    total = log["force"][-1]
    assert np.all(fn > 0)
    np.testing.assert_allclose(np.sum(total[:, 2]), mg * math.cos(math.radians(10)), rtol=1e-6)
    # distance travelled ~ 0.15 m/s x 3 s along the platform x
    dist = np.sum(np.linalg.norm(np.diff(log["position"], axis=0), axis=-1))
    assert dist == pytest.approx(0.45, rel=0.05)


def test_batch_runs_equal_single_runs():
    c = PostureController(VEHICLE)
    sim = KinematicSimulator(VEHICLE, two_slopes(), c)
    single = sim.run(2.0, [0.15, 0, 0], xy=(0.5, 0.0), yaw=HEADING)
    batch = sim.run_batch(
        2.0, [[0.1, 0, 0], [0.15, 0, 0]], [[0.0, 1.0], [0.5, 0.0]], [0.2, HEADING]
    )
    np.testing.assert_allclose(batch[1]["pitch"], single["pitch"], atol=1e-12)
    np.testing.assert_allclose(batch[1]["q"], single["q"], atol=1e-12)
    assert not np.allclose(batch[0]["pitch"], single["pitch"])


def test_log_writers_round_trip(tmp_path):
    log = run("posture", 1.0)
    paths = log.save(tmp_path, ("csv", "parquet"))
    back = read_csv_log(paths[0])
    np.testing.assert_allclose(back["pitch"], log["pitch"], rtol=1e-9, atol=1e-12)
    np.testing.assert_allclose(back["q_RL_knee"], log["q"][:, 2, 1], rtol=1e-9)
    np.testing.assert_allclose(back["force_FR_n"], log["force"][:, 1, 2], rtol=1e-9)
    import pyarrow.parquet as pq

    table = pq.read_table(paths[1])
    np.testing.assert_allclose(table.column("p_x_FL").to_numpy(), log["p"][:, 3])
    s = summarize(log)
    assert s["simulated_time_s"] == pytest.approx(1.0)
    with pytest.raises(KeyError, match="channels are"):
        log["nope"]


def test_load_balancing_keeps_every_wheel_down_on_the_two_slopes():
    """paper-exp-slopes, first 16 s, average-plane normals: the paper's controller (no load
    sensing, twist_gain=0) rests on a diagonal half of the time (measured 51 %); with the
    sensed loads and the twist term (default) no wheel lifts and the margin stays high."""
    ctl = run("posture", 16.0)
    paper = run("posture", 16.0, twist_gain=0.0)
    lifted = lambda log: float(np.mean(~np.all(log["in_contact"], axis=-1)))  # noqa: E731
    assert lifted(paper) > 0.3
    assert lifted(ctl) == 0.0
    assert np.min(ctl["margin"]) > 0.45 and np.min(paper["margin"]) < 0.1
    fn = ctl["force"][..., 2]
    assert np.min(fn) > 0.5 * np.mean(fn)  # paper's Fig. 11 criterion


def test_sensed_loads_equal_the_quasi_static_forces_when_all_wheels_touch():
    """On a 10 deg plane with all wheels down (residual gaps ~0) the sensed loads are Eq. (13)'s
    normal forces, as computed independently by quasi_static_criteria / evaluate; they carry
    the weight (sum f_n ~ m g cos(10 deg), the friction forces carrying the rest)."""
    from hylos.sim.kinematic import quasi_static_criteria

    c = PostureController(VEHICLE)
    sim = KinematicSimulator(VEHICLE, PlaneTerrain(math.radians(10.0)), c)
    s = sim.initial_state(np.array([[0.0, 0.0], [0.3, 0.2]]), np.array([0.4, 1.3]))
    chain = VEHICLE.chain(s.q)
    contact, R = sim._contacts(s, chain)
    _, in_contact, pred = sim._support(s, chain, contact, R)
    assert np.all(in_contact) and np.max(np.abs(pred)) < 1e-9
    loads = sim._sensed_loads(chain, contact, R, in_contact, pred)
    ref = quasi_static_criteria(VEHICLE, s.q, s.pos, R, sim.terrain, in_contact)["force"]
    np.testing.assert_allclose(loads, ref[..., 2], rtol=1e-9, atol=1e-9)
    mg = VEHICLE.total_mass * 9.81
    np.testing.assert_allclose(loads.sum(axis=-1), mg * math.cos(math.radians(10.0)), rtol=0.02)
    # a lifted wheel senses nothing; the tyre term unloads a wheel standing proud
    lifted = np.array([[True, False, True, True], [True, True, True, True]])
    proud = np.array([[0.0, 0.0, 0.0, 0.0], [0.0, 0.0, 5e-4, 0.0]])
    l2 = sim._sensed_loads(chain, contact, R, lifted, proud)
    assert l2[0, 1] == 0.0
    k = VEHICLE.total_mass * 9.81 / (4 * sim.config.contact_tolerance)
    assert l2[1, 2] == pytest.approx(max(loads[1, 2] - k * 5e-4, 0.0))


def test_two_wheel_support_counts_as_tipping_with_the_geometric_angle():
    """Only the front wheels touch: the vehicle rotates backwards about the front axle, by
    atan(x_front / h) (x_front = l_x + l_1 = 0.3 m, h the COM height above the ground)."""
    from hylos.analysis import nominal_on_slope
    from hylos.sim.kinematic import quasi_static_criteria

    q, pose, terrain = nominal_on_slope(VEHICLE, 0.0, 0.0)
    h = 0.25 + 4 * (0.3 * -0.1 + 0.4 * -0.2) / 12  # l_2 + r_w + COM z (hand-derived)
    out = quasi_static_criteria(
        VEHICLE,
        q[None],
        pose.position[None],
        pose.rotation[None],
        terrain,
        np.array([[True, True, False, False]]),
    )
    assert out["margin"][0] == pytest.approx(-math.atan(0.3 / h), abs=1e-9)
    one = quasi_static_criteria(
        VEHICLE,
        q[None],
        pose.position[None],
        pose.rotation[None],
        terrain,
        np.array([[True, False, False, False]]),
    )
    assert one["margin"][0] == pytest.approx(-math.pi / 2)


# --- the fast kernels (closed-form 3 x 3 solves, plane normal) equal the reference ---------
def test_batched_run_with_fast_controller_equals_the_reference_controller():
    # the controller's fused path (adjugate inverse of J*_i, closed-form plane normal) against
    # the general reference functions (SVD pseudo-inverse, SVD plane), seeded noisy run, B = 3
    xy = np.array([[0.0, 0.0], [1.1, 0.3], [2.3, -0.4]])
    yaw = HEADING + np.array([0.0, 0.1, -0.15])
    logs = {}
    for fast in (True, False):
        c = PostureController(VEHICLE, fast=fast)
        cfg = KinematicConfig(inclinometer_noise=0.002, seed=7)
        sim = KinematicSimulator(VEHICLE, two_slopes(), c, cfg)
        logs[fast] = sim.run_batch(3.0, [0.15, 0.0, 0.0], xy, yaw, heading_gain=1.0)
    for a, b in zip(logs[True], logs[False]):
        for ch in ("position", "yaw", "pitch", "roll", "q", "p", "gap", "steering_cmd", "force"):
            np.testing.assert_allclose(a[ch], b[ch], rtol=0, atol=1e-9, err_msg=ch)
        np.testing.assert_array_equal(a["in_contact"], b["in_contact"])


def test_sim_step_equals_an_independent_least_squares_step():
    # one step of _step against: the rolling twist by lstsq on the stacked rows
    # [I, -[r_i]x] v_p = -u_i of the supporting wheels (Eq. 7), the attitude rates by
    # solving E(pitch, roll) (Eq. A-2) with LU (the support's 3 x 3 solve: test below)
    from hylos.geometry.rotations import euler_rate_matrix, skew

    rng = np.random.default_rng(11)
    c = PostureController(VEHICLE)
    sim = KinematicSimulator(VEHICLE, two_slopes(), c)
    B = 6
    xy = np.column_stack([rng.uniform(0.0, 8.0, B), rng.uniform(-1.0, 1.0, B)])
    s = sim.initial_state(xy, rng.uniform(-1.0, 1.0, B))
    s.pitch = s.pitch + rng.normal(0.0, 0.01, B)  # open gaps: the support has work to do
    s.roll = s.roll + rng.normal(0.0, 0.01, B)
    qdot = rng.normal(0.0, 0.3, s.q.shape)
    steer = s.q[:, :, 2] + rng.normal(0.0, 0.05, (B, 4))
    new, contact, in_contact, pred, qd, delta, chain = sim._step(s, qdot, steer, 0.01)
    chain = VEHICLE.chain(s.q)
    assert not np.all(in_contact) or np.max(np.abs(delta)) > 1e-4  # a real correction
    for b in range(B):
        sel = np.flatnonzero(in_contact[b])
        # rolling twist
        r = contact.r[b, sel]
        lever = r[:, None, :] - chain.joint_anchor[b, sel]
        cols = np.cross(chain.joint_axis[b, sel], lever)
        u = np.einsum("nk,nkj->nj", qd[b, sel], cols)
        M = np.concatenate([np.tile(np.eye(3), (len(sel), 1, 1)), -skew(r)], axis=-1)
        twist = np.linalg.lstsq(M.reshape(-1, 6), -u.reshape(-1), rcond=None)[0]
        Rb = platform_to_world(s.yaw[b], s.pitch[b], s.roll[b])
        rates = np.linalg.solve(euler_rate_matrix(s.pitch[b], s.roll[b]), twist[3:])
        pos = s.pos[b] + 0.01 * Rb @ twist[:3] + np.array([0.0, 0.0, delta[b, 0]])
        np.testing.assert_allclose(new.pos[b], pos, atol=1e-12)
        np.testing.assert_allclose(new.yaw[b], s.yaw[b] + 0.01 * rates[2], atol=1e-12)
        np.testing.assert_allclose(
            new.pitch[b], s.pitch[b] + delta[b, 1] + 0.01 * rates[1], atol=1e-12
        )
        np.testing.assert_allclose(
            new.roll[b], s.roll[b] + delta[b, 2] + 0.01 * rates[0], atol=1e-12
        )


def test_plane_normal_and_symmetric_solve_equal_the_lapack_reference():
    from hylos.geometry.plane_fit import plane_normal
    from hylos.sim.kinematic import _solve_sym3

    rng = np.random.default_rng(5)
    base = np.array([[0.4, 0.3, 0.0], [0.4, -0.3, 0.0], [-0.4, 0.3, 0.0], [-0.4, -0.3, 0.0]])
    R = platform_to_world(rng.uniform(-3, 3, 500), rng.uniform(-1, 1, 500), rng.uniform(-1, 1, 500))
    pts = np.einsum("bij,nj->bni", R, base) + rng.normal(0.0, 0.01, (500, 4, 3))
    c = pts - pts.mean(axis=-2, keepdims=True)
    ref = np.linalg.svd(c, full_matrices=False)[2][..., -1, :]
    ref = ref * np.where(ref[..., 2:3] < 0, -1.0, 1.0)
    np.testing.assert_allclose(plane_normal(pts), ref, atol=1e-12)
    # a repeated eigenvalue (points on a regular tetrahedron: C = c I): falls back, finite
    tet = np.array([[1.0, 1.0, 1.0], [1.0, -1.0, -1.0], [-1.0, 1.0, -1.0], [-1.0, -1.0, 1.0]])
    assert np.all(np.isfinite(plane_normal(tet[None])))
    A = rng.normal(size=(200, 3, 3))
    A = A @ np.swapaxes(A, -1, -2) + 0.1 * np.eye(3)
    rhs = rng.normal(size=(200, 3))
    np.testing.assert_allclose(
        _solve_sym3(A, rhs), np.linalg.solve(A, rhs[..., None])[..., 0], rtol=1e-9, atol=1e-9
    )
    A[3] = np.diag([1.0, 1.0, 0.0])  # singular: the LU fallback decides (it raises)
    with pytest.raises(np.linalg.LinAlgError):
        _solve_sym3(A, rhs)
