"""The posture-control tick of any tree vehicle, compiled: the kinematic loop's tick.

:meth:`hylos.control.controller.PostureController.step` in ``mode="posture"`` under a constant
target (the sub-optimal posture of Eq. 28 at the target pitch, or a fixed one; guarded or not)
for a vehicle whose legs are a tree of hinges and slides and that has no steering joint, as
one loop-level function that the compiled kinematic loop
(:func:`hylos.sim.kinematic_jit_loop.run_full`) calls at each control tick. Per run, the same
operations in the same order as the general path:

1. the measurement (:func:`hylos.control.jit_tree.tree_measure_run`: the chain, the known
   normals or the paper's average plane, Section 4.3; the disk contacts) and p of Eq. (15);
2. the target p*: the constant one, or the never-worse guard's choice on the current ground
   (:func:`hylos.control.guard_judge_jit.judge_kernel`, ``GuardedTarget._judge`` compiled;
   the loop hands its decisions to the Python guard, :mod:`hylos.sim.kinematic_guard_sync`);
3. Eq. (24) ``pdot = K_p (p* - p)``; the load-balancing normal rates
   ``s = k_w n P f / sum f`` (:func:`hylos.control.load_balance.twist_rates`, P the support's
   null-space projector) with the optional integral term (clamped, anti-windup); the lateral
   hold of legs that move their wheel sideways, ``ydot_i = -K_x (y_i - y_i,nominal)``;
4. Eq. (27), (22), (23) with those rates, :func:`hylos.control.jit_tree.tree_inverse_run`;
5. under a guarded target, the singular-leg check of
   :func:`hylos.control.singular_escape.escaped_inverse`: every leg's rho_i (Section
   "singular legs" there) clear of :data:`~hylos.control.singular_escape.ESCAPE_RATIO_HIGH`;
6. :func:`hylos.control.actuator_limits.limited_command` in posture mode: one speed scale;
   no posture joint reaching a limit within the period (else the general path re-solves the
   legs, :func:`~hylos.control.actuator_limits.stop_at_joint_limits`), the safety clip.

It returns :data:`FALLBACK` (the tick then runs in ``PostureController.step``, from the same
state: the kernel writes only its outputs) for a bad sensor value, a measurement or inverse
the compiled kernels decline, a leg near its singularity under the guard, a posture joint at
a limit, degenerate contacts for the load balancing, or a non-finite command. Tested equal
to the general path through whole kinematic runs (tests/test_kinematic_generic.py, 1e-9).
"""

from __future__ import annotations

import math

import numpy as np

from hylos.control.jit_tree import inverse_work, tree_inverse_run, tree_measure_run
from hylos.control.load_balance import MIN_TOTAL_LOAD
from hylos.control.singular_escape import ESCAPE_RATIO_HIGH
from hylos.control.small_svd import svd_rows_into

#: kernel status: the command is complete.
OK = 0
#: kernel status: the general path must decide (module docstring).
FALLBACK = 1
#: a leg whose rho_i is below ESCAPE_RATIO_HIGH times this goes to the general path (which
#: decides the escape itself: a margin for the rounding between the two SVDs)
ESCAPE_SLACK = 1.0 + 1e-6

#: the compiled measurement, inverse velocity and SVD (hylos.control.jit_tree), bound by
#: :func:`compiled_posture_tick`.
_measure = tree_measure_run
_inverse = tree_inverse_run
_inverse_work = inverse_work
_svd = svd_rows_into


#: the judge's codes: it declines (the general path's guard decides; its state untouched)
JUDGE_DECLINED = -1
#: a record row of a tick the compiled kernel did not judge
NOT_JUDGED = -2


def judge_stub(p_star, q, r, pitch, roll, state, consts, p_out, q_out, info) -> int:
    """The guard's judge until the compiled one is bound: always declines (the general
    path's :class:`~hylos.control.guard.GuardedTarget` decides)."""
    return JUDGE_DECLINED


