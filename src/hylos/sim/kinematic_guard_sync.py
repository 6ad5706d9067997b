"""The never-worse guard's judgements inside the compiled kinematic loop, handed to the guard.

Under a guarded target (:class:`hylos.control.guard.GuardedTarget`) the compiled posture tick
(:func:`hylos.control.jit_tree_posture.tree_posture_kernel`) calls the guard's compiled judge
(:func:`hylos.control.guard_judge_jit.judge_kernel`) for each run, keeps the judge's state per
run across ticks and records each judged tick's decision code and numbers. This module builds
those inputs from the Python guard (:func:`judge_state`, :func:`records`) and replays the
records into it afterwards (:func:`replay`): the counters, the last reason (the text
formatted from the code and numbers, :func:`~hylos.control.guard_judge.judge_reason`), the
reverted runs, the adapted clearances, the rigid reference, the configuration and the
once-per-run warning, as its own ticks (``GuardedTarget.__call__``) would have left them.
"""

from __future__ import annotations

import warnings

import numpy as np

from hylos.control import guard_judge, jit_tree_posture
from hylos.control import guard_judge_jit as judge
from hylos.control.guard import ACCEPT, KEPT_REVERTED, NO_REFERENCE, REVERT_MARGIN, REVERT_RHO

#: the judge's state per run and its record of numbers per tick
STATE_SIZE = judge.STATE_SIZE
INFO_SIZE = judge.INFO_SIZE


def _constants(guard) -> tuple | None:
    """:func:`~hylos.control.guard_judge.judge_constants` of ``guard``, kept on it while
    its options stay (None: the judge does not apply to it)."""
    key = (guard.margin_tolerance, guard.rho_tolerance, guard.reached_margin_tolerance)
    key += (guard.reached_rho_tolerance, guard.max_steer_tilt, guard.adapt_clearance, guard.fast)
    hit = guard.__dict__.get("_loop_judge")
    if hit is None or hit[0] != key:
        hit = (key, guard_judge.judge_constants(guard))
        guard.__dict__["_loop_judge"] = hit
    return hit[1]


def judge_applies(ctl) -> bool:
    """Whether the compiled posture tick can compute ``ctl``'s target: unguarded, or guarded
    with the guard's compiled judge bound and its constants available for this guard."""
    from hylos.control.guard import GuardedTarget

    if not isinstance(ctl.target, GuardedTarget):
        return True
    return bool(jit_tree_posture.JUDGE_BOUND) and _constants(ctl.target) is not None


def placeholder_constants() -> tuple:
    """The judge's constants where no guard judges (Hylos, the rigid mode, guard=False): the
    same numba types as a guard's (:func:`hylos.control.guard_judge.placeholder_constants`),
    so that one compiled loop serves every run."""
    if not _PLACEHOLDER:
        _PLACEHOLDER.append(guard_judge.placeholder_constants())
    return _PLACEHOLDER[0]


_PLACEHOLDER: list = []


def judge_constants(guard) -> tuple:
    """The judge's constants of ``guard`` (:func:`judge_applies` said they exist)."""
    return _constants(guard)


def judge_state(guard, B: int) -> np.ndarray:
    """The judge's state (B, STATE_SIZE) of the B runs from the Python guard
    (:func:`hylos.control.guard_judge.judge_state`)."""
    return guard_judge.judge_state(guard, B)


def _apply_state(guard, run: int, row: np.ndarray, shortfall: bool) -> None:
    """The Python guard's state of ``run`` from the judge's state ``row`` after the compiled
    ticks (the inverse of :func:`judge_state`, as ``guard_judge.judge_run`` leaves it): the
    last adapted clearance, the adopted flag, the rigid posture's shortfall where a tick
    recorded one."""
    if row[judge.HAS_Z]:
        guard._z_last[run] = float(row[judge.Z_LAST])
    else:
        guard._z_last.pop(run, None)
    if row[judge.ADOPTED]:
        guard.adopted.add(run)
    if shortfall:
        guard.rigid_shortfall[run] = (float(row[judge.DM]), float(row[judge.DRHO]))


def records(B: int, n_ticks: int, conf_shape: tuple) -> tuple:
    """``guard_rec`` of the compiled loop for B runs and n_ticks ticks: the state (B, S), the
    codes (n_ticks, B) (all "not judged"), the numbers (n_ticks, B, I), the configurations."""
    codes = np.full((n_ticks, B), jit_tree_posture.NOT_JUDGED, dtype=np.int64)
    info = np.zeros((n_ticks, B, INFO_SIZE))
    return np.zeros((B, STATE_SIZE)), codes, info, np.zeros(conf_shape)


def replay(guard, rec: tuple, first: int, last: int, period: float) -> None:
    """Hand the compiled ticks ``first`` .. ``last - 1`` (their judged rows; ``period`` the
    control period [s]) to ``guard`` as its own ``__call__`` would have left it, in the
    order of its loop (tick by tick, run by run): ``ticks``, ``guarded_ticks`` and
    ``last_reason`` (ticks where it kept the rigid posture), the once-per-run warning (the
    first such tick, with its time), ``reverted`` (the run's reason at its revert),
    ``adapted_ticks`` and the runs' state (``_z_last``, from the loop's state of the last
    judged tick), ``reference`` and ``configuration`` (the last judged tick's)."""
    state, codes, info = rec[0], rec[1][first:last], rec[2][first:last]
    judged = codes != jit_tree_posture.NOT_JUDGED
    if not np.any(judged):
        return
    guard.ticks += int(np.sum(judged))
    adapted = judged & (codes == ACCEPT) & (info[..., judge.ADAPTED] != 0)
    guard.adapted_ticks += int(np.sum(adapted))
    its, bs = np.nonzero(judged & (codes >= KEPT_REVERTED))  # row-major: tick, then run
    for t, b in zip(its, bs, strict=True):
        code = int(codes[t, b])
        if code in (REVERT_MARGIN, REVERT_RHO):
            guard.reverted[int(b)] = guard_judge.judge_reason(guard, code, info[t, b], int(b))
    if its.size:
        if guard.guarded_ticks == 0:
            t, b = int(its[0]), int(bs[0])
            reason = guard_judge.judge_reason(guard, int(codes[t, b]), info[t, b], b)
            warnings.warn(
                f"posture target {getattr(guard.target, 'name', guard.target)!r}: {reason} at "
                f"t = {(first + t) * period:.2f} s; the controller keeps the rigid posture while "
                "the target is worse (counted in guarded_ticks)",
                RuntimeWarning,
                stacklevel=4,
            )
        t, b = int(its[-1]), int(bs[-1])
        guard.last_reason = guard_judge.judge_reason(guard, int(codes[t, b]), info[t, b], b)
        guard.guarded_ticks += int(its.size)
    shortfall = np.any(judged & (info[..., judge.SHORTFALL] != 0), axis=0)
    for b in range(state.shape[0]):
        _apply_state(guard, b, state[b], bool(shortfall[b]))
    row = int(np.flatnonzero(np.any(judged, axis=1))[-1])
    from hylos.control.ground_plane import plane_of_normal

    guard.reference = {}
    for b in range(codes.shape[1]):
        if codes[row, b] != NO_REFERENCE:
            normal = np.array(info[row, b, judge.NORMAL : judge.NORMAL + 3])
            m_r = float(info[row, b, judge.M_RIGID])
            guard.reference[b] = (plane_of_normal(normal), normal, m_r)
    guard.configuration = np.array(rec[3])
