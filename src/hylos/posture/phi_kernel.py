"""Phi (Eq. 12) and the optimiser's constraints of Hylos on a plane, with exact gradients.

One loop-level function, :func:`posture_terms_into`, writes for one posture vector p (Eq. 15)
everything :class:`hylos.posture.optimal_problem.PostureProblem` computes with NumPy for the
closed-form Hylos on a :class:`~hylos.terrain.plane.PlaneTerrain`:

1. the closed-form inverse posture model (:func:`hylos.posture.inverse.hylos_plane_ik`: the
   plane in platform coordinates, the wheel centres, the two-link legs, Eq. B-1 inverted);
2. the chain at those joints (Eq. B-1, B-5 at zero steering: sigma_i = y), the centre of mass;
3. the disk contacts P_i = C_i - r_w u_i (paper slip 7) or the paper's (Appendix B-1), the
   contact frames (t, l, n) and r_i (Section 2);
4. the minimum-norm contact forces f = L (L^t L)^-1 w_t (Eq. 13, L of Eq. 4-7, w_t of Eq. 8),
   by a Cholesky factorisation of the 6 x 6 L^t L written out (no BLAS: the same rounding for
   any thread count);
5. the traction ratios rho_i (Eq. 11), the tip-over angles theta_i (Eq. 10: force-angle or
   axis-centre), Phi (Eq. 12) and its finite extension Phi_ext, and g(p) >= 0 (joint limits,
   Hylos knees on cos(beta), hip clearance, theta_i, f_n) in the order of
   :meth:`~hylos.posture.optimal_problem.PostureProblem.constraint_names`.

The function is written for complex numbers too (every branch on real parts, every function
analytic: square roots of sums of squares, not ``abs``): evaluated at p + i h e_k it returns
the derivative along e_k in the imaginary parts to rounding (the complex step, Squire & Trapp
1998; no subtraction, so h = 1e-30 and no truncation error). :func:`terms_and_jacobian_into`
runs it once per component of p: values and the exact Jacobian of all outputs in one call.
Compiled by numba (``HYLOS_JIT=0``: interpreted, same numbers, much slower). The tests check it
against the NumPy reference and ``analysis.evaluate`` (values) and central differences
(Jacobian).

Why a second coding of contacts, Eq. 13, Eq. 10-12 beside the compiled forward kernels of
:mod:`hylos.kinetostatics.evaluation_jit`: the complex step needs arithmetic that is safe for
complex numbers (no ``abs``, no LAPACK, branches on real parts, first-order function
expansions), and this kernel includes Hylos' closed-form inverse model and the optimiser's
constraints; it is the compiled *derivative* path of the optimiser, for Hylos on a plane only.

Compiling takes 35-40 s (numba's typing of one large function); it never makes a run wait:
while :func:`kernel_ready` is False (not compiled in this process and not in numba's cache for
the current source), :class:`~hylos.posture.optimal_problem.PostureProblem` uses finite
differences and :func:`compile_in_background` starts one detached process that compiles the
kernel into the cache for the next runs (``hylos warmup`` may call :func:`compiled_jacobian`).
"""

from __future__ import annotations

import math
import sys

import numpy as np

N_LEGS = 4
N_P = 3 + N_LEGS  #: posture vector length (roll, pitch, z_g, x_1..x_4)
N_G = 8 + 8 + 4 + 4 + 4  #: constraints: 8 lower, 8 upper limits, 4 clearances, 4 theta, 4 f_n
#: output layout of :func:`posture_terms_into` (offsets into ``out``)
PHI, PHI_EXT = 0, 1
G0 = 2
Q0 = G0 + N_G  #: alpha_i, beta_i (4 x 2, leg-major)
POS0 = Q0 + 8  #: platform origin in world (3)
THETA0 = POS0 + 3  #: tip-over angles (4, support-cycle order)
RHO0 = THETA0 + 4  #: traction ratios (4)
FORCE0 = RHO0 + 4  #: contact forces (4 x 3, contact frames)
N_OUT = FORCE0 + 12
#: complex step [same unit as p]
STEP = 1e-30

