"""The compiled terrain queries (hylos.terrain.jit) and the compiled kinematic loop on
heightfields: equal to the terrain classes and to the NumPy loop; off the map is an error."""

from __future__ import annotations

import math

import numpy as np
import pytest

from helpers import assert_logs_equal
from hylos.control.controller import PostureController
from hylos.errors import InvalidParameterError
from hylos.model.hylos_closed_form import HylosClosedForm
from hylos.sim.kinematic import KinematicSimulator
from hylos.terrain.heightfield import HeightfieldTerrain, random_rough
from hylos.terrain.jit import HEIGHTFIELD, compiled_queries, raise_if_off, terrain_spec
from hylos.terrain.plane import PlaneTerrain
from hylos.terrain.profile import two_slopes

VEHICLE = HylosClosedForm()


def _queries():
    q = compiled_queries()
    if q is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    return q


def _grid(interpolation: str, outside: str) -> HeightfieldTerrain:
    rng = np.random.default_rng(3)
    return HeightfieldTerrain(
        rng.uniform(-0.1, 0.1, (7, 9)),
        (0.3, 0.2),
        (-1.0, 0.5),
        interpolation=interpolation,
        outside=outside,
    )


def _batch(terrain, xy):
    q = _queries()
    spec = terrain_spec(terrain)
    h, n = np.empty(len(xy)), np.empty((len(xy), 3))
    q["terrain_batch"](*spec, np.ascontiguousarray(xy, dtype=float), h, n)
    return h, n, spec


@pytest.mark.parametrize("interpolation", ["bilinear", "triangles"])
def test_compiled_heightfield_queries_equal_the_terrain(interpolation):
    ter = _grid(interpolation, "clamp")
    rng = np.random.default_rng(5)
    (xa, xb), (ya, yb) = ter.extent
    xy = np.column_stack([rng.uniform(xa, xb, 400), rng.uniform(ya, yb, 400)])
    # grid nodes, cell edges, the far corner and points off the grid on every side (clamped)
    xy = np.vstack(
        [xy, [[xa, ya], [xb, yb], [xa + 0.3, ya + 0.1], [xa - 0.5, 0.9], [xb + 1, yb + 1]]]
    )
    h, n, spec = _batch(ter, xy)
    np.testing.assert_allclose(h, ter.height(xy), rtol=0, atol=1e-14)
    np.testing.assert_allclose(n, ter.normal(xy), rtol=0, atol=1e-14)
    assert spec[1][8] == 0.0  # clamp: nothing recorded
    # an independent check of the surface: inside a triangle the height is linear, and the
    # normal is orthogonal to the surface's steps (finite differences, small steps)
    e = 1e-6
    inside = xy[:400]
    hx, _, _ = _batch(ter, inside + [e, 0.0])
    hy, _, _ = _batch(ter, inside + [0.0, e])
    slope = np.column_stack([(hx - h[:400]) / e, (hy - h[:400]) / e])
    ok = np.all(np.abs(slope + n[:400, :2] / n[:400, 2:]) < 1e-3, axis=1)
    assert np.mean(ok) > 0.95  # all but points within 1e-6 of a crease


def test_compiled_plane_and_profile_queries_equal_the_terrain():
    rng = np.random.default_rng(6)
    xy = np.column_stack([rng.uniform(-1, 6, 300), rng.uniform(-2, 2, 300)])
    for ter in (PlaneTerrain(math.radians(20), 0.7), two_slopes()):
        h, n, _ = _batch(ter, xy)
        np.testing.assert_allclose(h, ter.height(xy), rtol=0, atol=1e-14)
        np.testing.assert_allclose(n, ter.normal(xy), rtol=0, atol=1e-14)


