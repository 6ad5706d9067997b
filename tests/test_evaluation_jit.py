"""The compiled batch evaluation (hylos.kinetostatics.evaluation_jit) equals the reference
hylos.analysis.evaluate: contacts, Eq. 13 forces, rho, theta, m_s and Phi, to 1e-9."""

from __future__ import annotations

import math
import os
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest

from hylos.analysis import evaluate
from hylos.errors import SingularConfigurationError
from hylos.geometry.rotations import platform_to_world
from hylos.kinetostatics.evaluation_jit import compiled_criteria
from hylos.model.registry import get_vehicle
from hylos.posture import place_on_terrain
from hylos.terrain import PlaneTerrain
from hylos.terrain.heightfield import HeightfieldTerrain

pytestmark = pytest.mark.skipif(
    os.environ.get("HYLOS_JIT", "1").strip() == "0", reason="compiled path switched off"
)

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
ANY = {"allow_off_ground": True, "allow_outside_limits": True}


def _bumpy() -> HeightfieldTerrain:
    x = np.linspace(-3.0, 3.0, 61)
    y = np.linspace(-2.0, 2.0, 41)
    X, Y = np.meshgrid(x, y)
    heights = 0.05 * np.sin(2.1 * X) * np.cos(1.7 * Y) + 0.12 * X
    return HeightfieldTerrain(heights, (0.1, 0.1), (-3.0, -2.0))


def _configurations(vehicle, terrain, n, spread, seed=0):
    """n configurations near the nominal one, each posture joint moved at random (the wheels
    then float or sink a little: evaluate is asked to allow it), at the nominal pose."""
    rng = np.random.default_rng(seed)
    pose = place_on_terrain(vehicle, vehicle.q_nominal, terrain)
    q = np.broadcast_to(vehicle.q_nominal, (n,) + vehicle.q_nominal.shape).copy()
    free = vehicle.role_mask("posture")
    q[:, free] += rng.uniform(-spread, spread, size=(n, int(free.sum())))
    steer = vehicle.role_mask("steering")
    q[:, steer] += rng.uniform(-0.3, 0.3, size=(n, int(steer.sum())))
    tilt = rng.uniform(-0.05, 0.05, size=(n, 3))
    R = pose.rotation @ platform_to_world(tilt[:, 0], tilt[:, 1], tilt[:, 2])
    pos = pose.position + rng.uniform(-0.01, 0.01, size=(n, 3))
    return q, pos, R


def _assert_equal(fast, ref):
    assert fast is not None
    for name in ("forces", "rho", "theta", "margin", "phi"):
        a, b = getattr(fast, name), getattr(ref, name)
        assert np.array_equal(np.isfinite(a), np.isfinite(b)), name
        fin = np.isfinite(b)
        scale = 1.0 + np.abs(b[fin])
        assert np.all(np.abs(a[fin] - b[fin]) <= 1e-9 * scale), name
    assert np.allclose(fast.gap, ref.contact.gap, rtol=0, atol=1e-12)
    assert np.allclose(fast.point_world, ref.contact.point_world, rtol=0, atol=1e-12)
    assert np.allclose(fast.com_world, ref.com_world, rtol=0, atol=1e-12)


VEHICLES = ("hylos", "quadruped", "quad_steer.xml", "rover6.urdf", "slider4.xml", "skid4.urdf")


def _vehicle(name):
    return get_vehicle(ZOO / name if "." in name else name)


@pytest.mark.parametrize("name", VEHICLES)
@pytest.mark.parametrize("contact_model", ["exact", "paper"])
def test_equal_to_evaluate_on_a_slope(name, contact_model):
    v = _vehicle(name)
    terrain = PlaneTerrain(math.radians(17.0), math.radians(35.0))
    q, pos, R = _configurations(v, terrain, 40, 0.15)
    fast = compiled_criteria(v, q, pos, R, terrain, contact_model)
    ref = evaluate(v, q, pos, R, terrain, contact_model=contact_model, **ANY)
    _assert_equal(fast, ref)
    assert np.any(np.isfinite(ref.phi)) and np.any(ref.margin > 0)  # not all degenerate


