"""Actuator limits of a posture command: one speed scale for the whole command, joints stopped at
their position limits while the wheels keep rolling (Section 4.3's controller, our extension)."""

from __future__ import annotations

import numpy as np

from hylos.control.inverse_velocity import InverseVelocity
from hylos.control.leg_inverse import rolling_priority_inverse
from hylos.control.tick_io import ControlCommand
from hylos.errors import SensorError
from hylos.model.vehicle import Vehicle


def speed_scale(qdot: np.ndarray, inv_qmax: np.ndarray) -> np.ndarray:
    """Largest factor <= 1 that brings every joint rate within its speed limit, (...).

    ``min(1, min_j qdot_max_j / |qdot_j|) = 1 / max(1, max_j |qdot_j| / qdot_max_j)``.
    """
    m = np.max(np.abs(qdot) * inv_qmax, axis=(-1, -2))
    return 1.0 / np.maximum(m, 1.0)


def stop_at_joint_limits(
    vehicle: Vehicle,
    posture: np.ndarray,
    wheel: np.ndarray,
    q: np.ndarray,
    qdot: np.ndarray,
    inv: InverseVelocity,
    scale: np.ndarray,
    dt: float,
) -> tuple[np.ndarray, np.ndarray]:
    """Stop posture joints at their limits while the wheels keep rolling on the ground.

    A joint that would pass a limit within one period gets the rate that just reaches it;
    the other active joints of its leg are re-solved from the t and n rows of Eq. (18)
    (rolling and contact kept; that leg's wheelbase row is dropped). A leg with all its
    posture joints stopped cannot keep its contact by itself: the platform's (v_z, w_x,
    w_y) are then changed as little as possible (lengths weighted by 0.3 m) so that its
    contact row holds, and the legs are solved again. At most n_legs passes.
    """
    v = vehicle
    hi = (v.q_upper - q) / dt
    lo = (v.q_lower - q) / dt
    fixed = np.zeros(qdot.shape, dtype=bool)
    if not np.any(posture & ((qdot > hi + 1e-12) | (qdot < lo - 1e-12))):
        return qdot, fixed  # nothing reaches a limit within the period (usual case)
    active = posture | wheel
    fixed_rate = np.zeros(qdot.shape)
    v_p = inv.v_p * scale[..., None]
    xdot = inv.xdot * scale[..., None]
    s_n = inv.normal_rate * scale[..., None]  # load-balancing normal rates (n row rhs)
    twist_q = inv.N * s_n[..., None]
    J2 = inv.J_star[..., :2, :]  # t and n rows of J_i (active columns)
    L2 = inv.L_star[..., :2, :]
    arg_of = lambda vp: np.concatenate(  # noqa: E731
        [np.broadcast_to(vp[..., None, :], xdot.shape + (6,)), xdot[..., None]], axis=-1
    )
    length = 0.3
    for _ in range(v.n_legs + 1):
        over = posture & ~fixed & ((qdot > hi + 1e-12) | (qdot < lo - 1e-12))
        if not np.any(over):
            break
        fixed = fixed | over
        fixed_rate = np.where(over, np.clip(qdot, lo, hi), fixed_rate)
        locked_leg = np.all(fixed | ~posture, axis=-1)  # (..., n)
        if np.any(locked_leg):
            # platform correction: L_i[n] v_p = J_i[n] qdot_fixed for the locked legs
            cols = [2, 3, 4]
            A = L2[..., 1, :6][..., cols] * np.array([1.0, 1 / length, 1 / length])
            r = np.einsum("...nk,...nk->...n", J2[..., 1, :], fixed_rate) - s_n
            r = r - np.einsum("...nj,...j->...n", L2[..., 1, :6], v_p)
            A = np.where(locked_leg[..., None], A, 0.0)
            r = np.where(locked_leg, r, 0.0)
            u = np.einsum("...in,...n->...i", np.linalg.pinv(A), r)
            v_p = v_p.copy()
            v_p[..., cols] += u * np.array([1.0, 1 / length, 1 / length])
            qdot = np.einsum("...nkj,...nj->...nk", inv.M, arg_of(v_p)) + twist_q
        # leg re-solve on the free active joints (t and n rows)
        free = active & ~fixed
        rhs = np.einsum("...nij,...nj->...ni", L2, arg_of(v_p))
        rhs[..., 1] += s_n
        rhs = rhs - np.einsum("...nik,...nk->...ni", J2, np.where(fixed, fixed_rate, 0.0))
        Jf = np.where(free[..., None, :], J2, 0.0)
        no = np.zeros(Jf.shape[:-2], dtype=bool)  # plain (not damped) inverse
        G = rolling_priority_inverse(Jf, posture & free, wheel & free, no, no * 0.0)
        sol = np.einsum("...nki,...ni->...nk", G, rhs)  # the wheel keeps the rolling (t row)
        touched = np.any(fixed, axis=-1, keepdims=True)
        resolved = np.where(fixed, fixed_rate, np.where(free, sol, 0.0))
        qdot = np.where(touched, resolved, np.where(fixed, fixed_rate, qdot))
    return qdot, fixed


