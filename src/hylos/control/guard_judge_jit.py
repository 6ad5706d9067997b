"""The guard's judge for tree vehicles as one compiled function: :meth:`GuardedTarget._judge
<hylos.control.guard.GuardedTarget._judge>` of one run, decision by decision, with no Python.

:func:`judge_kernel` takes what the controller's tick has (the target's p*, the measured
configuration q, its contact points r in the platform frame, the inclinometer's pitch and
roll) and the guard's state of the run, and does what ``_judge`` does, in its order:

1. the ground plane: the least-squares plane of the contacts in the yaw-free frame
   (:func:`hylos.geometry.plane_fit.plane_normal_into`, the closed form of the reference's
   SVD normal, equal to rounding), as the plane terrain ``plane_of_normal`` builds (slope,
   azimuth, its gradient and normal);
2. the rigid nominal posture and the measured one (steering at nominal) placed on it
   (:func:`hylos.control.guard_jit.place_on_plane`, chains by
   :func:`hylos.model.kinematic_tree.tree_chain_run`);
3. the target realised on it: the plane problem (:func:`hylos.control.guard_reach.
   plane_problem_into`) and the clearance search (:func:`~hylos.control.guard_reach.
   reach_kernel`);
4. m_s (Eq. 10, 12) and rho_max (Eq. 11, forces of Eq. 13) of the three
   (:func:`hylos.kinetostatics.evaluation_jit.evaluate_batch`);
5. the decisions: the reached posture's reversion (against the rigid posture as realised:
   its shortfall recorded until a target is adopted), the target's realisation, joints below the
   ground (:func:`hylos.posture.ground_check_jit.buried_into`), steering axes near the ground
   (:mod:`hylos.posture.steering_tilt`), the margin and rho tolerances, the adapted clearance.

It returns a decision code (:data:`hylos.control.guard.ACCEPT` ... ``TARGET_RHO``) and the
numbers of its reason in ``info`` (slots below); :func:`hylos.control.guard_judge.judge_reason`
makes the reason's text from them, the same text ``_judge`` makes (its templates,
:data:`hylos.control.guard.REASONS`).
:data:`FALLBACK` where the kernel declines the tick (the reference then decides: the Newton
kernel declines a start, a vehicle whose posture map has rank < dim p finds no clearance, a
malformed target, a degenerate plane fit, a target whose wheel lies flat on the plane); the
run's state is then untouched. The Python side (the kernel's constants, the run's state, the
reason's text, ``_judge`` on the kernel) is :mod:`hylos.control.guard_judge` (no kernel there:
editing it recompiles nothing); with ``HYLOS_JIT=0`` the kernel runs interpreted. Tested
against the reference guard tick by tick (tests/test_guard_judge_jit.py).
"""

from __future__ import annotations

import math

import numpy as np

from hylos.control.guard import (
    ACCEPT,
    BURIED,
    KEPT_REVERTED,
    NO_REFERENCE,
    REVERT_MARGIN,
    REVERT_RHO,
    TARGET_LIMITS,
    TARGET_MARGIN,
    TARGET_RHO,
    TARGET_UNREACHABLE,
    TILTED,
)
from hylos.control.guard_jit import PLACED, _rotation, place_on_plane
from hylos.control.guard_reach import (
    DECLINED,
    LIMIT_TOLERANCE,
    TOLERANCE,
    UNREACHABLE,
    plane_problem_into,
    reach_kernel,
    solve_row,
)
from hylos.geometry.plane_fit import plane_normal_into
from hylos.kinetostatics.evaluation_jit import FORCE_ANGLE, WHEEL_FLAT, evaluate_batch
from hylos.model.kinematic_tree import tree_chain_run
from hylos.posture.ground_check import BURIED_TOLERANCE
from hylos.posture.ground_check_jit import buried_into
from hylos.posture.inverse import MAX_TILT
from hylos.posture.steering_tilt import STEER_TILT_TOLERANCE
from hylos.posture.vector import PITCH, ROLL, X_FIRST, Z_G
from hylos.terrain.jit import PLANE

