"""Heightfield terrains: a regular grid of heights, interpolated (generators: terrain.generators).

Grid convention (the same as MuJoCo's ``hfield``): ``heights[j, i]`` is the height [m] at the
world point ``(x0 + i dx, y0 + j dy)``, so *rows are y* (row 0 at the smallest y) and *columns
are x*; ``origin = (x0, y0)`` is the corner of element ``[0, 0]``.

Interpolation (``interpolation=``):

``"bilinear"`` (default)
    In the cell ``[x_i, x_i+1] x [y_j, y_j+1]`` with local coordinates ``s, t`` in [0, 1]::

        h = (1-s)(1-t) h00 + s(1-t) h10 + (1-s)t h01 + s t h11

    and the normal is that of this interpolant, ``(-h_x, -h_y, 1)/norm`` with
    ``h_x = ((1-t)(h10-h00) + t(h11-h01))/dx`` and ``h_y = ((1-s)(h01-h00) + s(h11-h10))/dy``.
    Height is continuous everywhere, the normal is continuous inside cells and jumps across cell
    edges where the surface has a crease (a point on an edge takes the cell above/right of it).
``"triangles"``
    The piecewise-linear surface MuJoCo collides with: each cell split along the diagonal from
    ``(x_i, y_j)`` to ``(x_i+1, y_j+1)`` into two flat triangles (checked against
    ``mujoco.mj_ray`` in ``tests/test_heightfield.py``). Use it when the analysis must see exactly
    the surface of the dynamic simulation. The two agree at grid nodes; between nodes they differ
    by at most ``|h00 - h10 - h01 + h11| / 2`` per cell (the bilinear twist term).

Outside the grid (``outside=``): ``"raise"`` (default) raises
:class:`~hylos.errors.InvalidParameterError` naming the point and the grid's extent — a vehicle
driven off the map is an error, not a flat world; ``"clamp"`` clamps the query to the grid
(the edge heights extend outwards, with a normal whose out-of-grid gradient component is 0).
"""

from __future__ import annotations

import math
from collections.abc import Sequence

import numpy as np
import numpy.typing as npt

from hylos._lazy import lazy_exports
from hylos.errors import InvalidParameterError
from hylos.terrain.base import MAX_COORDINATE, Terrain, normal_from_gradient

INTERPOLATIONS = ("bilinear", "triangles")
OUTSIDE_POLICIES = ("raise", "clamp")
#: largest grid accepted (nodes per side); beyond this a heightmap is almost surely a mistake.
MAX_GRID_SIDE = 4096
#: up to this many points, :meth:`HeightfieldTerrain.normal` runs in plain floats.
_FEW_POINTS = 8


def _pair(value: float | Sequence[float], label: str) -> tuple[float, float]:
    try:
        arr = np.atleast_1d(np.asarray(value, dtype=float))
    except (TypeError, ValueError):
        arr = np.full(3, np.nan)
    if arr.shape == (1,):
        arr = np.repeat(arr, 2)
    if arr.shape != (2,) or not np.all(np.abs(arr) <= MAX_COORDINATE):
        raise InvalidParameterError(
            f"heightfield {label} = {value!r}: need one finite number or a pair (x, y)"
        )
    return float(arr[0]), float(arr[1])


