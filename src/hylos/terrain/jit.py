"""Terrain height and normal queries for compiled loops (numba), the same arithmetic as the
terrain classes.

A terrain is handed to a compiled loop as a *spec* ``(kind, params, knots, blend, dm)`` of
float arrays (:func:`terrain_spec`); :func:`terrain_height` and :func:`terrain_normal` answer
one point at a time with the operations, in the same order, of:

- :class:`~hylos.terrain.plane.PlaneTerrain` (``PLANE``): params = (z0, dh/dx, dh/dy, n_x,
  n_y, n_z);
- :class:`~hylos.terrain.profile.ProfileTerrain` (``PROFILE``): params = (h0, m0, d_x, d_y),
  ``h(s) = h0 + m0 s + sum_k ramp_k(s) dm_k``, ``s = (x, y) . d``; knots, blend, dm the
  breakpoints, half-widths and slope changes;
- :class:`~hylos.terrain.heightfield.HeightfieldTerrain` (``HEIGHTFIELD``), both
  interpolations ("bilinear", "triangles") and both outside policies: params = (x0, y0, dx,
  dy, nx, ny, triangles, clamp, off, off_x, off_y, 1/dx, 1/dy), knots = the heights row by
  row (``heights[j, i]`` at ``knots[j * nx + i]``). The divisions by the cell size and by the
  normal's norm are multiplications by reciprocals here (a division is on the critical path
  of each query: four of them were ~10 ns of a ~40 ns query): the results differ from the
  class's by an ulp or so (tests: 1e-14), and ``floor`` of a clamped (non-negative) cell
  coordinate is its truncation.

Off the grid with ``outside="raise"`` (or at a non-finite point) a compiled loop cannot raise
the terrain's error: the query answers as ``"clamp"`` would and records the first such point in
params (off = 1, off_x, off_y); the caller checks :func:`raise_if_off` after each compiled
call, which raises the terrain's own :class:`~hylos.errors.InvalidParameterError` naming that
point. These functions are plain Python; :func:`compiled_queries` returns their numba versions
(``HYLOS_JIT=0``: None).
"""

from __future__ import annotations

import math

import numpy as np

#: terrain kinds of :func:`terrain_spec`.
PLANE, PROFILE, HEIGHTFIELD = 0, 1, 2
#: params slots of a heightfield spec: the off-grid record (flag, x, y).
_OFF, _OFF_X, _OFF_Y = 8, 9, 10
_OFF_RECORD = slice(_OFF, _OFF_Y + 1)
#: params slots of a heightfield spec: the reciprocals of the cell size.
_INV_DX, _INV_DY = 11, 12
#: a heightfield query this far outside the grid (in cells) is off it (HeightfieldTerrain).
_GRID_TOL = 1e-9


def terrain_spec(terrain) -> tuple | None:
    """(kind, params, knots, blend, dm) of a supported terrain (module docstring), else None.

    The arrays are fresh writable copies (read-only arrays would compile a second signature;
    a heightfield's params record an off-grid query)."""
    from hylos.terrain.heightfield import HeightfieldTerrain
    from hylos.terrain.plane import PlaneTerrain
    from hylos.terrain.profile import ProfileTerrain

    empty = np.zeros(0)
    if type(terrain) is PlaneTerrain:
        g, n = terrain._gradient, terrain._normal
        params = np.array([terrain.z0, g[0], g[1], n[0], n[1], n[2]], dtype=float)
        return PLANE, params, empty, empty, empty
    if type(terrain) is ProfileTerrain:
        params = np.array(
            [terrain.h0, terrain.slopes[0], terrain._d[0], terrain._d[1]], dtype=float
        )
        return (
            PROFILE,
            params,
            np.array(terrain.breakpoints, dtype=float),
            np.array(terrain.blend, dtype=float),
            np.array(terrain._dm, dtype=float),
        )
    if type(terrain) is HeightfieldTerrain:
        ny, nx = terrain.shape
        (x0, y0), (dx, dy) = terrain.origin, terrain.cell
        triangles = terrain.interpolation == "triangles"
        clamp = terrain.outside == "clamp"
        params = [x0, y0, dx, dy, nx, ny, triangles, clamp, 0.0, 0.0, 0.0, 1.0 / dx, 1.0 / dy]
        params = np.array(params, dtype=float)
        heights = np.array(terrain.heights, dtype=float).reshape(-1)
        return HEIGHTFIELD, params, heights, empty, empty
    return None


