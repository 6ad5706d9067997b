"""The compiled inverse velocity of tree vehicles (hylos.control.jit_tree) against the reference
(hylos.control.inverse_velocity.posture_inverse_velocity), to 1e-9."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from hylos.control.inverse_velocity import COND_MAX, STEERING_TOL, posture_inverse_velocity
from hylos.control.tree_solver import TreeInverseVelocity
from hylos.model.registry import get_vehicle
from hylos.model.vehicle import POSTURE

ZOO = Path(__file__).resolve().parent.parent / "examples" / "vehicles"
VEHICLES = ["quadruped", "rover6.urdf", "quad_steer.xml", "slider4.xml", "skid4.urdf"]


def _vehicle(name):
    return get_vehicle(name if name == "quadruped" else str(ZOO / name))


def _inputs(v, rng, batch=()):
    """A configuration near nominal (posture joints moved, steering turned), a posture rate,
    trajectory inputs, tilted normals and load-balancing rates."""
    lo, hi = np.nan_to_num(v.q_lower, neginf=-3.0), np.nan_to_num(v.q_upper, posinf=3.0)
    span = np.minimum(hi - lo, 0.6)
    q = np.clip(v.q_nominal + rng.uniform(-0.15, 0.15, batch + v.q_nominal.shape) * span, lo, hi)
    n = v.n_legs
    pdot = rng.normal(0.0, 0.05, batch + (3 + n,))
    v_t = np.broadcast_to([0.2, 0.03, 0.1], batch + (3,)) + rng.normal(0.0, 0.02, batch + (3,))
    pitch, roll = rng.uniform(-0.2, 0.2, batch), rng.uniform(-0.2, 0.2, batch)
    normals = np.array([0.0, 0.0, 1.0]) + rng.normal(0.0, 0.1, batch + (n, 3))
    s = rng.normal(0.0, 0.01, batch + (n,))
    return q, pdot, v_t, pitch, roll, normals, s


@pytest.mark.parametrize("name", VEHICLES)
@pytest.mark.parametrize("zg_model", ["exact", "paper"])
def test_compiled_tree_inverse_equals_the_reference(name, zg_model):
    v = _vehicle(name)
    solver = TreeInverseVelocity.for_vehicle(v)
    if solver is None:
        pytest.skip("numba not available (HYLOS_JIT=0)")
    rng = np.random.default_rng(11)
    for trial in range(6):
        batch = () if trial % 2 == 0 else (3,)
        q, pdot, v_t, pitch, roll, normals, s = _inputs(v, rng, batch)
        if not v.role_mask(POSTURE).any():
            pdot[..., :] = 0.0
        kw = dict(zg_model=zg_model, singular="damped", iterations=4)
        rates = None if trial == 0 else s
        got = solver.solve(
            q, pdot, v_t, pitch, roll, normals, normal_rate=rates, cond_max=COND_MAX,
            tol=STEERING_TOL, **kw,
        )  # fmt: skip
        assert got is not None
        if batch:  # the reference decides the fixed point for the whole batch: one run each
            refs = [
                posture_inverse_velocity(
                    v,
                    q[b],
                    pdot[b],
                    v_t[b],
                    pitch[b],
                    roll[b],
                    normals[b],
                    normal_rate=None if rates is None else rates[b],
                    **kw,
                )  # fmt: skip
                for b in range(batch[0])
            ]
        else:
            refs = [
                posture_inverse_velocity(
                    v, q, pdot, v_t, pitch, roll, normals, normal_rate=rates, **kw
                )
            ]
        for b, ref in enumerate(refs):
            one = (lambda x: x[b]) if batch else (lambda x: x)  # noqa: E731
            for key in ("qdot", "steering", "q", "v_p", "xdot", "eq19_residual", "J_star"):
                np.testing.assert_allclose(
                    one(getattr(got, key)), getattr(ref, key), atol=1e-9, err_msg=key
                )
            for key in ("L_star", "M", "N", "condition"):
                np.testing.assert_allclose(
                    one(getattr(got, key)), getattr(ref, key), rtol=1e-9, atol=1e-9, err_msg=key
                )
            np.testing.assert_allclose(one(got.contact.r), ref.contact.r, atol=1e-12)
            np.testing.assert_allclose(one(got.contact.frame), ref.contact.frame, atol=1e-12)
            np.testing.assert_array_equal(one(got.damped), ref.damped)


def test_compiled_tree_inverse_declines_what_the_reference_refuses():
    """A wheel axis along its contact normal: the reference raises (named), the kernel says
    None so that the caller runs the reference."""
    v = _vehicle("quadruped")
    solver = TreeInverseVelocity.for_vehicle(v)
    if solver is None:
        pytest.skip("numba not available (HYLOS_JIT=0)")
    sigma = v.chain(v.q_nominal).wheel_axis
    got = solver.solve(
        v.q_nominal, np.zeros(3 + v.n_legs), np.zeros(3), 0.0, 0.0, sigma,
        cond_max=COND_MAX, tol=STEERING_TOL,
    )  # fmt: skip
    assert got is None


@pytest.mark.parametrize("name", ["quadruped", "rover6.urdf", "slider4.xml", "quad_steer.xml"])
def test_controller_on_the_compiled_tree_path_gives_the_reference_command(name):
    """PostureController of a tree vehicle: fast=True (inverse velocity compiled) and
    fast=False (the reference) give the same command to 1e-9 over seeded readings, both
    estimators, with and without wheel loads."""
    from hylos.control.controller import PostureController, SensorReading

    v = _vehicle(name)
    if TreeInverseVelocity.for_vehicle(v) is None:
        pytest.skip("numba not available (HYLOS_JIT=0)")
    rng = np.random.default_rng(5)
    for trial in range(6):
        kw = {
            "normals": ("average-plane", "known")[trial % 2],
            "twist_gain": (0.0, 0.01)[trial % 3 > 0],
        }
        a, b = PostureController(v, fast=True, **kw), PostureController(v, fast=False, **kw)
        assert a._tree is not None
        q, _, v_t, pitch, roll, normals, _ = _inputs(v, rng)
        f = rng.uniform(5.0, 40.0, v.n_legs)
        r = SensorReading(np.asarray(pitch), np.asarray(roll), q, normals=normals, wheel_forces=f)
        ca, cb = a.step(r, v_t), b.step(r, v_t)
        for key in ("qdot", "steering", "p", "pdot", "scale", "twist_rate"):
            np.testing.assert_allclose(getattr(ca, key), getattr(cb, key), atol=1e-9, err_msg=key)
        for key in ("joint_limited", "steering_limited", "singular"):
            np.testing.assert_array_equal(getattr(ca, key), getattr(cb, key))


@pytest.mark.parametrize("name", VEHICLES)
def test_compiled_measurement_equals_mujoco_chain_and_the_reference_estimate(name):
    """TreeInverseVelocity.measure: the chain equals MuJoCo's (every field, 1e-12), the
    average-plane normals and the contacts equal the reference estimator's (1e-10)."""
    from hylos.control.ground_plane import average_plane_normal
    from hylos.control.inverse_velocity import platform_contacts

    v = _vehicle(name)
    solver = TreeInverseVelocity.for_vehicle(v)
    if solver is None:
        pytest.skip("numba not available (HYLOS_JIT=0)")
    rng = np.random.default_rng(17)
    for batch in ((), (4,)):
        q, *_, normals, _ = _inputs(v, rng, batch)
        for known in (None, normals):
            chain, n_got, contact = solver.measure(q, known)
            ref = v.chain(q)
            for key in ref.__dataclass_fields__:
                np.testing.assert_allclose(
                    np.asarray(getattr(chain, key)), np.asarray(getattr(ref, key)), atol=1e-12,
                    err_msg=key,
                )  # fmt: skip
            if known is None:
                n_ref = average_plane_normal(ref, v.wheel_radius)[..., None, :]
                n_ref = np.broadcast_to(n_ref, ref.wheel_center.shape)
            else:
                n_ref = known / np.linalg.norm(known, axis=-1, keepdims=True)
            np.testing.assert_allclose(n_got, n_ref, atol=1e-10)
            c_ref = platform_contacts(ref, v.wheel_radius, n_ref)
            np.testing.assert_allclose(contact.r, c_ref.r, atol=1e-10)
            np.testing.assert_allclose(contact.frame, c_ref.frame, atol=1e-10)


