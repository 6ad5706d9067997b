"""What goes into and comes out of one posture-control tick (Section 4.3, Fig. 6).

:class:`SensorReading` (what the robot measures), :class:`TargetInput` and the
:class:`PostureTarget` protocol (what a posture target p* may use and returns), and
:class:`ControlCommand` (the joint rates and steering angles sent to the actuators, with the
saturation flags). All arrays may carry leading batch axes.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Protocol, runtime_checkable

import numpy as np
import numpy.typing as npt

from hylos.kinetostatics.contact import ContactGeometry
from hylos.model.vehicle import ChainGeometry


@dataclass(frozen=True)
class SensorReading:
    """What the robot measures at one control tick (leading batch axes ``...`` allowed).

    Attributes
    ----------
    pitch, roll : (...) inclinometer angles [rad] (REP-103: pitch > 0 nose down, roll > 0 left
        side up).
    q : (..., n, k) joint positions [rad].
    normals : (..., n, 3) known terrain normals in *platform* coordinates, or None.
    time : [s].
    wheel_forces : (..., n) sensed normal contact forces [N] (>= 0; 0 for a wheel off the
        ground), e.g. MuJoCo contact sensors or the kinematic simulator's quasi-static forces;
        or None. Used only by the load-balancing (twist) extension of
        :class:`PostureController` (``twist_gain``); NaN/inf is a sensor fault like any other.
    """

    pitch: np.ndarray
    roll: np.ndarray
    q: np.ndarray
    normals: np.ndarray | None = None
    time: float = 0.0
    wheel_forces: np.ndarray | None = None


@dataclass(frozen=True)
class TargetInput:
    """What a posture target may use (platform frame; leading batch axes ``...``).

    p : (..., 3 + n) measured posture; q : (..., n, k); pitch, roll : (...);
    normals : (..., n, 3) the contact normals used by the controller; contact : the estimated
    contacts; chain : leg kinematics at q; time [s].
    """

    time: float
    p: np.ndarray
    pitch: np.ndarray
    roll: np.ndarray
    q: np.ndarray
    normals: np.ndarray
    contact: ContactGeometry
    chain: ChainGeometry


@runtime_checkable
class PostureTarget(Protocol):
    """A posture target p*: called every control tick, returns (..., 3 + n) [rad, m].

    Implementations: :class:`SuboptimalTarget` (Eq. 28), :class:`FixedTarget`, and the on-line
    optimal target (``hylos.posture.optimal``, warm-started from its previous answer).
    """

    name: str

    def __call__(self, inp: TargetInput) -> np.ndarray: ...


@dataclass(frozen=True)
class ControlCommand:
    """One control tick's output (leading batch axes ``...``).

    Attributes
    ----------
    time : [s]
    qdot : (..., n, k) joint rate commands [rad/s] (posture joints and wheels; steering 0).
    steering : (..., n) steering angle commands [rad].
    p, p_target, p_error : (..., 3 + n) measured posture, target, target - measured.
    pdot : (..., 3 + n) the posture rate asked by Eq. (24).
    v_t : (..., 3) trajectory inputs.
    normals : (..., n, 3) contact normals used (platform frame).
    scale : (...) the speed-limit scaling factor applied to the whole command (1: none).
    speed_saturated : (...) True where scale < 1.
    joint_limited : (..., n, k) True where a joint rate was clipped at a position limit.
    steering_limited : (..., n) True where a steering angle was clipped (range or speed).
    singular : (..., n) legs solved with the damped fallback.
    held : (...) True where a bad sensor value made the controller hold.
    twist_rate : (..., n) load-balancing normal rates s_i asked of the wheels, after the speed
        scaling [m/s] (0 without wheel loads or with ``twist_gain=0``).
    load_imbalance : (...) the sensed load imbalance on the twist mode (four wheels: the
        diagonal load difference over the total, in [-1, 1]; 0 without wheel loads).
    """

    time: float
    qdot: np.ndarray
    steering: np.ndarray
    p: np.ndarray
    p_target: np.ndarray
    p_error: np.ndarray
    pdot: np.ndarray
    v_t: np.ndarray
    normals: np.ndarray
    scale: np.ndarray
    speed_saturated: npt.NDArray[np.bool_]
    joint_limited: npt.NDArray[np.bool_]
    steering_limited: npt.NDArray[np.bool_]
    singular: npt.NDArray[np.bool_]
    held: npt.NDArray[np.bool_]
    twist_rate: np.ndarray | None = None
    load_imbalance: np.ndarray | None = None

    @classmethod
    def of(cls, time, qdot, steering, p, p_target, pdot, v_t, normals, scale, limited,
           singular, held, twist_rate, load_imbalance) -> ControlCommand:  # fmt: skip
        """The command with its derived fields: ``p_error = p_target - p``, ``speed_saturated
        = scale < 1``; ``limited`` = (joint_limited, steering_limited)."""
        return cls(
            float(time), qdot, steering, p, p_target, p_target - p, pdot, v_t, normals, scale,
            scale < 1.0, limited[0], limited[1], singular, held, twist_rate, load_imbalance,
        )  # fmt: skip