def raise_if_off(terrain, spec: tuple) -> None:
    """Raise the terrain's own error if a compiled query went off a heightfield whose policy
    is "raise" (module docstring); nothing otherwise."""
    kind, params = spec[0], spec[1]
    if kind == HEIGHTFIELD and params[_OFF] != 0.0:
        terrain.height(np.array([params[_OFF_X], params[_OFF_Y]]))  # raises, naming the point
        raise AssertionError("the heightfield accepted a point its compiled query refused")


def _grid_cell(tp, heights, x, y):
    """(s, t, h00, h10, h01, h11, clamped_u, clamped_v) of the grid cell at (x, y), as
    ``HeightfieldTerrain._locate``; an off-grid or non-finite point under "raise" is recorded
    in tp (module docstring) and answered clamped."""
    x0, y0 = tp[0], tp[1]
    nx, ny = int(tp[4]), int(tp[5])
    u = (x - x0) * tp[_INV_DX]
    v = (y - y0) * tp[_INV_DY]
    if not (math.isfinite(u) and math.isfinite(v)):
        if tp[_OFF] == 0.0:
            tp[_OFF], tp[_OFF_X], tp[_OFF_Y] = 1.0, x, y
        u = 0.0
        v = 0.0
    outside = (u < -_GRID_TOL) or (u > nx - 1 + _GRID_TOL)
    outside = outside or (v < -_GRID_TOL) or (v > ny - 1 + _GRID_TOL)
    if outside and tp[7] == 0.0 and tp[_OFF] == 0.0:
        tp[_OFF], tp[_OFF_X], tp[_OFF_Y] = 1.0, x, y
    cu = (u < 0) or (u > nx - 1)
    cv = (v < 0) or (v > ny - 1)
    u = min(max(u, 0.0), nx - 1.0)
    v = min(max(v, 0.0), ny - 1.0)
    i = min(int(u), nx - 2)  # u, v >= 0: truncation is floor
    j = min(int(v), ny - 2)
    s = u - i
    t = v - j
    k = j * nx + i
    return s, t, heights[k], heights[k + 1], heights[k + nx], heights[k + nx + 1], cu, cv


def _grid_height_gradient(tp, heights, x, y):
    """(h, dh/dx, dh/dy) of the heightfield's interpolant at (x, y)
    (``HeightfieldTerrain._height_and_gradient``)."""
    s, t, h00, h10, h01, h11, cu, cv = _grid_cell(tp, heights, x, y)
    idx, idy = tp[_INV_DX], tp[_INV_DY]
    if tp[6] == 0.0:  # bilinear
        z = (1 - s) * (1 - t) * h00 + s * (1 - t) * h10 + (1 - s) * t * h01 + s * t * h11
        gx = ((1 - t) * (h10 - h00) + t * (h11 - h01)) * idx
        gy = ((1 - s) * (h01 - h00) + s * (h11 - h10)) * idy
    else:  # triangles split along (0,0)-(1,1): the lower one (s >= t) has vertices 00, 10, 11
        if s >= t:
            gxs, gys = h10 - h00, h11 - h10
        else:
            gxs, gys = h11 - h01, h01 - h00
        z = h00 + gxs * s + gys * t
        gx, gy = gxs * idx, gys * idy
    if cu:
        gx = 0.0
    if cv:
        gy = 0.0
    return z, gx, gy