#: judge_kernel's code where it declines the tick (the reference decides; state untouched)
FALLBACK = -1
#: the slots of judge_kernel's ``info``: the reason's two numbers, the joint it names (leg,
#: slot) and how many joints (buried or tilted); the guard plane's normal (3, world, yaw-free);
#: the rigid posture's m_s (NaN where none); 1 if the clearance was adapted; the z_g followed;
#: 1 if the rigid posture's shortfall was recorded (state's DM, DRHO)
A, B, LEG, SLOT, COUNT, NORMAL, M_RIGID, ADAPTED, Z_USED, SHORTFALL = 0, 1, 2, 3, 4, 5, 8, 9, 10, 11
INFO_ADAPTED, INFO_Z = ADAPTED, Z_USED  # the names the compiled loop uses
INFO_SIZE = 12
#: the state of a run (judge_kernel's ``state``, (STATE_SIZE,)): reverted (0/1), has a last
#: adapted clearance (0/1), that clearance, a target adopted (0/1), the rigid posture's
#: shortfall as realised (m_s, rho_max; GuardedTarget.rigid_shortfall, 0 where none)
REVERTED_FLAG, HAS_Z, Z_LAST, ADOPTED, DM, DRHO = 0, 1, 2, 3, 4, 5
STATE_SIZE = 6
#: place_on_plane's iterations (GuardedTarget._place's)
PLACE_ITERATIONS = 30

#: the callees, bound to their compiled versions by _compile
_place = place_on_plane
_reach = reach_kernel
_solve = solve_row
_problem = plane_problem_into
_chain = tree_chain_run
_fit = plane_normal_into
_evaluate = evaluate_batch
_buried = buried_into
_rot = _rotation


def _plane_into(normal, nrm, grad) -> None:
    """The plane of :func:`hylos.control.ground_plane.plane_of_normal`: its normal ``nrm``
    and height gradient ``grad`` as :class:`~hylos.terrain.plane.PlaneTerrain` computes them
    (slope acos n_z capped at 1.5 rad, downhill azimuth atan2(n_y, n_x))."""
    slope = math.acos(min(max(normal[2], -1.0), 1.0))
    azimuth = math.atan2(normal[1], normal[0]) if slope > 1e-9 else 0.0
    slope = min(slope, 1.5)
    d0, d1 = math.cos(azimuth), math.sin(azimuth)
    t = math.tan(slope)
    grad[0], grad[1] = -t * d0, -t * d1
    s = math.sin(slope)
    nrm[0], nrm[1], nrm[2] = s * d0, s * d1, math.cos(slope)


def _row(b, x, chain, rows) -> None:
    """Row b of the criteria batch: the chain just computed (center, sigma, com of ``chain``)
    and the pose x = (z, pitch, roll) at xy = 0, yaw 0."""
    center, sigma, com = chain[3], chain[4], chain[7]
    cen3, sig3, com3, pos3, R3 = rows
    for i in range(center.shape[0]):
        for a in range(3):
            cen3[b, i, a], sig3[b, i, a] = center[i, a], sigma[i, a]
    for a in range(3):
        com3[b, a] = com[a]
        pos3[b, a] = 0.0
    pos3[b, 2] = x[0]
    _rot(x[1], x[2], R3[b])


def _chain_of(q, tree, chain) -> None:
    """The compiled tree chain of q into ``chain`` (X, Rw, acc, center, sigma, axis, anchor,
    com)."""
    t_i, t_f, j_i, j_f, wheel = tree
    X, Rw, acc, center, sigma, axis, anchor, com = chain
    _chain(q, t_i, t_f, j_i, j_f, wheel, X, Rw, acc, center, sigma, axis, anchor, com)


def _copy_row(b, rows) -> None:
    """Row b of the criteria batch as row 0 (a row with nothing to evaluate)."""
    cen3, sig3, com3, pos3, R3 = rows
    cen3[b], sig3[b], com3[b], pos3[b], R3[b] = cen3[0], sig3[0], com3[0], pos3[0], R3[0]


def _rho_max(rho, b) -> float:
    """max rho_i of row b, inf where it is not finite (GuardedTarget._criteria_of)."""
    m = -math.inf
    for i in range(rho.shape[1]):
        v = rho[b, i]
        if not v == v:
            return math.inf
        m = max(m, v)
    return m if math.isfinite(m) else math.inf


