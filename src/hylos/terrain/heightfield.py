"""Heightfield terrains: a regular grid of heights, interpolated, and terrain generators.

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


# --- generators -----------------------------------------------------------------------------
def _smoothstep(x: np.ndarray) -> np.ndarray:
    x = np.clip(x, 0.0, 1.0)
    return x * x * (3 - 2 * x)


def _cosine_bump(x: np.ndarray, centre: float, length: float) -> np.ndarray:
    """A raised-cosine bump of unit height and base ``length`` centred at ``centre``."""
    u = (x - centre) / length
    return np.where(np.abs(u) < 0.5, 0.5 * (1 + np.cos(2 * np.pi * u)), 0.0)


#: The fixed profiles of :func:`asymmetric_irregular`: per side, a list of raised-cosine bumps
#: (centre x [m], base length [m], height at scale 1 [m]). Left and right differ on purpose
#: (Figs 9 and 15): the bumps alternate sides and overlap, so pitch and roll vary independently.
ASYMMETRIC_BUMPS: dict[str, tuple[tuple[float, float, float], ...]] = {
    "left": ((1.0, 0.8, 0.05), (2.6, 2.0, 0.18), (4.4, 0.8, 0.05), (5.6, 1.2, -0.05)),
    "right": ((1.6, 0.8, 0.04), (2.7, 1.6, -0.05), (4.0, 0.8, -0.03), (5.0, 1.4, 0.12)),
}


def _track_grid(
    length: float, width: float, cell: float, start: float, generator: str
) -> tuple[np.ndarray, np.ndarray]:
    """Grid coordinates x (along the drive, from ``start``) and y (centred) [m]."""
    nx = grid_nodes(length, cell, generator)
    ny = grid_nodes(width, cell, generator)
    if not (math.isfinite(start) and abs(start) <= MAX_COORDINATE):
        raise InvalidParameterError(
            f"{generator}: start = {start!r} m must be within +-{MAX_COORDINATE:g}"
        )
    check_grid_size(ny, nx, generator)
    return start + cell * np.arange(nx), -width / 2 + cell * np.arange(ny)


def _blend_tracks(hl: np.ndarray, hr: np.ndarray, y: np.ndarray, half_gauge: float) -> np.ndarray:
    """Heights (ny, nx) with profile hl under y = +half_gauge and hr under y = -half_gauge,
    blended across by a smoothstep: h = h_m + h_d (2 S((y + g)/(2 g)) - 1)."""
    hm, hd = 0.5 * (hl + hr), 0.5 * (hl - hr)
    side = 2 * _smoothstep((y + half_gauge) / (2 * half_gauge)) - 1
    return hm[None, :] + side[:, None] * hd[None, :]


def asymmetric_irregular(
    scale: float = 1.0,
    length: float = 7.0,
    width: float = 1.2,
    cell: float = 0.04,
    half_gauge: float = 0.15,
    start: float = -0.8,
    name: str | None = None,
) -> HeightfieldTerrain:
    """The fixed asymmetric irregular terrain (our stand-in for Figs 9 and 15).

    The vehicle drives along world +x from x = 0 (heading 0). The left wheels (y = +half_gauge)
    see the profile ``h_L(x)`` and the right wheels (y = -half_gauge) ``h_R(x)``, each a sum of
    the raised-cosine bumps of :data:`ASYMMETRIC_BUMPS` multiplied by ``scale``. Across the track
    the surface blends the two profiles with a smoothstep::

        h(x, y) = h_m(x) + h_d(x) (2 S((y + g)/(2 g)) - 1),   h_m = (h_L + h_R)/2,
        h_d = (h_L - h_R)/2,  g = half_gauge,  S = smoothstep

    so under each wheel track the height is exactly its side's profile and it stays flat beyond
    the tracks. At ``scale = 1`` (``paper-sim-irregular``) the largest cross-track height
    difference is about 0.25 m over the 0.30 m gauge (with a peak cross slope of about 40 deg):
    the rigid nominal Hylos tips over there at 0.30 m/s. ``scale = 0.5`` is the gentler
    laboratory-like terrain of ``paper-exp-irregular``.

    Parameters
    ----------
    scale : height multiplier [-].
    length : grid length along x [m], starting at ``start``.
    width : grid width along y [m], centred on y = 0.
    cell : grid spacing [m].
    """
    if not (math.isfinite(scale) and scale >= 0):
        raise InvalidParameterError(f"scale = {scale!r}: need a finite number >= 0")
    if not (math.isfinite(half_gauge) and 0 < half_gauge < width / 2):
        raise InvalidParameterError(
            f"half_gauge = {half_gauge!r} m must be in (0, width/2 = {width / 2})"
        )
    x, y = _track_grid(length, width, cell, start, "asymmetric_irregular")
    hl = sum(a * _cosine_bump(x, c, w) for c, w, a in ASYMMETRIC_BUMPS["left"]) * scale
    hr = sum(a * _cosine_bump(x, c, w) for c, w, a in ASYMMETRIC_BUMPS["right"]) * scale
    h = _blend_tracks(hl, hr, y, half_gauge)
    return HeightfieldTerrain(
        h,
        cell,
        (x[0], y[0]),
        name=name or f"asymmetric irregular x{scale:g}",
        description={
            "generator": "asymmetric_irregular",
            "scale": scale,
            "half_gauge_m": half_gauge,
            "bumps": {k: [list(b) for b in v] for k, v in ASYMMETRIC_BUMPS.items()},
        },
    )


def random_rough(
    seed: int,
    extent: Sequence[Sequence[float]] = ((-1.0, 6.0), (-1.0, 1.0)),
    cell: float = 0.04,
    rms: float = 0.03,
    correlation_length: float = 0.4,
    hurst: float = 0.8,
    name: str | None = None,
) -> HeightfieldTerrain:
    """Seeded smooth random rough terrain: filtered Gaussian (fractal) noise.

    White noise from ``np.random.default_rng(seed)`` is shaped in the Fourier domain by the
    power spectrum of a self-affine surface with roll-off, ``P(k) = (1 + (k L)^2)^-(1 + H)``
    (L the correlation length [m], H the Hurst exponent in (0, 1]: rougher for smaller H), made
    zero-mean and scaled to the requested RMS height [m]. The same seed gives the same terrain.
    """
    if not (isinstance(seed, (int, np.integer)) and seed >= 0):
        raise InvalidParameterError(f"seed = {seed!r}: need an integer >= 0")
    for label, value, hi in (("rms", rms, 100.0), ("correlation_length", correlation_length, 1e3)):
        ok = isinstance(value, (int, float, np.floating)) and not isinstance(value, bool)
        if not (ok and math.isfinite(value) and 0 < value <= hi):
            raise InvalidParameterError(f"{label} = {value!r}: need a number in (0, {hi:g}] m")
    if not (isinstance(hurst, (int, float, np.floating)) and 0 < hurst <= 1):
        raise InvalidParameterError(f"hurst = {hurst!r}: must be in (0, 1]")
    (xa, xb), (ya, yb) = _extent(extent)
    nx = grid_nodes(xb - xa, cell, "random_rough")
    ny = grid_nodes(yb - ya, cell, "random_rough")
    check_grid_size(ny, nx, "random_rough")
    rng = np.random.default_rng(seed)
    noise = rng.standard_normal((ny, nx))
    kx = 2 * np.pi * np.fft.rfftfreq(nx, d=cell)
    ky = 2 * np.pi * np.fft.fftfreq(ny, d=cell)
    k = np.hypot(ky[:, None], kx[None, :])
    amplitude = (1 + (k * correlation_length) ** 2) ** (-(1 + hurst) / 2)
    h = np.fft.irfft2(np.fft.rfft2(noise) * amplitude, s=(ny, nx))
    h -= h.mean()
    spread = h.std()
    if not (np.isfinite(spread) and spread > 1e-12 * rms):
        raise InvalidParameterError(
            f"random_rough: the filtered noise is flat on this grid (correlation length "
            f"{correlation_length:g} m against a {cell:g} m cell); use a shorter correlation "
            "length or a larger extent"
        )
    h *= rms / spread
    return HeightfieldTerrain(
        h,
        cell,
        (xa, ya),
        name=name or f"random rough seed {seed}",
        description={
            "generator": "random_rough",
            "seed": int(seed),
            "rms_m": rms,
            "correlation_length_m": correlation_length,
            "hurst": hurst,
        },
    )


def with_hole(
    terrain: HeightfieldTerrain,
    center: Sequence[float],
    radius: float,
    depth: float,
    name: str | None = None,
) -> HeightfieldTerrain:
    """A copy of ``terrain`` with a flat-bottomed circular pit (the 'wheel losing contact' fault).

    Every grid node within ``radius`` [m] of ``center`` (x, y) is lowered by ``depth`` [m]; the
    wall is one cell wide (as steep as the grid allows). Choose ``radius`` larger than the wheel
    radius and ``depth`` larger than the leg can reach so that a wheel over the hole hangs free.
    """
    cx, cy = _pair(center, "hole centre")
    for label, value in (("radius", radius), ("depth", depth)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidParameterError(f"hole {label} = {value!r}: need a finite number > 0 m")
    X, Y = np.meshgrid(terrain.x, terrain.y)
    inside = np.hypot(X - cx, Y - cy) <= radius
    if not np.any(inside):
        raise InvalidParameterError(
            f"hole at ({cx}, {cy}) m with radius {radius} m contains no grid node of "
            f"{terrain.name!r} (cell {terrain.cell[0]} m); move it onto the grid or enlarge it"
        )
    h = terrain.heights
    h[inside] -= depth
    out = terrain.with_heights(h, name=name or f"{terrain.name} with hole")
    out._description = dict(terrain._description)
    out._description.update({"hole": {"center_m": [cx, cy], "radius_m": radius, "depth_m": depth}})
    return out


# --- asymmetric undulations (the terrain of paper-sim-irregular) --------------------------------
def _plateau(x: np.ndarray, centre: float, top: float, ramp: float) -> np.ndarray:
    """A unit plateau: 1 on ``|x - centre| <= top/2``, 0 beyond ``top/2 + ramp``, smoothstep
    ramps of length ``ramp`` [m] in between (C1; largest slope 1.5/ramp [1/m])."""
    return _smoothstep((top / 2 + ramp - np.abs(x - centre)) / ramp)


#: The fixed profiles of :func:`asymmetric_undulations`: per side, smooth plateaus
#: (centre x [m], top length [m], ramp length [m], height [m]); ``top = 0`` is a smooth bump of
#: base ``2 ramp``. A broad ridge under the left track and a broad hollow under the right one
#: hold a left-right height difference of 0.22 m (ground roll 36.3 deg, beyond the rigid
#: nominal posture's side tip angle of 35.1 deg); the bumps at x = 1.6 and 5.7 m are the same on
#: both sides (pitch only, no twist), those at 0.95 (left) and 5.1 m (right) one-sided. The
#: design budget is in :func:`asymmetric_undulations`; :data:`UNDULATIONS_BUDGET` its bounds.
UNDULATIONS: dict[str, tuple[tuple[float, float, float, float], ...]] = {
    "left": (
        (0.95, 0.0, 0.45, 0.020),
        (1.60, 0.0, 0.40, 0.040),
        (3.50, 0.90, 2.60, 0.125),
        (5.70, 0.0, 0.45, -0.040),
    ),
    "right": (
        (1.60, 0.0, 0.40, 0.040),
        (3.55, 0.80, 2.65, -0.095),
        (5.10, 0.0, 0.45, 0.020),
        (5.70, 0.0, 0.45, -0.040),
    ),
}


#: The design bounds of :func:`asymmetric_undulations` (checked on the grid in
#: ``tests/test_sim_terrain.py``), for Hylos at v = 0.30 m/s:
#: ``rigid_tip_difference_m``: left-right difference d at the rigid side tip angle (35.1 deg
#: over the 0.30 m gauge); ``difference_min_peak_m`` / ``tip_length_min_m``: the wheels' d must
#: reach this [m] and stay >= the tip difference over this length [m]; ``difference_slope_max``
#: (|dd/dx|), ``leg_slope_max`` (|de_i/dx|, 0.06 m/s = half the hip's 0.12 m/s) and
#: ``twist_slope_per_leg_max`` (|dtau/dx| / 4 <= k_w / v = 0.01 / 0.30) [m/m];
#: ``leg_extension_min_m`` / ``leg_retraction_max_m``: range of e_i [m] (stroke -0.118/+0.166).
UNDULATIONS_BUDGET: dict[str, float] = {
    "rigid_tip_difference_m": 0.211,
    "difference_min_peak_m": 0.215,
    "tip_length_min_m": 1.2,
    "difference_slope_max": 0.20,
    "leg_slope_max": 0.20,
    "twist_slope_per_leg_max": 0.01 / 0.30,
    "leg_extension_min_m": -0.112,
    "leg_retraction_max_m": 0.15,
}


def undulation_profiles(x: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray]:
    """The left and right track profiles ``(h_L(x), h_R(x))`` [m] of
    :func:`asymmetric_undulations` (sums of the plateaus of :data:`UNDULATIONS`)."""
    xs = np.asarray(x, dtype=float)
    out = []
    for side in ("left", "right"):
        h = np.zeros_like(xs)
        for c, top, ramp, a in UNDULATIONS[side]:
            h = h + a * _plateau(xs, c, top, ramp)
        out.append(h)
    return out[0], out[1]


def asymmetric_undulations(
    length: float = 8.2,
    width: float = 1.2,
    cell: float = 0.04,
    half_gauge: float = 0.15,
    start: float = -0.8,
    name: str | None = None,
) -> HeightfieldTerrain:
    """The fixed terrain of ``paper-sim-irregular`` (our stand-in for Fig. 9, Section 5.2).

    The vehicle drives along world +x from x = 0 (heading 0). The left wheels (y = +half_gauge)
    see ``h_L(x)``, the right wheels ``h_R(x)`` (:func:`undulation_profiles`, the table
    :data:`UNDULATIONS`); across the track the two are blended by a smoothstep exactly as in
    :func:`asymmetric_irregular` (each track sees its own profile, flat beyond the tracks).

    Design (fixed; Hylos defaults of ``model/data/hylos.toml``, speed v = 0.30 m/s; the
    numbers are those of the profiles, checked on the grid in ``tests/test_sim_terrain.py``):

    * *The rigid nominal posture tips over*: its side tip angle is 35.1 deg (force-angle
      margin m_s = 0 on a plane across the heading), a left-right difference
      ``d = h_L - h_R`` of 0.30 tan(35.1 deg) = 0.211 m over the 2 l_y = 0.30 m gauge. Here
      d = 0.22 m (36.3 deg) on x in [3.15, 3.95] and d >= 0.211 m on 1.49 m, longer than the
      0.60 m wheelbase: both axles stand on it for about 0.9 m (3 s). On the 0.04 m grid the
      tracks (y = +-0.15, between grid rows) see 98.6 % of it: 0.217 m (36.0 deg), on 1.37 m.
    * *Leg stroke*: with pitch 0, constant z_g and the nominal wheelbase (Eq. 28), a wheel
      centre (x = l_1 from its hip, |alpha| <= 50 deg, |beta + 90| <= 50 deg) reaches from
      0.118 m below to 0.166 m above its nominal height. Zero pitch and roll at constant z_g
      ask leg i for ``e_i = h_i - mean_j h_j`` (wheels at x +- 0.30 m): here e in
      [-0.110, +0.111] m, 7 % from the lower stop on the plateau.
    * *Leg speed*: the hip at 0.6 rad/s moves a wheel vertically at l_1 0.6 = 0.12 m/s at the
      nominal posture (0.048 m/s at full extension, where the knee limits). The largest demand
      ``v |de_i/dx|`` is 0.30 x 0.184 = 0.055 m/s (on the common bumps, where the legs are near
      nominal), under half of 0.12 m/s.
    * *Twist* (the leg-height mode ``(+1, -1, -1, +1)`` no posture change produces): only the
      load balancing of :mod:`hylos.control.load_balance` follows it, at most k_w = 0.01 m/s
      per leg (its default). The ramps of d are 2.6 m long so that the twist
      ``tau = h_FL - h_FR - h_RL + h_RR`` asks at most ``v |dtau/dx| / 4`` = 0.0096 m/s per leg
      (|tau| <= 0.086 m); faster twists leave a wheel in the air (measured with 1.5 m ramps).
    * *Roll lag*: the P loop of Eq. (24) with gain K lags a ground roll rate w by about w/K
      (+ the 10 Hz hold); |dd/dx| <= 0.18 is w <= 0.18 rad/s, a roll error of a few degrees at
      K = 2 /s. The paper's < 1 deg would need w < 2 deg/s, i.e. ramps of d over 5 m each.

    The features lie in x in [0.45, 6.60] m (the vehicle starts on flat ground at x = 0 with
    its wheels at x = +-0.30 m); the default grid covers [-0.8, 7.4] m.

    Parameters
    ----------
    length : grid length along x [m], starting at ``start``.
    width : grid width along y [m], centred on y = 0.
    cell : grid spacing [m].
    half_gauge : lateral position of the wheel tracks [m] (Hylos: l_y = 0.15).
    """
    if not (math.isfinite(half_gauge) and 0 < half_gauge < width / 2):
        raise InvalidParameterError(
            f"half_gauge = {half_gauge!r} m must be in (0, width/2 = {width / 2})"
        )
    for label, value in (("length", length), ("cell", cell)):
        if not (math.isfinite(value) and value > 0):
            raise InvalidParameterError(f"{label} = {value!r}: need a finite number > 0 m")
    x, y = _track_grid(length, width, cell, start, "asymmetric_undulations")
    hl, hr = undulation_profiles(x)
    h = _blend_tracks(hl, hr, y, half_gauge)
    return HeightfieldTerrain(
        h,
        cell,
        (x[0], y[0]),
        name=name or "asymmetric undulations",
        description={
            "generator": "asymmetric_undulations",
            "half_gauge_m": half_gauge,
            "undulations": {k: [list(b) for b in v] for k, v in UNDULATIONS.items()},
        },
    )
