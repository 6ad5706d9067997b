"""Putting a hylos terrain into a MuJoCo model (MjSpec): a heightfield or a tilted plane.

MuJoCo's ``hfield`` stores elevations normalised to [0, 1] on an ``nrow x ncol`` grid and
scales them by ``size = (rx, ry, z_top, z_base)``: the grid spans ``[-rx, rx] x [-ry, ry]``
around the geom's position, column c at ``x = -rx + 2 rx c/(ncol - 1)``, row r at
``y = -ry + 2 ry r/(nrow - 1)`` (row 0 at the smallest y, the same convention as
:class:`~hylos.terrain.heightfield.HeightfieldTerrain`), and node height ``z_geom + z_top e``
with ``e`` the normalised elevation; ``z_base`` is the thickness of the solid below the lowest
node. Hence, for a grid with heights ``h`` [m]::

    rx = (nx - 1) dx / 2,  ry = (ny - 1) dy / 2,  z_top = max(h) - min(h),
    geom pos = (x0 + rx, y0 + ry, min(h)),  e = (h - min(h)) / z_top

MuJoCo collides with (and ray-casts against) the hfield as two flat triangles per cell, split
along the diagonal from (x_i, y_j) to (x_i+1, y_j+1): this is the ``"triangles"`` interpolation
of ``HeightfieldTerrain`` (tested with ``mujoco.mj_ray``); the default bilinear interpolant
differs from it by at most half the cell's twist ``|h00 - h10 - h01 + h11| / 2``.
"""

from __future__ import annotations

import math

import mujoco
import numpy as np

from hylos.errors import InvalidParameterError
from hylos.terrain.base import Terrain
from hylos.terrain.heightfield import HeightfieldTerrain
from hylos.terrain.plane import PlaneTerrain

#: name of the ground geom of the generated MJCF that a terrain replaces.
DEFAULT_GROUND = "ground"
#: smallest elevation range given to MuJoCo for a flat heightfield [m] (size[2] must be > 0).
MIN_Z_TOP = 1e-4


def hfield_size(terrain: HeightfieldTerrain, base_depth: float) -> tuple[np.ndarray, np.ndarray]:
    """(size, geom_pos) of the MuJoCo hfield for ``terrain`` (formulas in the module docstring)."""
    h = terrain.heights
    ny, nx = h.shape
    (x0, y0), (dx, dy) = terrain.origin, terrain.cell
    rx, ry = (nx - 1) * dx / 2, (ny - 1) * dy / 2
    zmin = float(h.min())
    z_top = max(float(h.max()) - zmin, MIN_Z_TOP)
    return np.array([rx, ry, z_top, base_depth]), np.array([x0 + rx, y0 + ry, zmin])


def hfield_elevation(terrain: HeightfieldTerrain) -> np.ndarray:
    """Elevations normalised to [0, 1], (ny, nx), row 0 at the smallest y."""
    h = terrain.heights
    z_top = max(float(h.max() - h.min()), MIN_Z_TOP)
    return (h - h.min()) / z_top


def _quat_z_to(normal: np.ndarray) -> np.ndarray:
    """Unit quaternion (w, x, y, z) rotating world z onto ``normal``."""
    z = np.array([0.0, 0.0, 1.0])
    n = normal / np.linalg.norm(normal)
    axis = np.cross(z, n)
    s = np.linalg.norm(axis)
    if s < 1e-12:
        return np.array([1.0, 0.0, 0.0, 0.0])
    angle = math.atan2(s, float(n @ z))
    axis = axis / s
    return np.concatenate([[math.cos(angle / 2)], math.sin(angle / 2) * axis])


def add_terrain(
    spec: mujoco.MjSpec,
    terrain: Terrain,
    *,
    name: str = "terrain",
    friction: float = 0.8,
    base_depth: float = 0.2,
    replace_ground: str | None = DEFAULT_GROUND,
    rgba: tuple[float, float, float, float] = (0.55, 0.50, 0.42, 1.0),
) -> mujoco.MjsGeom:
    """Add ``terrain`` to ``spec`` as a collision geom (contype = conaffinity = 1).

    Parameters
    ----------
    spec : the model being built (e.g. ``mujoco.MjSpec.from_string(hylos_mjcf(params))``).
    terrain : a :class:`HeightfieldTerrain` (-> hfield) or :class:`PlaneTerrain` (-> a tilted
        plane through (0, 0, z0)). Other terrains: sample them first with
        ``HeightfieldTerrain.from_terrain``.
    friction : sliding friction coefficient of the terrain geom (MuJoCo takes the larger of the
        two geoms' coefficients).
    base_depth : hfield solid thickness below its lowest node [m].
    replace_ground : name of a geom to delete first (the generated model's flat ``ground``);
        ``None`` keeps it. A name that is absent is ignored.

    Returns
    -------
    The added geom.
    """
    if not (math.isfinite(friction) and friction >= 0):
        raise InvalidParameterError(f"terrain friction = {friction!r}: need a finite number >= 0")
    if replace_ground is not None:
        for g in spec.geoms:
            if g.name == replace_ground:
                spec.delete(g)
                break
    if isinstance(terrain, HeightfieldTerrain):
        ny, nx = terrain.shape
        size, pos = hfield_size(terrain, base_depth)
        hf = spec.add_hfield(name=f"{name}_hfield", nrow=ny, ncol=nx, size=size.tolist())
        hf.userdata = hfield_elevation(terrain).ravel().tolist()
        geom = spec.worldbody.add_geom(
            name=name, type=mujoco.mjtGeom.mjGEOM_HFIELD, hfieldname=hf.name, pos=pos.tolist()
        )
    elif isinstance(terrain, PlaneTerrain):
        n = terrain.normal(np.zeros(2))
        geom = spec.worldbody.add_geom(
            name=name,
            type=mujoco.mjtGeom.mjGEOM_PLANE,
            size=[0.0, 0.0, 0.05],
            pos=[0.0, 0.0, terrain.z0],
            quat=_quat_z_to(n).tolist(),
        )
    else:
        raise InvalidParameterError(
            f"terrain {type(terrain).__name__} cannot go into MuJoCo directly; sample it with "
            "HeightfieldTerrain.from_terrain(terrain, extent, cell) first"
        )
    geom.contype = 1
    geom.conaffinity = 1
    geom.condim = 3
    geom.friction = [friction, 0.005, 0.0001]
    geom.rgba = list(rgba)
    return geom


def mujoco_ground_height(
    model: mujoco.MjModel, data: mujoco.MjData, xy: np.ndarray, z_from: float = 10.0
) -> np.ndarray:
    """Height of MuJoCo's collision surface below each (x, y) by a vertical ray cast [m].

    Only static world geoms of groups 0 and 1 are hit (the terrain; not the visual-only
    floor of :mod:`hylos.sim.mujoco.scenery`, group 2); robot bodies are excluded by
    casting from above with ``bodyexclude`` = -1 and ``flg_static`` = 1 (so a robot standing
    there must be out of the way, or use a model without it). NaN where nothing is hit.
    """
    xy = np.asarray(xy, dtype=float).reshape(-1, 2)
    out = np.full(len(xy), np.nan)
    geomid = np.zeros(1, dtype=np.int32)
    groups = np.array([1, 1, 0, 1, 1, 1], dtype=np.uint8)
    down = np.array([0.0, 0.0, -1.0])
    for k, (x, y) in enumerate(xy):
        origin = np.array([x, y, z_from])
        dist = mujoco.mj_ray(model, data, origin, down, groups, 1, -1, geomid, None)
        if dist >= 0:
            out[k] = z_from - dist
    return out
