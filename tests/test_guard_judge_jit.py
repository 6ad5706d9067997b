"""The guard's compiled judge (hylos.control.guard_judge_jit, guard_judge) against the Python
guard (``_judge`` with its compiled pieces, and ``fast=False``, the readable functions) tick by
tick on recorded drives of the quadruped and slider4 on a plane, a two-slope profile and
heightmaps (one rough enough that the guard refuses the target) and on made-up ticks: the same
decisions, reasons, counts and reversions, the same p and configurations to 1e-9; and its
pieces (plane fit, plane problem, buried joints, placeholder constants) against theirs. With
``HYLOS_JIT=0`` the kernel runs interpreted (a subprocess)."""

from __future__ import annotations

import math
import os
import subprocess
import sys
import warnings

import numpy as np
import pytest

from hylos.control import guard_judge as gj
from hylos.control.controller import PostureController
from hylos.control.ground_plane import fit_plane_normal, plane_of_normal
from hylos.control.guard import ACCEPT, KEPT_REVERTED, TILTED, GuardedTarget
from hylos.control.guard_reach import _constants, _plane_problem
from hylos.control.targets import SuboptimalTarget, nominal_posture
from hylos.geometry.plane_fit import plane_normal_into
from hylos.geometry.rotations import platform_to_world
from hylos.model.registry import get_vehicle
from hylos.model.vehicle import INERT, WHEEL
from hylos.posture.ground_check import BURIED_TOLERANCE, buried_joints
from hylos.posture.ground_check_jit import buried_into
from hylos.posture.vector import PITCH, ROLL, X_FIRST
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain.generators import random_rough
from hylos.terrain.plane import PlaneTerrain
from hylos.terrain.profile import two_slopes

compiled = pytest.mark.skipif(gj.compiled_judge_kernel() is None, reason="HYLOS_JIT=0 (no numba)")
VEHICLES = ["quadruped", "examples/vehicles/slider4.xml"]


def _unit(v) -> np.ndarray:
    v = np.asarray(v, dtype=float)
    return v / np.linalg.norm(v)


def test_closed_form_plane_fit_equals_the_svd_normal():
    """The kernel's plane fit (plane_normal_into) is fit_plane_normal's SVD normal to
    rounding (here within 6.2e-11), on planar and on rough sets of four to six points."""
    rng = np.random.default_rng(11)
    for trial in range(400):
        n_pts = 4 + trial % 3
        xy = rng.uniform(-0.4, 0.4, (n_pts, 2))
        normal = _unit([*rng.uniform(-0.5, 0.5, 2), 1.0])
        z = -(xy @ normal[:2]) / normal[2] + rng.normal(0.0, 0.03 * (trial % 2), n_pts)
        pts = np.column_stack([xy, z])
        out = np.zeros(3)
        assert plane_normal_into(pts, out)
        np.testing.assert_allclose(out, fit_plane_normal(pts), atol=1e-10, rtol=0)


def _numpy_plane_problem(vehicle, consts, p, plane):
    """The plane problem of guard_reach as NumPy wrote it (newton._newton_on_planes' set-up):
    the loops of plane_problem_into must give the same bits."""
    from hylos.posture.newton import NORMAL_GRID

    n_w = plane.normal(np.zeros(2))
    R = platform_to_world(0.0, p[PITCH], p[ROLL])
    n_p = np.einsum("...ji,...j->...i", R[None], n_w[None])
    mirror = consts["mirror"]
    flip = mirror is not None and bool(n_p[0, 1] > 0)
    pb, q_start, n_c = np.array(p), np.array(consts["start"]), np.array(n_p)
    if flip:
        sigma, sign = mirror
        pb[X_FIRST:] = p[X_FIRST + sigma]
        q_start = sign[sigma] * q_start[sigma]
        n_c[:, 1] = -n_p[:, 1]
    n_c = np.round(n_c * NORMAL_GRID) / NORMAL_GRID
    return pb, flip, q_start, n_c / np.linalg.norm(n_c, axis=-1, keepdims=True)


