"""The Python side of the guard's compiled judge (:mod:`hylos.control.guard_judge_jit`): its
constants (:func:`judge_constants`, and :func:`placeholder_constants` of the same types for
runs it does not apply to), a run's state (:func:`run_state`, :func:`judge_state`), the
reason's text from a decision code and its numbers (:func:`judge_reason`), and ``_judge`` on
the kernel (:func:`judge_run`, :func:`compiled_judge`, what ``GuardedTarget(fast=True)``
calls). No kernel here: editing this file recompiles nothing.
"""

from __future__ import annotations

import numpy as np

from hylos.control.guard import (
    ACCEPT,
    BURIED,
    KEPT_REVERTED,
    NO_REFERENCE,
    REASONS,
    REVERT_MARGIN,
    REVERT_RHO,
    REVERTED,
    TARGET_LIMITS,
    TARGET_MARGIN,
    TARGET_RHO,
    TARGET_UNREACHABLE,
    TILTED,
)
from hylos.control.guard_judge_jit import (
    ADAPTED,
    ADOPTED,
    COUNT,
    DM,
    DRHO,
    FALLBACK,
    HAS_Z,
    INFO_SIZE,
    LEG,
    M_RIGID,
    NORMAL,
    REVERTED_FLAG,
    SHORTFALL,
    SLOT,
    STATE_SIZE,
    Z_LAST,
    A,
    B,
    compiled_judge_kernel,
    judge_work,
)


def judge_constants(guard) -> tuple | None:
    """The constants of :func:`judge_kernel` for ``guard`` (a
    :class:`~hylos.control.guard.GuardedTarget`; build once per run: its tolerances are read
    now), or None where the kernel does not apply (module docstring)."""
    from hylos.control import guard_reach
    from hylos.model.kinematic_tree import kinematic_tree
    from hylos.model.vehicle import INERT, STEERING, WHEEL
    from hylos.posture.joint_space import joint_space_needed
    from hylos.posture.placement import GAP_TOLERANCE
    from hylos.posture.steering_tilt import steering_slots

    v = guard.vehicle
    if not (guard.fast and guard.adapt_clearance) or v.passive_groups:
        return None
    reach = guard_reach._constants(v)
    tree = kinematic_tree(v)
    if reach is None or tree is None:
        return None
    f = np.ascontiguousarray
    n, k = v.q_nominal.shape
    tol = (float(guard.margin_tolerance), float(guard.rho_tolerance))
    tol += (float(guard.reached_margin_tolerance), float(guard.reached_rho_tolerance))
    tol += (float(guard.max_steer_tilt), float(GAP_TOLERANCE), bool(joint_space_needed(v)))
    tol += (bool(guard._sag_allowed),)
    chain = guard._nominal_chain
    nominal = (f(v.q_nominal, dtype=float), f(v.role_mask(STEERING), dtype=np.bool_))
    nominal += (f(chain.wheel_center, dtype=float), f(chain.wheel_axis, dtype=float))
    nominal += (f(chain.joint_axis, dtype=float), f(np.broadcast_to(v.wheel_radius, (n,)), float))
    mirror = reach["mirror"]
    sigma, sign = (np.arange(n), np.ones((n, k))) if mirror is None else mirror
    lo, hi = reach["limits"]
    reach_in = (mirror is not None, f(sigma, dtype=np.int64), f(sign, dtype=float))
    reach_in += (f(reach["start"], dtype=float), lo, hi, reach["newton"], reach["far"])
    reach_in += (guard_reach.reach_work(n, k, tree[0].shape[0]),)
    cycle = f(v.support_cycle, dtype=np.int64)
    crit = (float(tree[1][0, 16]), cycle, 9.81, np.zeros(0))  # total mass, as compiled_criteria
    names = [name for leg in v.joint_names for name in leg]
    ids = {name: i for i, name in reversed(list(enumerate(names)))}
    name_id = np.array([ids[name] for name in names], dtype=np.int64).reshape(n, k)
    legs, slots = steering_slots(v) if guard._steered else (np.zeros(0), np.zeros(0))
    ground = (f(~(v.role_mask(WHEEL) | v.role_mask(INERT)), dtype=np.bool_), name_id)
    ground += (f(legs, dtype=np.int64), f(slots, dtype=np.int64))
    work = judge_work(n, k, tree[0].shape[0], cycle.size)
    return _writable((tol, nominal, tree, reach_in, crit, ground, work))


