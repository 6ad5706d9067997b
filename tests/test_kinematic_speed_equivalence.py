"""The kinematic simulator's fused paths equal the straightforward reference functions.

- the per-step chain (:class:`hylos.sim.kinematic._HylosStepChain`, one matmul) against the
  closed form :meth:`HylosClosedForm.chain` (Eq. B-1, B-5);
- the chunked, per-contact-pattern criteria pass (:func:`quasi_static_criteria`) against
  :func:`hylos.analysis.evaluate` sample by sample (all wheels down) and against the support
  equations written out on the three supporting wheels (one lifted).
"""

from __future__ import annotations

import math

import numpy as np
import pytest

import hylos.sim.kinematic as kin
from helpers import assert_logs_equal
from hylos.analysis import evaluate
from hylos.control.controller import PostureController
from hylos.criteria.stability import tipover_angles
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.contact import contact_geometry
from hylos.kinetostatics.statics import applied_wrench
from hylos.kinetostatics.velocity import locomotion_matrices
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.sim.kinematic import KinematicSimulator, quasi_static_criteria
from hylos.terrain.profile import two_slopes

VEHICLE = HylosClosedForm()
#: the samples below are random configurations, not placed on the terrain: the equality of the
#: two computations is what is tested, so evaluate is asked to skip its contact and limit checks
ANY_CONFIGURATION = {"allow_off_ground": True, "allow_outside_limits": True}


def _random_samples(rng: np.random.Generator, S: int):
    q = np.broadcast_to(VEHICLE.q_nominal, (S, 4, 4)).copy()
    q[..., 0] += rng.uniform(-0.3, 0.3, (S, 4))
    q[..., 1] += rng.uniform(-0.3, 0.3, (S, 4))
    q[..., 2] += rng.uniform(-0.5, 0.5, (S, 4))
    q[..., 3] += rng.uniform(-3.0, 3.0, (S, 4))
    pos = np.column_stack([rng.uniform(0.0, 4.0, S), rng.uniform(-1, 1, S), np.full(S, 0.3)])
    R = platform_to_world(
        rng.uniform(-math.pi, math.pi, S), rng.uniform(-0.3, 0.3, S), rng.uniform(-0.3, 0.3, S)
    )
    return q, pos, R


def test_step_chain_equals_the_closed_form_chain():
    rng = np.random.default_rng(11)
    q, _, _ = _random_samples(rng, 7)
    ref = VEHICLE.chain(q)
    got = kin._HylosStepChain(VEHICLE)(q)
    for name in ("wheel_center", "wheel_axis", "joint_axis", "joint_anchor", "com"):
        np.testing.assert_allclose(getattr(got, name), getattr(ref, name), rtol=0, atol=1e-12)
    np.testing.assert_array_equal(got.joint_is_slide, ref.joint_is_slide)
    assert got.mass == ref.mass and not got.has_slide
    # the wheel axis is a unit vector orthogonal to the steering axis (independent check)
    np.testing.assert_allclose(np.linalg.norm(got.wheel_axis, axis=-1), 1.0, atol=1e-12)
    np.testing.assert_allclose(
        np.sum(got.wheel_axis * got.joint_axis[..., 2, :], axis=-1), 0.0, atol=1e-12
    )


def test_simulator_uses_the_step_chain_for_hylos():
    """Hylos gets the step chain (NumPy), and the compiled chain when numba is there; the
    two give the same arrays."""
    sim = KinematicSimulator(VEHICLE, two_slopes(), PostureController(VEHICLE))
    assert isinstance(sim._chain_numpy, kin._HylosStepChain)
    rng = np.random.default_rng(9)
    q = np.broadcast_to(VEHICLE.q_nominal, (6, 4, 4)) + rng.uniform(-0.4, 0.4, (6, 4, 4))
    b = sim._chain_numpy(q)
    if sim._compiled is not None:  # kinematic_jit.chain_batch (used inside the compiled loop)
        chain, kernels = sim._compiled[0]["chain"], sim._compiled[2]
        assert chain[0] == 0  # Hylos' closed form, not the generic tree
        out = [np.empty((6, 4, 3)), np.empty((6, 4, 3))]
        out += [np.empty((6, 4, 4, 3)), np.empty((6, 4, 4, 3)), np.empty((6, 3))]
        kernels["chain_batch"](np.ascontiguousarray(q), chain, *out)
        names = ("wheel_center", "wheel_axis", "joint_axis", "joint_anchor", "com")
        for name, got in zip(names, out, strict=True):
            np.testing.assert_allclose(got, getattr(b, name), rtol=0, atol=1e-15)


