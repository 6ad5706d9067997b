"""The quasi-static criteria of the kinematic engine's logged samples, compiled (numba).

:func:`criteria_batch` gives, per sample, what :func:`hylos.sim.kinematic_log.
quasi_static_criteria` gives. The physics is the compiled evaluation's
(:mod:`hylos.kinetostatics.evaluation_jit`, one compiled copy of each equation): the contacts
on the terrain (``contacts_run``: disk contact, paper slip 7, three normal passes off a plane;
contact frames t = sigma x n, l = n x t), the minimum-norm contact forces of Eq. (13) of the
supporting wheels under the weight at the COM (Eq. 8; ``min_norm_forces_run``), the traction
ratios of Eq. (11), the tip-over angles of Eq. (10) ("force-angle" or "axis-centre") and Phi of
Eq. (12) (K_s = K_rho = 1; ``criteria_run``). This module adds the rules of
``_support_criteria`` for samples on a subset of the wheels: a lifted wheel carries no force
(rho = inf, Phi = inf), the axes join the supporting wheels in support-cycle order, two wheels
give the angle about their line both ways (margin <= 0), fewer -pi/2; and, beside them, the
static and energy margins of every axis and their minima
(:func:`hylos.criteria.margins.classical_margins`: the COM's signed distance to the vertical
plane of the axis, and m g times the signed rise of the COM to tip over it; two wheels: their
line both ways, minima <= 0; fewer: 0).

A sample whose contact frame or statics is singular gets ``status = 1`` and its outputs are not
set: the caller then runs the NumPy pass, which raises the error naming the cause.
"""

from __future__ import annotations

import math

import numpy as np

from hylos.kinetostatics.evaluation_jit import (  # noqa: F401 - the method codes re-exported
    AXIS_CENTRE,
    FORCE_ANGLE,
    OK,
    contacts_run,
    criteria_run,
    min_norm_forces_run,
)
from hylos.sim.kinematic_jit_batch import chain_samples, make_work


def _classical_margins(s, on_cycle, m, point, com_w, up, weight, dd, ee) -> bool:
    """Static [m] and energy [J] margins of the m axes on_cycle[j] -> on_cycle[j + 1] of
    sample s (:func:`hylos.criteria.margins.classical_margins`) into dd, ee; ``up`` (3,) the
    world's up, ``weight`` m g [N]. False where two contacts coincide (no axis)."""
    c0, c1, c2 = com_w[s, 0], com_w[s, 1], com_w[s, 2]
    up0, up1, up2 = up[0], up[1], up[2]
    for j in range(m):
        i0, i1 = on_cycle[j], on_cycle[(j + 1) % m]
        a0 = point[s, i1, 0] - point[s, i0, 0]
        a1 = point[s, i1, 1] - point[s, i0, 1]
        a2 = point[s, i1, 2] - point[s, i0, 2]
        an = math.sqrt(a0 * a0 + a1 * a1 + a2 * a2)
        if not an > 0:
            return False
        a0, a1, a2 = a0 / an, a1 / an, a2 / an
        # static margin d_i: the COM from P_i along the inward horizontal up x a
        k0, k1, k2 = up1 * a2 - up2 * a1, up2 * a0 - up0 * a2, up0 * a1 - up1 * a0
        kn = math.sqrt(k0 * k0 + k1 * k1 + k2 * k2)
        k0, k1, k2 = k0 / kn, k1 / kn, k2 / kn
        q0, q1, q2 = c0 - point[s, i0, 0], c1 - point[s, i0, 1], c2 - point[s, i0, 2]
        dd[j] = q0 * k0 + q1 * k1 + q2 * k2
        # energy margin: m g times the COM's rise to the vertical plane of the axis
        qa = q0 * a0 + q1 * a1 + q2 * a2
        e0, e1, e2 = q0 - qa * a0, q1 - qa * a1, q2 - qa * a2
        ua = up0 * a0 + up1 * a1 + up2 * a2
        cos_psi = math.sqrt(min(max(1.0 - ua**2, 0.0), 1.0))
        rise = math.sqrt(e0 * e0 + e1 * e1 + e2 * e2) * cos_psi - (e0 * up0 + e1 * up1 + e2 * up2)
        rise = max(rise, 0.0)
        ee[j] = weight * (rise if dd[j] >= 0 else -rise)
    return True


