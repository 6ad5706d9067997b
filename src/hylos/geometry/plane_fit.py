"""Cross products on small arrays and the least-squares plane of a few points.

:func:`plane_normal` is the upward normal of the least-squares plane of contact points (the
controller's average-plane estimate, Section 4.3, and the ground attitude of the simulators'
logs), in closed form rather than by a batched SVD (LAPACK calls on 3 x 3 problems dominate
at large batches). :func:`fcross` is the standard cross product a x b over the last axis.
"""

from __future__ import annotations

import math

import numpy as np

_I1 = np.array([1, 2, 0])
_I2 = np.array([2, 0, 1])


def fcross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (standard cross product) in four array operations."""
    return a[..., _I1] * b[..., _I2] - a[..., _I2] * b[..., _I1]


def plane_normal(points: np.ndarray) -> np.ndarray:
    """Upward unit normal (..., 3) of the least-squares plane of (..., n, 3) points.

    The last right singular vector of the centred points (the SVD reference) is the eigenvector
    of the smallest eigenvalue of their 3 x 3 scatter matrix C: that eigenvalue in closed form
    (trigonometric formula for symmetric 3 x 3), then the largest cross product of two rows of
    C - lambda I (both orthogonal to the eigenvector). Equal to the SVD normal to rounding
    (the direction error is ~eps times the ratio of the two largest spreads); the SVD is used
    where C has a repeated eigenvalue (no unique plane direction by this formula).
    """
    if points.ndim == 2:  # one point set: plain floats
        single = [0.0, 0.0, 0.0]
        if plane_normal_into(points.tolist(), single):
            return np.array(single)
    c = points - points.mean(axis=-2, keepdims=True)
    x, y, z = c[..., 0], c[..., 1], c[..., 2]
    xx, yy, zz = np.sum(x * x, axis=-1), np.sum(y * y, axis=-1), np.sum(z * z, axis=-1)
    xy, xz, yz = np.sum(x * y, axis=-1), np.sum(x * z, axis=-1), np.sum(y * z, axis=-1)
    q = (xx + yy + zz) / 3.0
    a, b, d = xx - q, yy - q, zz - q
    p2 = a * a + b * b + d * d + 2.0 * (xy * xy + xz * xz + yz * yz)
    pp = np.sqrt(p2 / 6.0)
    ok = pp > 1e-300
    ip = 1.0 / np.where(ok, pp, 1.0)
    det = (a * (b * d - yz * yz) - xy * (xy * d - yz * xz) + xz * (xy * yz - b * xz)) * ip**3
    phi = np.arccos(np.clip(0.5 * det, -1.0, 1.0)) / 3.0
    lam = q + 2.0 * pp * np.cos(phi + 2.0 * np.pi / 3.0)  # smallest eigenvalue
    r0 = np.stack([xx - lam, xy, xz], axis=-1)
    r1 = np.stack([xy, yy - lam, yz], axis=-1)
    r2 = np.stack([xz, yz, zz - lam], axis=-1)
    cands = np.stack([fcross(r0, r1), fcross(r0, r2), fcross(r1, r2)], axis=-2)
    norms = np.sum(cands * cands, axis=-1)
    best = np.argmax(norms, axis=-1)
    n = np.take_along_axis(cands, best[..., None, None], axis=-2)[..., 0, :]
    nn = np.sqrt(np.take_along_axis(norms, best[..., None], axis=-1))
    # a repeated eigenvalue: the rows of C - lambda I do not fix the direction; use the SVD
    weak = ~ok | (nn[..., 0] <= 1e-12 * np.maximum(p2, 1e-300))
    if np.any(weak):
        vt = np.linalg.svd(c, full_matrices=False)[2][..., -1, :]
        n = np.where(weak[..., None], vt, n / np.where(weak, 1.0, nn[..., 0])[..., None])
    else:
        n = n / nn
    return n * np.where(n[..., 2:3] < 0, -1.0, 1.0)


def plane_normal_into(pts, out) -> bool:
    """:func:`plane_normal` of one point set, (k, 3) (a list of rows or an array), into
    ``out`` (3,), in plain float arithmetic: the same closed form, written so that numba
    compiles it as it stands (the controller's compiled tick, :mod:`hylos.control.jit`).
    False (``out`` unchanged) where the array path's SVD fallback applies (repeated
    eigenvalue)."""
    k = len(pts)
    mx = 0.0
    my = 0.0
    mz = 0.0
    for i in range(k):
        mx += pts[i][0]
        my += pts[i][1]
        mz += pts[i][2]
    mx /= k
    my /= k
    mz /= k
    xx = yy = zz = xy = xz = yz = 0.0
    for i in range(k):
        x, y, z = pts[i][0] - mx, pts[i][1] - my, pts[i][2] - mz
        xx += x * x
        yy += y * y
        zz += z * z
        xy += x * y
        xz += x * z
        yz += y * z
    q = (xx + yy + zz) / 3.0
    a, b, d = xx - q, yy - q, zz - q
    p2 = a * a + b * b + d * d + 2.0 * (xy * xy + xz * xz + yz * yz)
    pp = math.sqrt(p2 / 6.0)
    if not pp > 1e-300:
        return False
    ip = 1.0 / pp
    det = (a * (b * d - yz * yz) - xy * (xy * d - yz * xz) + xz * (xy * yz - b * xz)) * ip**3
    phi = math.acos(min(max(0.5 * det, -1.0), 1.0)) / 3.0
    lam = q + 2.0 * pp * math.cos(phi + 2.0 * math.pi / 3.0)  # smallest eigenvalue
    # rows of C - lambda I; the largest cross product of two of them is the eigenvector
    r00, r01, r02 = xx - lam, xy, xz
    r10, r11, r12 = xy, yy - lam, yz
    r20, r21, r22 = xz, yz, zz - lam
    best0 = best1 = best2 = 0.0
    best_n2 = -1.0
    for pair in range(3):
        if pair == 0:
            u0, u1, u2, w0, w1, w2 = r00, r01, r02, r10, r11, r12
        elif pair == 1:
            u0, u1, u2, w0, w1, w2 = r00, r01, r02, r20, r21, r22
        else:
            u0, u1, u2, w0, w1, w2 = r10, r11, r12, r20, r21, r22
        c0 = u1 * w2 - u2 * w1
        c1 = u2 * w0 - u0 * w2
        c2 = u0 * w1 - u1 * w0
        c2n = c0 * c0 + c1 * c1 + c2 * c2
        if c2n > best_n2:
            best0, best1, best2, best_n2 = c0, c1, c2, c2n
    nn = math.sqrt(best_n2)
    if nn <= 1e-12 * max(p2, 1e-300):
        return False
    s = -1.0 / nn if best2 < 0 else 1.0 / nn
    out[0] = best0 * s
    out[1] = best1 * s
    out[2] = best2 * s
    return True