#: the guard's compiled judge (:func:`hylos.control.guard_judge_jit.judge_kernel`, or the
#: stub), bound by :func:`compiled_posture_tick`; while the stub is bound, the kinematic loop
#: runs guarded targets on the general path (hylos.sim.kinematic_compiled_run).
_judge = judge_stub
JUDGE_BOUND = False


def twist_into(r, forces, gain, ti, limit, period, acc_in, s_out, acc_out) -> float:
    """The load-balancing normal rates of one run into s_out (n,) [m/s] and the integral term
    into acc_out (n,); returns the imbalance, NaN where the general path must decide (the
    contacts' x, y nearly collinear, or a non-finite result).

    :func:`hylos.control.load_balance.twist_rates`: ``f = max(f, 0)``, ``fN = P f`` with
    ``P = I - A (A^t A)^-1 A^t``, ``A = [1, x_i, y_i]`` (r (n, 3) contacts, platform frame;
    P = 0 for n <= 3), ``s = k_w n fN / sum f`` (0 when sum f <= MIN_TOTAL_LOAD), imbalance
    ``sign(fN_0) sqrt(n) |fN| / sum f``; then the controller's integral term (``ti`` > 0):
    ``acc = clip(acc + n fN / sum f T, +-limit T_i / k_w)``, ``s += k_w / T_i acc``."""
    n = r.shape[0]
    total = 0.0
    for i in range(n):
        total += max(forces[i], 0.0)
    inv_total = 1.0 / total if total > MIN_TOTAL_LOAD else 0.0
    norm2 = 0.0
    fn0 = 0.0
    if n > 3:
        g00 = g01 = g02 = g11 = g12 = g22 = 0.0
        b0 = b1 = b2 = 0.0
        for i in range(n):
            x, y, f = r[i, 0], r[i, 1], max(forces[i], 0.0)
            g00 += 1.0
            g01 += x
            g02 += y
            g11 += x * x
            g12 += x * y
            g22 += y * y
            b0 += f
            b1 += x * f
            b2 += y * f
        # (A^t A) c = A^t f by Cramer's rule (3 x 3, symmetric)
        c00 = g11 * g22 - g12 * g12
        c01 = g02 * g12 - g01 * g22
        c02 = g01 * g12 - g02 * g11
        det = g00 * c00 + g01 * c01 + g02 * c02
        if not abs(det) > 1e-10 * g00 * g11 * g22:
            return math.nan  # collinear contacts: the reference's solve is ill-posed
        c11 = g00 * g22 - g02 * g02
        c12 = g01 * g02 - g00 * g12
        c22 = g00 * g11 - g01 * g01
        a0 = (c00 * b0 + c01 * b1 + c02 * b2) / det
        a1 = (c01 * b0 + c11 * b1 + c12 * b2) / det
        a2 = (c02 * b0 + c12 * b1 + c22 * b2) / det
        for i in range(n):
            fn = max(forces[i], 0.0) - (a0 + a1 * r[i, 0] + a2 * r[i, 1])
            s_out[i] = fn  # fN for now
            norm2 += fn * fn
        fn0 = s_out[0]
    else:
        for i in range(n):
            s_out[i] = 0.0
    sign = -1.0 if fn0 < 0 else 1.0
    imbalance = sign * math.sqrt(n) * math.sqrt(norm2) * inv_total
    lim = limit * ti / gain if ti > 0 else 0.0
    for i in range(n):
        u = 1.0 * n * s_out[i] * inv_total  # n P f / sum f: the proportional law's s / k_w
        s = gain * n * s_out[i] * inv_total
        acc_out[i] = acc_in[i]
        if ti > 0:
            a = min(max(acc_in[i] + u * period, -lim), lim)
            acc_out[i] = a
            s = s + gain / ti * a
        if not math.isfinite(s):
            return math.nan
        s_out[i] = s
    return imbalance


