"""Posture rates slowed while the steering they ask for would cost stability margin: a one-period
look-ahead of the never-worse guard (issue 11) for legs whose steering moves the contact.

Eq. (19) steers each wheel along the velocity v'_i of its contact point, and posture control
adds the legs' own motion to v'_i: while the platform levels on a side slope the contacts move
sideways and the wheels steer far from the straight-ahead angle of the rigid posture. Where the
steering axis is tilted or offset from the wheel (a caster, a fork carried by the shank) the
steering itself moves the contact points: cambered about a tilted axis, or swung about an
offset one, every wheel's contact moves the same way across the slope. On a 15 deg side slope
an abduction-flex-knee-steer MJCF (steering axis along the shank, 29 deg from the platform
normal) loses 0.024 rad of m_s (Eq. 10) with its legs rigid and every wheel steered -0.42 rad
(0.260 -> 0.236); the zoo's quad_steer (offset wheel) 0.033 rad at +-1 rad. The levelling
gives it back later, but the stability margin dipped below the rigid posture's on the way
(0.241 and 0.296 against 0.260 and 0.304 on the kinematic engine).

Each tick, the command's effect one period ahead is judged on the guard's ground plane
(:class:`hylos.control.guard.GuardedTarget`: the least-squares plane of the estimated contact
points, its rigid posture's m_s ``m_r``): the configuration with the commanded steering and the
posture joints where they are (the steering turns faster than the legs move), and where they
will be after one period, ``q + T qdot``, at the attitude Eq. (24) asks; each lowered onto the
plane until its mean wheel gap is 0. A steering servo that settles off its command (MuJoCo's,
under the tyre's load) is expected as far off the next command as it is off the last one.
Where the smaller of the two m_s is below ``min(m_r - d - STEER_MARGIN_TOLERANCE, m_now)``
(``m_now`` the measured configuration's, so that a run already below is not made worse either;
``d`` the run's first-tick offset of ``m_now`` below ``m_r``, the engine's own sag of the
rigid legs, at most :data:`MAX_OFFSET`), the posture part of the command is scaled by the
largest factor s in [0, s_0] that is not (bisection; s_0 the factor the steering range left,
:mod:`hylos.control.steering_range`); at s = 0 only the trajectory steers, as in the rigid
posture. A command whose configuration one period ahead leaves the wheels farther from one
plane than :data:`LIFT_TOLERANCE` (or than they are, where the engine's legs sag) would lift a
wheel and is slowed the same way. The trajectory is never slowed. Counted in the controller's
``margin_ticks``.
"""

from __future__ import annotations

import numpy as np

from hylos.errors import HylosError
from hylos.geometry.rotations import platform_to_world
from hylos.posture.vector import PITCH, ROLL

#: [rad] the steering may take this much m_s below the rigid posture's within one period.
STEER_MARGIN_TOLERANCE = 2e-3
#: [rad] largest offset of the measured from the placed rigid m_s taken as the engine's own
#: (MuJoCo's servos sag under the load: quad_steer 0.0033, the MJCF above 0.0044 rad)
MAX_OFFSET = 0.01
#: [m] the wheels one period ahead may be this far from one plane (the kinematic engine rests
#: on three wheels beyond 1 mm)
LIFT_TOLERANCE = 5e-4
#: bisection steps on the posture factor s (resolution 2**-8 of s_0).
_STEPS = 8


def steering_moves_contact(vehicle) -> bool:
    """True where a steering joint's axis passes farther than
    :data:`~hylos.control.steering_range.STEER_LEVER_MIN` from its wheel's contact point on
    flat ground at the nominal posture (a tilted or offset steering axis: the class this
    module is for; rover6's axes pass through the contacts)."""
    from hylos.control.inverse_velocity import platform_contacts
    from hylos.control.steering_range import STEER_LEVER_MIN
    from hylos.model.vehicle import STEERING

    mask = vehicle.role_mask(STEERING)
    legs = np.nonzero(mask.any(axis=-1))[0]
    if legs.size == 0:
        return False
    slot = np.argmax(mask[legs], axis=-1)
    chain = vehicle.chain(vehicle.q_nominal)
    up = np.broadcast_to([0.0, 0.0, 1.0], chain.wheel_center.shape)
    r = platform_contacts(chain, vehicle.wheel_radius, up).r[legs]
    mu, anchor = chain.joint_axis[legs, slot], chain.joint_anchor[legs, slot]
    return bool(np.any(np.linalg.norm(np.cross(mu, r - anchor), axis=-1) > STEER_LEVER_MIN))


def _lowest_points(guard, q: np.ndarray, R: np.ndarray, normal: np.ndarray) -> np.ndarray:
    """(n, 3) each wheel's point lowest along ``normal`` (world, platform at the origin)."""
    chain = guard._chain(q)
    center, sigma = chain.wheel_center @ R.T, chain.wheel_axis @ R.T
    u = normal - (sigma @ normal)[:, None] * sigma  # toward the lowest point of each disk
    u = u / np.maximum(np.linalg.norm(u, axis=-1, keepdims=True), 1e-12)
    return center - np.asarray(guard.vehicle.wheel_radius, dtype=float)[:, None] * u


def off_plane(points: np.ndarray) -> float:
    """[m] the largest distance of the points (n, 3) from their least-squares plane (0 for
    three wheels): how far the legs are from letting every wheel touch one plane."""
    centred = points - points.mean(axis=0)
    return float(np.max(np.abs(centred @ np.linalg.svd(centred)[2][-1])))


