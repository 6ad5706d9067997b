"""The run loop of :meth:`hylos.sim.mujoco.engine.MujocoSimulation.run`: settle, then physics
between events (control tick, log sample, video frame) as ``mujoco.rollout`` stretches, the
controller on the simulated sensors at its rate, the safety monitors, and the log turned into a
:class:`~hylos.sim.mujoco.result.SimResult`."""

from __future__ import annotations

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
    cfg, m, d, v = sim.config, sim.model, sim.data, sim.vehicle
    sim.reset(q0)
    # every run starts alike: sensor noise from the seed, controller state cleared
    sim.rng = np.random.default_rng(cfg.seed)
    reset_controller = getattr(sim.controller, "reset", None)
    if callable(reset_controller):
        reset_controller()
    dt = m.opt.timestep
    g0 = float(np.linalg.norm(m.opt.gravity)) or GRAVITY

    def set_gravity(t: float) -> None:
        if gravity_tilt is None:
            return
        eta, az = gravity_tilt(t)
        m.opt.gravity[:] = g0 * np.array(
            [math.sin(eta) * math.cos(az), math.sin(eta) * math.sin(az), -math.cos(eta)]
        )

    hold = RigidController(v)
    wall0 = time.perf_counter()
    # settle, braked and held
    set_gravity(0.0)
    n_settle = int(round(cfg.settle_time / dt))
    if n_settle:
        sim._apply_command(hold.command(sim.measure(0.0, 0.0, False)), False)
        mujoco.mj_step(m, d, nstep=n_settle)
        sim._check_warnings((-cfg.settle_time, 0.0))
    n_total = int(round(cfg.duration / dt))
    n_ctrl = max(1, int(round(1.0 / (cfg.control_rate * dt))))
    n_log = max(1, int(round(1.0 / (cfg.log_rate * dt))))
    k_log = n_total // n_log + 1
    nl, nj = v.joint_roles.shape
    nb = len(sim.map.wheel_bodies)
    log_t = np.empty(k_log)
    log_qpos = np.empty((k_log, m.nq))
    # whole sensordata rows: the contact forces and the log's kinematics (LOG sensors of
    # build_simulation_model: wheel and platform frames, COM), all of one instant
    log_sens = np.empty((k_log, m.nsensordata))
    log_grav = np.empty((k_log, 3))
    log_meas = np.empty((k_log, 2))
    log_cmd = np.zeros((k_log, nl, nj))
    renderer = None
    frames_written = 0
    if video is not None:
        renderer, writer, cam = open_video(m, video)
        frame_times = np.arange(0.0, cfg.duration + 1e-9, 1.0 / video.fps)
        frame_steps = list(np.round(frame_times / dt).astype(int))
    else:
        frame_steps = []
    pb = sim.map.platform_body
    pa = sim.map.platform_axes_adr
    qa = sim.map.joint_qpos
    cmd = np.zeros((nl, nj))
    meas = (0.0, 0.0)
    below_since: float | None = None
    # wheel-load filter: the contact sensors summed over every physics step since the last
    # control tick (SensorConfig.wheel_load_filter = "mean")
    averaging = cfg.sensors.wheel_load_filter == "mean"
    fidx = sim._force_idx
    force_sum = np.zeros(len(fidx))
    force_n = 0
    # the sum runs on one contiguous block of sensordata covering the force sensors (no
    # per-step fancy indexing or allocation); elementwise the same additions in the same
    # order, so the same floating-point result as summing sensordata[fidx] step by step
    f_lo, f_hi = int(fidx.min()), int(fidx.max()) + 1
    sens_block = d.sensordata[f_lo:f_hi]
    block_sum = np.zeros(f_hi - f_lo)
    block_idx = fidx - f_lo
    reference = sim._reference_loop
    # the physics between two events (control tick, video frame, end) runs as one
    # mujoco.rollout call that records every step's state and sensordata in C; the log
    # samples inside it are read from those rows (the reference loop, tests only, steps
    # one mj_step per call and logs from mjData)
    chunked = not reference
    if chunked:
        sim._prepare_rollout(n_ctrl)
    mj_step = mujoco.mj_step
    sl = cfg.safety
    tipped, reason = False, "completed"
    monitor = GroundContactMonitor(
        weight=sim._mass * g0,
        n_wheels=len(sim.map.wheel_bodies),
        min_wheels=sl.min_wheels_on_ground,
        hold=sl.ground_contact_hold,
        wheel_radius=sim._wheel_radius,
    )
    lost_contact = False
    k = 0
    step = 0
    next_ctrl, next_log = 0, 0
    fi = 0
    faults = sim.config.faults

    def tip_reason(t: float, roll: float, pitch: float) -> str:
        return (
            f"tipped over at t = {t:.2f} s: roll {math.degrees(roll):.1f} deg, "
            f"pitch {math.degrees(pitch):.1f} deg past the limits "
            f"({math.degrees(sl.max_roll):.0f}, {math.degrees(sl.max_pitch):.0f} deg)"
        )

    try:
        while True:
            t = step * dt
            if step == next_log:
                log_t[k] = t
                log_qpos[k] = d.qpos
                log_sens[k] = d.sensordata
                log_grav[k] = m.opt.gravity
                log_meas[k] = meas
                log_cmd[k] = cmd
                k += 1
                next_log += n_log
                r_ = d.xmat[pb].tolist()
                g_ = m.opt.gravity.tolist()
                u0 = -(r_[0] * g_[0] + r_[3] * g_[1] + r_[6] * g_[2])  # up = -R^T g
                u1 = -(r_[1] * g_[0] + r_[4] * g_[1] + r_[7] * g_[2])
                u2 = -(r_[2] * g_[0] + r_[5] * g_[1] + r_[8] * g_[2])
                roll = math.atan2(u1, u2)  # attitude_from_up in plain floats
                pitch = math.atan2(-u0, math.hypot(u1, u2))
                if abs(roll) > sl.max_roll or abs(pitch) > sl.max_pitch:
                    if not tipped:
                        tipped, reason = True, tip_reason(t, roll, pitch)
                    if sl.stop_on_tipover:
                        break
            if fi < len(frame_steps) and step == frame_steps[fi]:
                cam.lookat[:] = d.xpos[pb]
                renderer.update_scene(d, camera=cam)
                writer.append_data(renderer.render())
                frames_written += 1
                fi += 1
            if step >= n_total:
                break
            if step == next_ctrl:
                set_gravity(t)
                faults_on = t >= faults.start_time
                ramp = 1.0 if cfg.speed_ramp <= 0 else min(1.0, t / cfg.speed_ramp)
                if averaging and not reference:
                    force_sum[:] = block_sum[block_idx]
                    block_sum[:] = 0.0
                mean_force = force_sum / force_n if averaging and force_n else None
                mm = sim.measure(t, cfg.speed * ramp, faults_on, mean_force)
                force_sum[:] = 0.0
                force_n = 0
                meas = (mm.roll, mm.pitch)
                cmd = np.asarray(sim.controller.command(mm), dtype=float)
                sim._apply_command(cmd, faults_on)
                next_ctrl += n_ctrl
                raw = d.sensordata[fidx] if mean_force is None else mean_force
                event = monitor.update(t, raw.reshape(-1, 3), sim.wheel_gaps)
                if event is not None and not tipped:
                    kind, reason = event
                    if kind == INVALID:
                        lost_contact = True
                        break
                    tipped = True
                    if sl.stop_on_tipover:
                        break
                ms = sim.true_margin()
                if ms < 0:
                    below_since = t if below_since is None else below_since
                    if t - below_since >= cfg.safety.tipover_hold - 1e-9 and not tipped:
                        tipped = True
                        reason = (
                            f"tipped over at t = {below_since:.2f} s: true stability "
                            f"margin m_s < 0 for {cfg.safety.tipover_hold:g} s"
                        )
                        if cfg.safety.stop_on_tipover:
                            break
                else:
                    below_since = None
                if progress is not None:
                    progress(t, cfg.duration)
            nxt = min(next_ctrl, n_total)
            if fi < len(frame_steps):
                nxt = min(nxt, frame_steps[fi])
            nstep = nxt - step
            rows = sim._rollout(nstep, (step * dt, nxt * dt)) if chunked and nstep else None
            if rows is not None:
                st, sd = rows
                if next_log < nxt:
                    # the log samples strictly inside the stretch (one at its end is
                    # logged from mjData at the top of the loop, like the first)
                    r = slice(next_log - step - 1, nstep - 1, n_log)  # their rows
                    c = len(range(r.start, r.stop, n_log))
                    g = m.opt.gravity
                    axes = sd[r, pa : pa + 9].reshape(c, 3, 3)  # rows: the axes of R
                    up = -(axes @ g)  # -R^T g, as above
                    roll_s = np.arctan2(up[:, 1], up[:, 2])
                    pitch_s = np.arctan2(-up[:, 0], np.hypot(up[:, 1], up[:, 2]))
                    bad = (np.abs(roll_s) > sl.max_roll) | (np.abs(pitch_s) > sl.max_pitch)
                    stop = False
                    if bad.any():
                        i = int(np.argmax(bad))
                        if not tipped:
                            t_i = (next_log + i * n_log) * dt
                            tipped, reason = True, tip_reason(t_i, roll_s[i], pitch_s[i])
                        if sl.stop_on_tipover:
                            c, stop = i + 1, True
                            r = slice(r.start, r.start + i * n_log + 1, n_log)
                    sel = slice(k, k + c)
                    log_t[sel] = np.arange(next_log, next_log + c * n_log, n_log) * dt
                    log_qpos[sel] = st[r, sim._state_qpos]
                    log_sens[sel] = sd[r]
                    log_grav[sel] = g
                    log_meas[sel] = meas
                    log_cmd[sel] = cmd
                    k += c
                    next_log += c * n_log
                    if stop:
                        step = nxt
                        break
                if averaging:
                    acc = sim._rollout_buffers["acc"][: nstep + 1]
                    acc[0] = block_sum
                    acc[1:] = sd[:, f_lo:f_hi]
                    np.cumsum(acc, axis=0, out=acc)  # sequential, as step by step
                    block_sum[:] = acc[nstep]
                    force_n += nstep
                step = nxt
                continue
            if rows is None and chunked and nstep:
                chunked = False  # _rollout declined (capacity warning): step from here
            nxt = min(nxt, next_log)
            nstep = nxt - step
            if nstep > 0:
                if averaging and reference:
                    sd = d.sensordata
                    for _ in range(nstep):
                        mj_step(m, d)
                        force_sum += sd[fidx]
                    force_n += nstep
                elif averaging:
                    for _ in range(nstep):
                        mj_step(m, d)
                        block_sum += sens_block
                    force_n += nstep
                elif reference:
                    for _ in range(nstep):
                        mj_step(m, d)
                else:
                    mj_step(m, d, nstep=nstep)
                sim._check_warnings((step * dt, nxt * dt))
                step = nxt
                if not np.isfinite(d.qacc).all():
                    raise SimulationError(f"MuJoCo state is not finite at t = {d.time:.4f} s")
    finally:
        if renderer is not None:
            writer.close()
            renderer.close()
    # the log's kinematics from its sensordata rows (wall time counts this work: it used to
    # be done during the run)
    s = slice(0, k)
    sens = log_sens[s]
    mp = sim.map
    xpos = sens[:, mp.wheel_pos_adr[:, None] + np.arange(3)]  # (k, n, 3)
    axes = sens[:, mp.wheel_axes_adr[:, None] + np.arange(9)].reshape(k, nb, 3, 3)
    xmat = axes.swapaxes(-1, -2).reshape(k, nb, 9)  # the axes are the columns of xmat
    pmat = sens[:, pa : pa + 9].reshape(k, 3, 3).swapaxes(-1, -2)
    com = sens[:, mp.com_adr : mp.com_adr + 3]
    position = sens[:, mp.platform_pos_adr : mp.platform_pos_adr + 3]  # the platform body's
    wall = time.perf_counter() - wall0
    # --- post-processing, vectorised over the log -------------------------------------------
    qpos = log_qpos[s]
    q = np.zeros((k, nl, nj))
    q[:, sim._valid] = qpos[:, qa[sim._valid]]
    grav = log_grav[s]
    up = -np.einsum("kji,kj->ki", pmat, grav) / np.linalg.norm(grav, axis=-1, keepdims=True)
    roll, pitch = attitude_from_up(up)
    yaw = np.arctan2(pmat[:, 1, 0], pmat[:, 0, 0])
    pts, normals = sim._contact_points(xpos, xmat)
    # the contact sensor reports the force of the wheel on the ground: negate
    adr = sim.map.force_sensor_adr
    force = -np.stack([sens[:, a + 1 : a + 4] for a in adr], axis=1)
    fn = np.sum(force * normals, axis=-1)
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
        t=log_t[s].copy(),
        position=position.copy(),
        roll=roll,
        pitch=pitch,
        yaw=yaw,
        roll_measured=log_meas[s, 0].copy(),
        pitch_measured=log_meas[s, 1].copy(),
        q=q,
        command=log_cmd[s].copy(),
        wheel_force=force,
        normal_force=fn,
        contact_points=pts,
        com=com.copy(),
        margin=stability_margin(theta),
        tipped_over=tipped,
        reason=reason,
        ground_contact_lost=lost_contact,
        faults=tuple(faults.active()),
        sim_time=float(log_t[k - 1]) if k else 0.0,
        wall_time=wall,
        physics_steps=step + n_settle,
        timestep=dt,
        warnings=tuple(warnings),
        roll_target=0.0,
        pitch_target=target_pitch if sim.controller.name != "none" else 0.0,
        video_frames=frames_written,
        friction=friction,
        friction_source=friction_source,
        actuators=mp.actuators.to_dict() if mp.actuators is not None else {},
    )
