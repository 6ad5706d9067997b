"""Steering axes tilted toward the ground: a check on posture targets (issue 11, never worse).

Eq. (19) steers each wheel so that it rolls along the velocity v'_i of its contact point: the
steering joint turns the wheel axis sigma_i about its own axis mu_i. The wheel's heading on the
ground then turns at about ``|mu_i . n|`` (n the ground normal) times the steering rate, and the
rest of the turn cambers the wheel, which moves its contact point up, down and sideways. Where
the steering axis lies near the ground (``|mu_i . n|`` small), Eq. (19) is ill-conditioned: a
small lateral component of v'_i asks for a large steering angle, which tilts the wheel and
lifts it. The optimiser has no row for it: on side slopes the optimum of vehicles whose
steering joint is carried by the shank (steered knee legs) folds the knees until the steering
axes are nearly parallel to the ground (the zoo's quad_steer on 12 deg: rear axes 80 deg
from the ground normal, rigid posture 12 deg; an abduction-flex-knee-steer MJCF on 15 deg:
every axis 82 deg, rigid 32 deg), and followed, a wheel lifted (kinematic engine, m_s 0.17 and
0.06 rad against the rigid posture's 0.30 and 0.26).

:func:`tilted_steering` names the steering joints of a posture whose axis is tilted from the
ground normal by more than :data:`STEER_TILT_MAX`, or by more than the rigid posture's own axis
on the same ground where that is already beyond it (a vehicle built with tilted steering axes
is judged against itself). The controller's guard keeps the rigid posture instead of such a
target (:class:`hylos.control.guard.GuardedTarget`). Platform frame in, world frame compared.
"""

from __future__ import annotations

import math

import numpy as np

from hylos.model.vehicle import STEERING, Vehicle

#: [rad] largest angle between a steering axis and the ground normal in a posture target: at
#: 60 deg the steering still turns the wheel's heading at cos 60 = 1/2 of its rate (the levelled
#: sub-optimal posture of the MJCF above on 15 deg: 47 deg); the crouched optima at 80-82 deg
#: turn it at 0.14-0.17 and camber the wheel six times as much as they steer it
STEER_TILT_MAX = math.radians(60.0)
#: [rad] rounding tolerance of the comparison with the rigid posture's tilt
STEER_TILT_TOLERANCE = 1e-9


def steering_slots(vehicle: Vehicle) -> tuple[np.ndarray, np.ndarray]:
    """(legs, slots) of the steering joints, one per steered leg (legs without one omitted)."""
    mask = vehicle.role_mask(STEERING)
    legs = np.nonzero(mask.any(axis=-1))[0]
    return legs, np.argmax(mask[legs], axis=-1)


def steering_tilts(
    joint_axis: np.ndarray, legs: np.ndarray, slots: np.ndarray, rotation, normal
) -> np.ndarray:
    """Angles [rad] in [0, pi/2] between each steering axis and the ground normal line.

    ``joint_axis`` (n, k, 3) of a chain (platform frame), ``legs``/``slots`` from
    :func:`steering_slots`, ``rotation`` (3, 3) platform to world, ``normal`` (3,) the
    ground's unit normal (world). The sign of the axis does not matter (a steering joint
    turns the wheel either way)."""
    mu = np.asarray(joint_axis, dtype=float)[legs, slots] @ np.asarray(rotation, dtype=float).T
    c = np.abs(mu @ np.asarray(normal, dtype=float)) / np.linalg.norm(mu, axis=-1)
    return np.arccos(np.clip(c, 0.0, 1.0))


def tilted_steering(
    vehicle: Vehicle,
    target_axis: np.ndarray,
    target_rotation,
    rigid_axis: np.ndarray,
    rigid_rotation,
    normal,
    max_tilt: float = STEER_TILT_MAX,
) -> list[tuple[str, float, float]]:
    """(steering joint name, target tilt, rigid tilt) [rad] of every steering joint whose axis
    in the target posture is tilted from the ground normal by more than
    ``max(max_tilt, rigid tilt)`` (+ :data:`STEER_TILT_TOLERANCE`), most tilted first; empty
    where the vehicle has no steering joint or every axis is within.

    ``target_axis``, ``rigid_axis`` (n, k, 3): the chains' joint axes (platform frame) of the
    target and of the rigid nominal configuration, each with its rotation on the same ground
    (``normal``, world)."""
    legs, slots = steering_slots(vehicle)
    if legs.size == 0:
        return []
    t = steering_tilts(target_axis, legs, slots, target_rotation, normal)
    r = steering_tilts(rigid_axis, legs, slots, rigid_rotation, normal)
    bad = t > np.maximum(max_tilt, r) + STEER_TILT_TOLERANCE
    out = [
        (vehicle.joint_names[leg][slot], float(a), float(b))
        for leg, slot, a, b, x in zip(legs, slots, t, r, bad, strict=True)
        if x
    ]
    return sorted(out, key=lambda item: -item[1])


def tilted_text(tilted: list[tuple[str, float, float]], max_tilt: float = STEER_TILT_MAX) -> str:
    """One phrase for a message: "steering axis of 'RL_steer' 80 deg from the ground normal
    (rigid 12 deg, limit 60 deg; and 1 more)"."""
    name, t, r = tilted[0]
    more = f"; and {len(tilted) - 1} more" if len(tilted) > 1 else ""
    return (
        f"steering axis of {name!r} {math.degrees(t):.0f} deg from the ground normal (rigid "
        f"{math.degrees(r):.0f} deg, limit {math.degrees(max_tilt):.0f} deg{more}): Eq. 19 "
        "cannot steer it"
    )
