"""The compiled kinematic loop for any vehicle: the kinematic tree's chain equals MuJoCo's, and
whole logs equal the NumPy loop (the quadruped, Hylos on the MuJoCo backend, a six-wheel rover
with slides and steering), on a plane and a heightfield."""

from __future__ import annotations

import math
from pathlib import Path

import numpy as np
import pytest

from helpers import assert_logs_equal
from hylos.control.controller import PostureController
from hylos.model.kinematic_tree import kinematic_tree, tree_chain_run
from hylos.model.loader import load_vehicle_file
from hylos.model.registry import get_vehicle
from hylos.sim.kinematic import KinematicSimulator
from hylos.sim.kinematic_jit import compiled_kernels
from hylos.terrain.heightfield import random_rough
from hylos.terrain.plane import PlaneTerrain
from hylos.terrain.profile import two_slopes


def six_wheel_rover() -> str:
    """Six legs (front, middle, rear; left, right): a lift slide along -z, a hip hinge about
    y, a steering hinge about z on the front and rear legs, a wheel about y."""
    legs = [("FL", 0.35, 0.25, True), ("FR", 0.35, -0.25, True), ("ML", 0.0, 0.25, False)]
    legs += [("MR", 0.0, -0.25, False), ("RL", -0.35, 0.25, True), ("RR", -0.35, -0.25, True)]
    out = []
    for name, x, y, steer in legs:
        body = (
            f'<body name="{name}_top" pos="{x} {y} -0.05">'
            f'<joint name="{name}_lift" type="slide" axis="0 0 -1" range="-0.05 0.08"/>'
            '<geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.1" mass="0.4"/>'
            f'<body name="{name}_leg" pos="0 0 -0.1">'
            f'<joint name="{name}_hip" axis="0 1 0" range="-0.6 0.6"/>'
            '<geom type="capsule" size="0.02" fromto="0 0 0 0 0 -0.1" mass="0.3"/>'
        )
        close = "</body></body>"
        if steer:
            body += (
                f'<body name="{name}_fork" pos="0 0 -0.1">'
                f'<joint name="{name}_steer" axis="0 0 1" range="-1.2 1.2"/>'
                '<geom type="sphere" size="0.02" mass="0.1"/>'
            )
            close += "</body>"
            wheel_pos = "0 0 -0.02"
        else:
            wheel_pos = "0 0 -0.12"
        body += (
            f'<body name="{name}_wheelbody" pos="{wheel_pos}">'
            f'<joint name="{name}_wheel" axis="0 1 0"/>'
            '<geom type="cylinder" size="0.08 0.03" zaxis="0 1 0" mass="0.8"/></body>'
        )
        out.append(body + close)
    return (
        '<mujoco model="rover6"><compiler angle="radian"/><worldbody>'
        '<body name="platform"><freejoint/><geom type="box" size="0.4 0.2 0.05" mass="12"/>'
        + "".join(out)
        + "</body></worldbody></mujoco>"
    )


@pytest.fixture(scope="module")
def rover(tmp_path_factory) -> object:
    path = Path(tmp_path_factory.mktemp("rover")) / "rover6.xml"
    path.write_text(six_wheel_rover())
    return load_vehicle_file(path)


ZOO = Path(__file__).resolve().parent.parent / "examples" / "vehicles"


def _vehicles(rover):
    out = {
        "quadruped": get_vehicle("quadruped"),
        "hylos-mujoco": get_vehicle("hylos", backend="mujoco"),
        "rover6": rover,
    }
    for name in ("rover6.urdf", "slider4.xml"):  # the zoo's URDF rover and its slide vehicle
        if (ZOO / name).is_file():
            out[f"zoo {name}"] = get_vehicle(str(ZOO / name))
    return out


@pytest.mark.parametrize("name", ["quadruped", "hylos-mujoco", "rover6"])
def test_tree_chain_equals_mujocos_chain(name, rover):
    v = _vehicles(rover)[name]
    tree = kinematic_tree(v)
    assert tree is not None
    rng = np.random.default_rng(1)
    lo = np.where(np.isfinite(v.q_lower), v.q_lower, -3.0)
    hi = np.where(np.isfinite(v.q_upper), v.q_upper, 3.0)
    q = rng.uniform(lo, hi, (6,) + v.q_nominal.shape)
    ref = v.chain(q)
    n, k = v.q_nominal.shape
    nb = tree[0].shape[0]
    for s in range(len(q)):
        out = [np.empty((n, 3)), np.empty((n, 3)), np.empty((n, k, 3)), np.empty((n, k, 3))]
        out.append(np.empty(3))
        scratch = (np.empty((nb, 3)), np.empty((nb, 3, 3)), np.empty((nb, 3)))
        tree_chain_run(q[s], *tree, *scratch, *out)
        names = ("wheel_center", "wheel_axis", "joint_axis", "joint_anchor", "com")
        for key, got in zip(names, out, strict=True):
            np.testing.assert_allclose(got, getattr(ref, key)[s], rtol=0, atol=1e-12, err_msg=key)
    if name == "rover6":  # slides, steering and six wheels were exercised
        assert np.any(ref.joint_is_slide) and v.n_legs == 6 and np.any(v.joint_roles == "steering")


