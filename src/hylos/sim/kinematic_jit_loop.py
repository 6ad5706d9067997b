"""The compiled kinematic run loop: a control period in one call, or the whole run.

:func:`run_full` is the loop of :meth:`hylos.sim.kinematic.KinematicSimulator.run_batch` from a
control tick to the end, with the controller's compiled tick (:func:`hylos.control.jit.tick_kernel`,
bound to ``_tick`` by :mod:`hylos.sim.kinematic_jit`) inside; :func:`period_begin` /
:func:`period_run` serve the ticks that the compiled controller declines (the tick then runs
in :class:`~hylos.control.controller.PostureController`). The steps are the batch functions
of :mod:`hylos.sim.kinematic_jit_batch`, with one set of scratch arrays per call.
"""

from __future__ import annotations

import math

import numpy as np

from hylos.sim.kinematic_jit_batch import (
    chain_all,
    chain_moved,
    contacts_all,
    contacts_into,
    loads_batch,
    log_row,
    make_work,
    step_all,
    support_all,
    support_into,
)
from hylos.terrain.jit import HEIGHTFIELD, terrain_height, terrain_normal

#: the terrain queries (hylos.terrain.jit), rebound to their compiled versions by the compiler.
_height = terrain_height
_normal = terrain_normal

#: the controller's compiled ticks, bound by the compiler: Hylos' closed form
#: (hylos.control.jit.tick_kernel), any tree vehicle's rigid tick
#: (hylos.control.jit_tree_tick.tree_tick_kernel) and its posture tick
#: (hylos.control.jit_tree_posture.tree_posture_kernel).
_tick = None
_tree_tick = None
_tree_tick_work = None
_tree_posture = None
_tree_posture_work = None


def period_begin_into(
    q, pos, yaw, pitch, roll, last_n, chain, rw, paper_model,
    kind, tp, tk, tb, tdm, tol, sense, mass, gravity, k_tyre,
    center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c, loads, work,
    q_seen,
):  # fmt: skip
    """:func:`period_begin` with the scratch arrays ``work`` (``make_work``) and the chain's
    joints record ``q_seen`` (``kinematic_jit_batch.chain_moved``)."""
    ck, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel = chain
    chain_moved(
        q, q_seen, ck, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel, work[0], work[1],
        work[2], work[3], center, sigma, axis, anchor, com,
    )  # fmt: skip
    contacts_all(
        pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
        R, point, n, gap, r, n_p, work[6],
    )  # fmt: skip
    support_into(pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c, work)
    if sense:
        loads_batch(sigma, n_p, r, R, com, mass, gravity, in_c, pred, k_tyre, loads)


def period_begin(
    q, pos, yaw, pitch, roll, last_n, chain, rw, paper_model,
    kind, tp, tk, tb, tdm, tol, sense, mass, gravity, k_tyre,
    center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c, loads,
):  # fmt: skip
    """The chain, contacts, support (and the sensed loads if ``sense``) at the current state:
    what ``run_batch`` computes at a control tick (``pre``)."""
    work = make_work(q.shape[1], chain[5].shape[0])
    period_begin_into(
        q, pos, yaw, pitch, roll, last_n, chain, rw, paper_model,
        kind, tp, tk, tb, tdm, tol, sense, mass, gravity, k_tyre,
        center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c, loads,
        work, np.full(q.shape, np.nan),
    )  # fmt: skip


def make_log_work(B, nw, nj):
    """Scratch arrays of :func:`period_steps`: (qdot, q_old, pos_l, yaw_l, pitch_l, roll_l,
    Rl, point_l, n_l, gap_l, r_l, np_l, q_seen), the applied rates, the logged pose's contacts
    and the joints of the last chain computed (NaN: none yet; ``chain_moved``)."""
    return (
        np.empty((B, nw, nj)),
        np.empty((B, nw, nj)),
        np.empty((B, 3)),
        np.empty(B),
        np.empty(B),
        np.empty(B),
        np.empty((B, 3, 3)),
        np.empty((B, nw, 3)),
        np.empty((B, nw, 3)),
        np.empty((B, nw)),
        np.empty((B, nw, 3)),
        np.empty((B, nw, 3)),
        np.full((B, nw, nj), np.nan),
    )