@pytest.mark.parametrize("name", [*VEHICLES, "examples/vehicles/rover6.urdf"])
def test_placeholder_constants_have_the_judge_constants_types(name):
    """A compiled loop passes placeholder_constants() where the judge does not apply: the
    same numba type as every vehicle's constants, so that it compiles once."""
    numba = pytest.importorskip("numba")
    v = get_vehicle(name)
    consts = gj.judge_constants(GuardedTarget(v, SuboptimalTarget.for_vehicle(v)))
    assert consts is not None
    assert numba.typeof(gj.placeholder_constants()) == numba.typeof(consts)


def test_run_state_reads_the_guards_state():
    v = get_vehicle("quadruped")
    guard = GuardedTarget(v, SuboptimalTarget.for_vehicle(v))
    guard.reverted[1], guard._z_last[0], guard.adopted = "why", -0.3, {0}
    guard.rigid_shortfall[1] = (0.01, 0.02)
    state = gj.judge_state(guard, 2)
    np.testing.assert_array_equal(state, [[0, 1, -0.3, 1, 0, 0], [1, 0, 0, 0, 0.01, 0.02]])


@pytest.mark.parametrize("name", [*VEHICLES, "examples/vehicles/rover6.urdf"])
def test_plane_problem_in_loops_is_the_numpy_one_bit_for_bit(name):
    v = get_vehicle(name)
    consts = _constants(v)
    if consts is None:
        pytest.skip("no compiled Newton for this vehicle (HYLOS_JIT=0)")
    xn, zg = nominal_posture(v)
    rng = np.random.default_rng(5)
    flips = set()
    for _ in range(300):
        plane = plane_of_normal(_unit([*rng.uniform(-0.4, 0.4, 2), 1.0]))
        p = np.concatenate(
            [rng.uniform(-0.2, 0.2, 2), [zg], xn + rng.uniform(-0.01, 0.01, xn.size)]
        )
        pb, problem = _plane_problem(v, consts, p, plane)
        ref_pb, flip, q_start, n_c = _numpy_plane_problem(v, consts, p, plane)
        assert problem[1] == flip
        assert np.array_equal(pb, ref_pb)
        assert np.array_equal(problem[4], q_start)
        assert np.array_equal(problem[0], n_c)
        flips.add(flip)
    assert flips == {True, False} or consts["mirror"] is None  # both branches compared


@pytest.mark.parametrize("name", VEHICLES)
def test_buried_joints_in_loops_equal_the_reference(name):
    v = get_vehicle(name)
    rng = np.random.default_rng(2)
    check = ~(v.role_mask(WHEEL) | v.role_mask(INERT))
    names = [nm for leg in v.joint_names for nm in leg]
    ids = {nm: i for i, nm in reversed(list(enumerate(names)))}
    name_id = np.array([ids[nm] for nm in names], dtype=np.int64).reshape(v.q_nominal.shape)
    n, k = v.q_nominal.shape
    found = 0
    for _ in range(60):
        plane = plane_of_normal(_unit([*rng.uniform(-0.4, 0.4, 2), 1.0]))
        q = np.clip(v.q_nominal + rng.uniform(-0.5, 0.5, (n, k)), v.q_lower, v.q_upper)
        R = platform_to_world(0.0, *rng.uniform(-0.3, 0.3, 2))
        position = np.array([0.0, 0.0, rng.uniform(0.0, 0.3)])  # low: some joints buried
        ref = buried_joints(v, q, position, R, plane)
        out = np.zeros(3)
        count = buried_into(
            np.ascontiguousarray(v.chain(q).joint_anchor), position, R, plane._gradient, check,
            name_id, BURIED_TOLERANCE, np.zeros(n * k, dtype=np.int64), np.zeros(n * k), out,
        )  # fmt: skip
        assert count == len(ref)
        if ref:
            found += 1
            assert v.joint_names[int(out[0])][int(out[1])] == ref[0][0]
            assert out[2] == pytest.approx(ref[0][1], abs=1e-12)
    assert 5 <= found < 60  # both outcomes compared


