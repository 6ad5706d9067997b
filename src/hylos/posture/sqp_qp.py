"""The dense QP of :mod:`hylos.posture.sqp`: the dual active-set method of Goldfarb & Idnani.

min 1/2 x^T H x + c^T x subject to A x + b >= 0, H symmetric positive definite (the SQP's
quasi-Newton matrix), n ~ 7 variables and m ~ 42 rows (Goldfarb, D. and Idnani, A., "A
numerically stable dual method for solving strictly convex quadratic programs", Math.
Programming 27, 1983; the steps of Di Gaspero's eiquadprog). It starts from the unconstrained
minimum and adds the most violated constraint at a time, so no feasible start is needed and
incompatible constraints are detected. Loops only (no BLAS): compiled by numba through
:func:`hylos.posture.sqp.compiled_qp`, deterministic for any thread count.
"""

from __future__ import annotations

import math

import numpy as np


def _dist(a, b):
    a, b = abs(a), abs(b)
    if a > b:
        return a * math.sqrt(1.0 + (b / a) ** 2)
    if b > 0.0:
        return b * math.sqrt(1.0 + (a / b) ** 2)
    return 0.0


def _add_constraint(R, J, d, iq, r_norm):
    """Givens rotations reduce d[iq+1:] to zero (J updated); d[:iq+1] becomes R's new column.
    Returns (ok, r_norm); not ok when the new constraint is linearly dependent."""
    n = J.shape[0]
    for j in range(n - 1, iq, -1):
        cc, ss = d[j - 1], d[j]
        h = _dist(cc, ss)
        if h == 0.0:
            continue
        d[j] = 0.0
        ss, cc = ss / h, cc / h
        if cc < 0.0:
            cc, ss = -cc, -ss
            d[j - 1] = -h
        else:
            d[j - 1] = h
        xny = ss / (1.0 + cc)
        for k in range(n):
            t1, t2 = J[k, j - 1], J[k, j]
            J[k, j - 1] = t1 * cc + t2 * ss
            J[k, j] = xny * (t1 + J[k, j - 1]) - t2
    for i in range(iq + 1):
        R[i, iq] = d[i]
    if abs(d[iq]) <= 2.2e-16 * r_norm:
        return False, r_norm
    return True, max(r_norm, abs(d[iq]))


def _delete_constraint(R, J, active, u, iq, l):
    """Remove constraint l from the active set (positions < iq; u, active hold iq + 1 entries,
    the last the candidate's); R and J restored to triangular form. Returns the new iq."""
    n = J.shape[0]
    qq = -1
    for i in range(iq):
        if active[i] == l:
            qq = i
            break
    for i in range(qq, iq - 1):
        active[i] = active[i + 1]
        u[i] = u[i + 1]
        for j in range(n):
            R[j, i] = R[j, i + 1]
    active[iq - 1] = active[iq]
    u[iq - 1] = u[iq]
    active[iq] = -1
    u[iq] = 0.0
    for j in range(iq):
        R[j, iq - 1] = 0.0
    iq -= 1
    for j in range(qq, iq):
        cc, ss = R[j, j], R[j + 1, j]
        h = _dist(cc, ss)
        if h == 0.0:
            continue
        cc, ss = cc / h, ss / h
        R[j + 1, j] = 0.0
        if cc < 0.0:
            R[j, j] = -h
            cc, ss = -cc, -ss
        else:
            R[j, j] = h
        xny = ss / (1.0 + cc)
        for k in range(j + 1, iq):
            t1, t2 = R[j, k], R[j + 1, k]
            R[j, k] = t1 * cc + t2 * ss
            R[j + 1, k] = xny * (t1 + R[j, k]) - t2
        for k in range(n):
            t1, t2 = J[k, j], J[k, j + 1]
            J[k, j] = t1 * cc + t2 * ss
            J[k, j + 1] = xny * (J[k, j] + t1) - t2
    return iq