def period_run(
    k0, k_end, log_every, dt, q, pos, yaw, pitch, roll, last_n, qdot_cmd, steer_cmd,
    center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c,
    chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper_model,
    kind, tp, tk, tb, tdm,
    c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
    L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
    L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb, j0,
):  # fmt: skip
    """Steps k0 .. k_end - 1 of ``run_batch`` (k0 a control tick whose ``pre`` arrays are given),
    with the logged samples written at row j of the ``L_*`` arrays (the held command of the
    tick: ``c_*``). Returns (next log row, last step done + 1); the second is < k_end when a
    pose became non-finite or a query went off a heightfield ("raise" policy)."""
    B, nw, nj = q.shape[0], q.shape[1], q.shape[2]
    return period_steps(
        k0, k_end, log_every, dt, q, pos, yaw, pitch, roll, last_n, qdot_cmd, steer_cmd,
        center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c,
        chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper_model,
        kind, tp, tk, tb, tdm,
        c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
        L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
        L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb, j0,
        make_work(nw, chain[5].shape[0]), make_log_work(B, nw, nj),
    )  # fmt: skip


def period_steps(
    k0, k_end, log_every, dt, q, pos, yaw, pitch, roll, last_n, qdot_cmd, steer_cmd,
    center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c,
    chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper_model,
    kind, tp, tk, tb, tdm,
    c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
    L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
    L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb, j0, work, log_work,
):  # fmt: skip
    """:func:`period_run` with the scratch arrays ``work`` (``make_work``) and ``log_work``
    (:func:`make_log_work`)."""
    B = q.shape[0]
    qdot, q_old, pos_l, yaw_l, pitch_l, roll_l, Rl, point_l, n_l, gap_l, r_l, np_l, q_seen = (
        log_work
    )
    ck, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel = chain
    pts, X, Rw, acc, nn = work[0], work[1], work[2], work[3], work[6]
    Jg, JtJ, Jtg, dk, pred_k, om, kept = (
        work[7], work[8], work[9], work[10], work[11], work[12], work[13],
    )  # fmt: skip
    u, K, rhs = work[14], work[15], work[16]
    cmd = (c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb)
    logs = (
        L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
        L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb,
    )  # fmt: skip
    j = j0
    for k in range(k0, k_end):
        if k > k0:
            chain_moved(
                q, q_seen, ck, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel, pts, X,
                Rw, acc, center, sigma, axis, anchor, com,
            )  # fmt: skip
            contacts_all(
                pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model,
                kind, tp, tk, tb, tdm, R, point, n, gap, r, n_p, nn,
            )  # fmt: skip
            support_all(
                pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c, Jg, JtJ, Jtg,
                dk, pred_k, om, kept,
            )  # fmt: skip
        log = k % log_every == 0
        if log:  # the supported pose (gaps closed) of this step's start, logged after it
            for bi in range(B):
                q_old[bi] = q[bi]
                pos_l[bi, 0], pos_l[bi, 1] = pos[bi, 0], pos[bi, 1]
                pos_l[bi, 2] = pos[bi, 2] + delta[bi, 0]
                yaw_l[bi] = yaw[bi]
                pitch_l[bi] = pitch[bi] + delta[bi, 1]
                roll_l[bi] = roll[bi] + delta[bi, 2]
        ok = step_all(
            q, pos, yaw, pitch, roll, qdot_cmd, steer_cmd, dt, r, axis, anchor, in_c, delta, R,
            steer_rate, steer_slot, slide, q_lower, q_upper, qdot, u, K, rhs, om,
        )  # fmt: skip
        if log:  # contacts_into: a call (contacts_all is inlined above)
            contacts_into(
                pos_l, yaw_l, pitch_l, roll_l, center, sigma, last_n, rw, paper_model,
                kind, tp, tk, tb, tdm, Rl, point_l, n_l, gap_l, r_l, np_l, work,
            )  # fmt: skip
            log_row(
                j, k * dt, pos_l, yaw_l, pitch_l, roll_l, q_old, qdot, in_c, gap_l, pred, r_l,
                point_l, cmd, logs,
            )  # fmt: skip
            j += 1
        if not ok or (kind == HEIGHTFIELD and tp[8] != 0.0):  # diverged, or off the map
            return j, k
    return j, k_end


