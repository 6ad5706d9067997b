"""The inverse velocity model for any vehicle whose legs are a tree of hinges and slides, compiled.

:func:`hylos.control.inverse_velocity.posture_inverse_velocity` is the readable reference; this
module computes the same quantities for one configuration per run in loops that numba compiles
(:func:`tree_inverse_run`), on the plain arrays of :mod:`hylos.model.kinematic_tree` (the chain
is evaluated by :func:`~hylos.model.kinematic_tree.tree_chain_run`, not by MuJoCo). Per run and
per pass of the steering fixed point, exactly as the reference:

1. the chain at q; the disk contacts r_i = C_i - r_w u_i on the given normals (paper slip 7),
   frames (t, l, n) with t = sigma x n / |sigma x n|;
2. J*_i and L*_i of Eq. (21) over the active slots (posture joints and wheel), M_i = (J*_i)^+
   L*_i (Eq. 22) by the SVD (one-sided Jacobi, :mod:`hylos.control.small_svd`: LAPACK's was
   most of the kernel's time), the minimum-norm pseudo-inverse, or damped least squares where
   the condition number exceeds ``cond_max`` (flagged);
3. Eq. (27) with v_z from Eq. (26) or the exact z_g model (Eq. 25), the load-balancing normal
   rates s_i (qdot_i gains N_i s_i);
4. the Eq. (19) residual sigma_i . v'_i and the generic steering update (Rodrigues rotation of
   sigma about the steering axis, the root nearest the current angle), then secant steps.

Each run stops its fixed point when its own residuals are below ``tol`` (the reference decides
for the whole batch; with one run they are the same). The kernel returns :data:`FALLBACK` where
the reference raises (a wheel axis along its normal, a singular leg with ``singular="raise"``,
a non-finite result): the caller then runs the reference, which raises the named error.
Tested equal to the reference to 1e-9 (tests/test_jit_tree.py);
:class:`hylos.control.tree_solver.TreeInverseVelocity` is the controller's front-end.
"""

from __future__ import annotations

import math

import numpy as np

from hylos.control.inverse_velocity import STEERING_HOLD_SPEED
from hylos.control.small_svd import svd_rows_into
from hylos.geometry.plane_fit import plane_normal_into
from hylos.kinetostatics.contact import disk_point_into
from hylos.model.kinematic_tree import tree_chain_run

#: kernel status: the results are complete.
OK = 0
#: kernel status: the reference must decide (module docstring).
FALLBACK = 1

#: any vehicle's chain, the plane fit, the disk contact and the small SVD, rebound to their
#: compiled versions by _compile.
_chain = tree_chain_run
_svd = svd_rows_into
_plane_normal = plane_normal_into
_disk_point = disk_point_into


def _wrap(x: float) -> float:
    """x in [-pi, pi) (the reference's ``(x + pi) % (2 pi) - pi``)."""
    return (x + math.pi) % (2.0 * math.pi) - math.pi


def _closest_branch(gamma: float, current: float) -> float:
    """Of gamma - pi, gamma, gamma + pi the first nearest to ``current`` (``_closest_branch``)."""
    best = gamma - math.pi
    dist = abs(best - current)
    for c in (gamma, gamma + math.pi):
        if abs(c - current) < dist:
            best, dist = c, abs(c - current)
    return best


def secant_steering(current: float, f: float, f_old: float, g_old: float, g: float) -> float:
    """The secant step on the Eq. (19) residual f(gamma) = 0 from the previous pass (f_old at
    g_old) to the current angle (f at ``current``), where it is defined and moves less than
    0.5 rad; else ``g`` (the fixed-point angle). The reference's ``_solve`` step, per leg."""
    df = f - f_old
    dg = current - g_old
    if abs(df) > 1e-14 and abs(dg) > 1e-14:
        sec = current - f * (dg / df)
        if abs(sec - current) < 0.5:
            return sec
    return g


