"""The quasi-static criteria of the kinematic engine's logged samples, compiled (numba).

:func:`criteria_batch` gives, per sample, what :func:`hylos.sim.kinematic_log.
quasi_static_criteria` gives, with the same operations: the contacts on the terrain
(:func:`hylos.kinetostatics.contact_geometry`: disk contact, paper slip 7, three normal
passes off a plane; contact frames t = sigma x n, l = n x t), the locomotion rows of Eq. (4)
of the supporting wheels, the weight at the COM (Eq. 8), the minimum-norm contact forces of
Eq. (13) ``f = L (L^t L)^-1 w`` (6 x 6 solve by Gaussian elimination with partial pivoting),
the traction ratios of Eq. (11), the tip-over angles of Eq. (10) ("force-angle" or
"axis-centre", :func:`hylos.criteria.stability.tipover_angles`), the margin and Phi of
Eq. (12) (K_s = K_rho = 1). Samples on a subset of the wheels follow
``_support_criteria``: a lifted wheel carries no force (rho = inf, Phi = inf), the axes join
the supporting wheels in support-cycle order, two wheels give the angle about their line both
ways (margin <= 0), fewer -pi/2. Beside them, the static and energy margins of every axis
and their minima (:func:`hylos.criteria.margins.classical_margins`: the COM's signed distance
to the vertical plane of the axis, and m g times the signed rise of the COM to tip over it;
two wheels: their line both ways, minima <= 0; fewer: 0).

A sample whose contact frame or statics is singular gets ``status = 1`` and its outputs are not
set: the caller then runs the NumPy pass, which raises the error naming the cause.
"""

from __future__ import annotations

import math

import numpy as np

from hylos.sim.kinematic_jit_batch import chain_into, make_work
from hylos.terrain.jit import terrain_height, terrain_normal

#: the terrain queries (hylos.terrain.jit), rebound to their compiled versions by the compiler.
_height = terrain_height
_normal = terrain_normal
#: tipover angle methods of :func:`criteria_batch` (hylos.criteria.stability.ANGLE_METHODS).
FORCE_ANGLE, AXIS_CENTRE = 0, 1


