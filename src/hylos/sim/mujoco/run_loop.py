"""The run loop of :meth:`hylos.sim.mujoco.engine.MujocoSimulation.run`: settle, then physics
between events (control tick, log sample, video frame) as ``mujoco.rollout`` stretches, the
controller on the simulated sensors at its rate, the safety monitors, and the log turned into a
:class:`~hylos.sim.mujoco.result.SimResult`.

One run is a :class:`RunLoop`; its named steps, in the order of :meth:`RunLoop.run`:
:meth:`~RunLoop.settle`, then per event :meth:`~RunLoop.log_sample` (from mjData),
:meth:`~RunLoop.video_frame`, :meth:`~RunLoop.control_tick` (sensors, controller, command,
:meth:`~RunLoop.ground_contact_stop`, :meth:`~RunLoop.margin_stop`), then the physics up to the
next event: :meth:`~RunLoop.rollout_stretch` (one ``mujoco.rollout`` call, its log samples from
the recorded rows, :meth:`~RunLoop.log_stretch`) or, when MuJoCo declines it (a capacity
warning) and in the reference loop, :meth:`~RunLoop.step_plain`; finally
:meth:`~RunLoop.result`.
"""

from __future__ import annotations

import dataclasses
import math
import time
from collections.abc import Callable
from typing import TYPE_CHECKING

import mujoco
import numpy as np

from hylos.criteria.stability import stability_margin, tipover_angles
from hylos.errors import SimulationError
from hylos.kinetostatics.statics import GRAVITY
from hylos.sim.ground_contact import INVALID, GroundContactMonitor
from hylos.sim.mujoco.controllers import RigidController
from hylos.sim.mujoco.engine import _CAPACITY
from hylos.sim.mujoco.model_build import friction_statement
from hylos.sim.mujoco.overlay import draw_overlay, overlay_text
from hylos.sim.mujoco.result import SimResult, attitude_from_up
from hylos.sim.mujoco.video import VideoConfig, open_video

if TYPE_CHECKING:
    from hylos.sim.mujoco.engine import MujocoSimulation


def run_simulation(
    sim: MujocoSimulation,
    *,
    video: VideoConfig | None = None,
    progress: Callable[[float, float], None] | None = None,
    gravity_tilt: Callable[[float], tuple[float, float]] | None = None,
    q0: np.ndarray | None = None,
) -> SimResult:
    """:meth:`MujocoSimulation.run` (its docstring): one run of ``sim``."""
    sim.reset(q0)
    # every run starts alike: sensor noise from the seed, controller state cleared
    sim.rng = np.random.default_rng(sim.config.seed)
    reset_controller = getattr(sim.controller, "reset", None)
    if callable(reset_controller):
        reset_controller()
    if sim._wheel_law is not None:
        sim._wheel_law.reset()
    return RunLoop(sim, progress, gravity_tilt).run(video)