def leg_rho(center, axis, anchor, slide, posture, rank, M, s, U, Vt, W, V) -> float:
    """rho_i = sigma_r / sigma_1 of one leg's wheel-centre Jacobian over its posture joints
    (:func:`hylos.control.singular_escape.singular_directions`: columns
    ``a_j x (C - anchor_j)``, a_j for a slide, :func:`~hylos.control.inverse_velocity.
    center_columns`; r = ``rank`` the leg's full rank); inf for a leg of rank 0. center (3,),
    axis, anchor (k, 3), slide, posture (k,) bool; M (3, k), s (3,), U (3, 3), Vt (3, k),
    W (k, 3), V (3, 3) scratch."""
    k = axis.shape[0]
    for j in range(k):
        a0, a1, a2 = axis[j, 0], axis[j, 1], axis[j, 2]
        if not posture[j]:
            M[0, j] = M[1, j] = M[2, j] = 0.0
        elif slide[j]:
            M[0, j], M[1, j], M[2, j] = a0, a1, a2
        else:
            l0 = center[0] - anchor[j, 0]
            l1 = center[1] - anchor[j, 1]
            l2 = center[2] - anchor[j, 2]
            M[0, j] = a1 * l2 - a2 * l1
            M[1, j] = a2 * l0 - a0 * l2
            M[2, j] = a0 * l1 - a1 * l0
    if rank <= 0:
        return math.inf
    _svd(M, s, U, Vt, W, V)
    sig_r, sig_1 = s[rank - 1], s[0]
    if not (sig_1 > 0.0 and math.isfinite(sig_r)):
        return math.inf
    return sig_r / sig_1


def tree_posture_kernel(
    q, pitch, roll, v_t, known, use_known, forces, use_forces, p_star, K,
    t_i, t_f, j_i, j_f, wheel, tree_ctl, post_ctl, rw, slide, q_lower, q_upper, inv_qmax,
    qdot_max, lo_s, hi_s, period, zg_exact, iterations, tol, cond_max, twist_gain, twist_ti,
    twist_limit, acc, work, post_work, it, guard_rec,
    qdot_out, steer_out, p_out, n_out, pdot_out, scale_out, twist_out, imb_out, steer_lim_out,
    joint_lim_out, acc_out, pt_out,
) -> int:  # fmt: skip
    """One posture tick of B runs (module docstring, :func:`posture_runs`); returns
    :data:`OK` or :data:`FALLBACK`. Under a guarded target the guard's state is its own again
    where the tick declines (no run's judgement is kept: the general path judges them all).

    ``guard_rec`` = (state (B, S) the judge's state per run, in/out; codes (T, B) int and
    info (T, B, I) the judge's code and numbers of tick ``it`` of each run (:data:`NOT_JUDGED`
    where the tick declines: the caller replays the others into the Python guard); conf
    (B, n, k) the configuration realising each run's target at the last judged tick)."""
    state, codes, info, conf = guard_rec
    backup, conf_new = post_work[8], post_work[9]
    guarded = post_ctl[3]
    if guarded:
        for bi in range(state.shape[0]):
            for c in range(state.shape[1]):
                backup[bi, c] = state[bi, c]
    status = posture_runs(
        q, pitch, roll, v_t, known, use_known, forces, use_forces, p_star, K,
        t_i, t_f, j_i, j_f, wheel, tree_ctl, post_ctl, rw, slide, q_lower, q_upper, inv_qmax,
        qdot_max, lo_s, hi_s, period, zg_exact, iterations, tol, cond_max, twist_gain,
        twist_ti, twist_limit, acc, work, post_work, it, state, codes, info, conf_new,
        qdot_out, steer_out, p_out, n_out, pdot_out, scale_out, twist_out, imb_out,
        steer_lim_out, joint_lim_out, acc_out, pt_out,
    )  # fmt: skip
    if not guarded:
        return status
    if status != OK:
        for bi in range(state.shape[0]):
            codes[it, bi] = NOT_JUDGED
            for c in range(state.shape[1]):
                state[bi, c] = backup[bi, c]
        return status
    conf[:] = conf_new
    return OK