def _sample_criteria(
    s, p, R, center, sigma, com, on, rw, kind, tp, tk, tb, tdm, paper_model, iterations,
    method, cycle, mass, gravity, cw, sw, nn, point, F, r, WL, A, x, sub, th, dd, ee,
    force, rho, theta, margin, phi, ax_static, ax_energy, static, energy,
):  # fmt: skip
    """The criteria of sample s into force[s], rho[s], theta[s], margin[s], phi[s],
    ax_static[s], ax_energy[s], static[s], energy[s]; returns 1 where the contact frames or
    the statics are singular, else 0 (module docstring)."""
    nw = center.shape[0]
    n_sup = 0
    for i in range(nw):
        if on[i]:
            n_sup += 1
    for i in range(nw):
        rho[s, i] = np.inf
        for c in range(3):
            force[s, i, c] = 0.0
    for a in range(cycle.shape[0]):
        theta[s, a] = np.nan
        ax_static[s, a] = np.nan
        ax_energy[s, a] = np.nan
    phi[s] = np.inf
    static[s] = 0.0
    energy[s] = 0.0
    if n_sup < 2:
        margin[s] = -np.pi / 2
        return 0
    # contacts (contact_geometry): centre, axis, normal passes, frames, r
    for i in range(nw):
        for a in range(3):
            rc = center[i, 0] * R[a, 0] + center[i, 1] * R[a, 1] + center[i, 2] * R[a, 2]
            cw[i, a] = p[a] + rc
            sw[i, a] = sigma[i, 0] * R[a, 0] + sigma[i, 1] * R[a, 1] + sigma[i, 2] * R[a, 2]
        _normal(kind, tp, tk, tb, tdm, cw[i, 0], cw[i, 1], nn)
        for it in range(iterations):
            if it > 0:
                _normal(kind, tp, tk, tb, tdm, point[i, 0], point[i, 1], nn)
            if paper_model:
                for a in range(3):
                    point[i, a] = cw[i, a] - rw[i] * R[a, 2]
                continue
            d = nn[0] * sw[i, 0] + nn[1] * sw[i, 1] + nn[2] * sw[i, 2]
            u0, u1, u2 = nn[0] - d * sw[i, 0], nn[1] - d * sw[i, 1], nn[2] - d * sw[i, 2]
            un = math.sqrt(u0 * u0 + u1 * u1 + u2 * u2)
            if un < 1e-9:
                return 1
            point[i, 0] = cw[i, 0] - rw[i] * (u0 / un)
            point[i, 1] = cw[i, 1] - rw[i] * (u1 / un)
            point[i, 2] = cw[i, 2] - rw[i] * (u2 / un)
        s0, s1, s2 = sw[i, 0], sw[i, 1], sw[i, 2]
        n0, n1, n2 = nn[0], nn[1], nn[2]
        t0, t1, t2 = s1 * n2 - s2 * n1, s2 * n0 - s0 * n2, s0 * n1 - s1 * n0
        tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
        if tn < 1e-9:
            return 1
        t0, t1, t2 = t0 / tn, t1 / tn, t2 / tn
        l0, l1, l2 = n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0
        for c in range(3):  # frame_p = frame_w @ R: rows t, l, n in platform coordinates
            F[i, 0, c] = t0 * R[0, c] + t1 * R[1, c] + t2 * R[2, c]
            F[i, 1, c] = l0 * R[0, c] + l1 * R[1, c] + l2 * R[2, c]
            F[i, 2, c] = n0 * R[0, c] + n1 * R[1, c] + n2 * R[2, c]
        d0, d1, d2 = point[i, 0] - p[0], point[i, 1] - p[1], point[i, 2] - p[2]
        for c in range(3):
            r[i, c] = R[0, c] * d0 + R[1, c] * d1 + R[2, c] * d2
    # the applied force (Eq. 8) in the world, the COM in the world
    gp0, gp1, gp2 = R[2, 0] * -gravity, R[2, 1] * -gravity, R[2, 2] * -gravity
    fx, fy, fz = mass * gp0, mass * gp1, mass * gp2
    cx, cy, cz = com[0], com[1], com[2]
    fw0 = R[0, 0] * fx + R[0, 1] * fy + R[0, 2] * fz
    fw1 = R[1, 0] * fx + R[1, 1] * fy + R[1, 2] * fz
    fw2 = R[2, 0] * fx + R[2, 1] * fy + R[2, 2] * fz
    c0 = p[0] + (R[0, 0] * cx + R[0, 1] * cy + R[0, 2] * cz)
    c1 = p[1] + (R[1, 0] * cx + R[1, 1] * cy + R[1, 2] * cz)
    c2 = p[2] + (R[2, 0] * cx + R[2, 1] * cy + R[2, 2] * cz)
    weight = math.sqrt(fw0 * fw0 + fw1 * fw1 + fw2 * fw2)
    if not (math.isfinite(weight) and weight > 0):
        return 1  # no vertical: the NumPy pass raises
    up0, up1, up2 = -fw0 / weight, -fw1 / weight, -fw2 / weight
    # the support's axes: the support cycle restricted to the supporting wheels (two: the pair)
    m = 0
    if n_sup == 2:
        for i in range(nw):
            if on[i]:
                sub[m] = i
                m += 1
    else:
        for a in range(cycle.shape[0]):
            if on[cycle[a]]:
                sub[m] = cycle[a]
                m += 1
    worst = np.inf
    worst_d = np.inf
    worst_e = np.inf
    for j in range(m):
        i0, i1 = sub[j], sub[(j + 1) % m]
        a0 = point[i1, 0] - point[i0, 0]
        a1 = point[i1, 1] - point[i0, 1]
        a2 = point[i1, 2] - point[i0, 2]
        an = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if not an > 0:
            return 1  # coinciding contacts: the NumPy pass raises
        a0, a1, a2 = a0 / an, a1 / an, a2 / an
        # static margin d_i: the COM from P_i along the inward horizontal up x a
        k0, k1, k2 = up1 * a2 - up2 * a1, up2 * a0 - up0 * a2, up0 * a1 - up1 * a0
        kn = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
        k0, k1, k2 = k0 / kn, k1 / kn, k2 / kn
        q0, q1, q2 = c0 - point[i0, 0], c1 - point[i0, 1], c2 - point[i0, 2]
        dd[j] = q0 * k0 + q1 * k1 + q2 * k2
        # energy margin: m g times the COM's rise to the vertical plane of the axis
        qa = q0 * a0 + q1 * a1 + q2 * a2
        e0, e1, e2 = q0 - qa * a0, q1 - qa * a1, q2 - qa * a2
        ua = up0 * a0 + up1 * a1 + up2 * a2
        cos_psi = math.sqrt(min(max(1.0 - ua**2, 0.0), 1.0))
        rise = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) * cos_psi - (e0 * up0 + e1 * up1 + e2 * up2)
        rise = max(rise, 0.0)
        ee[j] = weight * (rise if dd[j] >= 0 else -rise)
        worst_d = min(worst_d, dd[j])
        worst_e = min(worst_e, ee[j])
        if method == AXIS_CENTRE:
            h0 = 0.5 * (point[i0, 0] + point[i1, 0]) - c0
            h1 = 0.5 * (point[i0, 1] + point[i1, 1]) - c1
            h2 = 0.5 * (point[i0, 2] + point[i1, 2]) - c2
            x0, x1, x2 = h1 * fw2 - h2 * fw1, h2 * fw0 - h0 * fw2, h0 * fw1 - h1 * fw0
            ang = math.atan2(math.sqrt(x0 * x0 + x1 * x1 + x2 * x2), h0 * fw0 + h1 * fw1 + h2 * fw2)
            sign = 1.0 if x0 * a0 + x1 * a1 + x2 * a2 > 0 else -1.0
        else:
            e0, e1, e2 = point[i1, 0] - c0, point[i1, 1] - c1, point[i1, 2] - c2
            ea = e0 * a0 + e1 * a1 + e2 * a2
            v0, v1, v2 = e0 - ea * a0, e1 - ea * a1, e2 - ea * a2  # l_i
            fa = fw0 * a0 + fw1 * a1 + fw2 * a2
            g0, g1, g2 = fw0 - fa * a0, fw1 - fa * a1, fw2 - fa * a2  # f_i*
            x0, x1, x2 = g1 * v2 - g2 * v1, g2 * v0 - g0 * v2, g0 * v1 - g1 * v0
            ang = math.atan2(math.sqrt(x0 * x0 + x1 * x1 + x2 * x2), g0 * v0 + g1 * v1 + g2 * v2)
            y0, y1, y2 = -x0, -x1, -x2  # l_i x f_i* = -(f_i* x l_i)
            sign = 1.0 if y0 * a0 + y1 * a1 + y2 * a2 > 0 else -1.0
        th[j] = sign * ang
        worst = min(worst, th[j])
    if n_sup == 2:
        margin[s] = min(worst, 0.0)
        static[s] = min(worst_d, 0.0)
        energy[s] = min(worst_e, 0.0)
        return 0
    margin[s] = worst
    static[s] = worst_d
    energy[s] = worst_e
    # statics, Eq. (13): rows L_i = [-F_i, F_i x r_i] of the supporting wheels, in wheel order
    rows = 0
    for i in range(nw):
        if not on[i]:
            continue
        for a in range(3):
            f0, f1, f2 = F[i, a, 0], F[i, a, 1], F[i, a, 2]
            WL[rows, 0], WL[rows, 1], WL[rows, 2] = -f0, -f1, -f2
            WL[rows, 3] = f1 * r[i, 2] - f2 * r[i, 1]
            WL[rows, 4] = f2 * r[i, 0] - f0 * r[i, 2]
            WL[rows, 5] = f0 * r[i, 1] - f1 * r[i, 0]
            rows += 1
    w0, w1, w2 = fx, fy, fz
    w3, w4, w5 = cy * fz - cz * fy, cz * fx - cx * fz, cx * fy - cy * fx
    for a in range(6):
        for b in range(6):
            acc = 0.0
            for k in range(rows):
                acc += WL[k, a] * WL[k, b]
            A[a, b] = acc
    x[0], x[1], x[2], x[3], x[4], x[5] = w0, w1, w2, w3, w4, w5
    for col in range(6):  # Gaussian elimination with partial pivoting
        piv = col
        for k in range(col + 1, 6):
            if abs(A[k, col]) > abs(A[piv, col]):
                piv = k
        if not abs(A[piv, col]) > 0.0:
            return 1
        if piv != col:
            for b in range(6):
                A[col, b], A[piv, b] = A[piv, b], A[col, b]
            x[col], x[piv] = x[piv], x[col]
        for k in range(col + 1, 6):
            fac = A[k, col] / A[col, col]
            for b in range(col, 6):
                A[k, b] -= fac * A[col, b]
            x[k] -= fac * x[col]
    for col in range(5, -1, -1):
        acc = x[col]
        for b in range(col + 1, 6):
            acc -= A[col, b] * x[b]
        x[col] = acc / A[col, col]
    res = np.zeros(6)
    k = 0
    for i in range(nw):
        if not on[i]:
            continue
        for a in range(3):
            fv = 0.0
            for c in range(6):
                fv += WL[k, c] * x[c]
            force[s, i, a] = fv
            for c in range(6):
                res[c] += WL[k, c] * fv
            k += 1
    e = (res[0] - w0) ** 2 + (res[1] - w1) ** 2 + (res[2] - w2) ** 2
    e += (res[3] - w3) ** 2 + (res[4] - w4) ** 2 + (res[5] - w5) ** 2
    wn = math.sqrt(w0 * w0 + w1 * w1 + w2 * w2 + w3 * w3 + w4 * w4 + w5 * w5) + 1e-300
    if not (math.isfinite(e) and math.sqrt(e) <= 1e-6 * wn):
        return 1
    admissible = n_sup == nw
    acc = 0.0
    for i in range(nw):  # Eq. (11)
        if on[i]:
            fn = force[s, i, 2]
            rho[s, i] = math.hypot(force[s, i, 0], force[s, i, 1]) / fn if fn > 0 else np.inf
        admissible = admissible and math.isfinite(rho[s, i])
    if n_sup == nw:
        for j in range(m):
            theta[s, j] = th[j]
            ax_static[s, j] = dd[j]
            ax_energy[s, j] = ee[j]
    else:  # column a-b of the full cycle holds the axis a-b only when b also supports
        n_axes = cycle.shape[0]
        for j in range(m):
            a_leg, b_leg = sub[j], sub[(j + 1) % m]
            for c in range(n_axes):
                if cycle[c] == a_leg and cycle[(c + 1) % n_axes] == b_leg:
                    theta[s, c] = th[j]
                    ax_static[s, c] = dd[j]
                    ax_energy[s, c] = ee[j]
    for j in range(m):  # Eq. (12), K_s = K_rho = 1
        admissible = admissible and th[j] > 0
    if admissible:
        acc = 0.0
        for j in range(m):
            acc += 1.0 / th[j] ** 2
        acc2 = 0.0
        for i in range(nw):
            acc2 += rho[s, i] ** 2
        phi[s] = acc + acc2
    return 0