def _margin(guard, q: np.ndarray, pitch: float, roll: float, ref) -> float:
    """m_s [rad] of configuration q (n, k) at the attitude (pitch, roll) on the guard's plane
    (``ref`` = (plane, normal, m_r)), lowered along the normal until its mean wheel gap is 0
    (least squares: a measured configuration rarely fits a plane to the placement's 1e-7 m;
    one that does is where the placement puts it); -inf where the criteria fail."""
    plane, normal = ref[0], np.asarray(ref[1], dtype=float)
    R = platform_to_world(0.0, pitch, roll)
    gap = _lowest_points(guard, q, R, normal) @ normal  # above the plane through the origin
    crit = guard._criteria_of([(q, -float(np.mean(gap)) * normal, R)], plane)[0]
    return -np.inf if isinstance(crit, HylosError) else crit[0]


def predicted_margin(ctl, guard, q, qdot, steering, attitude, pdot, ref) -> float:
    """The smaller m_s of one run's configuration with ``steering`` (n,) [rad] commanded: the
    posture joints at ``q`` (n, k) at the measured ``attitude`` (pitch, roll), and after one
    control period at the rates ``qdot`` and the attitude rates of ``pdot`` (Eq. 24)."""
    legs, slot, has = ctl._legs, ctl._slot, ctl._has
    q_now = np.array(q, dtype=float)
    q_now[legs[has], slot[has]] = steering[has]
    q_end = np.where(ctl._posture, q_now + ctl.period * qdot, q_now)
    q_end = np.clip(q_end, ctl.vehicle.q_lower, ctl.vehicle.q_upper)
    pitch, roll = attitude
    T = ctl.period
    # a wheel lifted: the legs one period ahead farther from one plane than the tolerance
    # (or than they are now, on an engine whose legs sag) cannot all touch the ground
    normal = np.asarray(ref[1], dtype=float)
    R = platform_to_world(0.0, pitch, roll)
    now = off_plane(_lowest_points(guard, q, R, normal))
    for q_x in (q_now, q_end):
        if off_plane(_lowest_points(guard, q_x, R, normal)) > max(now, LIFT_TOLERANCE):
            return -np.inf
    return min(
        _margin(guard, q_now, pitch, roll, ref),
        _margin(guard, q_end, pitch + T * pdot[PITCH], roll + T * pdot[ROLL], ref),
    )


def margin_limited_posture(ctl, q, inv, steering, command_of, s0, pitch, roll, pdot):
    """(inverse velocity, steering (angles, limited), s (...)) of controller ``ctl`` whose
    target is a :class:`~hylos.control.guard.GuardedTarget` (module docstring): ``inv`` and
    ``steering`` as they are where the look-ahead passes, else ``command_of(s)``, the tick's
    command with the posture part times s; ``s0`` (...) the factor already applied (1: none),
    ``pitch``, ``roll`` (...) the measured attitude, ``pdot`` (..., m) Eq. (24)'s rates
    before any factor."""
    guard = ctl.target
    batch, shape, n = q.shape[:-2], q.shape[-2:], ctl.vehicle.n_legs
    flat_q = q.reshape((-1,) + shape)
    s0 = np.broadcast_to(np.asarray(s0, dtype=float), batch).reshape(-1)
    pitch = np.broadcast_to(np.asarray(pitch, dtype=float), batch).reshape(-1)
    roll = np.broadcast_to(np.asarray(roll, dtype=float), batch).reshape(-1)
    pdot = np.asarray(pdot, dtype=float).reshape(-1, pdot.shape[-1])
    s = s0.copy()
    refs = getattr(guard, "reference", {})
    # a steering servo under load settles off its command: the angles reached are expected
    # that far from the next command too (measured minus last command; 0 on the first tick)
    last = ctl._last_steering
    current = q[..., ctl._legs, ctl._slot]
    off = (
        np.zeros(current.shape)
        if last is None or np.shape(last) != current.shape
        else current - last
    )
    off = np.where(ctl._has, off, 0.0).reshape(-1, n)

    def ok(b, s_b, inv_s, steer_s, ref, floor) -> bool:
        qdot = inv_s.qdot.reshape((-1,) + shape)[b]
        angles = np.reshape(steer_s[0], (-1, n))[b] + off[b]
        att = (pitch[b], roll[b])
        m = predicted_margin(ctl, guard, flat_q[b], qdot, angles, att, s_b * pdot[b], ref)
        return m >= floor

    for b in range(flat_q.shape[0]):
        if b not in refs or s0[b] <= 0.0:
            continue  # no rigid reference on this ground this tick
        ref = refs[b]
        m_now = _margin(guard, flat_q[b], pitch[b], roll[b], ref)
        if b not in ctl._margin_offset:  # the first tick: the legs as the engine holds them
            ctl._margin_offset[b] = min(max(ref[2] - m_now, 0.0), MAX_OFFSET)
        floor = min(ref[2] - ctl._margin_offset[b] - STEER_MARGIN_TOLERANCE, m_now)
        if ok(b, s0[b], inv, steering, ref, floor):
            continue
        lo, hi = 0.0, s0[b]
        for _ in range(_STEPS):
            trial = s.copy()
            trial[b] = 0.5 * (lo + hi)
            if ok(b, trial[b], *command_of(trial.reshape(batch)), ref, floor):
                lo = trial[b]
            else:
                hi = trial[b]
        s[b] = lo
    if np.any(s < s0):
        inv, steering = command_of(s.reshape(batch))
    return inv, steering, s.reshape(batch)