def test_criteria_pass_equals_evaluate_with_all_wheels_down(monkeypatch):
    # more samples than a chunk, so the chunk boundaries are crossed
    import hylos.sim.kinematic_log as kinematic_log  # the criteria pass lives there

    monkeypatch.setattr(kinematic_log, "_CRITERIA_CHUNK", 5)
    rng = np.random.default_rng(12)
    S = 13
    q, pos, R = _random_samples(rng, S)
    ter = two_slopes()
    out = quasi_static_criteria(VEHICLE, q, pos, R, ter, np.ones((S, 4), dtype=bool))
    for i in range(S):
        ev = evaluate(VEHICLE, q[i], pos[i], R[i], ter, **ANY_CONFIGURATION)
        np.testing.assert_allclose(out["force"][i], ev.forces, rtol=1e-9, atol=1e-9)
        np.testing.assert_allclose(out["theta"][i], ev.theta, rtol=0, atol=1e-12)
        assert out["margin"][i] == ev.margin or abs(out["margin"][i] - ev.margin) < 1e-12
        fin = np.isfinite(ev.rho)
        np.testing.assert_array_equal(np.isfinite(out["rho"][i]), fin)
        np.testing.assert_allclose(out["rho"][i][fin], ev.rho[fin], rtol=1e-9)
        assert np.isfinite(out["phi"][i]) == np.isfinite(ev.phi)
        if np.isfinite(ev.phi):
            assert abs(out["phi"][i] - ev.phi) <= 1e-9 * max(1.0, abs(ev.phi))


def test_criteria_pass_with_mixed_contact_patterns_equals_the_written_out_support():
    rng = np.random.default_rng(13)
    S = 9
    q, pos, R = _random_samples(rng, S)
    ter = two_slopes()
    ic = np.ones((S, 4), dtype=bool)
    ic[1::3, 2] = False  # lifted RL on every third sample, the others on four wheels
    out = quasi_static_criteria(VEHICLE, q, pos, R, ter, ic)
    legs = [0, 1, 3]
    for i in range(S):
        if ic[i].all():
            ev = evaluate(VEHICLE, q[i], pos[i], R[i], ter, **ANY_CONFIGURATION)
            np.testing.assert_allclose(out["force"][i], ev.forces, rtol=1e-9, atol=1e-9)
            continue
        # Eq. (13) on the three supporting wheels by lstsq (minimum norm), independently
        chain = VEHICLE.chain(q[i])
        c = contact_geometry(pos[i], R[i], chain, VEHICLE.wheel_radius, ter)
        L = locomotion_matrices(c)[legs].reshape(9, 6)
        w = applied_wrench(R[i], chain.com, chain.mass)
        f = np.linalg.lstsq(L.T, w, rcond=None)[0].reshape(3, 3)
        np.testing.assert_allclose(out["force"][i, legs], f, rtol=1e-9, atol=1e-9)
        np.testing.assert_array_equal(out["force"][i, 2], 0.0)
        assert out["rho"][i, 2] == math.inf and out["phi"][i] == math.inf
        com_w = pos[i] + R[i] @ chain.com
        sub = tuple(k for k in VEHICLE.support_cycle if k in legs)
        th = tipover_angles(c.point_world, com_w, R[i] @ w[:3], sub)
        assert out["margin"][i] == min(th) or abs(out["margin"][i] - min(th)) < 1e-12
        # both axes through the lifted RL (FL-RL, RL-RR) are NaN, the others hold their own
        # axis (the bridging FL-RR axis used to be written into the FL-RL column)
        cyc = VEHICLE.support_cycle
        names = [f"{cyc[k]}-{cyc[(k + 1) % 4]}" for k in range(4)]
        nan_axes = {names[k] for k in range(4) if np.isnan(out["theta"][i, k])}
        assert nan_axes == {f"{a}-{b}" for a, b in zip(cyc, cyc[1:] + cyc[:1]) if 2 in (a, b)}
        for k in range(4):
            a, b = cyc[k], cyc[(k + 1) % 4]
            if 2 not in (a, b):
                assert out["theta"][i, k] == pytest.approx(th[sub.index(a)], abs=1e-12)