def _writable(value):
    """``value`` with every array (in nested tuples) a writable C-contiguous copy: numba types
    a read-only array apart, so these are the types of :func:`placeholder_constants` for any
    vehicle (whose cached chains and limits may be read-only)."""
    if isinstance(value, tuple):
        return tuple(_writable(item) for item in value)
    if isinstance(value, np.ndarray):
        return np.array(value, order="C", copy=True)
    return value


def judge_reason(guard, code: int, info: np.ndarray, run: int = 0) -> str:
    """The reason ``GuardedTarget._judge`` gives for decision ``code`` of run ``run`` with
    :func:`judge_kernel`'s ``info`` ("" where the target or p* is followed)."""
    from hylos.control.ground_plane import plane_of_normal
    from hylos.control.guard_reach import residual_error
    from hylos.errors import UnreachablePostureError
    from hylos.posture.ground_check import buried_text
    from hylos.posture.steering_tilt import tilted_text

    v = guard.vehicle
    leg, slot, count = int(info[LEG]), int(info[SLOT]), int(info[COUNT])
    if code in (ACCEPT, NO_REFERENCE):
        return ""
    if code == KEPT_REVERTED:
        return guard.reverted[run]
    if code in (REVERT_MARGIN, REVERT_RHO):
        return REVERTED.format(REASONS[code].format(info[A], info[B]))
    if code == TARGET_UNREACHABLE:
        plane = plane_of_normal(np.array(info[NORMAL : NORMAL + 3]))
        exc = residual_error(v, plane, float(info[A]), int(info[B]))
        return REASONS[TARGET_UNREACHABLE].format(exc)
    if code == TARGET_LIMITS:
        q = v.q_nominal.copy()  # within its limits: the first joint out is this one
        q[leg, slot] = info[A]
        try:
            v.check_limits(q)
        except UnreachablePostureError as exc:
            return REASONS[TARGET_UNREACHABLE].format(exc)
    if code == BURIED:
        name = v.joint_names[leg][slot]
        return REASONS[BURIED].format(buried_text([(name, float(info[A]))] * count))
    if code == TILTED:
        tilted = [(v.joint_names[leg][slot], float(info[A]), float(info[B]))] * count
        return REASONS[TILTED].format(tilted_text(tilted, guard.max_steer_tilt))
    if code in (TARGET_MARGIN, TARGET_RHO):
        return REASONS[code].format(info[A], info[B])
    raise ValueError(f"judge code {code}: no reason")  # pragma: no cover - a kernel bug


def placeholder_constants() -> tuple:
    """Constants of :func:`judge_constants`' numba types for no vehicle (one leg, one joint,
    one body): what a compiled loop passes where the judge does not apply (Hylos' closed form,
    an unguarded run), so that it compiles once; never judged with (tested: the same type as
    the constants of the zoo's vehicles)."""
    from hylos.control.guard_reach import reach_work

    def f(*shape):
        return np.zeros(shape)

    def b(*shape):
        return np.zeros(shape, dtype=np.bool_)

    def i(*shape):
        return np.zeros(shape, dtype=np.int64)

    tol = (0.0, 0.0, 0.0, 0.0, 0.0, 0.0, False, False)
    nominal = (f(1, 1), b(1, 1), f(1, 3), f(1, 3), f(1, 1, 3), f(1))
    tree = (i(1, 3), f(1, 17), i(1, 3), f(1, 7), i(1, 2))
    newton = (tree, b(1, 1), b(1, 1), b(1), b(1), f(1), False, False, i(1), i(1), f(1), f(1))
    far = (tree, b(1, 1), b(1, 1), f(1), i(1))
    reach = (False, i(1), f(1, 1), f(1, 1), f(1, 1), f(1, 1), newton, far, reach_work(1, 1, 1))
    crit = (0.0, i(3), 9.81, f(0))
    ground = (b(1, 1), i(1, 1), i(0), i(0))
    return tol, nominal, tree, reach, crit, ground, judge_work(1, 1, 1, 3)