def run_full(
    k0, n_steps, control_every, log_every, dt, q, pos, yaw, pitch, roll, last_n,
    qdot_cmd, steer_cmd, heading, v_t, heading_gain, noise,
    center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c, loads,
    chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper_model,
    kind, tp, tk, tb, tdm, sense, mass, gravity, k_tyre,
    p_star, K, posture_mode, use_known, use_forces, geom, sign_x, sign_y, inv_qmax,
    qdot_max, lo_s, hi_s, period, zg_exact, iterations, stol, cond_max, twist_gain, twist_ti,
    twist_limit, acc, tree_ctl, post_ctl, guard_rec,
    c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
    L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
    L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb, N_used, N_true, N_on, j0,
):  # fmt: skip
    """The loop of ``run_batch`` from control tick k0 to the end, the controller's compiled
    tick included: :func:`hylos.control.jit.tick_kernel` for Hylos' closed form (chain kind
    0), :func:`hylos.control.jit_tree_tick.tree_tick_kernel` for a tree vehicle in rigid mode
    and :func:`hylos.control.jit_tree_posture.tree_posture_kernel` under posture control (kind
    1; their constants ``tree_ctl`` and ``post_ctl``, the guard's state and records
    ``guard_rec``; geom, sign_x, sign_y unused). Returns
    (status, k, j): status 0 done (k = n_steps), 1 the tick at k needs the general
    controller path (the state, the ``pre`` arrays of step k and the warm start are then as
    the Python loop has them before its ``controller.step``), 2 a pose became non-finite at
    step k; j the next log row.

    Each compiled tick i also records the normals the controller used and the true ones
    (platform frame) into N_used[i], N_true[i] (B, n, 3) and the wheels on the ground into
    N_on[i] (B, n), for the normal-error meter (hylos.sim.normal_error); the rows of the
    ticks it did not run are left as they were."""
    B = q.shape[0]
    ck, t_i, t_f, j_i, j_f, wheel = chain[0], chain[5], chain[6], chain[7], chain[8], chain[9]
    pm = np.empty(B)
    rm = np.empty(B)
    v_cmd = np.empty((B, 3))
    nw, nj = q.shape[1], q.shape[2]
    o_qdot = np.empty((B, nw, nj))
    o_steer = np.empty((B, nw))
    o_p = np.empty((B, 3 + nw))
    o_n = np.empty((B, nw, 3))
    o_pdot = np.empty((B, 3 + nw))
    o_scale = np.empty(B)
    o_tw = np.empty((B, nw))
    o_imb = np.empty(B)
    o_slim = np.empty((B, nw), dtype=np.bool_)
    o_jlim = np.empty((B, nw, nj), dtype=np.bool_)
    o_acc = np.empty((B, nw))
    o_pt = np.empty((B, 3 + nw))
    work = make_work(nw, chain[5].shape[0])
    log_work = make_log_work(B, nw, nj)
    tick_work = _tree_tick_work(nw, nj, t_i.shape[0])  # (tiny for Hylos: t_i has no rows)
    post_work = _tree_posture_work(B, nw, nj, guard_rec[0].shape[1])
    j = j0
    k = k0
    while True:
        tick = k % control_every == 0
        period_begin_into(
            q, pos, yaw, pitch, roll, last_n, chain, rw, paper_model,
            kind, tp, tk, tb, tdm, tol, sense, mass, gravity, k_tyre,
            center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c, loads,
            work, log_work[12],
        )  # fmt: skip
        if tick:
            it = k // control_every
            for bi in range(B):
                pm[bi] = pitch[bi] + noise[it, 0, bi]
                rm[bi] = roll[bi] + noise[it, 1, bi]
                for c in range(3):
                    v_cmd[bi, c] = v_t[bi, c]
                if heading_gain > 0:
                    err = (heading[bi] - yaw[bi] + np.pi) % (2 * np.pi) - np.pi
                    v_cmd[bi, 2] += heading_gain * err
            if ck == 0:
                status = _tick(
                    q, pm, rm, v_cmd, n_p, use_known, loads, use_forces, p_star, K,
                    posture_mode, geom, rw, sign_x, sign_y, q_lower, q_upper, inv_qmax,
                    qdot_max, lo_s, hi_s, period, zg_exact, iterations, stol, cond_max,
                    twist_gain, twist_ti, twist_limit, acc, o_qdot, o_steer, o_p, o_n, o_pdot,
                    o_scale, o_tw, o_imb, o_slim, o_jlim, o_acc,
                )  # fmt: skip
            elif posture_mode:
                status = _tree_posture(
                    q, pm, rm, v_cmd, n_p, use_known, loads, use_forces, p_star, K, t_i, t_f,
                    j_i, j_f, wheel, tree_ctl, post_ctl, rw, slide, q_lower, q_upper, inv_qmax,
                    qdot_max, lo_s, hi_s, period, zg_exact, iterations, stol, cond_max,
                    twist_gain, twist_ti, twist_limit, acc, tick_work, post_work, it, guard_rec,
                    o_qdot, o_steer, o_p, o_n, o_pdot, o_scale, o_tw, o_imb, o_slim, o_jlim,
                    o_acc, o_pt,
                )  # fmt: skip
            else:
                status = _tree_tick(
                    q, pm, rm, v_cmd, n_p, use_known, loads, use_forces, p_star, K,
                    posture_mode, t_i, t_f, j_i, j_f, wheel, tree_ctl, rw, slide, q_lower,
                    q_upper, inv_qmax, qdot_max, lo_s, hi_s, period, zg_exact, iterations,
                    stol, cond_max, acc, tick_work, o_qdot, o_steer, o_p, o_n, o_pdot, o_scale,
                    o_tw, o_imb, o_slim, o_jlim, o_acc,
                )  # fmt: skip
            if status != 0:  # pre computed (warm start updated), as the Python loop has it
                return 1, k, j
            for bi in range(B):
                for i in range(nw):
                    N_on[it, bi, i] = in_c[bi, i] > 0.5
                    for c in range(3):
                        N_used[it, bi, i, c] = o_n[bi, i, c]
                        N_true[it, bi, i, c] = n_p[bi, i, c]
            if use_forces and twist_ti > 0:
                acc[:] = o_acc
            qdot_cmd[:] = o_qdot
            steer_cmd[:] = o_steer
            c_steer[:] = o_steer
            for bi in range(B):  # the target followed (the guard's choice: its own)
                c_pt[bi] = o_pt[bi] if ck != 0 and posture_mode else p_star[bi]
            c_scale[:] = o_scale
            for bi in range(B):
                c_sat[bi] = o_scale[bi] < 1.0
            c_jlim[:] = o_jlim
            c_slim[:] = o_slim
            c_tw[:] = o_tw
            if use_forces:
                c_imb[:] = o_imb
            else:
                c_imb[:] = 0.0
        if k == n_steps:
            if k % log_every == 0:  # the final sample: this state and its own contacts
                log_row(
                    j, k * dt, pos, yaw, pitch, roll, q, qdot_cmd, in_c, gap, pred, r, point,
                    (c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb),
                    (L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r,
                     L_point, L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb),
                )  # fmt: skip
                j += 1
            return 0, k, j
        k_end = min(n_steps, (k // control_every + 1) * control_every)
        j, k_done = period_steps(
            k, k_end, log_every, dt, q, pos, yaw, pitch, roll, last_n, qdot_cmd, steer_cmd,
            center, sigma, axis, anchor, com, R, point, n, gap, r, n_p, delta, pred, in_c,
            chain, rw, steer_rate, steer_slot, slide, q_lower, q_upper, tol, paper_model,
            kind, tp, tk, tb, tdm,
            c_steer, c_pt, c_scale, c_sat, c_jlim, c_slim, c_tw, c_imb,
            L_time, L_pos, L_yaw, L_pitch, L_roll, L_q, L_qdot, L_inc, L_gap, L_r, L_point,
            L_steer, L_pt, L_scale, L_sat, L_jlim, L_slim, L_tw, L_imb, j, work, log_work,
        )  # fmt: skip
        if k_done < k_end:
            return 2, k_done, j
        k = k_end


def place_batch(
    pos, yaw, pitch, roll, center, sigma, com, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
    tol, iterations, R, point, n, gap, r, n_p, delta, pred, in_c,
):  # fmt: skip
    """The placement loop of ``KinematicSimulator.initial_state``: up to ``iterations`` rounds
    of contacts and support correction on the fixed chain (center, sigma (B, n, 3), com (B, 3)),
    each applied to (z, pitch, roll) in place, until every correction is below 1e-13; last_n
    holds the warm-start normals (the caller sets the first ones). Returns the rounds done;
    it stops early when a query went off a heightfield ("raise" policy)."""
    work = make_work(center.shape[1], 0)
    for it in range(iterations):
        contacts_into(
            pos, yaw, pitch, roll, center, sigma, last_n, rw, paper_model, kind, tp, tk, tb, tdm,
            R, point, n, gap, r, n_p, work,
        )  # fmt: skip
        support_into(pos, yaw, pitch, point, n, gap, com, R, tol, delta, pred, in_c, work)
        small = True
        for bi in range(pos.shape[0]):
            pos[bi, 2] += delta[bi, 0]
            pitch[bi] = pitch[bi] + delta[bi, 1]
            roll[bi] = roll[bi] + delta[bi, 2]
            for c in range(3):
                small = small and abs(delta[bi, c]) < 1e-13
        if kind == HEIGHTFIELD and tp[8] != 0.0:
            return it + 1
        if small:
            return it + 1
    return iterations


def place_initial(
    xy, yaw, q, chain, rw, paper_model, kind, tp, tk, tb, tdm, tol, iterations,
    pos, pitch, roll, last_n, center, sigma, axis, anchor, com, R, point, n, gap, r, n_p,
    delta, pred, in_c,
):  # fmt: skip
    """``KinematicSimulator.initial_state`` in one call: the chain of q (B, n, k), the attitude
    on the terrain normal at xy (B, 2) (``placement.attitude_on_normal``: roll = asin(-n'_y),
    pitch = atan2(n'_x, n'_z), n' the normal in the yawed frame), the height that puts the
    mean wheel centre at the terrain height plus the mean wheel radius, the warm-start normals
    below the wheel centres (exact model; zeros for the paper's) into last_n, then the rounds
    of :func:`place_batch`. pos (B, 3), pitch, roll (B,) out. Returns the rounds done."""
    B, nw = q.shape[0], q.shape[1]
    work = make_work(nw, chain[5].shape[0])
    ck, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel = chain
    chain_all(
        q, ck, M, hinge, leg_mass, total, t_i, t_f, j_i, j_f, wheel, work[0], work[1], work[2],
        work[3], center, sigma, axis, anchor, com,
    )  # fmt: skip
    nn = work[6]
    rw_mean = 0.0
    for i in range(nw):
        rw_mean += rw[i]
    rw_mean /= nw
    for bi in range(B):
        x, y = xy[bi, 0], xy[bi, 1]
        _normal(kind, tp, tk, tb, tdm, x, y, nn)
        c, s_ = math.cos(yaw[bi]), math.sin(yaw[bi])
        nx = c * nn[0] + s_ * nn[1]
        ny = -s_ * nn[0] + c * nn[1]
        roll[bi] = math.asin(min(max(-ny, -1.0), 1.0))
        pitch[bi] = math.atan2(nx, nn[2])
        cp, sp = math.cos(pitch[bi]), math.sin(pitch[bi])
        cr, sr = math.cos(roll[bi]), math.sin(roll[bi])
        R20, R21, R22 = -sp, cp * sr, cp * cr
        depth = 0.0
        for i in range(nw):
            depth += R20 * center[bi, i, 0] + R21 * center[bi, i, 1] + R22 * center[bi, i, 2]
        depth /= nw
        pos[bi, 0], pos[bi, 1] = x, y
        pos[bi, 2] = _height(kind, tp, tk, tb, tdm, x, y) - depth + rw_mean
        R00, R01, R02 = c * cp, c * sp * sr - s_ * cr, c * sp * cr + s_ * sr
        R10, R11, R12 = s_ * cp, s_ * sp * sr + c * cr, s_ * sp * cr - c * sr
        for i in range(nw):
            if paper_model:
                last_n[bi, i, 0] = last_n[bi, i, 1] = last_n[bi, i, 2] = 0.0
                continue
            e0, e1, e2 = center[bi, i, 0], center[bi, i, 1], center[bi, i, 2]
            wx = pos[bi, 0] + (R00 * e0 + R01 * e1 + R02 * e2)
            wy = pos[bi, 1] + (R10 * e0 + R11 * e1 + R12 * e2)
            _normal(kind, tp, tk, tb, tdm, wx, wy, nn)
            last_n[bi, i, 0], last_n[bi, i, 1], last_n[bi, i, 2] = nn[0], nn[1], nn[2]
    if kind == HEIGHTFIELD and tp[8] != 0.0:
        return 0
    return place_batch(
        pos, yaw, pitch, roll, center, sigma, com, last_n, rw, paper_model, kind, tp, tk, tb,
        tdm, tol, iterations, R, point, n, gap, r, n_p, delta, pred, in_c,
    )  # fmt: skip
