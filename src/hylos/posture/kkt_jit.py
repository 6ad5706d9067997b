"""The KKT residual of :mod:`hylos.posture.stationarity`, compiled: no SciPy, no BLAS per call.

:func:`kkt_residual_loops` computes exactly what :func:`hylos.posture.stationarity.kkt_residual`
computes (the readable reference, SciPy's ``nnls``): the rows of the active constraints'
Jacobian (g_j < ACTIVE_TOLERANCE) and of the active box bounds (+-e_k within BOX_TOLERANCE),
then min over lambda >= 0 of |grad f - A^T lambda| / max(1, |grad f|). The non-negative least
squares problem is solved by the active-set method of Lawson & Hanson ("Solving Least Squares
Problems", 1974, ch. 23, algorithm NNLS), each unconstrained sub-problem by Householder QR of
its (m, k) columns (m ~ 7 posture components). The residual is the distance from grad f to the
convex cone of the active gradients, unique, so it equals SciPy's to rounding (tested).

Loops only: the same rounding for any BLAS thread count. Compiled once with the SQP
(:func:`hylos.posture.sqp.compiled_solver`, which ``hylos warmup`` calls) and cached;
:func:`compiled_kkt_residual` returns None until then (the caller uses the reference).
"""

from __future__ import annotations

import math

import numpy as np

from hylos.posture.stationarity import ACTIVE_TOLERANCE, BOX_TOLERANCE


def _least_squares(M, cols, k, b, s, work, v):
    """s[:k] = argmin |M[:, cols[:k]] s - b| by Householder QR (work (m, k), v (m,) scratch).
    False when the columns are numerically dependent."""
    m = M.shape[0]
    for i in range(m):
        v[i] = b[i]
        for j in range(k):
            work[i, j] = M[i, cols[j]]
    for j in range(k):
        norm = 0.0
        for i in range(j, m):
            norm += work[i, j] * work[i, j]
        norm = math.sqrt(norm)
        if norm == 0.0:
            return False
        alpha = -norm if work[j, j] > 0.0 else norm
        # Householder vector u = x - alpha e_j stored in work[j:, j]; H = I - 2 u u^T / u^T u
        work[j, j] -= alpha
        uu = 0.0
        for i in range(j, m):
            uu += work[i, j] * work[i, j]
        for c in range(j + 1, k):
            dot = 0.0
            for i in range(j, m):
                dot += work[i, j] * work[i, c]
            f = 2.0 * dot / uu
            for i in range(j, m):
                work[i, c] -= f * work[i, j]
        dot = 0.0
        for i in range(j, m):
            dot += work[i, j] * v[i]
        f = 2.0 * dot / uu
        for i in range(j, m):
            v[i] -= f * work[i, j]
        work[j, j] = alpha  # R's diagonal (the rest of column j below is no longer needed)
    scale = 0.0
    for j in range(k):
        scale = max(scale, abs(work[j, j]))
    for j in range(k - 1, -1, -1):
        if abs(work[j, j]) <= 1e-13 * scale:
            return False
        acc = v[j]
        for c in range(j + 1, k):
            acc -= work[j, c] * s[c]
        s[j] = acc / work[j, j]
    return True


