"""Controllers of the MuJoCo engine: what they see (:class:`Measurement`), what they return
(:class:`Controller`), the rigid nominal posture, a compact sub-optimal stand-in and the adapter
running :class:`hylos.control.controller.PostureController` on the simulated sensors."""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Protocol

import numpy as np

from hylos.errors import InvalidParameterError
from hylos.kinetostatics.statics import GRAVITY
from hylos.model.vehicle import POSTURE, STEERING, WHEEL, Vehicle

CONTROLLER_MODES = ("none", "suboptimal", "optimal")


@dataclass(frozen=True)
class Measurement:
    """What the controller sees at a control instant.

    t [s]; roll, pitch: inclinometer [rad] (REP-103, relative to gravity); q: encoders
    (n_legs, n_joints) [rad]; speed: the forward speed command [m/s] at this instant;
    wheel_load: (n_legs,) contact-sensor force of the ground on each wheel along the platform's
    z axis [N] (0 for a wheel in the air).
    """

    t: float
    roll: float
    pitch: float
    q: np.ndarray
    speed: float
    wheel_load: np.ndarray | None = None


class Controller(Protocol):
    """A posture controller: ``command(measurement)`` -> (n_legs, n_joints) joint commands.

    Posture and wheel slots are rates [rad/s], steering slots angles [rad], inert slots ignored.
    A controller with a ``reset()`` method has it called at the start of every run (so that
    repeated runs of one simulation are identical).
    """

    name: str

    def command(self, m: Measurement) -> np.ndarray: ...


def _cross(a: np.ndarray, b: np.ndarray) -> np.ndarray:
    """a x b over the last axis (np.cross costs ~20 us per call on small arrays)."""
    a, b = np.broadcast_arrays(a, b)
    out = np.empty(a.shape)
    out[..., 0] = a[..., 1] * b[..., 2] - a[..., 2] * b[..., 1]
    out[..., 1] = a[..., 2] * b[..., 0] - a[..., 0] * b[..., 2]
    out[..., 2] = a[..., 0] * b[..., 1] - a[..., 1] * b[..., 0]
    return out


def wheel_rate_signs(vehicle: Vehicle) -> np.ndarray:
    """(n_legs,) +1/-1: the sign of wheel rate that drives each wheel forward (+x) at nominal.

    A wheel rolling forward on flat ground needs omega x (-r_w z) = -v x, i.e. an angular
    velocity +v/r_w about +y; the sign is that of the wheel axis' y component.
    """
    axis = vehicle.chain(vehicle.q_nominal).wheel_axis
    s = np.sign(axis[:, 1])
    s[s == 0] = 1.0
    return s


class RigidController:
    """The rigid nominal posture: legs and steering held, wheels at speed/r_w (no posture control).

    The joint set-points are those at the first call (the posture the run starts with).
    """

    name = "none"

    def __init__(self, vehicle: Vehicle) -> None:
        self.vehicle = vehicle
        self._signs = wheel_rate_signs(vehicle)
        self._steer0: np.ndarray | None = None

    def reset(self) -> None:
        """Forget the held set-points (taken again at the next run's first call)."""
        self._steer0 = None

    def command(self, m: Measurement) -> np.ndarray:
        v = self.vehicle
        if self._steer0 is None:
            self._steer0 = m.q.copy()
        out = np.zeros_like(m.q)
        steer = v.role_mask(STEERING)
        out[steer] = self._steer0[steer]
        wheel = v.role_mask(WHEEL)
        out[wheel] = (m.speed / v.wheel_radius * self._signs)[np.any(wheel, axis=1)]
        return out


