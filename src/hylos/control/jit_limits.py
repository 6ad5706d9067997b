"""Pieces of the compiled Hylos tick (:mod:`hylos.control.jit`): the 3 x 3 inverse of J*_i and the
joint-limit re-solve of the actuator limits, written as loops for numba.

:func:`stop_at_limits` is the compiled form of
:func:`hylos.control.actuator_limits.stop_at_joint_limits` for Hylos' four legs (hip, knee,
steer, wheel): posture joints that would pass a limit within one control period are stopped at
it and the leg's other active joints re-solved from the t and n rows of Eq. (18); a leg with
both posture joints stopped moves the platform's (v_z, w_x, w_y) as little as possible (lengths
weighted by 0.3 m) so that its contact row holds. Units: rad, m, s; platform frame. Plain
Python until :func:`hylos.control.jit._compile` compiles it (with the kernel that calls it).
"""

from __future__ import annotations

import math

import numpy as np

from hylos.control.small_linalg import pinv_into

_pinv = pinv_into  # compiled in hylos.control.jit._compile (bind_compiled), before the tick


def inv3(J, out) -> bool:
    """``out`` = J^-1 for a 3 x 3 J by its adjugate; False if singular (det 0 or non-finite).

    The adjugate formula, written out (no LAPACK call on a 3 x 3).
    """
    a, b, c = J[0, 0], J[0, 1], J[0, 2]
    d, e, f = J[1, 0], J[1, 1], J[1, 2]
    g, h, k = J[2, 0], J[2, 1], J[2, 2]
    A, B, Cc = e * k - f * h, f * g - d * k, d * h - e * g
    det = a * A + b * B + c * Cc
    if det == 0.0 or not math.isfinite(det):
        return False
    s = 1.0 / det
    out[0, 0], out[0, 1], out[0, 2] = A * s, (c * h - b * k) * s, (b * f - c * e) * s
    out[1, 0], out[1, 1], out[1, 2] = B * s, (a * k - c * g) * s, (c * d - a * f) * s
    out[2, 0], out[2, 1], out[2, 2] = Cc * s, (b * g - a * h) * s, (a * e - b * d) * s
    return True