def contact_frame_into(s, n, out) -> bool:
    """Rows (t, l, n) of a contact frame into ``out`` (3, 3): t = sigma x n / |sigma x n|,
    l = n x t (:func:`~hylos.kinetostatics.contact.contact_frames`); False where
    |sigma x n| < 1e-9 (a wheel lying flat: the reference raises)."""
    s0, s1, s2 = s[0], s[1], s[2]
    n0, n1, n2 = n[0], n[1], n[2]
    t0, t1, t2 = s1 * n2 - s2 * n1, s2 * n0 - s0 * n2, s0 * n1 - s1 * n0
    tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    if tn < 1e-9:
        return False
    t0, t1, t2 = t0 / tn, t1 / tn, t2 / tn
    out[0, 0], out[0, 1], out[0, 2] = t0, t1, t2
    out[1, 0], out[1, 1], out[1, 2] = n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0
    out[2, 0], out[2, 1], out[2, 2] = n0, n1, n2
    return True


def lateral_hold_into(qdot, s, Vt, ccols, posture, rate) -> None:
    """:func:`hylos.control.leg_corrections.lateral_hold` for one leg, in place on qdot (k,):
    ``qdot += N c (ydot - c . qdot) / (c . N c)`` with c the posture joints' lateral centre
    columns (ccols (k, 3), posture (k,)), ``N = I - V V^t`` over the right singular vectors of
    J*_i (its thin SVD's values s (3,), descending, and rows Vt (3, k),
    :func:`hylos.control.small_svd.svd_rows_into`) whose singular values exceed NumPy pinv's
    cutoff (1e-15 s_max: the plain pseudo-inverse's null space, also where Eq. 22 was damped);
    ``rate`` the asked ydot [m/s]. Unchanged where the null space has no lateral component
    (``c . N c <= 1e-6 |c|^2``)."""
    k = qdot.shape[0]
    cut = 1e-15 * s[0]
    nc = np.empty(k)
    for j in range(k):
        nc[j] = ccols[j, 1] if posture[j] else 0.0
    cy = nc.copy()
    for e in range(s.shape[0]):
        if s[e] > cut:
            d = 0.0
            for j in range(k):
                d += Vt[e, j] * cy[j]
            for j in range(k):
                nc[j] -= Vt[e, j] * d
    den = 0.0
    cc = 0.0
    y0 = 0.0
    for j in range(k):
        den += cy[j] * nc[j]
        cc += cy[j] * cy[j]
        y0 += cy[j] * qdot[j]
    if den > 1e-6 * cc and den > 0.0:
        g = (rate - y0) / den
        for j in range(k):
            qdot[j] += nc[j] * g


#: the secant step, the contact frame and the lateral hold, rebound to their compiled versions
#: by _compile.
_secant = secant_steering
_frame = contact_frame_into
_lateral = lateral_hold_into


def _priority_inverse(J, posture, active, damped, lam, G, B, s, U, Vt, W, V) -> None:
    """G (k, 3) = the rolling-priority inverse of one leg's J* (3, k) (compiled twin of
    :func:`hylos.control.leg_inverse.rolling_priority_inverse`): the posture columns take rows n
    and x (minimum norm, damped least squares ``s / (s^2 + lam^2)`` if ``damped``), the wheel
    column (active, not posture) the t row given them. B (2, k), s (2,), U (2, 2), Vt (2, k),
    W (k, 2), V (2, 2): scratch (the posture block and its SVD, ``small_svd``)."""
    k = J.shape[1]
    n_posture = 0
    for j in range(k):
        B[0, j] = B[1, j] = 0.0
        if posture[j]:
            n_posture += 1
            B[0, j] = J[1, j]
            B[1, j] = J[2, j]
    _svd(B, s, U, Vt, W, V)
    rank = min(2, n_posture)
    for j in range(k):
        G[j, 0] = 0.0
        for c in range(2):
            acc = 0.0
            for e in range(s.shape[0]):
                if e < rank:
                    if damped:
                        d = s[e] * s[e] + lam * lam  # 0 only at s = 0, lam = 0: no motion
                        inv = s[e] / d if d > 0 else 0.0
                    else:
                        inv = 1.0 / s[e] if s[e] > 0 else 0.0
                    acc += Vt[e, j] * inv * U[c, e]
            G[j, 1 + c] = acc
    # the wheel: c_w . (I - J_P G_P) / |c_w|^2
    cw0 = cw1 = cw2 = 0.0
    for j in range(k):
        if active[j] and not posture[j]:
            cw0 += J[0, j]
            cw1 += J[1, j]
            cw2 += J[2, j]
    norm2 = cw0 * cw0 + cw1 * cw1 + cw2 * cw2
    if norm2 <= 0.0:
        return
    for c in range(3):
        # row c of (I - J_P G_P), dotted with c_w
        acc = cw0 if c == 0 else (cw1 if c == 1 else cw2)
        for r in range(3):
            cr = cw0 if r == 0 else (cw1 if r == 1 else cw2)
            jg = 0.0
            for j in range(k):
                if posture[j]:
                    jg += J[r, j] * G[j, c]
            acc -= cr * jg
        w = acc / norm2
        for j in range(k):
            if active[j] and not posture[j]:
                G[j, c] += w


