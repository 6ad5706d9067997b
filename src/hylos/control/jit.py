"""The controller tick of Hylos compiled with numba: the same equations, no interpreter overhead.

A control tick of :class:`hylos.control.controller.PostureController` is some sixty small NumPy
operations on (4, 4) arrays; the interpreter, not the arithmetic, sets its cost (about 0.5 ms,
0.9 ms inside a MuJoCo loop whose physics takes ~3 ms per 0.1 s control period). This module
writes the usual case of the tick as one loop-level function, compiled by numba
(``njit(cache=True)``: compiled once, then loaded from the user's cache folder, see
:mod:`hylos._compile_cache`):

1. the leg chain of Hylos (Eq. B-1, B-5: hip, knee, wheel centre, wheel axis);
2. the contact normals: known (normalised) or the paper's average plane of the contact points
   (Section 4.3, two passes, closed-form smallest eigenvector as
   :func:`hylos.geometry.plane_fit.plane_normal_into`, compiled);
3. the disk contacts r_i = C_i - r_w u_i (paper slip 7) and the posture vector p (Eq. 15);
4. Eq. (24) ``pdot = K (p* - p)`` and the load-balancing normal rates (proportional law with
   the optional integral term, :mod:`hylos.control.load_balance`, four wheels);
5. the inverse velocity model Eq. (27), (22), (23) with the steering fixed point (the
   algorithm of the reference :func:`hylos.control.inverse_velocity.posture_inverse_velocity`
   with the closed-form steering; each run of a batch stops when its own Eq. (19) residual is
   below ``tol``; the reference decides for the whole batch);
6. the speed scaling, the per-period joint-limit safety clip and the steering range and rate.

The joint-limit re-solve of ``PostureController._joint_limits`` (a posture joint that would pass
a limit within the period) is part of the kernel. Anything outside the usual case makes the
kernel return a non-zero status, and the caller runs the general path (which gives the same
command; tested): a leg whose J*_i is ill conditioned (the damped fallback), a degenerate
contact or plane, a bad sensor value. The kernel
never writes the caller's state (the integral term comes back in ``acc_out``).

Set the environment variable ``HYLOS_JIT=0`` to run without it (no numba import).
"""

from __future__ import annotations

import functools
import math

import numpy as np

# the switch and the options of every compiled kernel (hylos._jit), re-exported here
from hylos._jit import NJIT_OPTIONS, bind_compiled, numba_or_none  # noqa: F401
from hylos.control import jit_limits, small_linalg
from hylos.control.inverse_velocity import STEERING_HOLD_SPEED
from hylos.control.jit_limits import inv3, stop_at_limits
from hylos.control.jit_tree import secant_steering
from hylos.geometry.plane_fit import plane_normal_into
from hylos.kinetostatics.contact import disk_point_into

#: the least-squares plane normal, the disk contact, the steering secant step, the 3 x 3 inverse
#: and the joint-limit re-solve (hylos.control.jit_limits), rebound to their compiled versions by
#: _compile.
_plane_normal = plane_normal_into
_disk_point = disk_point_into
_secant = secant_steering
_inv3 = inv3
_stop_at_limits = stop_at_limits

#: kernel status: the command is complete.
OK = 0
#: kernel status: the general path must decide (see the module docstring).
FALLBACK = 1


