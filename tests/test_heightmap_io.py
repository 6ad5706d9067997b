"""Loading heightmaps from 16-bit PNG, NPY and CSV, and their named errors."""

from __future__ import annotations

import imageio.v3 as iio
import numpy as np
import pytest

from hylos.errors import InvalidParameterError, ScenarioError
from hylos.terrain.heightfield import MAX_GRID_SIDE
from hylos.terrain.heightmap_io import load_heightmap, save_heightmap


@pytest.fixture
def grid():
    rng = np.random.default_rng(11)
    return rng.uniform(0.0, 0.3, (6, 9))  # file layout: row 0 = north (largest y)


def test_npy_and_csv_read_as_maps_north_row_first(tmp_path, grid):
    for suffix in (".npy", ".csv"):
        path = tmp_path / f"map{suffix}"
        if suffix == ".npy":
            np.save(path, grid)
        else:
            np.savetxt(path, grid, delimiter=",")
        t = load_heightmap(path, cell=0.1, height_scale=2.0, origin=(0.0, 0.0))
        assert t.shape == grid.shape
        # the file's first row is the largest y; its first column the smallest x
        (xa, xb), (ya, yb) = t.extent
        assert t.height([xa, yb]) == pytest.approx(2.0 * grid[0, 0])
        assert t.height([xb, ya]) == pytest.approx(2.0 * grid[-1, -1])
        assert t.describe()["source_file"] == str(path)


def test_png_16_bit_scaled_by_full_range(tmp_path):
    img = np.array([[0, 65535, 32768], [1000, 2000, 3000]], dtype=np.uint16)
    path = tmp_path / "map.png"
    iio.imwrite(path, img)
    t = load_heightmap(path, cell=(0.2, 0.5), height_scale=0.4, z_offset=-0.1)
    h = t.heights  # grid convention: row 0 = smallest y = the file's last row
    np.testing.assert_allclose(h[1], -0.1 + 0.4 * img[0] / 65535.0)
    np.testing.assert_allclose(h[0], -0.1 + 0.4 * img[1] / 65535.0)
    assert t.cell == (0.2, 0.5)
    # default origin: the map centred on the world origin
    (xa, xb), (ya, yb) = t.extent
    assert xa == pytest.approx(-xb) and ya == pytest.approx(-yb)


def test_save_and_load_round_trip(tmp_path, grid):
    t = load_heightmap(_npy(tmp_path, grid), cell=0.05, origin=(1.0, 2.0))
    for suffix in (".npy", ".csv"):
        out = tmp_path / f"copy{suffix}"
        save_heightmap(t, out)
        back = load_heightmap(out, cell=0.05, origin=(1.0, 2.0))
        np.testing.assert_allclose(back.heights, t.heights, rtol=1e-8)


def _npy(tmp_path, arr, name="a.npy"):
    path = tmp_path / name
    np.save(path, arr)
    return path


@pytest.mark.parametrize(
    "array, match",
    [
        (np.zeros(7), "need a 2-D grid"),
        (np.zeros((2, 3, 4)), "need a 2-D grid"),
        (np.zeros((1, 8)), "at least 2x2"),
        (np.array([[0.0, np.inf], [1.0, np.nan]]), "2 value\\(s\\) are NaN or inf"),
        (np.zeros((MAX_GRID_SIDE + 1, 2), dtype=np.float32), "exceeds 4096"),
        (np.array([["a", "b"], ["c", "d"]]), "need real numbers"),
    ],
)
def test_bad_arrays_name_the_file_and_the_problem(tmp_path, array, match):
    path = _npy(tmp_path, array)
    with pytest.raises(ScenarioError, match=match) as info:
        load_heightmap(path, cell=0.1)
    assert str(path) in str(info.value)


def test_bad_files(tmp_path):
    with pytest.raises(ScenarioError, match="does not exist"):
        load_heightmap(tmp_path / "missing.npy", cell=0.1)
    txt = tmp_path / "map.txt"
    txt.write_text("1,2\n3,4\n")
    with pytest.raises(ScenarioError, match="unknown format '.txt'"):
        load_heightmap(txt, cell=0.1)
    bad_csv = tmp_path / "bad.csv"
    bad_csv.write_text("1,2\n3,oops\n")
    with pytest.raises(ScenarioError, match="comma-separated"):
        load_heightmap(bad_csv, cell=0.1)
    ragged = tmp_path / "ragged.csv"
    ragged.write_text("1,2,3\n4,5\n")
    with pytest.raises(ScenarioError, match=str(ragged).replace(".", "\\.")):
        load_heightmap(ragged, cell=0.1)
    corrupt = tmp_path / "corrupt.png"
    corrupt.write_bytes(b"not a png")
    with pytest.raises(ScenarioError, match="cannot read it as PNG"):
        load_heightmap(corrupt, cell=0.1)
    rgb = tmp_path / "rgb.png"
    iio.imwrite(rgb, np.zeros((4, 4, 3), dtype=np.uint8))
    with pytest.raises(ScenarioError, match="colour channels"):
        load_heightmap(rgb, cell=0.1)


@pytest.mark.parametrize("cell", [0.0, -0.1, float("nan"), (0.1, 0.0)])
def test_bad_cell_size(tmp_path, grid, cell):
    with pytest.raises(InvalidParameterError, match="cell size"):
        load_heightmap(_npy(tmp_path, grid), cell=cell)


@pytest.mark.parametrize("scale", [0.0, -1.0, float("inf")])
def test_bad_height_scale(tmp_path, grid, scale):
    with pytest.raises(InvalidParameterError, match="height scale"):
        load_heightmap(_npy(tmp_path, grid), cell=0.1, height_scale=scale)