def inverse_work(n, k, nb):
    """Scratch arrays of :func:`tree_inverse_run` for n legs of k slots and a tree of nb bodies:
    the chain's (X, Rw, acc, center, sigma, axis, anchor, com), the contacts' and Eq. (21)'s
    (nrm, cols, ccols, G), the steering fixed point's (f, f_prev, g_prev, gam, vprime, Cc), the
    active slots per leg, and the SVDs' (J*_i's: sJ, UJ, VtJ, WJ, VJ; the posture block's: sB,
    sS, sU, sVt, sW, sV; :mod:`hylos.control.small_svd`)."""
    return (
        np.empty((nb, 3)), np.empty((nb, 3, 3)), np.empty((nb, 3)), np.empty((n, 3)),
        np.empty((n, 3)), np.empty((n, k, 3)), np.empty((n, k, 3)), np.empty(3),
        np.empty((n, 3)), np.empty((n, k, 3)), np.empty((n, k, 3)), np.empty((k, 3)),
        np.empty(n), np.empty(n), np.empty(n), np.empty(n), np.empty((n, 3)), np.empty(n),
        np.zeros(n, dtype=np.int64),
        np.empty((n, 3)), np.empty((3, 3)), np.empty((n, 3, k)), np.empty((k, 3)),
        np.empty((3, 3)),
        np.empty((2, k)), np.empty(2), np.empty((2, 2)), np.empty((2, k)), np.empty((k, 2)),
        np.empty((2, 2)),
    )  # fmt: skip