def posture_runs(
    q, pitch, roll, v_t, known, use_known, forces, use_forces, p_star, K,
    t_i, t_f, j_i, j_f, wheel, tree_ctl, post_ctl, rw, slide, q_lower, q_upper, inv_qmax,
    qdot_max, lo_s, hi_s, period, zg_exact, iterations, tol, cond_max, twist_gain, twist_ti,
    twist_limit, acc, work, post_work, it, state, codes, info, conf,
    qdot_out, steer_out, p_out, n_out, pdot_out, scale_out, twist_out, imb_out, steer_lim_out,
    joint_lim_out, acc_out, pt_out,
) -> int:  # fmt: skip
    """The runs of :func:`tree_posture_kernel`'s tick; returns :data:`OK` or :data:`FALLBACK`
    (then the guard's state may be half written: the caller restores it).

    Inputs as :func:`hylos.control.jit_tree_tick.tree_tick_kernel`'s, plus forces (B, n) the
    sensed wheel loads [N] (used if ``use_forces``), p_star (B, 3 + n) the constant target,
    K (3 + n,) the gains of Eq. (24), the twist law's k_w [m/s], T_i [s] and limit [m/s], and
    ``post_ctl`` = (lateral (n,) bool (legs on the lateral hold), y_ref (n,) their nominal
    track [m], lateral gain [1/s], guarded (the target is a GuardedTarget), rank (n,) int (the
    legs' full rank, :func:`~hylos.control.singular_escape.full_leg_rank`), the judge's
    constants (``hylos.control.guard_judge_jit``)). ``work``:
    :func:`hylos.control.jit_tree_tick.tick_work`'s scratch, ``post_work``:
    :func:`posture_work`'s. Outputs as the rigid kernel's (pdot now K (p* - p), the normal
    rates s scale, the imbalance) and pt_out (B, 3 + n) the target followed."""
    active, posture, steer_slot, has_steer, use_lateral, damping, singular_raise = tree_ctl
    lateral, y_ref, lat_gain, guarded, rank, consts = post_ctl
    B, n, k = q.shape[0], q.shape[1], q.shape[2]
    center, sigma, rot, axis, anchor, sub_com, com, normals, r, frame = work[:10]
    qd, qn, v_p, xdot, r2, frame2, cond, damped, resid = work[12:21]
    J, L, M, N, inv_work = work[21:]
    s_rate, lat_rate, Ms, sv, Us, Vts, Ws, Vs = post_work[:8]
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
            if use_forces and not math.isfinite(forces[bi, i]):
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
        # 2) the target: constant, or the guard's choice on this ground
        for c in range(3 + n):
            pt_out[bi, c] = p_star[bi, c]
        if guarded:  # hylos.control.guard.GuardedTarget._judge on the measured contacts
            code = _judge(
                p_star[bi], q[bi], r, pitch[bi], roll[bi], state[bi], consts, pt_out[bi],
                conf[bi], info[it, bi],
            )  # fmt: skip
            if code < 0:
                return FALLBACK
            codes[it, bi] = code
        # 3) Eq. (24), the load balancing and the lateral hold
        for c in range(3 + n):
            pdot_out[bi, c] = K[c] * (pt_out[bi, c] - p_out[bi, c])
        imb = 0.0
        if use_forces:
            imb = twist_into(
                r, forces[bi], twist_gain, twist_ti, twist_limit, period, acc[bi], s_rate,
                acc_out[bi],
            )  # fmt: skip
            if not math.isfinite(imb):
                return FALLBACK
        else:
            for i in range(n):
                s_rate[i] = 0.0
                acc_out[bi, i] = acc[bi, i]
        for i in range(n):
            lat_rate[i] = -lat_gain * (center[i, 1] - y_ref[i]) if lateral[i] else 0.0
        # 4) Eq. (27), (22), (19)/(23)
        status = _inverse(
            q[bi], pdot_out[bi], v_t[bi], pitch[bi], roll[bi], normals, s_rate, lat_rate,
            use_lateral, t_i, t_f, j_i, j_f, wheel, active, posture, steer_slot, has_steer,
            slide, rw, zg_exact, True, singular_raise, iterations, tol, cond_max, damping,
            qd, qn, v_p, xdot, r2, frame2, cond, damped, resid, J, L, M, N, inv_work,
        )  # fmt: skip
        if status != OK:
            return FALLBACK
        # 5) a leg near its singularity under the guard: the general path's escape decides
        if guarded:
            for i in range(n):
                rho = leg_rho(
                    center[i], axis[i], anchor[i], slide[i], posture[i], rank[i], Ms, sv, Us,
                    Vts, Ws, Vs,
                )  # fmt: skip
                if not rho >= ESCAPE_RATIO_HIGH * ESCAPE_SLACK:
                    return FALLBACK
        # 6) limits: one speed scale, no posture joint at a limit, the safety clip
        mxr = 0.0
        for i in range(n):
            for j in range(k):
                m = abs(qd[i, j]) * inv_qmax[i, j]
                if m > mxr or m != m:  # m != m: NaN, kept (as np.max) so the tick declines
                    mxr = m
        if mxr != mxr:
            return FALLBACK  # a NaN rate (a joint without speed): the general path refuses
        scale = 1.0 / max(mxr, 1.0)
        scale_out[bi] = scale
        for i in range(n):
            for j in range(k):
                x = qd[i, j] * scale
                limited = False
                if posture[i, j]:
                    hi = (q_upper[i, j] - q[bi, i, j]) / period
                    lo = (q_lower[i, j] - q[bi, i, j]) / period
                    if x > hi + 1e-12 or x < lo - 1e-12:
                        return FALLBACK  # the general path stops it and re-solves the leg
                    hi = max(hi, 0.0)
                    lo = min(lo, 0.0)
                    clipped = min(max(x, lo), hi)
                    limited = clipped != x
                    x = clipped
                if not math.isfinite(x):
                    return FALLBACK  # the general path refuses to send it
                qdot_out[bi, i, j] = x
                joint_lim_out[bi, i, j] = limited
            twist_out[bi, i] = s_rate[i] * scale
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
        imb_out[bi] = imb
    return OK