def stop_at_limits(
    bi, pdot_out, vx, vy, vz, wx, wy, wz, scale, inv_qmax, t, nrm, L0, L1, L2, inv, Jst, s_rate,
    qdot, hi_r, lo_r, fixed, fixed_rate, vps, Lf, Mf, Nf, A, rr, arg, rhs, Jf,
) -> float:  # fmt: skip
    """Stop run ``bi``'s posture joints at their limits (module docstring); returns the new
    speed scale. In: the tick's platform twist (vx..wz, before scaling), ``scale``, the contact
    frames t, nrm (4, 3), the rows L0, L1, L2 (4, 7) of L*_i, inv (4, 3, 3) = J*_i^-1, Jst
    (4, 2, 4) the t and n rows of J*_i, s_rate (4,) the load-balancing normal rates, the rate
    bounds hi_r, lo_r (4, 4). In/out: qdot (4, 4), fixed, fixed_rate (4, 4). The rest is
    scratch."""
    # PostureController._joint_limits: stop the joints at their limits and re-solve
    # the leg's other active joints from the t and n rows of Eq. (18); a leg with both
    # posture joints stopped moves the platform's (v_z, w_x, w_y) as little as
    # possible (lengths weighted by 0.3 m) so that its contact row holds
    length = 0.3
    vps[0], vps[1], vps[2] = vx * scale, vy * scale, vz * scale
    vps[3], vps[4], vps[5] = wx * scale, wy * scale, wz * scale
    for i in range(4):
        t0, t1, t2 = t[i, 0], t[i, 1], t[i, 2]
        n0, n1, n2 = nrm[i, 0], nrm[i, 1], nrm[i, 2]
        for k_ in range(7):
            Lf[i, 2, k_] = 0.0
        Lf[i, 0, 0], Lf[i, 0, 1], Lf[i, 0, 2] = -t0, -t1, -t2
        Lf[i, 0, 3], Lf[i, 0, 4], Lf[i, 0, 5], Lf[i, 0, 6] = (
            L0[i, 3],
            L0[i, 4],
            L0[i, 5],
            0.0,
        )
        Lf[i, 1, 0], Lf[i, 1, 1], Lf[i, 1, 2] = -n0, -n1, -n2
        Lf[i, 1, 3], Lf[i, 1, 4], Lf[i, 1, 5], Lf[i, 1, 6] = (
            L1[i, 3],
            L1[i, 4],
            L1[i, 5],
            0.0,
        )
        Lf[i, 2, 4], Lf[i, 2, 5], Lf[i, 2, 6] = L2[i, 4], L2[i, 5], 1.0
        for a_ in range(3):  # M_i = J*_i^-1 L*_i (Eq. 22) on (hip, knee, wheel)
            jj = a_ if a_ < 2 else 3
            for k_ in range(7):
                Mf[i, jj, k_] = (
                    inv[i, a_, 0] * Lf[i, 0, k_]
                    + inv[i, a_, 1] * Lf[i, 1, k_]
                    + inv[i, a_, 2] * Lf[i, 2, k_]
                )
            Nf[i, jj] = inv[i, a_, 1]
    for _ in range(5):  # at most n_legs + 1 passes
        over_any = False
        for i in range(4):
            for j in range(2):
                x = qdot[i, j]
                if not fixed[i, j] and (x > hi_r[i, j] + 1e-12 or x < lo_r[i, j] - 1e-12):
                    fixed[i, j] = True
                    fixed_rate[i, j] = min(max(x, lo_r[i, j]), hi_r[i, j])
                    over_any = True
        if not over_any:
            break
        locked_any = False
        for i in range(4):
            locked = fixed[i, 0] and fixed[i, 1]
            locked_any = locked_any or locked
            sn = s_rate[i] * scale
            if locked:
                A[i, 0] = Lf[i, 1, 2]
                A[i, 1] = Lf[i, 1, 3] * (1 / length)
                A[i, 2] = Lf[i, 1, 4] * (1 / length)
                acc_r = 0.0
                for k_ in range(4):
                    acc_r += Jst[i, 1, k_] * fixed_rate[i, k_]
                acc_r -= sn
                lv = 0.0
                for k_ in range(6):
                    lv += Lf[i, 1, k_] * vps[k_]
                rr[i] = acc_r - lv
            else:
                A[i, 0], A[i, 1], A[i, 2], rr[i] = 0.0, 0.0, 0.0, 0.0
        if locked_any:
            Ap = np.empty((3, 4))
            _pinv(A, Ap)
            u0 = Ap[0, 0] * rr[0] + Ap[0, 1] * rr[1] + Ap[0, 2] * rr[2] + Ap[0, 3] * rr[3]
            u1 = Ap[1, 0] * rr[0] + Ap[1, 1] * rr[1] + Ap[1, 2] * rr[2] + Ap[1, 3] * rr[3]
            u2 = Ap[2, 0] * rr[0] + Ap[2, 1] * rr[1] + Ap[2, 2] * rr[2] + Ap[2, 3] * rr[3]
            vps[2] += u0 * 1.0
            vps[3] += u1 * (1 / length)
            vps[4] += u2 * (1 / length)
            for i in range(4):
                for k_ in range(6):
                    arg[k_] = vps[k_]
                arg[6] = pdot_out[bi, 3 + i] * scale
                for j in range(4):
                    acc_m = 0.0
                    for k_ in range(7):
                        acc_m += Mf[i, j, k_] * arg[k_]
                    qdot[i, j] = acc_m + Nf[i, j] * (s_rate[i] * scale)
        for i in range(4):  # leg re-solve on the free active joints (t and n rows)
            touched = fixed[i, 0] or fixed[i, 1] or fixed[i, 2] or fixed[i, 3]
            for k_ in range(6):
                arg[k_] = vps[k_]
            arg[6] = pdot_out[bi, 3 + i] * scale
            for a_ in range(2):
                acc_h = 0.0
                for k_ in range(7):
                    acc_h += Lf[i, a_, k_] * arg[k_]
                if a_ == 1:
                    acc_h += s_rate[i] * scale
                for k_ in range(4):
                    if fixed[i, k_]:
                        acc_h -= Jst[i, a_, k_] * fixed_rate[i, k_]
                rhs[a_] = acc_h
                for k_ in range(4):
                    free_k = (k_ != 2) and not fixed[i, k_]  # active: hip, knee, wheel
                    Jf[a_, k_] = Jst[i, a_, k_] if free_k else 0.0
            if touched:
                Jp = np.empty((4, 2))
                _pinv(Jf, Jp)
                for k_ in range(4):
                    if fixed[i, k_]:
                        qdot[i, k_] = fixed_rate[i, k_]
                    elif k_ != 2:
                        qdot[i, k_] = Jp[k_, 0] * rhs[0] + Jp[k_, 1] * rhs[1]
                    else:
                        qdot[i, k_] = 0.0
    limited_any = False
    for i in range(4):
        for j in range(2):
            limited_any = limited_any or fixed[i, j]
    if limited_any:  # the speed limits again, one factor for the whole command
        mxr = 0.0
        for i in range(4):
            for j in range(4):
                x = abs(qdot[i, j]) * inv_qmax[i, j]
                if x > mxr or x != x:
                    mxr = x
        extra = 1.0 / max(mxr, 1.0)
        for i in range(4):
            for j in range(4):
                qdot[i, j] *= extra
        scale = scale * extra
    return scale