def _drive(v, terrain, duration, yaw, start=(0.0, 0.0)):
    from test_guard_fast import _Recorder

    rec = _Recorder(GuardedTarget(v, SuboptimalTarget.for_vehicle(v)))
    ctl = PostureController(v, target=rec, guard=False)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        KinematicSimulator(v, terrain, ctl).run(duration, [0.15, 0.0, 0.0], yaw=yaw, xy=start)
    return rec.inputs


def _counting_guard(v, **kw):
    """A fast guard whose compiled judge records each decision code."""
    guard = GuardedTarget(v, SuboptimalTarget.for_vehicle(v), **kw)
    assert gj.compiled_judge(guard) is not None
    consts, kernel, codes = gj.judge_constants(guard), gj.compiled_judge_kernel(), []

    def counting(*args):
        codes.append(kernel(*args))
        return codes[-1]

    def judge(p_star, q, r, pitch, roll, run):
        return gj.judge_run(guard, consts, counting, p_star, q, r, pitch, roll, run)

    guard.__dict__["_compiled_judge"] = (guard.__dict__["_compiled_judge"][0], judge)
    return guard, codes


def _python_guard(v, readable: bool, **kw):
    """The guard of ``_judge`` in Python: the readable functions (``fast=False``) or the
    compiled placements, clearance search and criteria it calls (tests/test_guard_fast.py:
    the same decisions), without the compiled judge."""
    guard = GuardedTarget(v, SuboptimalTarget.for_vehicle(v), fast=not readable, **kw)
    gj.compiled_judge(guard)
    guard.__dict__["_compiled_judge"] = (guard.__dict__["_compiled_judge"][0], None)
    return guard


def _replay(v, inputs, readable=False):
    """The compiled judge and the Python guard on the same inputs, compared after every tick;
    returns the compiled guard and its decision codes."""
    fast, codes = _counting_guard(v)
    ref = _python_guard(v, readable)
    with warnings.catch_warnings():
        warnings.simplefilter("ignore", RuntimeWarning)
        for inp in inputs:
            a, b = fast(inp), ref(inp)
            np.testing.assert_allclose(a, b, atol=1e-9, rtol=0)
            np.testing.assert_allclose(fast.configuration, ref.configuration, atol=1e-9, rtol=0)
            assert (fast.ticks, fast.guarded_ticks) == (ref.ticks, ref.guarded_ticks)
            assert fast.adapted_ticks == ref.adapted_ticks
            assert fast.last_reason == ref.last_reason
            assert fast.reverted == ref.reverted and fast.adopted == ref.adopted
            assert fast._z_last.keys() == ref._z_last.keys()
            assert fast.rigid_shortfall.keys() == ref.rigid_shortfall.keys()
            for run, shortfall in ref.rigid_shortfall.items():
                np.testing.assert_allclose(fast.rigid_shortfall[run], shortfall, atol=1e-9)
            for run, (_, normal, m_r) in ref.reference.items():
                np.testing.assert_allclose(fast.reference[run][1], normal, atol=1e-12)
                assert fast.reference[run][2] == pytest.approx(m_r, abs=1e-9)
    assert len(codes) == len(inputs)
    assert codes.count(gj.FALLBACK) <= len(codes) // 20  # the kernel decided (almost) all
    return fast, codes


TERRAINS = {
    "plane": (lambda: PlaneTerrain(math.radians(10.0)), 0.0, (0.0, 0.0)),
    "profile": (lambda: two_slopes(), math.radians(38.0), (0.0, 0.0)),
    "heightmap": (
        lambda: random_rough(2, extent=((-1.0, 3.0), (-1.5, 1.5)), rms=0.015),
        0.0,
        (0.0, 0.0),
    ),
}


@compiled
def test_compiled_judge_equals_the_readable_guard():
    """Against ``fast=False`` (the readable placements, search and criteria; ~1 s a tick)."""
    v = get_vehicle("quadruped")
    inputs = _drive(v, PlaneTerrain(math.radians(12.0)), 0.5, 1.0)
    _replay(v, inputs, readable=True)


