"""The posture controller (Eq. 24): decay at the rate K_p sets, limits, bad sensors."""

import math

import numpy as np
import pytest

from hylos.control import (
    FixedTarget,
    PostureController,
    SensorReading,
    SuboptimalTarget,
    average_plane_normal,
    nominal_posture,
)
from hylos.errors import InvalidParameterError, SensorError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.params import HylosParams
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain import PlaneTerrain

VEHICLE = HylosClosedForm()


def reading(pitch=0.0, roll=0.0, q=None, normals=None):
    return SensorReading(
        pitch=np.asarray(pitch),
        roll=np.asarray(roll),
        q=VEHICLE.q_nominal if q is None else q,
        normals=normals,
    )


def test_nominal_posture_and_suboptimal_target():
    xn, zg = nominal_posture(VEHICLE)
    np.testing.assert_allclose(xn, [0.3, 0.3, -0.3, -0.3], atol=1e-12)  # +-(l_x + l_1)
    assert zg == pytest.approx(-0.25)  # -(l_2 + r_w)
    t = SuboptimalTarget.for_vehicle(VEHICLE, pitch=0.2)
    c = PostureController(VEHICLE, target=t)
    cmd = c.step(reading(), [0, 0, 0])
    # Eq. (28) by hand: x_n / cos(psi) - z_g tan(psi)
    expect = np.array([0.3, 0.3, -0.3, -0.3]) / math.cos(0.2) + 0.25 * math.tan(0.2)
    np.testing.assert_allclose(cmd.p_target[3:], expect)
    assert cmd.p_target[0] == 0 and cmd.p_target[1] == 0.2


def test_zero_error_gives_zero_posture_rates_and_straight_wheels():
    c = PostureController(VEHICLE)
    cmd = c.step(reading(), [0.2, 0.0, 0.0])
    np.testing.assert_allclose(cmd.p_error, 0.0, atol=1e-12)
    np.testing.assert_allclose(cmd.qdot[:, :2], 0.0, atol=1e-12)
    np.testing.assert_allclose(cmd.steering, 0.0, atol=1e-12)
    # pure rolling at 0.2 m/s: spin omega about sigma = +y moves the bottom point P = C - r_w z
    # at omega y x (-r_w z) = -r_w omega x, which must cancel the platform's +0.2 x: omega = v/r_w
    np.testing.assert_allclose(cmd.qdot[:, 3], 0.2 / 0.05, rtol=1e-9)


def test_average_plane_normal_recovers_a_tilted_ground():
    """Wheels on a plane tilted in the platform frame: the fitted normal is that plane's."""
    q = VEHICLE.q_nominal.copy()
    q[:2, 1] += 0.3  # front knees: front contacts higher -> ground tilted
    chain = VEHICLE.chain(q)
    n = average_plane_normal(chain, VEHICLE.wheel_radius, iterations=4)
    c = chain.wheel_center  # the four centres are coplanar here (left/right symmetric)
    plane_n = np.cross(c[1] - c[2], c[0] - c[3])
    plane_n = plane_n / np.linalg.norm(plane_n) * np.sign(plane_n[2])
    np.testing.assert_allclose(n, plane_n, atol=1e-9)


def test_nan_sensor_refuses_or_holds():
    c = PostureController(VEHICLE)
    with pytest.raises(SensorError, match="NaN"):
        c.step(reading(pitch=np.nan), [0.1, 0, 0])
    q = VEHICLE.q_nominal.copy()
    q[1, 0] = np.nan
    with pytest.raises(SensorError):
        c.step(reading(q=q), [0.1, 0, 0])
    h = PostureController(VEHICLE, on_bad_sensor="hold")
    first = h.step(reading(pitch=0.1), [0.1, 0, 0])
    held = h.step(reading(pitch=np.nan), [0.1, 0, 0])
    assert bool(held.held)
    assert np.all(np.isfinite(held.qdot)) and np.all(held.qdot == 0.0)
    np.testing.assert_array_equal(held.steering, first.steering)
    # a batch: only the bad run holds
    hb = PostureController(VEHICLE, on_bad_sensor="hold")
    qb = np.stack([VEHICLE.q_nominal, VEHICLE.q_nominal])
    out = hb.step(SensorReading(np.array([0.1, np.nan]), np.zeros(2), qb), [0.1, 0, 0])
    assert out.held.tolist() == [False, True]
    assert np.any(out.qdot[0] != 0) and np.all(out.qdot[1] == 0)