@pytest.mark.parametrize("name", ["rover6.urdf", "quad_steer.xml"])
@pytest.mark.parametrize("mode", ["none", "posture"])
def test_steered_legs_with_a_lateral_hold_run_compiled(name, mode, monkeypatch):
    """Steered legs that also move their wheel sideways (the lateral hold of
    hylos.control.leg_corrections inside the steering fixed point): the tick runs the compiled
    inverse velocity (the reference is never called) and gives the reference's command."""
    import hylos.control.controller as controller_module
    from hylos.control.controller import PostureController, SensorReading

    v = _vehicle(name)
    if TreeInverseVelocity.for_vehicle(v) is None:
        pytest.skip("numba not available (HYLOS_JIT=0)")
    rng = np.random.default_rng(11)
    readings = []
    for _ in range(4):
        q, _, v_t, pitch, roll, _, _ = _inputs(v, rng)
        readings.append((SensorReading(np.asarray(pitch), np.asarray(roll), q), v_t))
    ref = PostureController(v, mode=mode, fast=False, guard=False)
    expected = [ref.step(r, v_t) for r, v_t in readings]

    def refuse(*args, **kwargs):
        raise AssertionError("the reference inverse velocity ran on the compiled path")

    monkeypatch.setattr(controller_module, "posture_inverse_velocity", refuse)
    fast = PostureController(v, mode=mode, fast=True, guard=False)
    assert fast._lateral is not None and fast._has.any()  # the case of this test
    for (r, v_t), cb in zip(readings, expected, strict=True):
        ca = fast.step(r, v_t)
        for key in ("qdot", "steering", "p", "pdot", "scale"):
            np.testing.assert_allclose(getattr(ca, key), getattr(cb, key), atol=1e-9, err_msg=key)
