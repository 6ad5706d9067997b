"""HeightfieldTerrain: interpolation, normals, generators, and agreement with MuJoCo's hfield."""

from __future__ import annotations

import math

import mujoco
import numpy as np
import pytest

from hylos.errors import InvalidParameterError
from hylos.sim.mujoco.terrain import add_terrain, mujoco_ground_height
from hylos.terrain.heightfield import (
    ASYMMETRIC_BUMPS,
    MAX_GRID_SIDE,
    HeightfieldTerrain,
    asymmetric_irregular,
    random_rough,
    with_hole,
)
from hylos.terrain.plane import PlaneTerrain


def _bilinear_fn(x, y):
    return 0.1 + 0.2 * x - 0.3 * y + 0.5 * x * y


def _grid(fn, nx=7, ny=5, dx=0.3, dy=0.2, x0=-1.0, y0=-0.5, **kw):
    xs = x0 + dx * np.arange(nx)
    ys = y0 + dy * np.arange(ny)
    X, Y = np.meshgrid(xs, ys)
    return HeightfieldTerrain(fn(X, Y), (dx, dy), (x0, y0), **kw)


def _random_points(t, n, seed=0):
    rng = np.random.default_rng(seed)
    (xa, xb), (ya, yb) = t.extent
    return np.stack([rng.uniform(xa, xb, n), rng.uniform(ya, yb, n)], axis=-1)


def test_bilinear_reproduces_a_bilinear_function_and_its_gradient():
    t = _grid(_bilinear_fn)
    p = _random_points(t, 500)
    x, y = p[:, 0], p[:, 1]
    np.testing.assert_allclose(t.height(p), _bilinear_fn(x, y), atol=1e-12)
    g = t.gradient(p)
    np.testing.assert_allclose(g[:, 0], 0.2 + 0.5 * y, atol=1e-12)
    np.testing.assert_allclose(g[:, 1], -0.3 + 0.5 * x, atol=1e-12)


def test_normal_matches_finite_differences_of_height():
    t = random_rough(4, extent=((0, 2), (0, 1)), cell=0.1, rms=0.05)
    p = _random_points(t, 200, seed=1)
    # keep away from cell edges, where the bilinear gradient jumps
    u = (p - np.array(t.origin)) / np.array(t.cell)
    p = p[np.all((u % 1 > 0.05) & (u % 1 < 0.95), axis=1)]
    h = 1e-6
    gx = (t.height(p + [h, 0]) - t.height(p - [h, 0])) / (2 * h)
    gy = (t.height(p + [0, h]) - t.height(p - [0, h])) / (2 * h)
    n = np.stack([-gx, -gy, np.ones_like(gx)], -1)
    n /= np.linalg.norm(n, axis=-1, keepdims=True)
    np.testing.assert_allclose(t.normal(p), n, atol=1e-6)


def test_from_terrain_samples_a_plane_exactly():
    plane = PlaneTerrain(math.radians(20), downhill_azimuth=math.radians(30), z0=0.1)
    t = HeightfieldTerrain.from_terrain(plane, ((-1, 1), (-0.5, 0.7)), 0.1)
    (xa, xb), (ya, yb) = t.extent
    assert xa == -1 and xb >= 1 - 1e-12 and ya == -0.5 and yb >= 0.7 - 1e-12
    p = _random_points(t, 300)
    np.testing.assert_allclose(t.height(p), plane.height(p), atol=1e-12)
    np.testing.assert_allclose(t.normal(p), plane.normal(p), atol=1e-12)
    assert t.describe()["source"]["type"] == "plane"


def test_triangles_interpolation_is_exact_for_planes_and_agrees_at_nodes():
    tri = _grid(lambda x, y: 0.3 * x - 0.1 * y + 0.05, interpolation="triangles")
    p = _random_points(tri, 200)
    np.testing.assert_allclose(tri.height(p), 0.3 * p[:, 0] - 0.1 * p[:, 1] + 0.05, atol=1e-12)
    rough = random_rough(2, extent=((0, 1), (0, 1)), cell=0.1)
    tri2 = HeightfieldTerrain(rough.heights, rough.cell, rough.origin, interpolation="triangles")
    X, Y = np.meshgrid(rough.x, rough.y)
    nodes = np.stack([X, Y], -1)
    np.testing.assert_allclose(tri2.height(nodes), rough.heights, atol=1e-12)
    np.testing.assert_allclose(rough.height(nodes), rough.heights, atol=1e-12)


