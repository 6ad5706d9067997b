"""The posture controller of Section 4.3 (Fig. 6): ``pdot = K_p (p* - p)``, Eq. (24).

What the controller sees is what the robot has (a :class:`SensorReading`): the inclinometer's
pitch and roll, the leg joint positions and, optionally, known terrain normals. From them it

1. estimates the contact normals: by default the paper's experimental estimator, the normal of
   the least-squares (average) plane of the contact points P_i (Section 4.3), computed in the
   platform frame from the leg kinematics (two fixed-point passes, since P_i depends on the
   normal through the disk contact); or uses the known normals (``normals="known"``);
2. measures the posture p = (roll, pitch, z_g, x_1..n) (Eq. 15; attitude from the
   inclinometer, z_g and x_i from the estimated contacts);
3. asks its :class:`PostureTarget` for p* (sub-optimal Eq. 28, fixed, or on-line optimal);
4. computes ``pdot = K_p (p* - p)`` (Eq. 24, K_p diagonal) and, with the trajectory inputs
   ``v_t = (v_x, v_y, yaw_rate)``, the joint rates and steering angles by Eq. (27), (22), (23)
   (:func:`hylos.control.inverse_velocity.posture_inverse_velocity`);
5. honours the actuator limits: if any joint rate exceeds its speed limit the *whole* rate
   command is scaled by one factor (its direction, hence pure rolling, is kept) and the
   saturation is reported; then each posture joint's rate is clipped so that it cannot pass its
   position limit within one control period (that leg then behaves as a rigid leg at its stop;
   reported as ``joint_limited``); steering angles are clipped to their range and to the
   steering speed times the period (``steering_limited``).

Sensor faults: a NaN or infinite reading raises :class:`~hylos.errors.SensorError`
(``on_bad_sensor="raise"``, default) or, with ``"hold"``, returns a command with every joint
rate zero and the steering held (``held=True``): never NaN to an actuator.

Load balancing (an extension beyond the paper, :mod:`hylos.control.load_balance`): when the
reading carries sensed wheel loads (``SensorReading.wheel_forces``) and ``twist_gain > 0``
(default :data:`~hylos.control.load_balance.DEFAULT_TWIST_GAIN`), each wheel is also asked to
move along its contact normal at ``s_i = k_w n (P f)_i / sum f`` (the loads in the support's
null space: for four legs the diagonal load difference on the twist mode (+1, -1, -1, +1)), so
that the unloaded diagonal extends until it carries its share. The paper's sensors
(inclinometer and encoders, no ``wheel_forces``) give exactly the paper's controller; a
simulator that senses the loads gets the balancing. ``twist_gain=0`` turns it off. Options,
off by default: ``twist_law="two-regime"`` (a fixed fast rate while a wheel is lifted) and an
integral term (``twist_integral_time`` > 0, clamped to ``twist_integral_limit``).

Singular legs (an extension beyond the paper, :mod:`hylos.control.singular_escape`): Eq. (22)
cannot shorten a leg that is singular where it stands (a straight knee). Under a guarded
sub-optimal or fixed target (``GuardedTarget.configuration`` says which configuration realises
it; the guard is every vehicle's default but Hylos' closed form), such a leg follows
joint-space feedback along its singular direction toward that configuration, and where a leg
stays singular because its target is straight too, every posture joint does near it once the
others have bent; Eq. (22) alone on legs away from their singularity (Hylos' and the zoo's)
and under the on-line optimal target. Counted in ``escape_ticks``.

``mode="none"`` is the rigid nominal posture (no posture control): posture joint rates are zero,
only steering and wheel rates follow the trajectory.

All arrays may carry leading batch axes (several runs in lockstep).
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
import numpy.typing as npt

from hylos.control.actuator_limits import (
    limited_command,
    speed_scale,
    steering_command,
    stop_at_joint_limits,
)
from hylos.control.compiled_step import compiled_constants, compiled_key, compiled_step
from hylos.control.ground_plane import average_plane_normal
from hylos.control.guard import GuardedTarget
from hylos.control.inverse_velocity import (
    COND_MAX,
    STEERING_METHODS,
    STEERING_TOL,
    ZG_MODELS,
    InverseVelocity,
    platform_contacts,
    posture_inverse_velocity,
)
from hylos.control.load_balance import (
    DEFAULT_INTEGRAL_LIMIT,
    DEFAULT_LIFT_FRACTION,
    DEFAULT_LIFTED_GAIN,
    DEFAULT_TWIST_GAIN,
    DEFAULT_TWIST_LAW,
    TWIST_LAWS,
    n_pf_over_total,
    twist_rates,
    two_regime_twist_rates,
)
from hylos.control.singular_escape import escape_track, escaped_inverse
from hylos.control.steered_legs import set_steered_flags, steered_command
from hylos.control.targets import SuboptimalTarget
from hylos.control.tick_io import (
    ControlCommand,
    PostureTarget,
    SensorReading,
    TargetInput,
)
from hylos.errors import InvalidParameterError, SensorError
from hylos.model.vehicle import POSTURE, STEERING, WHEEL, ChainGeometry, Vehicle
from hylos.posture.vector import X_FIRST, posture_from_contacts

NORMAL_ESTIMATORS = ("average-plane", "known", "estimated")
MODES = ("posture", "none")
SENSOR_POLICIES = ("raise", "hold")
#: default diagonal gain of Eq. (24) for every posture component [1/s] (our assumption).
DEFAULT_GAIN = 2.0

#: the tick's inputs and outputs stay importable from here (they are what a caller passes)
__all__ = ["ControlCommand", "PostureController", "SensorReading", "TargetInput"]


# --- the controller -------------------------------------------------------------------------
@dataclass
class PostureController:
    """Eq. (24) posture control with the inverse velocity model; see the module docstring.

    Parameters
    ----------
    vehicle : the vehicle model.
    target : a :class:`PostureTarget` (default: the sub-optimal posture of the vehicle).
    gains : diagonal of K_p, (3 + n,) or one number [1/s] (default 2.0 for every component).
    rate_hz : control rate (10 Hz as in the paper); the joint-limit look-ahead is 1/rate_hz.
    mode : "posture" (control) or "none" (rigid nominal posture: legs locked).
    normals : "average-plane" (paper's estimator, default), "known" (reading.normals) or
        "estimated" (the average plane corrected by each wheel's rolling kinematics,
        :mod:`hylos.control.normal_estimation`; one vehicle per controller, no batch).
    zg_model : v_z from z_g_dot, "exact" (default) or "paper" (Eq. 26).
    singular : "damped" (default here: a singular leg is solved by damped least squares and
        reported) or "raise".
    on_bad_sensor : "raise" (SensorError) or "hold".
    iterations : steering/contact fixed-point passes in the inverse model.
    steering : "auto" (closed form for Hylos), "closed-form" or "generic" (Eq. 19 solved from
        the steering joint screw; on Hylos' closed form the compiled tick's closed form, which
        gives the same angles, steering axis and wheel axis being orthogonal; ``fast=False``
        runs the generic reference).
    twist_gain : k_w [m/s] of the load balancing (module docstring, extension beyond the
        paper); acts only on readings with ``wheel_forces``; 0 turns it off. In the
        two-regime law, the gain while every wheel is loaded.
    twist_law : "proportional" (``s = k_w n P f / sum f`` always) or "two-regime" (a fixed
        rate ``max(twist_lifted_gain, twist_gain)`` per leg while a wheel is lifted).
    twist_lifted_gain : per-leg normal rate [m/s] of the lifted regime (two-regime law).
    twist_lift_fraction : a wheel whose load is below this fraction of the mean is lifted.
    twist_integral_time : T_i [s] of the optional integral term (0: none; see
        :mod:`hylos.control.load_balance`); stateful, cleared by :meth:`reset`.
    twist_integral_limit : the integral term's largest per-leg rate [m/s] (anti-windup).
    fast : use the compiled kernels where they apply (default); False runs the readable
        reference functions only (same results to rounding; slower). With ``fast`` and Hylos'
        closed form, a constant target (sub-optimal or fixed) and the proportional twist law,
        the usual tick runs compiled (:mod:`hylos.control.jit`); anything unusual (a joint
        reaching a limit, a singular leg, a bad sensor value) takes the general path. For any
        vehicle whose legs are a tree of hinges and slides, the general path's measurement
        (chain, normal estimate, contacts) and inverse velocity model run compiled
        (:mod:`hylos.control.jit_tree`, generic steering).
        ``HYLOS_JIT=0`` turns every compiled path off.
    guard : wrap the target in a :class:`GuardedTarget` (never a target worse than the rigid
        posture on the current ground; counted in ``target.guarded_ticks``). None (default):
        on for every vehicle but Hylos' closed form, whose paper target runs on the compiled
        tick (which has no guard); True/False force it.
    """

    vehicle: Vehicle
    target: PostureTarget | None = None
    gains: float | npt.ArrayLike = DEFAULT_GAIN
    rate_hz: float = 10.0
    mode: str = "posture"
    normals: str = "average-plane"
    zg_model: str = "exact"
    singular: str = "damped"
    on_bad_sensor: str = "raise"
    iterations: int = 4
    steering: str = "auto"
    twist_gain: float = DEFAULT_TWIST_GAIN
    twist_law: str = DEFAULT_TWIST_LAW
    twist_lifted_gain: float = DEFAULT_LIFTED_GAIN
    twist_lift_fraction: float = DEFAULT_LIFT_FRACTION
    twist_integral_time: float = 0.0
    twist_integral_limit: float = DEFAULT_INTEGRAL_LIMIT
    fast: bool = True
    guard: bool | None = None
    K: np.ndarray = field(init=False, repr=False)

    def __post_init__(self) -> None:
        for value, choices, what in (
            (self.mode, MODES, "controller mode"),
            (self.normals, NORMAL_ESTIMATORS, "normal estimator"),
            (self.zg_model, ZG_MODELS, "z_g model"),
            (self.on_bad_sensor, SENSOR_POLICIES, "bad-sensor policy"),
            (self.singular, ("raise", "damped"), "singular policy"),
            (self.steering, STEERING_METHODS, "steering method"),
            (self.twist_law, TWIST_LAWS, "twist law"),
        ):
            if value not in choices:
                raise InvalidParameterError(
                    f"{what} {value!r} unknown; choose one of {', '.join(choices)}"
                )
        if not (isinstance(self.rate_hz, (int, float)) and math.isfinite(self.rate_hz)):
            raise InvalidParameterError(f"control rate {self.rate_hz!r}: need a number of Hz")
        if self.rate_hz <= 0:
            raise InvalidParameterError(f"control rate {self.rate_hz} Hz: must be > 0")
        m = 3 + self.vehicle.n_legs
        try:
            K = np.broadcast_to(np.asarray(self.gains, dtype=float), (m,)).copy()
        except (ValueError, TypeError):
            K = np.full(m, np.nan)
        if not np.all(np.isfinite(K)) or np.any(K < 0):
            raise InvalidParameterError(
                f"posture gains K_p must be {m} finite numbers >= 0 [1/s] (roll, pitch, z_g, "
                f"x_1..x_{self.vehicle.n_legs}); got {self.gains!r}"
            )
        self.K = K
        tg = self.twist_gain
        if not (isinstance(tg, (int, float)) and math.isfinite(tg) and tg >= 0):
            raise InvalidParameterError(
                f"twist_gain = {tg!r}: need a finite number >= 0 [m/s] (0 turns the load "
                "balancing off)"
            )
        for name, lo, hi in (
            ("twist_lifted_gain", 0.0, math.inf),
            ("twist_lift_fraction", 0.0, 1.0),
            ("twist_integral_time", 0.0, math.inf),
            ("twist_integral_limit", 0.0, math.inf),
        ):
            x = getattr(self, name)
            if not (isinstance(x, (int, float)) and math.isfinite(x) and lo <= x <= hi):
                raise InvalidParameterError(
                    f"{name} = {x!r}: need a finite number in [{lo:g}, {hi:g}] (see "
                    "hylos.control.load_balance)"
                )
        if not (isinstance(self.iterations, int) and self.iterations >= 1):
            raise InvalidParameterError(
                f"iterations = {self.iterations!r}: the steering fixed point needs an integer "
                ">= 1 (passes of Eq. 19/23 per tick; 4 by default)"
            )
        self._twist_int: np.ndarray | None = None
        self.escape_ticks = (
            0  # ticks with a singular leg on joint-space feedback (cleared by reset)
        )
        self.range_ticks = 0  # ticks with the posture slowed for the steering range (reset)
        self.margin_ticks = 0  # ticks with the posture slowed for the steering's m_s (reset)
        self._margin_offset: dict = {}  # run -> its first tick's m_s offset (steering_margin)
        self._escape_star = None  # this tick's target chain (hylos.control.singular_escape)
        self._estimator = None  # the rolling normal estimator (normals="estimated")
        if self.target is None:
            self.target = SuboptimalTarget.for_vehicle(self.vehicle)
        if not callable(self.target):
            raise InvalidParameterError("posture target must be callable (a PostureTarget)")
        from hylos.model.hylos_closed_form import HylosClosedForm

        if self.guard is None:
            self.guard = not isinstance(self.vehicle, HylosClosedForm)
        if not isinstance(self.guard, bool):
            raise InvalidParameterError(f"guard = {self.guard!r}: need None, True or False")
        if self.guard and self.mode == "posture" and not isinstance(self.target, GuardedTarget):
            self.target = GuardedTarget(self.vehicle, self.target, fast=self.fast)
        v = self.vehicle
        self._posture = v.role_mask(POSTURE)
        self._steer = v.role_mask(STEERING)
        self._wheel = v.role_mask(WHEEL)
        self._last_steering: np.ndarray | None = None
        from hylos.control.tree_solver import TreeInverseVelocity

        # any vehicle whose legs are a tree of hinges and slides: the compiled inverse velocity
        self._tree = TreeInverseVelocity.for_vehicle(v)
        self._rw = np.asarray(v.wheel_radius, dtype=float)[:, None]
        with np.errstate(divide="ignore"):
            self._inv_qmax = np.where(v.qdot_max > 0, 1.0 / v.qdot_max, np.inf)
        self._legs = np.arange(v.n_legs)
        self._slot = np.argmax(self._steer, axis=-1)
        self._has = self._steer.any(axis=-1)
        self._lo_s = v.q_lower[self._legs, self._slot]
        self._hi_s = v.q_upper[self._legs, self._slot]
        self._jit = self._jit_constants()
        # legs that move their wheel sideways (e.g. hip abduction): p does not fix the wheels'
        # lateral positions, so the platform is kept centred over its nominal track
        from hylos.posture.newton import _lateral_freedom

        lateral = _lateral_freedom(v, self._posture)
        self._lateral = lateral if lateral.any() else None
        self._y_ref = v.chain(v.q_nominal).wheel_center[:, 1]
        # steered legs of a generic vehicle: the steering range, the compensation of its own
        # wheel motion (Hylos: Section 4.2's approximation, as its compiled tick) and the
        # look-ahead (hylos.control.steered_legs)
        set_steered_flags(self)

    def _lateral_rate(self, chain: ChainGeometry) -> np.ndarray | None:
        """The lateral wheel-centre rates ydot_i [m/s] asked of legs that move their wheel
        sideways (:func:`~hylos.control.leg_corrections.lateral_hold`), or None (no such leg).

        Posture control: back to the nominal track at the wheelbase gain,
        ``ydot_i = -K_x (y_i - y_i,nominal)`` (platform frame; Eq. 22 leaves y_i free, and the
        minimum-norm rates let a leg with hip abduction drift sideways to its limit). Rigid
        mode: 0 (the legs are locked, so the steering of Eq. 19 must not see the minimum-norm
        posture rates either).
        """
        if self._lateral is None:
            return None
        y = chain.wheel_center[..., 1]
        if self.mode != "posture":
            return np.zeros(y.shape)
        gain = float(np.mean(self.K[X_FIRST:]))
        y_ref = escape_track(self, chain, self._y_ref)  # hylos.control.singular_escape
        return np.where(self._lateral, -gain * (y - y_ref), 0.0)

    def _jit_key(self) -> tuple:
        """What decides whether the compiled tick applies (checked every tick)."""
        return compiled_key(self)

    def _jit_constants(self) -> dict | None:
        """The compiled tick's constants or None (:func:`~.compiled_step.compiled_constants`)."""
        return compiled_constants(self)

    @property
    def period(self) -> float:
        """Control period 1 / rate_hz [s]."""
        return 1.0 / self.rate_hz

    def reset(self) -> None:
        """Forget the steering memory (and the target's warm start, if it has ``reset``)."""
        self._last_steering = None
        self._twist_int = None
        self._estimator = None
        self.escape_ticks = 0
        self.range_ticks = 0
        self.margin_ticks = 0
        self._margin_offset = {}
        self._escape_star = None
        reset = getattr(self.target, "reset", None)
        if callable(reset):
            reset()

    # ------------------------------------------------------------------------------------
    def _check_reading(self, reading: SensorReading) -> tuple[np.ndarray, ...]:
        v = self.vehicle
        q = np.asarray(reading.q, dtype=float)
        pitch = np.asarray(reading.pitch, dtype=float)
        roll = np.asarray(reading.roll, dtype=float)
        if q.shape[-2:] != (v.n_legs, v.n_joints):
            raise InvalidParameterError(
                f"joint positions have shape {q.shape}; expected (..., {v.n_legs}, {v.n_joints})"
            )
        normals = None
        if self.normals == "known":
            if reading.normals is None:
                raise InvalidParameterError(
                    "normal estimator 'known' needs reading.normals (platform frame); pass them "
                    "or use normals='average-plane'"
                )
            normals = np.asarray(reading.normals, dtype=float)
        return q, pitch, roll, normals

    def _estimated_normals(self, reading, pitch, roll, q, prior) -> np.ndarray:
        """``normals="estimated"``: the rolling estimator's normals (platform frame) from the
        average plane ``prior`` (..., n, 3); a single vehicle only (the estimator keeps the
        previous tick)."""
        from hylos.control.normal_estimation import RollingNormalEstimator

        if q.ndim != 2 and not (q.ndim == 3 and q.shape[0] == 1):
            raise InvalidParameterError(
                f"normals='estimated' follows one vehicle over time; got a batch of shape "
                f"{q.shape[:-2]} (use one controller per vehicle)"
            )
        if self._estimator is None:
            self._estimator = RollingNormalEstimator.for_vehicle(self.vehicle)
        q1 = q.reshape(q.shape[-2:])
        est = self._estimator.update(
            float(reading.time),
            float(np.ravel(pitch)[0]),
            float(np.ravel(roll)[0]),
            q1,
            self.vehicle.chain(q1),
            prior.reshape(prior.shape[-2:]),
        )
        return est.reshape(prior.shape)

    def _check_forces(self, reading: SensorReading) -> np.ndarray | None:
        """The wheel loads (..., n) [N] when the load balancing uses them, else None."""
        f = getattr(reading, "wheel_forces", None)
        if f is None or self.twist_gain <= 0 or self.mode != "posture":
            return None
        f = np.asarray(f, dtype=float)
        if f.shape[-1:] != (self.vehicle.n_legs,):
            raise InvalidParameterError(
                f"wheel_forces have shape {f.shape}; expected (..., {self.vehicle.n_legs}) "
                f"normal loads [N] (legs {', '.join(self.vehicle.leg_names)})"
            )
        return f

    def _bad(self, q, pitch, roll, normals, forces=None) -> np.ndarray:
        batch = q.shape[:-2]
        bad = ~np.isfinite(pitch) | ~np.isfinite(roll) | ~np.all(np.isfinite(q), axis=(-1, -2))
        if normals is not None:
            bad = bad | ~np.all(np.isfinite(normals), axis=(-1, -2))
        if forces is not None:
            bad = bad | ~np.all(np.isfinite(forces), axis=-1)
        bad = bad | (np.abs(pitch) >= np.pi / 2) | (np.abs(roll) >= np.pi)
        return np.broadcast_to(bad, batch)

    def _twist(
        self, r: np.ndarray, forces: np.ndarray, bad: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """Load-balancing normal rates (..., n) [m/s] and imbalance (...) of the chosen law,
        plus the optional integral term (not integrated on a bad reading; the term clamped to
        ``twist_integral_limit`` per leg)."""
        k_w = self.twist_gain
        if self.twist_law == "two-regime":
            s, imbalance, _ = two_regime_twist_rates(
                r, forces, k_w, self.twist_lifted_gain, self.twist_lift_fraction
            )
        else:
            s, imbalance = twist_rates(r, forces, k_w)
        Ti = self.twist_integral_time
        if Ti > 0:
            u = n_pf_over_total(r, forces)  # n P f / sum f, the proportional law's s / k_w
            acc = self._twist_int
            if acc is None or acc.shape != s.shape:
                acc = np.zeros(s.shape)
            # anti-windup: clamped so that the term never asks more than the limit per leg
            lim = self.twist_integral_limit * Ti / k_w
            acc = np.clip(acc + np.where(bad[..., None], 0.0, u * self.period), -lim, lim)
            self._twist_int = acc
            s = s + k_w / Ti * acc
        return s, imbalance

    def step(self, reading: SensorReading, v_t: npt.ArrayLike) -> ControlCommand:
        """One control tick: the joint rate and steering commands for ``reading``.

        Parameters
        ----------
        reading : the sensors (see :class:`SensorReading`).
        v_t : (..., 3) trajectory inputs (v_x, v_y [m/s, platform frame], yaw_rate [rad/s]).
        """
        v = self.vehicle
        if self._jit is not None and self._jit_for != self._jit_key():
            self._jit = self._jit_constants()  # target, law or options changed since
        if self._jit is not None:
            cmd = self._compiled_step(reading, v_t)
            if cmd is not None:
                return cmd
        q, pitch, roll, known = self._check_reading(reading)
        batch = q.shape[:-2]
        v_t = np.broadcast_to(np.asarray(v_t, dtype=float), batch + (3,))
        if not np.all(np.isfinite(v_t)):
            raise InvalidParameterError("trajectory inputs v_t contain NaN or inf")
        forces = self._check_forces(reading)
        bad = self._bad(q, pitch, roll, known, forces)
        if np.any(bad):
            if self.on_bad_sensor == "raise":
                raise SensorError(
                    "a sensor value is NaN, infinite or out of range (inclinometer pitch within "
                    "+-90 deg, roll within +-180 deg, finite joint positions, normals and wheel "
                    "forces); the controller refuses to act on it (use on_bad_sensor='hold' to "
                    "hold instead)"
                )
            # hold: compute on a sanitized copy, then zero the bad runs' commands
            q = np.where(bad[..., None, None], v.q_nominal, q)
            pitch = np.where(bad, 0.0, pitch)
            roll = np.where(bad, 0.0, roll)
            if known is not None:
                known = np.where(bad[..., None, None], np.array([0.0, 0.0, 1.0]), known)
            if forces is not None:
                forces = np.where(bad[..., None], 0.0, forces)
        q_check = v.check_q(q)
        tree = self._tree if self.fast else None
        measured = None
        if tree is not None and self.normals != "estimated":
            measured = tree.measure(q_check, known)  # compiled; None: the reference decides
        if measured is not None:
            chain, normals, contact = measured
        else:
            chain = v.chain(q_check)
            if known is None:
                n_est = average_plane_normal(chain, v.wheel_radius)
                normals = np.broadcast_to(n_est[..., None, :], chain.wheel_center.shape).copy()
                if self.normals == "estimated":
                    normals = self._estimated_normals(reading, pitch, roll, q_check, normals)
            else:
                normals = known / np.linalg.norm(known, axis=-1, keepdims=True)
            contact = platform_contacts(chain, v.wheel_radius, normals)
        p = posture_from_contacts(roll, pitch, contact)
        inp = TargetInput(reading.time, p, pitch, roll, q_check, normals, contact, chain)
        p_star = np.asarray(self.target(inp), dtype=float)
        if p_star.shape != p.shape or not np.all(np.isfinite(p_star)):
            raise InvalidParameterError(
                f"posture target {getattr(self.target, 'name', self.target)!r} returned "
                f"{p_star.shape} (finite: {bool(np.all(np.isfinite(p_star)))}); expected a "
                f"finite {p.shape} array"
            )
        error = p_star - p
        pdot = self.K * error if self.mode == "posture" else np.zeros_like(error)
        if forces is not None:
            s_twist, imbalance = self._twist(contact.r, forces, bad)
        else:
            s_twist, imbalance = None, np.zeros(batch)
        lateral_rate = self._lateral_rate(chain)

        inv = self._inverse(q_check, pdot, v_t, pitch, roll, normals, s_twist, lateral_rate)

        def solve(s, passes):  # the posture part of the command times s (...)
            lat = None if lateral_rate is None else lateral_rate * s[..., None]
            pd = pdot * s[..., None]
            return self._inverse(q_check, pd, v_t, pitch, roll, normals, s_twist, lat, passes)

        # steered legs: range, turn rate, compensation, look-ahead (hylos.control.steered_legs)
        inv, steering, s = steered_command(
            self, q_check, chain, contact, inv, solve, pitch, roll, pdot
        )
        pdot = pdot * s[..., None]
        inv = escaped_inverse(self, q_check, chain, inv)  # a leg singular where it stands
        return self._limit(
            reading.time,
            q_check,
            inv,
            p,
            p_star,
            pdot,
            v_t,
            normals,
            bad,
            imbalance if forces is not None else None,
            steering,
        )

    def _inverse(self, q, pdot, v_t, pitch, roll, normals, s_twist, lateral_rate, passes=None):
        """Eq. (27), (22), (23) for one tick: the compiled inverse velocity of a tree vehicle
        (:mod:`hylos.control.jit_tree`) or, where it declines, the reference; ``passes`` of
        the steering fixed point (default ``iterations``; 1 holds the steering of ``q``)."""
        iterations = self.iterations if passes is None else passes
        tree = self._tree if self.fast else None
        inv = None
        if tree is not None and self.steering in ("auto", "generic"):
            inv = tree.solve(
                q, pdot, v_t, pitch, roll, normals, normal_rate=s_twist,
                lateral_rate=lateral_rate, zg_model=self.zg_model, singular=self.singular,
                cond_max=COND_MAX, iterations=iterations, tol=STEERING_TOL,
            )  # fmt: skip
        if inv is None:
            inv = posture_inverse_velocity(
                self.vehicle, q, pdot, v_t, pitch, roll, normals, zg_model=self.zg_model,
                singular=self.singular, steering=self.steering, iterations=iterations,
                normal_rate=s_twist, lateral_rate=lateral_rate,
            )  # fmt: skip
        return inv

    def _compiled_step(self, reading: SensorReading, v_t) -> ControlCommand | None:
        """The compiled tick or None (:func:`hylos.control.compiled_step.compiled_step`)."""
        return compiled_step(self, reading, v_t)

    def _speed_scale(self, qdot: np.ndarray) -> np.ndarray:
        """:func:`hylos.control.actuator_limits.speed_scale` for this controller, (...)."""
        return speed_scale(qdot, self._inv_qmax)

    def _joint_limits(
        self, q: np.ndarray, qdot: np.ndarray, inv: InverseVelocity, scale: np.ndarray
    ) -> tuple[np.ndarray, np.ndarray]:
        """:func:`hylos.control.actuator_limits.stop_at_joint_limits` for this controller."""
        return stop_at_joint_limits(
            self.vehicle, self._posture, self._wheel, q, qdot, inv, scale, self.period
        )

    def _steering_command(self, q: np.ndarray, inv: InverseVelocity):
        """:func:`hylos.control.actuator_limits.steering_command` for this controller."""
        return steering_command(self, q, inv)

    def _limit(self, time: float, q: np.ndarray, inv: InverseVelocity, *args) -> ControlCommand:
        """:func:`hylos.control.actuator_limits.limited_command` for this controller."""
        return limited_command(self, time, q, inv, *args)
