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
    scale = (a00 * a00 + a11 * a11 + a22 * a22 + 2.0 * (a01 * a01 + a02 * a02 + a12 * a12)) ** 1.5
    if not (math.isfinite(det) and math.isfinite(scale)):
        out[0] = out[1] = out[2] = np.nan  # a non-finite pose: the caller raises
        return
    if not abs(det) > 1e-10 * scale:
        x = np.linalg.solve(A, b)
        out[0], out[1], out[2] = x[0], x[1], x[2]
        return
    c11 = a00 * a22 - a02 * a02
    c12 = a01 * a02 - a00 * a12
    c22 = a00 * a11 - a01 * a01
    inv = 1.0 / det
    out[0] = (c00 * b[0] + c01 * b[1] + c02 * b[2]) * inv
    out[1] = (c01 * b[0] + c11 * b[1] + c12 * b[2]) * inv
    out[2] = (c02 * b[0] + c12 * b[1] + c22 * b[2]) * inv


def _chain_run(q, bi, M, hinge, leg_mass, total, pts, center, sigma, axis, anchor, com):
    """The leg chain of run bi (``_HylosStepChain``: Eq. B-1, B-5; points linear in
    1, cos a, sin a, cos(a+b), sin(a+b))."""
    com[0] = com[1] = com[2] = 0.0
    for i in range(4):
        q0 = q[bi, i, 0]
        ab = q0 + q[bi, i, 1]
        basis = (1.0, math.cos(q0), math.sin(q0), math.cos(ab), math.sin(ab))
        pts[:] = 0.0
        for m in range(5):
            for c in range(15):
                pts[c] += basis[m] * M[i, m, c]
        cg, sg = math.cos(q[bi, i, 2]), math.sin(q[bi, i, 2])
        for c in range(3):
            center[i, c] = pts[6 + c]
            axis[i, 0, c] = hinge[i, c]
            axis[i, 1, c] = hinge[i, c]
            axis[i, 2, c] = pts[12 + c]
            anchor[i, 0, c] = pts[c]
            anchor[i, 1, c] = pts[3 + c]
            anchor[i, 2, c] = pts[6 + c]
            anchor[i, 3, c] = pts[6 + c]
            com[c] += leg_mass * pts[9 + c]
        sigma[i, 0] = -sg * pts[14]
        sigma[i, 1] = cg
        sigma[i, 2] = -sg * -pts[12]
        for c in range(3):
            axis[i, 3, c] = sigma[i, c]
    for c in range(3):
        com[c] /= total


def _contacts_run(
    pos,
    yaw,
    pitch,
    roll,
    bi,
    center,
    sigma,
    last_n,
    rw,
    paper_model,
    kind,
    tp,
    tk,
    tb,
    tdm,
    R,
    cw,
    sw,
    n,
    nn,
    point,
    gap,
    r,
):
    """Disk contacts of run bi on the terrain (``KinematicSimulator._contacts``, paper slip 7);
    R, point, n (world), gap and r (platform) out; last_n updated (exact model)."""
    ct, st = math.cos(yaw[bi]), math.sin(yaw[bi])
    cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
    cr, sr = math.cos(roll[bi]), math.sin(roll[bi])
    R[0, 0], R[0, 1], R[0, 2] = ct * cp, ct * sp * sr - st * cr, ct * sp * cr + st * sr
    R[1, 0], R[1, 1], R[1, 2] = st * cp, st * sp * sr + ct * cr, st * sp * cr - ct * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
    for i in range(center.shape[0]):
        for a in range(3):
            cw[i, a] = pos[bi, a] + (
                center[i, 0] * R[a, 0] + center[i, 1] * R[a, 1] + center[i, 2] * R[a, 2]
            )
            sw[i, a] = sigma[i, 0] * R[a, 0] + sigma[i, 1] * R[a, 1] + sigma[i, 2] * R[a, 2]
        if paper_model:
            for a in range(3):
                point[i, a] = cw[i, a] - rw[i] * R[a, 2]
            _normal(kind, tp, tk, tb, tdm, point[i, 0], point[i, 1], nn)
            n[i, 0], n[i, 1], n[i, 2] = nn[0], nn[1], nn[2]
        else:
            n[i, 0], n[i, 1], n[i, 2] = last_n[bi, i, 0], last_n[bi, i, 1], last_n[bi, i, 2]
            for p_ in range(2):
                d = n[i, 0] * sw[i, 0] + n[i, 1] * sw[i, 1] + n[i, 2] * sw[i, 2]
                u0 = n[i, 0] - d * sw[i, 0]
                u1 = n[i, 1] - d * sw[i, 1]
                u2 = n[i, 2] - d * sw[i, 2]
                un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
                point[i, 0] = cw[i, 0] - rw[i] * u0 / un
                point[i, 1] = cw[i, 1] - rw[i] * u1 / un
                point[i, 2] = cw[i, 2] - rw[i] * u2 / un
                if p_ == 0:
                    _normal(kind, tp, tk, tb, tdm, point[i, 0], point[i, 1], nn)
                    n[i, 0], n[i, 1], n[i, 2] = nn[0], nn[1], nn[2]
            last_n[bi, i, 0], last_n[bi, i, 1], last_n[bi, i, 2] = n[i, 0], n[i, 1], n[i, 2]
        h = _height(kind, tp, tk, tb, tdm, point[i, 0], point[i, 1])
        gap[i] = n[i, 2] * (point[i, 2] - h)
        d0, d1, d2 = (
            point[i, 0] - pos[bi, 0],
            point[i, 1] - pos[bi, 1],
            point[i, 2] - pos[bi, 2],
        )
        for c in range(3):
            r[i, c] = d0 * R[0, c] + d1 * R[1, c] + d2 * R[2, c]