def test_bad_options_are_named():
    with pytest.raises(InvalidParameterError, match="average-plane"):
        PostureController(VEHICLE, normals="lidar")
    with pytest.raises(InvalidParameterError, match="K_p"):
        PostureController(VEHICLE, gains=[1.0, 2.0])
    with pytest.raises(InvalidParameterError, match="reading.normals"):
        PostureController(VEHICLE, normals="known").step(reading(), [0, 0, 0])


def test_speed_limits_scale_the_whole_command_keeping_its_direction():
    big = PostureController(
        VEHICLE, target=FixedTarget(np.r_[0.4, -0.3, -0.2, 0.3, 0.3, -0.3, -0.3])
    )
    fast_vehicle = HylosClosedForm(HylosParams(leg_speed=1e3, wheel_speed=1e4, steering_speed=1e3))
    free = PostureController(fast_vehicle, target=big.target)
    r = reading()
    a = big.step(r, [0.15, 0, 0])
    b = free.step(r, [0.15, 0, 0])
    assert bool(a.speed_saturated) and not bool(b.speed_saturated)
    assert np.all(np.abs(a.qdot) <= VEHICLE.qdot_max + 1e-12)
    mask = np.abs(b.qdot) > 1e-9
    ratio = a.qdot[mask] / b.qdot[mask]
    np.testing.assert_allclose(ratio, float(a.scale), rtol=1e-9)  # one factor for all
    assert np.max(np.abs(a.qdot) / VEHICLE.qdot_max) == pytest.approx(1.0)


def test_joint_limits_are_not_passed_within_a_period():
    limited = []
    for side in ("upper", "lower"):
        for zg in (-0.10, -0.39):  # fold or stretch the legs
            q = VEHICLE.q_nominal.copy()
            q[:, 1] = (
                VEHICLE.q_upper[:, 1] - 0.01 if side == "upper" else VEHICLE.q_lower[:, 1] + 0.01
            )

            def target(inp, zg=zg):  # any callable is a PostureTarget: keep x_i, move z_g
                out = inp.p.copy()
                out[2] = zg
                return out

            c = PostureController(VEHICLE, target=target)
            cmd = c.step(reading(q=q), [0.1, 0, 0])
            nxt = q + cmd.qdot * c.period
            assert np.all(nxt <= VEHICLE.q_upper + 1e-12)
            assert np.all(nxt >= VEHICLE.q_lower - 1e-12)
            limited.append(bool(np.any(cmd.joint_limited)))
    assert any(limited) and not all(limited)


def fit_rate(t, e):
    good = np.abs(e) > 1e-4 * np.abs(e).max()
    return -np.polyfit(t[good], np.log(np.abs(e[good])), 1)[0]


def test_posture_error_decays_at_the_rate_kp_sets_on_a_slope():
    """Start rigid-nominal on a 6 deg slope (pitch and roll errors of a few degrees), drive at
    0.1 m/s: each component's error decays as exp(-K t) (fitted exponent within 10%)."""
    gains = np.array([0.6, 0.9, 1.0, 1.0, 1.0, 1.0, 1.0])
    c = PostureController(VEHICLE, gains=gains, normals="average-plane")
    sim = KinematicSimulator(VEHICLE, PlaneTerrain(math.radians(6.0)), c)
    log = sim.run(4.0, [0.1, 0.0, 0.0], yaw=0.6)
    err = log["p_target"] - log["p"]
    t = log.time
    assert not np.any(log["speed_saturated"])
    for k in (0, 1):  # roll, pitch
        assert abs(err[0, k]) > math.radians(2)
        sel = (t > 0.3) & (t < 4.0)
        rate = fit_rate(t[sel], err[sel, k])
        assert rate == pytest.approx(gains[k], rel=0.10), (k, rate)


def test_decay_after_saturation_and_limits_never_exceeded():
    gains = 1.0
    c = PostureController(VEHICLE, gains=gains)
    sim = KinematicSimulator(VEHICLE, PlaneTerrain(math.radians(22.0)), c)
    log = sim.run(6.0, [0.1, 0.0, 0.0], yaw=0.3)
    sat = log["speed_saturated"]
    assert sat[0] and not sat[-1]  # saturated at first, then not
    q, qd = log["q"], log["qdot"]
    assert np.all(np.abs(qd) <= VEHICLE.qdot_max + 1e-9)
    assert np.all(q <= VEHICLE.q_upper + 1e-9) and np.all(q >= VEHICLE.q_lower - 1e-9)
    t = log.time
    end = t[np.flatnonzero(sat).max()] + 0.2
    sel = (t > end) & (t < end + 2.0)
    err = (log["p_target"] - log["p"])[:, 1]
    assert fit_rate(t[sel], err[sel]) == pytest.approx(1.0, rel=0.10)


