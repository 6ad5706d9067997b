"""The guard's compiled placements and batched clearance search (hylos.control.guard_jit,
hylos.control.guard_reach) against the reference functions, and the fast guard against the
reference guard (``GuardedTarget(fast=False)``) tick by tick on drives: the same decisions
(guarded, adapted, reverted, the reasons) and the same targets."""

from __future__ import annotations

import math
import warnings

import numpy as np
import pytest

from hylos.control.controller import PostureController, SensorReading
from hylos.control.ground_plane import plane_of_normal
from hylos.control.guard import GuardedTarget
from hylos.control.guard_jit import OFF_GROUND, PLACED, compiled_placement, placed_on_plane
from hylos.control.guard_reach import reachable_on_plane
from hylos.control.targets import FixedTarget, SuboptimalTarget, nominal_posture
from hylos.errors import UnreachablePostureError, WheelsOffGroundError
from hylos.model.registry import get_vehicle
from hylos.model.vehicle import POSTURE
from hylos.posture.placement import place_on_terrain
from hylos.posture.suboptimal_reach import reachable_posture
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain.plane import PlaneTerrain
from hylos.terrain.profile import two_slopes

compiled = pytest.mark.skipif(compiled_placement() is None, reason="HYLOS_JIT=0 (no numba)")


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


@compiled
@pytest.mark.parametrize("name", ["quadruped", "examples/vehicles/rover6.urdf"])
def test_placement_on_a_plane_equals_place_on_terrain(name):
    v = get_vehicle(name)
    rng = np.random.default_rng(3)
    posture = v.role_mask(POSTURE)
    placed_any = off_any = False
    for trial in range(12):
        plane = plane_of_normal(_unit([*rng.uniform(-0.3, 0.3, 2), 1.0]))
        # half the trials: a symmetric change (fits a plane), half: one leg only (does not)
        q = v.q_nominal.copy()
        if trial % 2:
            q[0] = np.clip(q[0] + 0.2 * posture[0], v.q_lower[0], v.q_upper[0])
        status, x, r = placed_on_plane(v, v.chain(q), plane)
        try:
            pose = place_on_terrain(v, q, plane, (0.0, 0.0), 0.0)
        except WheelsOffGroundError:
            assert status == OFF_GROUND
            off_any = True
            continue
        assert status == PLACED
        placed_any = True
        np.testing.assert_allclose(x, [pose.position[2], pose.pitch, pose.roll], atol=1e-9)
    assert placed_any and off_any  # both outcomes were compared


@compiled
@pytest.mark.parametrize("slope_deg", [0.0, 12.0, 15.0])
def test_batched_clearance_search_equals_reachable_posture(slope_deg, tmp_path):
    from test_suboptimal_clearance import write_vehicle

    v = get_vehicle(str(write_vehicle(tmp_path)))
    xn, zg = nominal_posture(v)
    p = np.concatenate([[0.0, 0.0, zg], xn])  # the level sub-optimal posture (pitch 0)
    plane = PlaneTerrain(slope=math.radians(slope_deg), downhill_azimuth=math.pi / 2)
    for z_first in (None, float(p[2]) * 0.9):
        try:
            ref = reachable_posture(v, p, plane, (0.0, 0.0), 0.0, z_first=z_first)
        except UnreachablePostureError as exc:
            with pytest.raises(UnreachablePostureError, match=str(exc)[:40]):
                reachable_on_plane(v, p, plane, z_first)
            continue
        q, position, z = reachable_on_plane(v, p, plane, z_first)
        assert z == ref.p[2]
        np.testing.assert_allclose(q, ref.q, atol=1e-12)
        np.testing.assert_allclose(position, ref.pose.position, atol=1e-12)


