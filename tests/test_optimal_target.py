"""The on-line optimal posture target's options (plane model, joint margin, level restart with
hysteresis, rate limit, tilt bound), each against an independent expectation."""

from __future__ import annotations

import math
from types import SimpleNamespace

import numpy as np
import pytest

from hylos.control import OptimalTarget, TargetInput
from hylos.errors import InvalidParameterError
from hylos.geometry.rotations import platform_to_world
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.vehicle import POSTURE
from hylos.posture.optimal import nominal_posture_vector, optimal_posture
from hylos.terrain.plane import PlaneTerrain

VEHICLE = HylosClosedForm()
N = VEHICLE.n_legs


def _input(p, r, normals, pitch=0.0, roll=0.0, time=0.0) -> TargetInput:
    """A TargetInput with what OptimalTarget reads (p, pitch, roll, normals, contact.r)."""
    return TargetInput(
        time=time,
        p=np.asarray(p, dtype=float),
        pitch=np.asarray(pitch, dtype=float),
        roll=np.asarray(roll, dtype=float),
        q=np.broadcast_to(VEHICLE.q_nominal, np.shape(r)[:-2] + VEHICLE.q_nominal.shape).copy(),
        normals=np.asarray(normals, dtype=float),
        contact=SimpleNamespace(r=np.asarray(r, dtype=float)),
        chain=None,
    )


def _flat_input(time=0.0, batch=()):
    """The nominal posture on flat ground, platform level."""
    p0 = nominal_posture_vector(VEHICLE)
    r = np.zeros((N, 3))
    r[:, 0] = p0[3:]
    r[:, 1] = [0.15, -0.15, 0.15, -0.15]
    r[:, 2] = p0[2]
    up = np.tile([0.0, 0.0, 1.0], (N, 1))
    shape = tuple(batch)
    return _input(
        np.broadcast_to(p0, shape + p0.shape).copy(),
        np.broadcast_to(r, shape + r.shape).copy(),
        np.broadcast_to(up, shape + up.shape).copy(),
        np.zeros(shape),
        np.zeros(shape),
        time,
    )


class StubSolver:
    """Stands in for optimal_posture: records each call, answers with a scripted posture."""

    def __init__(self, answer):
        self.answer = answer  # (call dict) -> (p, phi)
        self.calls: list[dict] = []

    def __call__(self, vehicle, terrain, yaw, **kw):
        call = {"terrain": terrain, "yaw": yaw, **kw}
        self.calls.append(call)
        p, phi = self.answer(call)
        return SimpleNamespace(p=np.asarray(p, dtype=float), phi=float(phi))


def _target(answer, **kw) -> tuple[OptimalTarget, StubSolver]:
    t = OptimalTarget(VEHICLE, **kw)
    stub = StubSolver(answer)
    t._solve = stub
    return t, stub


# --- plane model ------------------------------------------------------------------------------
@pytest.mark.parametrize("seed", [0, 1, 2])
def test_contact_fit_plane_is_the_plane_of_the_contact_points(seed):
    rng = np.random.default_rng(seed)
    slope, azimuth = rng.uniform(0.05, 0.6), rng.uniform(-math.pi, math.pi)
    truth = PlaneTerrain(slope, azimuth, z0=-0.3)
    n_true = truth.normal((0.0, 0.0))
    xy = np.array([[0.3, 0.15], [0.3, -0.15], [-0.3, 0.15], [-0.3, -0.15]])
    xy = xy + rng.normal(0.0, 0.03, xy.shape)
    points_world = np.column_stack([xy, truth.height(xy)])  # on the plane, yaw-free frame
    pitch, roll = rng.uniform(-0.3, 0.3, 2)
    R = platform_to_world(0.0, pitch, roll)
    r = points_world @ R  # platform coordinates: r_i = R^T P_i
    vertical = np.tile(R.T @ [0.0, 0.0, 1.0], (N, 1))  # normals in the platform frame
    t, stub = _target(lambda c: (nominal_posture_vector(VEHICLE), 1.0), max_rate=None)
    t(_input(nominal_posture_vector(VEHICLE), r, vertical, pitch, roll))
    seen = stub.calls[0]["terrain"].normal((0.0, 0.0))
    np.testing.assert_allclose(seen, n_true, atol=1e-9)
    # the mean-normal model sees the normals only: level, whatever the heights
    t2, stub2 = _target(lambda c: (nominal_posture_vector(VEHICLE), 1.0), plane="mean-normal")
    t2(_input(nominal_posture_vector(VEHICLE), r, vertical, pitch, roll))
    np.testing.assert_allclose(stub2.calls[0]["terrain"].normal((0.0, 0.0)), [0, 0, 1], atol=1e-9)


