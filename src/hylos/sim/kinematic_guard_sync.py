"""The never-worse guard's judgements inside the compiled kinematic loop, handed to the guard.

Under a guarded target (:class:`hylos.control.guard.GuardedTarget`) the compiled posture tick
(:func:`hylos.control.jit_tree_posture.tree_posture_kernel`) calls the guard's compiled judge
for each run, keeps the judge's state per run across ticks and records each judged tick's
decision code and numbers. This module builds those inputs from the Python guard
(:func:`judge_state`, :func:`records`) and replays the records into it afterwards
(:func:`replay`): the counters, the last reason (the text formatted from the code and numbers
as ``GuardedTarget._judge`` formats it), the reverted runs, the adapted clearances, the
configuration and the once-per-run warning, as its own ticks would have left them.
"""

from __future__ import annotations

import numpy as np

from hylos.control import jit_tree_posture

#: the judge's state per run and its record of numbers per tick (placeholders until the
#: compiled judge is bound)
STATE_SIZE = 3
INFO_SIZE = 12


def judge_applies(ctl) -> bool:
    """Whether the compiled posture tick can compute ``ctl``'s target: unguarded, or guarded
    with the guard's compiled judge bound and its constants available for this guard."""
    from hylos.control.guard import GuardedTarget

    if not isinstance(ctl.target, GuardedTarget):
        return True
    return bool(jit_tree_posture.JUDGE_BOUND)


def placeholder_constants() -> tuple:
    """The judge's constants where no guard judges (Hylos, the rigid mode, guard=False): the
    same types as a guard's, so that one compiled loop serves every run."""
    return (np.zeros(1),)


def judge_constants(guard) -> tuple:
    """The judge's constants of ``guard`` (built once per run)."""
    return placeholder_constants()


def judge_state(guard, B: int) -> np.ndarray:
    """The judge's state (B, STATE_SIZE) of the B runs, from the Python guard."""
    return np.zeros((B, STATE_SIZE))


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
    ``adapted_ticks`` and ``_z_last`` (the clearance used where it was adapted), ``reference``
    and ``configuration`` (the last judged tick's)."""
    from hylos.control import guard_judge_jit as judge

    codes = rec[1][first:last]
    judged = codes != jit_tree_posture.NOT_JUDGED
    if not np.any(judged):
        return
    info = rec[2][first:last]
    rows = np.flatnonzero(np.any(judged, axis=1))
    guard.ticks += int(np.sum(judged))
    accept = judged & (codes == judge.ACCEPT)
    adapted = accept & (info[..., judge.INFO_ADAPTED] != 0)
    guard.adapted_ticks += int(np.sum(adapted))
    for b in np.flatnonzero(np.any(accept, axis=0)):  # the run's last accepted tick
        t = int(np.flatnonzero(accept[:, b])[-1])
        if adapted[t, b]:
            guard._z_last[int(b)] = float(info[t, b, judge.INFO_Z])
        else:
            guard._z_last.pop(int(b), None)
    kept = judged & (codes >= judge.KEPT_REVERTED)
    if np.any(kept):
        its, bs = np.nonzero(kept)  # row-major: tick by tick, run by run
        reverts = (codes == judge.REVERT_MARGIN) | (codes == judge.REVERT_RHO)
        for t, b in zip(*np.nonzero(reverts & judged), strict=True):
            guard.reverted[int(b)] = judge.judge_reason(guard, int(codes[t, b]), info[t, b], int(b))
        if guard.guarded_ticks == 0:
            t, b = int(its[0]), int(bs[0])
            reason = judge.judge_reason(guard, int(codes[t, b]), info[t, b], b)
            import warnings

            warnings.warn(
                f"posture target {getattr(guard.target, 'name', guard.target)!r}: {reason} at "
                f"t = {(first + t) * period:.2f} s; the controller keeps the rigid posture while "
                "the target is worse (counted in guarded_ticks)",
                RuntimeWarning,
                stacklevel=4,
            )
        t, b = int(its[-1]), int(bs[-1])
        guard.last_reason = judge.judge_reason(guard, int(codes[t, b]), info[t, b], b)
        guard.guarded_ticks += len(its)
    last_row = int(rows[-1])
    guard.reference = judge.reference_of(guard, codes[last_row], info[last_row])
    guard.configuration = np.array(rec[3])
