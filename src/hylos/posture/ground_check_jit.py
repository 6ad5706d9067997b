"""Joints of the legs below a plane, in loops numba compiles: :func:`buried_into` is
:func:`hylos.posture.ground_check.buried_joints` for one configuration on a plane through the
origin (the guard's ground plane), for the compiled judge
(:mod:`hylos.control.guard_judge_jit`); the reference stays the readable one (tested equal,
tests/test_guard_judge_jit.py). World frame, metres.
"""

from __future__ import annotations


def buried_into(anchor, position, R, grad, check, name_id, tolerance, seen, deepest, out) -> int:
    """The number of distinct joints (by name: a joint shared by legs counts once) whose
    anchor is more than ``tolerance`` below the plane ``h(xy) = grad . xy``, and the deepest
    of them in ``out`` = (leg, slot, depth [m]) (its first leg and slot; among equal depths
    the first in leg-major order, as the reference's stable sort).

    ``anchor`` (n, k, 3): the chain's joint anchors (platform frame); ``position`` (3,) and
    ``R`` (3, 3): the platform pose (world); ``check`` (n, k): the joints checked (not wheels,
    not inert); ``name_id`` (n, k): one number per joint name, < n k. ``seen`` (n k,) int64 and
    ``deepest`` (n k,) float are scratch."""
    n, k = anchor.shape[0], anchor.shape[1]
    for a in range(n * k):
        deepest[a] = -1.0
    m = 0
    for i in range(n):
        for j in range(k):
            if not check[i, j]:
                continue
            x0, x1, x2 = anchor[i, j, 0], anchor[i, j, 1], anchor[i, j, 2]
            w0 = R[0, 0] * x0 + R[0, 1] * x1 + R[0, 2] * x2 + position[0]
            w1 = R[1, 0] * x0 + R[1, 1] * x1 + R[1, 2] * x2 + position[1]
            w2 = R[2, 0] * x0 + R[2, 1] * x1 + R[2, 2] * x2 + position[2]
            depth = (w0 * grad[0] + w1 * grad[1]) - w2
            if not depth > tolerance:
                continue
            name = name_id[i, j]
            if deepest[name] < 0.0:  # a new name, in the reference's insertion order
                seen[m] = i * k + j
                m += 1
            deepest[name] = max(deepest[name], depth)
    best = -1.0
    for a in range(m):
        i, j = seen[a] // k, seen[a] % k
        d = deepest[name_id[i, j]]
        if d > best:
            best = d
            out[0], out[1], out[2] = i, j, d
    return m
