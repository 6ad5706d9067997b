"""Posture rates slowed to what a limited steering range can follow: an extension of Section
4.3 (Eq. 24) for steering joints of a limited range (the paper's Hylos steers freely).

Eq. (19) asks each wheel to roll along the velocity ``v'_i`` of its contact point. While the
platform levels (roll rate omega_x) every contact moves sideways in the platform frame at about
``omega_x z_i`` (0.18 m/s on the zoo's quad_steer levelling from 12 deg at K_p = 2/s), and the
legs' own pitch rates (one side extends, the other shortens) roll the contacts fore and aft in
opposite senses. At low speed the wheel lines are then nearly lateral, beyond a steering range
of +-1 rad, and their nearest roots are mirrored left/right: clipped, the wheels were dragged
sideways at opposite angles (MuJoCo, whose speed ramps up from 0: commands -1, +1, -1, +1 for
0.4 s, the yaw 0.094 rad off for good; the kinematic engine, at full speed from t = 0, had its
lines within reach and steered all wheels alike).

Here the posture part of the command (``pdot`` of Eq. 24 and the controller's lateral track
rates) is scaled by one factor s in [0, 1] per run, the largest for which every steered wheel's
line (``v'_i = v'_i,0 + s (v'_i,1 - v'_i,0)``, linear in s at the current configuration;
subscripts: posture part off / on) can be followed, at some angle within :data:`RANGE_MARGIN`
of the range and within :data:`LEVELLING_TURN_RATE` times the period of the current angle, with
a side slip at most :data:`SLIP_TOL` above the trajectory's own (:func:`range_slip`). At rest
no levelling is possible without side slip, so (almost) none is asked, and a wheel whose
contact moves slower than :data:`REST_SPEED` keeps its angle; the posture converges once the
vehicle moves, the faster the faster it goes. The trajectory (v_t) is never slowed, nor the
load balancing (their own side slip, e.g. a yaw rate beyond the range, is clipped as before).
Where the wheel lines are within range (the usual case) the command is unchanged.

The turn rate is slow on purpose: steering moves the contact of a wheel whose contact is off
its steering axis (an offset or trailing wheel, an axis tilted along the shank), which can take
margin before the levelling gives it back, and a fast swing of such a wheel under load lifts it.
For those legs (the axis at least :data:`STEER_LEVER_MIN` from the contact) the posture part
is also slowed where a line is within range but beyond one period's turn of the current angle,
and the command turns them no faster than the turn rate (:func:`turn_limited`; also for the
trajectory's own turns, which then lag: the cost of never swinging such a wheel): under
the on-line optimal target a trailing-caster MJCF's rear wheel swung from -0.83 to +0.86 rad in
0.2 s and lifted (kinematic m_s 0.023, rigid 0.223). A wheel whose contact
moves slower than :data:`REST_SPEED` keeps its last commanded angle on every tick (MuJoCo's
speed ramp: a near-rigid target at rest asked +1.1 rad of the abduction-flex-knee-steer MJCF's
wheels on the first tick, and two lifted). Steering axes through the contact (rover6's) are
left as they were. The margin the steering itself costs is judged by
:mod:`hylos.control.steering_margin`.
"""

from __future__ import annotations

from dataclasses import replace

import numpy as np

from hylos.control.inverse_velocity import InverseVelocity, contact_point_columns
from hylos.control.steering_angles import reachable_line

#: [rad] the wheel lines are asked to stay this far inside the steering range.
RANGE_MARGIN = 0.05
#: [rad/s] the steering is turned at most this fast for the posture part (the lines are asked
#: to stay within reach of the current angle within one control period).
LEVELLING_TURN_RATE = 1.0
#: [m] a steering joint whose axis passes closer than this to its wheel's contact point hardly
#: moves the contact when it turns, and is not held to the turn rate (rover6's vertical axes
#: through the wheel centres: 0 at the nominal posture, a few mm tilted; quad_steer 35 mm)
STEER_LEVER_MIN = 0.01
#: [rad] the turn limit's stop beyond one period's turn (the posture part is slowed to within
#: the turn up to the slip tolerance, SLIP_TOL / speed: 0.01 rad at 0.1 m/s)
TURN_SLACK = 0.02
#: [m/s] side slip |sigma . v'| accepted at the best angle within the range.
SLIP_TOL = 1e-3
#: [m/s] below this contact speed a slowed wheel keeps its steering angle.
REST_SPEED = 5e-3
#: samples of the steering range in :func:`range_slip`; bisection steps on s.
_SAMPLES, _STEPS = 65, 24


