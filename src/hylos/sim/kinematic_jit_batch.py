"""The compiled kinematic step over a batch of runs: chain, contacts, support, step, loads, log.

Each ``*_batch`` function runs one piece of :mod:`hylos.sim.kinematic_jit_step` over B runs
(the simulator's event steps and initial placement call them one by one); the ``*_into``
forms do the same with caller-owned scratch arrays (``work``, :func:`make_work`), so that the
compiled run loop (:mod:`hylos.sim.kinematic_jit_loop`) allocates them once per run, not at
every step. :func:`loads_batch` gives the sensed normal wheel loads (Eq. 13 and the tyre
term), :func:`log_row` writes one logged sample, :func:`log_geometry` the logged samples'
ground normals and attitudes, :func:`log_posture` their postures (Eq. 15) and attitudes on the
ground normal.
"""

from __future__ import annotations

import math

import numpy as np

from hylos.control.small_linalg import solve_into
from hylos.geometry.plane_fit import plane_normal_into
from hylos.model.kinematic_tree import tree_chain_run
from hylos.sim.kinematic_jit_step import _chain_run, _contacts_run, _step_run, _support_run

#: any vehicle's chain (hylos.model.kinematic_tree) and the least-squares plane normal
#: (hylos.geometry.plane_fit), rebound to their compiled versions.
_tree_chain_run = tree_chain_run
_plane_normal = plane_normal_into


def make_work(n_wheels, n_bodies):
    """Scratch arrays of the ``*_into`` functions for ``n_wheels`` wheels and a kinematic tree
    of ``n_bodies`` bodies (0 for Hylos' closed form): (pts, X, Rw, acc, cw, sw, nn, Jg, JtJ,
    Jtg, dk, pred_k, om, kept, u, K, rhs); Jg (n, 12): the support's gap Jacobian and its
    products (``kinematic_jit_step._normal_equations``)."""
    nw = n_wheels
    return (
        np.empty(15),
        np.empty((n_bodies, 3)),
        np.empty((n_bodies, 3, 3)),
        np.empty((n_bodies, 3)),
        np.empty((nw, 3)),
        np.empty((nw, 3)),
        np.empty(3),
        np.empty((nw, 12)),
        np.empty((3, 3)),
        np.empty(3),
        np.empty((nw, 3)),
        np.empty((nw, nw)),
        np.empty(3),
        np.empty(3, dtype=np.int64),
        np.empty((nw, 3)),
        np.empty((3, 3)),
        np.empty(3),
    )


def chain_all(
    q, kind, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel, pts, X, Rw, acc,
    center, sigma, axis, anchor, com,
):  # fmt: skip
    """The chain of every run (``chain`` unpacked, scratch pts, X, Rw, acc given): the form
    the compiled loop calls (no tuple passed per step)."""
    if kind == 0:
        for bi in range(q.shape[0]):
            _chain_run(
                q, bi, M, hinge, leg_mass, total, pts, center[bi], sigma[bi], axis[bi],
                anchor[bi], com[bi], True,
            )  # fmt: skip
        return
    for bi in range(q.shape[0]):
        _tree_chain_run(
            q[bi], t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center[bi], sigma[bi], axis[bi],
            anchor[bi], com[bi],
        )  # fmt: skip


def same_chain(q, a, q_ref, b, kind, wheel) -> bool:
    """Whether the chain joints of run a of q (B, n, k) equal those of run b of q_ref: the
    first three joints of each leg for Hylos' closed form (kind 0; the wheel spins freely),
    for a tree vehicle every joint but the wheel joint of a leg whose ``wheel[i, 2]`` is 1
    (the wheel body a leaf whose origin and centre of mass lie on its spin axis,
    :func:`hylos.sim.kinematic.spin_free_wheels`). NaN joints never compare equal."""
    nk = q.shape[2] if kind != 0 else 3
    for i in range(q.shape[1]):
        skip = wheel[i, 1] if kind != 0 and wheel[i, 2] != 0 else -1
        for c in range(nk):
            if c != skip and not q[a, i, c] == q_ref[b, i, c]:
                return False
    return True