def posture_work(B, n, k, s):
    """Scratch arrays of :func:`tree_posture_kernel` for B runs of n legs of k slots and a
    judge state of s numbers: the normal and lateral rates (n,), :func:`leg_rho`'s (M (3, k),
    s (3,), U, Vt, W, V), the judge state's backup (B, s) and the configurations (B, n, k)."""
    return (
        np.zeros(n), np.zeros(n), np.empty((3, k)), np.empty(3), np.empty((3, 3)),
        np.empty((3, k)), np.empty((k, 3)), np.empty((3, 3)), np.empty((B, s)),
        np.empty((B, n, k)),
    )  # fmt: skip


def compiled_posture_tick(njit):
    """(:func:`tree_posture_kernel`, :func:`posture_work`) compiled by ``njit`` (the kinematic
    loop's options), their callees the compiled kernels of :mod:`hylos.control.jit_tree`; None
    without them."""
    from hylos.control import jit_tree

    if jit_tree.compiled_tree_kernels() is None:
        return None
    g = globals()
    g["_measure"] = jit_tree.tree_measure_run  # rebound to compiled versions by jit_tree
    g["_inverse"] = jit_tree.tree_inverse_run
    g["_inverse_work"] = jit_tree.inverse_work
    g["_svd"] = jit_tree._svd
    from hylos.control.guard_judge_jit import compiled_judge_kernel

    judge = compiled_judge_kernel()  # the guard's judge (its own cache)
    g["_judge"] = njit(judge_stub) if judge is None else judge
    g["JUDGE_BOUND"] = judge is not None
    g["twist_into"] = njit(twist_into)
    g["leg_rho"] = njit(leg_rho)
    g["posture_runs"] = njit(posture_runs)
    return njit(tree_posture_kernel), njit(posture_work)