def tree_inverse_run(
    q, pdot, v_t, pitch, roll, normals, s_rate, lat_rate, use_lateral, t_i, t_f, j_i, j_f, wheel,
    active, posture, steer_slot, has_steer, slide, rw,
    zg_exact, contact_drift, singular_raise, iterations, tol, cond_max, damping,
    qdot_out, q_out, v_p_out, xdot_out, r_out, frame_out, cond_out, damped_out, resid_out,
    J_out, L_out, M_out, N_out, work,
) -> int:  # fmt: skip
    """Eq. (27), (22), (19)/(23) for one run (module docstring); returns :data:`OK` or
    :data:`FALLBACK`. Units: rad, m, s; platform frame; ``work`` the scratch arrays of
    :func:`inverse_work` (allocated once per batch: ~30 allocations were ~10% of a pass).

    Inputs: q (n, k) joints; pdot (3 + n,) posture rate; v_t (3,) (v_x, v_y, yaw rate); pitch,
    roll [rad]; normals (n, 3) contact normals (any length > 0); s_rate (n,) normal rates
    [m/s]; lat_rate (n,) the lateral wheel-centre rates of
    :func:`~hylos.control.leg_corrections.lateral_hold`, applied before v'_i where
    ``use_lateral`` [m/s]; the tree arrays of
    :func:`~hylos.model.kinematic_tree.kinematic_tree`; active, posture (n, k) bool; steer_slot
    (n,) the steering slot (the reference's argmax: 0 on a leg without steering), has_steer
    (n,) bool; slide (n, k) bool; rw (n,) wheel radii [m].
    Outputs: the fields of :class:`~hylos.control.inverse_velocity.InverseVelocity` for one
    run: qdot_out, q_out (n, k), v_p_out (6,), xdot_out (n,), r_out (n, 3), frame_out
    (n, 3, 3), cond_out (n,), damped_out (n,) bool, resid_out (n,), J_out (n, 3, k), L_out
    (n, 3, 7), M_out (n, k, 7), N_out (n, k).
    """
    n, k = q.shape[0], q.shape[1]
    X, Rw, acc, center, sigma, axis, anchor, com, nrm, cols, ccols, G = work[:12]
    f, f_prev, g_prev, gam, vprime, Cc, n_active = work[12:19]
    sJ, UJ, VtJ, WJ, VJ, sB, sS, sU, sVt, sW, sV = work[19:]
    for i in range(n):
        n_active[i] = 0
    for i in range(n):
        for j in range(k):
            q_out[i, j] = q[i, j]
            if active[i, j]:
                n_active[i] += 1
        nn = math.sqrt(normals[i, 0] ** 2 + normals[i, 1] ** 2 + normals[i, 2] ** 2)
        for a in range(3):
            nrm[i, a] = normals[i, a] / nn
    # Eq. (27) and: omega = E(pitch, roll) (roll_dot, pitch_dot, yaw_rate)
    sp, cp = math.sin(pitch), math.cos(pitch)
    sr, cr = math.sin(roll), math.cos(roll)
    wx = pdot[0] - sp * v_t[2]
    wy = cr * pdot[1] + cp * sr * v_t[2]
    wz = -sr * pdot[1] + cp * cr * v_t[2]
    n_it = max(iterations, 1)
    for it in range(n_it):
        _chain(q_out, t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center, sigma, axis, anchor, com)
        mx = 0.0
        my = 0.0
        for i in range(n):
            n0, n1, n2 = nrm[i, 0], nrm[i, 1], nrm[i, 2]
            if not _disk_point(center[i], sigma[i], nrm[i], rw[i], r_out[i]):
                return FALLBACK  # the reference raises SingularConfigurationError
            r0, r1, r2 = r_out[i, 0], r_out[i, 1], r_out[i, 2]
            mx += r0
            my += r1
            if not _frame(sigma[i], nrm[i], frame_out[i]):
                return FALLBACK
            t0, t1, t2 = frame_out[i, 0, 0], frame_out[i, 0, 1], frame_out[i, 0, 2]
            # columns c_ij = a_j x (r_i - anchor_j) (hinge) or a_j (slide), and at the centre
            for j in range(k):
                a0, a1, a2 = axis[i, j, 0], axis[i, j, 1], axis[i, j, 2]
                if slide[i, j]:
                    cols[i, j, 0], cols[i, j, 1], cols[i, j, 2] = a0, a1, a2
                    ccols[i, j, 0], ccols[i, j, 1], ccols[i, j, 2] = a0, a1, a2
                else:
                    l0, l1, l2 = r0 - anchor[i, j, 0], r1 - anchor[i, j, 1], r2 - anchor[i, j, 2]
                    cols[i, j, 0] = a1 * l2 - a2 * l1
                    cols[i, j, 1] = a2 * l0 - a0 * l2
                    cols[i, j, 2] = a0 * l1 - a1 * l0
                    l0 = center[i, 0] - anchor[i, j, 0]
                    l1 = center[i, 1] - anchor[i, j, 1]
                    l2 = center[i, 2] - anchor[i, j, 2]
                    ccols[i, j, 0] = a1 * l2 - a2 * l1
                    ccols[i, j, 1] = a2 * l0 - a0 * l2
                    ccols[i, j, 2] = a0 * l1 - a1 * l0
            # J*_i (Eq. 21): rows t . c, n . c (Eq. 4, B = rows t and n), centre x; active only
            for j in range(k):
                if active[i, j]:
                    J_out[i, 0, j] = t0 * cols[i, j, 0] + t1 * cols[i, j, 1] + t2 * cols[i, j, 2]
                    J_out[i, 1, j] = n0 * cols[i, j, 0] + n1 * cols[i, j, 1] + n2 * cols[i, j, 2]
                    J_out[i, 2, j] = ccols[i, j, 0]
                else:
                    J_out[i, 0, j] = J_out[i, 1, j] = J_out[i, 2, j] = 0.0
            # L*_i (Eq. 21): rows [-t, t x r, 0], [-n, n x r, 0], [0, 0, 0, 0, -d_z, d_y, 1]
            for b_ in range(7):
                L_out[i, 2, b_] = 0.0
            L_out[i, 0, 0], L_out[i, 0, 1], L_out[i, 0, 2] = -t0, -t1, -t2
            L_out[i, 0, 3] = t1 * r2 - t2 * r1
            L_out[i, 0, 4] = t2 * r0 - t0 * r2
            L_out[i, 0, 5] = t0 * r1 - t1 * r0
            L_out[i, 0, 6] = 0.0
            L_out[i, 1, 0], L_out[i, 1, 1], L_out[i, 1, 2] = -n0, -n1, -n2
            L_out[i, 1, 3] = n1 * r2 - n2 * r1
            L_out[i, 1, 4] = n2 * r0 - n0 * r2
            L_out[i, 1, 5] = n0 * r1 - n1 * r0
            L_out[i, 1, 6] = 0.0
            L_out[i, 2, 6] = 1.0
            if contact_drift:
                L_out[i, 2, 4] = -(center[i, 2] - r2)
                L_out[i, 2, 5] = center[i, 1] - r1
            # condition of J*_i over the leg's rank; M_i = G_i L*_i (Eq. 22) with G_i the
            # rolling-priority inverse (hylos.control.leg_inverse)
            s = sJ[i]
            _svd(J_out[i], s, UJ, VtJ[i], WJ, VJ)
            rank = min(3, n_active[i])
            smax = s[0]
            smin = s[max(rank - 1, 0)]
            cond = smax / smin if smin > 0 else math.inf
            bad = not (cond <= cond_max)
            if bad and singular_raise:
                return FALLBACK  # the reference raises, naming the leg
            cond_out[i] = cond
            damped_out[i] = bad
            _priority_inverse(
                J_out[i], posture[i], active[i], bad, damping * smax, G, sB, sS, sU, sVt, sW,
                sV,
            )  # fmt: skip
            for j in range(k):
                N_out[i, j] = G[j, 1]  # N_i: the n column
                for b_ in range(7):
                    M_out[i, j, b_] = (
                        G[j, 0] * L_out[i, 0, b_]
                        + G[j, 1] * L_out[i, 1, b_]
                        + G[j, 2] * L_out[i, 2, b_]
                    )
        mx /= n
        my /= n
        # Eq. (27) without v_z, then Eq. (26) (contacts fixed in the ground)
        v_p_out[0], v_p_out[1] = v_t[0], v_t[1]
        v_p_out[3], v_p_out[4], v_p_out[5] = wx, wy, wz
        v_p_out[2] = -pdot[2] + wy * mx - wx * my
        for i in range(n):
            xdot_out[i] = pdot[3 + i]
        if zg_exact:
            # mean_i (jz_i M_i (v_p, xdot_i) + (omega x d_i)_z + jz_i N_i s_i) = z_g_dot,
            # linear in v_z (Eq. 25 with the rolling contact)
            rest = 0.0
            a_sum = 0.0
            for i in range(n):
                g2 = 0.0
                val = 0.0
                for j in range(k):
                    jz = ccols[i, j, 2]
                    gj = 0.0
                    for b_ in range(6):
                        if b_ != 2:
                            gj += M_out[i, j, b_] * v_p_out[b_]
                    gj += M_out[i, j, 6] * xdot_out[i]
                    val += jz * gj
                    g2 += jz * M_out[i, j, 2]
                    val += jz * (N_out[i, j] * s_rate[i])
                if contact_drift:
                    val += wx * (center[i, 1] - r_out[i, 1]) - wy * (center[i, 0] - r_out[i, 0])
                rest += val
                a_sum += g2
            rest /= n
            a_mean = a_sum / n
            if abs(a_mean) > 1e-6:
                v_p_out[2] = (pdot[2] - rest) / a_mean
        # qdot_i = M_i (v_p, xdot_i) + N_i s_i; v'_i and the Eq. (19) residual
        converged = True
        for i in range(n):
            v0 = v_p_out[0] + (wy * r_out[i, 2] - wz * r_out[i, 1])
            v1 = v_p_out[1] + (wz * r_out[i, 0] - wx * r_out[i, 2])
            v2 = v_p_out[2] + (wx * r_out[i, 1] - wy * r_out[i, 0])
            for j in range(k):
                x = M_out[i, j, 6] * xdot_out[i]
                for b_ in range(6):
                    x += M_out[i, j, b_] * v_p_out[b_]
                x += N_out[i, j] * s_rate[i]
                qdot_out[i, j] = x
            if use_lateral:  # before v' (Eq. 19): the rates that will be commanded
                _lateral(qdot_out[i], sJ[i], VtJ[i], ccols[i], posture[i], lat_rate[i])
            for j in range(k):
                if posture[i, j]:
                    v0 += qdot_out[i, j] * cols[i, j, 0]
                    v1 += qdot_out[i, j] * cols[i, j, 1]
                    v2 += qdot_out[i, j] * cols[i, j, 2]
            vprime[i, 0], vprime[i, 1], vprime[i, 2] = v0, v1, v2
            f[i] = sigma[i, 0] * v0 + sigma[i, 1] * v1 + sigma[i, 2] * v2
            resid_out[i] = abs(f[i])
            if has_steer[i] and not resid_out[i] < tol:
                converged = False
        if it == n_it - 1 or converged:
            break
        # generic steering (Eq. 19 by the Rodrigues rotation of sigma about mu), then secant
        all_orthogonal = True
        for i in range(n):
            sl = steer_slot[i]
            m0, m1, m2 = axis[i, sl, 0], axis[i, sl, 1], axis[i, sl, 2]
            ms = m0 * sigma[i, 0] + m1 * sigma[i, 1] + m2 * sigma[i, 2]
            Cc[i] = ms * (m0 * vprime[i, 0] + m1 * vprime[i, 1] + m2 * vprime[i, 2])
            if not abs(Cc[i]) < 1e-15:
                all_orthogonal = False
        for i in range(n):
            sl = steer_slot[i]
            current = q_out[i, sl]
            m0, m1, m2 = axis[i, sl, 0], axis[i, sl, 1], axis[i, sl, 2]
            s0, s1, s2 = sigma[i, 0], sigma[i, 1], sigma[i, 2]
            v0, v1, v2 = vprime[i, 0], vprime[i, 1], vprime[i, 2]
            ms = m0 * s0 + m1 * s1 + m2 * s2
            A = (s0 - m0 * ms) * v0 + (s1 - m1 * ms) * v1 + (s2 - m2 * ms) * v2
            B = (m1 * s2 - m2 * s1) * v0 + (m2 * s0 - m0 * s2) * v1 + (m0 * s1 - m1 * s0) * v2
            R = math.hypot(A, B)
            phi = math.atan2(B, A)
            ratio = min(max(-Cc[i] / R, -1.0), 1.0) if R > 0 else 0.0
            spread = math.acos(ratio)
            c0 = _wrap(phi + spread)
            c1 = _wrap(phi - spread)
            if all_orthogonal:  # mu orthogonal to sigma: the roots are pi apart
                dd = (c0 + math.pi / 2) % math.pi - math.pi / 2
                g = _closest_branch(current + dd, current)
            else:
                g = current + (c1 if abs(c1) < abs(c0) else c0)
            if math.sqrt(v0 * v0 + v1 * v1 + v2 * v2) < STEERING_HOLD_SPEED:
                g = current
            if it > 0:
                g = _secant(current, f[i], f_prev[i], g_prev[i], g)
            f_prev[i] = f[i]
            g_prev[i] = current
            gam[i] = g
        for i in range(n):
            if has_steer[i]:
                q_out[i, steer_slot[i]] = gam[i]
    for i in range(n):  # the steering is commanded as an angle: no rate, no map
        if has_steer[i]:
            sl = steer_slot[i]
            qdot_out[i, sl] = 0.0
            N_out[i, sl] = 0.0
            for b_ in range(7):
                M_out[i, sl, b_] = 0.0
        for j in range(k):
            if not math.isfinite(qdot_out[i, j]):
                return FALLBACK
    return OK