def chain_moved(
    q, q_seen, kind, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel, pts, X, Rw, acc,
    center, sigma, axis, anchor, com,
):  # fmt: skip
    """:func:`chain_all` for the runs whose chain joints (:func:`same_chain`) moved since the
    chain was last computed by this function (q_seen (B, n, k) holds their joints then; NaN:
    never): a rigid posture computes its chain once."""
    for bi in range(q.shape[0]):
        if same_chain(q, bi, q_seen, bi, kind, wheel):
            continue
        if kind != 0:
            _tree_chain_run(
                q[bi], t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center[bi], sigma[bi], axis[bi],
                anchor[bi], com[bi],
            )  # fmt: skip
        else:
            _chain_run(
                q, bi, M, hinge, leg_mass, total, pts, center[bi], sigma[bi], axis[bi],
                anchor[bi], com[bi], True,
            )  # fmt: skip
        for i in range(q.shape[1]):
            for c in range(q.shape[2]):
                q_seen[bi, i, c] = q[bi, i, c]


def chain_samples(q, chain, center, sigma, com, work):
    """The wheel centres, axes (S, n, 3) and centre of mass (S, 3) of S samples q (S, n, k)
    (``chain`` as :func:`chain_batch`): computed where the chain joints (:func:`same_chain`)
    differ from the previous sample's, copied from it otherwise (a logged run's rigid stretches
    compute one chain; the logged criteria read no joint anchor or axis). ``work``:
    :func:`make_work`."""
    kind, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel = chain
    nw, nj = q.shape[1], q.shape[2]
    axis = np.empty((nw, nj, 3))  # scratch: the joints' axes and anchors are not returned
    anchor = np.empty((nw, nj, 3))
    for s in range(q.shape[0]):
        if s > 0 and same_chain(q, s, q, s - 1, kind, wheel):
            for i in range(nw):
                for c in range(3):
                    center[s, i, c] = center[s - 1, i, c]
                    sigma[s, i, c] = sigma[s - 1, i, c]
            for c in range(3):
                com[s, c] = com[s - 1, c]
        elif kind != 0:
            _tree_chain_run(
                q[s], t_i, t_f, j_i, j_f, wheel, work[1], work[2], work[3], center[s],
                sigma[s], axis, anchor, com[s],
            )  # fmt: skip
        else:  # the closed form asked for the wheel centres, axes and COM only
            _chain_run(
                q, s, M, hinge, leg_mass, total, work[0], center[s], sigma[s], axis, anchor,
                com[s], False,
            )  # fmt: skip


def chain_into(q, chain, center, sigma, axis, anchor, com, work):
    """:func:`chain_batch` with the scratch arrays ``work`` (:func:`make_work`)."""
    kind, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel = chain
    chain_all(
        q, kind, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel, work[0], work[1],
        work[2], work[3], center, sigma, axis, anchor, com,
    )  # fmt: skip


def chain_batch(q, chain, center, sigma, axis, anchor, com):
    """The chain of B runs into center, sigma (B, n, 3), axis, anchor (B, n, k, 3), com (B, 3).

    ``chain`` = (kind, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel): kind 0 is
    Hylos' closed form (``_HylosStepChain``: M, hinge, leg_mass, total), kind 1 the kinematic
    tree of any vehicle (:mod:`hylos.model.kinematic_tree`: t_i, t_f, j_i, j_f, wheel; wheel
    (n, 3) here: the tree's two columns and the spin-free flag of :func:`chain_moved`)."""
    work = make_work(center.shape[1], chain[5].shape[0])
    chain_into(q, chain, center, sigma, axis, anchor, com, work)


def contacts_all(
    pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
    R, point, n, gap, r, n_p, nn,
):  # fmt: skip
    """:func:`contacts_batch` with the scratch nn (3,) given."""
    for bi in range(pos.shape[0]):
        _contacts_run(
            pos, yaw, pitch, roll, bi, center, sigma, last_n, rw, paper_model,
            kind, tp, tk, tb, tdm, R, n, nn, point, gap, r, n_p,
        )  # fmt: skip