def _logs(v, terrain, compiled, kw, duration=2.0):
    sim = KinematicSimulator(v, terrain, PostureController(v, **kw))
    if compiled:
        assert sim._compiled is not None and sim._compiled[0]["chain"][0] == 1
    else:
        sim._compiled = None
    xy = np.array([[0.3, 0.0], [0.6, 0.2]])
    return sim.run_batch(duration, [0.15, 0.0, 0.05], xy, [0.2, -0.3], heading_gain=1.0)


@pytest.mark.parametrize(
    "name, terrain, kw",
    [
        ("quadruped", "plane", {}),
        ("hylos-mujoco", "heightfield", {}),
        ("rover6", "plane", {"mode": "none"}),
        ("rover6", "heightfield", {}),
        ("zoo rover6.urdf", "heightfield", {}),
        ("zoo slider4.xml", "plane", {}),
        # rigid: the whole loop compiled, the tree vehicle's tick included (every terrain type)
        ("zoo rover6.urdf", "plane", {"mode": "none"}),
        ("zoo rover6.urdf", "profile", {"mode": "none"}),
        ("zoo rover6.urdf", "heightfield", {"mode": "none"}),
        ("quadruped", "heightfield", {"mode": "none"}),
        ("zoo slider4.xml", "profile", {"mode": "none", "normals": "known"}),
        ("zoo slider4.xml", "heightfield", {"mode": "none"}),
        ("zoo slider4.xml", "plane", {"mode": "none"}),
    ],
)
def test_compiled_loop_of_any_vehicle_equals_the_numpy_loop(name, terrain, kw, rover, monkeypatch):
    if compiled_kernels() is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    vehicles = _vehicles(rover)
    if name not in vehicles:
        pytest.skip(f"{name} is not in examples/vehicles")
    v = vehicles[name]
    ter = {
        "plane": lambda: PlaneTerrain(math.radians(12), 0.6),
        "profile": two_slopes,
        "heightfield": lambda: random_rough(2, extent=((-1.0, 3.0), (-1.5, 1.5)), rms=0.015),
    }[terrain]()
    ticks = []  # the ticks run by PostureController.step (the general path)
    step = PostureController.step
    monkeypatch.setattr(PostureController, "step", lambda c, *a: ticks.append(1) or step(c, *a))
    a_logs = _logs(v, ter, True, kw)
    compiled_ticks = len(ticks)
    b_logs = _logs(v, ter, False, kw)
    assert_logs_equal(a_logs, b_logs, atol=1e-9)
    assert all(np.ptp(b.channels["position"][:, 0]) > 0.1 for b in b_logs)  # they drove
    if kw.get("mode") == "none":  # every tick on the compiled tree tick, inside run_full
        assert compiled_ticks == 0 and len(ticks) > 10
        steering = np.concatenate([b.channels["steering_cmd"] for b in a_logs])
        assert np.ptp(steering) > 1e-3 or not np.any(v.joint_roles == "steering")


def test_a_vehicle_with_its_own_chain_keeps_the_numpy_loop():
    """The tree copies what MujocoVehicle.chain computes: a subclass with another chain() (or
    another backend) must not get the compiled steps."""
    from hylos.model.mujoco_vehicle import MujocoVehicle

    class Shifted(MujocoVehicle):
        def chain(self, q):
            return super().chain(q)

    quad = get_vehicle("quadruped")
    shifted = Shifted(quad.model, quad.spec, quad.xml)
    assert kinematic_tree(quad) is not None and kinematic_tree(shifted) is None
    sim = KinematicSimulator(shifted, PlaneTerrain(0.0, 0.0), PostureController(shifted))
    assert sim._compiled is None
    if (ZOO / "rocker6.xml").is_file():  # a passive joint shared by several legs: not a tree
        rocker = get_vehicle(str(ZOO / "rocker6.xml"))
        assert rocker.shared_slots and kinematic_tree(rocker) is None