@pytest.mark.parametrize("name", ("hylos", "quadruped"))
@pytest.mark.parametrize("method", ["force-angle", "axis-centre"])
def test_phi_and_forces_within_1e12_of_evaluate(name, method):
    # the compiled kernels multiply by reciprocals where the reference divides (issue 14's
    # throughput): the answers stay within 1e-12 (relative) of the NumPy reference
    v = _vehicle(name)
    terrain = PlaneTerrain(math.radians(23.0), math.radians(110.0))
    q, pos, R = _configurations(v, terrain, 400, 0.1, seed=5)
    fast = compiled_criteria(v, q, pos, R, terrain, stability_method=method)
    ref = evaluate(v, q, pos, R, terrain, stability_method=method, **ANY)
    fin = np.isfinite(ref.phi)
    assert fin.sum() > 100
    if name == "hylos":  # (a tree vehicle's chain equals MuJoCo's to ~1e-15 m, which a wheel
        # close to lifting amplifies in rho and Phi: 3e-12 relative there before these kernels)
        assert np.all(np.abs(fast.phi[fin] - ref.phi[fin]) <= 1e-12 * ref.phi[fin])
    weight = float(np.max(np.abs(ref.forces[fin])))
    assert np.all(np.abs(fast.forces[fin] - ref.forces[fin]) <= 1e-12 * weight)
    assert np.all(np.abs(fast.theta[fin] - ref.theta[fin]) <= 1e-12)


@pytest.mark.parametrize("name", ("hylos", "quad_steer.xml"))
def test_equal_on_a_heightfield_axis_centre_and_lumped_mass(name):
    v = _vehicle(name)
    terrain = _bumpy()
    q, pos, R = _configurations(v, terrain, 30, 0.1, seed=3)
    for method, lump in (("force-angle", False), ("axis-centre", True)):
        fast = compiled_criteria(
            v, q, pos, R, terrain, stability_method=method, lump_mass=lump, k_s=0.7, k_rho=2.0
        )
        ref = evaluate(
            v, q, pos, R, terrain, stability_method=method, lump_mass=lump, k_s=0.7, k_rho=2.0,
            **ANY,
        )  # fmt: skip
        _assert_equal(fast, ref)


def test_batch_shapes_follow_q():
    v = get_vehicle("hylos")
    terrain = PlaneTerrain(0.2)
    q, pos, R = _configurations(v, terrain, 12, 0.1)
    fast = compiled_criteria(
        v, q.reshape(3, 4, 4, 4), pos.reshape(3, 4, 3), R.reshape(3, 4, 3, 3), terrain
    )
    assert fast.forces.shape == (3, 4, 4, 3) and fast.phi.shape == (3, 4)
    flat = compiled_criteria(v, q, pos, R, terrain)
    assert np.array_equal(fast.phi.reshape(-1), flat.phi)


def test_not_applicable_returns_none():
    v = get_vehicle(ZOO / "rocker6.xml")  # passive joints: the constrained statics
    terrain = PlaneTerrain(0.1)
    assert compiled_criteria(v, v.q_nominal, np.zeros(3), np.eye(3), terrain) is None
    h = get_vehicle("hylos")
    assert (
        compiled_criteria(h, h.q_nominal, np.zeros(3), np.eye(3), terrain, "exact", "static")
        is None
    )


def test_a_flat_wheel_raises_like_the_reference():
    v = get_vehicle("hylos")
    terrain = PlaneTerrain(0.0)
    # platform rolled by 90 deg: every wheel axis along the normal
    R = np.array([[1.0, 0.0, 0.0], [0.0, 0.0, -1.0], [0.0, 1.0, 0.0]])
    with pytest.raises(SingularConfigurationError):
        evaluate(v, v.q_nominal, np.array([0.0, 0.0, 0.5]), R, terrain, **ANY)
    with pytest.raises(SingularConfigurationError):
        compiled_criteria(v, v.q_nominal, np.array([0.0, 0.0, 0.5]), R, terrain)