def contact_velocity(vehicle, inv: InverseVelocity, posture: np.ndarray) -> np.ndarray:
    """v'_i of Eq. (19), (..., n, 3): ``v + omega x r_i + sum_posture qdot_ij c_ij``."""
    cols = contact_point_columns(inv.contact, vehicle.chain(inv.q))
    v, w = inv.v_p[..., None, :3], inv.v_p[..., None, 3:]
    moved = np.einsum("...nk,...nkj->...nj", np.where(posture, inv.qdot, 0.0), cols)
    return v + np.cross(w, inv.contact.r) + moved


def range_slip(sigma, mu, v_prime, current, lower, upper) -> np.ndarray:
    """The least side slip ``|sigma(g) . v'|`` over steering angles g in [lower, upper],
    (..., n) [m/s]; 0 where Eq. (19) has a root in the range.

    ``sigma(d) . v' = A cos d + B sin d + C`` with d = g - current (the Rodrigues rotation of
    :func:`~hylos.control.steering_angles.generic_steering_angle`), sampled on the range; a
    sign change between samples is a root.
    sigma, mu, v_prime : (..., n, 3); current, lower, upper : (..., n) [rad].
    """
    ms = np.sum(mu * sigma, axis=-1, keepdims=True)
    A = np.sum((sigma - mu * ms) * v_prime, axis=-1)
    B = np.sum(np.cross(mu, sigma) * v_prime, axis=-1)
    C = ms[..., 0] * np.sum(mu * v_prime, axis=-1)
    u = np.linspace(0.0, 1.0, _SAMPLES)
    lo, hi = np.asarray(lower, float), np.asarray(upper, float)
    wide = ~(hi - lo < np.pi)  # a range of pi or more holds a root (also unlimited joints)
    lo, hi = np.where(wide, 0.0, lo), np.where(wide, 0.0, hi)
    d = (lo - current)[..., None] + (hi - lo)[..., None] * u
    f = A[..., None] * np.cos(d) + B[..., None] * np.sin(d) + C[..., None]
    root = wide | np.any(np.signbit(f[..., 1:]) != np.signbit(f[..., :-1]), axis=-1)
    return np.where(root, 0.0, np.min(np.abs(f), axis=-1))


def posture_scale(slip_of, batch: tuple) -> np.ndarray:
    """The largest s in [0, 1] (per batch element, ``batch`` its shape) for which no steered
    leg slips more than :data:`SLIP_TOL` beyond what the trajectory alone leaves
    (``slip_of(s) <= slip_of(0) + SLIP_TOL``), by bisection; 1 where s = 1 does."""
    limit = slip_of(np.zeros(batch)) + SLIP_TOL
    ok1 = np.all(slip_of(np.ones(batch)) <= limit, axis=-1)
    lo, hi = np.zeros(batch), np.ones(batch)
    for _ in range(_STEPS):
        mid = 0.5 * (lo + hi)
        ok = np.all(slip_of(mid) <= limit, axis=-1)
        lo, hi = np.where(ok, mid, lo), np.where(ok, hi, mid)
    return np.where(ok1, 1.0, lo)