def _keep(src, q_src, p_out, q_out) -> None:
    """p_out = src (m,), q_out = q_src (n, k)."""
    for a in range(src.shape[0]):
        p_out[a] = src[a]
    for i in range(q_src.shape[0]):
        for j in range(q_src.shape[1]):
            q_out[i, j] = q_src[i, j]


def _tilt(axis, i, j, R, normal) -> float:
    """The angle [rad] in [0, pi/2] between joint (i, j)'s axis (platform frame, rotation R)
    and the normal line (:func:`hylos.posture.steering_tilt.steering_tilts`)."""
    m0 = axis[i, j, 0] * R[0, 0] + axis[i, j, 1] * R[0, 1] + axis[i, j, 2] * R[0, 2]
    m1 = axis[i, j, 0] * R[1, 0] + axis[i, j, 1] * R[1, 1] + axis[i, j, 2] * R[1, 2]
    m2 = axis[i, j, 0] * R[2, 0] + axis[i, j, 1] * R[2, 1] + axis[i, j, 2] * R[2, 2]
    c = abs(m0 * normal[0] + m1 * normal[1] + m2 * normal[2])
    c = c / math.sqrt(m0 * m0 + m1 * m1 + m2 * m2)
    return math.acos(min(max(c, 0.0), 1.0))


def _tilted(steer_legs, steer_slots, axis, R, rigid_axis, R_r, normal, max_tilt, out) -> int:
    """:func:`hylos.posture.steering_tilt.tilted_steering`: the number of steering joints whose
    axis (``axis`` (n, k, 3) of the target's chain, rotation R) is tilted from the ground
    normal by more than max(max_tilt, the rigid chain's tilt); out = (leg, slot, tilt, rigid
    tilt) of the most tilted (the first of equal ones)."""
    count = 0
    best = -1.0
    for e in range(steer_legs.shape[0]):
        i, j = steer_legs[e], steer_slots[e]
        t, t_r = _tilt(axis, i, j, R, normal), _tilt(rigid_axis, i, j, R_r, normal)
        if t > max(max_tilt, t_r) + STEER_TILT_TOLERANCE:
            count += 1
            if t > best:
                best = t
                out[0], out[1], out[2], out[3] = i, j, t, t_r
    return count


def _valid_target(p) -> bool:
    """p passes :func:`hylos.posture.inverse.check_posture_vector` (finite, roll and pitch
    within MAX_TILT, z_g < 0)."""
    for a in range(p.shape[0]):
        if not math.isfinite(p[a]):
            return False
    return abs(p[ROLL]) <= MAX_TILT and abs(p[PITCH]) <= MAX_TILT and p[Z_G] < 0


def _unreachable(pb, problem, q_t, pos_t, rwork, lo, hi, info) -> int:
    """The reference's error for a target no clearance realises (guard_reach._first_error):
    TARGET_UNREACHABLE (info A, B = residual, Newton iterations) or TARGET_LIMITS (info LEG,
    SLOT, A = the first joint out of its limits and its value); FALLBACK where neither."""
    if _solve(pb[Z_G], pb, problem, q_t, pos_t, rwork) == -1:
        return FALLBACK
    F, its = rwork[17], rwork[18]
    res = 0.0
    for a in range(F.shape[1]):
        res = max(res, abs(F[0, a]))
    if not res <= TOLERANCE:
        info[A], info[B] = res, its[0]
        return TARGET_UNREACHABLE
    for i in range(q_t.shape[0]):
        for j in range(q_t.shape[1]):
            x = q_t[i, j]
            if x < lo[i, j] - LIMIT_TOLERANCE or x > hi[i, j] + LIMIT_TOLERANCE:
                info[LEG], info[SLOT], info[A] = i, j, x
                return TARGET_LIMITS
    return FALLBACK


