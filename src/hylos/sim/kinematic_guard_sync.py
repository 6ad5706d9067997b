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
    """Hand the compiled ticks ``first`` .. ``last - 1`` (their judged rows) to ``guard``."""
    codes = rec[1][first:last]
    if not np.any(codes != jit_tree_posture.NOT_JUDGED):
        return
    raise NotImplementedError("the guard's compiled judge is not bound yet")