# --- the fused per-tick path equals the general reference ------------------------------------
def random_reading(rng, batch=(), near_limits=False):
    q = np.broadcast_to(VEHICLE.q_nominal, batch + (4, 4)).copy()
    q[..., 0] += rng.uniform(-0.4, 0.4, batch + (4,))
    q[..., 1] += rng.uniform(-0.4, 0.4, batch + (4,))
    q[..., 2] = rng.uniform(-0.3, 0.3, batch + (4,))
    q[..., 3] = rng.uniform(-3.0, 3.0, batch + (4,))
    if near_limits:
        q[..., 1] = VEHICLE.q_upper[:, 1] - rng.uniform(0.0, 0.03, batch + (4,))
    q = np.clip(q, VEHICLE.q_lower, VEHICLE.q_upper)
    normals = rng.normal(size=batch + (4, 3)) * [0.1, 0.1, 0.0] + [0.0, 0.0, 1.0]
    return SensorReading(
        pitch=rng.uniform(-0.3, 0.3, batch),
        roll=rng.uniform(-0.3, 0.3, batch),
        q=q,
        normals=normals,
        wheel_forces=rng.uniform(0.0, 60.0, batch + (4,)),
    )


def test_hylos_linear_chain_equals_the_closed_form():
    """The linear map of the kinematic engine's per-step chain (hylos_linear_chain's
    constants) gives the closed form's points, axes and centre of mass."""
    from hylos.sim.kinematic import _HylosStepChain

    rng = np.random.default_rng(3)
    q = np.broadcast_to(VEHICLE.q_nominal, (50, 4, 4)) + rng.uniform(-0.6, 0.6, (50, 4, 4))
    a, b = VEHICLE.chain(q), _HylosStepChain(VEHICLE)(q)
    for name in ("wheel_center", "wheel_axis", "joint_axis", "joint_anchor", "com"):
        np.testing.assert_allclose(getattr(b, name), getattr(a, name), atol=1e-14, err_msg=name)
    assert b.mass == a.mass