def tick_kernel(
    q,
    pitch,
    roll,
    v_t,
    known,
    use_known,
    forces,
    use_forces,
    p_star,
    K,
    posture_mode,
    geom,
    rw,
    sign_x,
    sign_y,
    q_lower,
    q_upper,
    inv_qmax,
    qdot_max,
    lo_s,
    hi_s,
    period,
    zg_exact,
    iterations,
    tol,
    cond_max,
    twist_gain,
    twist_ti,
    twist_limit,
    acc_in,
    qdot_out,
    steer_out,
    p_out,
    normals_out,
    pdot_out,
    scale_out,
    twist_out,
    imb_out,
    steer_lim_out,
    joint_lim_out,
    acc_out,
) -> int:
    """One control tick for B Hylos runs; fills the ``*_out`` arrays and returns :data:`OK`,
    or :data:`FALLBACK` (module docstring). Units: rad, m, s, N; platform frame.

    Inputs (float64, C-contiguous): q (B, 4, 4) joints (hip, knee, steer, wheel); pitch, roll
    (B,) inclinometer; v_t (B, 3) (v_x, v_y, yaw rate); known (B, 4, 3) contact normals, read
    if ``use_known``; forces (B, 4) sensed normal loads [N], read if ``use_forces``; p_star
    (B, 7) target posture; K (7,) gains of Eq. (24); ``posture_mode`` (False: "none", posture
    joints held); geom (l_x, l_y, l_1, l_2) [m]; rw (4,) wheel radii; sign_x, sign_y (4,) leg
    signs; q_lower, q_upper, inv_qmax, qdot_max (4, 4) joint limits, inverse speed limits and
    speed limits; lo_s, hi_s (4,) steering range; period [s] control period; ``zg_exact``
    (Eq. 25 exact, else Eq. 26); iterations, tol, cond_max of the steering fixed point and the
    J*_i inversion; twist_gain [m/s], twist_ti [s], twist_limit [m/s] of the load balancing;
    acc_in (B, 4) its integral state. Outputs: qdot_out (B, 4, 4), steer_out (B, 4), p_out,
    pdot_out (B, 7), normals_out (B, 4, 3), scale_out, imb_out (B,), twist_out (B, 4),
    steer_lim_out (B, 4) and joint_lim_out (B, 4, 4) booleans, acc_out (B, 4).
    """
    lx, ly, l1, l2 = geom[0], geom[1], geom[2], geom[3]
    hold = STEERING_HOLD_SPEED
    B = q.shape[0]
    hip = np.empty((4, 3))
    knee = np.empty((4, 3))
    C = np.empty((4, 3))
    sig = np.empty((4, 3))
    nrm = np.empty((4, 3))
    r = np.empty((4, 3))
    t = np.empty((4, 3))
    ch = np.empty((4, 3))
    ck = np.empty((4, 3))
    J = np.empty((3, 3))
    inv = np.empty((4, 3, 3))
    L0 = np.empty((4, 7))
    L1 = np.empty((4, 7))
    L2 = np.empty((4, 7))
    bb = np.empty((4, 3))
    dd = np.empty((4, 3))
    czh = np.empty(4)
    czk = np.empty(4)
    qd = np.empty((4, 3))
    vp = np.empty((4, 3))
    fs = np.empty(4)
    f_prev = np.empty(4)
    g_prev = np.empty(4)
    gam = np.empty(4)
    ab = np.empty(4)
    sab = np.empty(4)
    cab = np.empty(4)
    pts = np.empty((4, 3))
    n_est = np.empty(3)
    n_up = np.empty(3)
    s_rate = np.empty(4)
    w = np.empty(4)
    rows = np.empty((3, 2))
    qdot = np.empty((4, 4))
    Jst = np.empty((4, 2, 4))
    Lf = np.empty((4, 3, 7))
    Mf = np.zeros((4, 4, 7))
    Nf = np.zeros((4, 4))
    hi_r = np.empty((4, 4))
    lo_r = np.empty((4, 4))
    fixed = np.zeros((4, 4), dtype=np.bool_)
    fixed_rate = np.zeros((4, 4))
    vps = np.empty(6)
    arg = np.empty(7)
    A = np.zeros((4, 3))
    rr = np.zeros(4)
    Jf = np.zeros((2, 4))
    rhs = np.zeros(2)
    for bi in range(B):
        # --- 0) inputs the general path must judge (it raises or holds): -----------------
        # NaN/inf, |pitch| >= 90 deg, |roll| >= 180 deg, joints beyond their limits
        if not (abs(pitch[bi]) < math.pi / 2 and abs(roll[bi]) < math.pi):
            return FALLBACK
        for j in range(3):
            if not math.isfinite(v_t[bi, j]):
                return FALLBACK
        for i in range(4):
            if use_forces and not math.isfinite(forces[bi, i]):
                return FALLBACK
            for j in range(4):
                x = q[bi, i, j]
                if not (math.isfinite(x) and q_lower[i, j] - 1e-9 <= x <= q_upper[i, j] + 1e-9):
                    return FALLBACK
            if use_known:
                for j in range(3):
                    if not math.isfinite(known[bi, i, j]):
                        return FALLBACK
        for j in range(7):
            if not math.isfinite(p_star[bi, j]):
                return FALLBACK
        # --- 1) chain (Eq. B-1, B-5, our signs) -------------------------------------------
        for i in range(4):
            sx, sy = sign_x[i], sign_y[i]
            a, be, g = q[bi, i, 0], q[bi, i, 1], q[bi, i, 2]
            ca, sa = math.cos(a), math.sin(a)
            ab[i] = a + be
            cab[i], sab[i] = math.cos(a + be), math.sin(a + be)
            hip[i, 0], hip[i, 1], hip[i, 2] = sx * lx, sy * ly, 0.0
            knee[i, 0], knee[i, 1], knee[i, 2] = hip[i, 0] + l1 * sx * ca, hip[i, 1], l1 * sa
            C[i, 0] = knee[i, 0] + l2 * sx * cab[i]
            C[i, 1] = hip[i, 1]
            C[i, 2] = knee[i, 2] + l2 * sab[i]
            gam[i] = g
            cg, sg = math.cos(g), math.sin(g)
            sig[i, 0], sig[i, 1], sig[i, 2] = sg * sab[i], cg, -(sg * sx * cab[i])
        # --- 2) contact normals -----------------------------------------------------------
        if use_known:
            for i in range(4):
                nn = math.sqrt(known[bi, i, 0] ** 2 + known[bi, i, 1] ** 2 + known[bi, i, 2] ** 2)
                for j in range(3):
                    nrm[i, j] = known[bi, i, j] / nn
        else:  # the average plane of the contact points, two passes from n = z
            n_est[0], n_est[1], n_est[2] = 0.0, 0.0, 1.0
            for _ in range(2):
                for i in range(4):
                    if not _disk_point(C[i], sig[i], n_est, rw[i], pts[i]):
                        return FALLBACK
                if not _plane_normal(pts, n_up):
                    return FALLBACK
                n_est[0], n_est[1], n_est[2] = n_up[0], n_up[1], n_up[2]
            for i in range(4):
                for j in range(3):
                    nrm[i, j] = n_est[j]
        for i in range(4):
            for j in range(3):
                normals_out[bi, i, j] = nrm[i, j]
        # --- 3) contacts at the measured steering, posture vector (Eq. 15) ----------------
        zsum = 0.0
        for i in range(4):
            if not _disk_point(C[i], sig[i], nrm[i], rw[i], r[i]):
                return FALLBACK
            t0 = sig[i, 1] * nrm[i, 2] - sig[i, 2] * nrm[i, 1]
            t1 = sig[i, 2] * nrm[i, 0] - sig[i, 0] * nrm[i, 2]
            t2 = sig[i, 0] * nrm[i, 1] - sig[i, 1] * nrm[i, 0]
            if math.sqrt(t0 * t0 + t1 * t1 + t2 * t2) < 1e-9:
                return FALLBACK
            zsum += r[i, 2]
        p_out[bi, 0] = roll[bi]
        p_out[bi, 1] = pitch[bi]
        p_out[bi, 2] = zsum / 4.0
        for i in range(4):
            p_out[bi, 3 + i] = r[i, 0]
        # --- 4) Eq. (24) and the load balancing -------------------------------------------
        for j in range(7):
            pdot_out[bi, j] = K[j] * (p_star[bi, j] - p_out[bi, j]) if posture_mode else 0.0
        for i in range(4):
            s_rate[i] = 0.0
            acc_out[bi, i] = acc_in[bi, i]
        imb_out[bi] = 0.0
        if use_forces:
            # P = w w^t / |w|^2 for four wheels, w_i = (-1)^i det [1 x y] without row i
            scale4 = 0.0
            for i in range(4):
                scale4 += abs(r[i, 0]) + abs(r[i, 1])
            for i in range(4):
                m = 0
                for j in range(4):
                    if j != i:
                        rows[m, 0], rows[m, 1] = r[j, 0], r[j, 1]
                        m += 1
                det = (rows[1, 0] - rows[0, 0]) * (rows[2, 1] - rows[0, 1]) - (
                    rows[2, 0] - rows[0, 0]
                ) * (rows[1, 1] - rows[0, 1])
                w[i] = det if i % 2 == 0 else -det
            ww = w[0] * w[0] + w[1] * w[1] + w[2] * w[2] + w[3] * w[3]
            if not ww > 1e-18 * scale4**4:
                return FALLBACK
            f0 = max(forces[bi, 0], 0.0)
            f1 = max(forces[bi, 1], 0.0)
            f2 = max(forces[bi, 2], 0.0)
            f3 = max(forces[bi, 3], 0.0)
            kk = (w[0] * f0 + w[1] * f1 + w[2] * f2 + w[3] * f3) / ww
            total = f0 + f1 + f2 + f3
            inv_total = 1.0 / total if total > 1e-6 else 0.0
            norm = 0.0
            for i in range(4):
                fn_i = kk * w[i]
                norm += fn_i * fn_i
                s_rate[i] = twist_gain * 4 * fn_i * inv_total
            norm = math.sqrt(norm)
            imb_out[bi] = (-2.0 if kk * w[0] < 0 else 2.0) * norm * inv_total
            if not math.isfinite(imb_out[bi]):
                return FALLBACK  # absurd loads (overflow): the general path decides
            if twist_ti > 0:
                lim = twist_limit * twist_ti / twist_gain
                for i in range(4):
                    u = 1.0 * 4 * (kk * w[i]) * inv_total
                    a_new = min(max(acc_in[bi, i] + u * period, -lim), lim)
                    acc_out[bi, i] = a_new
                    s_rate[i] = s_rate[i] + twist_gain / twist_ti * a_new
        # --- 5) inverse velocity model, Eq. (27), (22), (23) ------------------------------
        sp, cp = math.sin(pitch[bi]), math.cos(pitch[bi])
        sr, cr = math.sin(roll[bi]), math.cos(roll[bi])
        rd, pdt, yaw_rate = pdot_out[bi, 0], pdot_out[bi, 1], v_t[bi, 2]
        vx, vy = v_t[bi, 0], v_t[bi, 1]
        wx = rd - sp * yaw_rate
        wy = cr * pdt + cp * sr * yaw_rate
        wz = -sr * pdt + cp * cr * yaw_rate
        zdot = pdot_out[bi, 2]
        vz = 0.0
        n_it = max(iterations, 1)
        for it in range(n_it):
            mx = 0.0
            my = 0.0
            for i in range(4):
                sx = sign_x[i]
                hy = -sx  # hinge axes (0, -s_x, 0)
                g = gam[i]
                cg, sg = math.cos(g), math.sin(g)
                s0, s1, s2 = sg * sab[i], cg, -(sg * sx * cab[i])
                sig[i, 0], sig[i, 1], sig[i, 2] = s0, s1, s2
                n0, n1, n2 = nrm[i, 0], nrm[i, 1], nrm[i, 2]
                if not _disk_point(C[i], sig[i], nrm[i], rw[i], r[i]):
                    return FALLBACK
                t0 = s1 * n2 - s2 * n1
                t1 = s2 * n0 - s0 * n2
                t2 = s0 * n1 - s1 * n0
                tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
                if tn < 1e-9:
                    return FALLBACK
                t0, t1, t2 = t0 / tn, t1 / tn, t2 / tn
                t[i, 0], t[i, 1], t[i, 2] = t0, t1, t2
                r0, r1, r2 = r[i, 0], r[i, 1], r[i, 2]
                ch0, ch2 = hy * (r2 - hip[i, 2]), -hy * (r0 - hip[i, 0])
                ck0, ck2 = hy * (r2 - knee[i, 2]), -hy * (r0 - knee[i, 0])
                ch[i, 0], ch[i, 1], ch[i, 2] = ch0, 0.0, ch2
                ck[i, 0], ck[i, 1], ck[i, 2] = ck0, 0.0, ck2
                dr0, dr1, dr2 = r0 - C[i, 0], r1 - C[i, 1], r2 - C[i, 2]
                cw0 = s1 * dr2 - s2 * dr1
                cw1 = s2 * dr0 - s0 * dr2
                cw2 = s0 * dr1 - s1 * dr0
                cxh, cxk = hy * (C[i, 2] - hip[i, 2]), hy * (C[i, 2] - knee[i, 2])
                czh[i], czk[i] = -hy * (C[i, 0] - hip[i, 0]), -hy * (C[i, 0] - knee[i, 0])
                # J*_i over (hip, knee, wheel): rows t.c, n.c, centre x (Eq. 21)
                J[0, 0] = t0 * ch0 + t2 * ch2
                J[0, 1] = t0 * ck0 + t2 * ck2
                J[0, 2] = t0 * cw0 + t1 * cw1 + t2 * cw2
                J[1, 0] = n0 * ch0 + n2 * ch2
                J[1, 1] = n0 * ck0 + n2 * ck2
                J[1, 2] = n0 * cw0 + n1 * cw1 + n2 * cw2
                J[2, 0], J[2, 1], J[2, 2] = cxh, cxk, 0.0
                for a_ in range(2):  # t and n rows of J*_i over (hip, knee, steer, wheel)
                    Jst[i, a_, 0], Jst[i, a_, 1] = J[a_, 0], J[a_, 1]
                    Jst[i, a_, 2], Jst[i, a_, 3] = 0.0, J[a_, 2]
                Ji = inv[i]
                if not _inv3(J, Ji):
                    return FALLBACK
                nj = 0.0
                ni = 0.0
                for a_ in range(3):
                    for b_ in range(3):
                        nj += J[a_, b_] * J[a_, b_]
                        ni += Ji[a_, b_] * Ji[a_, b_]
                if not math.sqrt(nj * ni) <= cond_max:
                    return FALLBACK  # near singular: the damped fallback decides
                d0, d1, d2 = C[i, 0] - r0, C[i, 1] - r1, C[i, 2] - r2
                dd[i, 0], dd[i, 1], dd[i, 2] = d0, d1, d2
                # L*_i rows over (v, omega, xdot_i): [-t, t x r, 0], [-n, n x r, 0],
                # [0, 0, 0, 0, -d_z, d_y, 1] (Eq. 20-21); only the omega columns 3-5 are
                # stored, the v and xdot columns enter bb directly
                L0[i, 3] = t1 * r2 - t2 * r1
                L0[i, 4] = t2 * r0 - t0 * r2
                L0[i, 5] = t0 * r1 - t1 * r0
                L1[i, 3] = n1 * r2 - n2 * r1
                L1[i, 4] = n2 * r0 - n0 * r2
                L1[i, 5] = n0 * r1 - n1 * r0
                L2[i, 4], L2[i, 5] = -d2, d1
                xi = pdot_out[bi, 3 + i]
                bb[i, 0] = -t0 * vx - t1 * vy + L0[i, 3] * wx + L0[i, 4] * wy + L0[i, 5] * wz
                bb[i, 1] = -n0 * vx - n1 * vy + L1[i, 3] * wx + L1[i, 4] * wy + L1[i, 5] * wz
                bb[i, 2] = L2[i, 4] * wy + L2[i, 5] * wz + xi
                mx += r0
                my += r1
            mx *= 0.25
            my *= 0.25
            vz = -zdot + wy * mx - wx * my  # Eq. (26), the paper's z_g model
            if zg_exact:  # Eq. (25): v_z such that the mean contact height moves at zdot
                rest = 0.0
                a_sum = 0.0
                for i in range(4):
                    Ji = inv[i]
                    # G_i = jz_i M_i with jz_i = (czh, czk, 0) over the active joints
                    y0 = czh[i] * Ji[0, 0] + czk[i] * Ji[1, 0]
                    y1 = czh[i] * Ji[0, 1] + czk[i] * Ji[1, 1]
                    y2 = czh[i] * Ji[0, 2] + czk[i] * Ji[1, 2]
                    val = y0 * bb[i, 0] + y1 * bb[i, 1] + y2 * bb[i, 2]
                    val += wx * dd[i, 1] - wy * dd[i, 0]
                    val += y1 * s_rate[i]
                    rest += val
                    a_sum += -(y0 * t[i, 2] + y1 * nrm[i, 2])
                rest *= 0.25
                a_mean = a_sum * 0.25
                if abs(a_mean) > 1e-6:
                    vz = (zdot - rest) / a_mean
            converged = True
            for i in range(4):
                Ji = inv[i]
                c0 = bb[i, 0] - t[i, 2] * vz
                c1 = bb[i, 1] - nrm[i, 2] * vz + s_rate[i]
                c2 = bb[i, 2]
                for a_ in range(3):
                    qd[i, a_] = Ji[a_, 0] * c0 + Ji[a_, 1] * c1 + Ji[a_, 2] * c2
                r0, r1, r2 = r[i, 0], r[i, 1], r[i, 2]
                vp[i, 0] = vx + (wy * r2 - wz * r1) + qd[i, 0] * ch[i, 0] + qd[i, 1] * ck[i, 0]
                vp[i, 1] = vy + (wz * r0 - wx * r2)
                vp[i, 2] = vz + (wx * r1 - wy * r0) + qd[i, 0] * ch[i, 2] + qd[i, 1] * ck[i, 2]
                # Eq. (19) residual: the contact velocity along the wheel axis (no side slip)
                fs[i] = sig[i, 0] * vp[i, 0] + sig[i, 1] * vp[i, 1] + sig[i, 2] * vp[i, 2]
                if not abs(fs[i]) < tol:
                    converged = False
            if it == n_it - 1 or converged:
                break
            # steering update: Eq. (23) (the closed-form angle for this v', branch nearest the
            # current angle), then a secant step on the Eq. (19) residual from the 2nd pass
            for i in range(4):
                current = gam[i]
                num = vp[i, 1]
                den = -vp[i, 0] * math.sin(ab[i]) + sign_x[i] * vp[i, 2] * math.cos(ab[i])
                if math.hypot(num, den) < hold:
                    gnew = current
                else:
                    g0 = math.atan2(-num if den < 0 else num, abs(den))
                    gnew = g0 - math.pi
                    best = abs(gnew - current)
                    if abs(g0 - current) < best:
                        gnew, best = g0, abs(g0 - current)
                    if abs(g0 + math.pi - current) < best:
                        gnew, best = g0 + math.pi, abs(g0 + math.pi - current)
                if it > 0:  # then the secant step on the Eq. (19) residual
                    gnew = _secant(current, fs[i], f_prev[i], g_prev[i], gnew)
                f_prev[i] = fs[i]
                g_prev[i] = current
                gam[i] = gnew
        # --- 6) limits: speed scale, joint-limit check and clip, steering -----------------
        mxr = 0.0
        for i in range(4):
            qdot[i, 0] = qd[i, 0] if posture_mode else 0.0
            qdot[i, 1] = qd[i, 1] if posture_mode else 0.0
            qdot[i, 2] = 0.0
            qdot[i, 3] = qd[i, 2]
            for j in range(4):
                x = abs(qdot[i, j]) * inv_qmax[i, j]
                if x > mxr or x != x:  # x != x: NaN, kept (as np.max) so the tick declines
                    mxr = x
        scale = 1.0 / max(mxr, 1.0)
        any_over = False
        for i in range(4):
            for j in range(4):
                qdot[i, j] *= scale
                hi_r[i, j] = (q_upper[i, j] - q[bi, i, j]) / period
                lo_r[i, j] = (q_lower[i, j] - q[bi, i, j]) / period
                fixed[i, j] = False
                fixed_rate[i, j] = 0.0
                if j < 2 and (qdot[i, j] > hi_r[i, j] + 1e-12 or qdot[i, j] < lo_r[i, j] - 1e-12):
                    any_over = True
        if posture_mode and any_over:
            scale = _stop_at_limits(
                bi, pdot_out, vx, vy, vz, wx, wy, wz, scale, inv_qmax, t, nrm, L0, L1, L2, inv,
                Jst, s_rate, qdot, hi_r, lo_r, fixed, fixed_rate, vps, Lf, Mf, Nf, A, rr, arg,
                rhs, Jf,
            )  # fmt: skip
        scale_out[bi] = scale
        for i in range(4):
            for j in range(4):
                x = qdot[i, j]
                limited = fixed[i, j]
                if j < 2:  # posture joints: never past a limit within one period
                    clipped = min(max(x, min(lo_r[i, j], 0.0)), max(hi_r[i, j], 0.0))
                    limited = limited or clipped != x
                    x = clipped
                if not math.isfinite(x):
                    return FALLBACK  # the general path refuses to send it
                qdot_out[bi, i, j] = x
                joint_lim_out[bi, i, j] = limited
            twist_out[bi, i] = s_rate[i] * scale
            current = q[bi, i, 2]
            rate = qdot_max[i, 2] * period
            cmd = min(max(gam[i], lo_s[i]), hi_s[i])
            cmd = min(max(cmd, current - rate), current + rate)
            if not math.isfinite(cmd):
                return FALLBACK
            steer_lim_out[bi, i] = abs(cmd - gam[i]) > 1e-12
            steer_out[bi, i] = cmd
    return OK


