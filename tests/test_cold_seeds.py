"""The cold solve's rigid nominal seed placed by the compiled placement (hylos.posture.seeds.
_rigid_on_plane) against the readable place_on_terrain + contact_geometry, and cold optimal
postures with either."""

from __future__ import annotations

import math

import numpy as np
import pytest

from hylos.analysis import slope_terrain
from hylos.control import guard_jit
from hylos.kinetostatics.contact import contact_geometry
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.model.registry import get_vehicle
from hylos.posture import seeds
from hylos.posture.optimal import default_clearance, default_posture_bounds, optimal_posture
from hylos.posture.placement import place_on_terrain
from hylos.posture.vector import posture_from_contacts
from hylos.terrain.heightfield import HeightfieldTerrain
from hylos.terrain.plane import PlaneTerrain

V = HylosClosedForm()
needs_numba = pytest.mark.skipif(
    guard_jit.compiled_placement() is None, reason="no compiled placement (HYLOS_JIT=0)"
)


def _reference(vehicle, terrain, xy, yaw, contact_model):
    pose = place_on_terrain(vehicle, vehicle.q_nominal, terrain, xy, yaw, contact_model)
    contact = contact_geometry(
        pose.position, pose.rotation, vehicle.chain(vehicle.q_nominal), vehicle.wheel_radius,
        terrain, contact_model,
    )  # fmt: skip
    return posture_from_contacts(pose.roll, pose.pitch, contact)


@needs_numba
@pytest.mark.parametrize("name", ["hylos", "quadruped"])
@pytest.mark.parametrize("contact_model", ["exact", "paper"])
def test_the_compiled_rigid_seed_equals_the_reference(name, contact_model):
    v = V if name == "hylos" else get_vehicle(name)
    rng = np.random.default_rng(3)
    worst = 0.0
    for _ in range(25):
        terrain = PlaneTerrain(
            rng.uniform(0, math.radians(40)), rng.uniform(-7, 7), rng.uniform(-0.5, 0.5)
        )
        xy, yaw = rng.uniform(-3, 3, 2), float(rng.uniform(-20, 20))
        ref = _reference(v, terrain, xy, yaw, contact_model)
        got = seeds._rigid_on_plane(v, terrain, yaw, contact_model)
        worst = max(worst, float(np.max(np.abs(got - ref))))
    assert worst <= 1e-12


def test_the_compiled_seed_is_only_for_planes():
    hf = HeightfieldTerrain(np.zeros((4, 4)), 1.0)
    assert seeds._rigid_on_plane(V, hf, 0.0, "exact") is None


@needs_numba
def test_cold_solves_are_the_same_with_either_placement(monkeypatch):
    bounds, clearance = default_posture_bounds(V), default_clearance(V)
    cases = [(25, 90), (30, 60), (35, 45), (40, 30), (12, 200), (5, 10)]
    guard_jit.compiled_placement()  # compiled (or loaded) before the first solve
    fast = [optimal_posture(V, slope_terrain(math.radians(s)), math.radians(h), bounds=bounds,
                            clearance=clearance) for s, h in cases]  # fmt: skip
    monkeypatch.setattr(guard_jit, "placement_ready", lambda: False)
    ref = [optimal_posture(V, slope_terrain(math.radians(s)), math.radians(h), bounds=bounds,
                           clearance=clearance) for s, h in cases]  # fmt: skip
    for a, b in zip(fast, ref, strict=True):
        assert a.status == b.status
        assert a.phi == pytest.approx(b.phi, rel=1e-9)
        assert np.allclose(a.p, b.p, atol=1e-7)
        assert a.starts == b.starts