def range_limited_posture(ctl, q, chain, inv: InverseVelocity, solve):
    """(inverse velocity, s (...)) of controller ``ctl``
    (:class:`~hylos.control.controller.PostureController`): ``inv`` as it is where every
    steered wheel's Eq. (19) root is within its range, else solved again with the posture part
    scaled by s (module docstring). ``solve(s, passes)`` is the inverse velocity with the
    posture part times s (``passes`` of the steering fixed point; 1 holds the steering of q)."""
    v, legs, slot, has = ctl.vehicle, ctl._legs, ctl._slot, ctl._has
    batch = q.shape[:-2]
    mu = chain.joint_axis[..., legs, slot, :]
    sigma = chain.wheel_axis
    orthogonal = np.abs(np.sum(mu * sigma, axis=-1)) < 1e-6
    posture = ctl._posture
    current = q[..., legs, slot]
    margin = np.minimum(RANGE_MARGIN, 0.25 * (ctl._hi_s - ctl._lo_s))
    turn = np.minimum(v.qdot_max[legs, slot], LEVELLING_TURN_RATE) * ctl.period
    lo = np.maximum(ctl._lo_s + margin, np.minimum(current, ctl._hi_s) - turn)
    hi = np.minimum(ctl._hi_s - margin, np.maximum(current, ctl._lo_s) + turn)
    _, beyond = reachable_line(inv.steering, ctl._lo_s, ctl._hi_s, orthogonal)
    _, beyond_turn = reachable_line(inv.steering, lo - margin, hi + margin, orthogonal)
    # a wheel that barely moves is not turned for it (at rest the line is meaningless)
    slow = np.linalg.norm(contact_velocity(v, inv, posture), axis=-1) < REST_SPEED
    # (...): runs with a line out of range, or out of this period's turn, on a moving wheel
    # legs whose steering moves the contact (a tilted or offset axis): only they are held to
    # the turn rate (a steering axis through the contact turns the wheel without moving it)
    anchor = chain.joint_anchor[..., legs, slot, :]
    lever = np.linalg.norm(np.cross(mu, inv.contact.r - anchor), axis=-1)
    turned = has & ~slow & (lever > STEER_LEVER_MIN)
    need = np.any(has & (beyond > 0.0) | turned & (beyond_turn > 0.0), axis=-1)
    if not np.any(need):
        return _kept_still(ctl, inv, has & slow, current), np.ones(batch)
    v0 = contact_velocity(v, solve(np.zeros(batch), 1), posture)
    dv = contact_velocity(v, solve(np.ones(batch), 1), posture) - v0

    def slip_of(s):
        slip = range_slip(sigma, mu, v0 + s[..., None, None] * dv, current, lo, hi)
        return np.where(has, slip, 0.0)

    s = np.where(need, posture_scale(slip_of, batch), 1.0)
    if np.any(s < 1.0):
        inv = solve(s, ctl.iterations)
        slow = np.linalg.norm(contact_velocity(v, inv, posture), axis=-1) < REST_SPEED
    return _kept_still(ctl, inv, has & slow, current), s


def turn_limited(ctl, q, chain, contact, steering):
    """The steering command ``(angles, limited)`` (..., n) with every leg whose steering moves
    its contact (axis at least :data:`STEER_LEVER_MIN` from it) turned at most the turn rate
    times the period (+ :data:`TURN_SLACK`) from its current angle (module docstring)."""
    legs, slot, has = ctl._legs, ctl._slot, ctl._has
    mu = chain.joint_axis[..., legs, slot, :]
    anchor = chain.joint_anchor[..., legs, slot, :]
    lever = np.linalg.norm(np.cross(mu, contact.r - anchor), axis=-1)
    current = q[..., legs, slot]
    turn = np.minimum(ctl.vehicle.qdot_max[legs, slot], LEVELLING_TURN_RATE) * ctl.period
    held = has & (lever > STEER_LEVER_MIN)
    turn = turn + TURN_SLACK  # the posture part was slowed to within turn; this is a stop
    angles = np.where(held, np.clip(steering[0], current - turn, current + turn), steering[0])
    return angles, steering[1] | (held & (angles != steering[0]))


def _kept_still(ctl, inv: InverseVelocity, still: np.ndarray, current: np.ndarray):
    """``inv`` with the steering of the wheels ``still`` (..., n) kept: at their last command
    (a servo that settles off it is not walked away by commanding where it settled), or at
    the current angle on the first tick."""
    if not np.any(still):
        return inv
    last = ctl._last_steering
    keep = current if last is None or np.shape(last) != np.shape(current) else last
    return replace(inv, steering=np.where(still, keep, inv.steering))