def steering_command(ctl, q: np.ndarray, inv: InverseVelocity) -> tuple[np.ndarray, np.ndarray]:
    """(steering angles (..., n), limited (..., n)) of controller ``ctl``: Eq. (23)'s angles
    clipped to the range and to the steering speed times the period; the current angle on legs
    without one."""
    v, legs, slot, has = ctl.vehicle, ctl._legs, ctl._slot, ctl._has
    current = q[..., legs, slot]
    want = inv.steering
    rate = v.qdot_max[legs, slot] * ctl.period
    cmd = np.clip(want, ctl._lo_s, ctl._hi_s)
    cmd = np.clip(cmd, current - rate, current + rate)
    limited = has & (np.abs(cmd - want) > 1e-12)
    return np.where(has, cmd, current), limited


def limited_command(
    ctl,
    time: float,
    q: np.ndarray,
    inv: InverseVelocity,
    p: np.ndarray,
    p_star: np.ndarray,
    pdot: np.ndarray,
    v_t: np.ndarray,
    normals: np.ndarray,
    bad: np.ndarray,
    imbalance: np.ndarray | None = None,
    steering: tuple[np.ndarray, np.ndarray] | None = None,
) -> ControlCommand:
    """The :class:`~hylos.control.tick_io.ControlCommand` of controller ``ctl``
    (:class:`~hylos.control.controller.PostureController`) from its inverse velocity solution:
    rigid mode's posture joints held, one speed scale for the whole command, the posture joints
    stopped at their limits within one period (and a safety clip), the steering range and rate,
    every joint held on a bad reading (``bad`` (...)); refuses a non-finite command."""
    v = ctl.vehicle
    qdot = inv.qdot.copy()
    if ctl.mode == "none":
        qdot = np.where(ctl._posture, 0.0, qdot)
    # 1) speed limits: one factor for the whole command (direction kept)
    scale = speed_scale(qdot, ctl._inv_qmax)
    qdot = qdot * scale[..., None, None]
    # 2) position limits of the posture joints within one period, keeping the contacts
    limited = np.zeros(qdot.shape, dtype=bool)
    if ctl.mode == "posture":
        qdot, limited = stop_at_joint_limits(
            v, ctl._posture, ctl._wheel, q, qdot, inv, scale, ctl.period
        )
        if np.any(limited):
            extra = speed_scale(qdot, ctl._inv_qmax)
            qdot = qdot * extra[..., None, None]
            scale = scale * extra
    # safety net: never command a posture joint past its limit within one period
    dt = ctl.period
    hi = np.maximum((v.q_upper - q) / dt, 0.0)
    lo = np.minimum((v.q_lower - q) / dt, 0.0)
    clipped = np.clip(qdot, lo, hi)
    limited = limited | (ctl._posture & (clipped != qdot))
    qdot = np.where(ctl._posture, clipped, qdot)
    # 3) steering: range and speed
    current = q[..., ctl._legs, ctl._slot]
    if steering is None:
        steering = steering_command(ctl, q, inv)
    cmd, steering_limited = steering
    # hold on bad sensors: nothing moves
    held = np.asarray(bad)
    if np.any(held):
        qdot = np.where(held[..., None, None], 0.0, qdot)
        last = ctl._last_steering
        keep = current if last is None or np.shape(last) != np.shape(cmd) else last
        cmd = np.where(held[..., None], keep, cmd)
    ctl._last_steering = cmd.copy()
    if not (np.all(np.isfinite(qdot)) and np.all(np.isfinite(cmd))):  # pragma: no cover
        raise SensorError("the controller produced a non-finite command; refusing to send it")
    twist = np.where(held[..., None], 0.0, inv.normal_rate * scale[..., None])
    imbalance = np.zeros(held.shape) if imbalance is None else np.where(held, 0.0, imbalance)
    return ControlCommand.of(
        time, qdot, cmd, p, p_star, pdot, v_t, normals, scale, (limited, steering_limited),
        inv.damped, held, twist, imbalance,
    )  # fmt: skip