class SimpleSuboptimalController:
    """A compact sub-optimal posture controller (Eqs. 24, 26-28 with a simplified Eq. 22).

    Stand-in for the controller of :mod:`hylos.control` when it is not available. Target
    (Section 5): roll 0, pitch ``pitch_target``, z_g = ``z_g_target`` (default: the nominal
    posture's), wheelbases from Eq. (28). Measured posture: roll and pitch from the inclinometer,
    z_g and x_i from the encoders (contacts straight below the wheel centres, the paper's
    simplified model over the average contact plane). Posture rates ``pdot = K (p* - p)``
    (Eq. 24) become per-leg contact velocities in the platform frame::

        z_i' = -(v_z + (omega x r_i)_z),  v_z = -z_g' (Eq. 26),  omega = (roll', pitch', 0)
        x_i' = K_x (x_i* - x_i)

    and joint rates by the least-squares inverse of each leg's posture Jacobian (rows x, z of
    d(wheel centre)/dq, from the joint screws of the vehicle's chain geometry). All legs'
    rates are scaled by one factor so none exceeds its speed limit; wheel rates follow
    Eq. (17): ``(v + x_i')/r_w``.

    A rigid platform on four stiff legs rests on a diagonal when the terrain is twisted (one
    wheel in the air); the posture vector (roll, pitch, z_g) cannot see that mode. With
    ``k_twist > 0`` and a four-wheel vehicle, the measured wheel loads feed back on the twist
    mode ``w = (+1, -1, -1, +1)/2`` (FL, FR, RL, RR): ``z_i' += k_twist w_i (w . f)/(m g)`` [m/s],
    which lifts the overloaded diagonal and lowers the other until the loads balance (a load
    balancing term of our own; the paper's simulator had compliant wheel-soil contacts instead).
    """

    name = "suboptimal"

    def __init__(
        self,
        vehicle: Vehicle,
        gains: Sequence[float] = (4.0, 4.0, 2.0, 1.0),
        pitch_target: float = 0.0,
        z_g_target: float | None = None,
        k_twist: float = 0.3,
    ) -> None:
        from hylos.posture.suboptimal import suboptimal_wheelbases

        self.vehicle = vehicle
        self.k_roll, self.k_pitch, self.k_z, self.k_x = (float(g) for g in gains)
        self._posture = vehicle.role_mask(POSTURE)
        self._wheel = vehicle.role_mask(WHEEL)
        self._steer = vehicle.role_mask(STEERING)
        self._signs = wheel_rate_signs(vehicle)
        self._rw = vehicle.wheel_radius
        c0 = self._contacts(vehicle.q_nominal[None])[0]
        self.z_g_target = float(c0[:, 2].mean()) if z_g_target is None else float(z_g_target)
        self.pitch_target = float(pitch_target)
        self.x_target = suboptimal_wheelbases(c0[:, 0], self.z_g_target, self.pitch_target)
        self._qmax = vehicle.qdot_max
        self._lim = np.where(self._posture, self._qmax, np.inf)
        self._slots = [j for j in range(vehicle.n_joints) if np.any(self._posture[:, j])]
        self._slide = np.asarray(vehicle.chain(vehicle.q_nominal).joint_is_slide, dtype=bool)
        self._wheel_rows = np.any(self._wheel, axis=1)
        self._steer0: np.ndarray | None = None
        self.k_twist = float(k_twist)
        self._weight = vehicle.total_mass * GRAVITY
        self._twist = self._twist_mode(vehicle)

    @staticmethod
    def _twist_mode(vehicle: Vehicle) -> np.ndarray | None:
        """(+1, -1, -1, +1)/2 in the legs' order for a 4-wheel vehicle (signs of x_i y_i)."""
        if vehicle.n_legs != 4:
            return None
        c = vehicle.chain(vehicle.q_nominal).wheel_center
        w = np.sign(c[:, 0] * c[:, 1])
        return w / 2 if np.all(w != 0) and w.sum() == 0 else None

    def reset(self) -> None:
        """Forget the held steering set-points (taken again at the next run's first call)."""
        self._steer0 = None

    def _contacts(self, q: np.ndarray) -> np.ndarray:
        c = self.vehicle.chain(q).wheel_center.copy()
        c[..., 2] -= self._rw
        return c

    def command(self, m: Measurement) -> np.ndarray:
        q = m.q
        if self._steer0 is None:
            self._steer0 = q.copy()
        chain = self.vehicle.chain(q)
        r = chain.wheel_center.copy()
        r[:, 2] -= self._rw
        # posture Jacobian d(wheel centre)/dq of each leg: axis x (centre - anchor) for a hinge,
        # the axis for a slide (platform frame), rows x and z, posture slots only
        slots = self._slots
        axis = chain.joint_axis[:, slots]
        lever = chain.wheel_center[:, None, :] - chain.joint_anchor[:, slots]
        col = np.where(self._slide[:, slots, None], axis, _cross(axis, lever))
        col = col * self._posture[:, slots, None]
        jac = np.swapaxes(col[..., [0, 2]], -1, -2)  # (n, 2, len(slots))
        # Eq. (24): posture rates
        roll_dot = self.k_roll * (0.0 - m.roll)
        pitch_dot = self.k_pitch * (self.pitch_target - m.pitch)
        z_g = r[:, 2].mean()
        zg_dot = self.k_z * (self.z_g_target - z_g)
        x_dot = self.k_x * (self.x_target - r[:, 0])
        omega = np.array([roll_dot, pitch_dot, 0.0])
        v_z = -zg_dot  # Eq. (26)
        z_dot = -(v_z + omega[0] * r[:, 1] - omega[1] * r[:, 0])  # (omega x r)_z
        if self._twist is not None and self.k_twist > 0 and m.wheel_load is not None:
            z_dot = z_dot + self.k_twist * self._twist * (self._twist @ m.wheel_load) / self._weight
        target = np.stack([x_dot, z_dot], axis=-1)[..., None]
        jt = np.swapaxes(jac, -1, -2)
        qd = np.linalg.solve(jt @ jac + 1e-9 * np.eye(len(slots)), jt @ target)[..., 0]
        out = np.zeros_like(q)
        for a, j in enumerate(slots):
            out[:, j] = np.where(self._posture[:, j], qd[:, a], 0.0)
        ratio = np.max(np.abs(out) / self._lim)
        if ratio > 1:
            out[self._posture] /= ratio
            x_dot = x_dot / ratio
        out[self._steer] = self._steer0[self._steer]
        # the contact moves at x_dot relative to the platform: the wheel rolls by v + x_dot
        wheel_rate = (m.speed + x_dot) / self._rw * self._signs
        out[self._wheel] = wheel_rate[self._wheel_rows]
        return out