def test_off_grid_queries_are_recorded_and_raise_the_terrains_error():
    ter = _grid("bilinear", "raise")
    h, _, spec = _batch(ter, np.array([[0.0, 1.0], [0.2, 1.1]]))
    raise_if_off(ter, spec)  # inside: nothing
    assert np.all(np.isfinite(h))
    _, _, spec = _batch(ter, np.array([[0.0, 1.0], [5.0, 1.0], [7.0, 1.0]]))
    assert spec[0] == HEIGHTFIELD and spec[1][8] == 1.0 and spec[1][9] == 5.0
    with pytest.raises(InvalidParameterError, match=r"\(5\.000, 1\.000\) m is outside"):
        raise_if_off(ter, spec)
    _, _, spec = _batch(ter, np.array([[np.nan, 1.0]]))
    with pytest.raises(InvalidParameterError, match="NaN"):
        raise_if_off(ter, spec)


def _logs(terrain, kw, compiled, xy=((0.3, 0.0), (0.6, 0.2)), duration=3.0):
    sim = KinematicSimulator(VEHICLE, terrain, PostureController(VEHICLE, **kw))
    if compiled:
        assert sim._compiled is not None and sim._compiled[1][0] == HEIGHTFIELD
    else:
        sim._compiled = None
    return sim.run_batch(duration, [0.15, 0.0, 0.0], np.array(xy), [0.2, -0.3], heading_gain=1.0)


@pytest.mark.parametrize(
    "interpolation, kw",
    [("bilinear", {}), ("triangles", {"mode": "none"}), ("bilinear", {"normals": "known"})],
)
def test_compiled_loop_on_a_heightfield_equals_the_numpy_loop(interpolation, kw):
    if compiled_queries() is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    ter = random_rough(2, extent=((-1.0, 3.0), (-1.5, 1.5)), rms=0.02)
    if interpolation != "bilinear":
        ter = HeightfieldTerrain(
            ter.heights, ter.cell, ter.origin, interpolation=interpolation, name="tri"
        )
    a_logs, b_logs = _logs(ter, kw, True), _logs(ter, kw, False)
    moved = 0.0
    assert_logs_equal(a_logs, b_logs, atol=1e-9)
    for b in b_logs:
        moved = max(moved, float(np.ptp(b.channels["position"][:, 2])))
    assert moved > 0.005  # the rough ground moved the platform up and down


@pytest.mark.parametrize("rigid", [True, False])
def test_compiled_loop_on_rough_ground_equals_the_numpy_loop_through_tripods(rigid):
    """Issue 17's +-0.23 m grid (201 x 101 nodes, 5 cm cells, bench_kinematic's): rough enough
    that the four-wheel fit leaves a gap at most steps; the tripod supports (solved in score
    order) and the logged criteria (their contact passes over all wheels at once) equal the
    NumPy loop's."""
    if compiled_queries() is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    extent = ((-1.0, 9.0), (-2.5, 2.5))
    base = random_rough(7, extent=extent, cell=0.05, rms=0.02)
    scale = 0.23 / float(np.max(np.abs(base.heights)))
    ter = random_rough(7, extent=extent, cell=0.05, rms=0.02 * scale)
    logs = []
    for compiled in (True, False):
        ctl = PostureController(VEHICLE, **({"mode": "none"} if rigid else {}))
        sim = KinematicSimulator(VEHICLE, ter, ctl)
        if not compiled:
            sim._compiled = None
        xy = np.array([[0.0, 0.0], [0.3, -0.2]])
        logs.append(sim.run_batch(3.0, [0.15, 0.0, 0.0], xy, [0.1, -0.1], heading_gain=1.0))
    assert_logs_equal(logs[0], logs[1], atol=1e-9)
    on = np.concatenate([b.channels["in_contact"] for b in logs[1]])
    assert np.mean(~on.all(axis=1)) > 0.5  # most logged samples rest on a tripod
    assert np.all(np.isfinite(np.concatenate([b.channels["margin"] for b in logs[1]])))


def test_driving_off_a_heightfield_is_the_terrains_error_on_both_paths():
    if compiled_queries() is None:
        pytest.skip("numba not installed or HYLOS_JIT=0")
    ter = random_rough(4, extent=((-1.0, 1.2), (-1.0, 1.0)), rms=0.01)
    for compiled in (True, False):
        with pytest.raises(InvalidParameterError, match="outside the heightfield"):
            _logs(ter, {}, compiled, xy=((0.0, 0.0), (0.1, 0.0)), duration=6.0)