def contacts_into(
    pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
    R, point, n, gap, r, n_p, work,
):  # fmt: skip
    """:func:`contacts_batch` with the scratch arrays ``work`` (:func:`make_work`)."""
    contacts_all(
        pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
        R, point, n, gap, r, n_p, work[6],
    )  # fmt: skip


def contacts_batch(
    pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
    R, point, n, gap, r, n_p,
):  # fmt: skip
    """Contacts of B runs: R (B, 3, 3); point, n (world), r, n_p (platform) (B, n, 3); gap."""
    contacts_all(
        pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
        R, point, n, gap, r, n_p, np.empty(3),
    )  # fmt: skip


def support_all(
    pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c, Jg, JtJ, Jtg, dk, pred_k,
    om, kept,
):  # fmt: skip
    """:func:`support_batch` with the scratch arrays given (``make_work``'s Jg .. kept)."""
    for bi in range(pos.shape[0]):
        _support_run(
            pos, yaw, pitch, bi, point, n, gap, com, R, tol, Jg, JtJ, Jtg, delta, pred, dk,
            pred_k, in_c, om, kept,
        )  # fmt: skip


def support_into(pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c, work):
    """:func:`support_batch` with the scratch arrays ``work`` (:func:`make_work`)."""
    support_all(
        pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c, work[7], work[8],
        work[9], work[10], work[11], work[12], work[13],
    )  # fmt: skip


def support_batch(pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c):
    """Support of B runs: delta (B, 3) for (z, pitch, roll), pred (B, n), in_c (B, n) 0/1."""
    work = make_work(point.shape[1], 0)
    support_into(pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c, work)


def step_all(
    q, pos, yaw, pitch, roll, qdot_cmd, steer_cmd, dt, r, axis, anchor, in_c, delta, R,
    steer_rate, steer_slot, slide, q_lower, q_upper, qdot, u, K, rhs, om,
) -> bool:  # fmt: skip
    """:func:`step_batch` with the scratch arrays u, K, rhs, om given."""
    ok = True
    for bi in range(q.shape[0]):
        ok = (
            _step_run(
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
            )  # fmt: skip
            and ok
        )
    return ok


def step_into(
    q, pos, yaw, pitch, roll, qdot_cmd, steer_cmd, dt, r, axis, anchor, in_c, delta, R,
    steer_rate, steer_slot, slide, q_lower, q_upper, qdot, work,
) -> bool:  # fmt: skip
    """:func:`step_batch` with the scratch arrays ``work`` (:func:`make_work`)."""
    return step_all(
        q, pos, yaw, pitch, roll, qdot_cmd, steer_cmd, dt, r, axis, anchor, in_c, delta, R,
        steer_rate, steer_slot, slide, q_lower, q_upper, qdot, work[14], work[15], work[16],
        work[12],
    )  # fmt: skip


def step_batch(
    q, pos, yaw, pitch, roll, qdot_cmd, steer_cmd, dt, r, axis, anchor, in_c, delta, R,
    steer_rate, steer_slot, slide, q_lower, q_upper, qdot,
) -> bool:  # fmt: skip
    """One step of B runs from given contacts and support, in place on q, pos, yaw, pitch,
    roll; the applied joint rates into qdot (B, n, k). False if a pose became non-finite."""
    work = make_work(q.shape[1], 0)
    return step_into(
        q, pos, yaw, pitch, roll, qdot_cmd, steer_cmd, dt, r, axis, anchor, in_c, delta, R,
        steer_rate, steer_slot, slide, q_lower, q_upper, qdot, work,
    )  # fmt: skip