# parameter vector layout (built by :func:`kernel_parameters`)
(
    K_LX, K_LY, K_L1, K_L2, K_RW, K_M_PLATFORM, K_M1, K_M2, K_MW, K_KNEE_SIGN,
    K_NX, K_NY, K_NZ, K_HEIGHT, K_Z0, K_GRADX, K_GRADY, K_X, K_Y, K_YAW,
    K_KS, K_KRHO, K_PAPER, K_AXIS_CENTRE, K_LUMP, K_CLEARANCE, K_LOAD_FLOOR, K_WEIGHT,
    K_THETA_FLOOR, K_GRAVITY, K_COS_BLO, K_S_BLO, K_COS_BHI, K_S_BHI, K_ALO, K_AHI,
) = range(36)  # fmt: skip
N_PARAMS = 36
_SX = (1.0, 1.0, -1.0, -1.0)  # hylos_closed_form.SIGN_X
_SY = (1.0, -1.0, 1.0, -1.0)  # hylos_closed_form.SIGN_Y
_CYCLE = (0, 2, 3, 1)  # hylos_closed_form.SUPPORT_CYCLE


# Functions of a complex step z = x + i y (|y| ~ 1e-30 |dx|): f(z) = f(x) + i y f'(x), exact to
# rounding since y^2 underflows; much smaller to compile than the general complex functions.
# Outside a function's domain each returns NaN as the compiled kernel does (numba's
# error_model "numpy"); the interpreted path (HYLOS_JIT=0) raised "math domain error" there.
def _sqrt(z):
    r = math.sqrt(z.real) if z.real >= 0.0 else math.nan
    return complex(r, z.imag / (2.0 * r))


def _cos(z):
    return complex(math.cos(z.real), -math.sin(z.real) * z.imag)


def _sin(z):
    return complex(math.sin(z.real), math.cos(z.real) * z.imag)


def _acos(z):
    if not -1.0 <= z.real <= 1.0:  # NaN included
        return complex(math.nan, math.nan)
    return complex(math.acos(z.real), -z.imag / math.sqrt(1.0 - z.real * z.real))


def _atan(z):
    return complex(math.atan(z.real), z.imag / (1.0 + z.real * z.real))


def _atan2(y, x):
    """atan2 of complex steps (branch on the real parts)."""
    if x.real > 0.0:
        return _atan(y / x)
    if x.real < 0.0:
        return _atan(y / x) + (math.pi if y.real >= 0.0 else -math.pi)
    return (math.pi / 2 if y.real >= 0.0 else -math.pi / 2) - _atan(x / y)


def _inverse_square(x, floor):
    """1/x^2 for x >= floor, continued below by its 2nd-order Taylor polynomial (C^2)."""
    if x.real >= floor:
        return 1.0 / (x * x)
    d = x - floor
    return 1 / floor**2 - 2 * d / floor**3 + 3 * d * d / floor**4