def test_outside_policy():
    t = _grid(_bilinear_fn)
    with pytest.raises(InvalidParameterError, match="outside the heightfield"):
        t.height([5.0, 0.0])
    c = _grid(_bilinear_fn, outside="clamp")
    (xa, xb), (ya, yb) = c.extent
    assert c.height([xb + 3.0, 0.1]) == pytest.approx(float(c.height([xb, 0.1])))
    assert c.gradient([xb + 3.0, 0.1])[0] == 0.0


@pytest.mark.parametrize(
    "heights, cell, match",
    [
        (np.zeros(5), 0.1, "2-D"),
        (np.zeros((1, 5)), 0.1, "at least 2x2"),
        (np.zeros((2, 2, 2)), 0.1, "2-D"),
        (np.array([[0.0, np.nan], [0.0, 0.0]]), 0.1, "NaN or inf"),
        (np.zeros((3, 3)), 0.0, "must be > 0"),
        (np.zeros((3, 3)), -1.0, "must be > 0"),
        (np.zeros((MAX_GRID_SIDE + 1, 2)), 0.1, "exceeds the limit"),
    ],
)
def test_bad_grids_are_named(heights, cell, match):
    with pytest.raises(InvalidParameterError, match=match):
        HeightfieldTerrain(heights, cell)


def test_bad_policies():
    with pytest.raises(InvalidParameterError, match="interpolation"):
        HeightfieldTerrain(np.zeros((2, 2)), 0.1, interpolation="cubic")
    with pytest.raises(InvalidParameterError, match="outside policy"):
        HeightfieldTerrain(np.zeros((2, 2)), 0.1, outside="wrap")


def test_heights_are_read_only_copies():
    t = _grid(_bilinear_fn)
    h = t.heights
    h[:] = 99.0
    assert t.heights.max() < 99.0


def test_asymmetric_irregular_profiles_under_each_wheel_track():
    t = asymmetric_irregular()
    x = np.linspace(0.0, 6.0, 301)

    def profile(side):
        out = np.zeros_like(x)
        for c, w, a in ASYMMETRIC_BUMPS[side]:
            u = (x - c) / w
            out += np.where(np.abs(u) < 0.5, a * 0.5 * (1 + np.cos(2 * np.pi * u)), 0.0)
        return out

    left = t.height(np.stack([x, np.full_like(x, 0.15)], -1))
    right = t.height(np.stack([x, np.full_like(x, -0.15)], -1))
    # bilinear between 4 cm nodes of a smooth profile: within a few mm
    np.testing.assert_allclose(left, profile("left"), atol=3e-3)
    np.testing.assert_allclose(right, profile("right"), atol=3e-3)
    assert np.max(np.abs(left - right)) > 0.2  # strongly asymmetric: > 0.2 m across the gauge
    # flat outside the tracks: same height as the nearest track
    far = t.height(np.stack([x, np.full_like(x, 0.5)], -1))
    np.testing.assert_allclose(far, left, atol=3e-3)
    assert asymmetric_irregular(scale=0.5).heights.max() == pytest.approx(t.heights.max() / 2)


def test_random_rough_is_seeded_and_scaled():
    a = random_rough(7, rms=0.02)
    b = random_rough(7, rms=0.02)
    c = random_rough(8, rms=0.02)
    np.testing.assert_array_equal(a.heights, b.heights)
    assert not np.allclose(a.heights, c.heights)
    assert a.heights.std() == pytest.approx(0.02, rel=1e-9)
    assert abs(a.heights.mean()) < 1e-12
    # smooth: the correlation length (0.4 m) keeps slopes moderate
    slope = np.abs(np.diff(a.heights, axis=1)) / a.cell[0]
    assert np.percentile(slope, 99) < 0.5


def test_with_hole_lowers_only_the_disc():
    base = HeightfieldTerrain.from_terrain(PlaneTerrain(0.0), ((-1, 1), (-1, 1)), 0.05)
    holed = with_hole(base, (0.3, -0.2), 0.1, 0.2)
    X, Y = np.meshgrid(base.x, base.y)
    inside = np.hypot(X - 0.3, Y + 0.2) <= 0.1
    diff = base.heights - holed.heights
    np.testing.assert_allclose(diff[inside], 0.2)
    np.testing.assert_allclose(diff[~inside], 0.0)
    assert holed.describe()["hole"]["depth_m"] == 0.2
    with pytest.raises(InvalidParameterError, match="contains no grid node"):
        with_hole(base, (5.0, 5.0), 0.01, 0.1)
    with pytest.raises(InvalidParameterError, match="depth"):
        with_hole(base, (0.0, 0.0), 0.1, -0.1)