def loads_batch(sigma, normal, r, R, com, mass, gravity, in_c, pred, k_tyre, out):
    """Sensed normal wheel loads (B, n) [N] (``KinematicSimulator._sensed_loads``): Eq. (13) on
    the supporting wheels, ``f = W L (L^t W L)^-1 w_t`` with the rows of L_i = [-F_i, F_i x r_i]
    (Eq. 4; F_i rows t, l, n of the contact frame, platform coordinates) weighted 1 in contact and
    0 lifted, w_t the weight at the COM (Eq. 8), then the tyre term ``- k_tyre * residual gap``
    on the wheels in contact, clipped at 0."""
    nw = r.shape[1]
    WL = np.empty((3 * nw, 6))
    LtWL = np.empty((6, 6))
    w = np.empty(6)
    for bi in range(r.shape[0]):
        for i in range(nw):
            s0, s1, s2 = sigma[bi, i, 0], sigma[bi, i, 1], sigma[bi, i, 2]
            n0, n1, n2 = normal[bi, i, 0], normal[bi, i, 1], normal[bi, i, 2]
            t0, t1, t2 = s1 * n2 - s2 * n1, s2 * n0 - s0 * n2, s0 * n1 - s1 * n0
            tn = math.sqrt(t0 * t0 + t1 * t1 + t2 * t2)
            t0, t1, t2 = t0 / tn, t1 / tn, t2 / tn
            l0, l1, l2 = n1 * t2 - n2 * t1, n2 * t0 - n0 * t2, n0 * t1 - n1 * t0
            rx, ry, rz = r[bi, i, 0], r[bi, i, 1], r[bi, i, 2]
            for a in range(3):
                if a == 0:
                    f0, f1, f2 = t0, t1, t2
                elif a == 1:
                    f0, f1, f2 = l0, l1, l2
                else:
                    f0, f1, f2 = n0, n1, n2
                row = 3 * i + a
                wgt = in_c[bi, i]
                WL[row, 0], WL[row, 1], WL[row, 2] = -f0 * wgt, -f1 * wgt, -f2 * wgt
                WL[row, 3] = (f1 * rz - f2 * ry) * wgt  # F skew(r) = F x r
                WL[row, 4] = (f2 * rx - f0 * rz) * wgt
                WL[row, 5] = (f0 * ry - f1 * rx) * wgt
        g0, g1, g2 = R[bi, 2, 0] * -gravity, R[bi, 2, 1] * -gravity, R[bi, 2, 2] * -gravity
        fx, fy, fz = mass * g0, mass * g1, mass * g2
        cx, cy, cz = com[bi, 0], com[bi, 1], com[bi, 2]
        w[0], w[1], w[2] = fx, fy, fz
        w[3], w[4], w[5] = cy * fz - cz * fy, cz * fx - cx * fz, cx * fy - cy * fx
        for a in range(6):
            for b_ in range(6):
                acc = 0.0
                for row in range(3 * nw):
                    acc += WL[row, a] * WL[row, b_]
                LtWL[a, b_] = acc
        x = np.empty(6)
        solve_into(LtWL, w, x)  # LU, as np.linalg.solve (no LAPACK: no SciPy)
        for i in range(nw):
            row = 3 * i + 2
            fn = 0.0
            for c in range(6):
                fn += WL[row, c] * x[c]
            if in_c[bi, i] > 0.5:
                fn = fn - k_tyre * pred[bi, i]
                out[bi, i] = max(fn, 0.0)
            else:
                out[bi, i] = 0.0


