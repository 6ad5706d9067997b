"""Shared helpers for the tests: random configurations and finite differences."""

from __future__ import annotations

import numpy as np
from scipy.linalg import expm

from hylos.geometry import platform_to_world, skew
from hylos.kinetostatics import contact_geometry


def random_q(vehicle, rng, n):
    lo = np.where(np.isfinite(vehicle.q_lower), vehicle.q_lower, -np.pi)
    hi = np.where(np.isfinite(vehicle.q_upper), vehicle.q_upper, np.pi)
    return rng.uniform(lo, hi, size=(n,) + vehicle.q_nominal.shape)


def random_pose(rng, n):
    pos = rng.uniform(-1, 1, size=(n, 3))
    yaw = rng.uniform(-np.pi, np.pi, n)
    pitch = rng.uniform(-0.6, 0.6, n)
    roll = rng.uniform(-0.6, 0.6, n)
    return pos, platform_to_world(yaw, pitch, roll)


def material_point_world(vehicle, q, pos, R, body_point):
    """World position of points fixed in each wheel body (body_point: (..., n, 3) wheel coords)."""
    ch = vehicle.chain(q)
    local = ch.wheel_center + np.einsum("...nij,...nj->...ni", ch.wheel_rotation, body_point)
    return pos[..., None, :] + np.einsum("...ij,...nj->...ni", R, local)


def contact_material_velocity_fd(vehicle, q, qdot, pos, R, v, omega, terrain, h=1e-6):
    """World velocity of the wheels' material points at the contacts, by central differences.

    The platform moves with twist (v, omega) (platform frame) and the joints at rates qdot.
    """
    ch = vehicle.chain(q)
    c = contact_geometry(pos, R, ch, vehicle.wheel_radius, terrain)
    rel = c.r - ch.wheel_center
    body_point = np.einsum("...nji,...nj->...ni", ch.wheel_rotation, rel)

    def at(t):
        Rt = R @ expm_batch(skew(omega * t))
        pt = pos + np.einsum("...ij,...j->...i", R, v * t)
        return material_point_world(vehicle, q + qdot * t, pt, Rt, body_point)

    return (at(h) - at(-h)) / (2 * h), c


def expm_batch(A):
    if A.ndim == 2:
        return expm(A)
    return np.stack([expm(a) for a in A.reshape(-1, 3, 3)]).reshape(A.shape)


def assert_logs_equal(logs_a, logs_b, atol=1e-9):
    """Two lists of SimLog agree channel by channel to ``atol`` (rho relative to max(1, |rho|));
    the same channels, NaN/inf at the same places. A wheel whose normal force is zero within
    ``atol`` in both logs (the exact load is zero: e.g. a wheel on the line of two others) may
    have rho = inf in one log and a finite rho in the other (the sign of a rounding-level f_n
    decides); everywhere else rho's inf must match."""
    assert len(logs_a) == len(logs_b)
    for a, b in zip(logs_a, logs_b, strict=True):
        assert a.channels.keys() == b.channels.keys()
        for key in a.channels:
            x = np.asarray(a.channels[key], dtype=float)
            y = np.asarray(b.channels[key], dtype=float)
            differ = np.isfinite(x) != np.isfinite(y)
            if key == "rho" and "force" in a.channels:
                fa = np.asarray(a.channels["force"], dtype=float)[..., 2]
                fb = np.asarray(b.channels["force"], dtype=float)[..., 2]
                differ &= ~((np.abs(fa) <= atol) & (np.abs(fb) <= atol))
            assert not np.any(differ), key
            ok = np.isfinite(x) & np.isfinite(y)
            scale = np.maximum(1.0, np.abs(y[ok])) if key == "rho" else 1.0
            np.testing.assert_allclose(x[ok] / scale, y[ok] / scale, rtol=0, atol=atol, err_msg=key)
