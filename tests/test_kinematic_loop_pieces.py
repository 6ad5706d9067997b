"""Pieces of the compiled kinematic loop against the functions they replace.

- ``kinematic_jit_batch.chain_moved``: the chain is recomputed exactly when a chain joint moved
  (a spinning wheel does not move Hylos' chain), and equals the closed form then;
- ``kinematic_jit_batch.chain_samples`` (the logged samples' chains): the chain of each sample
  equals the vehicle's, copied from the previous sample where only the wheels spun;
- ``kinematic_jit_batch.log_geometry``: the logged samples' ground normals and rotations equal
  ``plane_fit.plane_normal`` and ``rotations.platform_to_world``;
- ``kinematic_jit_batch.log_posture``: their postures and ground attitudes equal
  ``vector.posture_from_contacts`` and ``placement.attitude_on_normal``;
- ``kinematic_jit_loop.place_initial``: the initial placement equals the NumPy placement of
  ``KinematicSimulator.initial_state`` on a plane, a profile and a heightfield;
- a simulator reused after a run that went off a heightfield starts with a fresh off-grid
  record (its compiled inputs are reused between runs).
"""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from hylos.control.controller import PostureController
from hylos.errors import InvalidParameterError
from hylos.geometry.plane_fit import plane_normal
from hylos.geometry.rotations import platform_to_world
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.registry import get_vehicle
from hylos.posture.placement import attitude_on_normal
from hylos.posture.vector import posture_from_contacts
from hylos.sim.kinematic import KinematicSimulator
from hylos.sim.kinematic_jit import compiled_kernels
from hylos.terrain.generators import random_rough
from hylos.terrain.plane import PlaneTerrain
from hylos.terrain.profile import two_slopes

VEHICLE = HylosClosedForm()


@pytest.fixture(scope="module")
def kernels():
    k = compiled_kernels()
    if k is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    return k


def _chain_inputs():
    sim = KinematicSimulator(VEHICLE, PlaneTerrain(0.1, 0.0), PostureController(VEHICLE))
    return sim._compiled[0]["chain"]


def test_chain_moved_recomputes_only_when_a_chain_joint_moved(kernels):
    import hylos.sim.kinematic_jit_batch as batch

    chain = _chain_inputs()
    rng = np.random.default_rng(3)
    q = np.broadcast_to(VEHICLE.q_nominal, (2, 4, 4)).copy()
    q[..., :3] += rng.uniform(-0.2, 0.2, (2, 4, 3))
    out = [np.zeros((2, 4, 3)), np.zeros((2, 4, 3)), np.zeros((2, 4, 4, 3))]
    out += [np.zeros((2, 4, 4, 3)), np.zeros((2, 3))]
    work = batch.make_work(4, 0)
    seen = np.full(q.shape, np.nan)

    def call():
        batch.chain_moved(q, seen, *chain, work[0], work[1], work[2], work[3], *out)

    call()
    ref = VEHICLE.chain(q)
    np.testing.assert_allclose(out[0], ref.wheel_center, rtol=0, atol=1e-12)
    np.testing.assert_allclose(out[4], ref.com, rtol=0, atol=1e-12)
    out[0][:] = -7.0  # poisoned: a skipped chain leaves it, a computed one overwrites it
    q[..., 3] += 1.0  # the wheels spin: Hylos' chain does not move
    call()
    assert np.all(out[0] == -7.0)
    q[1, 2, 1] += 0.05  # a knee of run 1 moves: run 1 only is recomputed
    call()
    assert np.all(out[0][0] == -7.0)
    np.testing.assert_allclose(out[0][1], VEHICLE.chain(q[1:]).wheel_center[0], atol=1e-12)


@pytest.mark.parametrize("name", ["hylos", "slider4.xml"])
def test_chain_samples_equal_the_vehicle_chain_and_copy_a_spin(kernels, name):
    import hylos.sim.kinematic_jit_batch as batch

    zoo = Path(__file__).resolve().parent.parent / "examples" / "vehicles"
    v = VEHICLE if name == "hylos" else get_vehicle(str(zoo / name))
    sim = KinematicSimulator(v, PlaneTerrain(0.1, 0.0), PostureController(v))
    chain = sim._compiled[0]["chain"]
    n, k = v.n_legs, v.n_joints
    # the wheel joint of each leg (Hylos' closed form: the fourth), a freely spinning wheel
    spin = [3] * n if chain[0] == 0 else [int(chain[9][i, 1]) for i in range(n)]
    assert chain[0] == 0 or all(chain[9][:, 2] == 1)
    rng = np.random.default_rng(11)
    q = np.broadcast_to(np.asarray(v.q_nominal, dtype=float), (5, n, k)).copy()
    lo, hi = np.asarray(v.q_lower, dtype=float), np.asarray(v.q_upper, dtype=float)
    span = np.where(np.isfinite(hi - lo), hi - lo, 1.0)
    q[0] = np.clip(q[0] + rng.uniform(-0.2, 0.2, (n, k)) * span, lo, hi)
    q[1] = q[0]
    for i in range(n):
        q[1, i, spin[i]] += 0.7  # the wheels spin: the same chain, copied
    q[2] = q[1]
    moved = next(j for j in range(k) if j != spin[0] and hi[0, j] > lo[0, j])
    q[2, 0, moved] = 0.5 * (q[2, 0, moved] + (lo[0, moved] + hi[0, moved]) / 2)  # a joint
    q[3] = q[2]
    q[4] = q[3]
    q[4, 1, moved] = q[4, 1, moved] + 0.25 * (lo[1, moved] - q[4, 1, moved])
    center, sigma, com = np.empty((5, n, 3)), np.empty((5, n, 3)), np.empty((5, 3))
    batch.chain_samples(q, chain, center, sigma, com, batch.make_work(n, chain[5].shape[0]))
    ref = v.chain(q)
    np.testing.assert_allclose(center, ref.wheel_center, rtol=0, atol=1e-12)
    np.testing.assert_allclose(com, ref.com, rtol=0, atol=1e-12)
    np.testing.assert_allclose(sigma, ref.wheel_axis, rtol=0, atol=1e-12)
    assert np.array_equal(center[1], center[0]) and np.array_equal(com[1], com[0])
    assert not np.allclose(center[2], center[1], rtol=0, atol=1e-9)  # the joint moved
    assert not np.allclose(center[4], center[3], rtol=0, atol=1e-9)