def posture_terms_into(p, prm, out):
    """Write the outputs of the module docstring for the posture p (7,) into out (N_OUT,).

    p and out are complex (or both real); prm is :func:`kernel_parameters`'s float vector.
    Lengths [m], angles [rad], forces [N]; frames as in :mod:`hylos.kinetostatics.contact`.
    """
    zero = p[0] * 0.0  # a zero of p's type
    l_x, l_y, l1, l2, rw = prm[K_LX], prm[K_LY], prm[K_L1], prm[K_L2], prm[K_RW]
    roll, pitch, z_g = p[0], p[1], p[2]
    # R_world_platform = Rz(yaw) Ry(pitch) Rx(roll) (geometry.rotations.platform_to_world)
    ct, st = math.cos(prm[K_YAW]), math.sin(prm[K_YAW])
    cp, sp = _cos(pitch), _sin(pitch)
    cr, sr = _cos(roll), _sin(roll)
    R = np.empty((3, 3), dtype=out.dtype)
    R[0, 0], R[0, 1], R[0, 2] = ct * cp, ct * sp * sr - st * cr, ct * sp * cr + st * sr
    R[1, 0], R[1, 1], R[1, 2] = st * cp, st * sp * sr + ct * cr, st * sp * cr - ct * sr
    R[2, 0], R[2, 1], R[2, 2] = -sp, cp * sr, cp * cr
    nw0, nw1, nw2 = prm[K_NX], prm[K_NY], prm[K_NZ]
    n0 = R[0, 0] * nw0 + R[1, 0] * nw1 + R[2, 0] * nw2  # n_p = R^T n_w
    n1 = R[0, 1] * nw0 + R[1, 1] * nw1 + R[2, 1] * nw2
    n2 = R[0, 2] * nw0 + R[1, 2] * nw1 + R[2, 2] * nw2
    # --- 1. inverse posture model (hylos_plane_ik) ---------------------------------------------
    if prm[K_PAPER] > 0.5:
        u0, u2 = zero, zero + 1.0
    else:
        h = _sqrt(n0 * n0 + n2 * n2)
        u0, u2 = n0 / h, n2 / h
    x_mean = (p[3] + p[4] + p[5] + p[6]) / 4.0
    y_mean = (_SY[0] + _SY[1] + _SY[2] + _SY[3]) * l_y / 4.0
    c = n2 * z_g + n0 * x_mean + n1 * y_mean  # plane n . r = c, mean z_i = z_g (Section 4.1)
    alpha = np.empty(4, dtype=out.dtype)
    beta = np.empty(4, dtype=out.dtype)
    cos_knee = np.empty(4, dtype=out.dtype)
    for i in range(4):
        xi, yi = p[3 + i], _SY[i] * l_y
        zi = (c - n0 * xi - n1 * yi) / n2
        cx, cz = xi + rw * u0, zi + rw * u2
        X = _SX[i] * cx - l_x
        Z = cz
        cb = (X * X + Z * Z - l1 * l1 - l2 * l2) / (2 * l1 * l2)
        cos_knee[i] = cb
        if cb.real >= 1.0:
            knee = zero
        elif cb.real <= -1.0:
            knee = zero + math.pi
        else:
            knee = _acos(cb)
        knee = prm[K_KNEE_SIGN] * knee
        hip = _atan2(Z, X) - _atan2(l2 * _sin(knee), l1 + l2 * _cos(knee))
        if hip.real >= math.pi:  # (hip + pi) % 2 pi - pi
            hip = hip - 2 * math.pi
        elif hip.real < -math.pi:
            hip = hip + 2 * math.pi
        alpha[i], beta[i] = hip, knee
    gz = prm[K_HEIGHT] - c / nw2
    pos0, pos1, pos2 = zero + prm[K_X], zero + prm[K_Y], gz
    # --- 2. chain at q (HylosClosedForm.chain, zero steering) ---------------------------------
    m1, m2, mw = prm[K_M1], prm[K_M2], prm[K_MW]
    leg_mass = m1 + m2 + mw
    total = prm[K_M_PLATFORM] + 4 * leg_mass
    center = np.empty((4, 3), dtype=out.dtype)
    com = np.zeros(3, dtype=out.dtype)
    for i in range(4):
        al, ab = alpha[i], alpha[i] + beta[i]
        d1x, d1z = _SX[i] * _cos(al), _sin(al)
        d2x, d2z = _SX[i] * _cos(ab), _sin(ab)
        hx, hy = _SX[i] * l_x, _SY[i] * l_y
        kx, kz = hx + l1 * d1x, l1 * d1z
        center[i, 0], center[i, 1], center[i, 2] = kx + l2 * d2x, zero + hy, kz + l2 * d2z
        # leg COM (links at mid-length, the wheel at its centre), weighted by the leg mass
        com[0] += m1 * (hx + 0.5 * l1 * d1x) + m2 * (kx + 0.5 * l2 * d2x) + mw * center[i, 0]
        com[1] += leg_mass * hy
        com[2] += m1 * (0.5 * l1 * d1z) + m2 * (kz + 0.5 * l2 * d2z) + mw * center[i, 2]
    for k in range(3):
        com[k] = com[k] / total
    if prm[K_LUMP] > 0.5:
        com[0], com[1], com[2] = zero, zero, zero
    # --- 3. contacts (kinetostatics.contact.contact_geometry on a plane) ----------------------
    s0, s1, s2 = R[0, 1], R[1, 1], R[2, 1]  # sigma_w = R y
    ns = nw0 * s0 + nw1 * s1 + nw2 * s2
    w0, w1, w2 = nw0 - ns * s0, nw1 - ns * s1, nw2 - ns * s2
    wn = _sqrt(w0 * w0 + w1 * w1 + w2 * w2)
    t0, t1, t2 = s1 * nw2 - s2 * nw1, s2 * nw0 - s0 * nw2, s0 * nw1 - s1 * nw0  # sigma x n
    tn = _sqrt(t0 * t0 + t1 * t1 + t2 * t2)
    t0, t1, t2 = t0 / tn, t1 / tn, t2 / tn
    b0, b1, b2 = nw1 * t2 - nw2 * t1, nw2 * t0 - nw0 * t2, nw0 * t1 - nw1 * t0  # l = n x t
    frame_w = np.empty((3, 3), dtype=out.dtype)
    frame_w[0, 0], frame_w[0, 1], frame_w[0, 2] = t0, t1, t2
    frame_w[1, 0], frame_w[1, 1], frame_w[1, 2] = b0, b1, b2
    frame_w[2, 0], frame_w[2, 1], frame_w[2, 2] = zero + nw0, zero + nw1, zero + nw2
    frame = np.empty((3, 3), dtype=out.dtype)  # rows in platform coordinates: frame_w @ R
    for ax in range(3):
        for bx in range(3):
            frame[ax, bx] = (
                frame_w[ax, 0] * R[0, bx] + frame_w[ax, 1] * R[1, bx] + frame_w[ax, 2] * R[2, bx]
            )
    point = np.empty((4, 3), dtype=out.dtype)  # world
    r = np.empty((4, 3), dtype=out.dtype)  # platform
    for i in range(4):
        cw = np.empty(3, dtype=out.dtype)
        for ax in range(3):
            cw[ax] = R[ax, 0] * center[i, 0] + R[ax, 1] * center[i, 1] + R[ax, 2] * center[i, 2]
        cw[0] += pos0
        cw[1] += pos1
        cw[2] += pos2
        if prm[K_PAPER] > 0.5:
            d0, d1, d2 = R[0, 2], R[1, 2], R[2, 2]
        else:
            d0, d1, d2 = w0 / wn, w1 / wn, w2 / wn
        point[i, 0], point[i, 1], point[i, 2] = cw[0] - rw * d0, cw[1] - rw * d1, cw[2] - rw * d2
        e0, e1, e2 = point[i, 0] - pos0, point[i, 1] - pos1, point[i, 2] - pos2
        for ax in range(3):
            r[i, ax] = R[0, ax] * e0 + R[1, ax] * e1 + R[2, ax] * e2
    # --- 4. forces, Eq. (13): L_i = (-R_i, R_i [r_i]x) (Eq. 4), w_t of Eq. (8) ----------------
    L = np.empty((12, 6), dtype=out.dtype)
    for i in range(4):
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        for ax in range(3):
            fa0, fa1, fa2 = frame[ax, 0], frame[ax, 1], frame[ax, 2]
            row = 3 * i + ax
            L[row, 0], L[row, 1], L[row, 2] = -fa0, -fa1, -fa2
            # (R_i [r]x)[a, :] = fa^T [r]x = (r x fa)... written out: fa . (r x e_k)
            L[row, 3] = fa1 * rz - fa2 * ry
            L[row, 4] = fa2 * rx - fa0 * rz
            L[row, 5] = fa0 * ry - fa1 * rx
    g = prm[K_GRAVITY]
    mass = total
    fp0, fp1, fp2 = -g * mass * R[2, 0], -g * mass * R[2, 1], -g * mass * R[2, 2]  # R^T(0,0,-mg)
    w = np.empty(6, dtype=out.dtype)
    w[0], w[1], w[2] = fp0, fp1, fp2
    w[3] = com[1] * fp2 - com[2] * fp1  # moment c x f about G
    w[4] = com[2] * fp0 - com[0] * fp2
    w[5] = com[0] * fp1 - com[1] * fp0
    A = np.zeros((6, 6), dtype=out.dtype)
    for ax in range(6):
        for bx in range(ax + 1):
            acc = zero
            for k in range(12):
                acc += L[k, ax] * L[k, bx]
            A[ax, bx] = acc
    # Cholesky A = C C^t (lower C, in place), then C C^t x = w
    for j in range(6):
        d = A[j, j]
        for k in range(j):
            d -= A[j, k] * A[j, k]
        if not d.real > 0.0:
            out[:] = math.nan
            return False
        A[j, j] = _sqrt(d)
        for ax in range(j + 1, 6):
            v = A[ax, j]
            for k in range(j):
                v -= A[ax, k] * A[j, k]
            A[ax, j] = v / A[j, j]
    x = np.empty(6, dtype=out.dtype)
    for ax in range(6):
        v = w[ax]
        for k in range(ax):
            v -= A[ax, k] * x[k]
        x[ax] = v / A[ax, ax]
    for ax in range(5, -1, -1):
        v = x[ax]
        for k in range(ax + 1, 6):
            v -= A[k, ax] * x[k]
        x[ax] = v / A[ax, ax]
    force = np.empty((4, 3), dtype=out.dtype)
    for i in range(4):
        for ax in range(3):
            acc = zero
            for k in range(6):
                acc += L[3 * i + ax, k] * x[k]
            force[i, ax] = acc
    # --- 5. criteria: rho (Eq. 11), theta (Eq. 10), Phi (Eq. 12), g -----------------------------
    admissible = True
    phi = zero
    phi_ext = zero
    k_s, k_rho = prm[K_KS], prm[K_KRHO]
    floor_f = prm[K_LOAD_FLOOR]
    rho = np.empty(4, dtype=out.dtype)
    for i in range(4):
        ft, fl, fn = force[i, 0], force[i, 1], force[i, 2]
        tang2 = ft * ft + fl * fl
        if fn.real > 0.0:
            rho[i] = _sqrt(tang2) / fn
            phi += k_rho * tang2 / (fn * fn)
        else:
            rho[i] = zero + math.inf
            admissible = False
        phi_ext += k_rho * tang2 * _inverse_square(fn, floor_f)
    cw0 = pos0 + R[0, 0] * com[0] + R[0, 1] * com[1] + R[0, 2] * com[2]  # COM, world
    cw1 = pos1 + R[1, 0] * com[0] + R[1, 1] * com[1] + R[1, 2] * com[2]
    cw2 = pos2 + R[2, 0] * com[0] + R[2, 1] * com[1] + R[2, 2] * com[2]
    f0, f1, f2 = zero, zero, -g * mass  # R (R^T (0, 0, -m g))
    theta = np.empty(4, dtype=out.dtype)
    for k in range(4):
        i0, i1 = _CYCLE[k], _CYCLE[(k + 1) % 4]
        a0 = point[i1, 0] - point[i0, 0]
        a1 = point[i1, 1] - point[i0, 1]
        a2 = point[i1, 2] - point[i0, 2]
        an = _sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        a0, a1, a2 = a0 / an, a1 / an, a2 / an
        if prm[K_AXIS_CENTRE] > 0.5:  # h from c to the axis centre, angle to f_r
            v0 = 0.5 * (point[i0, 0] + point[i1, 0]) - cw0
            v1 = 0.5 * (point[i0, 1] + point[i1, 1]) - cw1
            v2 = 0.5 * (point[i0, 2] + point[i1, 2]) - cw2
            e0, e1, e2 = f0, f1, f2
            # sign of (h x f) . a; angle(h, f)
            x0, x1, x2 = v1 * e2 - v2 * e1, v2 * e0 - v0 * e2, v0 * e1 - v1 * e0
        else:  # force-angle: l_i perpendicular to the axis, f* = (I - a a^t) f
            q0 = point[i1, 0] - cw0
            q1 = point[i1, 1] - cw1
            q2 = point[i1, 2] - cw2
            qa = q0 * a0 + q1 * a1 + q2 * a2
            v0, v1, v2 = q0 - qa * a0, q1 - qa * a1, q2 - qa * a2  # l_i
            fa = f0 * a0 + f1 * a1 + f2 * a2
            e0, e1, e2 = f0 - fa * a0, f1 - fa * a1, f2 - fa * a2  # f_i*
            x0, x1, x2 = v1 * e2 - v2 * e1, v2 * e0 - v0 * e2, v0 * e1 - v1 * e0  # l x f*
        sine = _sqrt(x0 * x0 + x1 * x1 + x2 * x2)
        dot = v0 * e0 + v1 * e1 + v2 * e2
        ang = _atan2(sine, dot)
        if not (x0 * a0 + x1 * a1 + x2 * a2).real > 0.0:
            ang = -ang
        theta[k] = ang
        if ang.real > 0.0:
            phi += k_s / (ang * ang)
        else:
            admissible = False
        phi_ext += k_s * _inverse_square(ang, prm[K_THETA_FLOOR])
    out[PHI] = phi if admissible else zero + math.inf
    bad = not math.isfinite(phi_ext.real)
    out[PHI_EXT] = zero + 1e12 if bad else phi_ext
    # g: lower limits (alpha_i, knee_i per leg), upper limits, clearances, theta, f_n
    for i in range(4):
        out[G0 + 2 * i] = alpha[i] - prm[K_ALO]
        out[G0 + 8 + 2 * i] = prm[K_AHI] - alpha[i]
        d_lo = (cos_knee[i] - prm[K_COS_BLO]) / prm[K_S_BLO]
        d_hi = (prm[K_COS_BHI] - cos_knee[i]) / prm[K_S_BHI]
        knee_neg = prm[K_KNEE_SIGN] < 0.0
        out[G0 + 2 * i + 1] = d_lo if knee_neg else -d_lo
        out[G0 + 8 + 2 * i + 1] = d_hi if knee_neg else -d_hi
        hx, hy = _SX[i] * l_x, _SY[i] * l_y  # hip (first joint anchor), platform
        hw0 = pos0 + R[0, 0] * hx + R[0, 1] * hy
        hw1 = pos1 + R[1, 0] * hx + R[1, 1] * hy
        hw2 = pos2 + R[2, 0] * hx + R[2, 1] * hy
        ground = hw2 - (prm[K_Z0] + hw0 * prm[K_GRADX] + hw1 * prm[K_GRADY])
        out[G0 + 16 + i] = ground - prm[K_CLEARANCE]
        out[G0 + 20 + i] = theta[i] - prm[K_THETA_FLOOR]
        out[G0 + 24 + i] = (force[i, 2] - floor_f) / prm[K_WEIGHT]
        out[Q0 + 2 * i], out[Q0 + 2 * i + 1] = alpha[i], beta[i]
        out[THETA0 + i], out[RHO0 + i] = theta[i], rho[i]
        for ax in range(3):
            out[FORCE0 + 3 * i + ax] = force[i, ax]
    if bad:
        for j in range(N_G):
            out[G0 + j] = zero - 1.0
    out[POS0], out[POS0 + 1], out[POS0 + 2] = pos0, pos1, pos2
    return True