def criteria_batch(
    q, position, R, on, chain, rw, kind, tp, tk, tb, tdm, paper_model, iterations, method,
    cycle, mass, gravity, force, rho, theta, margin, phi, ax_static, ax_energy, static, energy,
    status,
):  # fmt: skip
    """Criteria of S samples (module docstring): q (S, n, k), position (S, 3), R (S, 3, 3)
    world from platform, on (S, n) the supporting wheels; chain as ``chain_batch``; out force
    (S, n, 3) [N, contact frames], rho (S, n), theta (S, n_axes) [rad], margin (S,), phi (S,),
    ax_static (S, n_axes) [m], ax_energy (S, n_axes) [J], static (S,) [m], energy (S,) [J],
    status (S,) 0 or 1 (singular: outputs not set). Returns the number of singular samples."""
    S, nw, nj = q.shape[0], q.shape[1], q.shape[2]
    center = np.empty((S, nw, 3))
    sigma = np.empty((S, nw, 3))
    axis = np.empty((S, nw, nj, 3))
    anchor = np.empty((S, nw, nj, 3))
    com = np.empty((S, 3))
    chain_into(q, chain, center, sigma, axis, anchor, com, make_work(nw, chain[5].shape[0]))
    cw = np.empty((nw, 3))
    sw = np.empty((nw, 3))
    nn = np.empty(3)
    point = np.empty((nw, 3))
    F = np.empty((nw, 3, 3))
    r = np.empty((nw, 3))
    WL = np.empty((3 * nw, 6))
    A = np.empty((6, 6))
    x = np.empty(6)
    sub = np.empty(max(nw, cycle.shape[0]), dtype=np.int64)
    th = np.empty(max(nw, cycle.shape[0]))
    dd = np.empty(max(nw, cycle.shape[0]))
    ee = np.empty(max(nw, cycle.shape[0]))
    bad = 0
    for s in range(S):
        status[s] = _sample_criteria(
            s, position[s], R[s], center[s], sigma[s], com[s], on[s], rw, kind, tp, tk, tb,
            tdm, paper_model, iterations, method, cycle, mass, gravity, cw, sw, nn, point, F,
            r, WL, A, x, sub, th, dd, ee, force, rho, theta, margin, phi, ax_static, ax_energy,
            static, energy,
        )  # fmt: skip
        bad += status[s]
    return bad
