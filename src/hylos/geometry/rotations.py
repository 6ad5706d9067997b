"""Rotations with the paper's yaw (theta) - pitch (psi) - roll (phi) angles, applied Z-Y-X.

Naming: ``R_world_platform`` maps platform coordinates to world coordinates
(``v_world = R_world_platform @ v_platform``). The paper's matrix (A-1) is the other way round:
it maps world coordinates to platform coordinates, i.e. it is ``R_world_platform.T``.

All functions accept leading batch axes.
"""

from __future__ import annotations

import numpy as np
import numpy.typing as npt

#: largest |R R^t - I| entry accepted as a rotation matrix (platform_to_world gives ~1e-16)
ROTATION_TOLERANCE = 1e-6


def cross(a: npt.ArrayLike, b: npt.ArrayLike) -> np.ndarray:
    """Cross product over the last axis (broadcasting); a faster ``np.cross`` for 3-vectors."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    # (a1 b2 - a2 b1, a2 b0 - a0 b2, a0 b1 - a1 b0) in four array operations (a per-component
    # form costs ~9 small operations more a call; the same products and differences)
    return a[..., _NEXT] * b[..., _PREV] - a[..., _PREV] * b[..., _NEXT]


#: the component indices (1, 2, 0) and (2, 0, 1) of :func:`cross`
_NEXT = np.array([1, 2, 0])
_PREV = np.array([2, 0, 1])


def skew(u: npt.ArrayLike) -> np.ndarray:
    """Standard cross-product matrix: ``skew(u) @ v == np.cross(u, v)``.

    The paper prints S(u) with the opposite sign (``S(u) v = v x u``, paper slip 1); hylos
    uses this standard definition everywhere and writes Eq. (4) accordingly.

    Parameters
    ----------
    u : (..., 3) array
    """
    u = np.asarray(u, dtype=float)
    out = np.zeros(u.shape[:-1] + (3, 3))
    out[..., 0, 1] = -u[..., 2]
    out[..., 0, 2] = u[..., 1]
    out[..., 1, 0] = u[..., 2]
    out[..., 1, 2] = -u[..., 0]
    out[..., 2, 0] = -u[..., 1]
    out[..., 2, 1] = u[..., 0]
    return out


def skew_paper(u: npt.ArrayLike) -> np.ndarray:
    """The matrix S(u) exactly as printed in the paper (Section 2.1): ``S(u) v = v x u``.

    Kept only so tests can document the slip; it equals ``-skew(u)``.
    """
    u = np.asarray(u, dtype=float)
    return -skew(u)


def platform_to_world(yaw: npt.ArrayLike, pitch: npt.ArrayLike, roll: npt.ArrayLike) -> np.ndarray:
    """``R_world_platform = Rz(yaw) @ Ry(pitch) @ Rx(roll)`` [angles in rad], shape (..., 3, 3).

    REP-103 signs: positive pitch is nose-down, positive roll lifts the left (+y) side.
    """
    yaw, pitch, roll = np.broadcast_arrays(
        np.asarray(yaw, float), np.asarray(pitch, float), np.asarray(roll, float)
    )
    ct, st = np.cos(yaw), np.sin(yaw)
    cp, sp = np.cos(pitch), np.sin(pitch)
    cr, sr = np.cos(roll), np.sin(roll)
    out = np.empty(yaw.shape + (3, 3))
    out[..., 0, 0] = ct * cp
    out[..., 0, 1] = ct * sp * sr - st * cr
    out[..., 0, 2] = ct * sp * cr + st * sr
    out[..., 1, 0] = st * cp
    out[..., 1, 1] = st * sp * sr + ct * cr
    out[..., 1, 2] = st * sp * cr - ct * sr
    out[..., 2, 0] = -sp
    out[..., 2, 1] = cp * sr
    out[..., 2, 2] = cp * cr
    return out


def rotation_matrix_a1(yaw: npt.ArrayLike, pitch: npt.ArrayLike, roll: npt.ArrayLike) -> np.ndarray:
    """The paper's matrix (A-1), entry by entry as printed: world -> platform coordinates.

    Equal to ``platform_to_world(yaw, pitch, roll)`` transposed (checked in the tests).
    """
    t, p, f = np.broadcast_arrays(
        np.asarray(yaw, float), np.asarray(pitch, float), np.asarray(roll, float)
    )
    ct, st, cp, sp, cf, sf = np.cos(t), np.sin(t), np.cos(p), np.sin(p), np.cos(f), np.sin(f)
    out = np.empty(t.shape + (3, 3))
    out[..., 0, :] = np.stack([ct * cp, st * cp, -sp], axis=-1)
    out[..., 1, :] = np.stack([-st * cf + ct * sp * sf, ct * cf + st * sp * sf, cp * sf], axis=-1)
    out[..., 2, :] = np.stack([st * sf + ct * sp * cf, -ct * sf + st * sp * cf, cp * cf], axis=-1)
    return out


def rpy_from_matrix(R_world_platform: npt.ArrayLike) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
    """Inverse of :func:`platform_to_world`: (yaw, pitch, roll) [rad], pitch in [-pi/2, pi/2]."""
    R = np.asarray(R_world_platform, dtype=float)
    pitch = -np.arcsin(np.clip(R[..., 2, 0], -1.0, 1.0))
    roll = np.arctan2(R[..., 2, 1], R[..., 2, 2])
    yaw = np.arctan2(R[..., 1, 0], R[..., 0, 0])
    return yaw, pitch, roll


def euler_rate_matrix(pitch: npt.ArrayLike, roll: npt.ArrayLike) -> np.ndarray:
    """Lower-right block of D, Eqs. (A-2)/(A-3): ``omega = E @ (roll_dot, pitch_dot, yaw_dot)``.

    ``omega`` is the platform angular velocity in platform coordinates [rad/s].
    """
    p, f = np.broadcast_arrays(np.asarray(pitch, float), np.asarray(roll, float))
    out = np.zeros(p.shape + (3, 3))
    out[..., 0, 0] = 1.0
    out[..., 0, 2] = -np.sin(p)
    out[..., 1, 1] = np.cos(f)
    out[..., 1, 2] = np.cos(p) * np.sin(f)
    out[..., 2, 1] = -np.sin(f)
    out[..., 2, 2] = np.cos(p) * np.cos(f)
    return out


def check_rotation(R: np.ndarray, label: str = "R_world_platform") -> None:
    """Raise :class:`~hylos.errors.InvalidParameterError` unless every (3, 3) matrix of ``R``
    (finite, leading batch axes) is a proper rotation: R R^t = I within
    :data:`ROTATION_TOLERANCE` and det R = +1."""
    from hylos.errors import InvalidParameterError

    eye_err = np.max(np.abs(np.einsum("...ij,...kj->...ik", R, R) - np.eye(3)), initial=0.0)
    if not eye_err <= ROTATION_TOLERANCE:
        raise InvalidParameterError(
            f"{label} is not a rotation matrix (largest |R R^t - I| entry {eye_err:.3g}, "
            f"tolerance {ROTATION_TOLERANCE:g}); build it with hylos.geometry.platform_to_world"
        )
    if np.any(np.linalg.det(R) < 0):
        raise InvalidParameterError(
            f"{label} is a reflection (det = -1), not a rotation; build it with "
            "hylos.geometry.platform_to_world"
        )