def judge_kernel(p_star, q, r, pitch, roll, state, consts, p_out, q_out, info) -> int:
    """GuardedTarget._judge of one run (module docstring): p_out (m,) the p to follow, q_out
    (n, k) the configuration realising it (``GuardedTarget.configuration``), ``info`` the
    reason's numbers; ``state`` (STATE_SIZE,) the run's (REVERTED_FLAG ... DRHO), updated
    (not where it returns FALLBACK).
    ``consts``: :func:`judge_constants`'. Returns the decision code, or FALLBACK."""
    tol, nominal, tree, reach, crit, ground, work = consts
    margin_tol, rho_tol, reached_margin_tol, reached_rho_tol, max_tilt, gap_tol = tol[:6]
    joint_space, sag_allowed = tol[6], tol[7]
    q_nom, steer, nom_center, nom_sigma, nom_axis, rw = nominal
    mirrored, m_sigma, m_sign, start, lo, hi, newton, far, rwork = reach
    mass, cycle, gravity, tk = crit
    check, name_id, steer_legs, steer_slots = ground
    R, pts, normal, nrm, grad, x_r, x_a, point, rr, p_rig, q_a, q_t, pos_t = work[:13]
    pb, q_start, n_c, tp, seen, deepest, out4 = work[13:20]
    chain, rows, evaluated = work[20], work[21], work[22]
    forces, rho, theta, margin, phi, gap, point3, com_w, residual, status = evaluated
    R3 = rows[4]
    axis, anchor = chain[5], chain[6]
    n = q.shape[0]
    for a in range(info.shape[0]):
        info[a] = 0.0
    info[M_RIGID] = math.nan
    # 1. the ground plane (fit_plane_normal of r R^t, plane_of_normal)
    _rot(pitch, roll, R)
    for i in range(n):
        for a in range(3):
            pts[i, a] = r[i, 0] * R[a, 0] + r[i, 1] * R[a, 1] + r[i, 2] * R[a, 2]
    if not _fit(pts, normal):
        return FALLBACK  # a repeated eigenvalue: the reference's SVD
    _plane_into(normal, nrm, grad)
    for a in range(3):
        info[NORMAL + a] = normal[a]
    # 2. the rigid posture on it (no reference: nothing to compare with)
    if _place(nom_center, nom_sigma, rw, nrm, grad, False, gap_tol, PLACE_ITERATIONS, x_r,
              point, rr) != PLACED:  # fmt: skip
        _keep(p_star, q, p_out, q_out)
        return NO_REFERENCE
    p_rig[ROLL], p_rig[PITCH] = x_r[2], x_r[1]
    z_mean = 0.0
    for i in range(n):
        z_mean += rr[i, 2]
        p_rig[X_FIRST + i] = rr[i, 0]
    p_rig[Z_G] = z_mean / n
    _chain_of(q_nom, tree, chain)
    _row(0, x_r, chain, rows)
    reverted = state[REVERTED_FLAG] != 0.0
    reached = realised = False
    target_code = ACCEPT
    z = 0.0
    if not reverted:
        # the measured posture, steering at nominal
        for i in range(n):
            for j in range(q.shape[1]):
                q_a[i, j] = q_nom[i, j] if steer[i, j] else q[i, j]
        _chain_of(q_a, tree, chain)
        if _place(chain[3], chain[4], rw, nrm, grad, False, gap_tol, PLACE_ITERATIONS, x_a, point,
                  rr) == PLACED:  # fmt: skip
            reached = True
            _row(1, x_a, chain, rows)
        # 3. the target on the plane, its clearance adapted
        if not _valid_target(p_star):
            return FALLBACK  # the reference's InvalidParameterError text
        flip = _problem(nrm, p_star[PITCH], p_star[ROLL], mirrored, m_sigma, m_sign, start,
                        p_star, pb, q_start, n_c, R)  # fmt: skip
        problem = (n_c, flip, m_sigma, m_sign, q_start, 0.0, nrm[2], lo, hi, newton)
        found, z = _reach(pb, state[Z_LAST], state[HAS_Z] != 0.0, problem, far, q_t, pos_t,
                          rwork)  # fmt: skip
        if found == DECLINED:
            return FALLBACK
        if found == UNREACHABLE:
            if joint_space:
                return FALLBACK  # the reference's most level configuration
            target_code = _unreachable(pb, problem, q_t, pos_t, rwork, lo, hi, info)
            if target_code == FALLBACK:
                return FALLBACK
        else:
            realised = True
            x_a[0], x_a[1], x_a[2] = pos_t[2], p_star[PITCH], p_star[ROLL]
            _chain_of(q_t, tree, chain)  # its anchors and axes stay in chain
            _row(2, x_a, chain, rows)
            for a in range(3):
                rows[3][2, a] = pos_t[a]
    if not reached:
        _copy_row(1, rows)
    if not realised:
        _copy_row(2, rows)
    # 4. the criteria of the three (Eq. 10-13)
    tp[0], tp[1], tp[2], tp[3], tp[4], tp[5] = 0.0, grad[0], grad[1], nrm[0], nrm[1], nrm[2]
    _evaluate(
        rows[0], rows[1], rows[2], mass, rows[3], R3, rw, False, 1, PLANE, tp, tk, tk, tk,
        cycle, FORCE_ANGLE, False, gravity, 1.0, 1.0, forces, rho, theta, margin, phi, gap,
        point3, com_w, residual, status,
    )  # fmt: skip
    if status[0] == WHEEL_FLAT:
        _keep(p_star, q, p_out, q_out)
        return NO_REFERENCE
    m_r, rho_r = margin[0], _rho_max(rho, 0)
    info[M_RIGID] = m_r
    # 5. the decisions, in _judge's order
    if reverted:
        _keep(p_rig, q_nom, p_out, q_out)
        return KEPT_REVERTED
    shortfall = False
    dm = drho = 0.0
    if reached and status[1] != WHEEL_FLAT:
        m_a, rho_a = margin[1], _rho_max(rho, 1)
        code = ACCEPT
        if state[ADOPTED] == 0.0 and sag_allowed:  # the rigid posture as realised
            shortfall = True
            dm, drho = max(0.0, m_r - m_a), max(0.0, rho_a - rho_r)
        elif m_a < m_r - state[DM] - reached_margin_tol:
            code, info[A], info[B] = REVERT_MARGIN, m_a, m_r - state[DM]
        elif rho_a > rho_r + state[DRHO] + reached_rho_tol:
            code, info[A], info[B] = REVERT_RHO, rho_a, rho_r + state[DRHO]
        if code != ACCEPT:
            state[REVERTED_FLAG] = 1.0
            _keep(p_rig, q_nom, p_out, q_out)
            return code
    if target_code == ACCEPT and status[2] == WHEEL_FLAT:
        return FALLBACK  # the reference's SingularConfigurationError text (state untouched)
    if shortfall:
        state[DM], state[DRHO], info[SHORTFALL] = dm, drho, 1.0
    if target_code != ACCEPT:
        _keep(p_rig, q_nom, p_out, q_out)
        return target_code
    count = _buried(anchor, pos_t, R3[2], grad, check, name_id, BURIED_TOLERANCE, seen,
                    deepest, out4)  # fmt: skip
    if count:
        info[LEG], info[SLOT], info[A], info[COUNT] = out4[0], out4[1], out4[2], count
        _keep(p_rig, q_nom, p_out, q_out)
        return BURIED
    if steer_legs.shape[0]:
        count = _tilted(steer_legs, steer_slots, axis, R3[2], nom_axis, R3[0], normal,
                        max_tilt, out4)  # fmt: skip
        if count:
            info[LEG], info[SLOT], info[A], info[B] = out4[0], out4[1], out4[2], out4[3]
            info[COUNT] = count
            _keep(p_rig, q_nom, p_out, q_out)
            return TILTED
    m_t, rho_t = margin[2], _rho_max(rho, 2)
    if m_t < m_r - margin_tol:
        info[A], info[B] = m_t, m_r
        _keep(p_rig, q_nom, p_out, q_out)
        return TARGET_MARGIN
    if rho_t > rho_r + rho_tol:
        info[A], info[B] = rho_t, rho_r
        _keep(p_rig, q_nom, p_out, q_out)
        return TARGET_RHO
    _keep(p_star, q_t, p_out, q_out)
    state[ADOPTED] = 1.0
    if abs(z - p_out[Z_G]) > 1e-12:
        info[ADAPTED] = 1.0
        state[HAS_Z], state[Z_LAST] = 1.0, z
        p_out[Z_G] = z
    else:
        state[HAS_Z] = 0.0
    info[Z_USED] = p_out[Z_G]
    return ACCEPT