def terms_and_jacobian_into(p, prm, values, jacobian, work):
    """values (N_OUT,) at p (7,) and jacobian (N_OUT, 7) = d values / d p, exact (complex step).

    ``work`` is a complex (N_OUT,) scratch vector. False (values NaN) where the statics are
    singular (L^t L not positive definite).
    """
    n = p.shape[0]
    pc = np.empty(n, dtype=np.complex128)
    for k in range(n):
        for j in range(n):
            pc[j] = p[j]
        pc[k] = p[k] + 1j * STEP
        if not posture_terms_into(pc, prm, work):
            values[:] = math.nan
            jacobian[:, :] = math.nan
            return False
        for j in range(work.shape[0]):
            jacobian[j, k] = work[j].imag / STEP
        if k == 0:
            for j in range(work.shape[0]):
                values[j] = work[j].real
    return True


def values_batch_into(P, prm, values, work):
    """values[b] (N_OUT,) at each posture P[b] (7,), no derivatives (NaN rows: singular)."""
    n = P.shape[1]
    pc = np.empty(n, dtype=np.complex128)
    for b in range(P.shape[0]):
        for j in range(n):
            pc[j] = P[b, j]
        if posture_terms_into(pc, prm, work):
            for j in range(work.shape[0]):
                values[b, j] = work[j].real
        else:
            values[b, :] = math.nan
    return True