def tree_measure_run(
    q, known, use_known, t_i, t_f, j_i, j_f, wheel, rw,
    center, sigma, rot, axis, anchor, sub_com, com, normals, r_out, frame_out,
) -> int:  # fmt: skip
    """What the controller measures at q (n, k), one run: the chain (as
    :meth:`~hylos.model.mujoco_vehicle.MujocoVehicle.chain`: wheel centres, axes and body
    rotations, joint axes and anchors, subtree centres of mass, the centre of mass), the
    contact normals (``known`` (n, 3) normalised if ``use_known``, else the average plane of
    the contact points, two passes from the platform z axis, Section 4.3) and the disk contacts
    r_i with their frames (t, l, n). :data:`FALLBACK` where the reference raises or its plane
    fit takes the SVD (repeated eigenvalue)."""
    n, k = q.shape[0], q.shape[1]
    nb = t_i.shape[0]
    X = np.empty((nb, 3))
    Rw = np.empty((nb, 3, 3))
    acc = np.empty((nb, 3))
    _chain(q, t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center, sigma, axis, anchor, com)
    for i in range(n):
        wb = wheel[i, 0]
        for a in range(3):
            for c in range(3):
                rot[i, a, c] = Rw[wb, a, c]
            for j in range(k):
                sub_com[i, j, a] = center[i, a]  # slots without a joint: the wheel centre
    for b in range(nb):
        m = t_f[b, 16]
        for jj in range(t_i[b, 1], t_i[b, 1] + t_i[b, 2]):
            if not m > 0:
                return FALLBACK
            leg, slot = j_i[jj, 1], j_i[jj, 2]
            for a in range(3):
                sub_com[leg, slot, a] = acc[b, a] / m
    n_est = np.empty(3)
    pts = np.empty((n, 3))
    if use_known:
        for i in range(n):
            nn = math.sqrt(known[i, 0] ** 2 + known[i, 1] ** 2 + known[i, 2] ** 2)
            for a in range(3):
                normals[i, a] = known[i, a] / nn
    else:  # the average plane of the contact points, two passes from n = z
        n_est[0], n_est[1], n_est[2] = 0.0, 0.0, 1.0
        for _ in range(2):
            for i in range(n):
                if not _disk_point(center[i], sigma[i], n_est, rw[i], pts[i]):
                    return FALLBACK
            if not _plane_normal(pts, n_est):
                return FALLBACK
        for i in range(n):
            for a in range(3):
                normals[i, a] = n_est[a]
    for i in range(n):
        if not _disk_point(center[i], sigma[i], normals[i], rw[i], r_out[i]):
            return FALLBACK
        if not _frame(sigma[i], normals[i], frame_out[i]):
            return FALLBACK
    return OK


