"""Small dense linear algebra written as loops, for the compiled kernels: no LAPACK call.

numba takes its LAPACK from SciPy (``scipy.linalg.cython_lapack``): a kernel that calls
``np.linalg.solve`` or ``np.linalg.pinv`` makes the process import SciPy's linear algebra the
first time the call runs (~0.2 s of a one-off run). These functions compute the same as NumPy
(to ~1e-15 on the matrices of the kinematic loop; tests/test_small_linalg.py checks 1e-12)
for the few-by-few matrices the kernels have:

- :func:`solve_into`: x with A x = b, LU with partial pivoting (LAPACK's ``gesv``), and the
  same :class:`numpy.linalg.LinAlgError` on a singular or non-finite A;
- :func:`pinv_into`: the Moore-Penrose pseudo-inverse, as ``numpy.linalg.pinv``;
- :func:`jacobi_sweeps`: the one-sided Jacobi (Hestenes) rotations behind it, which
  :func:`hylos.control.small_svd.svd_rows_into` uses too.

Plain Python until a kernel module compiles them (:func:`hylos.control.jit._compile`,
:func:`hylos.sim.kinematic_jit._compile`; :func:`hylos.control.jit_tree._compile`); the
compilers bind :func:`jacobi_sweeps` compiled to ``_sweeps`` first (:func:`bind_sweeps`).
"""

from __future__ import annotations

import math

import numpy as np


def solve_into(A, b, x) -> None:
    """``x`` (n,) = the solution of A x = b for a square A (n x n), b (n,), as
    ``numpy.linalg.solve`` (Gaussian elimination with partial pivoting, the row of the
    largest |pivot| first); raises :class:`numpy.linalg.LinAlgError` as NumPy does when A
    holds a NaN or an infinity or a pivot is exactly 0 (singular). A and b are not changed."""
    n = A.shape[0]
    LU = np.empty((n, n))
    y = np.empty(n)
    for i in range(n):
        y[i] = b[i]
        for j in range(n):
            a = A[i, j]
            if not math.isfinite(a):
                raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
            LU[i, j] = a
    for k in range(n):
        p, big = k, abs(LU[k, k])
        for i in range(k + 1, n):
            if abs(LU[i, k]) > big:
                p, big = i, abs(LU[i, k])
        if big == 0.0:
            raise np.linalg.LinAlgError("Matrix is singular to machine precision.")
        if p != k:
            for j in range(n):
                LU[k, j], LU[p, j] = LU[p, j], LU[k, j]
            y[k], y[p] = y[p], y[k]
        inv = 1.0 / LU[k, k]
        for i in range(k + 1, n):
            f = LU[i, k] * inv
            LU[i, k] = f
            for j in range(k + 1, n):
                LU[i, j] -= f * LU[k, j]
            y[i] -= f * y[k]
    for i in range(n - 1, -1, -1):
        acc = y[i]
        for j in range(i + 1, n):
            acc -= LU[i, j] * x[j]
        x[i] = acc / LU[i, i]


#: numpy.linalg.pinv's default cut-off: singular values <= PINV_RCOND * the largest are zero
PINV_RCOND = 1e-15
#: at most this many Jacobi sweeps (a 4 x 3 converges in 3 to 5)
_JACOBI_SWEEPS = 30