def _drop_stale_tick_cache() -> bool:
    """Delete :func:`tick_kernel`'s numba cache files if :mod:`hylos.control.jit_limits` or
    :mod:`hylos.control.small_linalg` (whose loops the kernel embeds) changed since they were
    written, and :mod:`~hylos.control.jit_limits`' own (its re-solve embeds ``pinv_into`` and
    its Jacobi rotations) if ``small_linalg`` did (:func:`hylos._compile_cache.drop_stale_cache`);
    True if caching is safe."""
    import hylos.control.jit_limits as limits
    import hylos.control.small_linalg as small_linalg
    from hylos._compile_cache import drop_stale_cache

    tick = drop_stale_cache(
        __file__,
        "jit.tick_kernel-*.nb*",
        "jit.tick_kernel.jit_limits-sha256",
        [limits.__file__, small_linalg.__file__],
    )
    own = drop_stale_cache(
        limits.__file__, "jit_limits.*-*.nb*", "jit_limits.small_linalg-sha256",
        [small_linalg.__file__],
    )  # fmt: skip
    return tick and own


def _compile():
    """The numba-compiled :func:`tick_kernel` (and helpers), or None without numba or with
    ``HYLOS_JIT=0``."""
    numba = numba_or_none()
    if numba is None:
        return None
    opts = dict(NJIT_OPTIONS)
    opts["cache"] = bool(opts["cache"]) and _drop_stale_tick_cache()
    # stop_at_limits' pseudo-inverse (hylos.control.small_linalg: no LAPACK, so no SciPy)
    small_linalg.bind_sweeps(numba.njit(**opts))
    bind_compiled(vars(jit_limits), _pinv=jit_limits.pinv_into)
    bind_compiled(
        globals(),
        _plane_normal=plane_normal_into,
        _disk_point=disk_point_into,
        _secant=secant_steering,
        _inv3=inv3,
        _stop_at_limits=stop_at_limits,
    )
    return numba.njit(**opts)(tick_kernel)


@functools.cache
def compiled_tick():
    """The compiled kernel (compiled or loaded from the cache on first use), or None."""
    return _compile()
