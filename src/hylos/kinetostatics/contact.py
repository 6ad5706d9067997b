"""Wheel-ground contact geometry: contact points P_i, contact frames R_i = (t_i, l_i, n_i), r_i.

Frames: world (z up) and platform R = (G, x, y, z). A pose is the platform origin G in world
coordinates and ``R_world_platform`` (see :mod:`hylos.geometry.rotations`).

Contact model (paper slip 7): the wheel is a disk of radius r_w with axis sigma_i. Its point
closest to a (locally planar) terrain of normal n_i is ``P_i = C_i - r_w u_i`` with ``u_i`` the
normal projected into the wheel plane, ``u_i = (n - (n.sigma) sigma)/|n - (n.sigma) sigma|``
(``"exact"``, default). The paper's Appendix B-1 puts the contact straight below the centre
along the platform z axis (``"paper"``). On a non-planar terrain the normal is re-evaluated
below the current contact estimate a few times.

Contact frame (Section 2): ``t_i = sigma_i x n_i / |sigma_i x n_i|``, ``l_i = n_i x t_i``.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import numpy.typing as npt

from hylos._arrays import freeze_array_fields
from hylos.errors import InvalidParameterError, SingularConfigurationError
from hylos.geometry.rotations import cross
from hylos.model.vehicle import ChainGeometry
from hylos.terrain.base import Terrain

CONTACT_MODELS = ("exact", "paper")


@dataclass(frozen=True)
class ContactGeometry:
    """Contacts of all wheels at one pose (leading batch axes allowed).

    Attributes
    ----------
    point_world : (..., n, 3) contact points P_i (lowest point of each wheel) [m], world.
    frame_world : (..., n, 3, 3) rows t_i, l_i, n_i in world coordinates.
    r : (..., n, 3) vectors G -> P_i in platform coordinates [m] (r_i of Eq. 1).
    frame : (..., n, 3, 3) R_i: rows t_i, l_i, n_i in platform coordinates, so ``R_i @ u``
        gives the contact-frame components of a platform-frame vector (Eq. 4).
    gap : (..., n) signed distance of each wheel from the terrain along n_i [m]
        (0 in contact, > 0 in the air, < 0 penetrating).
    """

    point_world: np.ndarray
    frame_world: np.ndarray
    r: np.ndarray
    frame: np.ndarray
    gap: np.ndarray

    def __post_init__(self) -> None:
        freeze_array_fields(self)


def contact_frames(sigma: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """Rows (t, l, n) with t = sigma x n / |sigma x n|, l = n x t; shape (..., 3, 3)."""
    t = cross(sigma, normal)
    norm = np.sqrt((t * t).sum(axis=-1, keepdims=True))  # np.linalg.norm, its own sum
    if (norm < 1e-9).any():
        raise SingularConfigurationError(
            "a wheel axis is parallel to the terrain normal (wheel lying flat): the contact frame "
            "t = sigma x n is undefined; keep each wheel plane within 90 deg of the normal"
        )
    t = t / norm
    lat = cross(normal, t)
    return np.stack([t, lat, normal], axis=-2)


def disk_point_into(c, s, n, rw, out) -> bool:
    """The disk contact of one wheel in plain floats, as the compiled kernels use it:
    ``out = C - r_w u/|u|``, ``u = n - (n . sigma) sigma`` (paper slip 7) for the wheel centre
    c, unit axis s, unit normal n (3,) and radius rw [m]; False (``out`` unchanged) where
    |u| < 1e-9 (the axis along the normal: no contact point, the array paths raise)."""
    d = n[0] * s[0] + n[1] * s[1] + n[2] * s[2]
    u0, u1, u2 = n[0] - d * s[0], n[1] - d * s[1], n[2] - d * s[2]
    un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
    if un < 1e-9:
        return False
    out[0] = c[0] - rw * (u0 / un)
    out[1] = c[1] - rw * (u1 / un)
    out[2] = c[2] - rw * (u2 / un)
    return True


def check_pose_shapes(
    position: np.ndarray, R_world_platform: np.ndarray, legs_shape: tuple[int, ...]
) -> None:
    """Raise :class:`InvalidParameterError` unless position is (..., 3), R is (..., 3, 3) and
    both batch shapes broadcast with the legs' batch (``legs_shape`` = (..., n_legs))."""
    if position.ndim < 1 or position.shape[-1] != 3:
        raise InvalidParameterError(
            f"platform position has shape {position.shape}; expected (..., 3) [m]"
        )
    if R_world_platform.ndim < 2 or R_world_platform.shape[-2:] != (3, 3):
        raise InvalidParameterError(
            f"R_world_platform has shape {R_world_platform.shape}; expected (..., 3, 3)"
        )
    try:
        np.broadcast_shapes(position.shape[:-1], R_world_platform.shape[:-2], legs_shape[:-1])
    except ValueError:
        raise InvalidParameterError(
            f"batch shapes do not match: position {position.shape}, R_world_platform "
            f"{R_world_platform.shape}, joints {legs_shape} + (n_joints,); the leading axes must "
            "broadcast"
        ) from None