def test_compiled_plain_steps_equal_the_numpy_steps():
    """hylos.sim.kinematic_jit (the compiled run loop) against the NumPy step methods: every
    log channel to 1e-9 (q, forces) on the two slopes with posture control, the rigid posture
    resting on tripods there, the paper's contact model and a plane with inclinometer noise."""
    from hylos.sim.kinematic import KinematicConfig
    from hylos.sim.kinematic_jit import compiled_kernels
    from hylos.terrain.plane import PlaneTerrain

    if compiled_kernels() is None:
        import pytest

        pytest.skip("numba not installed or HYLOS_JIT=0")
    cases = [
        (two_slopes(), None, {}, (0.0, 2.4)),  # starts on the 18 deg slope, posture control
        (two_slopes(), None, {"mode": "none"}, (2.0, 0.0)),  # rigid on the 34 deg slope
        (two_slopes(), KinematicConfig(contact_model="paper"), {}, (0.0, 2.4)),
        (PlaneTerrain(math.radians(20), 0.5), KinematicConfig(inclinometer_noise=0.002), {}, None),
    ]
    lifted = 0
    for terrain, cfg, kw, start in cases:
        logs = []
        for compiled in (True, False):
            sim = KinematicSimulator(VEHICLE, terrain, PostureController(VEHICLE, **kw), cfg)
            assert sim._compiled is not None
            if not compiled:
                sim._compiled = None
            xy = np.array([[0.0, 0.0], [0.3, 0.1]]) + (0.0 if start is None else start[0])
            logs.append(sim.run_batch(4.0, [0.15, 0.0, 0.0], xy, [0.66, 0.7], heading_gain=1.0))
        assert_logs_equal(*logs, atol=1e-9)
        lifted += sum(int(np.sum(~np.asarray(b.channels["in_contact"]))) for b in logs[1])
    assert lifted > 0  # the three-wheel support was exercised


def test_compiled_steps_follow_a_replaced_terrain():
    """The compiled path reads the terrain at each run (review finding: it kept the terrain
    of construction), and the paper's contact model keeps no warm-start state."""
    from hylos.sim.kinematic import KinematicConfig
    from hylos.sim.kinematic_jit import compiled_kernels
    from hylos.terrain.plane import PlaneTerrain

    if compiled_kernels() is None:
        import pytest

        pytest.skip("numba not installed or HYLOS_JIT=0")
    logs = []
    for compiled in (True, False):
        sim = KinematicSimulator(
            VEHICLE,
            two_slopes(),
            PostureController(VEHICLE),
            KinematicConfig(contact_model="paper"),
        )
        sim.terrain = PlaneTerrain(math.radians(15), 1.0)
        if not compiled:
            sim._compiled = None
        logs.append(sim.run(2.0, [0.15, 0.0, 0.0], yaw=0.3))
        assert sim._last_normal is None
    np.testing.assert_allclose(logs[0]["position"], logs[1]["position"], rtol=0, atol=1e-9)
    np.testing.assert_allclose(logs[0]["roll"], logs[1]["roll"], rtol=0, atol=1e-9)


def test_compiled_loop_hands_declined_ticks_to_the_controller():
    """A tick the compiled controller declines (here: an inclinometer reading past 90 deg, from
    a huge noise, which the controller holds) is done by the general path and the compiled
    loop resumes: the log equals the NumPy loop's; the integral term and steering memory carry
    over."""
    from hylos.sim.kinematic import KinematicConfig
    from hylos.sim.kinematic_jit import compiled_kernels

    kernels = compiled_kernels()
    if kernels is None or "run_full" not in kernels:
        import pytest

        pytest.skip("numba not installed or HYLOS_JIT=0")
    cfg = KinematicConfig(inclinometer_noise=1.0, seed=4)
    kw = {"on_bad_sensor": "hold", "twist_integral_time": 0.3}
    logs, held = [], []
    for compiled in (True, False):
        ctl = PostureController(VEHICLE, **kw)
        sim = KinematicSimulator(VEHICLE, two_slopes(), ctl, cfg)
        if not compiled:
            sim._compiled = None
        logs.append(sim.run_batch(3.0, [0.15, 0.0, 0.0], [[0.0, 0.0]], [0.66], heading_gain=1.0))
        held.append(ctl._twist_int.copy())
    a, b = logs[0][0], logs[1][0]
    for key in a.channels:
        x, y = np.asarray(a.channels[key], float), np.asarray(b.channels[key], float)
        ok = np.isfinite(y)
        assert np.array_equal(np.isfinite(x), ok), key
        np.testing.assert_allclose(x[ok], y[ok], rtol=0, atol=1e-9, err_msg=key)
    np.testing.assert_allclose(held[0], held[1], rtol=0, atol=1e-12)
    assert np.any(np.all(a.channels["qdot"][:, :, :2] == 0.0, axis=(1, 2)))  # some ticks held


def _criteria_cases():
    from hylos.terrain.heightfield import random_rough
    from hylos.terrain.plane import PlaneTerrain

    rough = random_rough(3, extent=((-2.0, 6.0), (-3.0, 3.0)), rms=0.03)
    return [
        ("plane", PlaneTerrain(math.radians(12), 0.4)),
        ("profile", two_slopes()),
        ("heightmap", rough),
    ]


