"""A finished MuJoCo run (:class:`SimResult`: the log arrays, outcome, timing) and the
attitude convention its roll and pitch use (:func:`attitude_from_up`)."""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np


@dataclass(frozen=True)
class SimResult:
    """A finished run: the log (arrays over samples), the outcome and timing.

    Log arrays (k samples at ``log_rate``): t (k,) [s]; position (k, 3) [m] platform origin;
    roll, pitch, yaw (k,) [rad] true attitude (roll/pitch relative to gravity);
    roll_measured, pitch_measured (k,) inclinometer at the last control instant [rad];
    q (k, n, j) joints [rad]; command (k, n, j) actuator commands; wheel_force (k, n, 3) [N]
    net force of the ground on each wheel, world frame; normal_force (k, n) [N] its component
    along the terrain normal below the wheel; contact_points (k, n, 3) [m]; com (k, 3) [m];
    margin (k,) true m_s [rad] (Eq. 10, force-angle, from the true contact points and COM);
    wheel_slip (k, n, 3) [m/s] velocity of each wheel's material point at its contact point
    (world; 0 when it rolls without slipping); wheel_torque (k, n) [N m] the torque commanded
    to each wheel motor (torque drive; None with the rate servos); drive: the wheel drive and
    its law's counters (:meth:`~hylos.sim.mujoco.wheel_torque.WheelTorqueLaw.summary`).
    """

    vehicle: str
    leg_names: tuple[str, ...]
    controller: str
    t: np.ndarray
    position: np.ndarray
    roll: np.ndarray
    pitch: np.ndarray
    yaw: np.ndarray
    roll_measured: np.ndarray
    pitch_measured: np.ndarray
    q: np.ndarray
    command: np.ndarray
    wheel_force: np.ndarray
    normal_force: np.ndarray
    contact_points: np.ndarray
    com: np.ndarray
    margin: np.ndarray
    tipped_over: bool
    reason: str
    faults: tuple[str, ...]
    sim_time: float
    wall_time: float
    physics_steps: int
    timestep: float
    warnings: tuple[str, ...]
    roll_target: float = 0.0
    pitch_target: float = 0.0
    video_frames: int = 0
    #: the safety monitor stopped the run: too few wheels on the ground (see SafetyLimits);
    #: the run is not valid as a vehicle on wheels, ``reason`` says why
    ground_contact_lost: bool = False
    #: wheel-ground friction coefficient of the run and where it comes from
    friction: float = math.nan
    friction_source: str = ""
    #: which actuators drove the joints (:meth:`~hylos.sim.mujoco.actuators.ActuatorChoice.
    #: to_dict`: source, model, tuned, passive, removed)
    actuators: dict = field(default_factory=dict)
    wheel_slip: np.ndarray | None = None
    wheel_torque: np.ndarray | None = None
    drive: dict = field(default_factory=dict)

    @property
    def real_time_factor(self) -> float:
        return self.sim_time / self.wall_time if self.wall_time > 0 else math.inf

    def columns(self) -> dict[str, np.ndarray]:
        """Flat log columns (name -> (k,) array) for CSV/Parquet writers."""
        cols: dict[str, np.ndarray] = {"t": self.t}
        for a, name in enumerate("xyz"):
            cols[name] = self.position[:, a]
        cols.update(
            roll=self.roll,
            pitch=self.pitch,
            yaw=self.yaw,
            roll_measured=self.roll_measured,
            pitch_measured=self.pitch_measured,
            margin=self.margin,
        )
        for i, leg in enumerate(self.leg_names):
            cols[f"fn_{leg}"] = self.normal_force[:, i]
            for j in range(self.q.shape[2]):
                cols[f"q_{leg}_{j}"] = self.q[:, i, j]
        return cols

    def summary(self) -> dict:
        """Metrics of Figs 10-12 (JSON-friendly): attitude errors, force balance, m_s."""
        fn = self.normal_force
        std = fn.std(axis=1) if len(fn) else np.zeros(0)
        mean_load = fn.mean() if fn.size else math.nan
        after = self.t >= 0

        def mx(a: np.ndarray) -> float:
            return float(np.max(a)) if a.size else math.nan

        return {
            "vehicle": self.vehicle,
            "engine": "mujoco",
            "controller": self.controller,
            "max_roll_error_deg": math.degrees(mx(np.abs(self.roll[after] - self.roll_target))),
            "max_pitch_error_deg": math.degrees(mx(np.abs(self.pitch[after] - self.pitch_target))),
            "normal_force_std_max_N": mx(std),
            "normal_force_std_mean_N": float(std.mean()) if std.size else math.nan,
            "normal_force_min_over_mean": float(fn.min() / mean_load)
            if fn.size and mean_load > 0
            else math.nan,
            "margin_mean_rad": float(np.mean(self.margin)) if self.margin.size else math.nan,
            "margin_min_rad": float(np.min(self.margin)) if self.margin.size else math.nan,
            "tipped_over": self.tipped_over,
            "ground_contact_lost": self.ground_contact_lost,
            "reason": self.reason,
            "faults": list(self.faults),
            "sim_time_s": self.sim_time,
            "wall_time_s": self.wall_time,
            "real_time_factor": self.real_time_factor,
            "physics_steps": self.physics_steps,
            "timestep_s": self.timestep,
            "warnings": list(self.warnings),
            "video_frames": self.video_frames,
            "friction": self.friction,
            "friction_source": self.friction_source,
            "actuators": self.actuators,
        }


def attitude_from_up(up_platform: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """(roll, pitch) [rad] from the 'up' direction (against gravity) in platform coordinates.

    For R = Rz(yaw) Ry(pitch) Rx(roll), world z in platform coordinates is
    (-sin pitch, sin roll cos pitch, cos roll cos pitch), hence roll = atan2(u_y, u_z) and
    pitch = atan2(-u_x, hypot(u_y, u_z)) (REP-103: positive pitch = nose down).
    """
    u = np.asarray(up_platform, dtype=float)
    roll = np.arctan2(u[..., 1], u[..., 2])
    pitch = np.arctan2(-u[..., 0], np.hypot(u[..., 1], u[..., 2]))
    return roll, pitch
