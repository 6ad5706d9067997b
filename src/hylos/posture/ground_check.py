"""Joints of the legs below the ground: a check on postures the optimiser returns.

The kinetostatic model (Eqs. 1-13) puts the wheels on the ground and nothing else: the optimal
posture's constraints (:mod:`hylos.posture.optimal_problem`) keep the hips above a clearance,
not the other joints. A leg whose knee folds down can then be given a posture with the knee
through the ground (the built-in quadruped's optimal postures on side slopes put a knee 5-9 cm
below it), which no vehicle can take: the MuJoCo engine's legs hit the terrain, the wheels
lift, the vehicle tips. :func:`buried_joints` finds such joints, so that the posture is refused
(``optimize``, ``analyze --posture optimal``) and the controller's guard keeps the rigid posture
instead of following it (:class:`hylos.control.guard.GuardedTarget`). World frame, metres.
"""

from __future__ import annotations

import numpy as np

from hylos.model.vehicle import INERT, WHEEL, Vehicle

#: [m] a joint's axis point lower than this below the ground counts as buried (a tolerance
#: for rounding only: the anchor is the joint axis' point, the link around it is thicker)
BURIED_TOLERANCE = 1e-6


def buried_joints(
    vehicle: Vehicle, q: np.ndarray, position: np.ndarray, rotation: np.ndarray, terrain
) -> list[tuple[str, float]]:
    """(joint name, depth [m] > 0) of every non-wheel joint whose anchor (its axis' point,
    ``vehicle.chain(q).joint_anchor``) is below the terrain surface, deepest first.

    ``q`` (n, k) joints; ``position`` (3,) and ``rotation`` (3, 3) the platform pose (world);
    ``terrain`` anything with ``height(points)`` (world xy -> z). A joint shared by legs (a
    rocker) is listed once."""
    q = np.asarray(q, dtype=float)
    anchors = vehicle.chain(q).joint_anchor @ np.asarray(rotation, dtype=float).T
    anchors = anchors + np.asarray(position, dtype=float)
    depth = np.asarray(terrain.height(anchors), dtype=float) - anchors[..., 2]
    check = ~(vehicle.role_mask(WHEEL) | vehicle.role_mask(INERT))
    found: dict[str, float] = {}
    for leg, slot in zip(*np.nonzero(check & (depth > BURIED_TOLERANCE)), strict=True):
        name = vehicle.joint_names[leg][slot]
        found[name] = max(found.get(name, 0.0), float(depth[leg, slot]))
    return sorted(found.items(), key=lambda item: -item[1])


def buried_text(buried: list[tuple[str, float]]) -> str:
    """One phrase for a message: "joint 'FL_knee' 0.030 m below the ground (and 2 more)"."""
    name, depth = buried[0]
    more = f" (and {len(buried) - 1} more)" if len(buried) > 1 else ""
    return f"joint {name!r} {depth:.3f} m below the ground{more}"