def test_collinear_contacts_give_no_forces():
    """Four wheels in one line cannot balance the weight (L^t L singular: the reference
    solve_contact_forces raises): the kernel flags them, with NaN forces and Phi = inf."""
    from hylos.kinetostatics.contact import contact_geometry
    from hylos.kinetostatics.evaluation_jit import STATICS_SINGULAR, compiled_evaluation_kernels
    from hylos.kinetostatics.statics import applied_wrench, solve_contact_forces
    from hylos.kinetostatics.velocity import locomotion_matrices, stack_locomotion
    from hylos.model.vehicle import ChainGeometry
    from hylos.terrain.jit import terrain_spec

    center = np.array([[[x, 0.0, -0.3] for x in (-0.3, -0.1, 0.1, 0.3)]])
    sigma = np.broadcast_to([0.0, 1.0, 0.0], center.shape).copy()
    com = np.array([[0.0, 0.05, 0.0]])
    terrain = PlaneTerrain(0.0)
    rw = np.full(4, 0.1)
    chain = ChainGeometry(
        wheel_center=center, wheel_axis=sigma, wheel_rotation=np.empty(0),
        joint_axis=np.empty(0), joint_anchor=np.empty(0), joint_is_slide=np.empty(0),
        subtree_com=np.empty(0), subtree_mass=np.empty(0), com=com, mass=10.0,
    )  # fmt: skip
    pos, R = np.zeros((1, 3)), np.eye(3)[None]
    contact = contact_geometry(pos, R, chain, rw, terrain)
    with pytest.raises(SingularConfigurationError):
        solve_contact_forces(
            stack_locomotion(locomotion_matrices(contact)), applied_wrench(R, com, 10.0)
        )
    out = [np.empty((1, 4, 3)), np.empty((1, 4)), np.empty((1, 4)), np.empty(1), np.empty(1)]
    out += [np.empty((1, 4)), np.empty((1, 4, 3)), np.empty((1, 3)), np.empty(1)]
    status = np.zeros(1, dtype=np.int64)
    kind, tp, tk, tb, tdm = terrain_spec(terrain)
    compiled_evaluation_kernels()["evaluate_batch"](
        center, sigma, com, 10.0, pos, R, rw, False, 1, kind, tp, tk, tb, tdm,
        np.array([0, 1, 3, 2], dtype=np.int64), 0, False, 9.81, 1.0, 1.0, *out, status,
    )  # fmt: skip
    assert status[0] == STATICS_SINGULAR
    assert np.all(np.isnan(out[0])) and np.all(np.isinf(out[1])) and np.isinf(out[4][0])


@pytest.mark.parametrize("name", ("hylos", "quadruped"))
def test_criteria_terms_compiled_equals_its_numpy_path(name, monkeypatch):
    """The optimiser's criteria_terms runs the compiled path; the NumPy one gives the same."""
    import hylos.posture.optimal_problem as op

    v = _vehicle(name)
    terrain = PlaneTerrain(math.radians(25.0))
    q, pos, R = _configurations(v, terrain, 15, 0.1, seed=5)
    fast = op.criteria_terms(v, q, pos, R, terrain)
    monkeypatch.setattr(op, "compiled_criteria", lambda *a, **k: None)
    ref = op.criteria_terms(v, q, pos, R, terrain)
    for field in ("forces", "rho", "theta", "margin", "phi"):
        a, b = getattr(fast, field), getattr(ref, field)
        assert np.array_equal(np.isfinite(a), np.isfinite(b)), field
        fin = np.isfinite(b)
        assert np.all(np.abs(a[fin] - b[fin]) <= 1e-9 * (1 + np.abs(b[fin]))), field


_FAULTS_SCRIPT = """
import resource
import numpy as np
from hylos.kinetostatics.evaluation_jit import compiled_criteria
from hylos.model.registry import get_vehicle
from hylos.posture import place_on_terrain
from hylos.terrain import PlaneTerrain

v, terrain = get_vehicle("hylos"), PlaneTerrain(np.radians(17.0), np.radians(30.0))
pose = place_on_terrain(v, v.q_nominal, terrain)
n = 20_000
q = np.broadcast_to(v.q_nominal, (n,) + v.q_nominal.shape).copy()
pos = np.ascontiguousarray(np.broadcast_to(pose.position, (n, 3)))
R = np.ascontiguousarray(np.broadcast_to(pose.rotation, (n, 3, 3)))
for _ in range(3):
    compiled_criteria(v, q, pos, R, terrain)
before = resource.getrusage(resource.RUSAGE_SELF).ru_minflt
for _ in range(5):
    compiled_criteria(v, q, pos, R, terrain)
print((resource.getrusage(resource.RUSAGE_SELF).ru_minflt - before) / 5)
"""


@pytest.mark.skipif(not sys.platform.startswith("linux"), reason="glibc's malloc, Linux")
def test_repeated_batches_do_not_fault_their_outputs_in_again():
    # ten fresh output arrays of a 20,000-posture batch (7 MB) went back to the OS after each
    # call and were page-faulted in again by the next: 1,645 minor faults per call, a fifth of
    # its CPU time (benchmarks/bench_throughput.py). In a fresh process (another one's earlier
    # allocations can hide it), repeated calls now reuse the heap's pages
    r = subprocess.run([sys.executable, "-c", _FAULTS_SCRIPT], capture_output=True, text=True,
                       timeout=600)  # fmt: skip
    assert r.returncode == 0, r.stderr
    assert float(r.stdout.strip().splitlines()[-1]) < 100  # 7 MB is 1,700 pages of 4 KiB