@pytest.mark.parametrize("batch", [(), (1,), (3,)])
def test_fast_step_gives_the_reference_command(batch):
    """Seeded random readings (both estimators, both z_g models, random gains, wheel loads,
    joints near their limits): the compiled paths (``fast=True``) give the reference
    functions' command (``fast=False``) to 1e-9."""
    rng = np.random.default_rng(11 + len(batch))
    limited = 0
    for trial in range(60):
        kw = {
            "normals": ("average-plane", "known")[trial % 2],
            "zg_model": ("exact", "paper")[(trial // 2) % 2],
            "gains": rng.uniform(0.0, 4.0, 7),
            "twist_gain": (0.0, 0.01, 0.2)[trial % 3],
        }
        near = trial % 5 == 4
        if near:
            kw["target"] = FixedTarget(np.r_[0.1, -0.1, -0.15, 0.3, 0.3, -0.3, -0.3])
        r = random_reading(rng, batch, near_limits=near)
        v_t = rng.uniform(-0.3, 0.3, 3)
        a = PostureController(VEHICLE, fast=True, **kw).step(r, v_t)
        b = PostureController(VEHICLE, fast=False, **kw).step(r, v_t)
        np.testing.assert_allclose(a.qdot, b.qdot, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.steering, b.steering, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.scale, b.scale, rtol=0, atol=1e-9)
        np.testing.assert_allclose(a.p, b.p, rtol=0, atol=1e-12)
        np.testing.assert_allclose(a.twist_rate, b.twist_rate, rtol=0, atol=1e-12)
        assert np.array_equal(a.joint_limited, b.joint_limited)
        limited += bool(np.any(b.joint_limited))
    assert limited > 0  # the joint-limit re-solve was exercised


# --- load balancing on the twist mode (extension beyond the paper) ----------------------------
def test_support_null_space_is_the_twist_for_a_rectangle():
    from hylos.control.load_balance import support_null_projector, twist_mode

    r = VEHICLE.chain(VEHICLE.q_nominal).wheel_center
    np.testing.assert_allclose(twist_mode(r), [1.0, -1.0, -1.0, 1.0], atol=1e-12)
    P = support_null_projector(r)
    A = np.column_stack([np.ones(4), r[:, :2]])
    np.testing.assert_allclose(P @ A, 0.0, atol=1e-12)  # no rigid plane mode
    np.testing.assert_allclose(P, np.outer([1, -1, -1, 1], [1, -1, -1, 1]) / 4, atol=1e-12)
    # an irregular quadrilateral: still a rank-one projector orthogonal to the plane modes
    rng = np.random.default_rng(5)
    rr = r + rng.uniform(-0.05, 0.05, r.shape)
    Pq = support_null_projector(rr)
    np.testing.assert_allclose(Pq @ Pq, Pq, atol=1e-12)
    assert np.trace(Pq) == pytest.approx(1.0)
    w = twist_mode(rr)
    np.testing.assert_allclose(Pq, np.outer(w, w) / 4, atol=1e-12)


def loads_reading(forces, q=None):
    return SensorReading(
        pitch=np.asarray(0.0),
        roll=np.asarray(0.0),
        q=VEHICLE.q_nominal if q is None else q,
        wheel_forces=np.asarray(forces, dtype=float),
    )


def test_twist_term_is_a_no_op_with_equal_loads_on_flat_ground():
    c = PostureController(VEHICLE, twist_gain=0.05)
    plain = c.step(reading(), [0.15, 0.0, 0.0])
    equal = c.step(loads_reading([29.4] * 4), [0.15, 0.0, 0.0])
    np.testing.assert_allclose(equal.qdot, plain.qdot, atol=1e-12)
    np.testing.assert_allclose(equal.twist_rate, 0.0, atol=1e-12)
    assert float(equal.load_imbalance) == pytest.approx(0.0, abs=1e-12)
    # loads that a plane motion would change (front heavier) are not the twist: still no-op
    pitched = c.step(loads_reading([40.0, 40.0, 20.0, 20.0]), [0.15, 0.0, 0.0])
    np.testing.assert_allclose(pitched.qdot, plain.qdot, atol=1e-12)


def test_twist_term_extends_the_unloaded_diagonal_by_hand():
    """Loads (40, 20, 20, 40) N: delta = (40 - 20 - 20 + 40) / 120 = 1/3 on (+1, -1, -1, +1),
    so s = k_w delta w: FR and RL (unloaded) are pushed down at k_w/3, FL and RR lifted."""
    from hylos.control.inverse_velocity import center_columns

    k_w = 0.03
    c = PostureController(VEHICLE, twist_gain=k_w)
    cmd = c.step(loads_reading([40.0, 20.0, 20.0, 40.0]), [0.0, 0.0, 0.0])
    assert float(cmd.load_imbalance) == pytest.approx(1 / 3)
    np.testing.assert_allclose(cmd.twist_rate, k_w / 3 * np.array([1, -1, -1, 1]), atol=1e-12)
    # wheel-centre height rates in the platform frame (platform at rest, n = z: the centre
    # moves with the contact along n at s_i): down (extend) for FR, RL, up for FL, RR
    zc = np.einsum("nk,nk->n", center_columns(VEHICLE.chain(VEHICLE.q_nominal))[..., 2], cmd.qdot)
    np.testing.assert_allclose(zc, k_w / 3 * np.array([1, -1, -1, 1]), atol=1e-12)
    assert zc[1] < 0 and zc[2] < 0
    assert not bool(cmd.speed_saturated)


def test_twist_term_respects_the_speed_and_joint_limits():
    q = VEHICLE.q_nominal.copy()
    q[[1, 2], 1] = VEHICLE.q_upper[[1, 2], 1] - 0.005  # unloaded legs near a stop
    c = PostureController(VEHICLE, twist_gain=5.0)  # far too strong on purpose
    cmd = c.step(loads_reading([60.0, 0.0, 0.0, 60.0], q), [0.15, 0.0, 0.0])
    assert bool(cmd.speed_saturated)
    assert np.all(np.abs(cmd.qdot) <= VEHICLE.qdot_max + 1e-12)
    nxt = q + cmd.qdot * c.period
    assert np.all(nxt <= VEHICLE.q_upper + 1e-12) and np.all(nxt >= VEHICLE.q_lower - 1e-12)


def test_wheel_force_faults_refuse_or_hold_and_bad_options_are_named():
    c = PostureController(VEHICLE)
    with pytest.raises(SensorError, match="wheel forces"):
        c.step(loads_reading([30.0, np.nan, 30.0, 30.0]), [0.1, 0, 0])
    h = PostureController(VEHICLE, on_bad_sensor="hold")
    held = h.step(loads_reading([30.0, np.inf, 30.0, 30.0]), [0.1, 0, 0])
    assert bool(held.held) and np.all(held.qdot == 0.0) and np.all(held.twist_rate == 0.0)
    with pytest.raises(InvalidParameterError, match="wheel_forces"):
        c.step(loads_reading([30.0, 30.0, 30.0]), [0.1, 0, 0])
    with pytest.raises(InvalidParameterError, match="twist_gain"):
        PostureController(VEHICLE, twist_gain=-1.0)
    # off (gain 0) or legs locked (mode none): the loads are not read at all
    for off in (
        PostureController(VEHICLE, twist_gain=0.0),
        PostureController(VEHICLE, mode="none"),
    ):
        cmd = off.step(loads_reading([30.0, np.nan, 30.0, 30.0]), [0.1, 0, 0])
        assert not bool(cmd.held) and np.all(cmd.twist_rate == 0.0)


def test_a_lifted_wheel_comes_back_down_and_the_diagonal_loads_balance():
    """FR's hip raised by 0.05 rad (its wheel 1 cm up): on flat ground Hylos rests on the FL-RR
    diagonal with FR in the air. With the sensed loads the twist term extends FR/RL until FR
    touches and the diagonal load difference decays; without it (paper controller) FR stays
    up."""
    from hylos.sim.kinematic import KinematicSimulator

    q0 = VEHICLE.q_nominal.copy()
    q0[1, 0] += 0.05
    logs = {}
    for k_w in (0.01, 0.0):
        c = PostureController(VEHICLE, twist_gain=k_w)
        sim = KinematicSimulator(VEHICLE, PlaneTerrain(0.0), c)
        logs[k_w] = sim.run(4.0, [0.1, 0.0, 0.0], q0=q0)
    on, off = logs[0.01], logs[0.0]
    assert not np.all(on["in_contact"][0]) and not np.all(off["in_contact"][0])
    t = on.time
    assert np.all(on["in_contact"][t > 2.0])  # it came down and stays down
    assert not np.any(np.all(off["in_contact"], axis=-1))  # never without the twist term
    imb = np.abs(on["load_imbalance"])
    assert imb[1] > 0.3 and np.all(imb[t > 3.0] < 0.05)
    fn = on["force"][..., 2]
    assert np.all(fn[t > 3.0] > 0.5 * fn[t > 3.0].mean())
    assert np.all(np.abs(on["qdot"]) <= VEHICLE.qdot_max + 1e-9)
    assert np.all(on["q"] <= VEHICLE.q_upper + 1e-9) and np.all(on["q"] >= VEHICLE.q_lower - 1e-9)


# --- the two-regime and integral load-balancing laws (options, off by default) ----------------
W_TWIST = np.array([1.0, -1.0, -1.0, 1.0])


def test_two_regime_law_closes_a_lifted_wheel_at_the_fast_rate():
    """FR at zero load: the loop has no stiffness, so every leg moves at the lifted rate along
    sign(delta) w, whatever the size of delta (loads (50, 0, 10, 60): w . f = 100 > 0)."""
    for loads in ([60.0, 0.0, 0.0, 60.0], [50.0, 0.0, 10.0, 60.0]):
        c = PostureController(
            VEHICLE, twist_law="two-regime", twist_gain=0.004, twist_lifted_gain=0.025
        )
        cmd = c.step(loads_reading(loads), [0.0, 0.0, 0.0])
        np.testing.assert_allclose(cmd.twist_rate, 0.025 * W_TWIST, atol=1e-12)
        # the proportional law (default) would ask only k_w delta w
        p = PostureController(VEHICLE, twist_gain=0.004).step(loads_reading(loads), [0, 0, 0])
        delta = (W_TWIST @ np.asarray(loads)) / sum(loads)
        np.testing.assert_allclose(p.twist_rate, 0.004 * delta * W_TWIST, atol=1e-12)
    # never slower than the proportional law at |delta| = 1
    c = PostureController(VEHICLE, twist_law="two-regime", twist_gain=0.05, twist_lifted_gain=0.01)
    cmd = c.step(loads_reading([60.0, 0.0, 0.0, 60.0]), [0.0, 0.0, 0.0])
    np.testing.assert_allclose(cmd.twist_rate, 0.05 * W_TWIST, atol=1e-12)


@pytest.mark.parametrize("g", [0.5, 1.0, 1.5, 2.5])
def test_two_regime_in_contact_follows_the_stability_rule(g):
    """Every wheel loaded: the proportional law with k_w. On the linear model of the loop (each
    wheel a spring k_c: one period changes f_i by -k_c T s_i) with k_w = g sum f / (4 k_c T) the
    imbalance is multiplied by (1 - g) per tick: deadbeat at g = 1, decaying below 2, growing
    above."""
    k_c, T, f = 6e4, 0.1, np.array([40.0, 20.0, 20.0, 40.0])
    k_w = g * f.sum() / (4 * k_c * T)
    c = PostureController(VEHICLE, twist_law="two-regime", twist_gain=k_w, rate_hz=1 / T)
    delta0 = W_TWIST @ f / f.sum()
    s = c.step(loads_reading(f), [0.0, 0.0, 0.0]).twist_rate
    f1 = f - k_c * T * s
    assert f1.sum() == pytest.approx(f.sum())  # the twist does not change the total load
    assert W_TWIST @ f1 / f1.sum() == pytest.approx((1 - g) * delta0, abs=1e-12)


def test_integral_term_builds_up_to_its_clamp_and_resets():
    """A constant imbalance delta = 1/3 (loads 40, 20, 20, 40): after k ticks the integral
    term adds k_w / T_i * k T delta w, until it reaches the anti-windup limit per leg."""
    k_w, Ti, lim = 0.005, 0.3, 0.003
    c = PostureController(VEHICLE, twist_gain=k_w, twist_integral_time=Ti, twist_integral_limit=lim)
    r = loads_reading([40.0, 20.0, 20.0, 40.0])
    for k in range(1, 8):
        s = c.step(r, [0.0, 0.0, 0.0]).twist_rate
        integral = min(k_w / Ti * k * c.period / 3, lim)
        np.testing.assert_allclose(s, (k_w / 3 + integral) * W_TWIST, atol=1e-12)
    assert integral == lim  # the clamp was reached
    c.reset()
    s = c.step(r, [0.0, 0.0, 0.0]).twist_rate
    np.testing.assert_allclose(s, (k_w / 3 + k_w / Ti * c.period / 3) * W_TWIST, atol=1e-12)


def test_new_twist_laws_respect_the_limits():
    q = VEHICLE.q_nominal.copy()
    q[[1, 2], 1] = VEHICLE.q_upper[[1, 2], 1] - 0.005  # unloaded legs near a stop
    c = PostureController(
        VEHICLE,
        twist_law="two-regime",
        twist_gain=0.005,
        twist_lifted_gain=5.0,
        twist_integral_time=0.1,
        twist_integral_limit=5.0,
    )
    for _ in range(3):
        cmd = c.step(loads_reading([60.0, 0.0, 0.0, 60.0], q), [0.15, 0.0, 0.0])
        assert bool(cmd.speed_saturated)
        assert np.all(np.abs(cmd.qdot) <= VEHICLE.qdot_max + 1e-12)
        nxt = q + cmd.qdot * c.period
        assert np.all(nxt <= VEHICLE.q_upper + 1e-12) and np.all(nxt >= VEHICLE.q_lower - 1e-12)


def test_new_twist_laws_nan_handling_and_bad_options():
    kw = {"twist_law": "two-regime", "twist_integral_time": 0.3}
    with pytest.raises(SensorError, match="wheel forces"):
        PostureController(VEHICLE, **kw).step(loads_reading([30.0, np.nan, 0.0, 30.0]), [0, 0, 0])
    h = PostureController(VEHICLE, on_bad_sensor="hold", **kw)
    held = h.step(loads_reading([30.0, np.inf, 0.0, 30.0]), [0.1, 0, 0])
    assert bool(held.held) and np.all(held.qdot == 0.0) and np.all(held.twist_rate == 0.0)
    # a held reading does not feed the integral: the next good tick equals a fresh one
    good = loads_reading([40.0, 20.0, 20.0, 40.0])
    a = h.step(good, [0.0, 0, 0]).twist_rate
    b = PostureController(VEHICLE, on_bad_sensor="hold", **kw).step(good, [0.0, 0, 0]).twist_rate
    np.testing.assert_allclose(a, b, atol=1e-15)
    for bad, name in (
        ({"twist_law": "bang-bang"}, "twist law"),
        ({"twist_lifted_gain": -0.1}, "twist_lifted_gain"),
        ({"twist_lift_fraction": 1.5}, "twist_lift_fraction"),
        ({"twist_integral_time": np.nan}, "twist_integral_time"),
        ({"twist_integral_limit": -1.0}, "twist_integral_limit"),
    ):
        with pytest.raises(InvalidParameterError, match=name):
            PostureController(VEHICLE, **bad)


def test_single_run_float_paths_equal_the_array_paths():
    """The plain-float paths taken for one run (no batch axis) give the array paths' values:
    plane normal and the twist law (seeded random point sets and loads, incl. negative loads
    read as 0)."""
    from hylos.control.load_balance import twist_rates
    from hylos.geometry.plane_fit import plane_normal

    rng = np.random.default_rng(21)
    for _ in range(200):
        pts = rng.normal(size=(4, 3)) * [0.3, 0.15, 0.05]
        np.testing.assert_allclose(plane_normal(pts), plane_normal(pts[None])[0], atol=1e-12)
        r = pts + VEHICLE.chain(VEHICLE.q_nominal).wheel_center
        f = rng.uniform(-5.0, 60.0, 4)
        s1, i1 = twist_rates(r, f, 0.01)
        s2, i2 = twist_rates(r[None], f[None], 0.01)
        np.testing.assert_allclose(s1, s2[0], atol=1e-14)
        assert float(i1) == pytest.approx(float(i2[0]), abs=1e-12)
    # no loads at all: no twist, no imbalance (both paths)
    s0, i0 = twist_rates(r, np.zeros(4), 0.01)
    assert np.all(s0 == 0.0) and float(i0) == 0.0


@pytest.mark.parametrize("batch", [(), (5,)])
def test_compiled_tick_gives_the_general_path_command(batch):
    """The compiled tick (hylos.control.jit) is used for usual readings and gives the general
    path's command (the reference functions; 1e-9: the fused NumPy copy of the kernel's
    float operations, compared to 1e-12 before, is gone), over several ticks with the integral
    twist term (state carried between ticks), both estimators, both z_g models and both modes,
    and near the joint limits (the re-solve of PostureController._joint_limits, compiled
    too)."""
    from hylos.control.jit import compiled_tick

    if compiled_tick() is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    rng = np.random.default_rng(31 + len(batch))
    used = handed_over = limited_seen = 0
    for trial in range(24):
        kw = {
            "normals": ("average-plane", "known")[trial % 2],
            "zg_model": ("exact", "paper")[(trial // 2) % 2],
            "mode": ("posture", "posture", "none")[trial % 3],
            "gains": rng.uniform(0.0, 4.0, 7),
            "twist_gain": (0.0, 0.01)[(trial // 4) % 2],
            "twist_integral_time": 0.3,
            "iterations": (4, 8)[(trial // 2) % 2],  # 8: runs of a batch converge apart
        }
        if trial % 3 == 1:  # a far target, the knees near their limit: the re-solve path
            kw["target"] = FixedTarget(np.r_[0.0, 0.0, -0.3, 0.4, 0.4, -0.4, -0.4])
        compiled = PostureController(VEHICLE, **kw)
        assert compiled._jit is not None
        numpy_path = PostureController(VEHICLE, **kw)
        numpy_path._jit = None
        for tick in range(3):
            r = random_reading(rng, batch, near_limits=trial % 3 == 1)
            v_t = rng.uniform(-0.3, 0.3, 3)
            ran = compiled._compiled_step(r, v_t) is not None
            compiled._last_steering, compiled._twist_int = (
                numpy_path._last_steering,
                numpy_path._twist_int,
            )  # undo the probe's state change
            used += ran
            handed_over += not ran
            a, b = compiled.step(r, v_t), numpy_path.step(r, v_t)
            for name in ("qdot", "steering", "p", "p_target", "pdot", "scale", "normals"):
                np.testing.assert_allclose(
                    getattr(a, name), getattr(b, name), rtol=0, atol=1e-9, err_msg=name
                )
            np.testing.assert_allclose(a.twist_rate, b.twist_rate, rtol=0, atol=1e-12)
            np.testing.assert_allclose(a.load_imbalance, b.load_imbalance, rtol=0, atol=1e-9)
            for name in ("joint_limited", "steering_limited", "speed_saturated", "held"):
                assert np.array_equal(getattr(a, name), getattr(b, name)), name
            assert np.shape(a.scale) == np.shape(b.scale) == batch
            limited_seen += bool(np.any(b.joint_limited))
    assert used > 40 and handed_over == 0 and limited_seen > 0  # limits: in the kernel


def test_compiled_tick_hands_bad_readings_to_the_general_path():
    """NaN sensors: the compiled tick declines, so the controller raises or holds as before."""
    from hylos.control.jit import compiled_tick

    if compiled_tick() is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    bad = SensorReading(np.asarray(np.nan), np.asarray(0.0), VEHICLE.q_nominal)
    with pytest.raises(SensorError):
        PostureController(VEHICLE).step(bad, [0.1, 0.0, 0.0])
    held = PostureController(VEHICLE, on_bad_sensor="hold").step(bad, [0.1, 0.0, 0.0])
    assert bool(held.held) and np.all(held.qdot == 0.0)


def test_compiled_tick_edge_cases_follow_the_general_path():
    """Review findings: transposed normals are refused (not reinterpreted), the integral term
    restarts when the batch shape changes, options changed after construction are honoured,
    absurd loads do not crash, and iterations < 1 is refused."""
    from hylos.control.jit import compiled_tick

    if compiled_tick() is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    rng = np.random.default_rng(41)
    r = random_reading(rng)
    c = PostureController(VEHICLE, normals="known")
    bad_shape = SensorReading(r.pitch, r.roll, r.q, normals=np.asarray(r.normals).T.copy())
    assert c._compiled_step(bad_shape, np.zeros(3)) is None
    # integral term: one run, then a batch of one; both paths restart it alike
    kw = {"twist_gain": 0.01, "twist_integral_time": 0.3}
    a, b = PostureController(VEHICLE, **kw), PostureController(VEHICLE, **kw)
    b._jit = None
    for reading in (r, random_reading(rng, (1,)), random_reading(rng, (1,))):
        ca, cb = a.step(reading, [0.1, 0.0, 0.0]), b.step(reading, [0.1, 0.0, 0.0])
        np.testing.assert_allclose(ca.qdot, cb.qdot, rtol=0, atol=1e-12)
        np.testing.assert_allclose(ca.twist_rate, cb.twist_rate, rtol=0, atol=1e-14)
    # a law changed after construction is the one used
    a.twist_law = b.twist_law = "two-regime"
    ra = random_reading(rng)
    np.testing.assert_allclose(
        a.step(ra, [0.1, 0.0, 0.0]).qdot, b.step(ra, [0.1, 0.0, 0.0]).qdot, rtol=0, atol=1e-12
    )
    # absurd loads: finite commands, no exception, on both paths
    huge = SensorReading(r.pitch, r.roll, r.q, wheel_forces=np.array([1e300, 0.0, 0.0, 1e300]))
    for ctl in (PostureController(VEHICLE, twist_gain=0.01), b):
        assert np.all(np.isfinite(ctl.step(huge, [0.1, 0.0, 0.0]).qdot))
    with pytest.raises(InvalidParameterError, match="iterations"):
        PostureController(VEHICLE, iterations=0)


def test_hylos_generic_steering_runs_the_compiled_tick_with_the_generic_commands():
    """steering="generic" on Hylos' closed form: the compiled tick applies (its closed-form
    Eq. 23 solves the same Eq. 19, steering and wheel axes being orthogonal) and gives the
    generic reference's command (fast=False) to 1e-9, rigid and controlled, with loads."""
    from hylos.control.jit import compiled_tick

    if compiled_tick() is None:
        pytest.skip("numba not available (HYLOS_JIT=0)")
    v = HylosClosedForm()
    rng = np.random.default_rng(21)
    for trial in range(12):
        moving = v.joint_roles != "wheel"
        q = np.clip(v.q_nominal + rng.uniform(-0.2, 0.2, v.q_nominal.shape) * moving,
                    v.q_lower, v.q_upper)  # fmt: skip
        forces = rng.uniform(10.0, 40.0, 4) if trial % 2 else None
        pitch, roll = rng.uniform(-0.3, 0.3, 2)
        r = SensorReading(np.asarray(pitch), np.asarray(roll), q, wheel_forces=forces)
        v_t = [0.15, rng.normal(0.0, 0.05), rng.normal(0.0, 0.2)]
        mode = ("posture", "none")[trial % 3 == 0]
        fast = PostureController(v, steering="generic", mode=mode)
        assert fast._jit is not None  # the compiled tick applies
        ref = PostureController(v, steering="generic", mode=mode, fast=False)
        a, b = fast.step(r, v_t), ref.step(r, v_t)
        for key in ("qdot", "steering", "p", "pdot", "scale", "twist_rate"):
            np.testing.assert_allclose(getattr(a, key), getattr(b, key), atol=1e-9, err_msg=key)