# --- joint margin -----------------------------------------------------------------------------
def test_joint_margin_keeps_the_optimum_away_from_the_joint_limits():
    margin = math.radians(10.0)
    free = VEHICLE.role_mask(POSTURE)
    lo, hi = VEHICLE.q_lower[free], VEHICLE.q_upper[free]
    plane = PlaneTerrain(math.radians(20.0), downhill_azimuth=-math.pi / 2)
    bare = optimal_posture(VEHICLE, plane, 0.0, max_iterations=100)
    qb = bare.q[free]
    # without the margin the optimum sits on a limit (the test could fail)
    assert np.min(np.minimum(qb - lo, hi - qb)) < 0.5 * margin
    res = optimal_posture(VEHICLE, plane, 0.0, max_iterations=100, joint_margin=margin)
    q = res.q[free]
    assert np.all(q - lo >= margin - 1e-5) and np.all(hi - q >= margin - 1e-5)
    assert res.phi >= bare.phi - 1e-9  # a smaller workspace cannot do better


def test_target_passes_its_joint_margin_to_the_real_optimiser():
    margin = math.radians(12.0)
    t = OptimalTarget(VEHICLE, joint_margin=margin, max_iterations=40, max_rate=None)
    t(_flat_input())
    free = VEHICLE.role_mask(POSTURE)
    q = t.last_results[0].q[free]
    lo, hi = VEHICLE.q_lower[free], VEHICLE.q_upper[free]
    assert np.all(q - lo >= margin - 1e-5) and np.all(hi - q >= margin - 1e-5)


# --- tilt bound -------------------------------------------------------------------------------
def test_max_tilt_bounds_the_roll_and_pitch_of_the_optimum():
    # a 24 deg side slope: the bare optimum rolls the platform parallel to it (roll ~ slope)
    slope = math.radians(24.0)
    plane = PlaneTerrain(slope, downhill_azimuth=-math.pi / 2)
    free = optimal_posture(VEHICLE, plane, 0.0, max_iterations=60, joint_margin=0.17)
    assert abs(free.p[0]) > math.radians(16.0)
    cap = math.radians(10.0)
    t = OptimalTarget(VEHICLE, max_tilt=cap, max_iterations=60, max_rate=None)
    n_world = plane.normal((0.0, 0.0))
    xy = np.array([[0.3, 0.15], [0.3, -0.15], [-0.3, 0.15], [-0.3, -0.15]])
    r = np.column_stack([xy, plane.height(xy) - 0.25])
    out = t(_input(nominal_posture_vector(VEHICLE), r, np.tile(n_world, (N, 1))))
    assert abs(out[0]) <= cap + 1e-9 and abs(out[1]) <= cap + 1e-9


# --- level restart and hysteresis -------------------------------------------------------------
LEVEL = nominal_posture_vector(VEHICLE)
P_WARM = LEVEL + np.array([0.2, 0.0, 0.05, 0.0, 0.0, 0.0, 0.0])  # the "rolled" branch
P_LEVEL = LEVEL + np.array([0.0, 0.0, -0.01, 0.0, 0.0, 0.0, 0.0])  # the level branch


@pytest.mark.parametrize(
    ("ratio", "switch"), [(0.99, False), (0.981, False), (0.979, True), (0.5, True)]
)
def test_level_seed_is_taken_only_beyond_the_hysteresis(ratio, switch):
    phi_warm = 10.0

    def answer(call):
        x0 = call["x0"]
        if x0 is not None and np.allclose(x0, LEVEL):
            return P_LEVEL, ratio * phi_warm
        return P_WARM, phi_warm

    t, stub = _target(answer, level_restart=True, switch_hysteresis=0.02, max_rate=None)
    first = t(_flat_input(0.0))
    assert len(stub.calls) == 1 and stub.calls[0]["x0"] is None  # cold: one solve
    np.testing.assert_allclose(first, P_WARM)
    second = t(_flat_input(0.1))
    seeds = [c["x0"] for c in stub.calls[1:]]
    assert len(seeds) == 2 and np.allclose(seeds[0], P_WARM) and np.allclose(seeds[1], LEVEL)
    np.testing.assert_allclose(second, P_LEVEL if switch else P_WARM)
    assert t.switches == {0: int(switch)}
    t(_flat_input(0.2))  # the next warm start is the answer taken
    np.testing.assert_allclose(stub.calls[3]["x0"], P_LEVEL if switch else P_WARM)


def test_without_level_restart_one_solve_per_tick():
    t, stub = _target(lambda c: (LEVEL, 1.0), level_restart=False, max_rate=None)
    for k in range(3):
        t(_flat_input(0.1 * k))
    assert len(stub.calls) == 3


