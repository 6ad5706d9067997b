"""Contacts, statics and criteria of a batch of postures, compiled with numba (same equations).

The readable reference is :func:`hylos.analysis.evaluate` (and its on-line subset
:func:`hylos.posture.optimal_problem.criteria_terms`); this module computes, for one posture
per run, in loops that numba compiles (``njit(cache=True)``, :mod:`hylos._compile_cache`):

1. the disk contacts ``P_i = C_i - r_w u_i`` (paper slip 7; or the paper's Appendix B-1 point
   straight below the centre) on any terrain of :func:`hylos.terrain.jit.terrain_spec`
   (planes, profiles, heightfields), with the reference's normal passes, the gaps and the
   contact frames (t, l, n) (:func:`contacts_run`);
2. the minimum-norm contact forces of Eq. (13), ``f = L (L^t L)^-1 w_t`` with L of Eq. (4)-(7)
   and w_t the weight at the centre of mass (Eq. 8), L^t L in closed form and solved by its
   3 x 3 Schur complement (no LAPACK call), and the residual |L^t f - w_t|
   (:func:`min_norm_forces_run`);
3. the traction ratios rho_i of Eq. (11), the tip-over angles theta_i of Eq. (10) (force-angle
   or axis-centre, :mod:`hylos.criteria.stability`), m_s and Phi of Eq. (12)
   (:func:`criteria_run`).

The legs' chain is the compiled loop's (:mod:`hylos.sim.kinematic_jit`: Hylos' closed form,
asked for only what 1-3 read, or any kinematic-tree vehicle,
:func:`hylos.posture.fast_chain.compiled_chain_spec`); :func:`evaluate_postures` runs it and
1-3 per posture in one loop, the per-posture functions inlined. Not computed here (the NumPy
:func:`~hylos.analysis.evaluate` does): joint torques (Eq. 9), L, J, an external wrench,
passive joints (the constrained statics), the non-angle margins. :func:`compiled_criteria` is
the front-end: None where the compiled path does not apply (no numba, ``HYLOS_JIT=0``, another
vehicle or terrain); it raises the reference's
:class:`~hylos.errors.SingularConfigurationError` where it would. Tested equal to the
reference to 1e-9 (tests/test_evaluation_jit.py).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass

import numpy as np

from hylos.errors import SingularConfigurationError
from hylos.terrain.jit import PLANE, terrain_height, terrain_normal

#: the terrain queries, rebound to their compiled versions by _compile.
_height = terrain_height
_normal = terrain_normal
#: the legs' chain (hylos.sim.kinematic_jit_step._chain_run: Hylos' closed form, here without
#: the joint anchors and axes; the tree of hylos.model.kinematic_tree), bound to the compiled
#: loop's kernels by _compile.
_chain_run = None
_tree_chain_run = None

#: run status: the results are complete.
OK = 0
#: run status: a wheel axis along its terrain normal (no contact point or frame).
WHEEL_FLAT = 1
#: run status: L^t L is singular (the contacts cannot balance the wrench).
STATICS_SINGULAR = 2

#: tip-over angle methods of :func:`criteria_run` (hylos.criteria.stability.ANGLE_METHODS).
FORCE_ANGLE, AXIS_CENTRE = 0, 1
_METHOD_CODES = {"force-angle": FORCE_ANGLE, "axis-centre": AXIS_CENTRE}


def contacts_run(
    b, pos, R, center, sigma, rw, paper, passes, kind, tp, tk, tb, tdm, nn, point, frame, r, gap,
):  # fmt: skip
    """Contacts of posture b (:func:`hylos.kinetostatics.contact.contact_geometry`) from its
    wheel centres ``center`` and axes ``sigma`` (n, 3) (platform) and pose ``pos[b]``, ``R[b]``:
    ``point[b]`` (world), ``frame`` (n, 3, 3) rows (t, l, n) in world, ``r`` (n, 3) (platform,
    G -> P_i) and ``gap[b]`` [m] out; ``passes`` >= 1 normal queries per wheel (1 on a plane,
    the reference's ``iterations`` elsewhere). nn (3,) is scratch. The disk point ``C - r_w u/|u|``,
    ``u = n - (n . sigma) sigma``, the frame ``t = sigma x n / |sigma x n|``, ``l = n x t``:
    the arithmetic of :func:`~hylos.kinetostatics.contact.disk_point_into` and
    :func:`~hylos.control.jit_tree.contact_frame_into` on scalars, a plane's normal and height
    read from its spec (helpers on arrays cost half the evaluation, bench_throughput.py).
    Returns :data:`OK` or :data:`WHEEL_FLAT`."""
    # the pose in locals: the outputs written below may alias R and pos for the compiler
    R00, R01, R02 = R[b, 0, 0], R[b, 0, 1], R[b, 0, 2]
    R10, R11, R12 = R[b, 1, 0], R[b, 1, 1], R[b, 1, 2]
    R20, R21, R22 = R[b, 2, 0], R[b, 2, 1], R[b, 2, 2]
    g0, g1, g2 = pos[b, 0], pos[b, 1], pos[b, 2]
    nw = center.shape[0]
    # each pass over all the wheels before the next, the same operations per wheel (off a plane
    # the passes chain dependent queries: the wheels' chains then overlap, -20% on a heightmap);
    # between them frame[i] holds the wheel's centre, axis, normal and point[b, i] its point
    for i in range(nw):
        x0, x1, x2 = center[i, 0], center[i, 1], center[i, 2]
        c0 = g0 + (R00 * x0 + R01 * x1 + R02 * x2)
        c1 = g1 + (R10 * x0 + R11 * x1 + R12 * x2)
        c2 = g2 + (R20 * x0 + R21 * x1 + R22 * x2)
        x0, x1, x2 = sigma[i, 0], sigma[i, 1], sigma[i, 2]
        frame[i, 1, 0] = R00 * x0 + R01 * x1 + R02 * x2
        frame[i, 1, 1] = R10 * x0 + R11 * x1 + R12 * x2
        frame[i, 1, 2] = R20 * x0 + R21 * x1 + R22 * x2
        frame[i, 0, 0], frame[i, 0, 1], frame[i, 0, 2] = c0, c1, c2
        if kind == PLANE:
            frame[i, 2, 0], frame[i, 2, 1], frame[i, 2, 2] = tp[3], tp[4], tp[5]
        else:
            _normal(kind, tp, tk, tb, tdm, c0, c1, nn)
            frame[i, 2, 0], frame[i, 2, 1], frame[i, 2, 2] = nn[0], nn[1], nn[2]
    for k in range(passes):
        for i in range(nw):
            c0, c1, c2 = frame[i, 0, 0], frame[i, 0, 1], frame[i, 0, 2]
            s0, s1, s2 = frame[i, 1, 0], frame[i, 1, 1], frame[i, 1, 2]
            if k > 0:
                _normal(kind, tp, tk, tb, tdm, point[b, i, 0], point[b, i, 1], nn)
                frame[i, 2, 0], frame[i, 2, 1], frame[i, 2, 2] = nn[0], nn[1], nn[2]
            n0, n1, n2 = frame[i, 2, 0], frame[i, 2, 1], frame[i, 2, 2]
            if paper:  # Appendix B-1: straight below the centre, platform z
                p0, p1, p2 = c0 - rw[i] * R02, c1 - rw[i] * R12, c2 - rw[i] * R22
            else:
                d = n0 * s0 + n1 * s1 + n2 * s2
                u0, u1, u2 = n0 - d * s0, n1 - d * s1, n2 - d * s2
                un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
                if un < 1e-9:
                    return WHEEL_FLAT
                k_u = rw[i] / un
                p0, p1, p2 = c0 - k_u * u0, c1 - k_u * u1, c2 - k_u * u2
            point[b, i, 0], point[b, i, 1], point[b, i, 2] = p0, p1, p2
    for i in range(nw):
        s0, s1, s2 = frame[i, 1, 0], frame[i, 1, 1], frame[i, 1, 2]
        n0, n1, n2 = frame[i, 2, 0], frame[i, 2, 1], frame[i, 2, 2]
        p0, p1, p2 = point[b, i, 0], point[b, i, 1], point[b, i, 2]
        if kind == PLANE:
            h = tp[0] + (p0 * tp[1] + p1 * tp[2])
        else:
            h = _height(kind, tp, tk, tb, tdm, p0, p1)
        gap[b, i] = n2 * (p2 - h)
        t0, t1, t2 = s1 * n2 - s2 * n1, s2 * n0 - s0 * n2, s0 * n1 - s1 * n0
        tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        if tn < 1e-9:
            return WHEEL_FLAT
        inv_t = 1.0 / tn
        t0, t1, t2 = t0 * inv_t, t1 * inv_t, t2 * inv_t
        frame[i, 0, 0], frame[i, 0, 1], frame[i, 0, 2] = t0, t1, t2
        frame[i, 1, 0] = n1 * t2 - n2 * t1
        frame[i, 1, 1] = n2 * t0 - n0 * t2
        frame[i, 1, 2] = n0 * t1 - n1 * t0
        d0, d1, d2 = p0 - g0, p1 - g1, p2 - g2
        r[i, 0] = d0 * R00 + d1 * R10 + d2 * R20
        r[i, 1] = d0 * R01 + d1 * R11 + d2 * R21
        r[i, 2] = d0 * R02 + d1 * R12 + d2 * R22
    return OK


def min_norm_forces_run(b, frame, r, R, w, f) -> float:
    """Eq. (13) for one posture: f (n, 3) = L (L^t L)^-1 w_t in the contact frames [N].

    ``frame`` (n, 3, 3): each contact's rows (t, l, n) in world; r (n, 3): G -> P_i and w
    (6,): w_t (force, moment about G), platform coordinates; R: R_world_platform. With the
    frames orthonormal, L_i = (-F_i, F_i [r_i]x) (Eq. 4, F_i the frame in platform
    coordinates) gives ``L_i^t L_i = [[I, -[r_i]x], [[r_i]x, |r_i|^2 I - r_i r_i^t]]``, so
    L^t L = [[n I, -[c]x], [[c]x, M]] with c = sum r_i and M = sum (|r_i|^2 I - r_i r_i^t);
    its Schur complement ``S = M + [c]x [c]x / n`` (a 3 x 3 positive definite matrix unless
    the contacts are collinear) gives x = (x_v, x_w) and ``f_i = F_i (r_i x x_w - x_v)``.
    Posture b of the batch arrays R (B, 3, 3) and f (B, n, 3). Returns |L^t f - w_t| (L^t f
    summed from the forces found), NaN where S is singular (f then NaN)."""
    n = r.shape[0]
    c0 = c1 = c2 = 0.0
    m00 = m11 = m22 = m01 = m02 = m12 = 0.0
    for i in range(n):
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        c0 += rx
        c1 += ry
        c2 += rz
        m00 += ry * ry + rz * rz
        m11 += rx * rx + rz * rz
        m22 += rx * rx + ry * ry
        m01 -= rx * ry
        m02 -= rx * rz
        m12 -= ry * rz
    cc = c0 * c0 + c1 * c1 + c2 * c2
    inv_n = 1.0 / n  # reciprocals: four divisions instead of twenty-one (exact for n = 4)
    s00 = m00 + (c0 * c0 - cc) * inv_n
    s11 = m11 + (c1 * c1 - cc) * inv_n
    s22 = m22 + (c2 * c2 - cc) * inv_n
    s01 = m01 + c0 * c1 * inv_n
    s02 = m02 + c0 * c2 * inv_n
    s12 = m12 + c1 * c2 * inv_n
    wf0, wf1, wf2 = w[0], w[1], w[2]
    b0 = w[3] - (c1 * wf2 - c2 * wf1) * inv_n
    b1 = w[4] - (c2 * wf0 - c0 * wf2) * inv_n
    b2 = w[5] - (c0 * wf1 - c1 * wf0) * inv_n
    # Cholesky of S (3 x 3), a relative pivot floor: collinear contacts are singular
    floor = 1e-14 * (s00 + s11 + s22)
    l00 = s00
    if not (l00 > floor and math.isfinite(l00)):
        return _no_forces(b, f)
    l00 = math.sqrt(l00)
    i00 = 1.0 / l00
    l10, l20 = s01 * i00, s02 * i00
    l11 = s11 - l10 * l10
    if not l11 > floor:
        return _no_forces(b, f)
    l11 = math.sqrt(l11)
    i11 = 1.0 / l11
    l21 = (s12 - l20 * l10) * i11
    l22 = s22 - l20 * l20 - l21 * l21
    if not l22 > floor:
        return _no_forces(b, f)
    i22 = 1.0 / math.sqrt(l22)
    y0 = b0 * i00
    y1 = (b1 - l10 * y0) * i11
    y2 = (b2 - l20 * y0 - l21 * y1) * i22
    x2 = y2 * i22
    x1 = (y1 - l21 * x2) * i11
    x0 = (y0 - l10 * x1 - l20 * x2) * i00
    v0 = (wf0 + (c1 * x2 - c2 * x1)) * inv_n  # x_v = (w_F + c x x_w) / n
    v1 = (wf1 + (c2 * x0 - c0 * x2)) * inv_n
    v2 = (wf2 + (c0 * x1 - c1 * x0)) * inv_n
    F0 = F1 = F2 = M0 = M1 = M2 = 0.0
    R00, R01, R02 = R[b, 0, 0], R[b, 0, 1], R[b, 0, 2]  # in locals (f may alias R)
    R10, R11, R12 = R[b, 1, 0], R[b, 1, 1], R[b, 1, 2]
    R20, R21, R22 = R[b, 2, 0], R[b, 2, 1], R[b, 2, 2]
    for i in range(n):
        rx, ry, rz = r[i, 0], r[i, 1], r[i, 2]
        g0 = ry * x2 - rz * x1 - v0  # r_i x x_w - x_v, platform coordinates
        g1 = rz * x0 - rx * x2 - v1
        g2 = rx * x1 - ry * x0 - v2
        gw0 = R00 * g0 + R01 * g1 + R02 * g2
        gw1 = R10 * g0 + R11 * g1 + R12 * g2
        gw2 = R20 * g0 + R21 * g1 + R22 * g2
        ft = frame[i, 0, 0] * gw0 + frame[i, 0, 1] * gw1 + frame[i, 0, 2] * gw2
        fl = frame[i, 1, 0] * gw0 + frame[i, 1, 1] * gw1 + frame[i, 1, 2] * gw2
        fn = frame[i, 2, 0] * gw0 + frame[i, 2, 1] * gw1 + frame[i, 2, 2] * gw2
        f[b, i, 0], f[b, i, 1], f[b, i, 2] = ft, fl, fn
        # L_i^t f_i = (-h_i, -(r_i x h_i)), h_i = F_i^t f_i (platform)
        e0 = frame[i, 0, 0] * ft + frame[i, 1, 0] * fl + frame[i, 2, 0] * fn
        e1 = frame[i, 0, 1] * ft + frame[i, 1, 1] * fl + frame[i, 2, 1] * fn
        e2 = frame[i, 0, 2] * ft + frame[i, 1, 2] * fl + frame[i, 2, 2] * fn
        h0 = R00 * e0 + R10 * e1 + R20 * e2
        h1 = R01 * e0 + R11 * e1 + R21 * e2
        h2 = R02 * e0 + R12 * e1 + R22 * e2
        F0 -= h0
        F1 -= h1
        F2 -= h2
        M0 -= ry * h2 - rz * h1
        M1 -= rz * h0 - rx * h2
        M2 -= rx * h1 - ry * h0
    res = (F0 - wf0) ** 2 + (F1 - wf1) ** 2 + (F2 - wf2) ** 2
    res += (M0 - w[3]) ** 2 + (M1 - w[4]) ** 2 + (M2 - w[5]) ** 2
    return math.sqrt(res)


def _no_forces(b, f) -> float:
    """NaN forces of posture b and a NaN residual (a singular L^t L)."""
    for i in range(f.shape[1]):
        f[b, i, 0] = f[b, i, 1] = f[b, i, 2] = math.nan
    return math.nan


def criteria_run(b, point, com_w, fw_, f, cycle, method, k_s, k_rho, rho, theta) -> float:
    """Posture b of the batch arrays: rho_i (Eq. 11, +inf where f_n <= 0), theta_i of each
    tip-over axis cycle[e] -> cycle[e + 1] (Eq. 10: ``method`` :data:`FORCE_ANGLE` or
    :data:`AXIS_CENTRE`, net force ``fw_`` (3,) at ``com_w``, world) into ``rho``,
    ``theta``; returns Phi of Eq. (12)
    (+inf where some theta_i <= 0 or rho_i is infinite)."""
    admissible = True
    sum_rho = 0.0
    for i in range(f.shape[1]):
        fn = f[b, i, 2]
        ft, fl = f[b, i, 0], f[b, i, 1]
        rho_i = math.sqrt(ft * ft + fl * fl) / fn if fn > 0 else math.inf
        rho[b, i] = rho_i
        if not math.isfinite(rho_i):
            admissible = False
        sum_rho += rho_i * rho_i
    g0, g1, g2 = fw_[0], fw_[1], fw_[2]
    w0, w1, w2 = com_w[b, 0], com_w[b, 1], com_w[b, 2]  # in locals (theta may alias com_w)
    m = cycle.shape[0]
    sum_theta = 0.0
    for e in range(m):
        i0, i1 = cycle[e], cycle[(e + 1) % m]
        a0 = point[b, i1, 0] - point[b, i0, 0]
        a1 = point[b, i1, 1] - point[b, i0, 1]
        a2 = point[b, i1, 2] - point[b, i0, 2]
        inv_a = 1.0 / math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        a0, a1, a2 = a0 * inv_a, a1 * inv_a, a2 * inv_a
        if method == AXIS_CENTRE:
            u0 = 0.5 * (point[b, i0, 0] + point[b, i1, 0]) - w0
            u1 = 0.5 * (point[b, i0, 1] + point[b, i1, 1]) - w1
            u2 = 0.5 * (point[b, i0, 2] + point[b, i1, 2]) - w2
            v0, v1, v2 = g0, g1, g2
            c0, c1, c2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0  # h x f
            sign = 1.0 if c0 * a0 + c1 * a1 + c2 * a2 > 0 else -1.0
        else:
            e0, e1, e2 = point[b, i1, 0] - w0, point[b, i1, 1] - w1, point[b, i1, 2] - w2
            k = e0 * a0 + e1 * a1 + e2 * a2
            l0, l1, l2 = e0 - k * a0, e1 - k * a1, e2 - k * a2  # l_i
            k = g0 * a0 + g1 * a1 + g2 * a2
            u0, u1, u2 = g0 - k * a0, g1 - k * a1, g2 - k * a2  # f_i*
            v0, v1, v2 = l0, l1, l2
            c0, c1, c2 = u1 * v2 - u2 * v1, u2 * v0 - u0 * v2, u0 * v1 - u1 * v0  # f* x l
            sign = 1.0 if -(c0 * a0 + c1 * a1 + c2 * a2) > 0 else -1.0  # (l x f*) . a
        ang = sign * math.atan2(math.sqrt(c0 * c0 + c1 * c1 + c2 * c2), u0 * v0 + u1 * v1 + u2 * v2)
        theta[b, e] = ang
        if not ang > 0:
            admissible = False
        else:
            sum_theta += 1.0 / ang**2
    if not admissible:
        return math.inf
    return k_s * sum_theta + k_rho * sum_rho


def _posture_run(
    b, center, sigma, com, mass, pos, R, rw, paper, passes, terrain, cycle, method, lump, gravity,
    k_s, k_rho, scratch, out,
):  # fmt: skip
    """Contacts, Eq. (13) forces and criteria of posture b (module docstring) from its chain:
    center, sigma (n, 3), com (3,) [platform frame]; ``terrain`` = (kind, tp, tk, tb, tdm);
    ``out`` = (forces, rho, theta, margin, phi, gap, point, com_w, residual, status), written at
    index b as in :func:`evaluate_batch`; ``scratch`` = (nn, frame, r, w, cp, fnet). (Under 30
    arguments: Python compiles a longer call as ``f(*args)``, which numba cannot inline.)"""
    kind, tp, tk, tb, tdm = terrain
    nn, frame, r, w, cp, fnet = scratch
    forces, rho, theta, margin, phi, gap, point, com_w, residual, status = out
    st = contacts_run(
        b, pos, R, center, sigma, rw, paper, passes, kind, tp, tk, tb, tdm, nn, point, frame, r,
        gap,
    )  # fmt: skip
    if st != OK:
        status[b] = st
        return
    for a in range(3):
        cp[a] = 0.0 if lump else com[a]
    # w_t of Eq. (8): the weight at the COM, platform coordinates (applied_wrench)
    fx = mass * (R[b, 2, 0] * -gravity)
    fy = mass * (R[b, 2, 1] * -gravity)
    fz = mass * (R[b, 2, 2] * -gravity)
    w[0], w[1], w[2] = fx, fy, fz
    w[3] = cp[1] * fz - cp[2] * fy
    w[4] = cp[2] * fx - cp[0] * fz
    w[5] = cp[0] * fy - cp[1] * fx
    residual[b] = min_norm_forces_run(b, frame, r, R, w, forces)
    scale = math.sqrt(fx * fx + fy * fy + fz * fz + w[3] ** 2 + w[4] ** 2 + w[5] ** 2)
    status[b] = OK
    if not (residual[b] <= 1e-6 * (scale + 1e-300)):
        status[b] = STATICS_SINGULAR  # no forces: rho = inf, Phi = inf (theta still)
        _no_forces(b, forces)
    for a in range(3):
        com_w[b, a] = pos[b, a] + (R[b, a, 0] * cp[0] + R[b, a, 1] * cp[1] + R[b, a, 2] * cp[2])
        fnet[a] = R[b, a, 0] * fx + R[b, a, 1] * fy + R[b, a, 2] * fz
    phi[b] = criteria_run(b, point, com_w, fnet, forces, cycle, method, k_s, k_rho, rho, theta)
    lo = math.inf
    for e in range(theta.shape[1]):
        lo = min(lo, theta[b, e])
    margin[b] = lo


def evaluate_batch(
    center, sigma, com, mass, pos, R, rw, paper, passes, kind, tp, tk, tb, tdm,
    cycle, method, lump, gravity, k_s, k_rho,
    forces, rho, theta, margin, phi, gap, point, com_w, residual, status,
):  # fmt: skip
    """Contacts, Eq. (13) forces and criteria of B postures (module docstring) from their
    chain: center, sigma (B, n, 3), com (B, 3) [platform frame], mass [kg]; pose pos (B, 3), R
    (B, 3, 3). Out: forces (B, n, 3), rho, gap (B, n), theta (B, n_axes), margin, phi,
    residual, status (B,), point (B, n, 3), com_w (B, 3) (world)."""
    n = center.shape[1]
    nn, frame, r, w, cp, fnet = (
        np.empty(3), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty(6), np.empty(3), np.empty(3)
    )  # fmt: skip
    scratch = (nn, frame, r, w, cp, fnet)
    terrain = (kind, tp, tk, tb, tdm)
    out = (forces, rho, theta, margin, phi, gap, point, com_w, residual, status)
    for b in range(center.shape[0]):
        _posture_run(
            b, center[b], sigma[b], com[b], mass, pos, R, rw, paper, passes, terrain, cycle,
            method, lump, gravity, k_s, k_rho, scratch, out,
        )  # fmt: skip


def evaluate_postures(
    q, chain, mass, pos, R, rw, paper, passes, kind, tp, tk, tb, tdm,
    cycle, method, lump, gravity, k_s, k_rho,
    forces, rho, theta, margin, phi, gap, point, com_w, residual, status,
):  # fmt: skip
    """:func:`evaluate_batch` of B postures from their joint coordinates q (B, n, k): each
    posture's chain (``chain`` as :func:`hylos.sim.kinematic_jit_batch.chain_batch`: Hylos'
    closed form, Eq. B-1, B-5, or a kinematic tree) into scratch, then its contacts, forces
    and criteria, in one loop (nothing per posture is allocated or written but the outputs)."""
    kind_c, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel = chain
    B, n, k = q.shape[0], q.shape[1], q.shape[2]
    nb = t_i.shape[0]
    pts, X, Rw, acc = np.empty(15), np.empty((nb, 3)), np.empty((nb, 3, 3)), np.empty((nb, 3))
    center, sigma, com = np.empty((n, 3)), np.empty((n, 3)), np.empty(3)
    axis, anchor = np.empty((n, k, 3)), np.empty((n, k, 3))
    nn, frame, r, w, cp, fnet = (
        np.empty(3), np.empty((n, 3, 3)), np.empty((n, 3)), np.empty(6), np.empty(3), np.empty(3)
    )  # fmt: skip
    scratch = (nn, frame, r, w, cp, fnet)
    terrain = (kind, tp, tk, tb, tdm)
    out = (forces, rho, theta, margin, phi, gap, point, com_w, residual, status)
    for b in range(B):
        if kind_c == 0:
            _chain_run(
                q, b, M, hinge, leg_mass, total, pts, center, sigma, axis, anchor, com, False
            )
        else:
            _tree_chain_run(
                q[b], t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center, sigma, axis, anchor, com
            )
        _posture_run(
            b, center, sigma, com, mass, pos, R, rw, paper, passes, terrain, cycle, method, lump,
            gravity, k_s, k_rho, scratch, out,
        )  # fmt: skip


#: numba options of this module's kernels (set by _compile_physics: cache off when stale)
_OPTIONS: dict = {}


def _compile_physics():
    """{name: compiled function} of the per-posture physics (contacts, Eq. 13, Eq. 10-12) and
    :func:`evaluate_batch`, or None (no numba, or HYLOS_JIT=0)."""
    from hylos._jit import NJIT_OPTIONS, numba_or_none

    numba = numba_or_none()
    if numba is None:
        return None
    from hylos.terrain.jit import compiled_queries

    queries = compiled_queries()
    g = globals()
    g["_height"], g["_normal"] = queries["terrain_height"], queries["terrain_normal"]
    _OPTIONS.update(NJIT_OPTIONS, cache=NJIT_OPTIONS["cache"] and _cache_is_fresh())
    # the per-posture functions are inlined into their loops (numba IR): a call per posture
    # with some thirty array arguments cost a third of the evaluation (benchmarks/
    # bench_throughput.py), and one loop lets the compiler hoist its invariants
    names = ("contacts_run", "_no_forces", "min_norm_forces_run", "criteria_run", "_posture_run")
    for name in names:  # callees first
        g[name] = numba.njit(inline="always", **_OPTIONS)(g[name])
    g["evaluate_batch"] = numba.njit(**_OPTIONS)(g["evaluate_batch"])
    names = ("evaluate_batch", "contacts_run", "min_norm_forces_run", "criteria_run")
    return {name: g[name] for name in names}


def _compile():
    """:func:`compiled_physics` and the fused :func:`evaluate_postures` (its chain: the
    compiled loop's, :mod:`hylos.sim.kinematic_jit`), or None."""
    physics = compiled_physics()
    if physics is None:
        return None
    from hylos.sim.kinematic_jit import compiled_kernels

    if compiled_kernels() is None:
        return None
    import numba

    import hylos.sim.kinematic_jit_batch as batch_module
    import hylos.sim.kinematic_jit_step as step_module

    g = globals()
    # Hylos' closed-form chain inlined (its source: kinematic_jit_step, also compiled there)
    chain_source = getattr(step_module._chain_run, "py_func", step_module._chain_run)
    g["_chain_run"] = numba.njit(inline="always", **_OPTIONS)(chain_source)
    g["_tree_chain_run"] = batch_module._tree_chain_run  # compiled by compiled_kernels
    g["evaluate_postures"] = numba.njit(**_OPTIONS)(g["evaluate_postures"])
    return dict(physics, evaluate_postures=g["evaluate_postures"])


def _cache_is_fresh() -> bool:
    """Delete this module's numba cache files if a file its kernels embed changed since they
    were written (numba's cache only checks this file: hylos/terrain/jit.py and the chain's
    hylos/sim/kinematic_jit_step.py and hylos/model/kinematic_tree.py;
    :func:`hylos._compile_cache.drop_stale_cache`). True if caching is safe."""
    import hylos.model.kinematic_tree as tree_module
    import hylos.sim.kinematic_jit_step as step_module
    import hylos.terrain.jit as terrain_module
    from hylos._compile_cache import drop_stale_cache

    sources = [m.__file__ for m in (terrain_module, step_module, tree_module)]
    stamp = "evaluation_jit.jit-sha256"
    return drop_stale_cache(__file__, "evaluation_jit.*-*.nb*", stamp, sources)


@functools.cache
def compiled_physics() -> dict | None:
    """The compiled per-posture physics (compiled or loaded from the cache on first use), or
    None: ``contacts_run``, ``min_norm_forces_run`` and ``criteria_run`` (the kinematic
    engine's logged criteria call them, :mod:`hylos.sim.kinematic_jit_criteria`) and
    ``evaluate_batch``."""
    return _compile_physics()


@functools.cache
def compiled_evaluation_kernels() -> dict | None:
    """:func:`compiled_physics` and ``evaluate_postures`` (chain, contacts, forces and criteria
    in one loop, what :func:`compiled_criteria` calls), or None."""
    return _compile()


@dataclass(frozen=True)
class CompiledCriteria:
    """Batched results of :func:`compiled_criteria` (leading batch axes ``...``): forces
    (..., n, 3) [N] in the contact frames (Eq. 13), rho (..., n) (Eq. 11), theta (..., n_axes)
    [rad] (Eq. 10), margin m_s (...) [rad], phi (...) (Eq. 12), gap (..., n) [m], point_world
    (..., n, 3) and com_world (..., 3) [m], residual (...) |L^t f - w_t|."""

    forces: np.ndarray
    rho: np.ndarray
    theta: np.ndarray
    margin: np.ndarray
    phi: np.ndarray
    gap: np.ndarray
    point_world: np.ndarray
    com_world: np.ndarray
    residual: np.ndarray


def compiled_criteria(
    vehicle,
    q: np.ndarray,
    position: np.ndarray,
    R_world_platform: np.ndarray,
    terrain,
    contact_model: str = "exact",
    stability_method: str = "force-angle",
    lump_mass: bool = False,
    k_s: float = 1.0,
    k_rho: float = 1.0,
    gravity: float = 9.81,
    iterations: int = 3,
    strict: bool = True,
) -> CompiledCriteria | None:
    """Contacts, Eq. (13) forces and the criteria of a batch (module docstring), or None when
    the compiled path does not apply. q (..., n, k), position (..., 3), R (..., 3, 3) as in
    :func:`hylos.analysis.evaluate` (already checked by the caller: finite, rotations).

    Raises :class:`~hylos.errors.SingularConfigurationError` where the reference does (a wheel
    axis along its normal; contacts that cannot balance the wrench). With ``strict=False``
    (the optimiser's :func:`~hylos.posture.optimal_problem.criteria_terms`, which never checks
    the statics) contacts that cannot balance the wrench give NaN forces, rho = inf and
    Phi = inf there instead."""
    from hylos.criteria.objective import check_weights
    from hylos.posture.fast_chain import compiled_chain_spec
    from hylos.terrain.jit import raise_if_off, terrain_spec

    check_weights(k_s, k_rho)
    method = _METHOD_CODES.get(stability_method)
    if method is None or contact_model not in ("exact", "paper") or vehicle.passive_groups:
        return None  # passive joints: the constrained statics of the reference
    spec = compiled_chain_spec(vehicle)
    tspec = terrain_spec(terrain)
    if spec is None or tspec is None:
        return None
    kernels = compiled_evaluation_kernels()
    if kernels is None:
        return None
    _, chain, mass = spec
    q = np.asarray(q, dtype=float)
    n, k = q.shape[-2:]
    batch = q.shape[:-2]
    B = int(np.prod(batch, dtype=int))
    flat_q = np.ascontiguousarray(q.reshape(B, n, k))
    pos = np.ascontiguousarray(np.broadcast_to(position, batch + (3,)).reshape(B, 3), float)
    R = np.ascontiguousarray(
        np.broadcast_to(R_world_platform, batch + (3, 3)).reshape(B, 3, 3), float
    )
    cycle = np.asarray(vehicle.support_cycle, dtype=np.int64)
    m = cycle.size
    rw = np.ascontiguousarray(np.broadcast_to(vehicle.wheel_radius, (n,)), dtype=float)
    # the outputs in one block: as ten arrays (7 MB at 20,000 postures) malloc gave them back to
    # the OS after each call, the next faulting them in again (~1,650 page faults, 1/5 of it)
    shapes = ((n, 3), (n, 3), (n,), (n,), (m,), (), (), (), (3,), ())
    ends = np.cumsum([B * math.prod(s) for s in shapes])
    block = np.empty(int(ends[-1]))
    forces, point, rho, gap, theta, margin, phi, residual, com_w, status = (
        block[e - B * math.prod(s) : e].reshape((B, *s)) for s, e in zip(shapes, ends, strict=True)
    )
    status = status.view(np.int64)  # same size as float64
    status[:] = 0
    passes = 1 if terrain.planar else max(int(iterations), 1)
    kind, tp, tk, tb, tdm = tspec
    kernels["evaluate_postures"](
        flat_q, chain, mass, pos, R, rw, contact_model == "paper", passes, kind, tp, tk, tb,
        tdm, cycle, method, bool(lump_mass), float(gravity), float(k_s), float(k_rho), forces,
        rho, theta, margin, phi, gap, point, com_w, residual, status,
    )  # fmt: skip
    raise_if_off(terrain, tspec)
    if np.any(status == WHEEL_FLAT):
        raise SingularConfigurationError(
            "a wheel axis is parallel to the terrain normal (wheel lying flat): the contact frame "
            "t = sigma x n is undefined; keep each wheel plane within 90 deg of the normal"
        )
    if strict and np.any(status == STATICS_SINGULAR):
        raise SingularConfigurationError(
            "L^t L is singular: the contacts cannot balance an arbitrary wrench (fewer than three "
            "non-collinear contacts?)"
        )

    return CompiledCriteria(
        forces=forces.reshape(batch + (n, 3)),
        rho=rho.reshape(batch + (n,)),
        theta=theta.reshape(batch + (m,)),
        margin=margin.reshape(batch),
        phi=phi.reshape(batch),
        gap=gap.reshape(batch + (n,)),
        point_world=point.reshape(batch + (n, 3)),
        com_world=com_w.reshape(batch + (3,)),
        residual=residual.reshape(batch),
    )