def kernel_parameters(problem) -> np.ndarray | None:
    """The float parameter vector of a :class:`~hylos.posture.optimal_problem.PostureProblem`
    for Hylos' closed form on a plane, or None when the kernel does not apply (another vehicle
    or terrain, a joint limit that is not finite)."""
    if not _CONSTANTS:
        from hylos.kinetostatics.statics import GRAVITY
        from hylos.posture.optimal_problem import THETA_FLOOR
        from hylos.terrain.plane import PlaneTerrain

        _CONSTANTS.update(GRAVITY=GRAVITY, THETA_FLOOR=THETA_FLOOR, PlaneTerrain=PlaneTerrain)
    terrain = problem.terrain
    if not (problem.closed and isinstance(terrain, _CONSTANTS["PlaneTerrain"])):
        return None
    if problem.stability_method not in ("force-angle", "axis-centre"):
        return None
    base = _vehicle_parameters(problem)
    if base is None:
        return None
    out = base.copy()
    out[K_NX : K_NZ + 1] = np.asarray(problem.normal, dtype=float).reshape(3)
    out[K_HEIGHT] = float(np.asarray(problem.height).reshape(()))
    out[K_Z0] = terrain.z0
    out[K_GRADX], out[K_GRADY] = terrain._gradient
    out[K_X], out[K_Y] = problem.xy
    out[K_YAW] = problem.yaw
    out[K_KS], out[K_KRHO] = problem.k_s, problem.k_rho
    out[K_PAPER] = 1.0 if problem.contact_model == "paper" else 0.0
    out[K_AXIS_CENTRE] = 1.0 if problem.stability_method == "axis-centre" else 0.0
    out[K_LUMP] = 1.0 if problem.lump_mass else 0.0
    out[K_CLEARANCE] = problem.clearance
    out[K_LOAD_FLOOR] = problem.load_floor
    out[K_WEIGHT] = problem.weight
    out[K_THETA_FLOOR] = _CONSTANTS["THETA_FLOOR"]
    out[K_GRAVITY] = _CONSTANTS["GRAVITY"]
    return out