# --- rate limit -------------------------------------------------------------------------------
def test_rate_limit_bounds_each_step_by_rate_times_elapsed_time():
    rng = np.random.default_rng(7)
    rate = np.array([0.2, 0.3, 0.05, 0.08])
    bound = np.concatenate([rate[:3], np.full(N, rate[3])])
    t, _ = _target(
        lambda c: (LEVEL + rng.normal(0.0, 0.05, LEVEL.shape), 1.0), max_rate=tuple(rate)
    )
    inp = _flat_input(0.0)
    measured = inp.p.copy()
    prev = t(inp)
    np.testing.assert_allclose(prev, measured)  # starts where the robot is
    time = 0.0
    reached = 0
    for _ in range(60):
        dt = rng.uniform(0.02, 0.2)
        time += dt
        out = t(_flat_input(time))
        step = np.abs(out - prev)
        assert np.all(step <= bound * dt + 1e-12)
        reached += int(np.any(np.isclose(step, bound * dt)))
        prev = out
    assert reached > 10  # the limit is active, not an idle output
    # a target within reach is followed exactly
    t2, _ = _target(lambda c: (LEVEL + 1e-4, 1.0), max_rate=tuple(rate))
    t2(_flat_input(0.0))
    np.testing.assert_allclose(t2(_flat_input(0.1)), LEVEL + 1e-4)


def test_no_rate_limit_returns_the_optimum():
    t, _ = _target(lambda c: (P_WARM, 1.0), max_rate=None)
    np.testing.assert_allclose(t(_flat_input(0.0)), P_WARM)


# --- state: reset and batches -----------------------------------------------------------------
def test_reset_starts_cold_and_batch_runs_keep_their_own_state():
    counter = {"k": 0}

    def answer(call):
        counter["k"] += 1
        return LEVEL + 0.001 * counter["k"], 1.0

    t, stub = _target(answer, max_rate=(1.0, 1.0, 1.0, 1.0))
    out1 = t(_flat_input(0.0, batch=(2,)))
    assert [c["x0"] for c in stub.calls] == [None, None]
    out2 = t(_flat_input(0.1, batch=(2,)))
    np.testing.assert_allclose(stub.calls[2]["x0"], LEVEL + 0.001)  # run 0's own answer
    np.testing.assert_allclose(stub.calls[3]["x0"], LEVEL + 0.002)  # run 1's own answer
    assert out1.shape == out2.shape == (2, 3 + N)
    t.reset()
    inp = _flat_input(5.0, batch=(2,))
    out3 = t(inp)
    assert stub.calls[4]["x0"] is None and stub.calls[5]["x0"] is None
    np.testing.assert_allclose(out3, inp.p)  # the rate limit restarts from the measured p


# --- bad options ------------------------------------------------------------------------------
@pytest.mark.parametrize(
    ("kw", "match"),
    [
        ({"plane": "mean"}, "plane"),
        ({"joint_margin": -0.1}, "joint_margin"),
        ({"joint_margin": float("nan")}, "joint_margin"),
        ({"joint_margin": math.radians(60.0)}, "joint_margin"),
        ({"switch_hysteresis": 1.0}, "switch_hysteresis"),
        ({"switch_hysteresis": -0.01}, "switch_hysteresis"),
        ({"level_restart": 1}, "level_restart"),
        ({"max_rate": (0.1, 0.1, 0.1)}, "max_rate"),
        ({"max_rate": (0.1, 0.0, 0.1, 0.1)}, "max_rate"),
        ({"max_rate": (0.1, 0.1, float("inf"), 0.1)}, "max_rate"),
        ({"max_rate": "fast"}, "max_rate"),
        ({"max_tilt": 0.0}, "max_tilt"),
        ({"max_tilt": 2.0}, "max_tilt"),
        ({"max_iterations": 0}, "max_iterations"),
        ({"options": {"joint_margin": 0.1}}, "joint_margin"),
        ({"options": {"bounds": ([0] * 7, [1] * 7)}}, "bounds"),
    ],
)
def test_bad_options_raise(kw, match):
    with pytest.raises(InvalidParameterError, match=match):
        OptimalTarget(VEHICLE, **kw)


def test_optimal_posture_rejects_a_bad_joint_margin():
    with pytest.raises(InvalidParameterError, match="joint_margin"):
        optimal_posture(VEHICLE, PlaneTerrain(0.0), joint_margin=-0.01)
    with pytest.raises(InvalidParameterError, match="half the narrowest"):
        optimal_posture(VEHICLE, PlaneTerrain(0.0), joint_margin=math.radians(50.0))