def _support_run(
    pos,
    yaw,
    pitch,
    bi,
    point,
    n,
    gap,
    com,
    R,
    tol,
    Jg,
    JtJ,
    Jtg,
    delta,
    pred,
    dk,
    pred_k,
    in_c,
    om,
    kept,
):
    """Support correction of run bi (``KinematicSimulator._support``); delta, pred, in_c out."""
    ct, st = math.cos(yaw[bi]), math.sin(yaw[bi])
    cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
    cy, sy = ct, st
    ap0, ap1, ap2 = -sy, cy, 0.0
    ar0, ar1, ar2 = cy * cp, sy * cp, -sp
    nw = point.shape[0]
    for i in range(nw):
        r0 = point[i, 0] - pos[bi, 0]
        r1 = point[i, 1] - pos[bi, 1]
        r2 = point[i, 2] - pos[bi, 2]
        x0 = r1 * n[i, 2] - r2 * n[i, 1]  # rho x n
        x1 = r2 * n[i, 0] - r0 * n[i, 2]
        x2 = r0 * n[i, 1] - r1 * n[i, 0]
        Jg[i, 0] = n[i, 2]
        Jg[i, 1] = x0 * ap0 + x1 * ap1 + x2 * ap2
        Jg[i, 2] = x0 * ar0 + x1 * ar1 + x2 * ar2
    for a in range(3):
        Jtg[a] = 0.0
        for b_ in range(3):
            JtJ[a, b_] = 0.0
        for i in range(nw):
            Jtg[a] += Jg[i, a] * gap[i]
            for b_ in range(3):
                JtJ[a, b_] += Jg[i, a] * Jg[i, b_]
    _solve_sym3(JtJ, Jtg, delta)
    worst = 0.0
    for a in range(3):
        delta[a] = -delta[a]
    for i in range(nw):
        pred[i] = gap[i] + (Jg[i, 0] * delta[0] + Jg[i, 1] * delta[1] + Jg[i, 2] * delta[2])
        in_c[i] = 1.0
        worst = max(worst, abs(pred[i]))
    if worst > tol and nw >= 4:
        # support k drops wheel k; four wheels: keep the valid tripod whose COM vertical is
        # most inside, more wheels: the valid support with the lowest centre of mass
        cx = pos[bi, 0] + (com[0] * R[0, 0] + com[1] * R[0, 1] + com[2] * R[0, 2])
        cyw = pos[bi, 1] + (com[0] * R[1, 0] + com[1] * R[1, 1] + com[2] * R[1, 2])
        c0, c1 = cx - pos[bi, 0], cyw - pos[bi, 1]
        jc1 = ap0 * c1 - ap1 * c0  # (a_pitch x c)_z, (a_roll x c)_z: the COM height's rates
        jc2 = ar0 * c1 - ar1 * c0
        best = -1
        best_score = -np.inf if nw == 4 else np.inf
        for k in range(nw):
            for a in range(3):
                Jtg[a] = 0.0
                for b_ in range(3):
                    JtJ[a, b_] = 0.0
                for i in range(nw):
                    if i != k:
                        Jtg[a] += Jg[i, a] * gap[i]
                        for b_ in range(3):
                            JtJ[a, b_] += Jg[i, a] * Jg[i, b_]
            _solve_sym3(JtJ, Jtg, om)
            for a in range(3):
                dk[k, a] = -om[a]
            for i in range(nw):
                pred_k[k, i] = gap[i] + (
                    Jg[i, 0] * dk[k, 0] + Jg[i, 1] * dk[k, 1] + Jg[i, 2] * dk[k, 2]
                )
            valid = pred_k[k, k] >= -1e-7
            if nw != 4:  # lowest COM: np.argmin, the first minimum
                score = dk[k, 0] + dk[k, 1] * jc1 + dk[k, 2] * jc2 if valid else np.inf
                if best < 0 or score < best_score:
                    best, best_score = k, score
                continue
            # barycentric coordinates of the COM in the tripod (kept wheels in order)
            m = 0
            for j in range(4):
                if j != k:
                    kept[m] = j
                    m += 1
            ax_, ay_ = point[kept[0], 0], point[kept[0], 1]
            bx_, by_ = point[kept[1], 0], point[kept[1], 1]
            cx_, cy_ = point[kept[2], 0], point[kept[2], 1]
            area = (bx_ - ax_) * (cy_ - ay_) - (by_ - ay_) * (cx_ - ax_)
            if not abs(area) > 1e-12:
                area = 1e-12
            la = ((bx_ - cx) * (cy_ - cyw) - (by_ - cyw) * (cx_ - cx)) / area
            lb = ((cx_ - cx) * (ay_ - cyw) - (cy_ - cyw) * (ax_ - cx)) / area
            lc = 1.0 - la - lb
            score = min(la, min(lb, lc)) if valid else -np.inf
            if best < 0 or score > best_score:  # np.argmax: the first maximum
                best, best_score = k, score
        any_valid = False
        for k in range(nw):
            any_valid = any_valid or pred_k[k, k] >= -1e-7
        if any_valid:
            for a in range(3):
                delta[a] = dk[best, a]
            for i in range(nw):
                pred[i] = pred_k[best, i]
                in_c[i] = 0.0 if i == best else 1.0