def judge_work(n: int, k: int, nb: int, m_axes: int) -> tuple:
    """Scratch arrays of :func:`judge_kernel` (n legs, k joint slots, nb tree bodies, m_axes
    tip-over axes)."""
    e = np.empty
    m = X_FIRST + n
    work = (e((3, 3)), e((n, 3)), e(3), e(3), e(2), e(3), e(3), e((n, 3)), e((n, 3)), e(m))
    work += (e((n, k)), e((n, k)), e(3), e(m), e((n, k)), e((1, 3)), e(6))
    work += (np.zeros(n * k, dtype=np.int64), e(n * k), e(4))
    chain = (e((nb, 3)), e((nb, 3, 3)), e((nb, 3)), e((n, 3)), e((n, 3)), e((n, k, 3)))
    chain += (e((n, k, 3)), e(3))
    rows = (e((3, n, 3)), e((3, n, 3)), e((3, 3)), e((3, 3)), e((3, 3, 3)))
    evaluated = (e((3, n, 3)), e((3, n)), e((3, m_axes)), e(3), e(3), e((3, n)), e((3, n, 3)))
    evaluated += (e((3, 3)), e(3), np.zeros(3, dtype=np.int64))
    return work + (chain, rows, evaluated)


def _drop_stale_cache() -> bool:
    """Delete this module's numba cache files if a file whose loops they embed changed
    (:func:`hylos._compile_cache.drop_stale_cache`); True if caching is safe."""
    import importlib

    from hylos._compile_cache import drop_stale_cache

    names = ("control.guard", "control.guard_jit", "control.guard_reach", "control.jit_tree")
    names += ("control.small_svd", "control.small_linalg", "geometry.plane_fit")
    names += ("kinetostatics.evaluation_jit", "terrain.jit", "model.kinematic_tree")
    names += ("posture.ground_check", "posture.ground_check_jit", "posture.steering_tilt")
    names += ("posture.inverse", "posture.newton", "posture.newton_jit", "posture.placement")
    names += ("posture.suboptimal_reach", "posture.vector")
    sources = [importlib.import_module(f"hylos.{name}").__file__ for name in names]
    stamp = "guard_judge_jit.embedded-sha256"
    return drop_stale_cache(__file__, "guard_judge_jit.*-*.nb*", stamp, sources)