def terrain_height(kind, tp, tk, tb, tdm, x, y):
    """Terrain height [m] at (x, y) (world)."""
    if kind == PLANE:
        return tp[0] + (x * tp[1] + y * tp[2])
    if kind == HEIGHTFIELD:
        return _grid_height_gradient(tp, tk, x, y)[0]
    s = x * tp[2] + y * tp[3]
    acc = 0.0
    for k in range(tk.shape[0]):
        b = tb[k]
        u = s - tk[k] + b
        if u <= 0:
            ramp = 0.0
        elif s >= tk[k] + b:
            ramp = s - tk[k]
        else:
            ramp = u * u / (4 * b) if b > 0 else 0.0
        acc += ramp * tdm[k]
    return tp[0] + tp[1] * s + acc


def terrain_normal(kind, tp, tk, tb, tdm, x, y, out):
    """Unit upward terrain normal at (x, y) (world) into ``out`` (3,)."""
    if kind == PLANE:
        out[0], out[1], out[2] = tp[3], tp[4], tp[5]
        return
    if kind == HEIGHTFIELD:  # (-h_x, -h_y, 1) / norm (terrain.base.normal_from_gradient)
        _, gx, gy = _grid_height_gradient(tp, tk, x, y)
        inv = 1.0 / math.sqrt(gx * gx + gy * gy + 1.0)
        out[0], out[1], out[2] = -gx * inv, -gy * inv, inv
        return
    s = x * tp[2] + y * tp[3]
    g = tp[1]
    acc = 0.0
    for k in range(tk.shape[0]):
        b = tb[k]
        if b > 0:
            frac = min(max((s - tk[k] + b) / (2 * b), 0.0), 1.0)
        else:
            frac = 1.0 if s >= tk[k] else 0.0
        acc += frac * tdm[k]
    g = g + acc
    inv = 1.0 / math.sqrt(1.0 + g * g)
    out[0], out[1], out[2] = -g * tp[2] * inv, -g * tp[3] * inv, inv


def terrain_batch(kind, tp, tk, tb, tdm, xy, heights_out, normals_out):
    """Heights (S,) and normals (S, 3) of S points xy (S, 2) (for tests and batch callers)."""
    for k in range(xy.shape[0]):
        heights_out[k] = terrain_height(kind, tp, tk, tb, tdm, xy[k, 0], xy[k, 1])
        terrain_normal(kind, tp, tk, tb, tdm, xy[k, 0], xy[k, 1], normals_out[k])


#: (module, function) names of the compiled functions that inline the queries (numba IR;
#: :mod:`hylos.sim.kinematic_jit` adds its step loop before compiling it): a call with the
#: spec's four arrays costs ~20 ns, a plane's query inlined ~1 ns. Elsewhere they are calls.
INLINE_CALLERS: set = set()


def inline_into(callers) -> object:
    """A numba ``inline=`` cost model: inline the call when the function being compiled (its
    (module, name)) is in ``callers``, a set that may grow until that function compiles."""

    def cost_model(expr, caller_ir, callee_ir) -> bool:
        fid = caller_ir.func_id
        return (fid.modname, fid.func_name) in callers

    return cost_model


_COMPILED: list = []


def compiled_queries() -> dict | None:
    """{name: numba function} of the queries (compiled or loaded from the cache on first use),
    or None without numba or with ``HYLOS_JIT=0``."""
    if not _COMPILED:
        from hylos._jit import NJIT_OPTIONS, numba_or_none

        numba = numba_or_none()
        if numba is None:
            _COMPILED.append(None)
        else:
            g = globals()
            names = ("_grid_cell", "_grid_height_gradient", "terrain_height", "terrain_normal")
            inline = inline_into(INLINE_CALLERS)
            for name in names:  # callees first
                g[name] = numba.njit(inline=inline, **NJIT_OPTIONS)(g[name])
            g["terrain_batch"] = numba.njit(**NJIT_OPTIONS)(g["terrain_batch"])
            _COMPILED.append({name: g[name] for name in names[2:] + ("terrain_batch",)})
    return _COMPILED[0]