@pytest.mark.parametrize("name", ["quadruped", "rover6", "zoo rover6.urdf", "zoo slider4.xml"])
def test_spin_free_wheels_leave_the_chain_unchanged(name, rover):
    """The compiled loop skips the chain when only spin-free wheels turned: their flag is set
    only where turning the wheel joint changes none of the chain's outputs."""
    from hylos.model.vehicle import WHEEL
    from hylos.sim.kinematic import spin_free_wheels

    vehicles = _vehicles(rover)
    if name not in vehicles:
        pytest.skip(f"{name} is not in examples/vehicles")
    v = vehicles[name]
    tree = kinematic_tree(v)
    wheel = spin_free_wheels(tree)
    np.testing.assert_array_equal(wheel[:, :2], tree[4])
    n, k = v.q_nominal.shape
    nb = tree[0].shape[0]

    def chain(q):
        out = [np.empty((n, 3)), np.empty((n, 3)), np.empty((n, k, 3)), np.empty((n, k, 3))]
        out.append(np.empty(3))
        scratch = (np.empty((nb, 3)), np.empty((nb, 3, 3)), np.empty((nb, 3)))
        tree_chain_run(q, *tree, *scratch, *out)
        return out

    rng = np.random.default_rng(3)
    q0 = np.array(v.q_nominal, dtype=float)
    ref = chain(q0)
    spun = q0.copy()
    spun[v.role_mask(WHEEL)] += rng.uniform(-3.0, 3.0, int(v.role_mask(WHEEL).sum()))
    got = chain(spun)
    for a, b in zip(ref, got, strict=True):
        np.testing.assert_allclose(a, b, rtol=0, atol=1e-12)
    assert np.all(wheel[:, 2] == 1)  # every wheel here is a leaf on its axis
    # a wheel whose centre of mass is off its axis is not spin-free: its turn moves the COM
    off = tuple(np.array(a) for a in tree)
    off[1][int(off[4][0, 0]), 13] += 0.01  # leg 0's wheel body COM, 1 cm off in x
    flags = spin_free_wheels(off)[:, 2]
    assert flags[0] == 0 and np.all(flags[1:] == wheel[1:, 2])


def _summaries_equal(a_logs, b_logs, atol=1e-9):
    """The run summaries (hylos.sim.summary.summarize) agree: numbers to ``atol`` (relative
    beyond 1), in lists and dicts too, the rest exactly (wall times and rates left out)."""
    from hylos.sim.summary import summarize

    def same(x, y, key):
        # the normal errors [deg] are arccos of dot products near 1 (angles ~1e-6 rad): a
        # rounding of 1e-16 in the normals moves them by ~1e-10 rad, ~1e-4 of themselves
        tol = 1e-6 if key.startswith("normal_error") else atol
        if isinstance(x, dict) and isinstance(y, dict):
            assert x.keys() == y.keys(), key
            for sub in x:
                same(x[sub], y[sub], f"{key}.{sub}")
        elif isinstance(x, (list, tuple)) and isinstance(y, (list, tuple)):
            assert len(x) == len(y), key
            for a, b in zip(x, y, strict=True):
                same(a, b, key)
        elif isinstance(x, float) and isinstance(y, float):
            assert math.isnan(x) == math.isnan(y), key
            assert math.isnan(x) or x == y or abs(x - y) <= tol * max(1.0, abs(y)), (key, x, y)
        else:
            assert x == y, (key, x, y)

    for a, b in zip(a_logs, b_logs, strict=True):
        sa, sb = summarize(a), summarize(b)
        assert sa.keys() == sb.keys()
        for key in sa:
            if "wall" not in key and "real_time" not in key:
                same(sa[key], sb[key], key)