@compiled
@pytest.mark.parametrize("name", VEHICLES)
@pytest.mark.parametrize("terrain", sorted(TERRAINS))
def test_compiled_judge_equals_the_reference_guard_on_drives(name, terrain):
    v = get_vehicle(name)
    make, yaw, start = TERRAINS[terrain]
    inputs = _drive(v, make(), 2.0, yaw, start)
    _, codes = _replay(v, inputs)
    assert codes.count(ACCEPT) > 0  # the target followed (the common case) was compared


ROUGH = {  # (seed, rms, correlation length): the guard refuses the target on some ticks
    "quadruped": (5, 0.06, 0.25),
    "examples/vehicles/slider4.xml": (4, 0.04, 0.25),
}


@compiled
@pytest.mark.parametrize("name", VEHICLES)
def test_compiled_judge_equals_the_reference_where_the_guard_refuses(name):
    """A rough heightmap: the contacts off any plane, the guard keeps the rigid posture on
    some ticks: those decisions and their reasons are compared too."""
    v = get_vehicle(name)
    seed, rms, length = ROUGH[name]
    rough = random_rough(
        seed, extent=((-1.0, 3.0), (-1.5, 1.5)), rms=rms, correlation_length=length
    )
    inputs = _drive(v, rough, 3.0, 0.0)
    fast, codes = _replay(v, inputs)
    assert fast.guarded_ticks > 0 and fast.last_reason
    assert any(c >= KEPT_REVERTED for c in codes)


@compiled
@pytest.mark.parametrize("name", VEHICLES)
def test_compiled_judge_equals_the_reference_on_made_up_ticks(name):
    """Ticks made up to reach most decisions: the rigid posture's contacts on planes of many
    slopes and headings, measured configurations away from the nominal after a first tick at
    it (the reached posture worse: the run reverts, then stays reverted), targets rolled,
    pitched, low or high (worse m_s or rho_max, not realisable)."""
    v = get_vehicle(name)
    xn, zg = nominal_posture(v)
    rng = np.random.default_rng(8)
    n, k = v.q_nominal.shape
    codes = []
    for trial in range(60):
        slope, azimuth = math.radians(rng.uniform(0.0, 25.0)), rng.uniform(-math.pi, math.pi)
        plane = PlaneTerrain(slope, azimuth)
        ref = _python_guard(v, readable=False)
        _, _, pitch, roll, r = ref._place(v.q_nominal, plane)
        scale = (0.0, 0.3, 0.0, 0.05)[trial % 4]
        q = np.clip(v.q_nominal + scale * rng.uniform(-1, 1, (n, k)), v.q_lower, v.q_upper)
        if trial % 4 == 2:  # measured: a rolled and pitched posture realised on this plane
            bent = np.concatenate([rng.uniform(-0.3, 0.3, 2), [zg], xn])
            realised = ref._target_on(bent, plane, 0)
            q = q if isinstance(realised, Exception) else realised[0]
        p = np.concatenate([rng.uniform(-0.4, 0.4, 2) * (trial % 2), [zg], xn])
        p[2] = zg * rng.choice([1.0, 0.6, 0.8, 1.3])
        fast, seen = _counting_guard(v)
        for q_m in (v.q_nominal, q, q):  # adopted (or not), reverted (or not), stays so
            a = fast._compiled_judge[1](p, q_m, r, pitch, roll, 0)
            b = ref._judge(p, q_m, r, pitch, roll, 0)
            np.testing.assert_allclose(a[0], b[0], atol=1e-9, rtol=0)
            np.testing.assert_allclose(a[2], b[2], atol=1e-9, rtol=0)
            assert a[1] == b[1]
            assert fast.reverted == ref.reverted and fast.adapted_ticks == ref.adapted_ticks
            assert fast.adopted == ref.adopted
            assert fast.rigid_shortfall.keys() == ref.rigid_shortfall.keys()
        codes += seen
    assert gj.FALLBACK not in codes
    assert len(set(codes)) >= 4, sorted(set(codes))  # several decisions compared