@pytest.mark.parametrize("vehicle_name", ["hylos", "quadruped"])
@pytest.mark.parametrize("terrain_name", ["plane", "profile", "heightmap"])
def test_compiled_criteria_pass_equals_the_numpy_pass(vehicle_name, terrain_name):
    """hylos.sim.kinematic_jit_criteria against quasi_static_criteria: every contact pattern
    (four wheels down to none), both angle methods, both contact models, on each terrain type,
    for Hylos' closed form and a tree vehicle; forces, rho, theta, margin, Phi and the static
    and energy margins to 1e-9."""
    from hylos.model.registry import get_vehicle
    from hylos.sim.kinematic import KinematicConfig

    terrain = dict(_criteria_cases())[terrain_name]
    v = VEHICLE if vehicle_name == "hylos" else get_vehicle(vehicle_name)
    rng = np.random.default_rng(21)
    S, n = 48, v.n_legs
    q = np.broadcast_to(v.q_nominal, (S,) + v.q_nominal.shape).copy()
    span = v.q_upper - v.q_lower
    q += rng.uniform(-0.1, 0.1, q.shape) * np.where(np.isfinite(span), span, 1.0)
    q = np.clip(q, v.q_lower, v.q_upper)
    pos = np.column_stack([rng.uniform(0.0, 4.0, S), rng.uniform(-1, 1, S), np.full(S, 0.3)])
    R = platform_to_world(
        rng.uniform(-math.pi, math.pi, S), rng.uniform(-0.3, 0.3, S), rng.uniform(-0.3, 0.3, S)
    )
    codes = np.arange(S) % (1 << n)  # every pattern of wheels on the ground
    on = ((codes[:, None] >> np.arange(n)) & 1).astype(bool)
    on[: S // 3] = True  # and many samples on all wheels
    used = 0
    for method in ("force-angle", "axis-centre"):
        for model in ("exact", "paper"):
            cfg = KinematicConfig(stability_method=method, contact_model=model)
            sim = KinematicSimulator(v, terrain, PostureController(v), cfg)
            if sim._compiled is None:
                pytest.skip("numba not installed or HYLOS_JIT=0")
            got = sim._compiled_criteria(q, pos, R, on)
            assert got is not None
            used += 1
            ref = quasi_static_criteria(
                v, q, pos, R, terrain, on, contact_model=model, stability_method=method
            )
            assert got.keys() == ref.keys()
            for key in ref:
                x, y = got[key], ref[key]
                np.testing.assert_array_equal(np.isfinite(x), np.isfinite(y), err_msg=key)
                np.testing.assert_array_equal(np.isnan(x), np.isnan(y), err_msg=key)
                ok = np.isfinite(y)
                relative = key in ("rho", "phi") or "energy" in key  # [J]: relative to m g
                scale = np.maximum(1.0, np.abs(y[ok])) if relative else 1.0
                np.testing.assert_allclose(
                    x[ok] / scale, y[ok] / scale, rtol=0, atol=1e-9, err_msg=key
                )
    assert used == 4
    assert np.isfinite(ref["phi"]).sum() > 0 and (ref["margin"] < 0).sum() > 0


@pytest.mark.parametrize("normals", ["average-plane", "known"])
def test_compiled_run_meters_the_normal_errors_of_the_numpy_run(normals):
    """The compiled loop hands the normals of its ticks to the meter: the normal-error summary
    equals the NumPy loop's, which meters at every tick (the compiled run used to be measured
    at its logged samples instead)."""
    from hylos.terrain.heightfield import random_rough

    ter = random_rough(2, extent=((-1.0, 3.0), (-1.5, 1.5)), rms=0.02)
    metas = []
    for compiled in (True, False):
        sim = KinematicSimulator(VEHICLE, ter, PostureController(VEHICLE, normals=normals))
        if sim._compiled is None:
            pytest.skip("numba not installed or HYLOS_JIT=0")
        if not compiled:
            sim._compiled = None
        logs = sim.run_batch(2.0, [0.15, 0.0, 0.0], [[0.3, 0.0], [0.6, 0.2]], [0.2, -0.3])
        metas.append([log.meta for log in logs])
    for a, b in zip(*metas, strict=True):
        assert a["normal_error_samples"] == b["normal_error_samples"] > 0
        for key in ("normal_error_mean_deg", "normal_error_max_deg"):
            assert abs(a[key] - b[key]) <= 1e-9, key
    if normals == "average-plane":
        assert metas[1][0]["normal_error_mean_deg"] > 0.1  # rough ground: a real error