@compiled
@pytest.mark.parametrize("name", ["quadruped", "examples/vehicles/slider4.xml"])
def test_compiled_clearance_search_equals_reachable_posture_on_zoo_planes(name):
    """The one-call search (guard_reach.reach_kernel) against the reference on planes of both
    lateral signs (a symmetric vehicle's mirrored problem and the direct one), with and
    without a last clearance, at the level and a pitched target."""
    from hylos.posture.newton import mirror_of

    v = get_vehicle(name)
    assert mirror_of(v) is not None  # both vehicles are left/right symmetric: both branches
    xn, zg = nominal_posture(v)
    compared = raised = 0
    for slope_deg, azimuth in [(0.0, 0.0), (8.0, 1.0), (15.0, -1.2), (25.0, 2.5), (30.0, 0.3)]:
        plane = PlaneTerrain(slope=math.radians(slope_deg), downhill_azimuth=azimuth)
        for pitch, z_first in [(0.0, None), (0.1, zg * 0.9), (0.0, zg * 1.2)]:
            p = np.concatenate([[0.0, pitch, zg], xn])
            try:
                ref = reachable_posture(v, p, plane, (0.0, 0.0), 0.0, z_first=z_first)
            except UnreachablePostureError as exc:
                with pytest.raises(UnreachablePostureError, match=str(exc)[:40]):
                    reachable_on_plane(v, p, plane, z_first)
                raised += 1
                continue
            q, position, z = reachable_on_plane(v, p, plane, z_first)
            assert z == ref.p[2]
            np.testing.assert_allclose(q, ref.q, atol=1e-12)
            np.testing.assert_allclose(position, ref.pose.position, atol=1e-12)
            compared += 1
    assert compared >= 6  # most cases realise a clearance (the others raise, compared too)


class _Recorder:
    """A pass-through target that keeps every input and output (to replay a drive)."""

    name = "recorder"

    def __init__(self, inner):
        self.inner, self.inputs = inner, []

    def __call__(self, inp):
        self.inputs.append(inp)
        return self.inner(inp)