def nnls_residual(M, b):
    """min over x >= 0 of |M x - b| (2-norm), M (m, n), by Lawson & Hanson's NNLS."""
    m, n = M.shape
    x = np.zeros(n)
    s = np.zeros(n)
    r = np.empty(m)
    passive = np.zeros(n, dtype=np.bool_)
    blocked = np.zeros(n, dtype=np.bool_)  # columns dependent on the passive set when tried
    cols = np.empty(n, dtype=np.int64)
    work = np.empty((m, max(n, 1)))
    v = np.empty(m)
    norm_m = 0.0
    for j in range(n):
        col = 0.0
        for i in range(m):
            col += abs(M[i, j])
        norm_m = max(norm_m, col)
    tol = 10.0 * 2.220446049250313e-16 * norm_m * max(m, n)
    for _outer in range(3 * n + 3):
        # the most positive component of w = M^T (b - M x) over the zero set enters
        for i in range(m):
            acc = b[i]
            for j in range(n):
                acc -= M[i, j] * x[j]
            r[i] = acc
        best, t = tol, -1
        for j in range(n):
            if passive[j] or blocked[j]:
                continue
            acc = 0.0
            for i in range(m):
                acc += M[i, j] * r[i]
            if acc > best:
                best, t = acc, j
        if t < 0:
            break
        passive[t] = True
        solved = False
        for _inner in range(3 * n + 3):
            k = 0
            for j in range(n):
                if passive[j]:
                    cols[k] = j
                    k += 1
            if not _least_squares(M, cols, k, b, s, work, v):
                passive[t] = False
                blocked[t] = True
                solved = True
                break
            smallest = math.inf
            for c in range(k):
                smallest = min(smallest, s[c])
            if smallest > 0.0:
                for j in range(n):
                    x[j] = 0.0
                for c in range(k):
                    x[cols[c]] = s[c]
                solved = True
                break
            # step towards s until a passive component reaches zero; it leaves the set
            alpha = math.inf
            for c in range(k):
                j = cols[c]
                if s[c] <= 0.0:
                    alpha = min(alpha, x[j] / (x[j] - s[c]))
            for c in range(k):
                j = cols[c]
                x[j] += alpha * (s[c] - x[j])
                if x[j] <= tol:
                    x[j] = 0.0
                    passive[j] = False
        if not solved:
            break
    acc = 0.0
    for i in range(m):
        ri = b[i]
        for j in range(n):
            ri -= M[i, j] * x[j]
        acc += ri * ri
    return math.sqrt(acc)


def kkt_residual_loops(grad, g, gjac, p, lo, hi):
    """:func:`hylos.posture.stationarity.kkt_residual` (same arguments and result)."""
    m = grad.shape[0]
    finite = True
    for i in range(m):
        finite = finite and math.isfinite(grad[i])
    for j in range(g.shape[0]):
        finite = finite and math.isfinite(g[j])
        for i in range(m):
            finite = finite and math.isfinite(gjac[j, i])
    if not finite:
        return math.inf
    n_rows = 0
    for j in range(g.shape[0]):
        if g[j] < ACTIVE_TOLERANCE:
            n_rows += 1
    for i in range(m):
        if p[i] <= lo[i] + BOX_TOLERANCE:
            n_rows += 1
        if p[i] >= hi[i] - BOX_TOLERANCE:
            n_rows += 1
    gn = 0.0
    for i in range(m):
        gn += grad[i] * grad[i]
    gn = math.sqrt(gn)
    scale = max(1.0, gn)
    if n_rows == 0:
        return gn / scale
    M = np.zeros((m, n_rows))  # A^T: one column per active row, in the reference's order
    c = 0
    for j in range(g.shape[0]):
        if g[j] < ACTIVE_TOLERANCE:
            for i in range(m):
                M[i, c] = gjac[j, i]
            c += 1
    for i in range(m):
        if p[i] <= lo[i] + BOX_TOLERANCE:
            M[i, c] = 1.0
            c += 1
    for i in range(m):
        if p[i] >= hi[i] - BOX_TOLERANCE:
            M[i, c] = -1.0
            c += 1
    return nnls_residual(M, grad) / scale


_COMPILED: dict = {}
_V, _M = "float64[::1]", "float64[:, ::1]"
SIGNATURE = f"float64({_V}, {_V}, {_M}, {_V}, {_V}, {_V})"


def compile_kkt():
    """:func:`kkt_residual_loops` compiled by numba (cached), eagerly for C-contiguous float64
    arrays; the interpreted function without numba."""
    if not _COMPILED:
        from hylos._jit import NJIT_OPTIONS, numba_or_none

        numba = numba_or_none()
        if numba is None:
            _COMPILED["kkt"] = kkt_residual_loops
        else:
            g = globals()
            for name in ("_least_squares", "nnls_residual"):
                g[name] = numba.njit(**NJIT_OPTIONS)(g[name])
            _COMPILED["kkt"] = numba.njit(SIGNATURE, **NJIT_OPTIONS)(kkt_residual_loops)
    return _COMPILED["kkt"]


def compiled_kkt_residual():
    """The compiled residual if it is compiled in this process (by
    :func:`hylos.posture.sqp.compiled_solver`), else None."""
    return _COMPILED.get("kkt")