def contact_geometry(
    position: npt.ArrayLike,
    R_world_platform: npt.ArrayLike,
    chain: ChainGeometry,
    wheel_radius: npt.ArrayLike,
    terrain: Terrain,
    model: str = "exact",
    iterations: int = 3,
) -> ContactGeometry:
    """Contact points and frames of every wheel.

    Parameters
    ----------
    position : (..., 3) platform origin G in world [m].
    R_world_platform : (..., 3, 3) platform orientation.
    chain : forward kinematics of the legs (platform frame).
    wheel_radius : (n,) [m].
    terrain : height/normal queries in world.
    model : "exact" (disk-plane contact) or "paper" (Appendix B-1, straight below the centre).
    """
    p, R, point, n, gap, sigma_w = _lowest_points(
        position, R_world_platform, chain, wheel_radius, terrain, model, iterations
    )
    frame_w = contact_frames(sigma_w, n)
    # platform coordinates: u_p = R^T u_w ; rows of frame are vectors, so frame_p = frame_w @ R
    frame_p = frame_w @ R[..., None, :, :]
    r = np.einsum("...ji,...nj->...ni", R, point - p[..., None, :])
    return ContactGeometry(point_world=point, frame_world=frame_w, r=r, frame=frame_p, gap=gap)


def contact_gaps(
    position: npt.ArrayLike,
    R_world_platform: npt.ArrayLike,
    chain: ChainGeometry,
    wheel_radius: npt.ArrayLike,
    terrain: Terrain,
    model: str = "exact",
    iterations: int = 3,
) -> np.ndarray:
    """The ``gap`` (..., n) [m] of :func:`contact_geometry` alone (the same numbers, without
    the contact frames: a placement's least-squares fit asks only for the gaps, seven times an
    iteration)."""
    return _lowest_points(
        position, R_world_platform, chain, wheel_radius, terrain, model, iterations
    )[4]


def _lowest_points(position, R_world_platform, chain, wheel_radius, terrain, model, iterations):
    """(p, R, point, n, gap, sigma_w) of :func:`contact_geometry` (arguments as there): the
    contact points and terrain normals in world, the gaps and the wheel axes in world."""
    if model not in CONTACT_MODELS:
        raise InvalidParameterError(
            f"contact model {model!r} unknown; choose one of {', '.join(CONTACT_MODELS)}"
        )
    p = np.asarray(position, dtype=float)
    R = np.asarray(R_world_platform, dtype=float)
    rw = np.asarray(wheel_radius, dtype=float)[..., None]
    check_pose_shapes(p, R, chain.wheel_center.shape[:-1])
    center_w = p[..., None, :] + np.einsum("...ij,...nj->...ni", R, chain.wheel_center)
    sigma_w = np.einsum("...ij,...nj->...ni", R, chain.wheel_axis)

    def lowest_point(n: np.ndarray) -> np.ndarray:
        if model == "paper":
            return center_w - rw * np.broadcast_to(R[..., None, :, 2], center_w.shape)
        u = n - (n * sigma_w).sum(axis=-1, keepdims=True) * sigma_w
        un = np.sqrt((u * u).sum(axis=-1, keepdims=True))
        if (un < 1e-9).any():
            raise SingularConfigurationError(
                "a wheel axis is parallel to the terrain normal: no lowest point is defined"
            )
        return center_w - rw * u / un

    n = terrain.normal(center_w)
    point = lowest_point(n)
    for _ in range(0 if terrain.planar else max(iterations - 1, 0)):
        n = terrain.normal(point)
        point = lowest_point(n)
    h = terrain.height(point)
    gap = n[..., 2] * (point[..., 2] - h)
    return p, R, point, n, gap, sigma_w