_CONSTANTS: dict = {}  # kernel_parameters' imports, once (they import this module)


def _vehicle_parameters(problem) -> np.ndarray | None:
    """The vehicle's part of :func:`kernel_parameters` (geometry, masses, joint limits with the
    problem's margin), or None when a limit is not finite or the hips differ; remembered per
    vehicle, margin and limit arrays (read-only copy)."""
    vehicle = problem.vehicle
    cache = vehicle.__dict__.setdefault("_phi_kernel_parameters", {})
    hit = cache.get(problem.joint_margin)
    keys = (problem.q_lo_all, problem.q_hi_all, vehicle.params, vehicle.q_nominal)
    if hit is not None and all(a is b for a, b in zip(hit[0], keys, strict=True)):
        return hit[1]
    out = None
    alo, ahi = problem.q_lo_all[0::2], problem.q_hi_all[0::2]
    # one finite hip range for all legs
    if np.all(problem.lo_mask) and np.all(problem.hi_mask) and np.ptp(alo) == np.ptp(ahi) == 0:
        prm = vehicle.params
        b_lo = prm.beta_min + problem.joint_margin
        b_hi = prm.beta_max - problem.joint_margin
        out = np.zeros(N_PARAMS)
        out[K_LX], out[K_LY], out[K_L1], out[K_L2], out[K_RW] = (
            prm.l_x, prm.l_y, prm.l_1, prm.l_2, prm.r_w,
        )  # fmt: skip
        out[K_M_PLATFORM], out[K_M1], out[K_M2], out[K_MW] = (
            prm.m_platform, prm.m_link_1, prm.m_link_2, prm.m_wheel,
        )  # fmt: skip
        out[K_KNEE_SIGN] = -1.0 if vehicle.q_nominal[0, 1] < 0 else 1.0
        out[K_COS_BLO], out[K_S_BLO] = math.cos(b_lo), abs(math.sin(b_lo)) or 1.0
        out[K_COS_BHI], out[K_S_BHI] = math.cos(b_hi), abs(math.sin(b_hi)) or 1.0
        out[K_ALO], out[K_AHI] = alo[0], ahi[0]
        out.setflags(write=False)
    cache[problem.joint_margin] = (keys, out)
    return out