# --- MuJoCo agreement -------------------------------------------------------------------------
def _mujoco_heights(terrain, xy):
    spec = mujoco.MjSpec()
    add_terrain(spec, terrain, replace_ground=None)
    model = spec.compile()
    data = mujoco.MjData(model)
    mujoco.mj_forward(model, data)
    return model, mujoco_ground_height(model, data, xy)


def test_mujoco_hfield_matches_the_triangle_interpolant():
    """MuJoCo collides with two triangles per cell (diagonal (i, j)-(i+1, j+1)); its elevation
    data is float32, so agreement is to ~1e-7 of the height range."""
    rng = np.random.default_rng(3)
    h = rng.uniform(-0.1, 0.2, (9, 11))
    bil = HeightfieldTerrain(h, (0.25, 0.15), (-1.2, -0.6))
    tri = HeightfieldTerrain(h, (0.25, 0.15), (-1.2, -0.6), interpolation="triangles")
    xy = _random_points(bil, 1500, seed=5)
    model, z = _mujoco_heights(bil, xy)
    np.testing.assert_allclose(model.hfield_size[0], [1.25, 0.6, h.max() - h.min(), 0.2])
    np.testing.assert_allclose(z, tri.height(xy), atol=1e-6)
    # bilinear differs from the triangles by at most half the cell's twist
    u = (xy - np.array(bil.origin)) / np.array(bil.cell)
    i = np.minimum(np.floor(u[:, 0]).astype(int), h.shape[1] - 2)
    j = np.minimum(np.floor(u[:, 1]).astype(int), h.shape[0] - 2)
    twist = np.abs(h[j, i] - h[j, i + 1] - h[j + 1, i] + h[j + 1, i + 1])
    assert np.all(np.abs(z - bil.height(xy)) <= twist / 2 + 1e-6)


def test_mujoco_tilted_plane_matches_plane_terrain():
    plane = PlaneTerrain(math.radians(25), downhill_azimuth=math.radians(-40), z0=0.05)
    xy = np.random.default_rng(0).uniform(-2, 2, (200, 2))
    _, z = _mujoco_heights(plane, xy)
    np.testing.assert_allclose(z, plane.height(xy), atol=1e-9)


@pytest.mark.parametrize("interpolation", ["bilinear", "triangles"])
@pytest.mark.parametrize("outside", ["raise", "clamp"])
def test_few_point_normals_equal_the_array_path(interpolation, outside):
    """A control tick asks for one normal per wheel: up to 8 points take a plain-float path,
    which must give the array path's numbers bitwise (random points, grid nodes, cell edges
    and the far corner), and leave points outside the grid to the array path's policy."""
    from hylos.terrain.base import normal_from_gradient

    rng = np.random.default_rng(3)
    hf = HeightfieldTerrain(
        rng.normal(size=(7, 9)) * 0.3,
        (0.04, 0.05),
        (-0.1, 0.2),
        interpolation=interpolation,
        outside=outside,
    )
    (xa, xb), (ya, yb) = hf.extent
    for n in range(1, 9):
        for _ in range(40):
            pts = np.column_stack([rng.uniform(xa, xb, n), rng.uniform(ya, yb, n)])
            pts[0] = [xa + 0.04 * rng.integers(0, 9), ya + 0.05 * rng.integers(0, 7)]  # a node
            if n > 1:
                pts[1] = [xb, yb]
            _, gx, gy = hf._height_and_gradient(pts)
            np.testing.assert_array_equal(hf.normal(pts), normal_from_gradient(gx, gy))
            pts3 = np.column_stack([pts, rng.normal(size=n)])  # (n, 3) queries too
            np.testing.assert_array_equal(hf.normal(pts3), normal_from_gradient(gx, gy))
    off = np.array([[xa + 0.01, ya + 0.01], [xb + 0.5, ya + 0.01]])
    if outside == "raise":
        with pytest.raises(InvalidParameterError, match="outside the heightfield"):
            hf.normal(off)
    else:
        _, gx, gy = hf._height_and_gradient(off)
        np.testing.assert_array_equal(hf.normal(off), normal_from_gradient(gx, gy))
    with pytest.raises(InvalidParameterError, match="NaN"):
        hf.normal(np.array([[np.nan, ya]]))
