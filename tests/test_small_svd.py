"""The one-sided Jacobi SVD of the compiled tree kernels equals LAPACK's on what its callers use:
the singular values, the reconstruction, and the projector on the rows above a cut-off."""

from __future__ import annotations

import numpy as np
import pytest

from hylos._jit import numba_or_none
from hylos.control.small_linalg import bind_sweeps
from hylos.control.small_svd import svd_rows_into


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("shape", [(3, 4), (2, 4), (3, 3), (3, 5), (2, 3), (3, 2)])
def test_jacobi_svd_equals_lapacks(shape, compiled):
    """Interpreted and compiled (the rotations shared with small_linalg.pinv_into)."""
    svd = svd_rows_into
    if compiled:
        numba = numba_or_none()
        if numba is None:
            pytest.skip("numba off (HYLOS_JIT=0)")
        bind_sweeps(numba.njit(cache=False))
        svd = numba.njit(cache=False)(svd_rows_into)
    rng = np.random.default_rng(sum(shape))
    m, k = shape
    r = min(m, k)
    for t in range(60):
        A = rng.normal(size=shape)
        if t % 3 == 1:  # a zero row (a joint that cannot move the contact along it)
            A[rng.integers(m)] = 0.0
        elif t % 3 == 2:  # a zero column and dependent rows
            A[:, rng.integers(k)] = 0.0
            A[-1] = 2.0 * A[0]
        s, U, Vt = np.empty(m), np.empty((m, m)), np.empty((m, k))
        before = A.copy()
        svd(A, s, U, Vt, np.empty((k, m)), np.empty((m, m)))
        np.testing.assert_array_equal(A, before)
        U_ref, s_ref, Vt_ref = np.linalg.svd(A, full_matrices=False)
        np.testing.assert_allclose(s[:r], s_ref, rtol=0, atol=1e-13)
        assert np.all(s[r:] == 0.0) and np.all(np.diff(s) <= 0.0)
        np.testing.assert_allclose((U * s) @ Vt, A, rtol=0, atol=1e-13)
        np.testing.assert_allclose(U.T @ U, np.eye(m), rtol=0, atol=1e-13)
        cut = 1e-10 * s_ref[0]  # the rows above a cut-off span the same space as LAPACK's
        P = sum((np.outer(v, v) for v, x in zip(Vt, s, strict=True) if x > cut), np.zeros((k, k)))
        P_ref = sum(
            (np.outer(v, v) for v, x in zip(Vt_ref, s_ref, strict=True) if x > cut),
            np.zeros((k, k)),
        )
        np.testing.assert_allclose(P, P_ref, rtol=0, atol=1e-12)
        if t % 3 == 1 and m <= k:
            assert s[-1] == 0.0  # an exactly dependent row: an exact zero (LAPACK's cond = inf)
