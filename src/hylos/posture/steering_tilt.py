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

The optimiser has the same rule as rows of g(p) >= 0 (:func:`tilt_rows`, set on a
:class:`~hylos.posture.optimal_problem.PostureProblem` by :func:`steering_rows_of`): each
steering axis within :func:`tilt_limits` (the guard's limit, one definition for both) less
:data:`STEER_TILT_SLACK`, so that ``hylos optimize`` and the on-line optimal target return a
posture the guard accepts. Only on vehicles whose steering moves the wheel's contact
(:func:`hylos.control.steering_margin.steering_moves_contact`: steered knee legs, casters);
elsewhere (Hylos, rover6, legs without steering) the problem and its answers are unchanged.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hylos.model.vehicle import STEERING, Vehicle

#: [rad] largest angle between a steering axis and the ground normal in a posture target: at
#: 60 deg the steering still turns the wheel's heading at cos 60 = 1/2 of its rate (the levelled
#: sub-optimal posture of the MJCF above on 15 deg: 47 deg); the crouched optima at 80-82 deg
#: turn it at 0.14-0.17 and camber the wheel six times as much as they steer it
STEER_TILT_MAX = math.radians(60.0)
#: [rad] rounding tolerance of the comparison with the rigid posture's tilt
STEER_TILT_TOLERANCE = 1e-9
#: [rad] the optimiser's rows keep each steering axis this much inside the guard's limit. The
#: guard judges what the controller asks, which is not the optimum itself: the on-line target
#: moves toward it at a limited rate (the postures on the way, realised by the guard, laid an
#: axis of the unseen aks4 up to 68 deg down with the rows at 59 deg), the optimum moves tick
#: to tick on MuJoCo's contact estimates (held posture 0.04-0.09 off it: 61-64 deg), and the
#: guard raises a target at the edge of the legs' reach (shank_steer4 +6.5 mm: 62 deg). With
#: 1 deg the guard refused 0-39 of 80-101 ticks on quad_steer, shank_steer4 and aks4 (both
#: engines, 8-10 s), with 5 deg none for the steering (README, *Posture control*)
STEER_TILT_SLACK = math.radians(5.0)
#: floor of the rows' scale sin(2 L) (a limit L near 90 deg: a rigid posture built that way)
_ROW_SCALE_FLOOR = 0.1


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
    c = np.abs(axis_cosines(joint_axis, legs, slots, rotation, normal))
    return np.arccos(np.clip(c, 0.0, 1.0))


def axis_cosines(joint_axis: np.ndarray, legs, slots, rotation, normal) -> np.ndarray:
    """mu_i . n / |mu_i| (..., s) of each steering axis (world) with the ground normal, for
    chains' joint axes ``joint_axis`` (..., n, k, 3) (platform frame) at rotations ``rotation``
    (..., 3, 3) platform to world, ``normal`` (3,) the ground's unit normal (world)."""
    mu = np.asarray(joint_axis, dtype=float)[..., legs, slots, :]
    R = np.asarray(rotation, dtype=float)
    world = np.einsum("...ij,...sj->...si", R, mu)
    return (world @ np.asarray(normal, dtype=float)) / np.linalg.norm(mu, axis=-1)


def tilt_limits(rigid_tilts: np.ndarray, max_tilt: float = STEER_TILT_MAX) -> np.ndarray:
    """[rad] The largest tilt from the ground normal a target may give each steering axis:
    ``max(max_tilt, its tilt in the rigid posture on the same ground)`` (``rigid_tilts``,
    :func:`steering_tilts`). The guard's rule (:func:`tilted_steering`) and the optimiser's
    rows (:func:`tilt_rows`) both use it."""
    return np.maximum(max_tilt, np.asarray(rigid_tilts, dtype=float))


def tilt_rows(cosines: np.ndarray, limits: np.ndarray) -> np.ndarray:
    """Rows of g >= 0 (..., s) where each steering axis is within its limit L (``limits``,
    e.g. :func:`tilt_limits` less :data:`STEER_TILT_SLACK`): ``(c^2 - cos^2 L) / sin 2L`` of
    the axis cosines c (:func:`axis_cosines`), smooth everywhere (the sign of the axis does
    not matter) and L - tilt [rad] to first order near the limit
    (d c^2 / d tilt = -sin 2 tilt)."""
    L = np.asarray(limits, dtype=float)
    scale = np.maximum(np.sin(2.0 * L), _ROW_SCALE_FLOOR)
    return (np.asarray(cosines, dtype=float) ** 2 - np.cos(L) ** 2) / scale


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
    bad = t > tilt_limits(r, max_tilt) + STEER_TILT_TOLERANCE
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


@dataclass(frozen=True)
class SteeringRows:
    """The optimiser's steering-tilt rows of one problem (:func:`steering_rows_of`)."""

    legs: np.ndarray  #: legs of the steering joints (s,)
    slots: np.ndarray  #: their slots in the legs' chains (s,)
    normal: np.ndarray  #: the ground's unit normal (world) the tilts are taken from (3,)
    limits: np.ndarray  #: [rad] each row's limit: tilt_limits less STEER_TILT_SLACK (s,)
    names: tuple[str, ...]  #: the rows' names (PostureProblem.constraint_names)

    def rows(self, joint_axis: np.ndarray, rotation: np.ndarray) -> np.ndarray:
        """g rows (..., s) of chains' joint axes (..., n, k, 3) at rotations (..., 3, 3)."""
        c = axis_cosines(joint_axis, self.legs, self.slots, rotation, self.normal)
        return tilt_rows(c, self.limits)

    def rows_of(self, vehicle: Vehicle, q: np.ndarray, P: np.ndarray, yaw: float) -> np.ndarray:
        """g rows (B, s) of configurations q (B, n, k) at posture vectors P (B, m) (Eq. 15:
        their roll and pitch) and ``yaw``; the same bits from the NumPy path's q and the
        compiled tree path's (the rotation from P in both)."""
        from hylos.geometry.rotations import platform_to_world
        from hylos.posture.fast_chain import posture_chain
        from hylos.posture.vector import PITCH, ROLL

        q = np.where(np.isfinite(q), q, vehicle.q_nominal)  # not admissible anyway
        P = np.asarray(P, dtype=float)
        R = platform_to_world(np.full(P.shape[:-1], float(yaw)), P[..., PITCH], P[..., ROLL])
        return self.rows(posture_chain(vehicle)(q).joint_axis, R)

    def append_to(self, evaluator, problem) -> None:
        """Make the tree evaluator of ``problem`` (:class:`hylos.posture.tree_problem.
        TreeEvaluator`, whose compiled kernel has no steering rows) append them to g of every
        batch it solves (its values and gradients), as ``PostureProblem.terms`` does: -1 where
        the kernel marked a posture not admissible."""
        from hylos.posture.tree_problem import BAD_PHI_EXT

        run = evaluator._run

        def _run(P, warm_from_first, q0=None, update_warm=True):
            q, pos, ok, phi, phi_ext, g, within = run(P, warm_from_first, q0, update_warm)
            rows = problem.steering_tilt_rows(q, np.asarray(P, dtype=float).reshape(len(q), -1))
            rows[phi_ext == BAD_PHI_EXT] = -1.0
            return q, pos, ok, phi, phi_ext, np.concatenate([g, rows], axis=-1), within

        evaluator._run = _run


def steering_rows_of(
    vehicle: Vehicle, terrain, xy, yaw: float, contact_model: str = "exact",
    max_tilt: float = STEER_TILT_MAX,
) -> SteeringRows | None:  # fmt: skip
    """The steering-tilt rows of a posture problem on ``terrain`` at ``xy``, ``yaw`` (the rigid
    nominal posture placed there gives each axis its rigid tilt, :func:`tilt_limits`), or None
    where the vehicle's steering does not move its contacts (module docstring). Where the rigid
    posture cannot be placed there, the limit is ``max_tilt`` alone."""
    from hylos.control.steering_margin import steering_moves_contact
    from hylos.errors import HylosError
    from hylos.posture.placement import place_on_terrain

    if not _moves_contact(vehicle, steering_moves_contact):
        return None
    legs, slots = steering_slots(vehicle)
    normal = np.asarray(terrain.normal(np.asarray(xy, dtype=float)), dtype=float).reshape(3)
    normal = normal / np.linalg.norm(normal)
    axis = _nominal_axes(vehicle)
    try:
        pose = place_on_terrain(vehicle, vehicle.q_nominal, terrain, xy, yaw, contact_model)
        rigid = steering_tilts(axis, legs, slots, pose.rotation, normal)
    except HylosError:
        rigid = np.zeros(legs.shape)
    limits = tilt_limits(rigid, max_tilt) - STEER_TILT_SLACK
    names = tuple(
        f"{vehicle.joint_names[leg][slot]} axis <= {math.degrees(lim):.1f} deg from the normal"
        for leg, slot, lim in zip(legs, slots, limits, strict=True)
    )
    return SteeringRows(legs, slots, normal, limits, names)


def _moves_contact(vehicle: Vehicle, test) -> bool:
    """``test(vehicle)`` (steering_moves_contact), computed once per vehicle and nominal joints."""
    hit = vehicle.__dict__.get("_steering_moves_contact")
    if hit is None or hit[0] is not vehicle.q_nominal:
        hit = (vehicle.q_nominal, bool(test(vehicle)))
        vehicle.__dict__["_steering_moves_contact"] = hit
    return hit[1]


def _nominal_axes(vehicle: Vehicle) -> np.ndarray:
    """The nominal configuration's joint axes (n, k, 3), once per vehicle and nominal joints."""
    hit = vehicle.__dict__.get("_nominal_joint_axes")
    if hit is None or hit[0] is not vehicle.q_nominal:
        hit = (vehicle.q_nominal, vehicle.chain(vehicle.q_nominal).joint_axis)
        vehicle.__dict__["_nominal_joint_axes"] = hit
    return hit[1]
