"""The thin SVD of a small matrix by one-sided Jacobi rotations, for the compiled tree kernels.

``np.linalg.svd`` inside a numba kernel calls LAPACK's ``gesdd`` with its workspace query and
allocations: ~2.5 us for a 3 x 4 matrix, and the compiled inverse velocity of a tree vehicle
(:mod:`hylos.control.jit_tree`) takes three per leg per steering pass (eighteen for a six-wheel
rover: ~50 us of a ~55 us pass, measured). :func:`svd_rows_into` gives the same factors of the
few-by-few matrices there (J*_i, 3 x k; the posture block of the rolling-priority inverse,
2 x k) by Hestenes' method, as :func:`hylos.control.small_linalg.pinv_into` does: the columns of
A^T rotated pairwise until orthogonal (relative accuracy of every singular value, exact zeros
for exactly dependent rows). Its callers use the singular values and the pairs (u_e, v_e) only
through sign- and basis-invariant sums, so they agree with LAPACK's to rounding (tested,
tests/test_small_svd.py). The rotations are :func:`hylos.control.small_linalg.jacobi_sweeps`
(one copy for both). Plain Python until :mod:`hylos.control.jit_tree` compiles it.
"""

from __future__ import annotations

import math

from hylos.control import small_linalg


def svd_rows_into(A, s, U, Vt, W, V) -> None:
    """Thin SVD ``A = U diag(s) Vt`` of A (m x k), as ``np.linalg.svd(A, full_matrices=False)``
    up to the signs (and, for a repeated singular value, the basis) of the pairs: s (m,)
    descending, U (m, m), Vt (m, k) rows the right singular vectors (a row of zeros where
    s = 0, and s has m entries, zeros beyond k where m > k). W (k, m) and V (m, m) are scratch.
    A is not changed; the caller checks that it is finite."""
    m, k = A.shape[0], A.shape[1]
    frob2 = 0.0
    for i in range(k):
        for j in range(m):
            a = A[j, i]
            W[i, j] = a
            frob2 += a * a
    for a_ in range(m):
        for b_ in range(m):
            V[a_, b_] = 1.0 if a_ == b_ else 0.0
    null2 = 1e-32 * frob2  # a column this small is null (far below any cut-off of the callers)
    small_linalg._sweeps(W, V, null2)  # the rotations of pinv_into (bound compiled)
    # A^T = W V^T, W = Vt^T diag(s): A = V diag(s) Vt; the columns sorted by norm, descending
    for j in range(m):
        acc = 0.0
        for i in range(k):
            acc += W[i, j] * W[i, j]
        s[j] = math.sqrt(acc) if acc > null2 else 0.0
    for e in range(m):  # selection sort (m <= 3), swapping the columns of W and V along
        best = e
        for j in range(e + 1, m):
            if s[j] > s[best]:
                best = j
        if best != e:
            s[e], s[best] = s[best], s[e]
            for i in range(k):
                W[i, e], W[i, best] = W[i, best], W[i, e]
            for i in range(m):
                V[i, e], V[i, best] = V[i, best], V[i, e]
        inv = 1.0 / s[e] if s[e] > 0.0 else 0.0
        for i in range(m):
            U[i, e] = V[i, e]
        for i in range(k):
            Vt[e, i] = W[i, e] * inv
