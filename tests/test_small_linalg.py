"""The kernels' hand-written solves (hylos.control.small_linalg) against NumPy's LAPACK ones, on
the shapes and rank patterns of the kinematic loop, interpreted and compiled; and the one-off
kinematic run that, with them, imports no SciPy."""

from __future__ import annotations

import warnings

import numpy as np
import pytest

from hylos._jit import numba_or_none
from hylos.control.small_linalg import bind_sweeps, pinv_into, solve_into


def _locked_rows(rng, locked):
    """A 4 x 3 matrix with the rows of the legs not locked zero (stop_at_limits' A)."""
    A = rng.normal(size=(4, 3))
    A[[i for i in range(4) if i not in locked]] = 0.0
    return A


def _free_columns(rng, free):
    """A 2 x 4 matrix with the columns of the fixed joints zero (stop_at_limits' Jf)."""
    J = rng.normal(size=(2, 4))
    J[:, [k for k in range(4) if k not in free]] = 0.0
    return J


def _cases():
    rng = np.random.default_rng(7)
    cases = [rng.normal(size=shape) for shape in [(4, 3), (2, 4), (3, 3), (4, 2), (3, 4)] * 8]
    for locked in [(0,), (1, 3), (0, 1, 2), (0, 1, 2, 3), ()]:
        cases.append(_locked_rows(rng, locked))
    for free in [(0, 1, 3), (0, 3), (1,), (3,), ()]:
        cases.append(_free_columns(rng, free))
    a = rng.normal(size=3)
    cases.append(np.vstack([a, 2.0 * a, np.zeros(3), -a]))  # rank 1, parallel rows
    cases.append(np.diag([1.0, 1e-9, 3.0]))  # ill-conditioned, above the cut-off
    cases.append(np.array([[1e-3, 2e-3, 0.0], [0.0, 0.0, 5e-4], [0.0, 0.0, 0.0], [1e-3, 0, 0]]))
    return cases


def _maybe_compiled(fn, compiled):
    if not compiled:
        return fn
    numba = numba_or_none()
    if numba is None:
        pytest.skip("numba off (HYLOS_JIT=0)")
    bind_sweeps(numba.njit(cache=False))  # the Jacobi rotations pinv_into calls, compiled
    return numba.njit(cache=False)(fn)


@pytest.mark.parametrize("compiled", [False, True])
def test_pinv_into_equals_numpy_pinv(compiled):
    fn = _maybe_compiled(pinv_into, compiled)
    for M in _cases():
        out = np.full(M.shape[::-1], np.nan)
        with warnings.catch_warnings():
            warnings.simplefilter("error")  # e.g. an overflow rotating a null column
            fn(np.ascontiguousarray(M), out)
        ref = np.linalg.pinv(M)
        scale = max(1.0, float(np.abs(ref).max()))
        assert np.abs(out - ref).max() <= 1e-12 * scale, M


def test_pinv_into_solves_the_minimum_norm_least_squares_problem():
    # the property the joint-limit re-solve relies on, independent of NumPy's pinv
    rng = np.random.default_rng(3)
    A = _locked_rows(rng, (0, 2))  # rank 2 of 3 columns
    b = rng.normal(size=4)
    Ap = np.empty((3, 4))
    pinv_into(A, Ap)
    x = Ap @ b
    # normal equations hold and x has no component in A's null space
    assert np.allclose(A.T @ (A @ x - b), 0.0, atol=1e-12)
    null = np.linalg.svd(A)[2][-1]
    assert abs(null @ x) < 1e-12


def _systems():
    rng = np.random.default_rng(11)
    out = [(rng.normal(size=(n, n)), rng.normal(size=n)) for n in (1, 2, 3, 6) for _ in range(6)]
    L = rng.normal(size=(12, 6))
    out.append((L.T @ L, rng.normal(size=6)))  # loads_batch's L^T W L
    out.append((np.array([[1e-12, 1.0], [1.0, 1.0]]), np.array([1.0, 2.0])))  # needs a swap
    A = rng.normal(size=(3, 3))
    A[2] = A[0] + 1e-9 * rng.normal(size=3)  # near-singular (_solve_sym3's fallback)
    out.append((A, rng.normal(size=3)))
    return out


@pytest.mark.parametrize("compiled", [False, True])
def test_solve_into_equals_numpy_solve(compiled):
    fn = _maybe_compiled(solve_into, compiled)
    for A, b in _systems():
        A0, b0 = A.copy(), b.copy()
        x = np.full(len(b), np.nan)
        fn(A, b, x)
        ref = np.linalg.solve(A, b)
        cond = np.linalg.cond(A)
        assert np.abs(x - ref).max() <= 1e-12 * max(1.0, np.abs(ref).max()) * max(1.0, cond / 1e3)
        assert np.array_equal(A, A0) and np.array_equal(b, b0)  # inputs untouched


@pytest.mark.parametrize("compiled", [False, True])
def test_solve_into_refuses_what_numpy_refuses(compiled):
    fn = _maybe_compiled(solve_into, compiled)
    x = np.empty(3)
    singular = np.array([[1.0, 2.0, 3.0], [2.0, 4.0, 6.0], [0.0, 0.0, 0.0]])
    with pytest.raises(np.linalg.LinAlgError, match="(?i)singular"):
        fn(singular, np.ones(3), x)
    with pytest.raises(np.linalg.LinAlgError, match="(?i)singular"):
        np.linalg.solve(singular, np.ones(3))
    bad = np.eye(3)
    bad[1, 2] = np.nan
    with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
        fn(bad, np.ones(3), x)


@pytest.mark.parametrize("compiled", [False, True])
@pytest.mark.parametrize("bad", [np.nan, np.inf])
def test_pinv_into_refuses_what_numpy_refuses(compiled, bad):
    """A non-finite matrix raises LinAlgError, as numba's numpy.linalg.pinv (which
    stop_at_limits called before small_linalg) does; NumPy's raises or gives NaNs. It is not a
    silent zero pseudo-inverse (what the cut-off made of a NaN singular value)."""
    fn = _maybe_compiled(pinv_into, compiled)
    for shape in [(4, 3), (2, 4)]:
        M = np.ones(shape)
        M[1, 2] = bad
        try:
            assert not np.all(np.isfinite(np.linalg.pinv(M)))
        except np.linalg.LinAlgError:
            pass
        with pytest.raises(np.linalg.LinAlgError, match="infs or NaNs"):
            fn(M, np.empty(shape[::-1]))