def qp_solve(H, c, A, b, x, lam):
    """min 1/2 x^T H x + c^T x subject to A x + b >= 0 (H (n, n) symmetric positive definite,
    A (m, n)): the dual active-set method of Goldfarb & Idnani (1983), after Di Gaspero's
    eiquadprog. Writes x (n,) and the multipliers lam (m,) (>= 0, zero for inactive rows);
    returns True, or False when the constraints are incompatible (x, lam then undefined).
    H is overwritten by its Cholesky factor."""
    n, m = H.shape[0], A.shape[0]
    # Cholesky H = L L^T (lower, in place)
    for j in range(n):
        s = H[j, j]
        for k in range(j):
            s -= H[j, k] * H[j, k]
        if not s > 0.0:
            return False
        H[j, j] = math.sqrt(s)
        for i in range(j + 1, n):
            v = H[i, j]
            for k in range(j):
                v -= H[i, k] * H[j, k]
            H[i, j] = v / H[j, j]
    # J = L^-T (upper triangular): solve L^T J = I column by column
    J = np.zeros((n, n))
    for col in range(n):
        for i in range(n - 1, -1, -1):
            v = 1.0 if i == col else 0.0
            for k in range(i + 1, n):
                v -= H[k, i] * J[k, col]
            J[i, col] = v / H[i, i]
    # unconstrained minimum x = -H^-1 c = -J J^T c
    t = np.empty(n)
    for i in range(n):
        v = 0.0
        for k in range(n):
            v += J[k, i] * c[k]
        t[i] = v
    for i in range(n):
        v = 0.0
        for k in range(n):
            v += J[i, k] * t[k]
        x[i] = -v
    R = np.zeros((n, n))
    d = np.empty(n)
    z = np.empty(n)
    r = np.empty(n)
    s = np.empty(m)
    u = np.zeros(n + 1)
    active = np.full(n + 1, -1)
    is_active = np.zeros(m, dtype=np.bool_)
    iq = 0
    r_norm = 1.0
    inf = math.inf
    for _outer in range(10 * (m + n) + 10):
        # step 1: the most violated inactive constraint
        for i in range(m):
            v = b[i]
            for k in range(n):
                v += A[i, k] * x[k]
            s[i] = v
        while True:  # step 2
            ss = 0.0
            ip = -1
            for i in range(m):
                if s[i] < ss and not is_active[i]:
                    ss = s[i]
                    ip = i
            if ip < 0 or ss > -1e-14 * (1.0 + abs(b[ip])):
                for i in range(m):
                    lam[i] = 0.0
                for i in range(iq):
                    lam[active[i]] = u[i]
                return True
            u[iq] = 0.0
            active[iq] = ip
            added = False
            for _inner in range(2 * (m + n) + 10):
                # step 2a: primal direction z = J2 J2^T n_p, dual direction r = R^-1 J1^T n_p
                for i in range(n):
                    v = 0.0
                    for k in range(n):
                        v += J[k, i] * A[ip, k]
                    d[i] = v
                for i in range(n):
                    v = 0.0
                    for k in range(iq, n):
                        v += J[i, k] * d[k]
                    z[i] = v
                for i in range(iq - 1, -1, -1):
                    v = d[i]
                    for k in range(i + 1, iq):
                        v -= R[i, k] * r[k]
                    r[i] = v / R[i, i]
                # step 2b: partial (dual) step t1, full (primal) step t2
                t1 = inf
                drop = -1
                for k in range(iq):
                    if r[k] > 0.0 and u[k] / r[k] < t1:
                        t1 = u[k] / r[k]
                        drop = active[k]
                zz = 0.0
                zn = 0.0
                for k in range(n):
                    zz += z[k] * z[k]
                    zn += z[k] * A[ip, k]
                t2 = inf
                if zz > 2.2e-16 and zn > 0.0:
                    t2 = -s[ip] / zn
                    if t2 < 0.0:
                        t2 = inf
                tt = min(t1, t2)
                if tt >= inf:  # step 2c: no step: the constraints are incompatible
                    return False
                if t2 >= inf:  # dual step only: drop a constraint
                    for k in range(iq):
                        u[k] -= tt * r[k]
                    u[iq] += tt
                    is_active[drop] = False
                    iq = _delete_constraint(R, J, active, u, iq, drop)
                    continue
                for k in range(n):  # primal and dual step
                    x[k] += tt * z[k]
                for k in range(iq):
                    u[k] -= tt * r[k]
                u[iq] += tt
                if abs(tt - t2) <= 1e-14 * max(1.0, abs(t2)):  # full step: add ip
                    ok, r_norm = _add_constraint(R, J, d, iq, r_norm)
                    if not ok:  # linearly dependent on the active set: give up (caller falls back)
                        return False
                    iq += 1
                    is_active[ip] = True
                    added = True
                    break
                # partial step: drop the blocking constraint, keep the candidate
                is_active[drop] = False
                iq = _delete_constraint(R, J, active, u, iq, drop)
                v = b[ip]
                for k in range(n):
                    v += A[ip, k] * x[k]
                s[ip] = v
            if not added:
                return False
            break
    return False