@compiled
def test_compiled_judge_equals_the_reference_on_steering_axes_near_the_ground():
    """quad_steer with a steering-tilt limit of 3 deg: a level target on a slope tilts the
    steering axes from the ground normal by the slope (the rigid posture: ~0), so the guard
    refuses it by the tilt rule (TILTED), the same reason as the reference."""
    v = get_vehicle("examples/vehicles/quad_steer.xml")
    xn, zg = nominal_posture(v)
    rng = np.random.default_rng(4)
    codes, limit = [], math.radians(3.0)
    for _ in range(12):
        plane = PlaneTerrain(math.radians(rng.uniform(4.0, 15.0)), rng.uniform(-math.pi, math.pi))
        ref = _python_guard(v, readable=False, max_steer_tilt=limit)
        fast, seen = _counting_guard(v, max_steer_tilt=limit)
        _, _, pitch, roll, r = ref._place(v.q_nominal, plane)
        p = np.concatenate([[0.0, 0.0, zg], xn])
        a = fast._compiled_judge[1](p, v.q_nominal, r, pitch, roll, 0)
        b = ref._judge(p, v.q_nominal, r, pitch, roll, 0)
        assert a[1] == b[1]
        np.testing.assert_allclose(a[0], b[0], atol=1e-9, rtol=0)
        np.testing.assert_allclose(a[2], b[2], atol=1e-9, rtol=0)
        codes += seen
    assert codes.count(TILTED) >= 6, codes


_INTERPRETED = """
import json, math, warnings
import numpy as np
from hylos.control import guard_judge as gj
from hylos.control.guard_judge_jit import judge_kernel
from hylos.control.guard import GuardedTarget
from hylos.control.targets import SuboptimalTarget
from hylos.model.registry import get_vehicle
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain.plane import PlaneTerrain
from hylos.control.controller import PostureController
assert gj.compiled_judge_kernel() is None
v = get_vehicle("quadruped")
inputs = []
class Rec:
    name = "rec"
    def __init__(self, inner): self.inner = inner
    def __call__(self, inp):
        inputs.append(inp)
        return self.inner(inp)
rec = Rec(GuardedTarget(v, SuboptimalTarget.for_vehicle(v)))
ctl = PostureController(v, target=rec, guard=False)
with warnings.catch_warnings():
    warnings.simplefilter("ignore", RuntimeWarning)
    KinematicSimulator(v, PlaneTerrain(math.radians(12.0)), ctl).run(0.25, [0.15, 0, 0], yaw=1.0)
guard = GuardedTarget(v, SuboptimalTarget.for_vehicle(v))
ref = GuardedTarget(v, SuboptimalTarget.for_vehicle(v), fast=False)
consts = gj.judge_constants(guard)
assert consts is not None
worst, codes = 0.0, []
for inp in inputs[:3]:
    p_star = np.ravel(guard.target(inp))
    q, r = inp.q.reshape(v.q_nominal.shape), inp.contact.r.reshape(-1, 3)
    pitch, roll = float(np.ravel(inp.pitch)[0]), float(np.ravel(inp.roll)[0])
    def kernel(*args):
        codes.append(judge_kernel(*args))
        return codes[-1]
    a = gj.judge_run(guard, consts, kernel, p_star, q, r, pitch, roll, 0)
    b = ref._judge(p_star, q, r, pitch, roll, 0)
    assert a[1] == b[1]
    worst = max(worst, float(np.max(np.abs(a[0] - b[0]))), float(np.max(np.abs(a[2] - b[2]))))
print(json.dumps({"worst": worst, "codes": codes}))
"""


def test_the_kernel_runs_interpreted_with_hylos_jit_0():
    env = dict(os.environ, HYLOS_JIT="0")
    out = subprocess.run(
        [sys.executable, "-c", _INTERPRETED], env=env, capture_output=True, text=True,
        timeout=900,
    )  # fmt: skip
    assert out.returncode == 0, out.stderr[-2000:]
    import json

    result = json.loads(out.stdout.strip().splitlines()[-1])
    assert result["codes"] == [ACCEPT] * 3
    assert result["worst"] <= 1e-9