def run_state(guard, run: int) -> np.ndarray:
    """The state (STATE_SIZE,) of run ``run`` that :func:`judge_kernel` reads and updates,
    from the guard's (``reverted``, ``_z_last``, ``adopted``, ``rigid_shortfall``)."""
    state = np.zeros(STATE_SIZE)
    state[REVERTED_FLAG], state[HAS_Z] = run in guard.reverted, run in guard._z_last
    state[Z_LAST], state[ADOPTED] = guard._z_last.get(run, 0.0), run in guard.adopted
    state[DM], state[DRHO] = guard.rigid_shortfall.get(run, (0.0, 0.0))
    return state


def judge_state(guard, runs: int) -> np.ndarray:
    """The states (runs, STATE_SIZE) of runs 0 .. runs - 1 (:func:`run_state`)."""
    return np.array([run_state(guard, run) for run in range(runs)]).reshape(runs, STATE_SIZE)


def judge_run(guard, consts, kernel, p_star, q, r, pitch, roll, run):
    """``guard._judge(p_star, q, r, pitch, roll, run)`` by ``kernel`` (:func:`judge_kernel`,
    compiled or not) with ``consts`` (:func:`judge_constants`): the same (p, reason,
    configuration) and the same changes of the guard's state (``reverted``, ``_z_last``,
    ``adapted_ticks``, ``reference``); the reference ``_judge`` where the kernel declines."""
    state = run_state(guard, run)
    p_out, q_out = np.empty(p_star.shape), np.empty(guard.vehicle.q_nominal.shape)
    info = np.empty(INFO_SIZE)
    f = np.ascontiguousarray
    code = kernel(
        f(p_star, dtype=float), f(q, dtype=float), f(r, dtype=float), float(pitch),
        float(roll), state, consts, p_out, q_out, info,
    )  # fmt: skip
    if code == FALLBACK:
        return guard._judge(p_star, q, r, pitch, roll, run)
    reason = judge_reason(guard, code, info, run)
    if code != NO_REFERENCE:
        from hylos.control.ground_plane import plane_of_normal

        normal = np.array(info[NORMAL : NORMAL + 3])
        guard.reference[run] = (plane_of_normal(normal), normal, float(info[M_RIGID]))
    if code in (REVERT_MARGIN, REVERT_RHO):
        guard.reverted[run] = reason
    if info[SHORTFALL]:
        guard.rigid_shortfall[run] = (float(state[DM]), float(state[DRHO]))
    if code == ACCEPT:
        guard.adopted.add(run)
        if info[ADAPTED]:
            guard.adapted_ticks += 1
            guard._z_last[run] = float(state[Z_LAST])
        else:
            guard._z_last.pop(run, None)
    return p_out, reason, q_out


def compiled_judge(guard):
    """``guard._judge`` on the compiled kernel (a function of the same arguments), or None
    where it does not apply (module docstring); kept on the guard while its options stay."""
    key = (guard.margin_tolerance, guard.rho_tolerance, guard.reached_margin_tolerance)
    key += (guard.reached_rho_tolerance, guard.max_steer_tilt, guard.adapt_clearance, guard.fast)
    hit = guard.__dict__.get("_compiled_judge")
    if hit is not None and hit[0] == key:
        return hit[1]
    kernel = compiled_judge_kernel()
    consts = judge_constants(guard) if kernel is not None else None
    judge = None
    if consts is not None:

        def judge(p_star, q, r, pitch, roll, run):
            return judge_run(guard, consts, kernel, p_star, q, r, pitch, roll, run)

    guard.__dict__["_compiled_judge"] = (key, judge)
    return judge