def jacobi_sweeps(W, V, null2) -> None:
    """One-sided Jacobi (Hestenes): rotate the pairs of columns of W (r x c) until they are
    orthogonal, the same rotations applied to the columns of V (c x c; the identity on entry,
    so that on return W_in = W V^T). A column whose squared norm is <= ``null2`` is null: not
    rotated (it stays an exact zero direction). At most :data:`_JACOBI_SWEEPS` sweeps (a
    few-by-few matrix converges in 3 to 6)."""
    r, c = W.shape[0], W.shape[1]
    for _ in range(_JACOBI_SWEEPS):
        rotated = False
        for p in range(c - 1):
            for q in range(p + 1, c):
                alpha, beta, gamma = 0.0, 0.0, 0.0
                for i in range(r):
                    alpha += W[i, p] * W[i, p]
                    beta += W[i, q] * W[i, q]
                    gamma += W[i, p] * W[i, q]
                if alpha <= null2 or beta <= null2:
                    continue
                if abs(gamma) <= 2.2e-16 * math.sqrt(alpha) * math.sqrt(beta):
                    continue  # orthogonal to rounding
                rotated = True
                zeta = (beta - alpha) / (2.0 * gamma)
                az = abs(zeta)  # tan of the rotation angle, the smaller root
                tan = 1.0 / (az + math.sqrt(1.0 + az * az)) if az < 1e150 else 0.5 / az
                if zeta < 0.0:
                    tan = -tan
                cos = 1.0 / math.sqrt(1.0 + tan * tan)
                sin = cos * tan
                for i in range(r):
                    wp, wq = W[i, p], W[i, q]
                    W[i, p], W[i, q] = cos * wp - sin * wq, sin * wp + cos * wq
                for i in range(c):
                    vp, vq = V[i, p], V[i, q]
                    V[i, p], V[i, q] = cos * vp - sin * vq, sin * vp + cos * vq
        if not rotated:
            break


#: :func:`jacobi_sweeps` as the callers call it: rebound to its compiled version by
#: :func:`bind_sweeps` before a kernel that calls it compiles.
_sweeps = jacobi_sweeps


def bind_sweeps(njit) -> None:
    """Bind ``_sweeps`` to ``njit(jacobi_sweeps)`` (``njit``: a numba decorator), once per
    process, so that :func:`pinv_into` and :func:`hylos.control.small_svd.svd_rows_into`
    compile against compiled rotations."""
    if _sweeps is jacobi_sweeps:
        globals()["_sweeps"] = njit(jacobi_sweeps)


def pinv_into(M, out) -> None:
    """``out`` (n x m) = the Moore-Penrose pseudo-inverse of ``M`` (m x n), as
    ``numpy.linalg.pinv(M)`` (same cut-off, :data:`PINV_RCOND`), by a one-sided Jacobi SVD
    (Hestenes); raises :class:`numpy.linalg.LinAlgError` as NumPy does when M holds a NaN or
    an infinity. For the joint-limit re-solve's 4 x 3 and 2 x 4 matrices
    (:func:`hylos.control.jit_limits.stop_at_limits`)."""
    m, n = M.shape
    tall = m >= n
    r, c = (m, n) if tall else (n, m)  # W = M (tall) or M^T: r x c with r >= c
    W = np.empty((r, c))
    V = np.zeros((c, c))
    for i in range(r):
        for j in range(c):
            a = M[i, j] if tall else M[j, i]
            if not math.isfinite(a):  # as NumPy: not a zero pseudo-inverse (the cut-off's NaN)
                raise np.linalg.LinAlgError("Array must not contain infs or NaNs.")
            W[i, j] = a
    for j in range(c):
        V[j, j] = 1.0
    # a column this small is null: below the cut-off (1e-16 |M|_F < 1e-15 s_max), not rotated
    frob2 = 0.0
    for i in range(r):
        for j in range(c):
            frob2 += W[i, j] * W[i, j]
    null2 = 1e-32 * frob2
    _sweeps(W, V, null2)
    # W = U diag(s), M (or M^T) = W V^T: pinv = V diag(1/s^2) W^T (or its transpose)
    s_max = 0.0
    s2 = np.empty(c)
    for j in range(c):
        acc = 0.0
        for i in range(r):
            acc += W[i, j] * W[i, j]
        s2[j] = acc
        s_max = max(s_max, math.sqrt(acc))
    cut = PINV_RCOND * s_max
    for a in range(n):
        for b in range(m):
            out[a, b] = 0.0
    for j in range(c):
        if not math.sqrt(s2[j]) > cut:
            continue
        inv_s2 = 1.0 / s2[j]
        for i in range(c):
            for k in range(r):
                x = V[i, j] * W[k, j] * inv_s2
                if tall:
                    out[i, k] += x
                else:
                    out[k, i] += x