def tree_measure_batch(
    q, known, use_known, t_i, t_f, j_i, j_f, wheel, rw,
    center, sigma, rot, axis, anchor, sub_com, com, normals, r_out, frame_out,
) -> int:  # fmt: skip
    """:func:`tree_measure_run` for each of B runs (leading B axis on q, known and outputs)."""
    for b in range(q.shape[0]):
        status = tree_measure_run(
            q[b], known[b], use_known, t_i, t_f, j_i, j_f, wheel, rw, center[b], sigma[b],
            rot[b], axis[b], anchor[b], sub_com[b], com[b], normals[b], r_out[b], frame_out[b],
        )  # fmt: skip
        if status != OK:
            return status
    return OK


def tree_inverse_batch(
    q, pdot, v_t, pitch, roll, normals, s_rate, lat_rate, use_lateral, t_i, t_f, j_i, j_f, wheel,
    active, posture, steer_slot, has_steer, slide, rw,
    zg_exact, contact_drift, singular_raise, iterations, tol, cond_max, damping,
    qdot_out, q_out, v_p_out, xdot_out, r_out, frame_out, cond_out, damped_out, resid_out,
    J_out, L_out, M_out, N_out,
) -> int:  # fmt: skip
    """:func:`tree_inverse_run` for each of B runs (inputs and outputs with a leading B axis);
    :data:`FALLBACK` as soon as one run needs the reference."""
    work = inverse_work(q.shape[1], q.shape[2], t_i.shape[0])
    for b in range(q.shape[0]):
        status = tree_inverse_run(
            q[b], pdot[b], v_t[b], pitch[b], roll[b], normals[b], s_rate[b], lat_rate[b],
            use_lateral, t_i, t_f, j_i, j_f, wheel, active, posture, steer_slot, has_steer,
            slide, rw, zg_exact, contact_drift, singular_raise, iterations, tol, cond_max,
            damping, qdot_out[b], q_out[b], v_p_out[b], xdot_out[b], r_out[b], frame_out[b],
            cond_out[b], damped_out[b], resid_out[b], J_out[b], L_out[b], M_out[b], N_out[b],
            work,
        )  # fmt: skip
        if status != OK:
            return status
    return OK