def _step_run(
    q,
    pos,
    yaw,
    pitch,
    roll,
    bi,
    qdot_cmd,
    steer_cmd,
    dt,
    r,
    axis,
    anchor,
    in_c,
    delta,
    R,
    steer_rate,
    steer_slot,
    slide,
    q_lower,
    q_upper,
    qdot,
    u,
    K,
    rhs,
    om,
):
    """Applied joint rates, rolling twist (Eq. 7) and pose integration (Eq. A-2 inverted) of run
    bi (``KinematicSimulator._step``); False if the pose became non-finite."""
    cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
    cr, sr = math.cos(roll[bi]), math.sin(roll[bi])
    n, nj = q.shape[1], q.shape[2]
    for i in range(n):
        for j in range(nj):
            qdot[i, j] = qdot_cmd[bi, i, j]
        js = steer_slot[i]
        if js >= 0:  # the steering moves towards its command at its speed limit
            cur = q[bi, i, js]
            lim = steer_rate[i] * dt
            qdot[i, js] = min(max(steer_cmd[bi, i] - cur, -lim), lim) / dt
    for i in range(n):
        for c in range(3):
            u[i, c] = 0.0
        for j in range(nj):
            a0, a1, a2 = axis[i, j, 0], axis[i, j, 1], axis[i, j, 2]
            if slide[i, j]:  # a slide moves the contact along its axis
                u[i, 0] += qdot[i, j] * a0
                u[i, 1] += qdot[i, j] * a1
                u[i, 2] += qdot[i, j] * a2
                continue
            l0 = r[i, 0] - anchor[i, j, 0]
            l1 = r[i, 1] - anchor[i, j, 1]
            l2 = r[i, 2] - anchor[i, j, 2]
            u[i, 0] += qdot[i, j] * (a1 * l2 - a2 * l1)
            u[i, 1] += qdot[i, j] * (a2 * l0 - a0 * l2)
            u[i, 2] += qdot[i, j] * (a0 * l1 - a1 * l0)
    W = 0.0
    s0 = s1 = s2 = 0.0
    b10 = b11 = b12 = 0.0
    b20 = b21 = b22 = 0.0
    for a in range(3):
        for b_ in range(3):
            K[a, b_] = 0.0
    for i in range(n):
        w = in_c[i]
        W += w
        w0, w1, w2 = w * r[i, 0], w * r[i, 1], w * r[i, 2]
        s0 += w0
        s1 += w1
        s2 += w2
        for a in range(3):
            wa = w * r[i, a]
            for b_ in range(3):
                K[a, b_] -= wa * r[i, b_]  # -rr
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
        pos[bi, a] += (R[a, 0] * v0 + R[a, 1] * v1 + R[a, 2] * v2) * dt
    pos[bi, 2] += delta[0]
    for i in range(n):
        for j in range(nj):
            x = q[bi, i, j] + qdot[i, j] * dt
            q[bi, i, j] = min(max(x, q_lower[i, j]), q_upper[i, j])
    yaw[bi] = yaw[bi] + yaw_rate * dt
    pitch[bi] = pitch[bi] + delta[1] + pitch_rate * dt
    roll[bi] = roll[bi] + delta[2] + roll_rate * dt
    if not (math.isfinite(pos[bi, 0]) and math.isfinite(pos[bi, 1]) and math.isfinite(pos[bi, 2])):
        return False
    return True