class HeightfieldTerrain(Terrain):
    """A terrain z = h(x, y) given by heights on a regular grid (see the module docstring).

    Parameters
    ----------
    heights : (ny, nx) array [m], ``heights[j, i]`` at ``(x0 + i dx, y0 + j dy)``; at least 2x2,
        finite, at most :data:`MAX_GRID_SIDE` per side.
    cell : grid spacing [m], one number or (dx, dy), > 0.
    origin : (x0, y0) world position of ``heights[0, 0]`` [m].
    interpolation : "bilinear" (default) or "triangles" (MuJoCo's collision surface).
    outside : "raise" (default) or "clamp".
    name : label used in logs and descriptions.
    """

    def __init__(
        self,
        heights: npt.ArrayLike,
        cell: float | Sequence[float],
        origin: Sequence[float] = (0.0, 0.0),
        *,
        interpolation: str = "bilinear",
        outside: str = "raise",
        name: str = "heightfield",
        description: dict | None = None,
    ) -> None:
        h = np.array(heights, dtype=float, copy=True)
        check_height_grid(h, "heightfield")
        dx, dy = _pair(cell, "cell size")
        if dx <= 0 or dy <= 0:
            raise InvalidParameterError(
                f"heightfield cell size ({dx}, {dy}) m: both must be > 0 (e.g. 0.04)"
            )
        x0, y0 = _pair(origin, "origin")
        if interpolation not in INTERPOLATIONS:
            raise InvalidParameterError(
                f"heightfield interpolation {interpolation!r} unknown; choose one of "
                f"{', '.join(INTERPOLATIONS)}"
            )
        if outside not in OUTSIDE_POLICIES:
            raise InvalidParameterError(
                f"heightfield outside policy {outside!r} unknown; choose one of "
                f"{', '.join(OUTSIDE_POLICIES)}"
            )
        h.setflags(write=False)
        self._h = h
        self._rows: list | None = None  # the grid as nested lists (_normals_few), on demand
        self.cell = (dx, dy)
        self.origin = (x0, y0)
        self.interpolation = interpolation
        self.outside = outside
        self.name = name
        self._description = dict(description) if description else {}

    # --- grid facts ------------------------------------------------------------------------
    @property
    def heights(self) -> np.ndarray:
        """A copy of the (ny, nx) height grid [m]."""
        return self._h.copy()

    @property
    def shape(self) -> tuple[int, int]:
        """(ny, nx): number of rows (y) and columns (x)."""
        return self._h.shape  # type: ignore[return-value]

    @property
    def extent(self) -> tuple[tuple[float, float], tuple[float, float]]:
        """((x_min, x_max), (y_min, y_max)) covered by the grid [m]."""
        ny, nx = self._h.shape
        (x0, y0), (dx, dy) = self.origin, self.cell
        return (x0, x0 + (nx - 1) * dx), (y0, y0 + (ny - 1) * dy)

    @property
    def x(self) -> np.ndarray:
        """(nx,) x coordinates of the grid columns [m]."""
        return self.origin[0] + self.cell[0] * np.arange(self._h.shape[1])

    @property
    def y(self) -> np.ndarray:
        """(ny,) y coordinates of the grid rows [m]."""
        return self.origin[1] + self.cell[1] * np.arange(self._h.shape[0])

    def with_heights(self, heights: npt.ArrayLike, name: str | None = None) -> HeightfieldTerrain:
        """The same grid (cell, origin, policies) with other heights."""
        return HeightfieldTerrain(
            heights,
            self.cell,
            self.origin,
            interpolation=self.interpolation,
            outside=self.outside,
            name=self.name if name is None else name,
            description=self._description,
        )

    # --- queries ---------------------------------------------------------------------------
    def _locate(self, xy: npt.ArrayLike) -> tuple[np.ndarray, ...]:
        p = self._xy(xy)
        ny, nx = self._h.shape
        (x0, y0), (dx, dy) = self.origin, self.cell
        u = (p[..., 0] - x0) / dx
        v = (p[..., 1] - y0) / dy
        tol = 1e-9
        outside = (u < -tol) | (u > nx - 1 + tol) | (v < -tol) | (v > ny - 1 + tol)
        if not np.all(np.isfinite(p)):
            raise InvalidParameterError("heightfield query points contain NaN or inf")
        if self.outside == "raise" and np.any(outside):
            k = np.argwhere(outside)[0]
            pt = p[tuple(k)]
            (xa, xb), (ya, yb) = self.extent
            raise InvalidParameterError(
                f"point ({pt[0]:.3f}, {pt[1]:.3f}) m is outside the heightfield {self.name!r} "
                f"(x in [{xa:.3f}, {xb:.3f}], y in [{ya:.3f}, {yb:.3f}] m); enlarge the grid or "
                "build the terrain with outside='clamp'"
            )
        clamped_u = (u < 0) | (u > nx - 1)
        clamped_v = (v < 0) | (v > ny - 1)
        u = np.clip(u, 0.0, nx - 1)
        v = np.clip(v, 0.0, ny - 1)
        i = np.minimum(np.floor(u).astype(int), nx - 2)
        j = np.minimum(np.floor(v).astype(int), ny - 2)
        s = u - i
        t = v - j
        h = self._h
        return s, t, h[j, i], h[j, i + 1], h[j + 1, i], h[j + 1, i + 1], clamped_u, clamped_v

    def _height_and_gradient(self, xy: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        s, t, h00, h10, h01, h11, cu, cv = self._locate(xy)
        dx, dy = self.cell
        if self.interpolation == "bilinear":
            z = (1 - s) * (1 - t) * h00 + s * (1 - t) * h10 + (1 - s) * t * h01 + s * t * h11
            gx = ((1 - t) * (h10 - h00) + t * (h11 - h01)) / dx
            gy = ((1 - s) * (h01 - h00) + s * (h11 - h10)) / dy
        else:
            # diagonal (0,0)-(1,1): lower triangle s >= t has vertices 00, 10, 11
            lower = s >= t
            gx_l, gy_l = h10 - h00, h11 - h10
            gx_u, gy_u = h11 - h01, h01 - h00
            gxs = np.where(lower, gx_l, gx_u)
            gys = np.where(lower, gy_l, gy_u)
            z = h00 + gxs * s + gys * t
            gx, gy = gxs / dx, gys / dy
        gx = np.where(cu, 0.0, gx)
        gy = np.where(cv, 0.0, gy)
        return np.asarray(z, float), np.asarray(gx, float), np.asarray(gy, float)

    def height(self, xy: npt.ArrayLike) -> np.ndarray:
        """Interpolated height [m] at points (..., 2 or 3) -> (...)."""
        return self._height_and_gradient(xy)[0]

    def gradient(self, xy: npt.ArrayLike) -> np.ndarray:
        """(dh/dx, dh/dy) of the interpolant, (..., 2) [-]."""
        _, gx, gy = self._height_and_gradient(xy)
        return np.stack([gx, gy], axis=-1)

    def normal(self, xy: npt.ArrayLike) -> np.ndarray:
        """Unit upward normal of the interpolant, (..., 3)."""
        p = np.asarray(xy, dtype=float)
        if p.ndim == 2 and 0 < p.shape[0] <= _FEW_POINTS and p.shape[1] in (2, 3):
            n = self._normals_few(p)
            if n is not None:
                return n
        _, gx, gy = self._height_and_gradient(p)
        return normal_from_gradient(gx, gy)

    def _normals_few(self, p: np.ndarray) -> np.ndarray | None:
        """:meth:`normal` of a few points (n, 2 or 3) in plain floats: the same operations in
        the same order as the array path (equal to it, tested), without NumPy's cost per
        call, which dominates for the one normal per wheel of a control tick. ``None`` for a
        point outside the grid or not finite (the array path then raises or clamps)."""
        rows = self._rows
        if rows is None:
            rows = self._rows = self._h.tolist()
        ny, nx = self._h.shape
        (x0, y0), (dx, dy) = self.origin, self.cell
        bilinear = self.interpolation == "bilinear"
        out = []
        for x, y, *_ in p.tolist():
            u = (x - x0) / dx
            v = (y - y0) / dy
            if not (0.0 <= u <= nx - 1 and 0.0 <= v <= ny - 1):  # NaN fails too
                return None
            i = min(math.floor(u), nx - 2)
            j = min(math.floor(v), ny - 2)
            s = u - i
            t = v - j
            r0, r1 = rows[j], rows[j + 1]
            h00, h10, h01, h11 = r0[i], r0[i + 1], r1[i], r1[i + 1]
            if bilinear:
                gx = ((1 - t) * (h10 - h00) + t * (h11 - h01)) / dx
                gy = ((1 - s) * (h01 - h00) + s * (h11 - h10)) / dy
            elif s >= t:  # the triangle below the diagonal (0,0)-(1,1): vertices 00, 10, 11
                gx, gy = (h10 - h00) / dx, (h11 - h10) / dy
            else:
                gx, gy = (h11 - h01) / dx, (h01 - h00) / dy
            norm = math.sqrt(gx * gx + gy * gy + 1.0)
            out.append((-gx / norm, -gy / norm, 1.0 / norm))
        return np.array(out)

    def describe(self) -> dict:
        (xa, xb), (ya, yb) = self.extent
        out = {
            "type": "heightfield",
            "name": self.name,
            "shape": list(self.shape),
            "cell_m": list(self.cell),
            "origin_m": list(self.origin),
            "extent_m": [[xa, xb], [ya, yb]],
            "height_range_m": [float(self._h.min()), float(self._h.max())],
            "interpolation": self.interpolation,
            "outside": self.outside,
        }
        out.update(self._description)
        return out

    # --- construction helpers --------------------------------------------------------------
    @classmethod
    def from_terrain(
        cls,
        terrain: Terrain,
        extent: Sequence[Sequence[float]],
        cell: float | Sequence[float],
        **kwargs,
    ) -> HeightfieldTerrain:
        """Sample any terrain on a grid covering ``extent = ((x_min, x_max), (y_min, y_max))``.

        The grid starts at (x_min, y_min); the number of nodes per side is
        ``ceil((max - min)/cell) + 1``, so the grid covers at least the requested extent.
        """
        (xa, xb), (ya, yb) = _extent(extent)
        dx, dy = _pair(cell, "cell size")
        if dx <= 0 or dy <= 0:
            raise InvalidParameterError(f"cell size ({dx}, {dy}) m: both must be > 0")
        what = f"sampling of {getattr(terrain, 'name', 'terrain')!r}"
        nx = grid_nodes(xb - xa, dx, what, ceil=True)
        ny = grid_nodes(yb - ya, dy, what, ceil=True)
        check_grid_size(ny, nx, f"sampling of {getattr(terrain, 'name', 'terrain')!r}")
        xs = xa + dx * np.arange(nx)
        ys = ya + dy * np.arange(ny)
        X, Y = np.meshgrid(xs, ys)
        h = terrain.height(np.stack([X, Y], axis=-1))
        kwargs.setdefault("name", f"sampled {getattr(terrain, 'name', 'terrain')}")
        desc = {"source": terrain.describe()}
        desc.update(kwargs.pop("description", None) or {})
        return cls(h, (dx, dy), (xa, ya), description=desc, **kwargs)


def _extent(extent: Sequence[Sequence[float]]) -> tuple[tuple[float, float], tuple[float, float]]:
    try:
        arr = np.asarray(extent, dtype=float)
    except (TypeError, ValueError):
        arr = np.full(1, np.nan)
    if arr.shape != (2, 2) or not np.all(np.abs(arr) <= MAX_COORDINATE):
        raise InvalidParameterError(
            f"extent = {extent!r}: need ((x_min, x_max), (y_min, y_max)) in metres"
        )
    if not (arr[0, 1] > arr[0, 0] and arr[1, 1] > arr[1, 0]):
        raise InvalidParameterError(f"extent = {extent!r}: each max must exceed its min")
    return (float(arr[0, 0]), float(arr[0, 1])), (float(arr[1, 0]), float(arr[1, 1]))


def grid_nodes(span: float, cell: float, what: str, *, ceil: bool = False) -> int:
    """Nodes along one side, ``round(span / cell) + 1`` (``ceil`` with ``ceil=True``), checked
    against :data:`MAX_GRID_SIDE` *before* anything is allocated; span and cell [m]."""
    for label, value in (("length", span), ("cell size", cell)):
        ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
        if not (ok and math.isfinite(value) and value > 0):
            raise InvalidParameterError(
                f"{what}: {label} = {value!r} m must be a finite number > 0"
            )
    ratio = span / cell
    if not ratio <= MAX_GRID_SIDE:  # also inf
        raise InvalidParameterError(
            f"{what}: {span:g} m at a cell of {cell:g} m is {ratio:.4g} nodes per side, beyond "
            f"the limit of {MAX_GRID_SIDE}; use a cell size >= {span / (MAX_GRID_SIDE - 1):.3g} m"
        )
    return (int(math.ceil(ratio - 1e-9)) if ceil else int(round(ratio))) + 1


def check_grid_size(ny: int, nx: int, what: str) -> None:
    """Raise when a grid is smaller than 2x2 or larger than MAX_GRID_SIDE per side."""
    if ny < 2 or nx < 2:
        raise InvalidParameterError(
            f"{what}: grid of {ny}x{nx} nodes; a heightfield needs at least 2x2"
        )
    if ny > MAX_GRID_SIDE or nx > MAX_GRID_SIDE:
        raise InvalidParameterError(
            f"{what}: grid of {ny}x{nx} nodes exceeds the limit of {MAX_GRID_SIDE} per side; "
            "use a coarser cell size or crop the map"
        )


def check_height_grid(h: np.ndarray, what: str) -> None:
    """Validate a height grid: 2-D, at least 2x2, at most MAX_GRID_SIDE per side, finite."""
    if h.ndim != 2:
        raise InvalidParameterError(
            f"{what}: heights have shape {h.shape}; need a 2-D (rows = y, columns = x) array"
        )
    check_grid_size(h.shape[0], h.shape[1], what)
    bad = ~np.isfinite(h)
    if np.any(bad):
        j, i = np.argwhere(bad)[0]
        raise InvalidParameterError(
            f"{what}: {int(bad.sum())} height(s) are NaN or inf (first at row {j}, column {i}); "
            "fill the holes before use"
        )


#: the generators, in :mod:`hylos.terrain.generators` since it was split from this module;
#: still importable from here (PEP 562, loaded on first use: no import cycle)
_MOVED = {
    name: ("hylos.terrain.generators", name)
    for name in (
        "ASYMMETRIC_BUMPS",
        "UNDULATIONS",
        "UNDULATIONS_BUDGET",
        "asymmetric_irregular",
        "asymmetric_undulations",
        "random_rough",
        "undulation_profiles",
        "with_hole",
    )
}
__getattr__, __dir__ = lazy_exports(__name__, _MOVED, globals())