def log_row(j, t, pos, yaw, pitch, roll, q, qdot, in_c, gap, pred, r, point, cmd, logs):
    """Write log row j (``KinematicSimulator._record``): pose, joints, applied rates, contacts
    (a lifted wheel's gap is the larger of its own and the support's prediction) and the held
    command of every run. ``cmd`` = (c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw,
    c_imb), ``logs`` = (L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r,
    L_point, L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb): packed, so that the
    call has under 30 arguments (CPython passes a longer one as f(*args), which numba does
    not inline)."""
    c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb = cmd
    L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r = logs[:10]
    L_point, L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb = logs[10:]
    nw, nj = q.shape[1], q.shape[2]
    for bi in range(pos.shape[0]):  # element by element: no array views per field
        L_time[j, bi] = t
        for c in range(3):
            L_pos[j, bi, c] = pos[bi, c]
        L_yaw[j, bi], L_pitch[j, bi], L_roll[j, bi] = yaw[bi], pitch[bi], roll[bi]
        for i in range(nw):
            inside = in_c[bi, i] > 0.5
            L_inc[j, bi, i] = inside
            L_gap[j, bi, i] = gap[bi, i] if inside else max(gap[bi, i], pred[bi, i])
            L_steer[j, bi, i] = c_steer[bi, i]
            L_slim[j, bi, i] = c_slim[bi, i]
            L_tw[j, bi, i] = c_tw[bi, i]
            for c in range(3):
                L_r[j, bi, i, c] = r[bi, i, c]
                L_point[j, bi, i, c] = point[bi, i, c]
            for k in range(nj):
                L_q[j, bi, i, k] = q[bi, i, k]
                L_qdot[j, bi, i, k] = qdot[bi, i, k]
                L_jlim[j, bi, i, k] = c_jlim[bi, i, k]
        for c in range(c_pt.shape[1]):
            L_pt[j, bi, c] = c_pt[bi, c]
        L_scale[j, bi] = c_scale[bi]
        L_sat[j, bi] = c_sat[bi]
        L_imb[j, bi] = c_imb[bi]


def log_geometry(point, yaw, pitch, roll, n_g, ok, R):
    """Per logged sample s: the upward normal of the least-squares plane of its contact points
    point[s] (n, 3) into n_g[s] (``plane_fit.plane_normal_into``; ok[s] False where that closed
    form does not apply, the caller then uses ``plane_fit.plane_normal``) and
    ``R_world_platform`` of (yaw, pitch, roll)[s] into R[s] (``rotations.platform_to_world``)."""
    for s in range(point.shape[0]):
        ok[s] = _plane_normal(point[s], n_g[s])
        ct, st = math.cos(yaw[s]), math.sin(yaw[s])
        cp, sp = math.cos(pitch[s]), math.sin(pitch[s])
        cr, sr = math.cos(roll[s]), math.sin(roll[s])
        R[s, 0, 0], R[s, 0, 1], R[s, 0, 2] = ct * cp, ct * sp * sr - st * cr, ct * sp * cr + st * sr
        R[s, 1, 0], R[s, 1, 1], R[s, 1, 2] = st * cp, st * sp * sr + ct * cr, st * sp * cr - ct * sr
        R[s, 2, 0], R[s, 2, 1], R[s, 2, 2] = -sp, cp * sr, cp * cr


def log_posture(r, yaw, pitch, roll, n_g, p, gp, gr):
    """Per logged sample s: its posture p of Eq. (15) into p[s] (``posture.vector.
    posture_from_contacts``: roll, pitch, z_g the mean of the contacts' r_z (platform), the
    contacts' r_x) and the attitude that puts the platform z axis along its ground normal
    n_g[s] into gp[s], gr[s] (``placement.attitude_on_normal``: with n' = Rz(yaw)^t n,
    roll = asin(-n'_y), pitch = atan2(n'_x, n'_z))."""
    n = r.shape[1]
    for s in range(r.shape[0]):
        zg = 0.0
        for i in range(n):
            zg += r[s, i, 2]
        p[s, 0], p[s, 1], p[s, 2] = roll[s], pitch[s], zg / n
        for i in range(n):
            p[s, 3 + i] = r[s, i, 0]
        c, sn = math.cos(yaw[s]), math.sin(yaw[s])
        nx = c * n_g[s, 0] + sn * n_g[s, 1]
        ny = -sn * n_g[s, 0] + c * n_g[s, 1]
        m = -ny  # clipped to [-1, 1] (NaN stays NaN, as np.clip)
        if m < -1.0:
            m = -1.0
        elif m > 1.0:
            m = 1.0
        gr[s] = math.asin(m)
        gp[s] = math.atan2(nx, n_g[s, 2])