_COMPILED: dict = {}
_BACKGROUND: list = []  # the background compile process, once per process


def _cached_for_current_source() -> bool:
    """True when numba's cache holds both entry points for this source file."""
    return cached_for_source(__file__, (terms_and_jacobian_into, values_batch_into))


def cached_for_source(source_file, functions) -> bool:
    """True when numba's cache holds every one of ``functions`` (defined in ``source_file``):
    each one's index file read as numba reads it (numba version, SHA-256 of the source, at
    least one entry)."""
    import hashlib
    import pickle
    from pathlib import Path

    import numba

    from hylos._compile_cache import cache_folder_of

    folder = cache_folder_of(source_file)
    if folder is None or not folder.is_dir():
        return False
    stem = Path(source_file).stem
    with open(source_file, "rb") as f:
        stamp = hashlib.sha256(f.read()).digest()
    version = f"{sys.version_info[0]}{sys.version_info[1]}"
    for fn in functions:
        index = folder / f"{stem}.{fn.__name__}-{fn.__code__.co_firstlineno}.py{version}.nbi"
        try:
            with open(index, "rb") as f:
                if pickle.load(f) != numba.__version__:
                    return False
                saved, overloads = pickle.loads(f.read())
        except (OSError, pickle.UnpicklingError, EOFError, ValueError, TypeError):
            return False
        if saved != stamp or not overloads:
            return False
    return True