def _compile():
    """The compiled :func:`judge_kernel` (its callees bound compiled), or None."""
    from hylos._jit import NJIT_OPTIONS, numba_or_none

    numba = numba_or_none()
    if numba is None:
        return None
    from hylos.control import guard_jit, guard_reach, jit_tree
    from hylos.kinetostatics.evaluation_jit import compiled_physics

    reach, place, physics = guard_reach.compiled_reach(), guard_jit.compiled_placement(), None
    if reach is not None and place is not None:
        physics = compiled_physics()
    if physics is None or jit_tree.compiled_tree_kernels() is None:
        return None
    opts = dict(NJIT_OPTIONS)
    opts["cache"] = bool(opts["cache"]) and _drop_stale_cache()
    g = globals()
    g["_place"], g["_reach"], g["_solve"] = place, reach, guard_reach.solve_row
    g["_problem"], g["_rot"] = guard_reach._problem_into, guard_reach._rotation
    g["_chain"], g["_fit"] = jit_tree._chain, jit_tree._plane_normal
    g["_evaluate"] = physics["evaluate_batch"]
    g["_buried"] = numba.njit(**opts)(buried_into)
    for name in ("_plane_into", "_row", "_chain_of", "_copy_row", "_rho_max", "_keep"):
        g[name] = numba.njit(**opts)(g[name])
    for name in ("_tilt", "_tilted", "_valid_target", "_unreachable"):
        g[name] = numba.njit(**opts)(g[name])
    return numba.njit(**opts)(judge_kernel)


_COMPILED: list = []


def compiled_judge_kernel():
    """The compiled :func:`judge_kernel` (compiled or loaded from the cache on first use), or
    None (no numba, ``HYLOS_JIT=0``)."""
    if not _COMPILED:
        _COMPILED.append(_compile())
    return _COMPILED[0]
