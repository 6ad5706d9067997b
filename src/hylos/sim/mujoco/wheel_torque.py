"""Torque-driven wheels: the wheel torques of a chosen contact-force distribution (Eq. 9).

With ``[mujoco] wheel_drive = "torque"`` the wheel joints get torque motors instead of the rate
servos, and at every control tick :class:`WheelTorqueLaw` computes their torques from what the
controller knows (no MuJoCo state): the inclinometer's roll and pitch (gravity in the platform
frame), the joint encoders (the legs' geometry) and the contact normals of the controller's
normals mode (platform frame; the average plane of the contact points when the controller
gives none, e.g. during the braked settling):

1. contacts and locomotion matrix L (Eq. 4-7) of the measured posture, applied wrench w_t
   (Eq. 8, the weight at the model's centre of mass);
2. contact forces f: minimum-norm (Eq. 13) or traction-optimal (min max rho_i,
   :func:`hylos.kinetostatics.traction_optimal.traction_optimal_forces`);
3. feed-forward wheel torques from Eq. (9), ``tau = -(J^t f + Q_g)`` restricted to the wheel
   joints: the wheel column of J is ``-r_w t_i`` (Eq. 18) and Q_g is 0 for a wheel (its mass
   on its axis), so ``tau_i = r_w f_t,i`` with the sign of the wheel axis;
4. a speed loop: the common-mode rim-speed error ``e = mean_i r_w,i (omega*_i - omega_i)``
   [m/s] (omega* the controller's wheel-rate commands, omega the encoders' mean rate over the
   last period) drives a proportional-integral force ``F = K (e + T/T_i sum e)`` plus the
   commanded acceleration ``m_eff dv*/dt``, shared between the wheels **in proportion to their
   normal forces**: ``tau_i += r_w,i F f_n,i / sum f_n`` (f_n: the sensed wheel loads, the
   statics' f_n when the loads are not sensed). Adding the same ``F / sum f_n`` to every
   ``f_t,i / f_n,i`` keeps equal traction ratios equal, so the speed loop does not undo the
   traction-optimal distribution (exactly when the lateral forces are 0, to first order
   otherwise). Gain: ``K = g m_eff / T`` with ``g`` = ``speed_loop_gain`` (default 0.5), T the
   control period and m_eff the vehicle's mass plus the wheels' rotor inertia
   (``sum (I_w + armature) / r_w^2``): the discrete loop ``m_eff dv = F T`` then has its pole at
   1 - g (stable for g < 2; 0.5 well damped with the period-mean rate measurement, as the
   twist loop of :mod:`hylos.sim.mujoco.settings`).

Fallback (counted in summary.json ``wheel_torque_fallback_ticks``): when the statics cannot be
trusted - a wheel sensed off the ground (load below ``CONTACT_LOAD`` [N]: the statics assume
every wheel on it), a singular or infeasible statics, a solver failure, anything not finite -
the tick uses the safe law: the last good tick's feed-forward torques on the wheels sensed on
the ground, 0 on a wheel in the air (it must not spin up), plus the speed loop shared in
proportion to the *sensed* loads. Every torque is clipped to ``torque_limit`` [N m]; no NaN
ever reaches an actuator.

The wheel torques are computed at the control rate, not at every physics step: the law's inputs
(inclinometer, encoders, the controller's normals) are the controller's and change at its
rate, the statics (and a traction-optimal cone program, a few ms) would cost the physics'
real-time factor at 500 Hz, and the torques stay constant inside a ``mujoco.rollout`` stretch
as the servo commands do.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from hylos.errors import HylosError, InvalidParameterError
from hylos.kinetostatics.statics import GRAVITY
from hylos.kinetostatics.traction_optimal import FORCE_METHODS
from hylos.model.vehicle import WHEEL, Vehicle

#: how the engine drives the wheel joints: rate servos (default) or torque motors
WHEEL_DRIVES = ("speed", "torque")
#: the distributions the torque drive can ask for
TORQUE_FORCES = FORCE_METHODS
#: a wheel whose sensed load along the platform z axis is below this [N] is off the ground
CONTACT_LOAD = 0.5


@dataclass(frozen=True)
class WheelDriveConfig:
    """How the wheels are driven (module docstring).

    drive : "speed" (rate servos) or "torque" (motors with this module's law).
    forces : the distribution of the torque drive, "traction-optimal" or "min-norm".
    torque_limit : |tau| bound of each wheel motor [N m].
    speed_loop_gain : g of the speed loop, in (0, 2).
    speed_integral_time : T_i [s] of its integral term (0: none).
    """

    drive: str = "speed"
    forces: str = "traction-optimal"
    torque_limit: float = 3.0
    speed_loop_gain: float = 0.5
    speed_integral_time: float = 1.0

    def __post_init__(self) -> None:
        if self.drive not in WHEEL_DRIVES:
            raise InvalidParameterError(
                f"wheel_drive {self.drive!r}; choose one of {', '.join(WHEEL_DRIVES)}"
            )
        if self.forces not in TORQUE_FORCES:
            raise InvalidParameterError(
                f"torque_forces {self.forces!r}; choose one of {', '.join(TORQUE_FORCES)}"
            )
        for label, value, lo, hi in (
            ("wheel_torque_limit [N m]", self.torque_limit, 1e-6, 1e4),
            ("wheel_speed_loop_gain", self.speed_loop_gain, 0.0, 2.0),
            ("wheel_speed_integral_time [s]", self.speed_integral_time, 0.0, 1e3),
        ):
            ok = isinstance(value, (int, float)) and not isinstance(value, bool)
            if not (ok and math.isfinite(value) and lo <= value <= hi):
                raise InvalidParameterError(f"{label} = {value!r}: must be in [{lo:g}, {hi:g}]")
        if self.speed_loop_gain >= 2.0:
            raise InvalidParameterError(
                f"wheel_speed_loop_gain = {self.speed_loop_gain!r}: must be < 2 (stability)"
            )

    @property
    def torque(self) -> bool:
        return self.drive == "torque"

    def to_dict(self) -> dict:
        return {
            "wheel_drive": self.drive,
            "torque_forces": self.forces if self.torque else None,
            "wheel_torque_limit_Nm": self.torque_limit if self.torque else None,
            "wheel_speed_loop_gain": self.speed_loop_gain if self.torque else None,
            "wheel_speed_integral_time_s": self.speed_integral_time if self.torque else None,
        }


@dataclass(frozen=True)
class StaticWheelTorques:
    """The statics of one measured state: contact forces (n, 3) (f_t, f_l, f_n) [N] in the
    contact frames, their traction ratios (n,) and the feed-forward wheel torques (n,) [N m]."""

    forces: np.ndarray
    rho: np.ndarray
    torques: np.ndarray


def wheel_slots(vehicle: Vehicle) -> np.ndarray:
    """(n_legs,) the joint slot of each leg's wheel joint."""
    wheel = vehicle.role_mask(WHEEL)
    if not np.all(wheel.sum(axis=1) == 1):
        raise InvalidParameterError(
            f"wheel_drive = 'torque' needs exactly one wheel joint per leg; {vehicle.name!r} has "
            f"{wheel.sum(axis=1).tolist()}"
        )
    return np.argmax(wheel, axis=1)


def static_wheel_torques(
    vehicle: Vehicle,
    q: np.ndarray,
    roll: float,
    pitch: float,
    normals: np.ndarray,
    forces: str = "traction-optimal",
    gravity: float = GRAVITY,
) -> StaticWheelTorques:
    """Steps 1-3 of the module docstring for one measured state.

    q : (n_legs, n_joints) encoders; roll, pitch : inclinometer [rad]; normals : (n, 3) contact
    normals in the platform frame. Raises a :class:`~hylos.errors.HylosError` subclass when the
    statics fail (singular contacts, solver trouble) and :class:`InvalidParameterError` when no
    distribution with every f_n >= 0 exists (traction-optimal) or a value is not finite.
    """
    from hylos.control.inverse_velocity import platform_contacts
    from hylos.criteria.traction import traction_ratios
    from hylos.geometry.rotations import platform_to_world
    from hylos.kinetostatics.statics import (
        applied_wrench,
        generalized_gravity,
        joint_torques,
        passive_constraints,
        solve_contact_forces,
        solve_contact_forces_passive,
    )
    from hylos.kinetostatics.traction_optimal import traction_optimal_forces
    from hylos.kinetostatics.velocity import leg_jacobians, locomotion_matrices, stack_locomotion

    R = platform_to_world(0.0, pitch, roll)  # the yaw does not change gravity's direction
    chain = vehicle.chain(q)
    contact = platform_contacts(chain, vehicle.wheel_radius, normals)
    L_stacked = stack_locomotion(locomotion_matrices(contact))
    J = leg_jacobians(contact, chain)
    w = applied_wrench(R, chain.com, chain.mass, gravity=gravity)  # Eq. (8)
    q_g = generalized_gravity(chain, R, gravity)
    P = rhs = None
    if vehicle.passive_groups:
        P, rhs = passive_constraints(J, q_g, vehicle.passive_groups, vehicle.passive_basis[0])
        statics = solve_contact_forces_passive(L_stacked, w, P, rhs)
    else:
        statics = solve_contact_forces(L_stacked, w)  # Eq. (13)
    f = statics.forces
    if forces == "traction-optimal":
        opt = traction_optimal_forces(L_stacked, w, f, P, rhs)
        if not bool(opt.feasible):
            raise InvalidParameterError(
                "no contact-force distribution with every f_n >= 0 balances the weight"
            )
        f = opt.forces
    tau = joint_torques(J, f, q_g, vehicle.shared_slots)  # Eq. (9)
    slots = wheel_slots(vehicle)
    tau_w = tau[np.arange(vehicle.n_legs), slots]
    if not (np.all(np.isfinite(f)) and np.all(np.isfinite(tau_w))):
        raise InvalidParameterError("the statics of the measured state are not finite")
    return StaticWheelTorques(forces=np.array(f), rho=traction_ratios(f), torques=tau_w)


class WheelTorqueLaw:
    """Steps 1-4 and the fallback of the module docstring, tick after tick (one run).

    vehicle : the controller's model; config : :class:`WheelDriveConfig`; period : the control
    period T [s]; effective_mass : m_eff [kg] of the speed loop.
    """

    def __init__(
        self, vehicle: Vehicle, config: WheelDriveConfig, period: float, effective_mass: float
    ) -> None:
        self.vehicle = vehicle
        self.config = config
        self.period = float(period)
        self.effective_mass = float(effective_mass)
        self.gain = config.speed_loop_gain * self.effective_mass / self.period  # K [N s/m]
        self.slots = wheel_slots(vehicle)
        self.radius = np.asarray(vehicle.wheel_radius, dtype=float)
        self.reset()

    def reset(self) -> None:
        """A new run: no history, no fallback counted."""
        self.integral = 0.0  # sum of e over the ticks [m/s]
        self.last_feedforward = np.zeros(self.vehicle.n_legs)
        self.last_angles: np.ndarray | None = None
        self.last_time: float | None = None
        self.last_speed_cmd: float | None = None
        self.ticks = 0
        self.fallback_ticks = 0
        self.fallback_reasons: dict[str, int] = {}
        self.last: StaticWheelTorques | None = None
        self.feedforward = np.zeros(self.vehicle.n_legs)
        self.torques = np.zeros(self.vehicle.n_legs)

    def _rates(self, angles: np.ndarray, t: float) -> np.ndarray:
        """The encoders' mean wheel rates [rad/s] over the last period (0 at the first tick)."""
        if self.last_angles is None or self.last_time is None or t <= self.last_time:
            rates = np.zeros_like(angles)
        else:
            rates = (angles - self.last_angles) / (t - self.last_time)
        self.last_angles, self.last_time = angles.copy(), t
        return rates

    def tick(
        self,
        t: float,
        q: np.ndarray,
        roll: float,
        pitch: float,
        normals: np.ndarray | None,
        rate_command: np.ndarray,
        loads: np.ndarray | None,
    ) -> np.ndarray:
        """The wheel torques (n_legs,) [N m] of one control tick.

        q : encoders (n_legs, n_joints); roll, pitch : inclinometer [rad]; normals : (n, 3)
        platform-frame normals of the controller (None: the average plane of the contacts);
        rate_command : (n_legs,) the controller's wheel-rate commands [rad/s]; loads : (n,)
        sensed wheel loads along the platform z axis [N] (None: not sensed).
        """
        from hylos.control.ground_plane import average_plane_normal

        n = self.vehicle.n_legs
        q = np.asarray(q, dtype=float)
        angles = q[np.arange(n), self.slots]
        rates = self._rates(angles, t)
        cmd = np.where(np.isfinite(rate_command), rate_command, 0.0)
        e = float(np.mean(self.radius * (cmd - rates)))  # common-mode rim-speed error [m/s]
        v_cmd = float(np.mean(self.radius * cmd))
        accel = 0.0
        if self.last_speed_cmd is not None:
            accel = (v_cmd - self.last_speed_cmd) / self.period
        self.last_speed_cmd = v_cmd
        ti = self.config.speed_integral_time
        if ti > 0:
            self.integral += e
        if ti > 0:  # anti-windup: the integral term within what the motors can give
            cap = float(np.sum(self.config.torque_limit / self.radius)) / self.gain
            bound = cap * ti / self.period
            self.integral = float(np.clip(self.integral, -bound, bound))
        force = self.gain * (e + (self.period / ti * self.integral if ti > 0 else 0.0))
        force += self.effective_mass * accel
        self.ticks += 1
        reason = None
        on_ground = (
            np.ones(n, dtype=bool) if loads is None else np.asarray(loads, float) > CONTACT_LOAD
        )
        if not on_ground.all():
            reason = "a wheel off the ground"
        elif not (math.isfinite(roll) and math.isfinite(pitch) and np.all(np.isfinite(q))):
            reason = "sensor values not finite"
        else:
            try:
                if normals is None or not np.all(np.isfinite(normals)):
                    chain = self.vehicle.chain(q)
                    nn = average_plane_normal(chain, self.radius)
                    normals = np.broadcast_to(nn, (n, 3))
                st = static_wheel_torques(
                    self.vehicle, q, roll, pitch, np.asarray(normals, float), self.config.forces
                )
            except HylosError as exc:
                reason = type(exc).__name__
            else:
                # the speed loop's split: the sensed loads (the true twist of the load
                # distribution, which the wheel torques do not set), else the statics' f_n
                fn = st.forces[:, 2] if loads is None else np.asarray(loads, dtype=float)
                share = np.clip(fn, 0.0, None)
        if reason is None:
            self.last = st
            feed = st.torques
            self.last_feedforward = feed.copy()
        else:
            self.fallback_ticks += 1
            self.fallback_reasons[reason] = self.fallback_reasons.get(reason, 0) + 1
            feed = np.where(on_ground, self.last_feedforward, 0.0)
            share = (
                np.where(on_ground, 1.0, 0.0)
                if loads is None
                else np.clip(np.asarray(loads, float), 0.0, None) * on_ground
            )
        total = float(np.sum(share))
        split = share / total if total > 0 else np.full(n, 1.0 / n) * on_ground
        tau = feed + self.radius * force * split
        lim = self.config.torque_limit
        tau = np.clip(np.where(np.isfinite(tau), tau, 0.0), -lim, lim)
        self.feedforward = np.clip(feed, -lim, lim)
        self.torques = tau
        return tau

    def summary(self) -> dict:
        """summary.json keys of the law's run."""
        return {
            "wheel_torque_ticks": self.ticks,
            "wheel_torque_fallback_ticks": self.fallback_ticks,
            "wheel_torque_fallback_reasons": dict(self.fallback_reasons),
            "wheel_speed_gain_N_s_per_m": self.gain,
            "wheel_speed_effective_mass_kg": self.effective_mass,
        }