class RunLoop:
    """The state of one run of ``sim`` (steps [physics steps of ``timestep``], log buffers,
    the wheel-load filter's sums, the safety monitors' clocks) and its named steps."""

    def __init__(
        self,
        sim: MujocoSimulation,
        progress: Callable[[float, float], None] | None,
        gravity_tilt: Callable[[float], tuple[float, float]] | None,
    ) -> None:
        self.sim = sim
        self.cfg = cfg = sim.config
        self.m, self.d = m, d = sim.model, sim.data
        self.progress = progress
        self.gravity_tilt = gravity_tilt
        self.dt = dt = m.opt.timestep
        self.g0 = float(np.linalg.norm(m.opt.gravity)) or GRAVITY
        self.n_total = int(round(cfg.duration / dt))
        self.n_ctrl = max(1, int(round(1.0 / (cfg.control_rate * dt))))
        self.n_log = max(1, int(round(1.0 / (cfg.log_rate * dt))))
        self.n_settle = 0
        self._allocate_log()
        self.pb = sim.map.platform_body
        self.pa = sim.map.platform_axes_adr
        self.cmd = np.zeros(sim.vehicle.joint_roles.shape)
        self.meas = (0.0, 0.0)
        # wheel-load filter: the contact sensors summed over every physics step since the last
        # control tick (SensorConfig.wheel_load_filter = "mean")
        self.averaging = cfg.sensors.wheel_load_filter == "mean"
        self.fidx = fidx = sim._force_idx
        self.force_sum = np.zeros(len(fidx))
        self.force_n = 0
        # the sum runs on one contiguous block of sensordata covering the force sensors (no
        # per-step fancy indexing or allocation); elementwise the same additions in the same
        # order, so the same floating-point result as summing sensordata[fidx] step by step
        self.f_lo, self.f_hi = int(fidx.min()), int(fidx.max()) + 1
        self.sens_block = d.sensordata[self.f_lo : self.f_hi]
        self.block_sum = np.zeros(self.f_hi - self.f_lo)
        self.block_idx = fidx - self.f_lo
        # the physics between two events (control tick, video frame, end) runs as one
        # mujoco.rollout call that records every step's state and sensordata in C; the log
        # samples inside it are read from those rows (the reference loop, tests only, steps
        # one mj_step per call and logs from mjData)
        self.reference = sim._reference_loop
        self.chunked = not self.reference
        self.sl = sl = cfg.safety
        self.tipped, self.reason = False, "completed"
        self.lost_contact = False
        self.below_since: float | None = None
        self.monitor = GroundContactMonitor(
            weight=sim._mass * self.g0,
            n_wheels=len(sim.map.wheel_bodies),
            min_wheels=sl.min_wheels_on_ground,
            hold=sl.ground_contact_hold,
            wheel_radius=sim._wheel_radius,
        )
        self.k = 0  # log samples written
        self.step = 0  # physics steps since t = 0
        self.next_ctrl, self.next_log = 0, 0
        self.renderer = None
        self.frame_steps: list[int] = []
        self.fi = 0  # next video frame
        self.overlay = False
        self.frames_written = 0

    def _allocate_log(self) -> None:
        m, (nl, nj) = self.m, self.sim.vehicle.joint_roles.shape
        k_log = self.n_total // self.n_log + 1
        self.log_t = np.empty(k_log)
        self.log_qpos = np.empty((k_log, m.nq))
        # whole sensordata rows: the contact forces and the log's kinematics (LOG sensors of
        # build_simulation_model: wheel and platform frames, COM), all of one instant
        self.log_sens = np.empty((k_log, m.nsensordata))
        self.log_grav = np.empty((k_log, 3))
        self.log_meas = np.empty((k_log, 2))
        self.log_cmd = np.zeros((k_log, nl, nj))
        self.law = self.sim._wheel_law
        self.tau = np.zeros(nl)
        self.log_tau = np.zeros((k_log, nl)) if self.law is not None else None

    # --- the run ------------------------------------------------------------------------------
    def run(self, video: VideoConfig | None) -> SimResult:
        """Settle, loop over the events until the end or a stop, post-process the log."""
        self.wall0 = time.perf_counter()
        self.settle()
        if video is not None:
            self.renderer, self.writer, self.cam = open_video(self.m, video, self.pb)
            self.overlay = video.overlay
            frame_times = np.arange(0.0, self.cfg.duration + 1e-9, 1.0 / video.fps)
            self.frame_steps = list(np.round(frame_times / self.dt).astype(int))
        if self.chunked:
            self.sim._prepare_rollout(self.n_ctrl)
        try:
            self._loop()
        finally:
            if self.renderer is not None:
                self.writer.close()
                self.renderer.close()
        return self.result()

    def _loop(self) -> None:
        dt = self.dt
        while True:
            t = self.step * dt
            if self.step == self.next_log and self.log_sample(t):
                return
            if self.fi < len(self.frame_steps) and self.step == self.frame_steps[self.fi]:
                self.video_frame()
            if self.step >= self.n_total:
                return
            if self.step == self.next_ctrl and self.control_tick(t):
                return
            nxt = min(self.next_ctrl, self.n_total)
            if self.fi < len(self.frame_steps):
                nxt = min(nxt, self.frame_steps[self.fi])
            stretch = self.rollout_stretch(nxt) if self.chunked and nxt > self.step else None
            if stretch == "stop":
                return
            if stretch is None:
                self.step_plain(min(nxt, self.next_log))

    def set_gravity(self, t: float) -> None:
        """Tilt gravity to ``gravity_tilt(t)`` (slope, azimuth) [rad] (a tilting table)."""
        if self.gravity_tilt is None:
            return
        eta, az = self.gravity_tilt(t)
        self.m.opt.gravity[:] = self.g0 * np.array(
            [math.sin(eta) * math.cos(az), math.sin(eta) * math.sin(az), -math.cos(eta)]
        )

    def settle(self) -> None:
        """``settle_time`` seconds braked and held before t = 0 (not logged)."""
        sim, cfg = self.sim, self.cfg
        self.set_gravity(0.0)
        self.n_settle = int(round(cfg.settle_time / self.dt))
        if self.n_settle and self.law is not None:
            # torque drive: the wheels are held by the law (zero rate command) tick by tick
            hold = RigidController(sim.vehicle)
            done = 0
            while done < self.n_settle:
                t = (done - self.n_settle) * self.dt
                mm = sim.measure(t, 0.0, False)
                cmd = hold.command(mm)
                sim._apply_command(cmd, False)
                # placed touching with no load yet: the loads are not used while braked
                self.wheel_torque_tick(dataclasses.replace(mm, wheel_load=None), cmd, None)
                nstep = min(self.n_ctrl, self.n_settle - done)
                mujoco.mj_step(self.m, self.d, nstep=nstep)
                done += nstep
            sim._check_warnings((-cfg.settle_time, 0.0))
        elif self.n_settle:
            hold = RigidController(sim.vehicle)
            sim._apply_command(hold.command(sim.measure(0.0, 0.0, False)), False)
            mujoco.mj_step(self.m, self.d, nstep=self.n_settle)
            sim._check_warnings((-cfg.settle_time, 0.0))

    # --- events -------------------------------------------------------------------------------
    def _tip_reason(self, t: float, roll: float, pitch: float) -> str:
        sl = self.sl
        return (
            f"tipped over at t = {t:.2f} s: roll {math.degrees(roll):.1f} deg, "
            f"pitch {math.degrees(pitch):.1f} deg past the limits "
            f"({math.degrees(sl.max_roll):.0f}, {math.degrees(sl.max_pitch):.0f} deg)"
        )

    def log_sample(self, t: float) -> bool:
        """Log one sample from mjData; True when the attitude limits stop the run."""
        m, d, k, sl = self.m, self.d, self.k, self.sl
        self.log_t[k] = t
        self.log_qpos[k] = d.qpos
        self.log_sens[k] = d.sensordata
        self.log_grav[k] = m.opt.gravity
        self.log_meas[k] = self.meas
        self.log_cmd[k] = self.cmd
        if self.log_tau is not None:
            self.log_tau[k] = self.tau
        self.k += 1
        self.next_log += self.n_log
        r_ = d.xmat[self.pb].tolist()
        g_ = m.opt.gravity.tolist()
        u0 = -(r_[0] * g_[0] + r_[3] * g_[1] + r_[6] * g_[2])  # up = -R^T g
        u1 = -(r_[1] * g_[0] + r_[4] * g_[1] + r_[7] * g_[2])
        u2 = -(r_[2] * g_[0] + r_[5] * g_[1] + r_[8] * g_[2])
        roll = math.atan2(u1, u2)  # attitude_from_up in plain floats
        pitch = math.atan2(-u0, math.hypot(u1, u2))
        if abs(roll) > sl.max_roll or abs(pitch) > sl.max_pitch:
            if not self.tipped:
                self.tipped, self.reason = True, self._tip_reason(t, roll, pitch)
            if sl.stop_on_tipover:
                return True
        return False

    def video_frame(self) -> None:
        """Render and write one video frame (the camera tracks the platform), with the time,
        pitch, roll and true m_s (Eq. 10) drawn on it."""
        self.renderer.update_scene(self.d, camera=self.cam)
        frame = self.renderer.render()
        if self.overlay:
            r_ = self.d.xmat[self.pb].tolist()
            g_ = self.m.opt.gravity.tolist()
            u0 = -(r_[0] * g_[0] + r_[3] * g_[1] + r_[6] * g_[2])  # up = -R^T g
            u1 = -(r_[1] * g_[0] + r_[4] * g_[1] + r_[7] * g_[2])
            u2 = -(r_[2] * g_[0] + r_[5] * g_[1] + r_[8] * g_[2])
            text = overlay_text(
                self.step * self.dt,
                math.atan2(-u0, math.hypot(u1, u2)),
                math.atan2(u1, u2),
                self.sim.true_margin(),
            )
            frame = draw_overlay(frame, text)
        self.writer.append_data(frame)
        self.frames_written += 1
        self.fi += 1

    def control_tick(self, t: float) -> bool:
        """Sensors, controller and command at a control instant, then the safety monitors;
        True when one of them stops the run."""
        sim, cfg = self.sim, self.cfg
        self.set_gravity(t)
        faults_on = t >= cfg.faults.start_time
        ramp = 1.0 if cfg.speed_ramp <= 0 else min(1.0, t / cfg.speed_ramp)
        if self.averaging and not self.reference:
            self.force_sum[:] = self.block_sum[self.block_idx]
            self.block_sum[:] = 0.0
        mean_force = self.force_sum / self.force_n if self.averaging and self.force_n else None
        mm = sim.measure(t, cfg.speed * ramp, faults_on, mean_force)
        self.force_sum[:] = 0.0
        self.force_n = 0
        self.meas = (mm.roll, mm.pitch)
        self.cmd = np.asarray(sim.controller.command(mm), dtype=float)
        sim._apply_command(self.cmd, faults_on)
        if self.law is not None:
            normals = getattr(getattr(sim.controller, "last", None), "normals", None)
            self.wheel_torque_tick(mm, self.cmd, normals)
        self.next_ctrl += self.n_ctrl
        if self.ground_contact_stop(t, mean_force) or self.margin_stop(t):
            return True
        if self.progress is not None:
            self.progress(t, cfg.duration)
        return False

    def wheel_torque_tick(self, mm, cmd: np.ndarray, normals) -> None:
        """Torque drive: the law's wheel torques (:mod:`hylos.sim.mujoco.wheel_torque`) from the
        measurement ``mm``, the wheel-rate commands in ``cmd`` and the controller's normals
        (platform frame, or None), sent to the motors."""
        sim, law = self.sim, self.law
        legs = np.arange(sim.vehicle.n_legs)
        rate_cmd = np.asarray(cmd, dtype=float)[legs, sim._wheel_slots]
        n = None if normals is None else np.asarray(normals, dtype=float)
        if n is not None and n.shape != (sim.vehicle.n_legs, 3):
            n = None
        self.tau = law.tick(mm.t, mm.q, mm.roll, mm.pitch, n, rate_cmd, mm.wheel_load)
        sim.apply_wheel_torques(self.tau)

    def ground_contact_stop(self, t: float, mean_force: np.ndarray | None) -> bool:
        """The ground-contact monitor (:class:`~hylos.sim.ground_contact.GroundContactMonitor`)
        on the wheel loads the controller saw; True when it stops the run."""
        raw = self.d.sensordata[self.fidx] if mean_force is None else mean_force
        event = self.monitor.update(t, raw.reshape(-1, 3), self.sim.wheel_gaps)
        if event is None or self.tipped:
            return False
        kind, self.reason = event
        if kind == INVALID:
            self.lost_contact = True
            return True
        self.tipped = True
        return self.sl.stop_on_tipover

    def margin_stop(self, t: float) -> bool:
        """The true m_s (Eq. 10) below 0 for ``tipover_hold``: a tip-over; True when it stops."""
        sl = self.sl
        if not self.sim.true_margin() < 0:  # NaN: not below 0
            self.below_since = None
            return False
        self.below_since = t if self.below_since is None else self.below_since
        if t - self.below_since >= sl.tipover_hold - 1e-9 and not self.tipped:
            self.tipped = True
            self.reason = (
                f"tipped over at t = {self.below_since:.2f} s: true stability "
                f"margin m_s < 0 for {sl.tipover_hold:g} s"
            )
            if sl.stop_on_tipover:
                return True
        return False

    # --- physics between events ---------------------------------------------------------------
    def rollout_stretch(self, nxt: int) -> str | None:
        """The physics up to step ``nxt`` as one ``mujoco.rollout`` call: "done", "stop" (the
        attitude limits stopped the run inside it) or None (MuJoCo declined it: a capacity
        warning; the loop steps one event at a time from here)."""
        step, dt = self.step, self.dt
        nstep = nxt - step
        rows = self.sim._rollout(nstep, (step * dt, nxt * dt))
        if rows is None:
            self.chunked = False
            return None
        st, sd = rows
        if self.next_log < nxt and self.log_stretch(st, sd, nxt):
            self.step = nxt
            return "stop"
        if self.averaging:
            acc = self.sim._rollout_buffers["acc"][: nstep + 1]
            acc[0] = self.block_sum
            acc[1:] = sd[:, self.f_lo : self.f_hi]
            np.cumsum(acc, axis=0, out=acc)  # sequential, as step by step
            self.block_sum[:] = acc[nstep]
            self.force_n += nstep
        self.step = nxt
        return "done"

    def log_stretch(self, st: np.ndarray, sd: np.ndarray, nxt: int) -> bool:
        """Log the samples strictly inside the stretch that ends at ``nxt`` from its recorded
        rows (one at its end is logged from mjData by :meth:`log_sample`, like the first) and
        check their attitude; True when the limits stop the run."""
        step, n_log, sl, k = self.step, self.n_log, self.sl, self.k
        nstep = nxt - step
        r = slice(self.next_log - step - 1, nstep - 1, n_log)  # their rows
        c = len(range(r.start, r.stop, n_log))
        g = self.m.opt.gravity
        pa = self.pa
        axes = sd[r, pa : pa + 9].reshape(c, 3, 3)  # rows: the axes of R
        up = -(axes @ g)  # -R^T g, as in log_sample
        roll_s = np.arctan2(up[:, 1], up[:, 2])
        pitch_s = np.arctan2(-up[:, 0], np.hypot(up[:, 1], up[:, 2]))
        bad = (np.abs(roll_s) > sl.max_roll) | (np.abs(pitch_s) > sl.max_pitch)
        stop = False
        if bad.any():
            i = int(np.argmax(bad))
            if not self.tipped:
                t_i = (self.next_log + i * n_log) * self.dt
                self.tipped, self.reason = True, self._tip_reason(t_i, roll_s[i], pitch_s[i])
            if sl.stop_on_tipover:
                c, stop = i + 1, True
                r = slice(r.start, r.start + i * n_log + 1, n_log)
        sel = slice(k, k + c)
        self.log_t[sel] = np.arange(self.next_log, self.next_log + c * n_log, n_log) * self.dt
        self.log_qpos[sel] = st[r, self.sim._state_qpos]
        self.log_sens[sel] = sd[r]
        self.log_grav[sel] = g
        self.log_meas[sel] = self.meas
        self.log_cmd[sel] = self.cmd
        if self.log_tau is not None:
            self.log_tau[sel] = self.tau
        self.k += c
        self.next_log += c * n_log
        return stop

    def step_plain(self, nxt: int) -> None:
        """Step mj_step up to ``nxt`` (the next event, log samples included), summing the
        wheel-load sensors at every step for the mean filter."""
        m, d = self.m, self.d
        step = self.step
        nstep = nxt - step
        if nstep <= 0:
            return
        mj_step = mujoco.mj_step
        if self.averaging and self.reference:
            sd, fidx, force_sum = d.sensordata, self.fidx, self.force_sum
            for _ in range(nstep):
                mj_step(m, d)
                force_sum += sd[fidx]
            self.force_n += nstep
        elif self.averaging:
            block_sum, sens_block = self.block_sum, self.sens_block
            for _ in range(nstep):
                mj_step(m, d)
                block_sum += sens_block
            self.force_n += nstep
        elif self.reference:
            for _ in range(nstep):
                mj_step(m, d)
        else:
            mj_step(m, d, nstep=nstep)
        self.sim._check_warnings((step * self.dt, nxt * self.dt))
        self.step = nxt
        if not np.isfinite(d.qacc).all():
            raise SimulationError(f"MuJoCo state is not finite at t = {d.time:.4f} s")

    # --- the result ---------------------------------------------------------------------------
    def result(self) -> SimResult:
        """The log post-processed, vectorised over its samples (wall time counts this work)."""
        sim, v, d, k = self.sim, self.sim.vehicle, self.d, self.k
        mp, pa = sim.map, self.pa
        nb = len(mp.wheel_bodies)
        nl, nj = v.joint_roles.shape
        s = slice(0, k)
        sens = self.log_sens[s]
        # the log's kinematics from its sensordata rows
        xpos = sens[:, mp.wheel_pos_adr[:, None] + np.arange(3)]  # (k, n, 3)
        axes = sens[:, mp.wheel_axes_adr[:, None] + np.arange(9)].reshape(k, nb, 3, 3)
        xmat = axes.swapaxes(-1, -2).reshape(k, nb, 9)  # the axes are the columns of xmat
        pmat = sens[:, pa : pa + 9].reshape(k, 3, 3).swapaxes(-1, -2)
        com = sens[:, mp.com_adr : mp.com_adr + 3]
        position = sens[:, mp.platform_pos_adr : mp.platform_pos_adr + 3]  # the platform body's
        wall = time.perf_counter() - self.wall0
        qpos = self.log_qpos[s]
        q = np.zeros((k, nl, nj))
        q[:, sim._valid] = qpos[:, mp.joint_qpos[sim._valid]]
        grav = self.log_grav[s]
        up = -np.einsum("kji,kj->ki", pmat, grav) / np.linalg.norm(grav, axis=-1, keepdims=True)
        roll, pitch = attitude_from_up(up)
        yaw = np.arctan2(pmat[:, 1, 0], pmat[:, 0, 0])
        pts, normals = sim._contact_points(xpos, xmat)
        # the contact sensor reports the force of the wheel on the ground: negate
        force = -np.stack([sens[:, a + 1 : a + 4] for a in mp.force_sensor_adr], axis=1)
        fn = np.sum(force * normals, axis=-1)
        slip = None
        if mp.wheel_vel_adr is not None:  # material point of the wheel at its contact point
            lin = sens[:, mp.wheel_vel_adr[:, None] + np.arange(3)]
            ang = sens[:, mp.wheel_vel_adr[:, None] + np.arange(3, 6)]
            slip = lin + np.cross(ang, pts - xpos)
        theta = tipover_angles(pts, com, sim._mass * grav, v.support_cycle)
        warnings = []
        for kind in _CAPACITY:
            if d.warning[kind].number > 0:
                warnings.append(f"{mujoco.mjtWarning(kind).name} x{d.warning[kind].number}")
        friction, friction_source = friction_statement(v)
        target_pitch = float(getattr(sim.controller, "pitch_target", 0.0))
        return SimResult(
            vehicle=v.name,
            leg_names=tuple(v.leg_names),
            controller=sim.controller.name,
            t=self.log_t[s].copy(),
            position=position.copy(),
            roll=roll,
            pitch=pitch,
            yaw=yaw,
            roll_measured=self.log_meas[s, 0].copy(),
            pitch_measured=self.log_meas[s, 1].copy(),
            q=q,
            command=self.log_cmd[s].copy(),
            wheel_force=force,
            normal_force=fn,
            contact_points=pts,
            com=com.copy(),
            margin=stability_margin(theta),
            tipped_over=self.tipped,
            reason=self.reason,
            ground_contact_lost=self.lost_contact,
            faults=tuple(self.cfg.faults.active()),
            sim_time=float(self.log_t[k - 1]) if k else 0.0,
            wall_time=wall,
            physics_steps=self.step + self.n_settle,
            timestep=self.dt,
            warnings=tuple(warnings),
            roll_target=0.0,
            pitch_target=target_pitch if sim.controller.name != "none" else 0.0,
            video_frames=self.frames_written,
            friction=friction,
            friction_source=friction_source,
            actuators=mp.actuators.to_dict() if mp.actuators is not None else {},
            wheel_slip=slip,
            wheel_torque=self.log_tau[s].copy() if self.log_tau is not None else None,
            drive={
                **self.cfg.wheel_drive.to_dict(),
                **(self.law.summary() if self.law is not None else {}),
            },
        )
