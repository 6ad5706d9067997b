"""The rigid-posture controller tick of any tree vehicle, compiled: the kinematic loop's tick.

:meth:`hylos.control.controller.PostureController.step` in ``mode="none"`` (the rigid nominal
posture: posture joints held, steering and wheel rates follow the trajectory) for a vehicle
whose legs are a tree of hinges and slides, as one loop-level function that the compiled
kinematic loop (:func:`hylos.sim.kinematic_jit_loop.run_full`) calls at each control tick.
Per run, the same operations as the general path:

1. the measurement of :func:`hylos.control.jit_tree.tree_measure_run` (the chain, the known
   normals or the paper's average plane of the contact points, Section 4.3; the disk contacts
   r_i = C_i - r_w u_i, paper slip 7) and the posture p of Eq. (15);
2. the inverse velocity model Eq. (27), (22), (19)/(23) with pdot = 0 and no load-balancing
   rates, :func:`hylos.control.jit_tree.tree_inverse_run` (the generic steering fixed point);
3. :func:`hylos.control.actuator_limits.limited_command` in rigid mode: the posture joints'
   rates zero, one speed scale for the whole command, the posture joints' safety clip, and
   :func:`~hylos.control.actuator_limits.steering_command` (range, then rate).

The kernel returns :data:`FALLBACK` (the tick then runs in ``PostureController.step``, which
gives the same command or raises the named error) for posture control (``posture_mode``: the
loop calls :func:`hylos.control.jit_tree_posture.tree_posture_kernel` then), a bad sensor value, a
measurement or inverse the compiled kernels decline (``singular="raise"`` at a singular leg),
or a non-finite command (a leg solved by damped least squares is not one: the command is the
general path's, and the kinematic loop logs no singular-leg flag). It never writes the
caller's state. Tested equal to the general path through whole kinematic runs
(tests/test_kinematic_generic.py, 1e-9).
"""

from __future__ import annotations

import math

import numpy as np

from hylos.control.jit_tree import inverse_work, tree_inverse_run, tree_measure_run

#: kernel status: the command is complete.
OK = 0
#: kernel status: the general path must decide (see the module docstring).
FALLBACK = 1

#: the compiled measurement and inverse velocity (hylos.control.jit_tree), bound by
#: :func:`compiled_tree_tick`.
_measure = tree_measure_run
_inverse = tree_inverse_run
_inverse_work = inverse_work