def kernel_ready() -> bool:
    """The kernel can run now without compiling: compiled in this process, interpreted
    (``HYLOS_JIT=0`` or no numba), or in numba's cache for the current source."""
    if _COMPILED:
        return True
    # a background compile (_BACKGROUND holds its pid) shows in the cache when it is done
    from hylos.control.jit import numba_or_none

    return numba_or_none() is None or _cached_for_current_source()


def compile_in_background() -> None:
    """Start (once per process) the detached warm-up of :func:`hylos.warmup.compile_in_background`
    for the kernel and the compiled SQP around it (:mod:`hylos.posture.sqp`): one mechanism for
    every background compile, one at a time per cache folder, its log ``warmup.log`` in the
    cache folder. Nothing happens when caching is off."""
    from hylos._compile_cache import cache_folder_of
    from hylos.warmup import compile_in_background as start_warmup

    if _BACKGROUND or cache_folder_of(__file__) is None:
        return
    _BACKGROUND.append(start_warmup(("hylos.posture.sqp:compiled_solver",)))


def _compile() -> None:
    from hylos.control.jit import NJIT_OPTIONS, numba_or_none

    numba = numba_or_none()
    if numba is None:
        _COMPILED.update(jacobian=terms_and_jacobian_into, batch=values_batch_into)
        return
    g = globals()
    for name in ("_sqrt", "_cos", "_sin", "_acos", "_atan", "_atan2", "_inverse_square",
                 "posture_terms_into"):  # fmt: skip
        g[name] = numba.njit(**NJIT_OPTIONS)(g[name])
    jac = "boolean(float64[:], float64[:], float64[:], float64[:, :], complex128[:])"
    batch = "boolean(float64[:, :], float64[:], float64[:, :], complex128[:])"
    _COMPILED.update(
        jacobian=numba.njit(jac, **NJIT_OPTIONS)(terms_and_jacobian_into),
        batch=numba.njit(batch, **NJIT_OPTIONS)(values_batch_into),
    )


def compiled_jacobian():
    """:func:`terms_and_jacobian_into` compiled by numba (loaded from the cache after the first
    run), or the interpreted function with ``HYLOS_JIT=0`` or without numba."""
    if not _COMPILED:
        _compile()
    return _COMPILED["jacobian"]


def compiled_values_batch():
    """:func:`values_batch_into`, compiled as :func:`compiled_jacobian`."""
    if not _COMPILED:
        _compile()
    return _COMPILED["batch"]