def _sample_criteria(
    s, pos, R, center, sigma, com, on, rw, kind, tp, tk, tb, tdm, paper_model, iterations,
    method, cycle, mass, gravity, nn, point, gap, frame, r, frame_on, r_on, w, f_on, com_w,
    fnet, up, sub, th, dd, ee, force, rho, theta, margin, phi, ax_static, ax_energy, static,
    energy,
):  # fmt: skip
    """The criteria of sample s into force[s], rho[s], theta[s], margin[s], phi[s],
    ax_static[s], ax_energy[s], static[s], energy[s]; returns 1 where the contact frames or
    the statics are singular, else 0 (module docstring). The other arguments are scratch."""
    nw = center.shape[1]
    n_sup = 0
    for i in range(nw):
        if on[s, i]:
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
    st = contacts_run(
        s, pos, R, center[s], sigma[s], rw, paper_model, iterations, kind, tp, tk, tb, tdm, nn,
        point, frame, r, gap,
    )  # fmt: skip
    if st != OK:
        return 1
    # the applied wrench w_t (Eq. 8, platform, about G), the net force and the COM in the world
    fx = mass * (R[s, 2, 0] * -gravity)
    fy = mass * (R[s, 2, 1] * -gravity)
    fz = mass * (R[s, 2, 2] * -gravity)
    cx, cy, cz = com[s, 0], com[s, 1], com[s, 2]
    w[0], w[1], w[2] = fx, fy, fz
    w[3], w[4], w[5] = cy * fz - cz * fy, cz * fx - cx * fz, cx * fy - cy * fx
    for a in range(3):
        com_w[s, a] = pos[s, a] + (R[s, a, 0] * cx + R[s, a, 1] * cy + R[s, a, 2] * cz)
        fnet[a] = R[s, a, 0] * fx + R[s, a, 1] * fy + R[s, a, 2] * fz
    weight = math.sqrt(fnet[0] * fnet[0] + fnet[1] * fnet[1] + fnet[2] * fnet[2])
    if not (math.isfinite(weight) and weight > 0):
        return 1  # no vertical: the NumPy pass raises
    for a in range(3):
        up[a] = -fnet[a] / weight
    # the support's axes: the support cycle restricted to the supporting wheels (two: the pair)
    m = 0
    if n_sup == 2:
        for i in range(nw):
            if on[s, i]:
                sub[m] = i
                m += 1
    else:
        for a in range(cycle.shape[0]):
            if on[s, cycle[a]]:
                sub[m] = cycle[a]
                m += 1
    on_cycle = sub[:m]
    if not _classical_margins(s, on_cycle, m, point, com_w, up, weight, dd, ee):
        return 1  # coinciding contacts: the NumPy pass raises
    if n_sup > 2:  # Eq. (13) on the supporting wheels, scattered back to their wheels
        k = 0
        for i in range(nw):
            if on[s, i]:
                for a in range(3):
                    r_on[k, a] = r[i, a]
                    for c in range(3):
                        frame_on[k, a, c] = frame[i, a, c]
                k += 1
        res = min_norm_forces_run(s, frame_on[:k], r_on[:k], R, w, f_on)
        wn = math.sqrt(w[0] ** 2 + w[1] ** 2 + w[2] ** 2 + w[3] ** 2 + w[4] ** 2 + w[5] ** 2)
        if not res <= 1e-6 * (wn + 1e-300):
            return 1
        k = 0
        for i in range(nw):
            if on[s, i]:
                for a in range(3):
                    force[s, i, a] = f_on[s, k, a]
                k += 1
    # Eq. (10)-(12) (a lifted wheel has no force: rho = inf, so Phi = inf)
    value = criteria_run(s, point, com_w, fnet, force, on_cycle, method, 1.0, 1.0, rho, th)
    worst = np.inf
    worst_d = np.inf
    worst_e = np.inf
    for j in range(m):
        worst = min(worst, th[s, j])
        worst_d = min(worst_d, dd[j])
        worst_e = min(worst_e, ee[j])
    if n_sup == 2:  # no forces computed: rho = inf, Phi = inf
        margin[s] = min(worst, 0.0)
        static[s] = min(worst_d, 0.0)
        energy[s] = min(worst_e, 0.0)
        return 0
    margin[s] = worst
    static[s] = worst_d
    energy[s] = worst_e
    phi[s] = value
    if n_sup == nw:
        for j in range(m):
            theta[s, j] = th[s, j]
            ax_static[s, j] = dd[j]
            ax_energy[s, j] = ee[j]
    else:  # column a-b of the full cycle holds the axis a-b only when b also supports
        n_axes = cycle.shape[0]
        for j in range(m):
            a_leg, b_leg = sub[j], sub[(j + 1) % m]
            for c in range(n_axes):
                if cycle[c] == a_leg and cycle[(c + 1) % n_axes] == b_leg:
                    theta[s, c] = th[s, j]
                    ax_static[s, c] = dd[j]
                    ax_energy[s, c] = ee[j]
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
    S, nw = q.shape[0], q.shape[1]
    center = np.empty((S, nw, 3))
    sigma = np.empty((S, nw, 3))
    com = np.empty((S, 3))
    chain_samples(q, chain, center, sigma, com, make_work(nw, chain[5].shape[0]))
    k = max(nw, cycle.shape[0])
    nn = np.empty(3)
    point = np.empty((S, nw, 3))
    gap = np.empty((S, nw))
    frame = np.empty((nw, 3, 3))
    r = np.empty((nw, 3))
    frame_on = np.empty((nw, 3, 3))
    r_on = np.empty((nw, 3))
    w = np.empty(6)
    f_on = np.empty((S, nw, 3))
    com_w = np.empty((S, 3))
    fnet = np.empty(3)
    up = np.empty(3)
    sub = np.empty(k, dtype=np.int64)
    th = np.empty((S, k))
    dd = np.empty(k)
    ee = np.empty(k)
    bad = 0
    for s in range(S):
        status[s] = _sample_criteria(
            s, position, R, center, sigma, com, on, rw, kind, tp, tk, tb, tdm, paper_model,
            iterations, method, cycle, mass, gravity, nn, point, gap, frame, r, frame_on, r_on,
            w, f_on, com_w, fnet, up, sub, th, dd, ee, force, rho, theta, margin, phi,
            ax_static, ax_energy, static, energy,
        )  # fmt: skip
        bad += status[s]
    return bad