def _drive(v, target, terrain, duration, yaw):
    guard = GuardedTarget(v, target)
    rec = _Recorder(guard)
    ctl = PostureController(v, target=rec, guard=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        KinematicSimulator(v, terrain, ctl).run(duration, [0.15, 0.0, 0.0], yaw=yaw)
    return rec.inputs


def _replay_both(v, make_target, inputs):
    """Both guards tick by tick on the same inputs: their state after every tick."""
    fast = GuardedTarget(v, make_target())
    ref = GuardedTarget(v, make_target(), fast=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for inp in inputs:
            a, b = fast(inp), ref(inp)
            np.testing.assert_allclose(a, b, atol=1e-9, rtol=0)
            assert fast.guarded_ticks == ref.guarded_ticks
            assert fast.adapted_ticks == ref.adapted_ticks
            assert fast.last_reason == ref.last_reason
            assert fast.reverted == ref.reverted
    return fast


@compiled
def test_fast_guard_equals_reference_while_adapting_the_clearance(tmp_path):
    from test_suboptimal_clearance import write_vehicle

    v = get_vehicle(str(write_vehicle(tmp_path)))
    plane = PlaneTerrain(slope=math.radians(12.0))

    def make():
        return SuboptimalTarget.for_vehicle(v)

    inputs = _drive(v, make(), plane, 2.0, math.pi / 2)  # across the slope
    fast = _replay_both(v, make, inputs)
    assert fast.adapted_ticks > 10  # the case this drive is about


def test_the_adapted_clearance_is_the_target_followed(tmp_path):
    """A target moved to a reachable clearance (no reason: not guarded) is what the guard
    returns: its z_g is the adapted one (it was computed, counted, then discarded: the
    controller followed the unreachable nominal clearance)."""
    from hylos.posture.vector import Z_G
    from test_suboptimal_clearance import write_vehicle

    v = get_vehicle(str(write_vehicle(tmp_path)))
    plane = PlaneTerrain(slope=math.radians(12.0))
    inputs = _drive(v, SuboptimalTarget.for_vehicle(v), plane, 1.0, math.pi / 2)
    for fast in (True, False):
        guard = GuardedTarget(v, SuboptimalTarget.for_vehicle(v), fast=fast)
        nominal_z = SuboptimalTarget.for_vehicle(v).z_g
        for inp in inputs:
            before = guard.adapted_ticks
            p = np.ravel(guard(inp))
            if guard.adapted_ticks > before:  # adapted this tick
                assert abs(p[Z_G] - nominal_z) > 1e-6
                assert p[Z_G] == guard._z_last[0]
        assert guard.adapted_ticks > 5 and guard.guarded_ticks == 0


@compiled
def test_fast_guard_equals_reference_on_two_slopes():
    v = get_vehicle("quadruped")

    def make():
        return SuboptimalTarget.for_vehicle(v)

    _replay_both(v, make, _drive(v, make(), two_slopes(), 3.0, math.radians(38.0)))


@compiled
def test_fast_guard_equals_reference_when_it_keeps_the_rigid_posture():
    v = get_vehicle("quadruped")
    x = 0.05  # wheels drawn in under the body: worse than rigid on a climb

    def make():
        return FixedTarget(np.array([0.0, 0.26, -0.36, x, x, -x, -x]))

    fast = _replay_both(v, make, _drive(v, make(), PlaneTerrain(0.26), 1.0, 0.0))
    assert fast.guarded_ticks > 0


@compiled
def test_fast_guard_equals_reference_when_the_reached_posture_reverts():
    v = get_vehicle("quadruped")
    bad = v.q_nominal.copy()
    bad[:2, 1] += 0.5
    bad[2:, 1] -= 0.5
    readings = [
        SensorReading(pitch=0.0, roll=0.0, q=v.q_nominal.copy()),
        SensorReading(pitch=0.0, roll=0.0, q=bad),
        SensorReading(pitch=0.0, roll=-0.26, q=v.q_nominal.copy()),
    ]
    rec = _Recorder(GuardedTarget(v, SuboptimalTarget.for_vehicle(v)))
    ctl = PostureController(v, target=rec, guard=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for r in readings:
            ctl.step(r, [0.0, 0.0, 0.0])
    fast = _replay_both(v, lambda: SuboptimalTarget.for_vehicle(v), rec.inputs)
    assert set(fast.reverted) == {0}


@compiled
@pytest.mark.parametrize("name", ["quadruped", "examples/vehicles/rover6.urdf", "threejoint"])
def test_far_from_singular_on_the_compiled_chain_equals_the_reference(name, tmp_path):
    from hylos.control.guard_reach import _far_from_singular
    from hylos.posture.suboptimal_reach import far_from_singular

    if name == "threejoint":  # abduction + hip + knee: its knees can be straightened
        from vehicle_files import three_joint_mjcf

        path = tmp_path / "threejoint.xml"
        path.write_text(three_joint_mjcf(0.5, -1.0))
        name = str(path)
    v = get_vehicle(name)
    rng = np.random.default_rng(8)
    lo, hi = np.nan_to_num(v.q_lower, neginf=-3.0), np.nan_to_num(v.q_upper, posinf=3.0)
    seen = set()
    for trial in range(40):
        q = np.clip(v.q_nominal + rng.uniform(-1.5, 1.5, v.q_nominal.shape), lo, hi)
        if trial % 4 == 0:
            q = np.where(v.role_mask(POSTURE), np.clip(0.0, lo, hi), v.q_nominal)  # stretched
        expected = far_from_singular(v, q)
        assert _far_from_singular(v, q) == expected
        seen.add(expected)
    assert True in seen
    if "threejoint" in name:
        assert False in seen  # both outcomes compared


@compiled
def test_compiled_search_leaves_a_rank_deficient_vehicle_to_the_reference(tmp_path):
    """One pitch hip per leg cannot level on 20 deg: the reference's clearance search falls
    back to the most level configuration (hylos.posture.joint_space_level); the compiled one
    returns None there, so the guard runs the reference, never an error the reference does
    not raise."""
    from test_joint_space import _urdf

    legs = [
        ("front_left", 0.25, 0.24, 1), ("front_right", 0.25, -0.24, 1),
        ("rear_left", -0.25, 0.24, -1), ("rear_right", -0.25, -0.24, -1),
    ]  # fmt: skip
    path = tmp_path / "hips4.urdf"
    path.write_text(_urdf("hips4", legs, 12.0, 0.08, 0.8))
    v = get_vehicle(path)
    xn, zg = nominal_posture(v)
    p = np.concatenate([[0.0, 0.0, zg], xn])
    plane = PlaneTerrain(slope=math.radians(20.0), downhill_azimuth=0.0)
    ref = reachable_posture(v, p, plane, (0.0, 0.0), 0.0)  # the fallback: no raise
    assert ref.q is not None
    assert reachable_on_plane(v, p, plane) is None
    flat = reachable_on_plane(v, p, PlaneTerrain(0.0))  # level ground: realisable, compiled
    assert flat is not None
    ref_flat = reachable_posture(v, p, PlaneTerrain(0.0), (0.0, 0.0), 0.0)
    np.testing.assert_allclose(flat[0], ref_flat.q, atol=1e-12)
