"""Contact-normal estimation from proprioception: wheel rolling kinematics (beyond the paper).

The paper's controller estimates every wheel's contact normal as the normal of the average
plane through the contact points (Section 4.3); its conclusion names contact-angle estimation as
the next step. :class:`RollingNormalEstimator` follows Iagnemma & Dubowsky ("Mobile robots in
rough terrain", 2004, ch. 2: wheel-terrain contact angles from rigid-body kinematics): a wheel
that rolls on the ground without leaving it moves its centre parallel to the ground at the
contact, so the centre's velocity is a tangent of the terrain there.

What is measured (no terrain knowledge): inclinometer pitch and roll, the joint encoders (legs,
steering and the wheels' spin angles), and the time. Per control tick, in platform coordinates
(frame P, origin G):

* Euler rates by finite difference give the platform angular velocity
  ``Omega = E(pitch, roll) (roll', pitch', yaw')`` (Eqs. A-2/A-3), with the yaw rate unknown;
* wheel centre c_i and spin axis a_i from the leg kinematics, their rates c_i' by difference;
* the wheel's absolute spin about its axis ``s_i = a_i . Omega + sum_j q_ij' (a_i . e_ij)`` (the
  hinges of the leg, the wheel joint included).

Rolling without slip on a disc of radius r: the centre's velocity
``u_i = V + Omega x c_i + c_i' = r s_i (m_i x a_i)``, m_i the unit vector from the centre to the
contact (perpendicular to a_i), V the platform's velocity (unknown). Both sides are linear in
x = (V, yaw'), so per wheel: no motion along the axle ``a_i . u_i = 0`` and the rolling speed
``|u_i - (a_i . u_i) a_i| = r |s_i|``. Wheel speeds alone cannot tell the ground's mean slope
under the vehicle (V may turn in the wheels' plane with the same speeds): that is what the prior
knows, so the mean of the wheel-centre velocities is held parallel to the prior's mean plane,
``n0_mean . mean_i(u_i) = 0``; rolling then observes how each wheel's ground departs from it.
2n + 1 equations for 4 unknowns, solved by Gauss-Newton from the linear least-squares solution
that uses the prior's tangents. The tangent
``t_i = u_i / |u_i|`` is then known; the normal is the prior's (the average plane) with its
component along t_i removed, ``n_i = (n0 - (n0 . t_i) t_i) / |...|``: rolling observes the contact
angle in the wheel's plane, the prior keeps the sideways tilt, which rolling cannot see.

A wheel that barely rolls (|r s_i| below ``min_speed``), an ill-conditioned solve, or the first
tick keeps the prior's normal (blended with the previous estimate by the filter). The estimates
are low-pass filtered (time constant ``time_constant``) in the levelled heading frame, where the
terrain does not turn with the platform's pitch and roll.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

from hylos.errors import InvalidParameterError
from hylos.geometry.rotations import euler_rate_matrix
from hylos.model.vehicle import WHEEL, ChainGeometry


def _unit(x: np.ndarray) -> np.ndarray:
    return x / np.maximum(np.linalg.norm(x, axis=-1, keepdims=True), 1e-300)


def _level(pitch: float, roll: float) -> np.ndarray:
    """``Ry(pitch) Rx(roll)``: platform -> levelled heading frame (yaw removed)."""
    cp, sp, cr, sr = np.cos(pitch), np.sin(pitch), np.cos(roll), np.sin(roll)
    return np.array([[cp, sp * sr, sp * cr], [0.0, cr, -sr], [-sp, cp * sr, cp * cr]])


@dataclass
class RollingNormalEstimator:
    """Per-wheel contact normals (platform frame) from rolling kinematics; module docstring.

    Parameters
    ----------
    wheel_radius : (n,) [m].
    wheel_slot : (n,) column of each leg's wheel joint in q.
    is_hinge : (n, k) bool, the joints whose rate turns the wheel about its axis.
    time_constant : [s] of the first-order filter of the estimates (0: no filter).
    min_speed : [m/s] rolling speed below which a wheel's contact angle is not observed.
    iterations : Gauss-Newton iterations; plane_weight : weight of the mean-plane equation.
    """

    wheel_radius: np.ndarray
    wheel_slot: np.ndarray
    is_hinge: np.ndarray
    time_constant: float = 0.3
    min_speed: float = 0.01
    iterations: int = 4
    plane_weight: float = 10.0
    _prev: tuple | None = field(default=None, init=False, repr=False)
    _filtered: np.ndarray | None = field(default=None, init=False, repr=False)
    last_observed: np.ndarray | None = field(default=None, init=False, repr=False)

    def __post_init__(self) -> None:
        if not (np.isfinite(self.time_constant) and self.time_constant >= 0):
            raise InvalidParameterError(
                f"time_constant = {self.time_constant!r} s: need a finite value >= 0"
            )
        if not (np.isfinite(self.min_speed) and self.min_speed > 0):
            raise InvalidParameterError(f"min_speed = {self.min_speed!r} m/s: need > 0")
        self.wheel_radius = np.asarray(self.wheel_radius, dtype=float)
        self.wheel_slot = np.asarray(self.wheel_slot, dtype=int)
        self.is_hinge = np.asarray(self.is_hinge, dtype=bool)

    @classmethod
    def for_vehicle(cls, vehicle, **options) -> RollingNormalEstimator:
        """The estimator of ``vehicle`` (any :class:`~hylos.model.vehicle.Vehicle`)."""
        roles = np.asarray(vehicle.joint_roles)
        n, k = roles.shape
        slots = np.full(n, -1)
        for i in range(n):
            found = np.nonzero(roles[i] == WHEEL)[0]
            if found.size != 1:
                raise InvalidParameterError(
                    f"leg {vehicle.leg_names[i]}: the rolling normal estimator needs one wheel "
                    f"joint per leg (found {found.size})"
                )
            slots[i] = found[0]
        types = np.asarray(vehicle.joint_types)
        hinge = (types != "slide") & (roles != "inert")
        return cls(np.broadcast_to(vehicle.wheel_radius, (n,)).copy(), slots, hinge, **options)

    def reset(self) -> None:
        """Forget the previous tick and the filter (e.g. after a jump in time)."""
        self._prev = None
        self._filtered = None
        self.last_observed = None

    def update(
        self,
        time: float,
        pitch: float,
        roll: float,
        q: np.ndarray,
        chain: ChainGeometry,
        prior: np.ndarray,
    ) -> np.ndarray:
        """The estimated unit normals (n, 3), platform frame, at this tick.

        ``q`` (n, k) joint positions [rad, m]; ``chain`` the leg kinematics at q (platform
        frame); ``prior`` (n, 3) or (3,) the normals without rolling information (the average
        plane). Unbatched: one vehicle per estimator.
        """
        n = q.shape[0]
        prior = _unit(np.broadcast_to(np.asarray(prior, dtype=float), (n, 3)))
        c = np.asarray(chain.wheel_center, dtype=float)
        a = _unit(np.asarray(chain.wheel_axis, dtype=float))
        e = np.asarray(chain.joint_axis, dtype=float)
        est = prior.copy()
        observed = np.zeros(n, dtype=bool)
        prev, self._prev = self._prev, (float(time), float(pitch), float(roll), q.copy(), c)
        dt = 0.0 if prev is None else float(time) - prev[0]
        if prev is not None and dt > 0:
            est, observed = self._rolling(dt, prev, pitch, roll, q, c, a, e, prior)
        self.last_observed = observed
        return self._filter(dt, pitch, roll, est)

    # ------------------------------------------------------------------------------------
    def _rolling(self, dt, prev, pitch, roll, q, c, a, e, prior):
        _, pitch0, roll0, q0, c0 = prev
        n = q.shape[0]
        # rates by central difference over the last interval, geometry at its midpoint
        E = euler_rate_matrix(0.5 * (pitch + pitch0), 0.5 * (roll + roll0))
        cdot = (c - c0) / dt
        c = 0.5 * (c + c0)
        omega0 = E[:, 0] * (roll - roll0) / dt + E[:, 1] * (pitch - pitch0) / dt
        e3 = E[:, 2]  # Omega = omega0 + yaw' e3
        qdot = (q - q0) / dt
        # u_i = A_i x + b_i, x = (V, yaw'); s_i = g_i . x + h_i
        A = np.zeros((n, 3, 4))
        A[:, :, :3] = np.eye(3)
        A[:, :, 3] = np.cross(e3, c)
        b = np.cross(omega0, c) + cdot
        joint_spin = np.einsum("ikd,id->ik", e, a)  # a_i . e_ij
        joint_spin[np.arange(n), self.wheel_slot] = 1.0  # the wheel joint turns about a_i
        h = a @ omega0 + np.sum(np.where(self.is_hinge, qdot * joint_spin, 0.0), axis=1)
        g = np.zeros((n, 4))
        g[:, 3] = a @ e3
        r = self.wheel_radius
        # linear start: u_i = r s_i t0_i with the prior's rolling direction t0 = (-n0) x a
        t0 = _unit(np.cross(-prior, a))
        # the mean motion is parallel to the prior's mean plane (weighted row)
        n_mean = _unit(prior.mean(axis=0))
        w = self.plane_weight * np.sqrt(n)
        row = w * (n_mean @ A.mean(axis=0))
        row_rhs = -w * float(n_mean @ b.mean(axis=0))
        M = (A - r[:, None, None] * t0[:, :, None] * g[:, None, :]).reshape(3 * n, 4)
        rhs = (r[:, None] * h[:, None] * t0 - b).reshape(3 * n)
        M = np.vstack([M, row])
        rhs = np.append(rhs, row_rhs)
        if np.linalg.cond(M) > 1e8:
            return prior, np.zeros(n, dtype=bool)
        x = np.linalg.lstsq(M, rhs, rcond=None)[0]
        for _ in range(self.iterations):  # Gauss-Newton on the prior-free residuals
            u = np.einsum("idk,k->id", A, x) + b
            s = g @ x + h
            lat = np.einsum("id,id->i", a, u)
            inplane = u - lat[:, None] * a
            speed = np.linalg.norm(inplane, axis=1)
            res = np.concatenate([lat, speed - r * np.abs(s), [row @ x - row_rhs]])
            J_lat = np.einsum("id,idk->ik", a, A)
            du = np.einsum("id,idk->ik", inplane / np.maximum(speed, 1e-12)[:, None], A)
            J_speed = du - (r * np.sign(s))[:, None] * g
            J = np.vstack([J_lat, J_speed, row])
            step = np.linalg.lstsq(J, -res, rcond=None)[0]
            x = x + step
            if np.max(np.abs(step)) < 1e-12:
                break
        u = np.einsum("idk,k->id", A, x) + b
        s = g @ x + h
        u = u - np.einsum("id,id->i", a, u)[:, None] * a
        observed = (r * np.abs(s) > self.min_speed) & (np.linalg.norm(u, axis=1) > self.min_speed)
        t = _unit(u)
        est = _unit(prior - np.einsum("id,id->i", prior, t)[:, None] * t)
        est = np.where(observed[:, None], est, prior)
        return est, observed

    def _filter(self, dt: float, pitch: float, roll: float, est: np.ndarray) -> np.ndarray:
        L = _level(pitch, roll)
        level = est @ L.T
        if self._filtered is None or self.time_constant == 0 or dt <= 0:
            self._filtered = level
        else:
            alpha = dt / (self.time_constant + dt)
            self._filtered = _unit(self._filtered + alpha * (level - self._filtered))
        return self._filtered @ L