class PostureControllerAdapter:
    """Runs :class:`hylos.control.controller.PostureController` (Eq. 24, 22, 23) on the
    simulated sensors: inclinometer and encoders in, joint rates and steering angles out.

    The trajectory input is ``v_t = (speed, 0, 0)`` (straight ahead). The sensed wheel loads
    (``Measurement.wheel_load``, negative values read as 0) are passed on when the controller's
    load balancing uses them (``twist_gain > 0``; mind that the library's default k_w =
    0.01 m/s is unstable on MuJoCo's stiff contacts: :func:`make_controller` sets 0 unless told,
    and with tyres choose k_w by ``hylos.sim.mujoco.settings.stable_twist_gain``). ``last``
    keeps the last
    :class:`~hylos.control.controller.ControlCommand` (posture error, saturation flags).
    """

    def __init__(self, controller) -> None:
        from hylos.control.controller import SensorReading

        self._reading = SensorReading
        self.inner = controller
        self.vehicle = controller.vehicle
        self.name = (
            getattr(controller.target, "name", "posture") if controller.mode != "none" else "none"
        )
        self._steer = self.vehicle.role_mask(STEERING)
        self._steer_rows = np.any(self._steer, axis=1)
        target = controller.target
        self.pitch_target = float(getattr(target, "pitch", 0.0))
        self.last = None
        controller.reset()

    def reset(self) -> None:
        """Reset the library controller (steering memory, integral term, warm start)."""
        self.inner.reset()
        self.last = None

    def command(self, m: Measurement) -> np.ndarray:
        forces = None
        if m.wheel_load is not None and float(getattr(self.inner, "twist_gain", 0.0)) > 0:
            forces = np.maximum(np.asarray(m.wheel_load, dtype=float), 0.0)
        reading = self._reading(
            pitch=np.asarray(m.pitch),
            roll=np.asarray(m.roll),
            q=m.q,
            time=m.t,
            wheel_forces=forces,
        )
        cmd = self.inner.step(reading, np.array([m.speed, 0.0, 0.0]))
        self.last = cmd
        out = np.array(cmd.qdot, dtype=float)
        out[self._steer] = np.asarray(cmd.steering)[self._steer_rows]
        return out


def make_controller(mode: str, vehicle: Vehicle, *, rate_hz: float = 10.0, **kwargs) -> Controller:
    """The controller of a mode: "none" (rigid nominal), "suboptimal", "optimal".

    "suboptimal" is :class:`hylos.control.controller.PostureController` with its sub-optimal
    target (Eq. 28) when that module is importable, else :class:`SimpleSuboptimalController`;
    ``implementation="simple"`` forces the latter. "optimal" uses ``hylos.control``'s on-line
    optimal target (``OptimalTarget``) when it exists.

    The library controller's load balancing is off here (``twist_gain = 0``) unless
    ``twist_gain`` is given: on MuJoCo's stiff contacts (about 1.6e6 N/m per wheel) the
    library's default k_w = 0.01 m/s makes the twist loop unstable (loop gain
    ``k_w n k_c T / sum f`` about 50, stable below 2, :mod:`hylos.control.load_balance`), so a
    robot standing on flat ground rocks on its diagonals; scenarios choose it explicitly.
    """
    if mode not in CONTROLLER_MODES:
        raise InvalidParameterError(
            f"controller {mode!r} unknown; choose one of {', '.join(CONTROLLER_MODES)}"
        )
    if mode == "none":
        return RigidController(vehicle)
    implementation = kwargs.pop("implementation", "library")
    try:
        import hylos.control as control
    except ImportError:  # pragma: no cover - the library ships hylos.control
        control = None
    if implementation != "simple" and control is not None:
        kwargs.setdefault("twist_gain", 0.0)
    if mode == "suboptimal":
        if implementation == "simple" or control is None:
            return SimpleSuboptimalController(vehicle, **kwargs)
        return PostureControllerAdapter(
            control.PostureController(vehicle, rate_hz=rate_hz, **kwargs)
        )
    target_cls = getattr(control, "OptimalTarget", None) if control is not None else None
    if target_cls is None:
        raise InvalidParameterError(
            "controller 'optimal' needs an on-line optimal posture target "
            "(hylos.control.OptimalTarget), which this installation lacks; use "
            "'suboptimal' or 'none'"
        )
    target = (
        target_cls.for_vehicle(vehicle)
        if hasattr(target_cls, "for_vehicle")
        else target_cls(vehicle)
    )
    return PostureControllerAdapter(
        control.PostureController(vehicle, target=target, rate_hz=rate_hz, **kwargs)
    )