def tree_tick_kernel(
    q, pitch, roll, v_t, known, use_known, forces, use_forces, p_star, K, posture_mode,
    t_i, t_f, j_i, j_f, wheel, tree_ctl, rw, slide, q_lower, q_upper, inv_qmax, qdot_max,
    lo_s, hi_s, period, zg_exact, iterations, tol, cond_max, acc, work,
    qdot_out, steer_out, p_out, n_out, pdot_out, scale_out, twist_out, imb_out, steer_lim_out,
    joint_lim_out, acc_out,
) -> int:  # fmt: skip
    """One rigid tick of B runs (module docstring); returns :data:`OK` or :data:`FALLBACK`.

    Inputs as :func:`hylos.control.jit.tick_kernel`'s (q (B, n, k), pitch, roll (B,), v_t
    (B, 3), known (B, n, 3) platform-frame normals used if ``use_known``; forces, p_star, K
    unused in rigid mode), the tree arrays of :func:`~hylos.model.kinematic_tree.kinematic_tree`
    and ``tree_ctl`` = (active, posture (n, k) bool, steer_slot (n,) int (the steering slot,
    0 without one), has_steer (n,) bool, use_lateral (the controller holds lateral wheel
    rates: zero in rigid mode), damping, singular_raise). Outputs: the joint rates (B, n, k),
    steering angles, p (B, 3 + n), the normals used (B, n, 3), pdot (zero), the speed scale,
    the normal rates (zero), the imbalance (zero), the steering-limited and joint-limited
    flags and the integral term (``acc`` unchanged). ``work``: :func:`tick_work`'s scratch."""
    active, posture, steer_slot, has_steer, use_lateral, damping, singular_raise = tree_ctl
    if posture_mode:
        return FALLBACK  # posture control: the guarded target and load balancing (module doc)
    B, n, k = q.shape[0], q.shape[1], q.shape[2]
    center, sigma, rot, axis, anchor, sub_com, com, normals, r, frame = work[:10]
    pdot, zeros, qd, qn, v_p, xdot, r2, frame2, cond, damped, resid = work[10:21]
    J, L, M, N, inv_work = work[21:]
    for bi in range(B):
        # a bad reading (non-finite, attitude out of range): the general path raises or holds
        if not (math.isfinite(pitch[bi]) and math.isfinite(roll[bi])):
            return FALLBACK
        if not (abs(pitch[bi]) < math.pi / 2 and abs(roll[bi]) < math.pi):
            return FALLBACK
        for i in range(n):
            for j in range(k):
                if not math.isfinite(q[bi, i, j]):
                    return FALLBACK
            if use_known:
                for c in range(3):
                    if not math.isfinite(known[bi, i, c]):
                        return FALLBACK
        # 1) measurement and p (Eq. 15)
        status = _measure(
            q[bi], known[bi], use_known, t_i, t_f, j_i, j_f, wheel, rw, center, sigma, rot,
            axis, anchor, sub_com, com, normals, r, frame,
        )  # fmt: skip
        if status != OK:
            return FALLBACK
        zg = 0.0
        for i in range(n):
            zg += r[i, 2]
        p_out[bi, 0], p_out[bi, 1], p_out[bi, 2] = roll[bi], pitch[bi], zg / n
        for i in range(n):
            p_out[bi, 3 + i] = r[i, 0]
            for c in range(3):
                n_out[bi, i, c] = normals[i, c]
        for c in range(3 + n):
            pdot_out[bi, c] = 0.0
        # 2) Eq. (27), (22), (19)/(23) with pdot = 0, no normal rates, no lateral rates
        status = _inverse(
            q[bi], pdot, v_t[bi], pitch[bi], roll[bi], normals, zeros, zeros, use_lateral,
            t_i, t_f, j_i, j_f, wheel, active, posture, steer_slot, has_steer, slide, rw,
            zg_exact, True, singular_raise, iterations, tol, cond_max, damping,
            qd, qn, v_p, xdot, r2, frame2, cond, damped, resid, J, L, M, N, inv_work,
        )  # fmt: skip
        if status != OK:
            return FALLBACK  # (a damped leg is no reason: the loop does not log it)
        # 3) limits: posture joints held, one speed scale, the safety clip, the steering
        mxr = 0.0
        for i in range(n):
            for j in range(k):
                x = 0.0 if posture[i, j] else qd[i, j]
                qd[i, j] = x
                m = abs(x) * inv_qmax[i, j]
                if m > mxr or m != m:  # m != m: NaN, kept (as np.max) so the tick declines
                    mxr = m
        scale = 1.0 / max(mxr, 1.0)
        scale_out[bi] = scale
        for i in range(n):
            for j in range(k):
                x = qd[i, j] * scale
                limited = False
                if posture[i, j]:  # never past a limit within one period
                    hi = max((q_upper[i, j] - q[bi, i, j]) / period, 0.0)
                    lo = min((q_lower[i, j] - q[bi, i, j]) / period, 0.0)
                    clipped = min(max(x, lo), hi)
                    limited = clipped != x
                    x = clipped
                if not math.isfinite(x):
                    return FALLBACK  # the general path refuses to send it
                qdot_out[bi, i, j] = x
                joint_lim_out[bi, i, j] = limited
            twist_out[bi, i] = 0.0
            sl = steer_slot[i]
            current = q[bi, i, sl]
            want = qn[i, sl]
            rate = qdot_max[i, sl] * period
            cmd = min(max(want, lo_s[i]), hi_s[i])
            cmd = min(max(cmd, current - rate), current + rate)
            steer_lim_out[bi, i] = has_steer[i] and abs(cmd - want) > 1e-12
            cmd = cmd if has_steer[i] else current
            if not math.isfinite(cmd):
                return FALLBACK
            steer_out[bi, i] = cmd
            acc_out[bi, i] = acc[bi, i]
        imb_out[bi] = 0.0
    return OK


def tick_work(n, k, nb):
    """Scratch arrays of :func:`tree_tick_kernel` for n legs of k slots and a tree of nb bodies
    (allocated once per run by the kinematic loop): the measurement's, pdot and the normal and
    lateral rates (zeros, never written), the inverse velocity's outputs and its own scratch
    (:func:`hylos.control.jit_tree.inverse_work`)."""
    return (
        np.empty((n, 3)), np.empty((n, 3)), np.empty((n, 3, 3)), np.empty((n, k, 3)),
        np.empty((n, k, 3)), np.empty((n, k, 3)), np.empty(3), np.empty((n, 3)),
        np.empty((n, 3)), np.empty((n, 3, 3)),
        np.zeros(3 + n), np.zeros(n), np.empty((n, k)), np.empty((n, k)), np.empty(6),
        np.empty(n), np.empty((n, 3)), np.empty((n, 3, 3)), np.empty(n),
        np.empty(n, dtype=np.bool_), np.empty(n),
        np.empty((n, 3, k)), np.empty((n, 3, 7)), np.empty((n, k, 7)), np.empty((n, k)),
        _inverse_work(n, k, nb),
    )  # fmt: skip


def compiled_tree_tick(njit):
    """(:func:`tree_tick_kernel`, :func:`tick_work`) compiled by ``njit`` (the kinematic loop's
    options), their callees the compiled kernels of :mod:`hylos.control.jit_tree`; None
    without them."""
    from hylos.control import jit_tree

    if jit_tree.compiled_tree_kernels() is None:
        return None
    g = globals()
    g["_measure"] = jit_tree.tree_measure_run  # rebound to compiled versions by jit_tree
    g["_inverse"] = jit_tree.tree_inverse_run
    g["_inverse_work"] = jit_tree.inverse_work
    return njit(tree_tick_kernel), njit(tick_work)
