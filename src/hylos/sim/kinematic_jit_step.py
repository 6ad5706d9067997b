"""One kinematic step of one run, in plain floats for numba: the pieces of the compiled loop.

The same equations as the NumPy methods of :class:`hylos.sim.kinematic_step.KinematicStep`,
operation for operation: the leg chain of Hylos' closed form (Eq. B-1, B-5), the disk contacts
on the true terrain (paper slip 7, two normal passes warm-started from the previous step), the
least-squares support correction of (z, pitch, roll) with the three-wheel fallback, the
rolling twist of Eq. (7) by least squares and the pose integration with the Euler-rate map
inverted (Eq. A-2). :mod:`hylos.sim.kinematic_jit_batch` runs them over a batch,
:mod:`hylos.sim.kinematic_jit` compiles them. ``_height`` / ``_normal`` are the terrain
queries of :mod:`hylos.terrain.jit` (rebound to their compiled versions before compiling).
"""

from __future__ import annotations

import math

import numpy as np

from hylos.control.small_linalg import solve_into
from hylos.terrain.jit import terrain_height, terrain_normal

#: the terrain queries (hylos.terrain.jit), rebound to their compiled versions by the compiler.
_height = terrain_height
_normal = terrain_normal


def _solve_sym3(A, b, out):
    """x with A x = b for a symmetric 3 x 3 A by the adjugate (``_solve_sym3``), LU where the
    determinant is not safely away from 0."""
    a00, a01, a02 = A[0, 0], A[0, 1], A[0, 2]
    a11, a12, a22 = A[1, 1], A[1, 2], A[2, 2]
    c00 = a11 * a22 - a12 * a12
    c01 = a02 * a12 - a01 * a22
    c02 = a01 * a12 - a02 * a11
    det = a00 * c00 + a01 * c01 + a02 * c02
    norm2 = a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)
    scale = norm2 * math.sqrt(norm2)  # |A|^3 (a square root: ~20 ns less than a power)
    if not (math.isfinite(det) and math.isfinite(scale)):
        out[0] = out[1] = out[2] = np.nan  # a non-finite pose: the caller raises
        return
    if not abs(det) > 1e-10 * scale:
        solve_into(A, b, out)  # LU, as np.linalg.solve (no LAPACK: no SciPy)
        return
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    inv = 1.0 / det
    out[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) * inv
    out[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) * inv
    out[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv


def _chain_run(q, bi, M, hinge, leg_mass, total, pts, center, sigma, axis, anchor, com, full):
    """The leg chain of run bi (``_HylosStepChain``: Eq. B-1, B-5; each point coordinate c is
    ``M[i, 0, c] + cos a M[i, 1, c] + sin a M[i, 2, c] + cos(a+b) M[i, 3, c] +
    sin(a+b) M[i, 4, c]``, summed in that order): the wheel centres, the wheel axes and the
    centre of mass, and with ``full`` the joints' anchors and axes too (the simulator's velocity
    model reads them; the batched evaluation, :mod:`hylos.kinetostatics.evaluation_jit`, does
    not: it passes False, and computes 8 of the 15 coordinates per leg). ``pts`` (15,) is
    unused (the coordinates stay in registers)."""
    com[0] = com[1] = com[2] = 0.0
    for i in range(4):
        q0 = q[bi, i, 0]
        ab = q0 + q[bi, i, 1]
        c1, s1, c2, s2 = math.cos(q0), math.sin(q0), math.cos(ab), math.sin(ab)
        for c in range(6, 12):  # the wheel centre (6-8) and the leg's centre of mass (9-11)
            v = M[i, 0, c] + c1 * M[i, 1, c] + s1 * M[i, 2, c] + c2 * M[i, 3, c]
            v += s2 * M[i, 4, c]
            if c < 9:
                center[i, c - 6] = v
            else:
                com[c - 9] += leg_mass * v
        # the wheel axis before steering (12-14; 13 only for the joint axes)
        a0 = M[i, 0, 12] + c1 * M[i, 1, 12] + s1 * M[i, 2, 12] + c2 * M[i, 3, 12]
        a0 += s2 * M[i, 4, 12]
        a2 = M[i, 0, 14] + c1 * M[i, 1, 14] + s1 * M[i, 2, 14] + c2 * M[i, 3, 14]
        a2 += s2 * M[i, 4, 14]
        steer = q[bi, i, 2]
        if steer == 0.0:  # the usual case: cos, sin exactly (1, +-0) without the calls
            cg, sg = 1.0, steer
        else:
            cg, sg = math.cos(steer), math.sin(steer)
        sigma[i, 0] = -sg * a2
        sigma[i, 1] = cg
        sigma[i, 2] = -sg * -a0
        if full:
            for c in range(6):  # the hip (0-2) and knee (3-5) anchors
                v = M[i, 0, c] + c1 * M[i, 1, c] + s1 * M[i, 2, c] + c2 * M[i, 3, c]
                v += s2 * M[i, 4, c]
                anchor[i, c // 3, c % 3] = v
            a1 = M[i, 0, 13] + c1 * M[i, 1, 13] + s1 * M[i, 2, 13] + c2 * M[i, 3, 13]
            a1 += s2 * M[i, 4, 13]
            axis[i, 2, 0], axis[i, 2, 1], axis[i, 2, 2] = a0, a1, a2
            for c in range(3):
                axis[i, 0, c] = hinge[i, c]
                axis[i, 1, c] = hinge[i, c]
                anchor[i, 2, c] = center[i, c]
                anchor[i, 3, c] = center[i, c]
                axis[i, 3, c] = sigma[i, c]
    for c in range(3):
        com[c] /= total


def _contacts_run(
    pos, yaw, pitch, roll, bi, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
    R, n, nn, point, gap, r, n_p,
):  # fmt: skip
    """Disk contacts of run bi on the terrain (``KinematicSimulator._contacts``, paper slip 7);
    R (B, 3, 3), point, n (world), r, n_p (platform) (B, n, 3) and gap (B, n) out at row bi;
    last_n updated (exact model); nn (3,) is scratch."""
    ct, st = math.cos(yaw[bi]), math.sin(yaw[bi])
    cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
    cr, sr = math.cos(roll[bi]), math.sin(roll[bi])
    R00, R01, R02 = ct * cp, ct * sp * sr - st * cr, ct * sp * cr + st * sr
    R10, R11, R12 = st * cp, st * sp * sr + ct * cr, st * sp * cr - ct * sr
    R20, R21, R22 = -sp, cp * sr, cp * cr
    R[bi, 0, 0], R[bi, 0, 1], R[bi, 0, 2] = R00, R01, R02
    R[bi, 1, 0], R[bi, 1, 1], R[bi, 1, 2] = R10, R11, R12
    R[bi, 2, 0], R[bi, 2, 1], R[bi, 2, 2] = R20, R21, R22
    px, py, pz = pos[bi, 0], pos[bi, 1], pos[bi, 2]
    nw = center.shape[1]
    # two loops over the wheels, the same operations per wheel: each wheel's first normal
    # query, then its second disk pass and height query (on a heightfield the queries are
    # chains of dependent arithmetic; in separate loops the wheels' chains overlap). Between
    # them point[bi, i] holds the wheel centre, r[bi, i] its axis (world), n[bi, i] the normal.
    for i in range(nw):
        e0, e1, e2 = center[bi, i, 0], center[bi, i, 1], center[bi, i, 2]
        cw0 = px + (e0 * R00 + e1 * R01 + e2 * R02)
        cw1 = py + (e0 * R10 + e1 * R11 + e2 * R12)
        cw2 = pz + (e0 * R20 + e1 * R21 + e2 * R22)
        g0, g1, g2 = sigma[bi, i, 0], sigma[bi, i, 1], sigma[bi, i, 2]
        sw0 = g0 * R00 + g1 * R01 + g2 * R02
        sw1 = g0 * R10 + g1 * R11 + g2 * R12
        sw2 = g0 * R20 + g1 * R21 + g2 * R22
        rwi = rw[i]
        if paper_model:
            p0, p1 = cw0 - rwi * R02, cw1 - rwi * R12
        else:  # the first disk pass, on the previous step's normal
            n0, n1, n2 = last_n[bi, i, 0], last_n[bi, i, 1], last_n[bi, i, 2]
            d = n0 * sw0 + n1 * sw1 + n2 * sw2
            u0 = n0 - d * sw0
            u1 = n1 - d * sw1
            u2 = n2 - d * sw2
            un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            p0 = cw0 - rwi * u0 / un
            p1 = cw1 - rwi * u1 / un
        _normal(kind, tp, tk, tb, tdm, p0, p1, nn)
        n[bi, i, 0], n[bi, i, 1], n[bi, i, 2] = nn[0], nn[1], nn[2]
        point[bi, i, 0], point[bi, i, 1], point[bi, i, 2] = cw0, cw1, cw2
        r[bi, i, 0], r[bi, i, 1], r[bi, i, 2] = sw0, sw1, sw2
    for i in range(nw):
        cw0, cw1, cw2 = point[bi, i, 0], point[bi, i, 1], point[bi, i, 2]
        sw0, sw1, sw2 = r[bi, i, 0], r[bi, i, 1], r[bi, i, 2]
        n0, n1, n2 = n[bi, i, 0], n[bi, i, 1], n[bi, i, 2]
        rwi = rw[i]
        if paper_model:
            p0, p1, p2 = cw0 - rwi * R02, cw1 - rwi * R12, cw2 - rwi * R22
        else:  # the second pass, on the queried normal
            d = n0 * sw0 + n1 * sw1 + n2 * sw2
            u0 = n0 - d * sw0
            u1 = n1 - d * sw1
            u2 = n2 - d * sw2
            un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            p0 = cw0 - rwi * u0 / un
            p1 = cw1 - rwi * u1 / un
            p2 = cw2 - rwi * u2 / un
            last_n[bi, i, 0], last_n[bi, i, 1], last_n[bi, i, 2] = n0, n1, n2
        point[bi, i, 0], point[bi, i, 1], point[bi, i, 2] = p0, p1, p2
        h = _height(kind, tp, tk, tb, tdm, p0, p1)
        gap[bi, i] = n2 * (p2 - h)
        d0, d1, d2 = p0 - px, p1 - py, p2 - pz
        r[bi, i, 0] = d0 * R00 + d1 * R10 + d2 * R20
        r[bi, i, 1] = d0 * R01 + d1 * R11 + d2 * R21
        r[bi, i, 2] = d0 * R02 + d1 * R12 + d2 * R22
        n_p[bi, i, 0] = n0 * R00 + n1 * R10 + (n2 * R20)
        n_p[bi, i, 1] = n0 * R01 + n1 * R11 + (n2 * R21)
        n_p[bi, i, 2] = n0 * R02 + n1 * R12 + (n2 * R22)


def _normal_equations(Jg, nw, skip, JtJ, Jtg):
    """J^t J (3, 3) and J^t g (3,) of the support's rows i != skip (-1: all) from the products
    that ``_support_run`` keeps beside each row of J (Jg[i, 3:9] the upper triangle of
    J_i^t J_i, Jg[i, 9:12] J_i^t g_i): the sums, in row order, of ``np.matmul``'s products."""
    s00 = s01 = s02 = s11 = s12 = s22 = 0.0
    t0 = t1 = t2 = 0.0
    for i in range(nw):
        if i == skip:
            continue
        s00 += Jg[i, 3]
        s01 += Jg[i, 4]
        s02 += Jg[i, 5]
        s11 += Jg[i, 6]
        s12 += Jg[i, 7]
        s22 += Jg[i, 8]
        t0 += Jg[i, 9]
        t1 += Jg[i, 10]
        t2 += Jg[i, 11]
    JtJ[0, 0], JtJ[0, 1], JtJ[0, 2] = s00, s01, s02
    JtJ[1, 0], JtJ[1, 1], JtJ[1, 2] = s01, s11, s12
    JtJ[2, 0], JtJ[2, 1], JtJ[2, 2] = s02, s12, s22
    Jtg[0], Jtg[1], Jtg[2] = t0, t1, t2


def _row_added(sums, Jg, i):
    """The nine sums of :func:`_normal_equations` (J^t J's upper triangle, J^t g) with row i of
    Jg added."""
    return (
        sums[0] + Jg[i, 3], sums[1] + Jg[i, 4], sums[2] + Jg[i, 5], sums[3] + Jg[i, 6],
        sums[4] + Jg[i, 7], sums[5] + Jg[i, 8], sums[6] + Jg[i, 9], sums[7] + Jg[i, 10],
        sums[8] + Jg[i, 11],
    )  # fmt: skip


def _normal_equations_skip(Jg, nw, k, before, JtJ, Jtg):
    """:func:`_normal_equations` of the rows i != k from ``before``, the sums of the rows
    i < k (:func:`_row_added` in row order, from zeros): the same sums, in the same order,
    without adding the rows before k again for each k."""
    sums = before
    for i in range(k + 1, nw):
        sums = _row_added(sums, Jg, i)
    s00, s01, s02, s11, s12, s22, t0, t1, t2 = sums
    JtJ[0, 0], JtJ[0, 1], JtJ[0, 2] = s00, s01, s02
    JtJ[1, 0], JtJ[1, 1], JtJ[1, 2] = s01, s11, s12
    JtJ[2, 0], JtJ[2, 1], JtJ[2, 2] = s02, s12, s22
    Jtg[0], Jtg[1], Jtg[2] = t0, t1, t2


def _support_run(
    pos, yaw, pitch, bi, point, n, gap, com, R, tol, Jg, JtJ, Jtg, delta, pred, dk, pred_k,
    in_c, om, kept,
):  # fmt: skip
    """Support correction of run bi (``KinematicSimulator._support``): delta (B, 3), pred, in_c
    (B, n) out at row bi (the other arrays: the contacts at row bi; Jg .. kept scratch, Jg
    (n, 12): the gap Jacobian's rows and their products, :func:`_normal_equations`; dk: the
    more-wheel supports' solves; pred_k and kept: unused (the supports' predictions are formed
    for the dropped wheel and the chosen support only, the tripods' kept wheels by index
    arithmetic), left in the callers' signature)."""
    ct, st = math.cos(yaw[bi]), math.sin(yaw[bi])
    cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
    cy, sy = ct, st
    ap0, ap1, ap2 = -sy, cy, 0.0
    ar0, ar1, ar2 = cy * cp, sy * cp, -sp
    nw = point.shape[1]
    for i in range(nw):
        r0 = point[bi, i, 0] - pos[bi, 0]
        r1 = point[bi, i, 1] - pos[bi, 1]
        r2 = point[bi, i, 2] - pos[bi, 2]
        x0 = r1 * n[bi, i, 2] - r2 * n[bi, i, 1]  # rho x n
        x1 = r2 * n[bi, i, 0] - r0 * n[bi, i, 2]
        x2 = r0 * n[bi, i, 1] - r1 * n[bi, i, 0]
        j0 = Jg[i, 0] = n[bi, i, 2]
        j1 = Jg[i, 1] = x0 * ap0 + x1 * ap1 + x2 * ap2
        j2 = Jg[i, 2] = x0 * ar0 + x1 * ar1 + x2 * ar2
        g = gap[bi, i]  # the products of J^t J and J^t g, shared by the fit and the tripods
        Jg[i, 3], Jg[i, 4], Jg[i, 5] = j0 * j0, j0 * j1, j0 * j2
        Jg[i, 6], Jg[i, 7], Jg[i, 8] = j1 * j1, j1 * j2, j2 * j2
        Jg[i, 9], Jg[i, 10], Jg[i, 11] = j0 * g, j1 * g, j2 * g
    _normal_equations(Jg, nw, -1, JtJ, Jtg)
    _solve_sym3(JtJ, Jtg, om)
    worst = 0.0
    for a in range(3):
        delta[bi, a] = -om[a]
    for i in range(nw):
        pred[bi, i] = gap[bi, i] + (
            Jg[i, 0] * delta[bi, 0] + Jg[i, 1] * delta[bi, 1] + Jg[i, 2] * delta[bi, 2]
        )
        in_c[bi, i] = 1.0
        worst = max(worst, abs(pred[bi, i]))
    if worst > tol and nw >= 4:
        # support k drops wheel k; four wheels: keep the valid tripod whose COM vertical is
        # most inside, more wheels: the valid support with the lowest centre of mass
        cx = pos[bi, 0] + (
            com[bi, 0] * R[bi, 0, 0] + com[bi, 1] * R[bi, 0, 1] + com[bi, 2] * R[bi, 0, 2]
        )
        cyw = pos[bi, 1] + (
            com[bi, 0] * R[bi, 1, 0] + com[bi, 1] * R[bi, 1, 1] + com[bi, 2] * R[bi, 1, 2]
        )
        c0, c1 = cx - pos[bi, 0], cyw - pos[bi, 1]
        jc1 = ap0 * c1 - ap1 * c0  # (a_pitch x c)_z, (a_roll x c)_z: the COM height's rates
        jc2 = ar0 * c1 - ar1 * c0
        if nw == 4:
            _tripod_support(bi, point, gap, Jg, JtJ, Jtg, om, cx, cyw, delta, pred, in_c)
            return
        best = -1
        best_score = np.inf
        any_valid = False
        before = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0)  # the sums of the rows < k
        for k in range(nw):  # more wheels: the valid support with the lowest centre of mass
            _normal_equations_skip(Jg, nw, k, before, JtJ, Jtg)
            before = _row_added(before, Jg, k)
            _solve_sym3(JtJ, Jtg, om)
            d0, d1, d2 = -om[0], -om[1], -om[2]
            dk[k, 0], dk[k, 1], dk[k, 2] = d0, d1, d2
            # the dropped wheel's predicted gap decides (the others' only for the chosen one)
            valid = gap[bi, k] + (Jg[k, 0] * d0 + Jg[k, 1] * d1 + Jg[k, 2] * d2) >= -1e-7
            any_valid = any_valid or valid
            score = d0 + d1 * jc1 + d2 * jc2 if valid else np.inf
            if best < 0 or score < best_score:  # np.argmin: the first minimum
                best, best_score = k, score
        if any_valid:
            d0, d1, d2 = dk[best, 0], dk[best, 1], dk[best, 2]
            delta[bi, 0], delta[bi, 1], delta[bi, 2] = d0, d1, d2
            for i in range(nw):
                pred[bi, i] = gap[bi, i] + (Jg[i, 0] * d0 + Jg[i, 1] * d1 + Jg[i, 2] * d2)
                in_c[bi, i] = 0.0 if i == best else 1.0


def _tripod_score(bi, point, k, cx, cyw) -> float:
    """The smallest barycentric coordinate of the COM's vertical (cx, cyw) in the tripod that
    drops wheel k of run bi (its kept wheels k0 < k1 < k2, by index arithmetic rather than a
    scratch array): the four-wheel support's score (``_support``), which does not depend on
    the tripod's solve."""
    k0 = 1 if k == 0 else 0
    k1 = 2 if k <= 1 else 1
    k2 = 2 if k == 3 else 3
    ax_, ay_ = point[bi, k0, 0], point[bi, k0, 1]
    bx_, by_ = point[bi, k1, 0], point[bi, k1, 1]
    cx_, cy_ = point[bi, k2, 0], point[bi, k2, 1]
    area = (bx_ - ax_) * (cy_ - ay_) - (by_ - ay_) * (cx_ - ax_)
    if not abs(area) > 1e-12:
        area = 1e-12
    la = ((bx_ - cx) * (cy_ - cyw) - (by_ - cyw) * (cx_ - cx)) / area
    lb = ((cx_ - cx) * (ay_ - cyw) - (cy_ - cyw) * (ax_ - cx)) / area
    lc = 1.0 - la - lb
    return min(la, min(lb, lc))


def _tripod_support(bi, point, gap, Jg, JtJ, Jtg, om, cx, cyw, delta, pred, in_c):
    """Four wheels, the fit leaving a gap above the tolerance: of the valid tripods (the dropped
    wheel's predicted gap >= -1e-7) the one whose COM vertical is most inside (np.argmax over
    the scores: the first maximum), delta, pred and in_c at row bi; the fit kept if none is
    valid. The tripods are solved in the order of their scores (which do not depend on the
    solves) until a valid one: the same choice, the same arithmetic for it, as solving all
    four (on rough ground one solve instead of four at ~95% of the steps, measured). Only the
    dropped wheel's prediction is formed before the choice (the others' after it, the same
    sums)."""
    s0 = _tripod_score(bi, point, 0, cx, cyw)
    s1 = _tripod_score(bi, point, 1, cx, cyw)
    s2 = _tripod_score(bi, point, 2, cx, cyw)
    s3 = _tripod_score(bi, point, 3, cx, cyw)
    tried = 0  # a bit per tripod solved
    for _ in range(4):
        # the best score not tried yet; ties: the lowest index
        k = -1
        best_score = -np.inf
        if tried & 1 == 0:
            k, best_score = 0, s0
        if tried & 2 == 0 and (k < 0 or s1 > best_score):
            k, best_score = 1, s1
        if tried & 4 == 0 and (k < 0 or s2 > best_score):
            k, best_score = 2, s2
        if tried & 8 == 0 and (k < 0 or s3 > best_score):
            k = 3
        tried |= 1 << k
        _normal_equations(Jg, 4, k, JtJ, Jtg)
        _solve_sym3(JtJ, Jtg, om)
        d0, d1, d2 = -om[0], -om[1], -om[2]
        if gap[bi, k] + (Jg[k, 0] * d0 + Jg[k, 1] * d1 + Jg[k, 2] * d2) >= -1e-7:  # valid
            delta[bi, 0], delta[bi, 1], delta[bi, 2] = d0, d1, d2
            for i in range(4):
                pred[bi, i] = gap[bi, i] + (Jg[i, 0] * d0 + Jg[i, 1] * d1 + Jg[i, 2] * d2)
                in_c[bi, i] = 0.0 if i == k else 1.0
            return


def _step_run(
    q, pos, yaw, pitch, roll, bi, qdot_cmd, steer_cmd, dt, r, axis, anchor, in_c, delta, R,
    steer_rate, steer_slot, slide, q_lower, q_upper, qdot, u, K, rhs, om,
):  # fmt: skip
    """Applied joint rates, rolling twist (Eq. 7) and pose integration (Eq. A-2 inverted) of run
    bi (``KinematicSimulator._step``; the contacts, support and qdot (B, n, k) at row bi);
    False if the pose became non-finite."""
    cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
    cr, sr = math.cos(roll[bi]), math.sin(roll[bi])
    n, nj = q.shape[1], q.shape[2]
    for i in range(n):
        for j in range(nj):
            qdot[bi, i, j] = qdot_cmd[bi, i, j]
        js = steer_slot[i]
        if js >= 0:  # the steering moves towards its command at its speed limit
            cur = q[bi, i, js]
            lim = steer_rate[i] * dt
            qdot[bi, i, js] = min(max(steer_cmd[bi, i] - cur, -lim), lim) / dt
    for i in range(n):
        for c in range(3):
            u[i, c] = 0.0
        for j in range(nj):
            a0, a1, a2 = axis[bi, i, j, 0], axis[bi, i, j, 1], axis[bi, i, j, 2]
            if slide[i, j]:  # a slide moves the contact along its axis
                u[i, 0] += qdot[bi, i, j] * a0
                u[i, 1] += qdot[bi, i, j] * a1
                u[i, 2] += qdot[bi, i, j] * a2
                continue
            l0 = r[bi, i, 0] - anchor[bi, i, j, 0]
            l1 = r[bi, i, 1] - anchor[bi, i, j, 1]
            l2 = r[bi, i, 2] - anchor[bi, i, j, 2]
            u[i, 0] += qdot[bi, i, j] * (a1 * l2 - a2 * l1)
            u[i, 1] += qdot[bi, i, j] * (a2 * l0 - a0 * l2)
            u[i, 2] += qdot[bi, i, j] * (a0 * l1 - a1 * l0)
    W = 0.0
    s0 = s1 = s2 = 0.0
    b10 = b11 = b12 = 0.0
    b20 = b21 = b22 = 0.0
    for a in range(3):
        for b_ in range(3):
            K[a, b_] = 0.0
    for i in range(n):
        w = in_c[bi, i]
        W += w
        w0, w1, w2 = w * r[bi, i, 0], w * r[bi, i, 1], w * r[bi, i, 2]
        s0 += w0
        s1 += w1
        s2 += w2
        for a in range(3):
            wa = w * r[bi, i, a]
            for b_ in range(3):
                K[a, b_] -= wa * r[bi, i, b_]  # -rr
        b10 -= w * u[i, 0]
        b11 -= w * u[i, 1]
        b12 -= w * u[i, 2]
        b20 -= w1 * u[i, 2] - w2 * u[i, 1]
        b21 -= w2 * u[i, 0] - w0 * u[i, 2]
        b22 -= w0 * u[i, 1] - w1 * u[i, 0]
    iW = 1.0 / W
    r2 = -(K[0, 0] + K[1, 1] + K[2, 2])
    sv = (s0, s1, s2)
    for a in range(3):
        for b_ in range(3):
            K[a, b_] = sv[a] * sv[b_] * iW + K[a, b_]
    diag = r2 - (s0 * s0 + s1 * s1 + s2 * s2) * iW
    for a in range(3):
        K[a, a] += diag
    rhs[0] = b20 - (s1 * b12 - s2 * b11) * iW
    rhs[1] = b21 - (s2 * b10 - s0 * b12) * iW
    rhs[2] = b22 - (s0 * b11 - s1 * b10) * iW
    _solve_sym3(K, rhs, om)
    v0 = (b10 + (s1 * om[2] - s2 * om[1])) * iW
    v1 = (b11 + (s2 * om[0] - s0 * om[2])) * iW
    v2 = (b12 + (s0 * om[1] - s1 * om[0])) * iW
    wx, wy, wz = om[0], om[1], om[2]
    yaw_rate = (sr * wy + cr * wz) / cp
    roll_rate = wx + sp * yaw_rate
    pitch_rate = cr * wy - sr * wz
    for a in range(3):
        pos[bi, a] += (R[bi, a, 0] * v0 + R[bi, a, 1] * v1 + R[bi, a, 2] * v2) * dt
    pos[bi, 2] += delta[bi, 0]
    for i in range(n):
        for j in range(nj):
            x = q[bi, i, j] + qdot[bi, i, j] * dt
            q[bi, i, j] = min(max(x, q_lower[i, j]), q_upper[i, j])
    yaw[bi] = yaw[bi] + yaw_rate * dt
    pitch[bi] = pitch[bi] + delta[bi, 1] + pitch_rate * dt
    roll[bi] = roll[bi] + delta[bi, 2] + roll_rate * dt
    if not (math.isfinite(pos[bi, 0]) and math.isfinite(pos[bi, 1]) and math.isfinite(pos[bi, 2])):
        return False
    return True
