"""The compiled Newton inverse on planes (hylos.posture.newton_jit) equals the reference
_newton_solve of hylos.posture.newton: same configurations, heights and residuals to 1e-9."""

from __future__ import annotations

import math
import os
from pathlib import Path

import numpy as np
import pytest

from hylos.model.registry import get_vehicle
from hylos.posture import newton
from hylos.posture.newton_jit import compiled_newton_on_planes
from hylos.posture.optimal import nominal_posture_vector

pytestmark = pytest.mark.skipif(
    os.environ.get("HYLOS_JIT", "1").strip() == "0", reason="compiled path switched off"
)

ZOO = Path(__file__).resolve().parents[1] / "examples" / "vehicles"
VEHICLES = ("quadruped", "quad_steer.xml", "rover6.urdf", "slider4.xml")


def _problems(vehicle, n, seed=0):
    """n posture vectors around the nominal one and planes of slopes 0-35 deg in the platform
    frame (any azimuth), as _newton_on_planes hands them to _newton_solve."""
    rng = np.random.default_rng(seed)
    p0 = nominal_posture_vector(vehicle)
    p = np.broadcast_to(p0, (n, p0.size)).copy()
    p[:, :2] += rng.uniform(-0.1, 0.1, size=(n, 2))  # roll, pitch [rad]
    p[:, 2] += rng.uniform(-0.02, 0.02, size=n)  # z_g [m]
    p[:, 3:] += rng.uniform(-0.02, 0.02, size=(n, vehicle.n_legs))  # wheelbases [m]
    eta = rng.uniform(0.0, math.radians(35.0), size=n)
    az = rng.uniform(-math.pi, math.pi, size=n)
    normals = np.stack([np.sin(eta) * np.cos(az), np.sin(eta) * np.sin(az), np.cos(eta)], -1)
    position = np.zeros((n, 3))
    position[:, 2] = -p[:, 2]
    q0 = np.broadcast_to(vehicle.q_nominal, (n,) + vehicle.q_nominal.shape).copy()
    return p, normals, position, q0


@pytest.mark.parametrize("name", VEHICLES)
@pytest.mark.parametrize("contact_model", ["exact", "paper"])
def test_equal_to_the_reference_newton(name, contact_model):
    """Equal to 1e-9, or within the reference's own sensitivity: where stage 1 ends at an
    ill-conditioned optimum (legs with abduction) the reference's answer moves by up
    to 1e-5 rad when its start moves by 1e-12, so rounding (LAPACK's solve here, a Cholesky
    there) moves it as much; both answers then satisfy the posture equations."""
    v = get_vehicle(ZOO / name if "." in name else name)
    p, normals, position, q0 = _problems(v, 12)
    fast = compiled_newton_on_planes(v, p, normals, position, contact_model, q0, 1e-12, 50)
    assert fast is not None
    planes = newton._PlanesThroughOrigin(normals)
    eye = np.broadcast_to(np.eye(3), (p.shape[0], 3, 3))

    def reference(start):
        return newton._newton_solve(v, p, eye, planes, position, contact_model, start, 1e-12, 50)

    q, pos, F, _ = reference(q0)
    q_moved, _, F_moved, _ = reference(q0 + 1e-12)
    per_q = np.max(np.abs(q_moved - q), axis=(1, 2))
    per_F = np.max(np.abs(F_moved - F), axis=1)
    tol_q = 1e-9 + 100 * np.where(per_q > 1e-11, per_q, 0.0)
    tol_F = 1e-9 + 100 * np.where(per_F > 1e-11, per_F, 0.0)
    assert np.all(np.max(np.abs(fast[0] - q), axis=(1, 2)) <= tol_q)
    assert np.all(np.max(np.abs(fast[1] - pos), axis=1) <= tol_q)
    assert np.all(np.max(np.abs(fast[2] - F), axis=1) <= tol_F)
    solved = np.max(np.abs(F), axis=-1) < 1e-9
    assert np.sum(solved) >= 6  # most of them solved
    assert np.array_equal(np.max(np.abs(fast[2]), axis=-1) < 1e-9, solved)
    assert np.sum(per_q <= 1e-11) >= 4  # well-conditioned elements: held to 1e-9


def test_newton_inverse_uses_it_and_gives_the_same_answer(monkeypatch):
    """newton_inverse on a plane (the slope maps' and the optimiser's case) runs the kernel;
    with it switched off the reference gives the same answer (rover6: well conditioned)."""
    from hylos.posture.inverse import newton_inverse
    from hylos.terrain import PlaneTerrain

    v = get_vehicle(ZOO / "rover6.urdf")
    p, *_ = _problems(v, 6, seed=1)
    terrain = PlaneTerrain(math.radians(20.0))
    yaw = np.linspace(0.0, 3.0, 6)
    calls = []
    kernel = newton.compiled_newton_on_planes

    def spy(*args, **kwargs):
        calls.append(1)
        return kernel(*args, **kwargs)

    monkeypatch.setattr(newton, "compiled_newton_on_planes", spy)
    fast = newton_inverse(v, p, terrain, np.zeros((6, 2)), yaw)
    assert calls
    monkeypatch.setattr(newton, "compiled_newton_on_planes", lambda *a, **k: None)
    ref = newton_inverse(v, p, terrain, np.zeros((6, 2)), yaw)
    for a, b in zip(fast[:4], ref[:4], strict=True):
        assert np.max(np.abs(a - b)) < 1e-9
