"""Joints of the legs below the ground: a check on postures the optimiser returns.

The kinetostatic model (Eqs. 1-13) puts the wheels on the ground and nothing else. A leg whose
knee folds down can then reach a lower Phi with the knee through the ground (the built-in
quadruped's optimal postures on side slopes put a knee 5-9 cm below it when only the hips had
a clearance), which no vehicle can take: the MuJoCo engine's legs hit the terrain, the wheels
lift, the vehicle tips. :func:`joint_clearances` gives the optimiser's rows of g that keep such
joints above the ground (:class:`hylos.posture.optimal_problem.PostureProblem`);
:func:`buried_joints` checks any posture (the optimiser's answer, a target the controller is
given), so that one with a joint below the ground is still refused (``optimize``, ``analyze
--posture optimal``) and the controller's guard keeps the rigid posture instead of following
it (:class:`hylos.control.guard.GuardedTarget`). World frame, metres.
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


#: [m] a joint whose nominal anchor is within this of its leg's hip anchor or wheel centre, or
#: not lower than the hip anchor, gets no clearance row of its own (:func:`joint_clearances`)
ANCHOR_TOLERANCE = 1e-6


def joint_clearances(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple]:
    """(legs, slots, clearances [m], names) of the clearance rows of g for the joints other
    than the hips: the hips' rule applied to each joint anchor (``chain.joint_anchor``, the
    point :func:`hylos.posture.ground_check.buried_joints` checks) that hangs below its hip.

    The kinetostatic model (Eqs. 1-13) puts the wheels on the ground and nothing else, so a
    leg whose knee folds down may reach a lower Phi with the knee through the ground (the
    quadruped on side slopes). Each such anchor must stay ``CLEARANCE_SHARE`` x its own height
    above flat ground in the nominal posture above the terrain: the nominal posture keeps
    60 % of that margin on any plane, as for the hips, and the rule needs no size of the links
    (which the model files do not give). No row for a wheel, an inert joint, a joint whose
    anchor is at the hip or the wheel centre (the hip's row and the wheel's contact hold it)
    or not lower than the hip (Hylos' knees, level with the hips and folding up: Hylos keeps
    its constraints and compiled kernel; a knee driven below the ground anyway is still
    refused by ``buried_joints``), nor for one on the segment from its hip anchor to its wheel
    centre over a grid of the joint limits (rover6's stacked joints: its height above a
    plane lies between theirs). A joint shared by legs gets one row. Once per vehicle."""
    hit = vehicle.__dict__.get("_joint_clearances")
    key = (vehicle.q_nominal, getattr(vehicle, "params", None))
    if hit is not None and all(a is b for a, b in zip(hit[0], key, strict=True)):
        return hit[1]
    from hylos.posture.optimal_problem import CLEARANCE_SHARE, _joint_grid
    from hylos.posture.seeds import nominal_posture_vector
    from hylos.posture.vector import Z_G

    chain = vehicle.chain(vehicle.q_nominal)
    z_g = nominal_posture_vector(vehicle)[Z_G]
    check = ~(vehicle.role_mask(WHEEL) | vehicle.role_mask(INERT))
    grid = vehicle.chain(_joint_grid(vehicle, 5))
    legs, slots, clear, names = [], [], [], []
    for leg in range(vehicle.n_legs):
        hip, centre = chain.joint_anchor[leg, 0], chain.wheel_center[leg]
        for slot in range(1, vehicle.n_joints):
            a, name = chain.joint_anchor[leg, slot], vehicle.joint_names[leg][slot]
            height = float(a[2] - z_g)  # above flat ground, nominal posture
            if (
                not check[leg, slot] or name in names or height <= ANCHOR_TOLERANCE
                or a[2] > hip[2] - ANCHOR_TOLERANCE
                or np.linalg.norm(a - hip) <= ANCHOR_TOLERANCE
                or np.linalg.norm(a - centre) <= ANCHOR_TOLERANCE
                or _on_segment(grid, leg, slot)
            ):  # fmt: skip
                continue
            legs.append(leg)
            slots.append(slot)
            clear.append(CLEARANCE_SHARE * height)
            names.append(name)
    out = (
        np.array(legs, dtype=np.int64), np.array(slots, dtype=np.int64),
        np.array(clear, dtype=float), tuple(names),
    )  # fmt: skip
    for arr in out[:3]:
        arr.setflags(write=False)
    vehicle.__dict__["_joint_clearances"] = (key, out)
    return out


def _on_segment(chain, leg: int, slot: int) -> bool:
    """Whether the joint's anchor is on the segment hip anchor - wheel centre in every sample
    of ``chain`` (batched, (S, n, k, 3) anchors), to ANCHOR_TOLERANCE [m]."""
    hip, centre = chain.joint_anchor[:, leg, 0], chain.wheel_center[:, leg]
    d, a = centre - hip, chain.joint_anchor[:, leg, slot] - hip
    t = np.clip(np.sum(a * d, -1) / np.maximum(np.sum(d * d, -1), 1e-300), 0.0, 1.0)
    return bool(np.max(np.linalg.norm(a - t[:, None] * d, axis=-1)) <= ANCHOR_TOLERANCE)
