"""Ground estimates from the leg kinematics: the average plane of the contact points (Section 4.3).

:func:`average_plane_normal` is the paper's experimental normal estimator (platform frame);
:func:`fit_plane_normal` and :func:`plane_of_normal` give the least-squares plane of contact
points as a :class:`~hylos.terrain.plane.PlaneTerrain`, the local ground the on-line optimal
target and the guard evaluate postures on.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

from hylos.control.inverse_velocity import platform_contacts
from hylos.model.vehicle import ChainGeometry


def average_plane_normal(
    chain: ChainGeometry, wheel_radius: npt.ArrayLike, iterations: int = 2
) -> np.ndarray:
    """Unit normal (..., 3), platform frame, of the average plane of the contact points.

    The least-squares plane through the P_i (smallest singular vector of the centred points),
    oriented along +z of the platform; P_i from the disk contact with the previous estimate
    (starting from the platform z axis).
    """
    batch = chain.wheel_center.shape[:-2]
    n = np.broadcast_to(np.array([0.0, 0.0, 1.0]), batch + (3,))
    for _ in range(max(iterations, 1)):
        nn = np.broadcast_to(n[..., None, :], chain.wheel_center.shape)
        r = platform_contacts(chain, wheel_radius, nn).r
        centred = r - r.mean(axis=-2, keepdims=True)
        _, _, vt = np.linalg.svd(centred, full_matrices=False)
        n = vt[..., -1, :]
        n = n * np.where(n[..., 2:3] < 0, -1.0, 1.0)
    return n


def fit_plane_normal(points: np.ndarray) -> np.ndarray:
    """Unit normal (3,) of the least-squares plane through points (n, 3), n >= 3, oriented +z.

    The smallest right singular vector of the centred points (total least squares); for points
    on a plane it is that plane's normal.
    """
    centred = points - points.mean(axis=0)
    _, _, vt = np.linalg.svd(centred, full_matrices=False)
    n = vt[-1]
    return -n if n[2] < 0 else n


def plane_of_normal(n: np.ndarray):
    """The :class:`~hylos.terrain.plane.PlaneTerrain` through the origin with unit normal n
    (world, z up): slope = acos(n_z) (capped at 1.5 rad), downhill azimuth = atan2(n_y, n_x)."""
    from hylos.terrain.plane import PlaneTerrain

    slope = float(np.arccos(np.clip(n[2], -1.0, 1.0)))
    azimuth = float(np.arctan2(n[1], n[0])) if slope > 1e-9 else 0.0
    return PlaneTerrain(slope=min(slope, 1.5), downhill_azimuth=azimuth)