@pytest.mark.parametrize(
    "name, terrain, kw",
    [
        ("quadruped", "plane", {}),
        ("quadruped", "profile", {}),
        ("quadruped", "heightfield", {}),
        ("zoo slider4.xml", "plane", {}),
        ("zoo slider4.xml", "profile", {"normals": "known"}),
        ("zoo slider4.xml", "heightfield", {"twist_integral_time": 0.5}),
        # guarded (the default): the guard's compiled judge inside the tick
        ("quadruped", "plane", {"guard": True}),
        ("quadruped", "heightfield", {"guard": True, "refuses": True}),
        ("quadruped", "rough", {"guard": True}),
        ("zoo slider4.xml", "profile", {"guard": True}),
        ("zoo slider4.xml", "rough4", {"guard": True}),
    ],
)
def test_compiled_posture_tick_equals_the_general_path(name, terrain, kw, rover, monkeypatch):
    """Posture control with load balancing (sub-optimal target, unguarded or guarded): the
    compiled posture tick inside run_full (hylos.control.jit_tree_posture, the guard's judge
    hylos.control.guard_judge_jit) gives the NumPy loop's logs, summaries and controller and
    guard state; the ticks run compiled but where a joint reaches a limit."""
    if compiled_kernels() is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    vehicles = _vehicles(rover)
    if name not in vehicles:
        pytest.skip(f"{name} is not in examples/vehicles")
    v = vehicles[name]
    ter = {
        "plane": lambda: PlaneTerrain(math.radians(12), 0.6),
        "profile": two_slopes,
        "heightfield": lambda: random_rough(2, extent=((-1.0, 3.0), (-1.5, 1.5)), rms=0.015),
        # rough enough for the guard to keep the rigid posture on some ticks
        "rough": lambda: random_rough(
            5, extent=((-1.0, 3.0), (-1.5, 1.5)), rms=0.06, correlation_length=0.25
        ),
        "rough4": lambda: random_rough(
            4, extent=((-1.0, 3.0), (-1.5, 1.5)), rms=0.04, correlation_length=0.25
        ),
    }[terrain]()
    kw = dict({"guard": False}, **kw)
    refuses = kw.pop("refuses", False)
    ticks, controllers = [], []
    step = PostureController.step

    def counted(c, *a):
        ticks.append(1)
        return step(c, *a)

    monkeypatch.setattr(PostureController, "step", counted)
    init = PostureController.__post_init__
    monkeypatch.setattr(
        PostureController, "__post_init__", lambda c: controllers.append(c) or init(c)
    )
    a_logs = _logs(v, ter, True, kw)
    general_ticks = len(ticks)
    b_logs = _logs(v, ter, False, kw)
    all_ticks = len(ticks) - general_ticks
    assert_logs_equal(a_logs, b_logs, atol=1e-9)
    _summaries_equal(a_logs, b_logs)
    # compiled, but the ticks where a posture joint reaches a limit take the general path
    # (about half of them on this plane and profile)
    assert general_ticks < all_ticks, (general_ticks, all_ticks)
    if terrain == "heightfield" and not kw["guard"]:  # no limit reached: every tick compiled
        assert general_ticks == 0, general_ticks
    ca, cb = controllers
    for key in ("_twist_int", "_last_steering"):
        x, y = getattr(ca, key), getattr(cb, key)
        assert (x is None) == (y is None), key
        if x is not None:
            np.testing.assert_allclose(x, y, rtol=0, atol=1e-9, err_msg=key)
    assert ca.escape_ticks == cb.escape_ticks and ca.range_ticks == cb.range_ticks
    if kw["guard"]:
        ga, gb = ca.target, cb.target
        for key in ("ticks", "guarded_ticks", "adapted_ticks", "last_reason", "reverted"):
            assert getattr(ga, key) == getattr(gb, key), key
        assert ga.adopted == gb.adopted and ga._z_last.keys() == gb._z_last.keys()
        assert ga.rigid_shortfall.keys() == gb.rigid_shortfall.keys()
        for run in ga._z_last:
            assert abs(ga._z_last[run] - gb._z_last[run]) <= 1e-9
        for run in ga.rigid_shortfall:
            np.testing.assert_allclose(ga.rigid_shortfall[run], gb.rigid_shortfall[run], atol=1e-9)
        np.testing.assert_allclose(ga.configuration, gb.configuration, rtol=0, atol=1e-9)
        assert ga.reference.keys() == gb.reference.keys()
        for run in ga.reference:
            np.testing.assert_allclose(ga.reference[run][1], gb.reference[run][1], atol=1e-9)
            assert abs(ga.reference[run][2] - gb.reference[run][2]) <= 1e-9
        if refuses:  # the guard kept the rigid posture on some compiled ticks
            assert ga.guarded_ticks > 0 and ga.last_reason
    imbalance = np.concatenate([b.channels["load_imbalance"] for b in a_logs])
    assert np.ptp(imbalance) > 1e-3  # the load balancing acted
    if "twist_integral_time" in kw:
        assert np.any(np.abs(ca._twist_int) > 1e-6)


def test_the_judge_placeholder_has_the_types_of_a_guards_constants():
    """run_full is compiled once for every run: the judge's constants passed where no guard
    judges (hylos.sim.kinematic_guard_sync.placeholder_constants) must have exactly the numba
    types of a guard's (hylos.control.guard_judge.judge_constants)."""
    numba = pytest.importorskip("numba")
    from hylos.control.guard import GuardedTarget
    from hylos.control.guard_judge import judge_constants
    from hylos.control.targets import SuboptimalTarget
    from hylos.sim.kinematic_guard_sync import placeholder_constants

    for name in ("quadruped", str(ZOO / "slider4.xml")):
        v = get_vehicle(name)
        consts = judge_constants(GuardedTarget(v, SuboptimalTarget.for_vehicle(v)))
        assert consts is not None
        assert numba.typeof(placeholder_constants()) == numba.typeof(consts), name
