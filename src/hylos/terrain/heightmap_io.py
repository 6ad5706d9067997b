"""Heightmaps from files: 16-bit PNG, NPY or CSV, into a :class:`HeightfieldTerrain`.

All three formats are read *as a map is viewed*: the first row of the file is the far edge
(largest y, "north"), columns run along +x. The loader flips the rows into the grid convention
of :mod:`hylos.terrain.heightfield` (row 0 at the smallest y), so the same picture gives the same
terrain whatever its format.

Heights [m] are ``z_offset + height_scale * value`` where ``value`` is

* PNG: the pixel value divided by its full scale (65535 for 16-bit, 255 for 8-bit), in [0, 1];
  a colour image is refused (convert it to greyscale first);
* NPY / CSV: the stored number as is (so ``height_scale = 1`` means the file holds metres).

Validation (each failure names the file and what would be right): the file exists and parses;
the array is 2-D with at least 2x2 and at most :data:`~hylos.terrain.heightfield.MAX_GRID_SIDE`
nodes per side; no NaN or inf; cell size and height scale finite and > 0.
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from pathlib import Path

import numpy as np

from hylos.errors import InvalidParameterError, ScenarioError
from hylos.terrain.base import MAX_COORDINATE
from hylos.terrain.heightfield import MAX_GRID_SIDE, HeightfieldTerrain

HEIGHTMAP_FORMATS = (".png", ".npy", ".csv")


def _check_side(path: Path, rows: int, cols: int) -> None:
    """Refuse a grid beyond MAX_GRID_SIDE per side from its header, before decoding it."""
    if rows > MAX_GRID_SIDE or cols > MAX_GRID_SIDE:
        raise ScenarioError(
            f"heightmap {str(path)!r}: grid of {rows}x{cols} exceeds {MAX_GRID_SIDE} nodes per "
            "side; downsample or crop it"
        )


#: [bytes] largest CSV heightmap read (MAX_GRID_SIDE^2 values of up to 32 characters).
MAX_CSV_BYTES = 32 * MAX_GRID_SIDE**2


def _read_png(path: Path) -> np.ndarray:
    import imageio.v3 as iio

    try:
        from PIL import Image

        with Image.open(path) as header:  # reads the header only: the size before decoding
            cols, rows = header.size
    except ImportError:  # pragma: no cover - pillow is imageio's PNG plugin
        pass
    except Exception as exc:
        raise ScenarioError(f"heightmap {str(path)!r}: cannot read it as PNG ({exc})") from None
    else:
        _check_side(path, rows, cols)
    try:
        img = iio.imread(path, plugin="pillow")
    except Exception as exc:  # imageio raises many types for a corrupt file
        raise ScenarioError(f"heightmap {str(path)!r}: cannot read it as PNG ({exc})") from None
    if img.ndim == 3:
        raise ScenarioError(
            f"heightmap {str(path)!r}: image has {img.shape[2]} colour channels; a heightmap "
            "must be a single-channel (greyscale) 16-bit PNG"
        )
    if img.dtype == np.uint16:
        full = 65535.0
    elif img.dtype == np.uint8:
        full = 255.0
    else:
        raise ScenarioError(
            f"heightmap {str(path)!r}: pixel type {img.dtype}; expected 16-bit (or 8-bit) greyscale"
        )
    return img.astype(float) / full


def _read_npy(path: Path) -> np.ndarray:
    try:
        arr = np.load(path, allow_pickle=False, mmap_mode="r")  # the header first
        if arr.ndim == 2:
            _check_side(path, *arr.shape)
        arr = np.array(arr)
    except ScenarioError:
        raise
    except Exception as exc:
        raise ScenarioError(f"heightmap {str(path)!r}: not a valid .npy array ({exc})") from None
    if not np.issubdtype(arr.dtype, np.number) or np.issubdtype(arr.dtype, np.complexfloating):
        raise ScenarioError(
            f"heightmap {str(path)!r}: array of type {arr.dtype}; need real numbers [m]"
        )
    return arr.astype(float)


def _read_csv(path: Path) -> np.ndarray:
    size = path.stat().st_size
    if size > MAX_CSV_BYTES:
        raise ScenarioError(
            f"heightmap {str(path)!r}: {size / 2**20:.0f} MiB is more than a CSV of "
            f"{MAX_GRID_SIDE}x{MAX_GRID_SIDE} values can hold ({MAX_CSV_BYTES / 2**20:.0f} MiB); "
            "downsample it or save it as .npy"
        )
    try:
        arr = np.loadtxt(path, delimiter=",", dtype=float, ndmin=2)
    except ValueError as exc:
        raise ScenarioError(
            f"heightmap {str(path)!r}: not a comma-separated table of numbers ({exc})"
        ) from None
    return arr


def load_heightmap(
    path: str | Path,
    cell: float | Sequence[float],
    height_scale: float = 1.0,
    *,
    origin: Sequence[float] | None = None,
    z_offset: float = 0.0,
    interpolation: str = "bilinear",
    outside: str = "raise",
) -> HeightfieldTerrain:
    """Load a heightmap file as a terrain.

    Parameters
    ----------
    path : a ``.png`` (16-bit greyscale), ``.npy`` or ``.csv`` file.
    cell : grid spacing [m], one number or (dx, dy), > 0.
    height_scale : metres per unit value (PNG: per full-scale pixel), > 0.
    origin : world (x, y) of the map's south-west corner [m]; default: the map centred on the
        world origin.
    z_offset : height added to every node [m].

    Raises
    ------
    ScenarioError
        The file is missing, of an unknown format, unreadable, or holds a bad array.
    InvalidParameterError
        ``cell`` or ``height_scale`` is not a finite number > 0.
    """
    p = Path(path)
    cells = np.atleast_1d(np.asarray(cell, dtype=float))
    if cells.size not in (1, 2) or not np.all(np.isfinite(cells)) or np.any(cells <= 0):
        raise InvalidParameterError(
            f"heightmap {str(p)!r}: cell size {cell!r} m must be a finite number > 0 "
            "(or a pair (dx, dy)), e.g. 0.04"
        )
    if not (isinstance(height_scale, (int, float)) and math.isfinite(height_scale)):
        raise InvalidParameterError(
            f"heightmap {str(p)!r}: height scale {height_scale!r} must be a finite number > 0"
        )
    if height_scale <= 0:
        raise InvalidParameterError(
            f"heightmap {str(p)!r}: height scale {height_scale} must be > 0 [m per unit]"
        )
    if not (
        isinstance(z_offset, (int, float))
        and not isinstance(z_offset, bool)
        and abs(z_offset) <= MAX_COORDINATE
    ):
        raise InvalidParameterError(
            f"heightmap {str(p)!r}: z_offset {z_offset!r} m must be a finite number within "
            f"+-{MAX_COORDINATE:g} m"
        )
    if not p.is_file():
        raise ScenarioError(f"heightmap {str(p)!r} does not exist")
    suffix = p.suffix.lower()
    readers = {".png": _read_png, ".npy": _read_npy, ".csv": _read_csv}
    if suffix not in readers:
        raise ScenarioError(
            f"heightmap {str(p)!r}: unknown format {suffix or '(no suffix)'!r}; use one of "
            f"{', '.join(HEIGHTMAP_FORMATS)}"
        )
    raw = readers[suffix](p)
    if raw.ndim != 2:
        raise ScenarioError(
            f"heightmap {str(p)!r}: array has shape {raw.shape}; need a 2-D grid (rows, columns)"
        )
    rows, cols = raw.shape
    if rows < 2 or cols < 2:
        raise ScenarioError(
            f"heightmap {str(p)!r}: grid of {rows}x{cols}; a heightmap needs at least 2x2 nodes"
        )
    if rows > MAX_GRID_SIDE or cols > MAX_GRID_SIDE:
        raise ScenarioError(
            f"heightmap {str(p)!r}: grid of {rows}x{cols} exceeds {MAX_GRID_SIDE} nodes per "
            "side; downsample or crop it"
        )
    bad = ~np.isfinite(raw)
    if np.any(bad):
        r, c = np.argwhere(bad)[0]
        raise ScenarioError(
            f"heightmap {str(p)!r}: {int(bad.sum())} value(s) are NaN or inf (first at file row "
            f"{r}, column {c}); fill them before loading"
        )
    heights = z_offset + height_scale * raw[::-1, :]
    dx, dy = (float(cells[0]), float(cells[-1]))
    if origin is None:
        origin = (-(cols - 1) * dx / 2, -(rows - 1) * dy / 2)
    return HeightfieldTerrain(
        heights,
        (dx, dy),
        origin,
        interpolation=interpolation,
        outside=outside,
        name=p.name,
        description={
            "source_file": str(p),
            "height_scale": float(height_scale),
            "z_offset_m": float(z_offset),
        },
    )


def save_heightmap(terrain: HeightfieldTerrain, path: str | Path) -> None:
    """Write a terrain's heights as ``.npy`` or ``.csv`` [m] in the file convention (north row
    first), so that ``load_heightmap(path, terrain.cell, origin=terrain.origin)`` reads it back.
    """
    p = Path(path)
    data = terrain.heights[::-1, :]
    if p.suffix.lower() == ".npy":
        np.save(p, data)
    elif p.suffix.lower() == ".csv":
        np.savetxt(p, data, delimiter=",", fmt="%.9g")
    else:
        raise ScenarioError(f"heightmap {str(p)!r}: can write .npy or .csv, not {p.suffix!r}")