def test_log_geometry_equals_plane_normal_and_platform_to_world(kernels):
    rng = np.random.default_rng(5)
    S = 50
    pts = rng.normal(0.0, 0.4, (S, 4, 3))
    pts[..., 2] *= 0.1
    pts[0] = [[0, 0, 0], [1, 0, 0], [0, 1, 0], [1, 1, 0]]  # a square: a repeated eigenvalue
    yaw, pitch, roll = (rng.uniform(-1.0, 1.0, S) for _ in range(3))
    n_g, R, ok = np.empty((S, 3)), np.empty((S, 3, 3)), np.empty(S, dtype=np.bool_)
    kernels["log_geometry"](pts, yaw, pitch, roll, n_g, ok, R)
    ref = plane_normal(pts)
    np.testing.assert_allclose(n_g[ok], ref[ok], rtol=0, atol=1e-12)
    assert ok[1:].all()
    np.testing.assert_allclose(R, platform_to_world(yaw, pitch, roll), rtol=0, atol=1e-15)


@pytest.mark.parametrize("n", [4, 6])
def test_log_posture_equals_posture_from_contacts_and_attitude_on_normal(kernels, n):
    from types import SimpleNamespace

    rng = np.random.default_rng(9)
    S = 40
    r = rng.normal(0.0, 0.3, (S, n, 3))
    yaw, pitch, roll = (rng.uniform(-3.0, 3.0, S) for _ in range(3))
    n_g = rng.normal(0.0, 0.2, (S, 3))
    n_g[:, 2] = 1.0
    n_g /= np.linalg.norm(n_g, axis=-1, keepdims=True)
    n_g[0], yaw[0] = [0.0, -1.0 - 4e-16, 0.0], 0.0  # asin's argument clipped to 1
    p, gp, gr = np.empty((S, 3 + n)), np.empty(S), np.empty(S)
    kernels["log_posture"](r, yaw, pitch, roll, n_g, p, gp, gr)
    np.testing.assert_allclose(
        p, posture_from_contacts(roll, pitch, SimpleNamespace(r=r)), rtol=0, atol=1e-15
    )
    ref_pitch, ref_roll = attitude_on_normal(n_g, yaw)
    np.testing.assert_allclose(gp, ref_pitch, rtol=0, atol=1e-14)
    np.testing.assert_allclose(gr, ref_roll, rtol=0, atol=1e-14)


@pytest.mark.parametrize("terrain_name", ["plane", "profile", "heightfield"])
@pytest.mark.parametrize("contact_model", ["exact", "paper"])
def test_place_initial_equals_the_numpy_placement(kernels, terrain_name, contact_model):
    from hylos.sim.kinematic import KinematicConfig

    terrain = {
        "plane": PlaneTerrain(math.radians(12.0), 0.7),
        "profile": two_slopes(),
        "heightfield": random_rough(4, extent=((-2.0, 3.0), (-2.0, 2.0)), cell=0.05, rms=0.03),
    }[terrain_name]
    cfg = KinematicConfig(contact_model=contact_model)
    states = []
    for compiled in (True, False):
        sim = KinematicSimulator(VEHICLE, terrain, PostureController(VEHICLE), cfg)
        if not compiled:
            sim._compiled = None
        states.append(sim.initial_state([[0.3, 0.2], [1.1, -0.4]], [0.4, -2.0]))
    for name in ("pos", "yaw", "pitch", "roll", "q"):
        np.testing.assert_allclose(
            getattr(states[0], name), getattr(states[1], name), rtol=0, atol=1e-12
        )


def test_a_simulator_reused_after_going_off_a_heightfield(kernels):
    terrain = random_rough(2, extent=((-1.0, 1.5), (-1.0, 1.0)), cell=0.05, rms=0.01)
    sim = KinematicSimulator(VEHICLE, terrain, PostureController(VEHICLE))
    with pytest.raises(InvalidParameterError):
        sim.run(30.0, [0.3, 0.0, 0.0], yaw=0.0)  # drives off the map (+x)
    log = sim.run(0.5, [0.1, 0.0, 0.0], yaw=0.0)  # a short run on the map: no stale record
    assert np.all(np.isfinite(log["position"]))