def _drop_stale_tree_cache() -> bool:
    """Delete the numba cache files of this module's kernels and of ``svd_rows_into`` if a
    file whose loops they embed changed since they were written (numba checks only a kernel's
    own file; :func:`hylos._compile_cache.drop_stale_cache`); True if caching is safe."""
    import importlib

    from hylos._compile_cache import drop_stale_cache

    names = ("control.small_svd", "control.small_linalg", "model.kinematic_tree")
    names += ("geometry.plane_fit", "kinetostatics.contact", "control.inverse_velocity")
    sources = [importlib.import_module(f"hylos.{name}").__file__ for name in names]
    ok = drop_stale_cache(__file__, "jit_tree.*-*.nb*", "jit_tree.embedded-sha256", sources)
    stamp = "small_svd.small_linalg-sha256"
    return drop_stale_cache(sources[0], "small_svd.*-*.nb*", stamp, sources[1:2]) and ok


def _compile():
    """The compiled (:func:`tree_inverse_batch`, :func:`tree_measure_batch`), or None (no
    numba, ``HYLOS_JIT=0``)."""
    from hylos._jit import NJIT_OPTIONS, numba_or_none
    from hylos.control.small_linalg import bind_sweeps

    numba = numba_or_none()
    if numba is None:
        return None
    opts = dict(NJIT_OPTIONS)
    opts["cache"] = bool(opts["cache"]) and _drop_stale_tree_cache()
    bind_sweeps(numba.njit(**opts))  # svd_rows_into's rotations (hylos.control.small_linalg)
    g = globals()
    for name, fn in (
        ("_chain", tree_chain_run),
        ("_plane_normal", plane_normal_into),
        ("_disk_point", disk_point_into),
        ("_secant", secant_steering),
        ("_frame", contact_frame_into),
        ("_lateral", lateral_hold_into),
        ("_svd", svd_rows_into),
    ):
        g[name] = numba.njit(**opts)(fn)
    for name in ("_wrap", "_closest_branch", "_priority_inverse", "inverse_work"):
        g[name] = numba.njit(**opts)(g[name])
    for name in ("tree_inverse_run",):
        g[name] = numba.njit(**opts)(g[name])
    g["tree_measure_run"] = numba.njit(**opts)(tree_measure_run)
    return (
        numba.njit(**opts)(tree_inverse_batch),
        numba.njit(**opts)(tree_measure_batch),
    )


_COMPILED: list = []


def compiled_tree_kernels():
    """The compiled batch kernels (compiled or loaded from the cache on first use), or None."""
    if not _COMPILED:
        _COMPILED.append(_compile())
    return _COMPILED[0]
