"""Left/right mirror symmetry of a vehicle (the platform's x-z plane), found geometrically.

A vehicle is mirror-symmetric when its legs pair up, leg i with leg j = sigma(i), such that
for every configuration with q[j] = sign * q[i] (:func:`joint_signs`; posture and passive
joints moved, steering and wheel joints at their nominal values, as on a slope map) the chain
of leg j is the mirror image (y -> -y in platform coordinates) of the chain of leg i: wheel
centres, joint anchors, subtree centres of mass and the whole centre of mass mirrored, wheel
axes mirrored up to sign, and the same roles, radii, masses, mirrored limits and nominal
values. On the slope of Fig. 7 such a vehicle has the same criteria at the heading -theta_s
as at theta_s (the world mirrored in its x-z plane), which halves a slope map.

The test is conservative: it samples configurations within the limits and any mismatch beyond
``tol`` (or a shared passive joint, whose coupling the test does not follow) says "not
symmetric", which only costs time (every heading computed).
"""

from __future__ import annotations

import numpy as np

from hylos.model.vehicle import PASSIVE, POSTURE, Vehicle

MIRROR = np.array([1.0, -1.0, 1.0])  #: y -> -y in platform coordinates


def mirror_pairs(vehicle: Vehicle, tol: float = 1e-6) -> tuple[int, ...] | None:
    """The leg permutation sigma (sigma[i] = mirror leg of leg i), or None when the vehicle is
    not left/right symmetric within ``tol`` [m]."""
    if vehicle.shared_slots:
        return None
    n = vehicle.n_legs
    c = np.asarray(vehicle.chain(vehicle.q_nominal).wheel_center)
    sigma = []
    for i in range(n):
        d = np.linalg.norm(c - MIRROR * c[i], axis=-1)
        j = int(np.argmin(d))
        if d[j] > tol:
            return None
        sigma.append(j)
    if sorted(sigma) != list(range(n)) or any(sigma[sigma[i]] != i for i in range(n)):
        return None
    s = np.asarray(sigma)
    sign = joint_signs(vehicle, s)
    if sign is None:
        return None
    big = 1e300  # compare infinite limits too: -inf * -1 swaps with +inf
    lo_m = np.where(sign > 0, vehicle.q_lower[s], -vehicle.q_upper[s])
    hi_m = np.where(sign > 0, vehicle.q_upper[s], -vehicle.q_lower[s])
    same = (
        np.array_equal(vehicle.joint_roles[s], vehicle.joint_roles)
        and np.allclose(vehicle.wheel_radius[s], vehicle.wheel_radius, atol=tol)
        and np.allclose(np.clip(lo_m, -big, big), np.clip(vehicle.q_lower, -big, big), atol=1e-9)
        and np.allclose(np.clip(hi_m, -big, big), np.clip(vehicle.q_upper, -big, big), atol=1e-9)
        and np.allclose(sign * vehicle.q_nominal[s], vehicle.q_nominal, atol=1e-9)
    )
    if not same:
        return None
    rng = np.random.default_rng(0)
    lo = np.where(np.isfinite(vehicle.q_lower), vehicle.q_lower, vehicle.q_nominal - 1.0)
    hi = np.where(np.isfinite(vehicle.q_upper), vehicle.q_upper, vehicle.q_nominal + 1.0)
    moved = vehicle.role_mask(POSTURE) | vehicle.role_mask(PASSIVE)
    for _ in range(3):
        q = np.array(vehicle.q_nominal, dtype=float)
        for i in range(n):  # the same random values in each pair of mirror legs
            if sigma[i] >= i:
                q[i] = np.where(moved[i], rng.uniform(lo[i], hi[i]), q[i])
                q[sigma[i]] = np.where(moved[i], sign[i] * q[i], q[sigma[i]])
        ch = vehicle.chain(q)
        if not _mirrored(ch, s, tol):
            return None
    return tuple(sigma)


def joint_signs(vehicle: Vehicle, s: np.ndarray) -> np.ndarray | None:
    """(n_legs, n_joints) +-1: q[sigma(i)] = sign[i] * q[i] is the mirror image of q[i].

    A hinge turning by q about axis a mirrors to a turn by q about -M a (an axial vector), so
    the mirror leg's axis -M a keeps the sign and M a flips it; a slide along d mirrors to M d.
    None when an axis of the mirror leg is neither (not symmetric).
    """
    ch = vehicle.chain(vehicle.q_nominal)
    ax = np.asarray(ch.joint_axis)
    slide = np.asarray(ch.joint_is_slide)
    mirrored = MIRROR * ax  # M a
    keep = np.where(slide[..., None], mirrored, -mirrored)
    dot = np.sum(ax[s] * keep, axis=-1)
    zero = np.linalg.norm(ax, axis=-1) < 1e-12
    if not np.array_equal(zero[s], zero):
        return None
    ok = zero | (np.abs(np.abs(dot) - 1) < 1e-9)
    if not np.all(ok):
        return None
    return np.where(zero | (dot > 0), 1.0, -1.0)


def _mirrored(ch, s: np.ndarray, tol: float) -> bool:
    """Chain ``ch`` is its own mirror image under the leg permutation ``s``."""
    if not np.allclose(np.asarray(ch.subtree_mass)[s], ch.subtree_mass, atol=1e-9):
        return False
    if not np.array_equal(np.asarray(ch.joint_is_slide)[s], ch.joint_is_slide):
        return False
    for field in ("wheel_center", "joint_anchor", "subtree_com"):
        a = np.asarray(getattr(ch, field))
        if a.size and not np.allclose(a[s], MIRROR * a, atol=tol):
            return False
    if not np.allclose(np.asarray(ch.com), MIRROR * np.asarray(ch.com), atol=tol):
        return False
    ax = np.asarray(ch.wheel_axis)
    dot = np.abs(np.sum(ax[s] * (MIRROR * ax), axis=-1))  # a wheel's plane: axis up to sign
    return bool(np.all(dot > 1 - 1e-9))


def is_mirror_symmetric(vehicle: Vehicle, tol: float = 1e-6) -> bool:
    """True when :func:`mirror_pairs` finds a left/right pairing of the legs."""
    return mirror_pairs(vehicle, tol) is not None
